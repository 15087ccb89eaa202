"""LRS and sLRS on instances whose answer is known, and the shape of the event stream."""

from __future__ import annotations

import math

import pytest

from slrs.core.errors import SlrsError
from slrs.rearrange.events import (
    NO_PLAN,
    ActionValidated,
    CandidatePlan,
    Expanded,
    Failed,
    FailureKind,
    Perturbation,
    ReachabilityPruned,
    Solved,
    Weighted,
)
from slrs.rearrange.motion import verify_actions
from slrs.rearrange.problem import problem_from_names, random_problem
from slrs.rearrange.solver import Solver


def solve(ws, spite, problem, algorithm, **kw):
    """Run a query to its end under a work bound, not seconds, so its outcome does not depend on the machine's
    load (the queries here need at most 3 expansions)."""
    solver = Solver(ws, problem, algorithm, math.inf, spite=spite if algorithm == "slrs" else None,
                    max_expansions=30, **{"strategy": "random", **kw})
    events = list(solver.events())
    return solver, events


@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_monotone_instance_needs_the_blocker_moved_first(ws, spite, algorithm) -> None:
    # A on r1c2 is boxed in by B on r0c2; B must go first. Known answer: [B, A], no perturbation.
    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c0", "r0c5"], names=["A", "B"])
    solver, events = solve(ws, spite, problem, algorithm)
    end = events[-1]
    assert isinstance(end, Solved), end
    assert [a.obj for a in end.plan.actions] == [1, 0]
    assert end.stats.plan_length == 2 and end.stats.perturbations == 0 and end.stats.motion_prunes == 0
    pruned = [e for e in events if isinstance(e, ReachabilityPruned)]
    assert pruned and pruned[0].node.moved == 0 and pruned[0].node.parent == 0
    assert end.stats.reachability_prunes == len(pruned)
    assert verify_actions(ws, problem, end.plan.actions) == []


@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_non_monotone_instance_is_solved_through_a_perturbation(ws, spite, algorithm) -> None:
    # A (r1c2 -> r0c2) waits for B to leave r0c2; B (r0c2 -> r2c2) cannot be placed behind A.
    # Neither can move first, so an object has to visit a buffer: at least 3 actions.
    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c2", "r2c2"], names=["A", "B"])
    solver, events = solve(ws, spite, problem, algorithm, seed=4)
    end = events[-1]
    assert isinstance(end, Solved), end
    perturbs = [e for e in events if isinstance(e, Perturbation) and e.node is not None]
    assert end.stats.perturbations >= len(perturbs) >= 1
    assert end.stats.plan_length >= 3
    assert any(a.to_p not in problem.goal for a in end.plan.actions)  # something visited a buffer
    assert verify_actions(ws, problem, end.plan.actions) == []
    # Deterministic given the seed.
    _, again = solve(ws, spite, problem, algorithm, seed=4)
    assert [(a.obj, a.from_p, a.to_p) for a in again[-1].plan.actions] == \
        [(a.obj, a.from_p, a.to_p) for a in end.plan.actions]


def test_impossible_instance_ends_with_no_plan_within_budget(ws) -> None:
    # Every placement full and every goal taken by another object: no move is ever possible.
    names = [p.name for p in ws.scene.placements]
    problem = problem_from_names(ws, names, names[1:] + names[:1])
    solver = Solver(ws, problem, "lrs", budget_s=1.5, max_perturbations=10**9, strategy="random")
    end = solver.run()
    assert isinstance(end, Failed) and end.reason == NO_PLAN
    assert end.stats.perturbations > 0 and end.stats.reachability_prunes >= 16
    assert end.kind == FailureKind.BUDGET and not end.stats.solved  # it searched until its budget ran out


