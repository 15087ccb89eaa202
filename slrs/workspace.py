"""Everything planning needs for one scene, built once and cached: robot, checker, grasps, roadmap.

`load_workspace` is the entry point the CLI, the benchmarks and the workbench
share: the composition root above the roadmap and grasping layers. Its cache
key hashes the scene geometry and planner settings, the robot's files, the
library version and the source of every module of the packages that build the
arrays, so any change to them rebuilds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from slrs.core import cache
from slrs.core.progress import ProgressFn, no_progress
from slrs.core.version import VERSION
from slrs.grasping.grasps import GraspSet, compute_grasps, held_object, home_config, sampling_bounds
from slrs.model.robot import Robot, RobotError, load_robot
from slrs.model.scene import Scene, SceneError, load_scene
from slrs.model.urdf import srdf_digest
from slrs.roadmap.graph import Roadmap
from slrs.roadmap.prm import build_roadmap, unconnected
from slrs.validity.collision import CollisionChecker, Held
from slrs.validity.continuous import MotionChecker
from slrs.validity.srdf_check import PairContact, srdf_pairs_in_contact, srdf_pairs_in_contact_sampled

# The packages (walked, every module) whose code decides what the cached grasps and roadmap contain, and this
# module: a shape, robot or checker module added to one of them is part of the key without being listed.
BUILD_SOURCES = ("slrs.geometry", "slrs.model", "slrs.validity", "slrs.grasping", "slrs.roadmap", "slrs.workspace")


@dataclass
class Workspace:
    """A scene with its robot, collision checkers, grasps and PRM roadmap.

    `checker` answers for single configurations (contact only); `motion` decides every motion declared
    free: in continuous time, keeping the scene's safety margin (planner.safety_margin).
    """

    scene: Scene
    robot: Robot
    checker: CollisionChecker
    grasps: GraspSet
    roadmap: Roadmap
    held: Held  # how the first shape's grasps hold their object (every grasp's, with one object shape)
    cached: bool
    load_s: float
    key: str
    _helds: dict[tuple[int, float], Held] = field(default_factory=dict, repr=False)

    @property
    def home(self) -> np.ndarray:
        return self.roadmap.nodes[self.roadmap.home_node]

    def held_of(self, g: int) -> Held:
        """How grasp g holds its object (shape as collision-checked, pose in the tool frame)."""
        return self.held_for(*self.grasps.held_key(int(g)))

    def held_for(self, shape: int, held_yaw: float = 0.0) -> Held:
        key = (int(shape), float(held_yaw))
        if key not in self._helds:
            self._helds[key] = self.held if key == (0, 0.0) else held_object(self.scene, *key)
        return self._helds[key]

    def held_kinds(self) -> list[Held]:
        """Every distinct way the grasps hold an object, in (shape, held yaw) order."""
        keys = sorted({self.grasps.held_key(g) for g in range(len(self.grasps))})
        return [self.held_for(*k) for k in keys] or [self.held]

    def summary(self) -> dict:
        """The `slrs build --json` record."""
        rm = self.roadmap
        req = np.concatenate([rm.grasp_node, rm.pregrasp_node, [rm.home_node]])
        return {
            "scene": self.scene.name,
            "nodes": int(len(rm.nodes)),
            "edges": int(len(rm.edges)),
            "grasps": int(len(self.grasps)),
            "placements": len(self.scene.placements),
            "placements_grasped": int(len(np.unique(self.grasps.placement))),
            "connected": not unconnected(len(rm.nodes), rm.edges, req),
            "build_s": round(rm.build_s + float(self.grasps_build_s), 3),
            "load_s": round(self.load_s, 3),
            "cached": self.cached,
            "obstacles": len(self.scene.obstacles),
            "held_joints": dict(self.robot.held_joints),
            "srdf_pairs_in_contact": [{"links": list(links), "edges": e, "nodes": n, "found_on": where}
                                      for (links, e, n), where in zip(self.srdf_contacts, self._found_on())],
            "shapes": [{"name": n, **sh.to_dict(), "grasps": int(np.sum(self.grasps.shape == s)),
                        "placements_grasped": int(len(np.unique(self.grasps.placement[self.grasps.shape == s])))}
                       for s, (n, sh) in enumerate(zip(self.scene.shape_names, self.scene.shapes))],
        }

    grasps_build_s: float = 0.0
    motion: MotionChecker = None  # type: ignore[assignment]  # set in __post_init__ when not given
    # SRDF-disabled link pairs the build found in contact, and checks since: (links, edges, nodes) per pair,
    # edges and nodes counted where they were found (on the roadmap, or on the sample before the build).
    srdf_contacts: list[tuple[tuple[str, str], int, int]] = field(default_factory=list)
    # Per pair of srdf_contacts: found on random motions before the build (edges and nodes count those), not on
    # the roadmap.
    srdf_contacts_sampled: list[bool] = field(default_factory=list)

    def _found_on(self) -> list[str]:
        """Where each pair of srdf_contacts was found: "sample" (random motions) or "roadmap"."""
        flags = self.srdf_contacts_sampled + [False] * (len(self.srdf_contacts) - len(self.srdf_contacts_sampled))
        return ["sample" if f else "roadmap" for f in flags]

    def __post_init__(self) -> None:
        if self.motion is None:
            self.motion = motion_checker(self.scene, self.checker)


def robot_for(scene: Scene) -> Robot:
    """The scene's robot, with the scene's joint-space fields checked against its joints."""
    where = str(scene.path) if scene.path else f"scene {scene.name!r}"
    try:
        robot = load_robot(scene.urdf_path, scene.spec.robot.tool_link, scene.base_pose,
                           scene.spec.robot.fixed_joints, scene.spec.robot.fixed_state)
    except RobotError as e:  # name the scene too: the URDF may be fine and the scene's tool_link wrong
        text = str(e).splitlines()[0] if str(e) else type(e).__name__
        fields = "robot.urdf / robot.tool_link"
        if "fixed_joints" in text or "fixed_state" in text:
            fields = "robot.fixed_joints" if "fixed_joints" in text else "robot.fixed_state"
        raise RobotError(f"{where}: field {fields}: {text[:400]}") from None
    rs = scene.spec.robot
    for fld in ("home", "sample_lower", "sample_upper"):
        val = getattr(rs, fld)
        if val is not None and len(val) != robot.dof:
            raise SceneError(f"{where}: field robot.{fld}: {len(val)} values for a robot with {robot.dof} joints "
                             f"({', '.join(robot.joint_names)}) (value {val})")
    if rs.home is not None and not robot.within_limits(np.asarray(rs.home))[0]:
        raise SceneError(f"{where}: field robot.home: outside the joint limits (value {rs.home})")
    if rs.gripper_links is not None:
        for link in rs.gripper_links:
            if link not in robot.link_names:
                raise SceneError(f"{where}: field robot.gripper_links: {link!r} is not a link of {robot.name!r}")
    return robot


SAMPLE_SPACING = 2.0  # the motion checker's first samples, in planner resolutions (cost only, never the answer)


def motion_checker(scene: Scene, checker: CollisionChecker) -> MotionChecker:
    """The continuous-time motion checker of a scene: its safety margin and support surfaces.

    Its first samples along a motion are SAMPLE_SPACING resolutions apart: wherever the clearance is
    ample one sample certifies a long stretch, and where it is not the checker refines on its own, so
    coarser first samples only save work (measured: half the cost of roadmap edges at 2x)."""
    return MotionChecker(checker, scene.planner.safety_margin, scene.support_names(),
                         SAMPLE_SPACING * scene.planner.resolution)


def build_digest(root: Path | None = None) -> str:
    """Hash of the source of BUILD_SOURCES (found under `root`, default the installed slrs)."""
    return cache.source_digest(*BUILD_SOURCES, root=root)


def workspace_key(scene: Scene, robot: Robot) -> str:
    """Cache key of a scene's grasps and roadmap: its geometry and settings, the robot's files, the library
    version and the source of every module that builds them."""
    code = build_digest()
    return cache.make_key(scene.geometry_digest(), robot.file_digest, srdf_digest(robot.urdf_path), VERSION, code)


def _build(scene: Scene, robot: Robot, checker: CollisionChecker, motion: MotionChecker,
           progress: ProgressFn) -> tuple[dict[str, np.ndarray], MotionChecker]:
    """Grasps and roadmap, built checking the SRDF pairs the sample before the build found touching; then the
    remaining disabled pairs verified on what was built, and both built again checking the pairs found in
    contact, until none is (each round checks at least one more pair, so
    it ends). Returns the arrays to cache and the motion checker that checks those pairs."""
    tg = time.perf_counter()
    found = sampled_srdf_contacts(scene, robot, checker, motion)
    if found:
        checker.check_pairs(np.array([c.pair for c in found]))
        motion = motion_checker(scene, checker)
    while True:
        grasps = compute_grasps(scene, robot, checker, progress, motion)
        grasp_s = time.perf_counter() - tg
        roadmap = build_roadmap(scene, robot, checker, grasps, progress, motion)
        touching = srdf_pairs_in_contact(motion, roadmap.nodes, roadmap.edges)
        if not touching:
            break
        found += touching
        checker.check_pairs(np.array([c.pair for c in touching]))
        motion = motion_checker(scene, checker)
    data = {**grasps.arrays(), **roadmap.arrays(), "grasp_build_s": np.array(grasp_s),
            "srdf_contact_pairs": np.array([c.pair for c in found], dtype=int).reshape(-1, 2),
            "srdf_contact_counts": np.array([(c.edges, c.nodes) for c in found], dtype=int).reshape(-1, 2),
            "srdf_contact_sampled": np.array([c.sampled for c in found], dtype=bool)}
    return data, motion


def sampled_srdf_contacts(scene: Scene, robot: Robot, checker: CollisionChecker,
                          motion: MotionChecker) -> list[PairContact]:
    """The SRDF-disabled pairs touching on random motions in the roadmap's joint box (slrs.validity.srdf_check),
    cached per robot, SRDF, box and disabled pairs: every scene of one arm with one box shares the entry."""
    names = checker.body_names
    cand = [(names[i], names[j]) for i, j in checker.srdf_pairs.tolist()]
    if not cand:
        return []
    lo, hi = sampling_bounds(scene, robot)
    key = cache.make_key(robot.file_digest, srdf_digest(robot.urdf_path), repr(cand), lo.tobytes().hex(),
                         hi.tobytes().hex(), VERSION, build_digest())
    with cache.building("srdf", key):
        data = cache.load("srdf", key)
        pairs = data.get("pairs") if data is not None else None
        counts = data.get("counts") if data is not None else None
        known = {tuple(p) for p in checker.srdf_pairs.tolist()}
        if (pairs is None or counts is None or pairs.shape != counts.shape or pairs.ndim != 2
                or not {tuple(p) for p in pairs.tolist()} <= known):  # a foreign file: sample again
            found = srdf_pairs_in_contact_sampled(motion, lo, hi)
            pairs = np.array([c.pair for c in found], dtype=int).reshape(-1, 2)
            counts = np.array([(c.edges, c.nodes) for c in found], dtype=int).reshape(-1, 2)
            cache.save("srdf", key, {"pairs": pairs, "counts": counts})
    return [PairContact((int(i), int(j)), (names[i], names[j]), int(e), int(n), sampled=True)
            for (i, j), (e, n) in zip(pairs.tolist(), counts.tolist())]


def load_workspace(scene: Scene | str | Path | None = None, progress: ProgressFn = no_progress,
                   use_cache: bool = True) -> Workspace:
    """Load the roadmap and grasps from the cache, or build (and cache) them."""
    t0 = time.perf_counter()
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    robot = robot_for(scene)
    checker = CollisionChecker(robot, scene.statics, scene.shapes[0], scene.spec.robot.gripper_links,
                               home=home_config(scene, robot))
    motion = motion_checker(scene, checker)
    key = workspace_key(scene, robot)
    with cache.building("workspace", key):  # a process building the same entry finishes first
        data = cache.load("workspace", key) if use_cache else None
        cached = data is not None
        if data is None:
            data, motion = _build(scene, robot, checker, motion, progress)
            cache.save("workspace", key, data)
        else:
            checker.check_pairs(data["srdf_contact_pairs"])
    grasps = GraspSet.from_arrays(data)
    roadmap = Roadmap.from_arrays(data)
    ws = Workspace(scene, robot, checker, grasps, roadmap, held_object(scene), cached,
                   time.perf_counter() - t0, key, motion=motion)
    ws.grasps_build_s = float(data["grasp_build_s"])
    names = checker.body_names
    ws.srdf_contacts = [((names[i], names[j]), int(e), int(n))
                        for (i, j), (e, n) in zip(data["srdf_contact_pairs"].tolist(),
                                                  data["srdf_contact_counts"].tolist())]
    sampled = data.get("srdf_contact_sampled", np.zeros(len(ws.srdf_contacts), dtype=bool))
    ws.srdf_contacts_sampled = [bool(x) for x in sampled.tolist()][:len(ws.srdf_contacts)]
    return ws
