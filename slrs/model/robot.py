"""A serial arm loaded from URDF, with batched numpy forward kinematics.

yourdfpy reads the file once (slrs.model.urdf, after checks that turn what its parser would
crash on, and kinematic loops, into one-line errors); after that nothing here
touches it, because its per-configuration scene-graph updates cost ~0.5 ms each. FK is a handful
of batched 4x4 products, so (N, dof) joint arrays become (N, L, 4, 4) link
poses in one call.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import fcl
import numpy as np
import trimesh
import yourdfpy

from slrs.geometry.fcl_objects import collision_object, mesh_model
from slrs.geometry.hulls import oriented_box
from slrs.geometry.transforms import axis_angle_matrices
from slrs.model.urdf import (
    ACTUATED,
    MAX_FACES,
    RobotError,
    geometry_mesh,
    held_values,
    joint_axis,
    joint_limits,
    joint_motion,
    kinematic_chain,
    origin_matrix,
    read_urdf,
    resolve_uri,
    srdf_disabled_pairs,
    urdf_bytes,
)

__all__ = ["Body", "Robot", "RobotError", "load_robot", "resolve_uri", "srdf_disabled_pairs", "urdf_bytes"]


@dataclass(frozen=True)
class Body:
    """Collision geometry of one URDF link, rigidly attached to an FK frame."""

    link: str
    frame: int  # index into the FK frames (0 = base, j = after actuated joint j)
    offset: np.ndarray  # (4,4) link pose in that frame
    mesh: trimesh.Trimesh  # in the link frame
    obb_centre: np.ndarray  # (3,) in the link frame
    obb_rot: np.ndarray  # (3,3) in the link frame
    obb_half: np.ndarray  # (3,)

    def collision_object(self) -> fcl.CollisionObject:
        """A new fcl collision object of the body's mesh (in the link frame; pose it with setTransform)."""
        return collision_object(mesh_model(self.mesh.vertices, self.mesh.faces))


