"""Motion post-processing: shorter motions, every new piece proven free, the approaches kept, deterministic."""

from __future__ import annotations

import numpy as np
import pytest

from slrs.model.plan_format import parse_plan
from slrs.rearrange.events import Solved
from slrs.rearrange.motion import RETREAT, TRANSFER, TRANSIT, dense_path, verify_actions
from slrs.rearrange.plan_file import plan_to_dict
from slrs.rearrange.postprocess import (
    SMOOTH_TURN,
    _turns,
    corners,
    partial_shortcuts,
    path_length,
    reduce_vertices,
    smooth,
    straight_bound,
)
from slrs.rearrange.problem import random_problem
from slrs.rearrange.solver import Solver
from slrs.validity.plan_check import check_plan


class _Always:
    """A stand-in for the continuous-time check that answers `free` for every segment, counting them."""

    def __init__(self, free: bool) -> None:
        self.free, self.checks = free, 0

    def __call__(self, Qa: np.ndarray, Qb: np.ndarray) -> np.ndarray:
        self.checks += len(np.atleast_2d(Qa))
        return np.full(len(np.atleast_2d(Qa)), self.free)


ZIGZAG = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0], [4.0, 0.0]])


def test_corners_drop_waypoints_on_straight_lines() -> None:
    dense = dense_path(ZIGZAG, 0.1)
    np.testing.assert_allclose(corners(dense), ZIGZAG)


def test_nothing_replaces_a_piece_the_check_does_not_prove_free() -> None:
    never = _Always(False)
    np.testing.assert_array_equal(reduce_vertices(ZIGZAG, never), ZIGZAG)  # type: ignore[arg-type]
    np.testing.assert_array_equal(smooth(ZIGZAG, never), ZIGZAG)  # type: ignore[arg-type]
    assert never.checks > 0


def test_partial_shortcuts_straighten_some_joints_only_where_free() -> None:
    # A path that wraps in joint 1 only: straightening joint 1 between two points shortens it.
    t = np.linspace(0.0, 1.0, 9)
    wrap = np.stack([t, np.sin(np.pi * t) * 0.5, np.zeros_like(t)], axis=1)
    never = _Always(False)
    np.testing.assert_array_equal(partial_shortcuts(wrap, never, np.random.default_rng(0)), wrap)  # type: ignore[arg-type]
    assert never.checks > 0
    always = _Always(True)
    out = partial_shortcuts(wrap, always, np.random.default_rng(0), batches=10)  # type: ignore[arg-type]
    assert path_length(out) < path_length(wrap) - 0.05
    np.testing.assert_array_equal(out[[0, -1]], wrap[[0, -1]])
    np.testing.assert_array_equal(out[:, 2], 0.0)  # no joint leaves the course both ends share


def test_smoothing_cuts_every_corner_it_may_until_it_turns_less_than_the_stop_threshold() -> None:
    always = _Always(True)
    cut = smooth(ZIGZAG, always)  # type: ignore[arg-type]
    assert np.all(_turns(cut) <= SMOOTH_TURN)  # 90-degree corners, halved at every round
    assert path_length(cut) < path_length(ZIGZAG)
    # Where only small cuts are free (a check that refuses chords farther than 0.2 from the corner), they are used.
    def near(Qa: np.ndarray, Qb: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.atleast_2d(Qa) - np.atleast_2d(Qb), axis=1) < 0.2
    small = smooth(ZIGZAG, near, rounds=1)  # type: ignore[arg-type]
    assert len(small) == len(ZIGZAG) + 3 and path_length(small) < path_length(ZIGZAG)


def test_free_shortcuts_and_cuts_shorten_the_path() -> None:
    always = _Always(True)
    np.testing.assert_array_equal(reduce_vertices(ZIGZAG, always), ZIGZAG[[0, -1]])  # type: ignore[arg-type]
    cut = smooth(ZIGZAG, always, rounds=2)  # type: ignore[arg-type]
    assert path_length(cut) < path_length(ZIGZAG)
    np.testing.assert_array_equal(cut[[0, -1]], ZIGZAG[[0, -1]])  # the ends stay


