"""Draw static/tool_frame.png (docs/static links static/): the tool frame convention on the bundled UR5's
gripper and on the Kinova's Robotiq 2F-85, from their URDFs' collision meshes.

    python static/tool_frame.py   (needs matplotlib)
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from slrs.grasping.grasps import grasp_point_offset  # noqa: E402
from slrs.model.scene import load_scene  # noqa: E402
from slrs.workspace import robot_for  # noqa: E402

GRIPPERS = [("shelf_3x6", "UR5 (bundled box gripper), tool_link tool0", ("tool0",)),
            ("kinova_gen3_robotiq", "Kinova Gen3 + Robotiq 2F-85, tool_link end_effector_link", ("robotiq",))]


def draw(ax, scene_name: str, title: str, keep: tuple[str, ...]) -> None:
    scene = load_scene(ROOT / "scenes" / f"{scene_name}.toml")
    robot = robot_for(scene)
    q = np.zeros((1, robot.dof))
    tool_inv = np.linalg.inv(robot.tool_pose(q)[0])
    poses = robot.body_poses(q)[0]
    pts = []
    for b, T in zip(robot.bodies, poses):
        if not any(k in b.link for k in keep):
            continue
        M = tool_inv @ T
        v = b.mesh.vertices @ M[:3, :3].T + M[:3, 3]
        ax.add_collection3d(Poly3DCollection(v[b.mesh.faces], facecolor=(0.7, 0.72, 0.78, 0.35),
                                             edgecolor=(0.3, 0.3, 0.35, 0.08), linewidth=0.2))
        pts.append(v)
    rs = scene.spec.robot
    G = grasp_point_offset(rs)
    p = G[:3, 3]
    tips = []
    for k, (label, color) in enumerate([("closing (x)", "tab:red"), ("up (y)", "tab:green"),
                                        ("approach (z)", "tab:blue")]):
        d = G[:3, k] * (max(0.06, 1.3 * rs.grasp_offset) if k == 2 else 0.05)
        tips.append(d)
        ax.quiver(0, 0, 0, *d, color=color, linewidth=2.0, arrow_length_ratio=0.15)
        ax.text(*(d * 1.15), label, color=color, fontsize=8)
    ax.scatter(*p, color="black", s=18)
    ax.text(*(p + np.array([0.0, 0.012, 0.0])), f"grasp point\n(grasp_offset {rs.grasp_offset:.2f} m)", fontsize=7)
    half = rs.finger_opening / 2.0
    a, b = p - G[:3, 0] * half, p + G[:3, 0] * half
    ax.plot(*np.stack([a, b]).T, color="tab:orange", linewidth=2.0)
    ax.text(*(b + np.array([0.005, 0.0, 0.008])), f"finger_opening\n{rs.finger_opening * 1000:.0f} mm", fontsize=7,
            color="tab:orange")
    allp = np.concatenate(pts + [np.zeros((1, 3)), np.array(tips) * 1.1])
    c, r = (allp.max(0) + allp.min(0)) / 2, (allp.max(0) - allp.min(0)).max() / 2 + 0.01
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-58)
    ax.set_xlabel("tool x (m)", fontsize=7)
    ax.set_ylabel("tool y (m)", fontsize=7)
    ax.set_zlabel("tool z (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title(title, fontsize=9)


def main() -> None:
    fig = plt.figure(figsize=(11, 5.2), dpi=110)
    for k, (scene, title, keep) in enumerate(GRIPPERS):
        draw(fig.add_subplot(1, 2, k + 1, projection="3d"), scene, title, keep)
    fig.suptitle("The tool frame convention: approach along tool z, fingers close along tool x "
                 "(robot.approach_axis, robot.closing_axis)", fontsize=10)
    fig.tight_layout()
    fig.savefig(Path(__file__).with_suffix(".png"))


if __name__ == "__main__":
    main()
