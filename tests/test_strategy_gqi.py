"""GQI: the case analysis on hand-made triples, fallbacks and the acceptance rule."""

from __future__ import annotations

import numpy as np
import pytest

from _strategy_util import make_state
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.optimizer import framework_set
from mtjo_bench.framework.registry import get_host
from mtjo_bench.plugins.optimizers.tjo import TJO, TJOParams
from mtjo_bench.plugins.strategies.gqi import GQI, GQIParams, gqi_point, interp

LO, HI = np.array([-10.0]), np.array([10.0])


def point(xi, xj, xk, fi, fj, fk, lo=LO, hi=HI, seed=0, **kw):
    return gqi_point(np.array([xi]), np.array([xj]), np.array([xk]), fi, fj, fk, lo, hi,
                     np.random.default_rng(seed), **kw)[0]


# expected values computed by hand from Eq. 31 (eps negligible)
CASES = [
    # case 1, x_i between x_j and x_k: num = -9 + 16 + 10 = 17, den = 2 (-3 + 4 + 10) = 22
    ("between", (1.0, 0.0, 3.0, 1.0, 2.0, 10.0), 17.0 / 22.0),
    # case 2, x_k >= x_j >= x_i, I = 1 / -2 = -0.5 < x_j: kept
    ("ascending_keep", (0.0, 1.0, 2.0, 1.0, 2.0, 4.0), -0.5),
    # case 2, I = 2.5 / 1 >= x_j: Interp(0, 1, -2) = 2.5 / (2 (3 - 4 - 2.5)) = -2.5 / 7
    ("ascending_extrapolate", (0.0, 1.0, 2.0, 1.0, 2.0, 2.5), -2.5 / 7.0),
    # case 3, x_i >= x_j >= x_k, I = 1 / 2 = 0.5 > x_j: kept
    ("descending_keep", (0.0, -1.0, -2.0, 1.0, 2.0, 4.0), 0.5),
    # case 3, I = -2.5 <= x_j: Interp(0, -1, 2) = 2.5 / (2 (-3 + 4 + 2.5)) = 2.5 / 7
    ("descending_extrapolate", (0.0, -1.0, -2.0, 1.0, 2.0, 2.5), 2.5 / 7.0),
    # case 4a, x_j >= x_k >= x_i: Interp(0, -1, 1) = -1 / (2 (-2 + 2 + 3)) = -1/6
    ("k_middle_low", (0.0, 2.0, 1.0, 1.0, 2.0, 3.0), -1.0 / 6.0),
    # case 4b, x_i >= x_k >= x_j: Interp(2, 3, 1) = -13 / (2 (2 - 2 - 3)) = 13/6
    ("k_middle_high", (2.0, 0.0, 1.0, 1.0, 2.0, 3.0), 13.0 / 6.0),
]


@pytest.mark.parametrize("name,args,expected", CASES, ids=[c[0] for c in CASES])
def test_each_case_matches_hand_computation(name, args, expected):
    assert point(*args) == pytest.approx(expected, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name,args,expected", CASES, ids=[c[0] for c in CASES])
def test_argument_order_does_not_matter(name, args, expected):
    xi, xj, xk, fi, fj, fk = args
    assert point(xk, xi, xj, fk, fi, fj) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_vectorized_over_dimensions_equals_scalar_calls():
    cols = np.array([c[1][:3] for c in CASES]).T  # (3, d)
    f = np.array([1.0, 2.0, 3.0])
    # one fitness triple for all dimensions, as in the strategy
    d = cols.shape[1]
    out = gqi_point(cols[0], cols[1], cols[2], f[0], f[1], f[2], np.full(d, -10.0), np.full(d, 10.0),
                    np.random.default_rng(1))
    single = [point(*cols[:, j], *f) for j in range(d)]
    np.testing.assert_allclose(out, single, rtol=1e-12)


def test_degenerate_denominator():
    # equal coordinates: no curvature information
    assert point(1.5, 1.5, 1.5, 1.0, 2.0, 3.0) == 1.5
    value, degenerate = interp(np.array(1.5), np.array(1.5), np.array(1.5), 1.0, 2.0, 3.0)
    assert bool(degenerate) and value == 0.0  # the raw kernel gives 0 / eps
    # equal fitness: the parabola is flat
    assert point(0.3, 1.0, -1.0, 2.0, 2.0, 2.0) == 0.3
    # uniform option: a draw inside the bounds, from the generator given
    expected = LO + np.random.default_rng(7).random(1) * (HI - LO)
    assert point(1.5, 1.5, 1.5, 1.0, 2.0, 3.0, seed=7, on_degenerate="uniform") == pytest.approx(expected[0])


def test_out_of_bounds_and_nonfinite_fall_back_to_uniform():
    lo, hi = np.array([0.8]), np.array([3.0])
    expected = lo + np.random.default_rng(5).random(1) * (hi - lo)
    # the case-1 value 17/22 lies below the lower bound 0.8
    assert point(1.0, 0.0, 3.0, 1.0, 2.0, 10.0, lo=lo, hi=hi, seed=5) == pytest.approx(expected[0])
    # an infinite fitness label makes the kernel NaN
    v = point(1.0, 0.0, 3.0, 1.0, 2.0, np.inf, lo=lo, hi=hi, seed=5)
    assert v == pytest.approx(expected[0])


def _sphere(dim=3):
    return get_host().problems.get("sphere").obj.from_params({"dim": dim, "shift": False})


def test_rejects_a_worse_point_and_leaves_the_population_alone():
    X = np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 3.0], [-1.5, 2.5, -0.5]])
    strat = GQI(GQIParams())
    ctx, st = make_state(_sphere(), 3, X=X, strategies=[strat])
    framework_set(st, "stall", 10)
    before = (st.X.copy(), st.fitness.copy(), st.best_f)
    strat.end_of_iteration(st, ctx)
    assert strat.stats["triggers"] == 1
    assert strat.stats.get("accepted", 0) == 0
    np.testing.assert_array_equal(st.X, before[0])
    assert st.best_f == before[2] == 0.0