def test_a_tiny_budget_fails_cleanly_and_bad_arguments_are_refused(ws) -> None:
    problem = random_problem(ws, 3, 3)
    end = Solver(ws, problem, "lrs", budget_s=1e-4, strategy="random").run()
    assert isinstance(end, Failed) and end.reason == NO_PLAN and end.stats.algorithm == "lrs"
    with pytest.raises(SlrsError, match="unknown algorithm 'dfs'"):
        Solver(ws, problem, "dfs", strategy="random")
    with pytest.raises(SlrsError, match="budget must be positive"):
        Solver(ws, problem, "lrs", budget_s=0, strategy="random")


@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_event_stream_describes_a_consistent_tree(ws, spite, algorithm) -> None:
    problem = random_problem(ws, 3, 5)
    solver = Solver(ws, problem, algorithm, math.inf, 5, spite=spite if algorithm == "slrs" else None,
                    max_expansions=30, strategy="random")  # (needs 6)
    stream = solver.events()
    first = next(stream)  # can be driven one event at a time
    assert isinstance(first, Expanded) and first.node.id == 0 and first.node.parent is None
    events = [first, *stream]
    finals = [e for e in events if isinstance(e, (Solved, Failed))]
    assert finals == [events[-1]] and isinstance(events[-1], Solved)
    seen = {0}
    for e in events:
        node = getattr(e, "node", None)
        if node is None:
            continue
        if node.id not in seen:
            assert node.parent in seen and node.depth >= 1
            seen.add(node.id)
    tree = {n.id: n for n in solver.tree()}
    assert set(tree) == seen
    weights = [e for e in events if isinstance(e, Weighted)]
    if algorithm == "lrs":
        assert all(w.weight == 1.0 and w.path is None for w in weights)
    else:
        assert all(w.weight >= 1.0 and (w.likelihood == 0 or w.weight == pytest.approx(1 / w.likelihood))
                   for w in weights)
    stats = events[-1].stats
    assert stats.expansions == sum(isinstance(e, Expanded) for e in events)
    assert stats.candidates == sum(isinstance(e, CandidatePlan) for e in events)
    assert stats.plan_length == len(events[-1].plan.actions) >= 3
    validated = {e.node.id for e in events if isinstance(e, ActionValidated)}
    assert set(events[-1].plan.node_ids) - validated <= {n.id for n in tree.values() if n.status == "perturbation"}
    assert stats.motion_validations > 0 and stats.roadmap_queries > 0
    assert stats.total_s == pytest.approx(stats.search_s + stats.motion_s, abs=1e-6)


@pytest.mark.slow
def test_time_between_events_does_not_count_against_the_budget(ws) -> None:
    import time

    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c0", "r0c5"], names=["A", "B"])
    # A budget ample for this two-object problem even on a loaded machine; the pauses add up to more.
    solver = Solver(ws, problem, "lrs", budget_s=4.0, strategy="random")
    events, slept = [], 0.0
    t0 = time.perf_counter()
    for e in solver.events():
        events.append(e)
        during = solver.stats()
        time.sleep(0.6)  # a user stepping slowly: more than the whole budget in total
        slept += 0.6
        assert solver.stats().total_s == during.total_s  # the snapshot does not run on while paused
    wall = time.perf_counter() - t0
    assert slept > solver.budget_s
    # Solved, although the wall time exceeds the budget: the pauses were not charged.
    assert isinstance(events[-1], Solved), events[-1]
    assert events[-1].stats.total_s <= wall - slept
    assert solver.stats() == events[-1].stats


