"""The run loop: multi-agent coupling, budgets, selection rules, bound handling."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.loop import Budget, Context, _initial_state, better, run_search
from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams
from mtjo_bench.framework.problem import Evaluation, Problem, ProblemParams
from mtjo_bench.plugins.optimizers.random_search import RandomSearch
from mtjo_bench.plugins.optimizers.tjo import TJO, TJOParams


class _P(ProblemParams):
    pass


class Rendezvous(Problem):
    """Two agents in 2-D; each minimises its distance to the other's current best."""

    name = "rendezvous"
    Params = _P
    n_agents = 2

    def __init__(self) -> None:
        super().__init__(_P())
        self.calls: list[tuple[int, np.ndarray]] = []

    def bounds(self, agent=0):
        return np.full(2, -10.0), np.full(2, 10.0)

    def evaluate(self, X, agent=0, team=None):
        other = team[1 - agent]
        self.calls.append((agent, other.copy()))
        f = np.linalg.norm(X - other, axis=1) + 0.1 * np.abs(X[:, 0] - (3.0 if agent else -3.0))
        return Evaluation(f, np.zeros_like(f), {"gap": f})


def test_agents_alternate_and_see_each_others_current_best():
    p = Rendezvous()
    opts = [RandomSearch(RandomSearch.Params()) for _ in range(2)]
    rngs = [np.random.default_rng(1), np.random.default_rng(2)]
    out = run_search(p, opts, [[], []], Budget(iterations=4), 6, rngs)
    search_calls = p.calls[:-2]  # the last two are the final re-scoring
    assert [a for a, _ in search_calls] == [0, 1] * 5  # init + 4 iterations, agents in turn
    # agent 1 in iteration t is scored against agent 0's best after agent 0's update of t
    assert out.iterations == 4 and len(out.agents) == 2
    np.testing.assert_array_equal(p.calls[-1][1], out.agents[0].best_x)
    np.testing.assert_array_equal(p.calls[-2][1], out.agents[1].best_x)


def test_evaluation_budget_is_per_agent_and_exact():
    p = Rendezvous()
    opts = [TJO(TJOParams()) for _ in range(2)]
    out = run_search(p, opts, [[], []], Budget(evaluations=50), 8, [np.random.default_rng(3), np.random.default_rng(4)])
    assert [a.evaluations for a in out.agents] == [50, 50]
    assert out.evaluations == 100


def test_iterations_and_evaluations_together_stop_at_the_first_limit():
    p = Rendezvous()
    opts = [TJO(TJOParams()) for _ in range(2)]
    out = run_search(p, opts, [[], []], Budget(iterations=100, evaluations=40), 8,
                     [np.random.default_rng(3), np.random.default_rng(4)])
    assert out.iterations == 4  # 8 initial + 4 x 8 = 40
    out = run_search(p, opts, [[], []], Budget(iterations=2, evaluations=400), 8,
                     [np.random.default_rng(3), np.random.default_rng(4)])
    assert out.iterations == 2 and out.agents[0].evaluations == 24


class _Shift(Optimizer):
    name = "shift"
    Params = OptimizerParams
    selection = "replace"

    def step(self, state, ctx):
        return state.X + 1000.0  # always far out of bounds


def _fold(x: float, lo: float = -10.0, hi: float = 10.0) -> float:
    """Reflection at the bounds, one bounce at a time (reference for "reflect")."""
    while x < lo or x > hi:
        x = 2 * hi - x if x > hi else 2 * lo - x
    return x