@dataclass
class Robot:
    """A serial arm: actuated joints along one chain, and its collision bodies."""

    urdf_path: Path
    name: str
    joint_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    base_pose: np.ndarray  # (4,4) world pose of the URDF root
    # For FK: per actuated joint j, fixed transform from frame j-1 to the joint, axis, type.
    joint_fixed: np.ndarray  # (dof, 4, 4)
    joint_axes: np.ndarray  # (dof, 3)
    joint_prismatic: np.ndarray  # (dof,) bool
    link_names: list[str]  # every link on or rigidly attached to the chain
    link_frame: np.ndarray  # (L,) frame index of each link
    link_offset: np.ndarray  # (L, 4, 4)
    bodies: list[Body]
    tool_link: str
    file_digest: str = field(default="")
    # Every actuated joint off the chain (gripper fingers, mimic joints, ...) and the value it is held at,
    # in URDF order: its links are posed (and collision-checked) there.
    held_joints: dict[str, float] = field(default_factory=dict)

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def link_index(self, name: str) -> int:
        try:
            return self.link_names.index(name)
        except ValueError:
            raise RobotError(f"robot {self.name!r} has no link {name!r}; links: {', '.join(self.link_names)}") from None

    def frames(self, q: np.ndarray) -> np.ndarray:
        """FK frames (N, dof+1, 4, 4): the base, then the frame after each actuated joint."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        out = np.empty((n, self.dof + 1, 4, 4))
        out[:, 0] = self.base_pose
        for j in range(self.dof):
            parent = _times(out[:, j], self.joint_fixed[j])
            axis = self.joint_axes[j]
            if self.joint_prismatic[j]:
                parent[:, :3, 3] += (parent[:, :3, :3] @ axis) * q[:, j : j + 1]
                out[:, j + 1] = parent
                continue
            k = int(np.argmax(np.abs(axis)))
            if abs(abs(axis[k]) - 1.0) > 1e-12:
                out[:, j + 1] = parent
                out[:, j + 1, :, :3] = parent[:, :, :3] @ axis_angle_matrices(axis, q[:, j])
                continue
            # Rotation about a frame axis mixes just two columns of the parent frame.
            c = np.cos(q[:, j])[:, None]
            s_ = (np.sin(q[:, j]) * np.sign(axis[k]))[:, None]
            a, b = (k + 1) % 3, (k + 2) % 3
            dst = out[:, j + 1]
            dst[:, :, k] = parent[:, :, k]
            dst[:, :, 3] = parent[:, :, 3]
            dst[:, :, a] = c * parent[:, :, a] + s_ * parent[:, :, b]
            dst[:, :, b] = c * parent[:, :, b] - s_ * parent[:, :, a]
        return out

    def fk(self, q: np.ndarray, links: list[str] | None = None) -> np.ndarray:
        """World poses (N, L, 4, 4) of `links` (default: all of `link_names`)."""
        F = self.frames(q)
        idx = range(len(self.link_names)) if links is None else [self.link_index(name) for name in links]
        return _attach(F, [int(self.link_frame[i]) for i in idx], [self.link_offset[i] for i in idx])

    def body_poses(self, q: np.ndarray) -> np.ndarray:
        """World poses (N, B, 4, 4) of the collision bodies."""
        return _attach(self.frames(q), [b.frame for b in self.bodies], [b.offset for b in self.bodies])

    def tool_pose(self, q: np.ndarray) -> np.ndarray:
        """World pose (N, 4, 4) of the tool link."""
        return self.fk(q, [self.tool_link])[:, 0]

    def jacobian(self, q: np.ndarray, tool_offset: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Geometric Jacobian (N, 6, dof) of the tool point, and the tool pose (N, 4, 4).

        Rows 0-2 are linear velocity, 3-5 angular velocity, in the world frame.
        `tool_offset` (4,4) moves the controlled frame relative to the tool link.
        """
        F = self.frames(q)
        ti = self.link_index(self.tool_link)
        T = F[:, self.link_frame[ti]] @ self.link_offset[ti]
        if tool_offset is not None:
            T = T @ tool_offset
        p = T[:, :3, 3]
        n = F.shape[0]
        J = np.zeros((n, 6, self.dof))
        for j in range(self.dof):
            # The joint's axis is fixed in its own (post-rotation) frame.
            z = F[:, j + 1, :3, :3] @ self.joint_axes[j]
            o = F[:, j + 1, :3, 3]
            if self.joint_prismatic[j]:
                J[:, :3, j] = z
            else:
                J[:, :3, j] = np.cross(z, p - o)
                J[:, 3:, j] = z
        return J, T

    def within_limits(self, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(q)
        return np.all((q >= self.lower - 1e-12) & (q <= self.upper + 1e-12), axis=1)


def _attach(F: np.ndarray, frames: list[int], offsets: list[np.ndarray]) -> np.ndarray:
    """Poses (N, L, 4, 4) of rigid attachments: frame F[:, frames[l]] times offsets[l].

    One (N,4,4) @ (4,4) product per attachment runs as a single BLAS call, which is far
    faster than numpy's broadcast matmul over many tiny 4x4 blocks.
    """
    out = np.empty((F.shape[0], len(frames), 4, 4))
    for k, (f, off) in enumerate(zip(frames, offsets)):
        out[:, k] = F[:, f] if np.array_equal(off, np.eye(4)) else _times(F[:, f], off)
    return out


def _times(A: np.ndarray, M: np.ndarray) -> np.ndarray:
    """A (N,4,4) @ M (4,4) as one (4N,4) x (4,4) GEMM."""
    n = A.shape[0]
    return (np.ascontiguousarray(A).reshape(n * 4, 4) @ M).reshape(n, 4, 4)


def load_robot(urdf_path: Path, tool_link: str = "tool0", base_pose: np.ndarray | None = None,
               fixed_joints: dict[str, float] | None = None, fixed_state: str | None = None) -> Robot:
    """Read a URDF into a `Robot`: the actuated joints from the root to `tool_link` are planned for, every other
    actuated joint is held (see slrs.model.urdf.held_values), planar and floating joints stay at their zero pose."""
    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise RobotError(f"URDF not found: {urdf_path}")
    raw = urdf_bytes(urdf_path)
    robot = read_urdf(urdf_path, raw)
    base_dir = urdf_path.parent
    links = {link.name: link for link in robot.links}
    joints = robot.joints
    parent_of: dict[str, yourdfpy.Joint] = {}
    children: dict[str, list[str]] = {}
    for j in joints:
        if j.child in parent_of:
            raise RobotError(f"{urdf_path}: kinematic loop: link {j.child!r} is the child of both "
                             f"joint {parent_of[j.child].name!r} and joint {j.name!r}")
        parent_of[j.child] = j
        children.setdefault(j.parent, []).append(j.child)
    if tool_link not in links:
        raise RobotError(f"{urdf_path}: tool link {tool_link!r} not found; links: {', '.join(links)}")
    chain = kinematic_chain(urdf_path, tool_link, parent_of)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise RobotError(f"{urdf_path}: expected one root link, found {roots}")
    chain_joints = {parent_of[c].name for c in chain[1:]}
    held = held_values(urdf_path, joints, chain_joints, dict(fixed_joints or {}), fixed_state)
    # Walk the chain; frame index increments after each actuated joint.
    names, lower, upper, fixed, axes, prismatic = [], [], [], [], [], []
    frame_of: dict[str, int] = {chain[0]: 0}
    offset_of: dict[str, np.ndarray] = {chain[0]: np.eye(4)}
    acc = np.eye(4)
    for child in chain[1:]:
        j = parent_of[child]
        T = origin_matrix(j.origin)
        if j.type in ACTUATED:
            names.append(j.name)
            lo, hi = joint_limits(j)
            lower.append(lo)
            upper.append(hi)
            fixed.append(acc @ T)
            axes.append(joint_axis(urdf_path, j))
            prismatic.append(j.type == "prismatic")
            acc = np.eye(4)
            frame_of[child] = len(names)
            offset_of[child] = np.eye(4)
        else:
            acc = acc @ T
            frame_of[child] = len(names)
            offset_of[child] = acc.copy()
    if len(names) == 0:
        raise RobotError(f"{urdf_path}: no actuated joints between {chain[0]!r} and {tool_link!r}")
    # Links hanging off the chain move rigidly with it, their joints at the values they are held at.
    stack = list(chain)
    while stack:
        parent = stack.pop()
        for c in children.get(parent, []):
            if c in frame_of:
                continue
            j = parent_of[c]
            frame_of[c] = frame_of[parent]
            moved = joint_motion(urdf_path, j, held.get(j.name, 0.0))
            offset_of[c] = offset_of[parent] @ origin_matrix(j.origin) @ moved
            stack.append(c)
    link_names = list(frame_of)
    bodies = []
    for lname in link_names:
        meshes = []
        where = f"{urdf_path}: link {lname!r}"
        for col in links[lname].collisions:
            m = geometry_mesh(col.geometry, base_dir, where)
            m.apply_transform(origin_matrix(col.origin))
            meshes.append(m)
        if not meshes:
            continue
        mesh = cast(trimesh.Trimesh, trimesh.util.concatenate(meshes)) if len(meshes) > 1 else meshes[0]
        if sum(len(m.faces) for m in meshes) > MAX_FACES:
            raise RobotError(f"{where}: {len(mesh.faces)} collision triangles in all (at most {MAX_FACES}); "
                             f"give the link simplified collision meshes")
        centre, rot, half = oriented_box(mesh)
        bodies.append(Body(lname, frame_of[lname], offset_of[lname], mesh, centre, rot, half))
    digest = hashlib.sha256(raw)
    for b in bodies:
        digest.update(np.ascontiguousarray(b.mesh.vertices).tobytes())
    if held:  # where the held links stand is part of the robot's geometry
        digest.update(repr(sorted(held.items())).encode())
    return Robot(
        urdf_path=urdf_path,
        name=robot.name,
        joint_names=names,
        lower=np.array(lower),
        upper=np.array(upper),
        base_pose=np.eye(4) if base_pose is None else np.asarray(base_pose, dtype=float),
        joint_fixed=np.stack(fixed),
        joint_axes=np.stack(axes),
        joint_prismatic=np.array(prismatic),
        link_names=link_names,
        link_frame=np.array([frame_of[name] for name in link_names]),
        link_offset=np.stack([offset_of[name] for name in link_names]),
        bodies=bodies,
        tool_link=tool_link,
        file_digest=digest.hexdigest(),
        held_joints=held,
    )

