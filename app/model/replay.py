"""A solved plan as a timeline of frames: robot configuration and every object's pose.

The plan's motions carry dense joint paths and which object is held; objects
not held stand on their placements (each its shape standing there), a held one
rides on the tool as its pick grasp holds it. Frames are precomputed once, so scrubbing is a
lookup. A timed timeline takes its frames from the plan's trajectory timed within the arm's
limits (`slrs.timed_trajectory`, a point every 10 ms), each with its time, so `Replay` can play
it at real speed or a multiple of it. `Replay` plays them through a drawing function it is given
(the workbench's), so it knows nothing of viser.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from slrs_app.model.editor import Editor

from slrs import Plan, Workspace, arm_limits, timed_trajectory

ShowFrame = Callable[[np.ndarray, dict[str, np.ndarray]], None]  # (robot configuration, object poses by name)


@dataclass
class Timeline:
    """Frame k: robot at `q[k]`, object j at `poses[k, j]` (4x4); `held[k]` is the carried object's index or -1."""

    names: list[str]
    q: np.ndarray  # (F, dof)
    poses: np.ndarray  # (F, n, 4, 4)
    held: np.ndarray  # (F,)
    action: np.ndarray  # (F,) index of the plan action each frame belongs to
    t: np.ndarray | None = None  # (F,) seconds from the start, when the frames are a timed trajectory's

    def __len__(self) -> int:
        return len(self.q)

    @property
    def centres(self) -> np.ndarray:
        """(F, n, 3): every object's centre in every frame."""
        return self.poses[:, :, :3, 3]


def timed_paths(ws: Workspace, plan: Plan) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """The plan's trajectory timed within the arm's limits, cut back into motions: per action, per motion, its
    configurations (a motion's first one, where the previous ended, repeated), and the time of every point."""
    data = {"robot": {"joint_names": list(ws.robot.joint_names)},
            "actions": [{"object": plan.problem.names[a.obj],
                         "motions": [{"kind": str(m.kind), "held": m.held, "path": np.asarray(m.path).tolist()}
                                     for m in a.motions]} for a in plan.actions]}
    traj = timed_trajectory(data, *arm_limits(ws))
    Q = np.array([p["positions"] for p in traj["points"]], dtype=float)
    t = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in traj["points"]])
    entries = iter(traj["motions"])
    paths, times = [], []
    for a in plan.actions:
        per = []
        for _ in a.motions:
            e = next(entries)
            lo = max(e["first_point"] - 1, 0)  # from where the previous motion ended
            per.append(Q[lo:e["last_point"] + 1])
            times.append(t[lo:e["last_point"] + 1])
        paths.append(per)
    return paths, np.concatenate(times) if times else np.zeros(0)


def plan_timeline(ws: Workspace, plan: Plan, timed: bool = False) -> Timeline:
    """Frames of every motion of every action, in order: the motions' waypoints, or with `timed` the points of
    the plan's trajectory timed within the arm's limits (with their times)."""
    problem, scene = plan.problem, ws.scene
    names = list(problem.names)

    def standing(arr: list[int]) -> np.ndarray:
        return np.stack([scene.object_pose(p, s) for p, s in zip(arr, problem.shapes)])

    paths, times = timed_paths(ws, plan) if timed and plan.actions else ([], None)
    arr = list(problem.start)
    qs, poses, held, action = [], [], [], []
    for k, act in enumerate(plan.actions):
        for j, motion in enumerate(act.motions):
            path = paths[k][j] if paths else np.asarray(motion.path, dtype=float)
            c = np.repeat(standing(arr)[None], len(path), axis=0)
            h = -1 if motion.held is None else names.index(motion.held)
            if h >= 0:
                c[:, h] = ws.robot.tool_pose(path) @ ws.held_of(act.pick_grasp).tool_T_object
            qs.append(path)
            poses.append(c)
            held.append(np.full(len(path), h))
            action.append(np.full(len(path), k))
            if h >= 0:
                arr[h] = act.to_p  # put down at the end of the carrying motion, before the retreat
        arr[act.obj] = act.to_p
    if not qs:
        home = ws.home[None]
        return Timeline(names, home, standing(arr)[None], np.array([-1]), np.array([0]))
    return Timeline(names, np.vstack(qs), np.concatenate(poses), np.concatenate(held), np.concatenate(action),
                    times)


