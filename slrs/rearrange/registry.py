"""The algorithms and search strategies, each described once.

Every list of them (the CLI's choices and help, the benchmarks' planners, the workbench's dropdowns,
hints and timeline sentences) reads this module, so a new strategy is its module in
`slrs.rearrange.strategies` plus one member of `Strategy` here. The module imports nothing heavy
(the CLI reads it to build `slrs --help`): a strategy's class is named, not imported, and the solver
imports it when a query uses it.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, NamedTuple

# The timeline's sentences for the LRS tree (a strategy may say its own): {where} is the expanded node,
# {off} the objects still off goal ("2 objects"), {actions} a candidate plan's length ("3 actions").
TREE_EXPAND = ("expand {where}: one child per object not at its goal ({off}), each moving it straight to its goal")
TREE_CANDIDATE = ("candidate plan: {actions} reach the goal arrangement in the tree; validate their motions from "
                  "the root down (motions are only checked for candidates)")


class AlgorithmInfo(NamedTuple):
    """An algorithm: its value, how the user interface writes it, what it is, whether it weighs with SPITE."""

    value: str
    label: str
    description: str
    needs_spite: bool


class StrategyInfo(NamedTuple):
    """A strategy: its value, its class ("module:Class", a `SearchStrategy`), a one-line description for
    the CLI's help and the workbench's hint, whether it needs a SPITE even under LRS, and the timeline's
    sentences for its expansions and candidate plans (TREE_EXPAND, TREE_CANDIDATE's fields)."""

    value: str
    target: str
    description: str
    needs_spite: bool = False
    expand_text: str = TREE_EXPAND
    candidate_text: str = TREE_CANDIDATE


def _member(cls: type[Any], info: AlgorithmInfo | StrategyInfo) -> Any:
    """A registry member whose value is `info.value` and which keeps `info`.

    The enums' `__new__` calls it once per member as the class is made, with the fields of the member's info
    (the enum unpacks tuples); a later call with a value (`Strategy("staged")`) is the enum's look-up and never
    gets there."""
    member = str.__new__(cls, info.value)
    member._value_ = info.value
    member._info = info
    return member


class Algorithm(StrEnum):
    """The two solvers (the CLI's --algorithm values, and `algorithm` in plans and statistics)."""

    _info: AlgorithmInfo

    def __new__(cls, *fields: Any) -> Algorithm:
        return _member(cls, AlgorithmInfo(*fields))

    @property
    def info(self) -> AlgorithmInfo:
        """What the registry says of it."""
        return self._info

    LRS = AlgorithmInfo("lrs", "LRS", "lazy rearrangement search: every action weighs 1", needs_spite=False)
    SLRS = AlgorithmInfo("slrs", "sLRS", "semi-lazy: actions weighed by SPITE's valid share of their transfer "
                         "path; moves SPITE knows have no motion are pruned", needs_spite=True)


class Strategy(StrEnum):
    """How the solver gets objects out of each other's way (the CLI's --strategy values)."""

    _info: StrategyInfo

    def __new__(cls, *fields: Any) -> Strategy:
        return _member(cls, StrategyInfo(*fields))

    @property
    def info(self) -> StrategyInfo:
        """What the registry says of it."""
        return self._info

    RANDOM = StrategyInfo("random", "slrs.rearrange.strategies.random:RandomPerturbations",
                          "LRS's perturbations: a random node, object and buffer (the baseline)")
    SPITE = StrategyInfo("spite", "slrs.rearrange.strategies.spite:SpitePerturbations",
                         "perturbations whose object and buffer SPITE chooses", needs_spite=True)
    BUFFERS = StrategyInfo(
        "buffers", "slrs.rearrange.strategies.buffers:BufferSearch",
        "best-first search in which moving to a buffer is an action like any other",
        expand_text=("expand {where}: queue a move of every object to its goal or to any free placement "
                     "reachability allows ({off} still off goal)"))
    STAGED = StrategyInfo(
        "staged", "slrs.rearrange.strategies.staged:StagedSearch",
        "task plans for dense shelves: objects straight to their goals where that blocks no move to come, else "
        "goal by goal, deepest goals first; validated lazily",
        expand_text=("the goal-by-goal plan goes on from {where}: its next move brings an object to its goal "
                     "(deepest goals first) or clears one out of the way ({off} still off goal)"),
        candidate_text=("candidate plan: the goal-by-goal planner's {actions} reach the goal arrangement; "
                        "validate their motions from the nearest validated node down (a failed move is learned "
                        "and planned around)"))
    AUTO = StrategyInfo("auto", "", "the default: staged, the strategy that solves the bundled scenes as measured")


# What "auto" runs: random perturbations often exhaust their limit on shelf_obstacle's random problems, and
# staged solves them and the sparse scenes too, measured with benchmarks/defaults.py (60 random problems of each
# bundled scene's own object count; results in benchmarks/RESULTS.md).
AUTO_STRATEGY = Strategy.STAGED


def resolve_strategy(strategy: str) -> Strategy:
    """The strategy a query runs: `strategy` itself, or for "auto" the one it stands for (AUTO_STRATEGY)."""
    s = Strategy(strategy)
    return AUTO_STRATEGY if s == Strategy.AUTO else s


ALGORITHMS = tuple(a.value for a in Algorithm)
STRATEGIES = tuple(s.value for s in Strategy)
# The benchmarks' default planners: both algorithms as published, then sLRS with every other strategy.
DEFAULT_PLANNERS = (*ALGORITHMS, *(f"{Algorithm.SLRS}+{s}" for s in Strategy
                                   if s not in (Strategy.RANDOM, Strategy.AUTO)))


def needs_spite(algorithm: str, strategy: str = Strategy.RANDOM) -> bool:
    """Does a query of this algorithm and strategy need a SPITE from its caller?"""
    return Algorithm(algorithm).info.needs_spite or resolve_strategy(strategy).info.needs_spite


def strategy_help() -> str:
    """The strategies and what each does, for a CLI option's help or a dropdown's hint."""
    return "; ".join(f"{s}: {s.info.description}" for s in Strategy)
