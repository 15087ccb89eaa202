"""The registry of algorithms and strategies: every entry is usable by everything that reads it."""

from __future__ import annotations

import string

import pytest

from slrs.rearrange.registry import (
    ALGORITHMS,
    DEFAULT_PLANNERS,
    STRATEGIES,
    Algorithm,
    Strategy,
    needs_spite,
    resolve_strategy,
    strategy_help,
)
from slrs.rearrange.search import SearchStrategy
from slrs.rearrange.solver import strategy_class


@pytest.mark.parametrize("strategy", [s for s in Strategy if s != Strategy.AUTO])
def test_every_strategy_names_a_search_strategy_and_says_what_it_does(strategy: Strategy) -> None:
    cls = strategy_class(strategy)
    assert issubclass(cls, SearchStrategy) and cls is not SearchStrategy
    assert cls.search is not SearchStrategy.search, "a strategy must search"
    assert cls.__module__ == f"slrs.rearrange.strategies.{strategy.value}", "one module per strategy, named after it"
    assert strategy.info.description and strategy.value in strategy_help()
    fields = {f for text in (strategy.info.expand_text, strategy.info.candidate_text)
              for _, f, _, _ in string.Formatter().parse(text) if f}
    assert fields <= {"where", "off", "actions"}, fields  # what app.model.timeline fills in


def test_the_lists_follow_the_enums() -> None:
    """The values are an interface (CLI options, plan files, statistics): a new strategy is added after them."""
    assert ALGORITHMS == ("lrs", "slrs") and STRATEGIES[:4] == ("random", "spite", "buffers", "staged")
    assert Strategy("staged") is Strategy.STAGED and Algorithm("slrs").info.label == "sLRS"
    assert DEFAULT_PLANNERS[:5] == ("lrs", "slrs", "slrs+spite", "slrs+buffers", "slrs+staged")
    assert len(DEFAULT_PLANNERS) == len(ALGORITHMS) + len(STRATEGIES) - 2  # not "random" (the algorithms), "auto"
    assert needs_spite("slrs") and needs_spite("lrs", "spite") and not needs_spite("lrs", "buffers")
    with pytest.raises(ValueError):
        Strategy("greedy")


def test_auto_stands_for_a_strategy_and_random_stays_itself() -> None:
    """The default, "auto", runs a real strategy (its class, its sentences); every other value runs itself."""
    assert resolve_strategy("auto") is Strategy.STAGED
    assert strategy_class(Strategy.AUTO) is strategy_class(Strategy.STAGED)
    assert all(resolve_strategy(s) is Strategy(s) for s in STRATEGIES if s != "auto")
    assert Strategy.AUTO.info.description and "auto" in strategy_help()
    assert "slrs+auto" not in DEFAULT_PLANNERS