@pytest.fixture(scope="module")
def solved_pair(ws, spite):
    """One problem solved with and without post-processing (the same search: the seed decides it)."""
    problem = random_problem(ws, 3, 3)
    ends = []
    for post in (False, True):
        end = Solver(ws, problem, "slrs", 600.0, seed=3, spite=spite.fresh(), max_expansions=2000,
                     postprocess=post, strategy="random").run()
        assert isinstance(end, Solved), end.reason
        ends.append(end)
    return problem, ends[0], ends[1]


def test_post_processed_motions_are_shorter_and_re_check_free(ws, solved_pair) -> None:
    problem, raw, post = solved_pair
    s = post.stats
    assert s.postprocessed and not raw.stats.postprocessed
    # its cost is reported apart: segments checked by the pass (a count), none when the pass is off
    assert s.postprocess_checks > 0 and raw.stats.postprocess_checks == 0 and raw.stats.postprocess_s == 0.0
    # ... and they include the new segments' checks, not only the final re-check's
    before = ws.motion.checks
    assert not verify_actions(ws, problem, post.plan.actions)
    assert s.postprocess_checks > 2 * (ws.motion.checks - before)
    raw_len = sum(path_length(m.path) for a in raw.plan.actions for m in a.motions)
    assert s.raw_motion_length == pytest.approx(raw_len)
    assert s.motion_length == pytest.approx(sum(path_length(m.path) for a in post.plan.actions for m in a.motions))
    assert s.motion_length <= s.shortcut_motion_length + 1e-9 <= s.raw_motion_length + 2e-9
    assert s.motion_length < 0.9 * raw_len
    # No motion beats its straight-line bound (grasp approaches, and straight between the pre-grasps).
    for a, b in zip(raw.plan.actions, post.plan.actions):
        for m, n in zip(a.motions, b.motions):
            assert straight_bound(ws, m) <= path_length(n.path) + 1e-9 <= path_length(m.path) + 2e-9
    # The search is the same: its counts do not see the pass.
    assert (s.plan_length, s.motion_validations, s.expansions) == (raw.stats.plan_length,
                                                                   raw.stats.motion_validations,
                                                                   raw.stats.expansions)
    assert verify_actions(ws, problem, post.plan.actions) == []
    assert check_plan(parse_plan(plan_to_dict(ws, post.plan, s))) == []


def test_the_raw_path_stays_and_the_grasp_approaches_are_kept(ws, solved_pair) -> None:
    _, raw, post = solved_pair
    rm = ws.roadmap
    for a, b in zip(raw.plan.actions, post.plan.actions):
        for m, n in zip(a.motions, b.motions):
            assert m.raw_path is None
            np.testing.assert_array_equal(n.raw_path, m.path)
            np.testing.assert_array_equal(m.path, dense_path(rm.nodes[m.nodes], rm.resolution))
            np.testing.assert_array_equal(n.path[[0, -1]], m.path[[0, -1]])
            if n.kind in (TRANSIT, TRANSFER):  # straight in to the grasp from its pre-grasp
                pre = rm.nodes[m.nodes[-2]]
                tail = n.path[-len(dense_path(rm.nodes[m.nodes[-2:]], rm.resolution)):]
                np.testing.assert_allclose(tail[0], pre)
            if n.kind == TRANSFER:  # straight out of the grasp to its pre-grasp
                head = dense_path(rm.nodes[m.nodes[:2]], rm.resolution)
                np.testing.assert_allclose(n.path[:len(head)], head)
            if n.kind == RETREAT:
                np.testing.assert_array_equal(n.path, m.path)


