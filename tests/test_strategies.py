"""The strategies' registry: each strategy one class with its own parameters, one reader
of spec strings, and a strategy defined in a test file flown by name through the API."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from dataclasses import dataclass
from typing import ClassVar, Iterator

import numpy as np
import pytest

from mission_ctrl.config import ConfigError
from mission_ctrl.search import strategies as st
from mission_ctrl.search.config import VARIANT_FIELDS, SearchConfig, parse_strategy
from mission_ctrl.search.grid import Grid, make_grid
from mission_ctrl.search.maps import SearchMaps
from mission_ctrl.search.planner import decide
from mission_ctrl.search.strategies import (STRATEGIES, CoordinatedParams, PlannerParams,
                                            Strategy, StrategyParams, of_vehicles, read_spec,
                                            register_strategy, rule_for, unregister_strategy)
from sim_bridge import api
from sim_bridge import scenario as sc
from sim_bridge.radio import COMM_KEYS, split_variant

STRAIGHT = 1  # moves: 0 left, 1 straight, 2 right


@dataclass(frozen=True)
class PreferParams(StrategyParams):
    kind: str = "prefer"
    prefer: int = STRAIGHT  # the move taken whenever it is viable
    limits: ClassVar = {"prefer": (lambda m: m in (0, 1, 2), "must be 0, 1 or 2 (l, f, r)")}


class Prefer(Strategy):
    """Straight when possible (``prefer=0``: always turn left when possible), else the
    viable move of the largest tie key."""

    name = "prefer"
    kind = "prefer"
    description = "the preferred move whenever it is viable, else a random viable one"
    Params = PreferParams

    def moves(self, grid: Grid, params: StrategyParams, maps: SearchMaps, committed: np.ndarray,
              alive: np.ndarray, t: int, keys: np.ndarray, who: np.ndarray | None = None
              ) -> np.ndarray:
        assert isinstance(params, PreferParams)
        viable = grid.succ[of_vehicles(committed, who)] != grid.sentinel
        fallback = np.where(viable, keys, -1.0).argmax(axis=-1)
        return np.where(viable[..., params.prefer], params.prefer, fallback)


@pytest.fixture
def prefer() -> Iterator[type[Strategy]]:
    """The test's own strategy, registered for one test and taken out afterwards."""
    register_strategy(Prefer)
    try:
        yield Prefer
    finally:
        unregister_strategy("prefer")


# -- the registry ---------------------------------------------------------------------------
def test_the_paper_strategies_and_the_coordinated_one_are_registered_in_order():
    assert tuple(STRATEGIES) == ("random", "greedy", "cooperative", "coordinated")
    assert {n: (s.kind, s.Params) for n, s in STRATEGIES.items()} == {
        "random": ("random", StrategyParams), "greedy": ("lookahead", PlannerParams),
        "cooperative": ("lookahead", PlannerParams),
        "coordinated": ("coordinated", CoordinatedParams)}
    assert all(s.description and "\n" not in s.description for s in STRATEGIES.values())
    assert rule_for("lookahead") is STRATEGIES["greedy"]
    with pytest.raises(ValueError, match="unknown decision kind 'nope'"):
        rule_for("nope")


def test_every_module_of_the_package_is_imported_with_it():
    """A strategy added as one file registers itself: nothing else imports it."""
    names = {m.name for m in pkgutil.iter_modules(st.__path__)}
    assert {"base", "random", "greedy", "cooperative", "coordinated"} <= names
    assert all(f"{st.__name__}.{n}" in sys.modules for n in names)


def test_each_strategy_has_its_own_variant_keys():
    assert StrategyParams.variant_keys() == ()
    assert PlannerParams.variant_keys() == ("T", "w_f", "w_e", "w_t", "w_c", "pi_t", "pi_v",
                                            "force_offset", "force_cutoff")
    assert CoordinatedParams.variant_keys() == ("T", "w_f", "w_e", "w_t", "pi_t", "pi_v",
                                                "claim", "w_f2")
    assert VARIANT_FIELDS == PlannerParams.variant_keys() + ("claim", "w_f2")
    q = SearchConfig(T=5, w_c=0.5, T_f=90)
    assert type(q.strategy_params("random")) is StrategyParams
    assert q.strategy_params("random").T_f == 90
    assert q.strategy_params("cooperative") == q.planner_params()
    assert q.strategy_params("greedy") == q.planner_params().with_(T=1, w_c=0.0)
    co = q.strategy_params("coordinated:claim=0.25")
    assert isinstance(co, CoordinatedParams) and not hasattr(co, "w_c")
    assert (co.T, co.pi_v, co.claim, co.w_f2, co.T_f) == (4, 20.0, 0.25, 0.5, 90)


