"""Plan files: round trip, an independent fcl replay, the built-in checker, and `slrs plan`."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from slrs.cli import main
from slrs.rearrange.events import Solved
from slrs.rearrange.plan_file import (
    PlanFileError,
    check_plan,
    load_plan,
    parse_plan,
    plan_to_dict,
    save_plan,
)
from slrs.rearrange.problem import problem_from_names
from slrs.rearrange.solver import Solver
from tests.independent import ReferenceArm, plan_replay


@pytest.fixture(scope="module")
def solved(ws):
    from slrs.spite.labels import Spite

    problem = problem_from_names(ws, ["r1c2", "r0c2", "r1c4"], ["r0c2", "r2c2", "r0c0"])
    end = Solver(ws, problem, "slrs", spite=Spite.build(ws), seed=1).run()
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
    assert any("collides" in e for e in check_plan(parse_plan(bad)))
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


def test_cli_plan_writes_a_checked_plan_and_reports_bad_input(ws, tmp_path, capsys) -> None:
    out = tmp_path / "cli.json"
    rc = main(["plan", "--start", "r1c2", "r0c2", "--goal", "r0c0", "r0c5", "--algorithm", "lrs",
               "--out", str(out), "--json"])
    rec = json.loads(capsys.readouterr().out)
    assert rc == 0 and rec["solved"] and rec["stats"]["plan_length"] == 2
    assert [a["object"] for a in rec["actions"]] == ["green", "red"]
    assert check_plan(load_plan(out)) == []
    rc = main(["plan", "--start", "r0c1", "--goal", "r2c0"])
    err = capsys.readouterr().err
    assert rc == 2 and "r2c0" in err and "excluded" in err and err.count("\n") == 1
    rc = main(["plan", "--start", "r0c1"])
    assert rc == 2 and "--start and --goal" in capsys.readouterr().err
    rc = main(["plan", "--seed", "3", "--algorithm", "lrs", "--budget", "0.0001"])
    assert rc == 1 and "no plan within budget" in capsys.readouterr().out