@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_both_algorithms_validate_paths_with_the_one_lazy_loop(ws, fresh_spite, algorithm, monkeypatch) -> None:
    import slrs.rearrange.motion
    import slrs.roadmap.lazy
    import slrs.spite.labels

    real = slrs.roadmap.lazy.lazy_shortest_path
    asked: list[int] = []

    def spy(*args, check, **kw):
        def counted(edges):
            asked.append(len(edges))
            return check(edges)
        return real(*args, check=counted, **kw)

    for module in (slrs.rearrange.motion, slrs.spite.labels):
        monkeypatch.setattr(module, "lazy_shortest_path", spy)
    # B at r0c3 leaves an edge on sLRS's paths UNKNOWN (with B at r0c2 SPITE finds them all VALID: no check).
    problem = problem_from_names(ws, ["r1c2", "r0c3"], ["r0c0", "r0c5"], names=["A", "B"])
    solver, events = solve(ws, fresh_spite(), problem, algorithm)
    assert isinstance(events[-1], Solved)
    stats = solver.stats()
    assert asked and stats.roadmap_queries >= len(asked)
    # The validator counted the loop's exact checks, plus the straight grasp approaches checked beside it.
    assert sum(asked) < stats.motion_validations == events[-1].stats.motion_validations


def test_slrs_needs_an_explicit_spite(ws) -> None:
    problem = random_problem(ws, 2, 1)
    with pytest.raises(SlrsError, match="sLRS needs a SPITE"):
        Solver(ws, problem, "slrs", strategy="random")



def test_transfer_estimate_picks_the_grasp_pair_whose_path_is_most_known_free(ws) -> None:
    import numpy as np

    from slrs.rearrange.constraints import Reachability
    from slrs.rearrange.weighting import grasp_pairs, transfer_estimate
    from slrs.spite.labels import PathEstimate

    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c0", "r0c5"], names=["A", "B"])
    rm, reach = ws.roadmap, Reachability(ws.grasps, problem.goal)
    picks = reach.free_grasps(problem.start[1], [problem.start[0]])
    places = reach.free_grasps(problem.goal[1], [problem.start[0]], carrying=True)
    pairs = grasp_pairs(len(picks), len(places), 6)
    assert len(pairs) >= 3
    chosen = pairs[2]  # the third pair tried has the most VALID edges: it must win

    from slrs.spite.labels import UNKNOWN, VALID

    class FakeSpite:
        """Stands in for SPITE: per (pick pre-grasp, place pre-grasp) a path of four edges of its own, of which
        A (the one object SPITE holds) blocks 1 on the chosen pair's path and 3 on the others'."""

        def __init__(self) -> None:
            self.E, self.N = 4 * len(pairs), 0
            self.key = {(int(rm.pregrasp_node[picks[i]]), int(rm.pregrasp_node[places[j]])): k
                        for k, (i, j) in enumerate(pairs)}
            self.free = {k: (3 if pairs[k] == chosen else 1) for k in range(len(pairs))}
            self.asked, self.objects = [], None

        def set_arrangement(self, centres) -> None:
            self.objects = set(centres)

        @property
        def placed(self):
            return {n: None for n in self.objects}

        def _edges(self, k):
            return list(range(4 * k, 4 * k + 4))

        def blocked(self, name):
            out = [e for k in range(len(pairs)) for e in self._edges(k)[self.free[k]:]]
            return np.zeros(0, int), np.array(out, int)  # A meets these edges with the held object

        def edge_labels(self, held=False):
            lab = np.full(self.E, VALID, np.int8)
            lab[self.blocked("A")[1]] = UNKNOWN
            return lab

        def best_path(self, a, b, held=False):
            assert held
            self.asked.append((a, b))
            return PathEstimate([a, b], self._edges(self.key[(a, b)]), self.free[self.key[(a, b)]] / 4,
                                np.zeros(4, np.int8))

    fake = FakeSpite()
    est = transfer_estimate(ws, fake, problem.names, problem.start, 1, problem.goal[1], reach)
    assert est.grasps == (int(picks[chosen[0]]), int(places[chosen[1]]))
    assert est.likelihood == 0.75 and est.weight == pytest.approx(4 / 3)
    assert est.nodes == (int(rm.pregrasp_node[est.grasps[0]]), int(rm.pregrasp_node[est.grasps[1]]))
    assert len(fake.asked) == len(pairs) and fake.objects == {"A"}  # B is carried, so SPITE holds only A
    # A fully known path ends the search over pairs early.
    fake.free[1] = 4
    fake.asked.clear()
    est = transfer_estimate(ws, fake, problem.names, problem.start, 1, problem.goal[1], reach)
    assert est.likelihood == 1.0 and len(fake.asked) == 2 and est.weight == 1.0


