"""Under ``comparison = "feasibility_first"`` a feasible row outranks every infeasible one.

Parametrized over the registry: every registered optimizer (presets included) and
every registered strategy, each strategy attached to a registered optimizer that
offers its hook points.  Two checks:

* **invariants** - an observer strategy (defined here, attached last) checks after
  every selection and at every iteration's end: the global best is ranked first
  among the personal bests, a feasible personal best is never replaced by an
  infeasible one, the best is feasible as soon as any row was, and
  ``state.best_index`` names a feasible row whenever one exists;
* **only the rule ranks** - the trap problem gives infeasible rows a fitness far
  *below* every feasible one (``+SHIFT``) or far above it (``-SHIFT``).  Under
  feasibility first only the order of violation, then fitness among equal
  violation, may matter, and both versions order rows identically, so every
  evaluated point must be the same in both runs.  A plugin that ranks by fitness
  alone anywhere (an elite, a chain order, a tie-break) follows the infeasible rows
  in one run and not in the other.

GQI (and a preset that contains it) is exempt from the second check only: its kernel
(Eq. 31) interpolates the fitness *values* of its references by design, so shifting
them moves its points.
"""

from __future__ import annotations

import numpy as np
import pytest
from _strategy_util import BlockSphere

from mtjo_bench.framework.loop import Budget, EpsilonSchedule, run_search
from mtjo_bench.framework.optimizer import FRAMEWORK_HOOKS, Strategy
from mtjo_bench.framework.problem import Evaluation
from mtjo_bench.framework.registry import Preset, get_host

HOST = get_host()
SHIFT = 1e4
#: strategies that use fitness values (not only their order) by design
VALUE_BASED = {"gqi": "the GQI kernel interpolates fitness values (Eq. 31)"}


class Trap(BlockSphere):
    """Shifted sphere over ``y'_1..y'_K, z'_1..z'_K``; infeasible where ``y'_1 > 0``.

    The unconstrained optimum (all 2) is infeasible.  Infeasible rows get
    ``fitness + shift``; ``block_risks`` has exact ties (clipped at 0), so
    tie-breaks between individuals are exercised too.
    """

    name = "trap"

    def __init__(self, shift: float = 0.0) -> None:
        super().__init__(BlockSphere.Params(blocks=4))
        self.shift = shift
        self.seen: list[np.ndarray] = []

    def bounds(self, agent=0):
        d = 2 * self.params.blocks
        return np.full(d, -5.0), np.full(d, 5.0)

    def evaluate(self, X, agent=0, team=None):
        X = np.asarray(X, dtype=float)
        self.seen.append(X.copy())
        v = np.maximum(X[:, 0], 0.0)
        f = np.sum((X - 2.0) ** 2, axis=1) + np.where(v > 0, self.shift, 0.0)
        return Evaluation(f, v, {})

    def block_risks(self, X, agent=0, team=None):
        X = np.atleast_2d(X)
        K = self.params.blocks
        return {"obstacle": np.clip(-X[:, K:] / 5.0, 0.0, 1.0),
                "cooperation": np.clip(X[:, :K] / 5.0, 0.0, 1.0)}


def _ff_first(f, v, g, w) -> bool:
    """(f, v) is not worse than (g, w) under feasibility first."""
    return v < w or (v == w and f <= g)


class Observer(Strategy):
    """Checks the feasibility-first invariants at both framework hook points."""

    name = "ff_observer"
    requires = frozenset(FRAMEWORK_HOOKS)

    def setup(self, state, ctx) -> None:
        self.checks = 0
        self.seen_feasible = bool(np.any(state.pbest_v == 0))
        self.pbest_v = state.pbest_v.copy()
        self._check(state)

    def _check(self, state) -> None:
        self.checks += 1
        self.seen_feasible |= bool(np.any(state.pbest_v == 0))
        was = self.pbest_v == 0
        assert np.all(state.pbest_v[was] == 0), "a feasible personal best was replaced by an infeasible one"
        self.pbest_v = state.pbest_v.copy()
        j = int(np.lexsort((state.pbest_f, state.pbest_v))[0])
        assert _ff_first(state.best_f, state.best_v, state.pbest_f[j], state.pbest_v[j]), (
            f"global best (f={state.best_f}, v={state.best_v}) is outranked by personal best "
            f"(f={state.pbest_f[j]}, v={state.pbest_v[j]})")
        if self.seen_feasible:
            assert state.best_v == 0, "a feasible row was found but the best is infeasible"
        if np.any(state.violation == 0):
            assert state.violation[state.best_index] == 0, "best_index names an infeasible row"

    def after_update(self, state, ctx) -> None:
        self._check(state)

    def end_of_iteration(self, state, ctx) -> None:
        self._check(state)