@pytest.mark.parametrize("handling", ["clip", "reflect", "random"])
def test_bound_handling_keeps_rows_inside(handling):
    p = Rendezvous()
    seen = []
    orig = p.evaluate

    def spy(X, agent=0, team=None):
        seen.append(np.asarray(X).copy())
        return orig(X, agent, team)

    p.evaluate = spy
    run_search(p, [_Shift(OptimizerParams()) for _ in range(2)], [[], []], Budget(iterations=3), 5,
               [np.random.default_rng(0), np.random.default_rng(1)], bound_handling=handling)
    allx = np.concatenate(seen)
    assert allx.min() >= -10.0 and allx.max() <= 10.0
    # agent 0's batches (init, then iterations; the final re-scoring dropped): each is the
    # repaired previous one shifted by +1000 (selection "replace")
    own = seen[:-2][0::2]
    assert len(own) == 4
    for prev, new in zip(own, own[1:]):
        shifted = prev + 1000.0
        clipped = np.clip(shifted, -10.0, 10.0)
        folded = np.vectorize(_fold)(shifted)
        if handling == "clip":
            np.testing.assert_array_equal(new, clipped)
        elif handling == "reflect":
            np.testing.assert_allclose(new, folded, rtol=0, atol=1e-9)
            assert not np.allclose(new, clipped)
        else:  # a fresh uniform draw for every coordinate that left the box
            assert not np.any(np.isclose(new, clipped)) and not np.any(np.isclose(new, folded))


def test_replace_selection_keeps_personal_and_global_best():
    p = Rendezvous()
    out = run_search(p, [_Shift(OptimizerParams()) for _ in range(2)], [[], []], Budget(iterations=3), 5,
                     [np.random.default_rng(0), np.random.default_rng(1)])
    hist = out.agents[0].history
    assert np.all(np.diff(hist[:, 2]) <= 0)  # the population moved to a corner; the best stayed


def test_feasibility_first_rule():
    f_new, v_new = np.array([5.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0])
    f_old, v_old = np.array([1.0, 9.0, 3.0]), np.array([2.0, 0.0, 0.0])
    assert better(f_new, v_new, f_old, v_old, "feasibility_first").tolist() == [True, False, True]
    assert better(f_new, v_new, f_old, v_old, "fitness").tolist() == [False, True, True]


def test_context_cuts_a_batch_at_the_budget():
    p = Rendezvous()
    st = _initial_state(p, 0, 4, np.random.default_rng(0))
    ctx = Context(problem=p, agent=0, state=st, team=[np.zeros(2), np.ones(2)], max_evaluations=7)
    res = ctx.evaluate(np.zeros((10, 2)))
    assert res.evaluated.tolist() == [True] * 7 + [False] * 3
    assert np.isinf(res.fitness[7:]).all() and ctx.exhausted and ctx.remaining == 0
    again = ctx.evaluate(np.zeros((3, 2)))
    assert not again.evaluated.any() and ctx.evaluations == 7


class _Recorder(RandomSearch):
    """Random search that records the ``t`` and ``progress`` each iteration reads."""

    def step(self, state, ctx):
        self.seen.append((state.t, state.progress))
        return super().step(state, ctx)


@pytest.mark.parametrize("budget, expected", [
    # an iteration budget: t / T with t from 1, so the last iteration reads 1
    (Budget(iterations=5), [(t, t / 5) for t in range(1, 6)]),
    # an evaluation budget of N (T + 1): the share used before each iteration, below 1 throughout
    (Budget(evaluations=4 * 6), [(t, 4 * t / 24) for t in range(1, 6)]),
    # both: the further of the two
    (Budget(iterations=10, evaluations=4 * 6), [(t, max(t / 10, 4 * t / 24)) for t in range(1, 6)]),
])
def test_progress_is_t_over_T_or_the_evaluations_used_before_the_iteration(budget, expected):
    from mtjo_bench.plugins.problems.test_functions import TEST_FUNCTIONS

    cls = next(c for c in TEST_FUNCTIONS if c.name == "sphere")
    opt = _Recorder(RandomSearch.Params())
    opt.seen = []
    run_search(cls(cls.Params(dim=2)), [opt], [[]], budget, 4, [np.random.default_rng(0)])
    assert [t for t, _ in opt.seen] == [t for t, _ in expected]
    assert [p for _, p in opt.seen] == pytest.approx([p for _, p in expected], rel=1e-15)