def tool_segments(ws: Workspace, plan: Plan, raw: bool = False) -> np.ndarray:
    """(N, 2, 3) straight pieces of the tool's path along the plan's motions (`raw`: along the roadmap's paths
    the motions were post-processed from, where they were), for drawing the two side by side."""
    segs = []
    for act in plan.actions:
        for m in act.motions:
            path = m.raw_path if raw and m.raw_path is not None else m.path
            p = ws.robot.tool_pose(np.asarray(path, dtype=float))[:, :3, 3]
            if len(p) > 1:
                segs.append(np.stack([p[:-1], p[1:]], axis=1))
    return np.concatenate(segs) if segs else np.zeros((0, 2, 3))


class Replay:
    """Plays a plan's timeline through `show_frame`: `show(k)` for scrubbing, `play`/`pause`."""

    def __init__(self, editor: Editor, show_frame: ShowFrame, fps: float = 30.0) -> None:
        self.editor = editor
        self.show_frame = show_frame
        self.fps = fps
        self.timed = True  # frames from the trajectory timed within the arm's limits, played at `speed` x real time
        self.speed = 1.0
        self.timeline: Timeline | None = None
        self.plan: Plan | None = None
        self.frame = 0
        self.on_frame: list[Callable[[int], None]] = []  # the panel's slider follows playback
        self._playing = threading.Event()
        self._generation = 0
        self._lock = threading.Lock()

    @property
    def fps(self) -> float:
        return self._fps

    @fps.setter
    def fps(self, value: float) -> None:
        """Frames per second, kept in 1..240 (a speed of 0 or NaN from the panel used to kill the replay thread)."""
        v = float(value)
        self._fps = min(max(v, 1.0), 240.0) if math.isfinite(v) or v > 0 else 30.0

    @property
    def speed(self) -> float:
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        """Multiple of real time for a timed timeline, kept in 0.1..16."""
        v = float(value)
        self._speed = min(max(v, 0.1), 16.0) if math.isfinite(v) else 1.0

    def next_frame(self, k: int) -> int:
        """The frame to show one tick (1 / fps s) after frame k: the next one, or for a timed timeline the first
        whose time is `speed / fps` seconds later (frames skipped when they come faster than the ticks)."""
        tl = self.timeline
        if tl is None:
            return k
        last = len(tl) - 1
        if tl.t is None:
            return min(k + 1, last)
        return int(min(max(np.searchsorted(tl.t, tl.t[k] + self.speed / self.fps - 1e-12), k + 1), last))

    @property
    def playing(self) -> bool:
        return self._playing.is_set()

    def load(self, plan: Plan | None) -> None:
        """Use `plan` (None clears), shown at its first frame."""
        self.pause()
        self.plan = plan
        self.timeline = None if plan is None else plan_timeline(self.editor.ws, plan, self.timed)
        self.frame = 0
        if self.timeline is not None:
            self.show(0)

    def show(self, k: int) -> None:
        """Pose the robot and objects at frame k (clamped)."""
        tl = self.timeline
        if tl is None:
            return
        with self._lock:
            self.frame = k = int(np.clip(k, 0, len(tl) - 1))
            self.show_frame(tl.q[k], dict(zip(tl.names, tl.poses[k])))
        for fn in self.on_frame:
            fn(k)

    def play(self) -> None:
        if self.timeline is None or self.playing:
            return
        if self.frame >= len(self.timeline) - 1:
            self.frame = 0
        self._playing.set()
        self._generation += 1
        gen = self._generation

        def loop() -> None:
            while self._playing.is_set() and gen == self._generation and self.timeline is not None:
                t0 = time.monotonic()
                if self.frame >= len(self.timeline) - 1:
                    break
                self.show(self.next_frame(self.frame))
                time.sleep(max(0.0, 1.0 / self.fps - (time.monotonic() - t0)))
            if gen == self._generation:
                self._playing.clear()

        threading.Thread(target=loop, name="slrs-replay", daemon=True).start()

    def pause(self) -> None:
        self._playing.clear()
        self._generation += 1