def test_post_processing_is_deterministic(ws, spite, solved_pair) -> None:
    problem, _, post = solved_pair
    again = Solver(ws, problem, "slrs", 600.0, seed=3, spite=spite.fresh(), max_expansions=2000,
                   strategy="random").run()
    assert isinstance(again, Solved)
    for a, b in zip(post.plan.actions, again.plan.actions):
        for m, n in zip(a.motions, b.motions):
            np.testing.assert_array_equal(m.path, n.path)
    assert again.stats.postprocess_checks == post.stats.postprocess_checks


def _times(traj: dict) -> np.ndarray:
    return np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in traj["points"]])


def test_the_written_trajectory_stays_within_the_limits_by_finite_differences(ws, solved_pair, tmp_path) -> None:
    """`slrs plan --trajectory`'s timing, written and read back: positions, velocities and accelerations at
    every point, at rest at both ends of every motion, and by finite differences of the positions never faster
    or harder than the limits (the limits chosen low, so that they bind)."""
    import json

    from slrs.rearrange.plan_file import save_trajectory
    from slrs.rearrange.timing import arm_limits, check_trajectory, checked_trajectory

    _, _, post = solved_pair
    vmax, amax = arm_limits(ws, joint_speed=1.0, acceleration=2.0)
    assert np.all(vmax == 1.0) and np.all(amax == 2.0)
    data = plan_to_dict(ws, post.plan, post.stats)
    made, errors = checked_trajectory(ws, post.plan, data, vmax, amax)
    assert errors == [] and check_trajectory(ws, post.plan, made) == []
    traj = json.loads(save_trajectory(tmp_path / "traj.json", made).read_text())
    t = _times(traj)
    Q = np.array([p["positions"] for p in traj["points"]])
    V = np.array([p["velocities"] for p in traj["points"]])
    A = np.array([p["accelerations"] for p in traj["points"]])
    assert Q.shape == V.shape == A.shape == (len(t), ws.robot.dof)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert traj["duration"] == pytest.approx(t[-1], abs=1e-6)
    np.testing.assert_allclose(Q[0], data["robot"]["home"])
    for m in traj["motions"]:
        assert np.all(V[m["last_point"]] == 0.0)  # at rest where every motion ends (grasps, pre-grasps)
    dt = np.diff(t)[:, None]
    fd_v = np.diff(Q, axis=0) / dt
    assert np.all(np.abs(fd_v) <= vmax * (1 + 1e-6) + 1e-9)
    assert np.all(np.abs(V) <= vmax * (1 + 1e-6))
    fd_a = np.diff(V, axis=0) / dt
    assert np.all(np.abs(fd_a) <= amax * (1 + 1e-6) + 1e-9)
    h1, h2 = dt[:-1], dt[1:]  # second differences of the positions (the steps may differ where pieces meet)
    fd2 = 2 * ((Q[2:] - Q[1:-1]) / h2 - (Q[1:-1] - Q[:-2]) / h1) / (h1 + h2)
    assert np.all(np.abs(fd2) <= amax * (1 + 1e-6) + 1e-9)
    # The velocities written are the positions' derivative (their finite differences agree, to the step).
    assert np.max(np.abs(fd_v - (V[1:] + V[:-1]) / 2)) < 0.05
    # Against constant speed at the same velocity limit (no acceleration limit at all), time is added.
    from slrs.rearrange.timing import constant_speed_duration

    assert traj["duration"] > constant_speed_duration(data, vmax)


def test_old_trajectory_readers_still_find_their_keys(ws, solved_pair) -> None:
    from slrs.rearrange.plan_file import plan_trajectory
    from slrs.rearrange.timing import arm_limits, timed_trajectory

    _, _, post = solved_pair
    data = plan_to_dict(ws, post.plan, post.stats)
    old, new = plan_trajectory(data), timed_trajectory(data, *arm_limits(ws))
    assert set(old) <= set(new) and set(old["points"][0]) <= set(new["points"][0])
    assert set(old["motions"][0]) <= set(new["motions"][0])
    assert new["points"][-1]["positions"] == old["points"][-1]["positions"]