@pytest.mark.parametrize("spec, words", [
    ("cooperative:claim=0.3", "bad variant 'claim=0.3' in 'cooperative:claim=0.3' (expected "
     "key=value with key one of T, w_f, w_e, w_t, w_c, pi_t, pi_v, force_offset, force_cutoff)"),
    ("coordinated:w_c=0", "bad variant 'w_c=0' in 'coordinated:w_c=0' (expected key=value with "
     "key one of T, w_f, w_e, w_t, pi_t, pi_v, claim, w_f2)"),
    ("random:T=2", "bad variant 'T=2' in 'random:T=2' (random has no variant keys)"),
])
def test_a_key_of_another_strategy_is_refused(spec, words):
    with pytest.raises(ConfigError) as e:
        read_spec(spec)
    assert str(e.value) == f"strategies: {words}"


# -- the one reader of spec strings ---------------------------------------------------------
def test_the_radios_keys_are_handed_back_to_it_as_text():
    read = read_spec(" cooperative:T=2:comm_range=4:w_c=0:comm_relay=true ", COMM_KEYS)
    assert read.strategy is STRATEGIES["cooperative"]
    assert read.overrides == {"T": 2, "w_c": 0.0}
    assert read.others == {"comm_range": "4", "comm_relay": "true"}
    assert read.planner_text == "cooperative:T=2:w_c=0"
    assert split_variant("cooperative:T=2:comm_range=4") == ("cooperative:T=2",
                                                              {"comm_range": "4"})
    assert parse_strategy("cooperative:T=2") == (STRATEGIES["cooperative"], {"T": 2})
    assert sc.parse_strategy("cooperative:T=2:comm_range=4")[1] == {"T": 2, "comm_range": 4.0}
    # without the radio named, its keys are no planner's
    with pytest.raises(ConfigError, match="bad variant 'comm_range=4'"):
        read_spec("cooperative:comm_range=4")


@pytest.mark.parametrize("spec, message", [
    ("sneaky", "strategies: unknown strategy 'sneaky' (known: random, greedy, cooperative, "
               "coordinated)"),
    ("cooperative:T=9:comm_range=3", "strategies: T in 'cooperative:T=9' must be in 1..8"),
    ("cooperative:force_cutoff=-1", "strategies: force_cutoff in 'cooperative:force_cutoff=-1' "
                                    "must be >= 0 (0: off)"),
    ("cooperative:force_offset=0", "strategies: force_offset in 'cooperative:force_offset=0' "
                                   "must be > 0"),
    ("coordinated:claim=0", "strategies: claim in 'coordinated:claim=0' must be in (0, 1] "
                            "(1: no claims)"),
    ("coordinated:w_f2=-1", "strategies: w_f2 in 'coordinated:w_f2=-1' must be >= 0"),
    ("cooperative:T=x", "T: must be an integer (got 'x')"),
    ("cooperative:comm_delay=x", "strategies: comm_delay: must be an integer (got 'x') in "
                                 "'cooperative:comm_delay=x'"),
])
def test_errors_are_one_line_and_name_the_spec(spec, message):
    with pytest.raises(ConfigError) as e:
        sc.parse_strategy(spec)
    assert str(e.value) == message


# -- registering ----------------------------------------------------------------------------
def _strategy(**attrs) -> type[Strategy]:
    base = {"name": "extra", "kind": "extra", "description": "one line"}
    return type("Extra", (Prefer,), {**base, **attrs})


