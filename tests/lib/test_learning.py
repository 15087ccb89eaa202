"""Failure learning: the exact rule (a move fails among any superset of the objects it failed among) and the
two generalisations of failures whose blockers were named (a blocked place, a placement named again and again)."""

from __future__ import annotations

from types import SimpleNamespace

from slrs.rearrange.learning import HARD_REPEATS, FailureMemory
from slrs.rearrange.motion import MotionStage
from slrs.rearrange.taskmodel import TaskModel


class Finder:
    """Names the same placements as blockers of every failed motion (what the SPITE search would find)."""

    def __init__(self, placements: int) -> None:
        self.placements = placements

    def transit(self, arr, robot, o) -> int:
        return self.placements

    def transfer(self, arr, o, to) -> int:
        return self.placements


def memory(blockers: int) -> FailureMemory:
    stats = SimpleNamespace(learned_prunes=0, learned_blockers=0, learned_hard=0)
    m = FailureMemory(None, None, None, SimpleNamespace(occupancy=TaskModel.occupancy), stats,  # type: ignore[arg-type]
                      None, None)  # type: ignore[arg-type]
    m.blocker_finder = Finder(blockers)  # type: ignore[assignment]
    return m


def occ(*placements: int) -> int:
    return sum(1 << p for p in placements)


def test_a_failure_holds_among_more_objects_only() -> None:
    m = memory(0)
    arr = (0, 5, 6)  # object 0 at placement 0, the others at 5 and 6
    m.learn(arr, 0, 0, 9, MotionStage.TRANSFER, True)
    assert m.known_to_fail(0, 0, 9, occ(5, 6)) and m.known_to_fail(0, 0, 9, occ(5, 6, 7))
    assert not m.known_to_fail(0, 0, 9, occ(5, 7))  # 6 left: it may pass now
    assert not m.known_to_fail(0, 0, 8, occ(5, 6))  # another target
    assert not m.known_to_fail(0, 1, 9, occ(5, 6))  # from elsewhere
    m.learn(arr, 0, 0, 9, MotionStage.TRANSIT, True)  # no way in to pick it: whatever the target
    assert m.known_to_fail(0, 0, 3, occ(5, 6))


def test_a_place_that_fails_from_two_placements_waits_for_its_blockers_from_anywhere() -> None:
    m = memory(occ(6))  # the object at 6 is in the way of every transfer
    m.learn((0, 5, 6), 0, 0, 9, MotionStage.TRANSFER, True)
    assert m.known_to_fail(0, 0, 9, occ(5, 6))  # named blocker: wait until 6 is empty
    assert not m.known_to_fail(0, 1, 9, occ(5, 6))  # from 1: not learned yet
    m.learn((1, 5, 6), 0, 0, 9, MotionStage.TRANSFER, True)  # it failed from 1 too, the same object in the way
    assert m.known_to_fail(0, 2, 9, occ(5, 6))  # now from anywhere, while 6 is occupied
    assert not m.known_to_fail(0, 2, 9, occ(5, 7))  # ... and only then
    m.blockers_on = False  # a plan without the named blockers: two failures are not yet a proof
    assert not m.known_to_fail(0, 2, 9, occ(5, 6))


def test_a_placement_named_in_the_way_of_one_move_again_and_again_fails_it_while_occupied() -> None:
    m = memory(0)
    named = [occ(6, 7), occ(6, 8), occ(6)]  # the sets vary with where the arm comes from; 6 is in all of them
    assert len(named) == HARD_REPEATS
    for k, found in enumerate(named):
        m.blocker_finder.placements = found  # type: ignore[union-attr]
        arr = (0, 10 + 2 * k, 6)  # each time another object has moved, one that is not in the way
        m.learn(arr, 0, 0, 9, MotionStage.TRANSIT, True)
        m.blockers_on = False
        hard = m.known_to_fail(0, 0, 3, occ(20, 6))  # an occupancy it never failed among, 6 still there
        m.blockers_on = True
        assert hard == (k == HARD_REPEATS - 1), k
    assert m.stats.learned_hard == 1  # 6 only: 7 and 8 were named once each
    m.blockers_on = False
    assert not m.known_to_fail(0, 0, 3, occ(20, 7, 8))  # with 6 empty it may be tried again
