"""Plan files: round trip, an independent fcl replay, the built-in checker, and `slrs plan`."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from slrs.cli import main
from slrs.model.plan_format import PlanFileError, load_plan, parse_plan
from slrs.rearrange.events import Solved
from slrs.rearrange.plan_file import plan_to_dict, save_plan
from slrs.rearrange.problem import problem_from_names
from slrs.rearrange.solver import Solver
from slrs.validity.plan_check import check_plan
from tests.independent import ReferenceArm, plan_replay


@pytest.fixture(scope="module")
def solved(ws, spite):
    problem = problem_from_names(ws, ["r1c2", "r0c2", "r1c4"], ["r0c2", "r2c2", "r0c0"])
    end = Solver(ws, problem, "slrs", math.inf, seed=1, spite=spite, max_expansions=30,
                 strategy="random").run()  # (needs 5)
    assert isinstance(end, Solved), end
    return end


def test_plan_file_round_trips_and_replays_collision_free_independently(ws, solved, tmp_path) -> None:
    path = save_plan(tmp_path / "plan.json", ws, solved.plan, solved.stats)
    plan = load_plan(path)
    data = json.loads(path.read_text())
    assert len(plan.actions) == solved.stats.plan_length >= 4  # non-monotone: a buffer visit
    assert plan.model_dump(by_alias=True)["actions"][0]["from"] == data["actions"][0]["from"]
    assert check_plan(plan) == []
    assert plan_replay(data) == []
    # The held object's pose in the gripper frame puts it on its placements at both ends of each transfer.
    arm = ReferenceArm(data["robot"]["urdf"], np.array(data["robot"]["base_pose"]), data["robot"]["joint_names"])
    res = data["resolution"]
    for act in data["actions"]:
        kinds = [m["kind"] for m in act["motions"]]
        assert kinds == ["transit", "transfer", "retreat"]
        transfer = act["motions"][1]
        for q, pose in ((transfer["path"][0], act["from_pose"]), (transfer["path"][-1], act["to_pose"])):
            arm.urdf.update_cfg(dict(zip(data["robot"]["joint_names"], q)))
            T = (np.array(data["robot"]["base_pose"]) @ arm.urdf.get_transform("tool0")
                 @ np.array(transfer["tool_T_object"]))
            assert np.linalg.norm(T[:3, 3] - np.array(pose)[:3, 3]) < 1e-3
        for m in act["motions"]:
            P = np.array(m["path"])
            assert len(P) == 1 or np.abs(np.diff(P, axis=0)).max() <= res + 1e-9


def test_both_checkers_catch_a_corrupted_plan(ws, solved) -> None:
    data = plan_to_dict(ws, solved.plan, solved.stats)
    # Another object already stands where the first action puts its object down.
    bad = copy.deepcopy(data)
    first = bad["actions"][0]
    other = next(o for o in bad["objects"] if o["name"] != first["object"])
    other["start_pose"] = first["to_pose"]
    assert any("is not free" in e for e in check_plan(parse_plan(bad)))
    assert plan_replay(bad, first=True)
    # Dropping waypoints breaks the density guarantee.
    sparse = copy.deepcopy(data)
    m = sparse["actions"][0]["motions"][0]
    m["path"] = m["path"][::3] + [m["path"][-1]]
    assert any("rad apart" in e for e in check_plan(parse_plan(sparse)))


def test_unreadable_plan_files_name_the_problem(tmp_path) -> None:
    p = tmp_path / "p.json"
    p.write_text("{not json")
    with pytest.raises(PlanFileError, match="not valid JSON"):
        load_plan(p)
    p.write_text(json.dumps({"format": "slrs-plan", "version": 1}))
    with pytest.raises(PlanFileError, match=r"p.json: field scene"):
        load_plan(p)
    with pytest.raises(PlanFileError, match="cannot read"):
        load_plan(tmp_path / "missing.json")


@pytest.mark.slow
def test_cli_plan_writes_a_checked_plan_and_reports_bad_input(ws, tmp_path, capsys) -> None:
    out = tmp_path / "cli.json"
    rc = main(["plan", "--strategy", "random", "--start", "r1c2", "r0c2", "--goal", "r0c0", "r0c5",
               "--algorithm", "lrs",
               "--out", str(out), "--json", "--budget", "1e6", "--max-expansions", "20"])  # needs 2
    rec = json.loads(capsys.readouterr().out)
    assert rc == 0 and rec["solved"] and rec["stats"]["plan_length"] == 2
    assert [a["object"] for a in rec["actions"]] == ["green", "red"]
    assert check_plan(load_plan(out)) == []
    rc = main(["plan", "--strategy", "random", "--start", "r0c1", "--goal", "r2c0"])
    err = capsys.readouterr().err
    assert rc == 2 and "r2c0" in err and "excluded" in err and err.count("\n") == 1
    rc = main(["plan", "--start", "r0c1"])
    assert rc == 2 and "--start and --goal" in capsys.readouterr().err
    rc = main(["plan", "--strategy", "random", "--seed", "3", "--algorithm", "lrs", "--budget", "0.0001"])
    assert rc == 1 and "no plan within budget" in capsys.readouterr().out
    rc = main(["plan", "--strategy", "random", "--seed", "3", "--algorithm", "lrs", "--budget", "1e6",
               "--max-expansions", "1", "--json"])
    rec = json.loads(capsys.readouterr().out)
    assert rc == 1 and not rec["solved"] and rec["reason"] == "no plan within budget"
    assert rec["stats"]["expansions"] == 2  # the search stops once it has passed the bound


def test_version_3_carries_what_an_independent_checker_needs(ws, solved, tmp_path) -> None:
    path = save_plan(tmp_path / "sub" / "plan.json", ws, solved.plan, solved.stats)
    data = json.loads(path.read_text())
    r = data["robot"]
    assert data["version"] == 3 and data["safety_margin"] == ws.scene.planner.safety_margin > 0
    assert r["urdf"].startswith("package://") and len(r["urdf_sha256"]) == 64
    assert np.allclose(r["home"], ws.home) and data["actions"][0]["motions"][0]["path"][0] == r["home"]
    assert ["base_link", "shoulder_link"] in r["exempt_pairs"]  # adjacent links never checked
    assert data["support_surfaces"] == ["board"]
    for o in data["objects"]:
        T = np.array(o["start_pose"])
        assert abs(np.arctan2(T[1, 0], T[0, 0]) - o["start_yaw"]) < 1e-12
    assert check_plan(load_plan(path)) == []
    # The replay refuses a URDF that is not the one the plan was made with.
    data["robot"]["urdf_sha256"] = "0" * 64
    assert any("sha256 differs" in e for e in check_plan(parse_plan(data)))
    # Older versions still load and replay (version 2: no home, margin, exemptions or supports).
    old = json.loads(path.read_text())
    old["version"] = 2
    for k in ("safety_margin", "support_surfaces"):
        del old[k]
    for k in ("home", "urdf_sha256", "exempt_pairs"):
        del old["robot"][k]
    assert check_plan(parse_plan(old)) == []
    old["version"] = 3
    with pytest.raises(PlanFileError, match="version 3 needs robot.home"):
        parse_plan(old)


def test_check_plan_rejects_non_finite_and_malformed_values_in_one_line(ws, solved) -> None:
    data = plan_to_dict(ws, solved.plan, solved.stats)
    cases = [
        (("actions", 0, "motions", 0, "path", 2, 1), float("nan"), "finite number"),
        (("actions", 0, "motions", 1, "tool_T_object", 0, 3), float("inf"), "finite number"),
        (("objects", 0, "start_pose", 0, 3), float("-inf"), "finite number"),
        (("robot", "home", 0), float("nan"), "finite number"),
        (("safety_margin",), float("nan"), "finite number"),
        (("resolution",), -0.05, "greater than 0"),
        (("actions", 0, "motions", 0, "path", 1), [0.1, 0.2], "2 joint values for 6 joints"),
        (("robot", "exempt_pairs", 0), ["base_link"], "at least 2 items"),
        (("objects", 0, "shape"), "cylinder", "valid dictionary"),
    ]
    for where, value, msg in cases:
        bad = copy.deepcopy(data)
        at = bad
        for k in where[:-1]:
            at = at[k]
        at[where[-1]] = value
        with pytest.raises(PlanFileError) as e:
            parse_plan(json.loads(json.dumps(bad)), "p.json")
        text = str(e.value)
        assert msg in text and text.startswith("p.json: field ") and "\n" not in text, (where, text)
    with pytest.raises(PlanFileError, match="valid dictionary"):
        parse_plan([data], "p.json")  # type: ignore[arg-type]


def test_check_plan_checks_the_motion_between_waypoints(ws, solved) -> None:
    """A probe box where the gripper passes halfway along a swing from home: the waypoints (home and the
    end of the swing) are free, the motion between them is not, and check_plan says so."""
    from slrs.validity.collision import CollisionChecker

    data = plan_to_dict(ws, solved.plan, solved.stats)
    robot, home = ws.robot, ws.home
    k = ws.checker.body_names.index("ee_link")
    found = None
    for swing in (0.05, 0.07, 0.09, 0.12, 0.15, 0.2):
        d = np.zeros(robot.dof)
        d[0] = swing
        T = robot.body_poses((home + d)[None])[0, k]
        centre = T[:3, :3] @ robot.bodies[k].obb_centre + T[:3, 3]
        pose = np.eye(4)
        pose[:3, 3] = centre
        probe = {"name": "probe", "size": [0.004, 0.004, 0.004], "pose": pose.tolist()}
        from slrs.geometry.shapes import Box, Placed

        chk = CollisionChecker(robot, [Placed(Box((0.004, 0.004, 0.004)), pose, "probe")], ws.scene.shapes[0])
        if chk.configs_free(np.stack([home, home + 2 * d])).all() and not chk.configs_free((home + d)[None])[0]:
            found = (probe, home + 2 * d)
            break
    assert found is not None
    probe, far = found
    bad = copy.deepcopy(data)
    bad["static_boxes"].append(probe)
    bad["resolution"] = 0.5  # so the long step itself is allowed
    first = bad["actions"][0]["motions"][0]
    first["path"] = [home.tolist(), far.tolist()] + first["path"]
    errors = check_plan(parse_plan(bad))
    assert any("transit is not free between waypoints 0 and 1" in e for e in errors), errors


def test_joint_trajectory_export(ws, solved, tmp_path) -> None:
    from slrs.rearrange.plan_file import plan_trajectory

    data = plan_to_dict(ws, solved.plan, solved.stats)
    traj = plan_trajectory(data, joint_speed=0.5)
    assert traj["joint_names"] == list(ws.robot.joint_names)
    pts = traj["points"]
    n = sum(len(m["path"]) for a in data["actions"] for m in a["motions"]) - (len(traj["motions"]) - 1)
    assert len(pts) == n and pts[0]["positions"] == data["robot"]["home"]
    t = [p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in pts]
    steps = np.abs(np.diff([p["positions"] for p in pts], axis=0)).max(axis=1)
    assert np.all(np.diff(t) >= steps / 0.5 - 1e-6) and t[0] == 0.0
    assert traj["motions"][0]["kind"] == "transit" and traj["motions"][-1]["last_point"] == len(pts) - 1
    out = tmp_path / "traj.json"
    rc = main(["plan", "--strategy", "random", "--start", "r1c2", "r0c2", "--goal", "r0c0", "r0c5",
               "--algorithm", "lrs",
               "--trajectory", str(out), "--joint-speed", "1.5", "--budget", "1e6", "--max-expansions", "20"])
    assert rc == 0 and json.loads(out.read_text())["joint_names"] == list(ws.robot.joint_names)
    try:
        rc = main(["plan", "--trajectory", str(out), "--joint-speed", "nan"])
    except SystemExit as e:  # argparse's usage error
        rc = e.code
    assert rc == 2