def test_accepts_a_strictly_better_point_on_the_worst_row():
    X = np.array([[1.0, 1.0, 1.0], [-1.1, -1.1, -1.1], [2.0, 2.0, 2.0]])
    strat = GQI(GQIParams())
    ctx, st = make_state(_sphere(), 3, X=X, strategies=[strat])
    framework_set(st, "progress", 0.9)  # late stage
    f = st.fitness.copy()
    expected = gqi_point(X[0], X[1], X[2], f[0], f[1], f[2], st.lower, st.upper, np.random.default_rng(0))
    strat.end_of_iteration(st, ctx)
    new_f = float(np.sum(expected**2))
    assert new_f < f[0]
    assert strat.stats["accepted"] == 1 and ctx.evaluations == 4
    np.testing.assert_allclose(st.X[2], expected)  # the worst row was replaced
    np.testing.assert_array_equal(st.X[0], X[0])  # the old best stays
    assert st.best_f == pytest.approx(new_f)


def test_not_triggered_early_and_unstalled():
    strat = GQI(GQIParams())
    ctx, st = make_state(_sphere(), 10, strategies=[strat])
    strat.setup(st, ctx)
    framework_set(st, "stall", 4)  # this iteration makes 5 stalled ones: not > 5
    framework_set(st, "progress", 0.7)
    strat.end_of_iteration(st, ctx)
    assert strat.stats == {} and ctx.evaluations == 10


def test_stall_trigger_counts_the_iteration_now_ending():
    """Algorithm 1 updates the stagnation counter before testing the GQI trigger."""
    strat = GQI(GQIParams())
    ctx, st = make_state(_sphere(), 10, strategies=[strat])
    strat.setup(st, ctx)
    framework_set(st, "progress", 0.3)
    framework_set(st, "stall", 5)  # five stalled iterations before this one, and this one stalls too
    strat.end_of_iteration(st, ctx)
    assert strat.stats["triggers"] == 1
    # the best improved during this iteration: the counter is 0, whatever state.stall says
    strat2 = GQI(GQIParams())
    ctx2, st2 = make_state(_sphere(), 10, strategies=[strat2])
    strat2.setup(st2, ctx2)
    framework_set(st2, "progress", 0.3)
    framework_set(st2, "stall", 8)
    framework_set(st2, "best_f", st2.best_f - 1.0)
    strat2.end_of_iteration(st2, ctx2)
    assert strat2.stats == {} and ctx2.evaluations == 10
    assert strat2.stall_count(st2, ctx2) == 9  # next iteration compares with the new best


def test_best_never_gets_worse_over_a_run():
    strat = GQI(GQIParams(late_fraction=0.0, candidates=3))
    out = run_search(get_host().problems.get("rastrigin").obj.from_params({"dim": 6}),
                     [TJO(TJOParams())], [[strat]], Budget(iterations=40), 12, [np.random.default_rng(3)])
    best = out.agents[0].history[:, 2]
    assert np.all(np.diff(best) <= 0)
    assert strat.stats["triggers"] == 40
    st = strat.stats
    assert st["evaluations"] + st.get("identical_points", 0) + 3 * st.get("skipped_no_references", 0) == 120
    assert out.agents[0].evaluations == 12 + 40 * 12 + strat.stats["evaluations"]