@pytest.mark.parametrize("attrs, problem", [
    ({"name": "Bad-Name"}, "name 'Bad-Name' must be a lower-case identifier"),
    ({"name": "greedy"}, "name 'greedy' is already registered"),
    ({"kind": "lookahead"}, "kind 'lookahead' is the rule of 'greedy', another decision rule"),
    ({"description": "two\nlines"}, "the description must be one line"),
    ({"Params": dict}, "Params must be a frozen dataclass derived from StrategyParams"),
    ({"pinned": {"T": 2}}, "pins or limits T, which are not variant keys of its Params"),
])
def test_a_strategy_that_breaks_a_rule_is_refused(attrs, problem):
    with pytest.raises(ValueError) as e:
        register_strategy(_strategy(**attrs))
    assert str(e.value) == f"strategy Extra: {problem}"
    assert "extra" not in STRATEGIES


def test_strategies_of_one_rule_share_it_and_it_outlives_the_first():
    class Again(st.LookAhead):
        name = "again"
        description = "the look-ahead rule under another name"

    register_strategy(Again)
    try:
        assert rule_for("lookahead") is STRATEGIES["greedy"]
        assert STRATEGIES["again"].params(SearchConfig()) == SearchConfig().planner_params()
    finally:
        unregister_strategy("again")
    assert "again" not in STRATEGIES and rule_for("lookahead") is STRATEGIES["greedy"]


# -- a strategy of one's own ----------------------------------------------------------------
def test_a_registered_strategy_decides_through_the_planner(prefer):
    grid = make_grid(10, 10)
    maps = SearchMaps.initial(np.zeros((1, grid.n_cells)))
    # the second: near an edge, where flying straight on is not viable
    edge = next(s for s in np.flatnonzero(grid.viable) if grid.succ[s, STRAIGHT] == grid.sentinel)
    committed = np.array([[grid.state(2, 2, 0), edge]])
    alive = np.ones((1, 2), bool)
    keys = np.random.default_rng(1).random((1, 2, 3))
    p = SearchConfig().strategy_params("prefer")
    nxt = decide(grid, p, maps, committed, alive, 0, keys)
    assert nxt[0, 0] == grid.succ[committed[0, 0], STRAIGHT]
    assert nxt[0, 1] in grid.succ[committed[0, 1]] and nxt[0, 1] != grid.sentinel
    left = decide(grid, p.with_(prefer=0), maps, committed, alive, 0, keys)
    assert left[0, 0] == grid.succ[committed[0, 0], 0]


def test_a_strategy_of_a_test_file_is_flown_by_name_and_then_forgotten(prefer):
    s = api.scenario(sets=["Lx=12", "Ly=12", "N=3", "M=0", "targets=4", "T_f=20"])
    res = api.run(s, "prefer", seed=2)
    assert res.strategy == "prefer" and res.error is None
    # no threats: each UAV flies north, straight, from the south edge as far as it can
    for path in res.paths:
        assert np.diff(path[:6]).tolist() == [12] * 5
    # always turn left when it can: its first decided move (u(1) is committed at the
    # start) is a turn to the north-west
    left = api.run(s, "prefer:prefer=0", seed=2)
    assert [p[2] - p[1] for p in left.paths] == [12 - 1] * 3
    exp = api.experiment(s, strategies="prefer,prefer:prefer=2,random", runs=3, seed=1)
    assert exp.strategies == ("prefer", "prefer:prefer=2", "random")
    assert exp["prefer"].found.shape == (3, 21)
    with pytest.raises(ConfigError, match="prefer in 'prefer:prefer=3' must be 0, 1 or 2"):
        api.run(s, "prefer:prefer=3")


def test_after_the_test_it_is_unknown_again():
    assert "prefer" not in STRATEGIES
    with pytest.raises(api.ScenarioError, match="unknown strategy 'prefer'"):
        api.run(api.scenario(), "prefer")


def test_the_planner_module_keeps_its_names():
    planner = importlib.import_module("mission_ctrl.search.planner")
    for name in ("PlannerParams", "STRATEGIES", "Strategy", "TIE_TOLERANCE", "choose",
                 "decision_values", "distinct_tree_cells", "look_ahead_tree", "tree_cells"):
        assert hasattr(planner, name), name
    assert planner.STRATEGIES is STRATEGIES