def test_slrs_weighs_with_transfer_estimate(ws, fresh_spite) -> None:
    from slrs.rearrange.weighting import transfer_estimate

    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c0", "r0c5"], names=["A", "B"])
    est = transfer_estimate(ws, fresh_spite(), problem.names, problem.start, 1, problem.goal[1])
    events = list(Solver(ws, problem, "slrs", math.inf, spite=fresh_spite(), max_expansions=30,
                         strategy="random").events())  # (needs 2)
    first = next(e for e in events if isinstance(e, Weighted) and e.node.moved == 1 and e.node.parent == 0)
    assert (first.weight, first.likelihood, first.path) == (est.weight, est.likelihood, est.nodes)


def test_weighting_sees_objects_not_the_shelf_graze_every_transfer_has(ws, fresh_spite) -> None:
    """The held object rides millimetres above the board at every grasp; what it does against the shelf is
    settled when SPITE is built, so with no object about those held edges are VALID (or INVALID where it
    truly meets the shelf), and the weighting counts only what objects block: a transfer is not blind."""
    import numpy as np

    from slrs.rearrange.weighting import object_free_share, transfer_estimate
    from slrs.spite.held_static import STATIC_HIT
    from slrs.spite.labels import VALID

    sp = fresh_spite()
    rm = ws.roadmap
    grazing = np.flatnonzero(np.isin(rm.edges, rm.grasp_node).any(axis=1))
    grazing = grazing[np.asarray(sp.vol.held_static[grazing]) != STATIC_HIT]
    assert len(grazing) > 100 and (sp.edge_labels(held=True)[grazing] == VALID).all()
    assert object_free_share(sp, grazing, True) == 1.0  # no object: nothing can block them
    sp.set_arrangement({"A": ws.scene.object_centres()[ws.scene.placement_names().index("r0c2")]})
    _, by_held = sp.blocked("A")
    hit = np.intersect1d(by_held, grazing)
    assert len(hit) and object_free_share(sp, hit, True) == 0.0
    problem = problem_from_names(ws, ["r1c2", "r0c3"], ["r0c0", "r0c5"], names=["A", "B"])
    est = transfer_estimate(ws, fresh_spite(), problem.names, problem.start, 1, problem.goal[1])
    assert 0.0 < est.likelihood <= 1.0 and est.weight < float("inf")


def test_a_motion_prune_from_lrs_search_limit_is_labelled_as_one(ws) -> None:
    """The default problem: LRS's lazy search (60 searches per query) gives up on moving blue
    r2c2 -> r1c1, which has motions; the prune says it is a search limit, not a proof. Without
    the limit every action of the plan validates first time."""
    from slrs.rearrange.events import ActionFailed
    from slrs.rearrange.problem import problem_from_scene

    problem = problem_from_scene(ws)
    events = list(Solver(ws, problem, "lrs", math.inf, 0, max_expansions=30, strategy="random").events())  # (needs 5)
    end, fails = events[-1], [e for e in events if isinstance(e, ActionFailed)]
    assert isinstance(end, Solved), end
    assert fails and all("search limit" in e.reason for e in fails)
    assert end.stats.search_limit_prunes == end.stats.motion_prunes == len(fails)
    solver = Solver(ws, problem, "lrs", math.inf, 0, max_expansions=30, strategy="random")  # (needs 3)
    solver.motion.finder.max_searches = None  # type: ignore[attr-defined]
    end = solver.run()
    assert isinstance(end, Solved), end
    assert end.stats.motion_prunes == 0 and end.stats.action_validations == end.stats.plan_length