def _optimizer(name: str):
    entry = HOST.optimizers.get(name).obj
    if isinstance(entry, Preset):
        cls = HOST.optimizers.get(entry.optimizer).obj
        strategies = [_strategy(s, p) for s, p in entry.strategies]
        return cls(cls.Params.model_validate(entry.params)), strategies
    return entry(entry.Params()), []


def _strategy(name: str, params=None):
    cls = HOST.strategies.get(name).obj
    return cls(cls.Params.model_validate(params or {}))


def _host_for(strategy: str) -> str:
    """The first registered optimizer class offering every hook point the strategy needs."""
    needs = HOST.strategies.get(strategy).obj.requires
    for e in HOST.optimizers.entries():
        if not isinstance(e.obj, Preset) and needs <= (e.obj.hook_points | FRAMEWORK_HOOKS):
            return e.name
    raise AssertionError(f"no registered optimizer offers {sorted(needs)} for strategy {strategy!r}")


CASES = [(o, None) for o in HOST.optimizers.names()] + [(_host_for(s), s) for s in HOST.strategies.names()]
IDS = [o if s is None else f"{s}@{o}" for o, s in CASES]


def _value_based(case) -> bool:
    """The case runs a strategy of VALUE_BASED (alone or inside a preset)."""
    opt_name, strategy = case
    entry = HOST.optimizers.get(opt_name).obj
    inside = {s for s, _ in entry.strategies} if isinstance(entry, Preset) else set()
    return bool(({strategy} | inside) & set(VALUE_BASED))


RANK_ONLY = [(c, i) for c, i in zip(CASES, IDS) if not _value_based(c)]


def _run(opt_name: str, strategy: str | None, shift: float, seed: int = 11, comparison="feasibility_first"):
    problem = Trap(shift=shift)
    opt, strategies = _optimizer(opt_name)
    if strategy is not None:
        strategies.append(_strategy(strategy))
    observer = Observer(Observer.Params())
    # theta = 0: eps(0) is the least initial violation, 0 here (half the box is feasible),
    # so the epsilon rule is Deb's rule throughout, reached through EpsilonLevel objects
    out = run_search(problem, [opt], [strategies + [observer]], Budget(iterations=25), 16,
                     [np.random.default_rng(seed)], comparison=comparison,
                     epsilon=EpsilonSchedule(theta=0.0) if comparison == "epsilon" else None)
    return problem, out, observer


@pytest.mark.parametrize(("opt_name", "strategy"), CASES, ids=IDS)
def test_feasible_rows_outrank_infeasible_ones(opt_name, strategy):
    problem, out, observer = _run(opt_name, strategy, SHIFT)
    assert observer.checks == 1 + 2 * 25
    seen = np.concatenate(problem.seen)
    assert np.any(seen[:, 0] > 0) and np.any(seen[:, 0] <= 0), "the trap must offer both kinds of rows"
    assert out.agents[0].violation == 0, "a feasible row was evaluated, the result must be feasible"


@pytest.mark.parametrize(("opt_name", "strategy"), [c for c, _ in RANK_ONLY], ids=[i for _, i in RANK_ONLY])
def test_only_the_rule_ranks(opt_name, strategy):
    low, _, _ = _run(opt_name, strategy, SHIFT)
    high, _, _ = _run(opt_name, strategy, -SHIFT)
    assert len(low.seen) == len(high.seen)
    for a, b in zip(low.seen, high.seen):
        np.testing.assert_array_equal(a, b, err_msg=f"{opt_name}: the fitness of infeasible rows changed the search")


@pytest.mark.parametrize(("opt_name", "strategy"), [c for c, _ in RANK_ONLY], ids=[i for _, i in RANK_ONLY])
def test_epsilon_rule_reaches_every_ranking(opt_name, strategy):
    """At level 0 the epsilon rule is Deb's: a plugin that tests ``comparison ==
    "feasibility_first"`` instead of ranking through ``ranking()``/``better()`` falls back
    to fitness under the epsilon rule, and the shifted fitness of infeasible rows shows."""
    low, out, _ = _run(opt_name, strategy, SHIFT, comparison="epsilon")
    high, _, _ = _run(opt_name, strategy, -SHIFT, comparison="epsilon")
    ff, _, _ = _run(opt_name, strategy, SHIFT)
    assert out.agents[0].violation == 0
    assert len(low.seen) == len(high.seen) == len(ff.seen)
    for a, b, c in zip(low.seen, high.seen, ff.seen):
        np.testing.assert_array_equal(a, b, err_msg=f"{opt_name}: the fitness of infeasible rows changed the search")
        np.testing.assert_array_equal(a, c, err_msg=f"{opt_name}: epsilon at level 0 differs from feasibility first")


def test_value_based_exemptions_are_registered():
    assert set(VALUE_BASED) <= set(HOST.strategies.names())
