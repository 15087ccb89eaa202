"""Scene files the tests write: a small MoveIt scene with objects of mixed shapes (library and workbench tests)."""

from __future__ import annotations

from pathlib import Path

import tomli_w
import yaml

HALF_TURN_Z = {"x": 0.0, "y": 0.0, "z": 1.0, "w": 0.0}  # 180 degrees about z


def _pose(xyz, q=None) -> dict:
    return {"position": dict(zip("xyz", xyz)), "orientation": q or {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def planning_scene() -> dict:
    """A moveit_msgs/PlanningScene as MoveIt writes it: ids, object poses, primitives with their poses, a mesh."""
    tetra = {"vertices": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.04, "y": 0.0, "z": 0.0},
                          {"x": 0.0, "y": 0.04, "z": 0.0}, {"x": 0.0, "y": 0.0, "z": 0.04}],
             "triangles": [{"vertex_indices": t} for t in ([0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3])]}
    return {
        "name": "lab",
        "robot_state": {"joint_state": {"name": [], "position": []}},
        "world": {"collision_objects": [
            # A bottle on the board's back right corner: object pose + a primitive pose above it.
            {"header": {"frame_id": "world"}, "id": "bottle", "pose": _pose([0.72, -0.25, 0.25]),
             "primitives": [{"type": 3, "dimensions": [0.16, 0.02]}], "primitive_poses": [_pose([0.0, 0.0, 0.08])],
             "operation": 0},
            # A wall behind the shelf, and a ball beside it (names as strings, no object pose).
            {"header": {"frame_id": "world"}, "id": "backdrop",
             "primitives": [{"type": "box", "dimensions": [0.02, 0.9, 0.6]}, {"type": "SPHERE", "dimensions": [0.05]}],
             "primitive_poses": [_pose([0.9, 0.0, 0.5]), _pose([0.6, 0.55, 0.6])]},
            # A small mesh on the board's back left, turned half around.
            {"header": {"frame_id": "world"}, "id": "rock", "pose": _pose([0.72, 0.26, 0.25], HALF_TURN_Z),
             "meshes": [tetra], "mesh_poses": [_pose([0.0, 0.0, 0.0])]},
        ]},
    }


def small_scene(tmp: Path) -> Path:
    """A 2 x 3 grid on the default shelf with a tall cylinder, a short one and a box; obstacles from MoveIt."""
    (tmp / "lab.scene.yaml").write_text(yaml.safe_dump(planning_scene()))
    scene = {
        "name": "moveit_mixed",
        "robot": {"home": [0.0, -2.2, 2.4, -0.2, 1.5708, 0.0],
                  "sample_lower": [-2.0, -3.1416, -3.1416, -3.1416, -3.1416, -1.5708],
                  "sample_upper": [2.0, 0.0, 3.1416, 3.1416, 3.1416, 1.5708]},
        "shelf": {},  # a scene with obstacles has a generated shelf only when it asks for one
        "grid": {"rows": 2, "cols": 3, "row_spacing": 0.10, "col_spacing": 0.12, "front_margin": 0.08},
        "objects": {"names": ["tall", "short", "crate"], "shapes": ["default", "short", "crate"],
                    "start": ["r0c0", "r1c1", "r0c2"], "goal": ["r1c1", "r0c2", "r0c0"]},
        "shapes": {"short": {"type": "cylinder", "radius": 0.015, "height": 0.09},
                   "crate": {"type": "box", "size": [0.04, 0.04, 0.1]}},
        "moveit": {"file": "lab.scene.yaml"},
        "planner": {"samples": 400, "grasp_yaws_deg": [-15.0, 0.0, 15.0], "ik_seeds": 24},
    }
    path = tmp / "moveit_mixed.toml"
    path.write_text(tomli_w.dumps(scene))
    return path
