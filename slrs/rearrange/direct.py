"""Straight-to-goal task plans: objects go to their goals in an order that keeps the others' ways open.

On a roomy shelf (shelf_wide: 16 or 20 objects among 38 placements) the goal-by-goal planner
(slrs.rearrange.staged) fills goals deepest first across the whole shelf, so an object standing in
the way of a deep goal is parked in a buffer even when its own goal is free, and comes back later:
its plans move about every other object twice. Most objects can instead go straight to their goal,
provided the placement they fill is not needed clear by a move still to come. The planner keeps a set
of *settled* objects (at their goal, never moved again) and at every step takes one of its *options*:

- a *direct* move: an object that can go to its goal now (or already stands there) is settled, if
  every move still to come keeps a usable grasp (one whose way crosses no settled placement): every
  unsettled object's pick where it stands and place at its goal. Ranked first by how many of those
  moves are to or from a placement behind its goal (in its `cone`: their motions pass near it, where
  the tables do not look), then by how much its goal is in the way of those grasps (the share of
  each move's usable grasps it blocks, summed), then deepest goal first. A placement that a move still
  to come was learned to need empty (`clear`: the blockers named for a failed motion) is never settled;
- else a *stage* (staged.StagedPlanner.stage, the settled placements locked) that brings an object to
  its goal, up to the first move that puts an object at its goal. Ranked goals safe to settle first,
  then by the stage estimate (the fewest objects in the way), then deepest goal first.

`plan` takes the first option at every step (a greedy plan); `plan` with `choices` takes the given
rank at the given steps. `improve` is a local search over those choices: it tries the next-ranked
options step by step, keeping a plan only when it is shorter, within a number of plans (so it is
deterministic and bounded by counts); its best plan is then tidied (slrs.rearrange.planedits).
Moves known to fail their motions (`allowed`) are never made; a plan gives up (None) after a number
of steps or when no option is left, and callers then use the goal-by-goal planner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.learning import ANY
from slrs.rearrange.planedits import tidy
from slrs.rearrange.staged import STAGE_LIMIT, StagedPlanner
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.taskplans import Allowed, Clear, Forbidden, Move, shorten

ROLLOUTS = 60  # improve: plans tried (each a greedy completion after one changed choice)
REPLAN_ROLLOUTS = 20  # ... when a plan is made again after a failed move (the shortening pass tries ROLLOUTS)
RANKS = 2  # improve: the options tried at a step besides the one taken


@dataclass
class _State:
    cur: list[int]
    moves: list[Move]
    settled: int
    kept: frozenset[int]


@dataclass
class Attempt:
    """One plan of the planner: its moves (shortened; None if it gave up), the choices it took
    (rank per step) and how many options each step had."""

    moves: list[Move] | None
    choices: list[int]
    options: list[int]


class DirectPlanner:
    """Straight-to-goal plans under one problem's reachability model (see the module doc)."""

    def __init__(self, task: TaskModel, allowed: Allowed | None = None, check: Callable[[], None] | None = None,
                 stage_limit: int = STAGE_LIMIT, clear: Clear | None = None,
                 forbidden: Forbidden | None = None) -> None:
        self.task, self.allowed, self.check = task, allowed, check
        self.stages = StagedPlanner(task, allowed, check, stage_limit, clear, forbidden)
        self.clear = clear
        self.goal = tuple(task.goal)
        self.n = len(self.goal)
        self.depth = self.stages.depth
        self.cone = self.stages.cone
        self.plans = 0  # plans made (greedy or with choices), for the statistics
        self._memo: dict[tuple[Arrangement, int, int], list[Move] | None] = {}
        self._cap: int | None = None  # stop once the stage searches' expansions pass it

    @property
    def expansions(self) -> int:
        """The stage searches' A* expansions so far."""
        return self.stages.expansions

    # -- one step ------------------------------------------------------------------------

    def _needs(self, cur: list[int], rest: list[int], settled: int) -> dict[int, list[list[int]]]:
        """Per unsettled object, the usable grasp masks of the moves it still needs: its place at its
        goal and (unless it stands there) its pick where it stands."""
        t, goal = self.task, self.goal
        out = {}
        for k in rest:
            ms = [[m for m in (t.place[x] for x in t.of[goal[k]]) if not m & settled]]
            if cur[k] != goal[k]:
                ms.append([m for m in (t.pick[x] for x in t.of[cur[k]]) if not m & settled])
            out[k] = ms
        return out

    def _in_way(self, a: int, needs: dict[int, list[list[int]]]) -> int | None:
        """How much settling a's goal gets in the way of the other needs (hundredths of their usable grasps,
        summed), or None if it would leave one of them without a usable grasp."""
        bit, way = 1 << self.goal[a], 0
        for k, ms in needs.items():
            if k == a:
                continue
            for usable in ms:
                c = sum(1 for m in usable if m & bit)
                if c and c == len(usable):
                    return None
                if usable:
                    way += (100 * c) // len(usable)
        return way

    def _waits(self, cur: list[int], rest: list[int]) -> dict[int, int]:
        """Per unsettled object, the placements its moves still to come must find empty, learned from failed
        motions (`clear`): its pick where it stands, from anywhere, and its place at its goal, from anywhere.
        A placement one of them needs empty is no place to settle another object."""
        if self.clear is None:
            return {}
        out = {}
        for k in rest:
            w = self.clear(k, ANY, self.goal[k]) | (self.clear(k, cur[k], -1) if cur[k] != self.goal[k] else 0)
            if w:
                out[k] = w
        return out

    @staticmethod
    def _awaited(a: int, g: int, waits: dict[int, int]) -> bool:
        """Must another object's move still to come find g empty?"""
        return any(k != a and (w >> g) & 1 for k, w in waits.items())

    def _direct(self, s: _State, rest: list[int], needs: dict[int, list[list[int]]], waits: dict[int, int]
                ) -> list[int]:
        """The objects that can be settled now, best first."""
        t, goal, allowed = self.task, self.goal, self.allowed
        occ = t.occupancy(tuple(s.cur))
        ranked = []
        for a in rest:
            g, at = goal[a], s.cur[a]
            if self._awaited(a, g, waits):
                continue
            if at != g:
                others = occ & ~(1 << at)
                if (occ >> g) & 1 or not (t.can_pick(at, others) and t.can_place(g, others)):
                    continue
                if allowed is not None and not allowed(a, at, g, others):
                    continue
            way = self._in_way(a, needs)
            if way is None:
                continue
            # the moves still to come to or from placements behind g (their motions pass in front of them, near g)
            bit, behind = 1 << g, 0
            for k in rest:
                if k != a and (self.cone[goal[k]] & bit or (s.cur[k] != goal[k] and self.cone[s.cur[k]] & bit)):
                    behind += 1
            ranked.append((behind, way, at != g, -self.depth[g], a))
        return [k[-1] for k in sorted(ranked)]

    def _targets(self, s: _State, rest: list[int], needs: dict[int, list[list[int]]], waits: dict[int, int]
                 ) -> list[int]:
        """The objects a stage could bring to their goal, best first (see the module doc)."""
        st, goal, cur = self.stages, self.goal, s.cur
        occ = self.task.occupancy(tuple(cur))
        ranked = []
        for a in rest:
            if cur[a] == goal[a]:
                continue
            h = st._h(occ, cur[a], goal[a], s.settled, a)
            if h is not None:
                unsafe = self._in_way(a, needs) is None or self._awaited(a, goal[a], waits)
                ranked.append((unsafe, h, -self.depth[goal[a]], a))
        return [k[-1] for k in sorted(ranked)]

    def _stage(self, cur: Arrangement, a: int, settled: int) -> list[Move] | None:
        key = (cur, a, settled)
        if key not in self._memo:
            ms = self.stages.stage(cur, a, settled)
            if ms:  # up to the first move that puts an object at its goal
                k = next(i for i, (o, to) in enumerate(ms) if to == self.goal[o])
                ms = ms[:k + 1]
            self._memo[key] = ms or None
        return self._memo[key]

    # -- the plan ------------------------------------------------------------------------

    def plan(self, arr: Arrangement, choices: dict[int, int] | None = None, max_steps: int | None = None
             ) -> list[Move] | None:
        """A plan from arr to the goal (shortened), or None if it gave up (see the module doc)."""
        self._memo.clear()
        self._cap = None
        return self._run(tuple(arr), choices or {}, max_steps).moves

    def _run(self, start: Arrangement, choices: dict[int, int], max_steps: int | None,
             resume: tuple[int, _State, list[int], list[int]] | None = None,
             trail: list[_State] | None = None) -> Attempt:
        """Plan from start (or from a state `resume` gives: its step, the state, choices and option counts
        up to it), taking rank choices.get(step, 0) at every step; `trail` collects the state before each step."""
        t, goal, n = self.task, self.goal, self.n
        self.plans += 1
        taken: list[int]
        counts: list[int]
        if resume is None:
            step, s, taken, counts = 0, _State(list(start), [], 0, frozenset()), [], []
        else:
            step, s, taken, counts = resume
            s = _State(list(s.cur), list(s.moves), s.settled, s.kept)
            taken, counts = list(taken), list(counts)
        limit = max_steps if max_steps is not None else 4 * n + 40
        while len(s.kept) < n:
            if step >= limit or (self._cap is not None and self.expansions > self._cap):
                return Attempt(None, taken, counts)
            if self.check is not None:
                self.check()
            if trail is not None:
                trail.append(_State(list(s.cur), list(s.moves), s.settled, s.kept))
            rest = [k for k in range(n) if k not in s.kept]
            needs = self._needs(s.cur, rest, s.settled)
            waits = self._waits(s.cur, rest)
            direct = self._direct(s, rest, needs, waits)
            rank = choices.get(step, 0)
            done = False
            if direct and rank < len(direct):
                a = direct[rank]
                if s.cur[a] != goal[a]:
                    s.moves.append((a, goal[a]))
                    s.cur[a] = goal[a]
                s.kept |= {a}
                s.settled |= 1 << goal[a]
                counts.append(len(direct) + 1)  # (a stage instead is an option too)
                done = True
            else:
                targets = self._targets(s, rest, needs, waits)
                skip = rank - len(direct)
                found = 0
                for a in targets:
                    ms = self._stage(tuple(s.cur), a, s.settled)
                    if ms is None:
                        continue
                    if found == skip:
                        for o, to in ms:
                            s.moves.append((o, to))
                            s.cur[o] = to
                        done = True
                        break
                    found += 1
                counts.append(len(direct) + len(targets))
            if not done:
                return Attempt(None, taken, counts)
            taken.append(rank)
            step += 1
        return Attempt(shorten(t, start, s.moves, self.allowed), taken, counts)

    def improve(self, arr: Arrangement, rollouts: int = ROLLOUTS, ranks: int = RANKS,
                max_expansions: int | None = None) -> list[Move] | None:
        """The shortest plan found by the local search over choices (see the module doc), at most
        `rollouts` plans after the greedy one (and, if given, about `max_expansions` stage A* expansions
        in all); None if the greedy plan gave up."""
        self._memo.clear()
        self._cap = None if max_expansions is None else self.expansions + max_expansions
        start = tuple(arr)
        trail: list[_State] = []
        best = self._run(start, {}, None, trail=trail)
        if best.moves is None:
            return None
        left, step = rollouts, 0
        while left > 0 and step < len(best.choices):  # (more passes found no shorter plans on the suite)
            if self._cap is not None and self.expansions > self._cap:
                break
            for r in range(1, ranks + 1):
                if left <= 0 or r >= best.options[step]:
                    break
                left -= 1
                new_trail: list[_State] = []
                cand = self._run(start, {step: r}, None,
                                 resume=(step, trail[step], best.choices[:step], best.options[:step]),
                                 trail=new_trail)
                if cand.moves is not None and best.moves is not None and len(cand.moves) < len(best.moves):
                    best, trail = cand, trail[:step] + new_trail
                    break
            step += 1
        if best.moves is None:
            return None
        return tidy(self.task, start, best.moves, self.allowed)[0]

    def solve(self, arr: Arrangement, max_expansions: int | None = None, rollouts: int = ROLLOUTS
              ) -> list[Move] | None:
        """`improve`'s plan, else the goal-by-goal planner's (StagedPlanner.plan; both within about
        `max_expansions` stage A* expansions, if given); None if neither found one."""
        start = self.expansions
        moves = self.improve(arr, rollouts=rollouts, max_expansions=max_expansions)
        if moves is not None:
            return moves
        left = None if max_expansions is None else max(1, max_expansions - (self.expansions - start))
        return self.stages.plan(arr, max_expansions=left)
