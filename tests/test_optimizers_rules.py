"""Update rules against values recomputed by hand for one step.

Each test builds a tiny :class:`SearchState`, calls ``step`` with a seeded generator,
and recomputes the paper's equations row by row (scalar loops, no shared code)
from a clone of that generator, following the draw order documented in each
optimizer's module docstring.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from _optimizer_helpers import hand_context, hand_state, optimizer, problem, run
from mtjo_bench.plugins.optimizers._levy import levy_steps, mantegna_sigma
from mtjo_bench.plugins.optimizers.fto import cutoff_mask
from mtjo_bench.plugins.optimizers.ssa import c1_schedule


def _sphere(x):
    return float(np.sum(np.asarray(x) ** 2))


def _population(seed, n, d, lo, hi):
    X = np.random.default_rng(seed).uniform(lo, hi, (n, d))
    return X, np.sum(X * X, axis=1)


# -- Levy (HHO, FTO) -------------------------------------------------------
def test_mantegna_sigma_values():
    assert mantegna_sigma(1.5) == pytest.approx(0.696575, abs=2e-6)
    assert mantegna_sigma(1.0) == pytest.approx(1.0, rel=1e-12)  # Gamma(2) sin(pi/2) / (Gamma(1) 1 2^0)
    with pytest.raises(ValueError, match="beta"):
        mantegna_sigma(2.5)


def test_levy_steps_draw_u_then_v():
    got = levy_steps(np.random.default_rng(3), (2, 3), 1.5)
    rng = np.random.default_rng(3)
    u = rng.standard_normal((2, 3)) * 0.6965745025576967
    v = rng.standard_normal((2, 3))
    np.testing.assert_allclose(got, u / np.abs(v) ** (1 / 1.5), rtol=1e-12)


# -- HHO -------------------------------------------------------------------
def test_hho_step_matches_equations_and_counts_dives():
    n, d, lo, hi, progress = 40, 3, -5.0, 5.0, 0.2
    X, f = _population(7, n, d, lo, hi)
    state = hand_state(X, f, lo, hi, seed=11, progress=progress)
    ctx = hand_context(problem("sphere", d, lower=lo, upper=hi, shift=False), state)
    out = optimizer("hho").step(state, ctx)

    rng = np.random.default_rng(11)
    E0 = rng.uniform(-1.0, 1.0, n)
    q, r, r5 = rng.random(n), rng.random(n), rng.random(n)
    r1, r2, r3, r4 = rng.random((4, n))
    k = rng.integers(0, n, n)
    S = rng.random((n, d))
    LF = 0.01 * levy_steps(rng, (n, d), 1.5)
    rabbit, Xm = X[np.argmin(f)], X.mean(axis=0)
    branches, extra = set(), 0
    for i in range(n):
        E = 2 * (1 - progress) * E0[i]
        J = 2 * (1 - r5[i])
        x = X[i]
        if abs(E) >= 1:
            if q[i] >= 0.5:
                new, b = X[k[i]] - r1[i] * np.abs(X[k[i]] - 2 * r2[i] * x), "explore_rand"
            else:
                new, b = (rabbit - Xm) - r3[i] * (lo + r4[i] * (hi - lo)), "explore_mean"
        elif r[i] >= 0.5:
            if abs(E) >= 0.5:
                new, b = (rabbit - x) - E * np.abs(J * rabbit - x), "soft"
            else:
                new, b = rabbit - E * np.abs(rabbit - x), "hard"
        else:
            base = x if abs(E) >= 0.5 else Xm
            b = "soft_dive" if abs(E) >= 0.5 else "hard_dive"
            Y = np.clip(rabbit - E * np.abs(J * rabbit - base), lo, hi)
            if _sphere(Y) < f[i]:
                new = Y
            else:
                extra += 1
                Z = np.clip(rabbit - E * np.abs(J * rabbit - base) + S[i] * LF[i], lo, hi)
                new = Z if _sphere(Z) < f[i] else None
        branches.add(b)
        if new is None:  # failed dives: handed back as it is, with its current evaluation
            np.testing.assert_array_equal(out.X[i], X[i], err_msg=f"hawk {i}: failed dives must leave it in place")
            assert out.evaluated[i] and out.fitness[i] == f[i] and out.violation[i] == 0.0
        else:
            assert out.evaluated[i]
            np.testing.assert_allclose(out.X[i], np.clip(new, lo, hi), rtol=1e-12, err_msg=f"hawk {i} ({b})")
            assert out.fitness[i] == pytest.approx(_sphere(np.clip(new, lo, hi)), rel=1e-12)
    assert branches == {"explore_rand", "explore_mean", "soft", "hard", "soft_dive", "hard_dive"}
    assert extra > 0
    assert ctx.evaluations == n + extra


def test_hho_mean_is_per_dimension_vector():
    # q < 0.5 exploration: X' = (X_r - X_m) - r3 (lb + r4 (ub - lb)) with X_m = (5, 30)
    X = np.array([[1.0, 10.0], [3.0, 20.0], [5.0, 30.0], [7.0, 40.0], [9.0, 50.0]])
    state = hand_state(X, np.sum(X * X, axis=1), -100, 100, seed=2, progress=0.0)
    out = optimizer("hho").step(state, hand_context(problem("sphere", 2, shift=False), state))
    rng = np.random.default_rng(2)
    E = 2 * rng.uniform(-1, 1, 5)
    q = rng.random(5)
    rng.random(5), rng.random(5)
    r1, r2, r3, r4 = rng.random((4, 5))
    rows = np.flatnonzero((np.abs(E) >= 1) & (q < 0.5))
    assert rows.size > 0, "seed 2 must give a mean-based exploration row"
    for i in rows:
        want = (X[0] - np.array([5.0, 30.0])) - r3[i] * (-100 + r4[i] * 200)
        np.testing.assert_allclose(out.X[i], np.clip(want, -100, 100), rtol=1e-12)


# -- WOA -------------------------------------------------------------------
def test_woa_step_spiral_encircle_search():
    n, d, lo, hi, progress = 16, 3, -5.0, 5.0, 0.3
    X, f = _population(5, n, d, lo, hi)
    state = hand_state(X, f, lo, hi, seed=9, progress=progress)
    got = optimizer("woa").step(state, None)
    rng = np.random.default_rng(9)
    r1, r2, p = rng.random(n), rng.random(n), rng.random(n)
    l = -1.0 + 2.0 * rng.random(n)
    k = rng.integers(0, n, n)
    best = X[np.argmin(f)]
    a = 2 * (1 - progress)
    seen = set()
    for i in range(n):
        A, C = 2 * a * r1[i] - a, 2 * r2[i]
        if p[i] >= 0.5:
            want = np.abs(best - X[i]) * math.exp(l[i]) * math.cos(2 * math.pi * l[i]) + best
            seen.add("spiral")
        elif abs(A) < 1:
            want = best - A * np.abs(C * best - X[i])
            seen.add("encircle")
        else:
            want = X[k[i]] - A * np.abs(C * X[k[i]] - X[i])
            seen.add("search")
        np.testing.assert_allclose(got[i], want, rtol=1e-12, err_msg=f"whale {i}")
    assert seen == {"spiral", "encircle", "search"}


def test_woa_spiral_by_hand_numbers():
    # whale 0 at (1, 2), best at the origin: X' = (1, 2) e^l cos(2 pi l)
    X = np.array([[1.0, 2.0], [0.0, 0.0]])
    state = hand_state(X, [5.0, 0.0], -10, 10, seed=0, progress=0.0)
    rng = np.random.default_rng(0)
    r1, r2, p = rng.random(2), rng.random(2), rng.random(2)
    l = -1 + 2 * rng.random(2)
    assert p[0] >= 0.5, "seed 0 must put whale 0 on the spiral"
    got = optimizer("woa").step(state, None)
    np.testing.assert_allclose(got[0], np.array([1.0, 2.0]) * math.exp(l[0]) * math.cos(2 * math.pi * l[0]), rtol=1e-12)


# -- SSA / ISSA ------------------------------------------------------------
def test_ssa_c1_schedule():
    assert c1_schedule(0.0) == 2.0
    assert c1_schedule(0.25) == pytest.approx(2 * math.exp(-1.0), rel=1e-15)
    assert c1_schedule(0.5) == pytest.approx(2 * math.exp(-4.0), rel=1e-15)
    assert c1_schedule(1.0) == pytest.approx(2 * math.exp(-16.0), rel=1e-15)


def test_ssa_step_leaders_and_followers():
    n, d, lo, hi, progress = 5, 2, -4.0, 6.0, 0.25
    X, f = _population(1, n, d, lo, hi)
    state = hand_state(X, f, lo, hi, seed=4, progress=progress)
    got = optimizer("ssa").step(state, None)
    rng = np.random.default_rng(4)
    c2, c3 = rng.random((2, d)), rng.random((2, d))
    c1 = 2 * math.exp(-1.0)
    F = X[np.argmin(f)]
    want = X.copy()
    for i in range(2):
        for j in range(d):
            s = c1 * ((hi - lo) * c2[i, j] + lo)
            want[i, j] = F[j] + s if c3[i, j] >= 0.5 else F[j] - s
    for i in range(2, n):
        want[i] = (X[i] + want[i - 1]) / 2
    np.testing.assert_allclose(got, want, rtol=1e-12)


@pytest.mark.parametrize("n", [6, 7, 11])  # odd n: ISSA rounded 3.5 and 5.5 up where SSA takes floor(n / 2)
def test_issa_reduces_to_ssa_on_a_ranked_chain(n):
    d = 3
    X, f = _population(8, n, d, -5, 5)
    order = np.argsort(f)
    X, f = X[order], f[order]
    ssa = optimizer("ssa").step(hand_state(X, f, -5, 5, seed=3, progress=0.4), None)
    st = hand_state(X, f, -5, 5, seed=3, progress=0.4)
    issa = optimizer("issa", p_pion=0.5, p_foll=0.0).step(st, hand_context(problem("sphere", d), st))
    np.testing.assert_allclose(issa, ssa, rtol=1e-12)


def test_issa_food_followers():
    n, d = 10, 2
    X, f = _population(2, n, d, -5, 5)
    st = hand_state(X, f, -5, 5, seed=6, progress=0.1)
    got = optimizer("issa", p_pion=0.3, p_foll=1.0).step(st, hand_context(problem("sphere", d), st))
    order = np.argsort(f, kind="stable")
    rng = np.random.default_rng(6)
    rng.random((3, d)), rng.random((3, d))
    rng.random(n - 3)
    r = rng.random((n - 3, d))
    F = X[order[0]]
    for j, i in enumerate(order[3:]):
        np.testing.assert_allclose(got[i], X[i] + r[j] * (F - X[i]), rtol=1e-12)


# -- FTO -------------------------------------------------------------------
def test_fto_cutoff_mask():
    assert cutoff_mask(10, 0.9).tolist() == [1, 1, 1, 1, 1, 1]  # K = 6, ceil(5.4) = 6
    assert cutoff_mask(10, 0.5).tolist() == [1, 1, 1, 0, 0, 0]
    assert cutoff_mask(10, 0.1).tolist() == [1, 0, 0, 0, 0, 0]


@pytest.mark.parametrize("comparison", ["fitness", "feasibility_first"])
def test_fto_unfiltered_mixing_is_the_solution_domain_move(comparison):
    n, d = 8, 5
    X, f = _population(3, n, d, -5, 5)
    state = hand_state(X, f, -5, 5, seed=12, progress=0.0, comparison=comparison)
    # the two fittest rows are infeasible: under feasibility first they are no elite
    fittest = np.argsort(f, kind="stable")[:2]
    state.violation.base[fittest] = 1.0  # as the framework writes (the view plugins see is read-only)
    ctx = hand_context(problem("sphere", d), state)
    got = optimizer("fto", kappa_start=1.0, kappa_end=1.0, alpha0=0.0, elite_ratio=0.25).step(state, ctx)
    rng = np.random.default_rng(12)
    elite = np.lexsort((f, state.violation))[:2] if comparison == "feasibility_first" else fittest
    assert (comparison == "fitness") == bool(set(elite) & set(fittest))
    e = elite[rng.integers(0, 2, n)]
    a = rng.integers(0, n, n)
    b = (a + 1 + rng.integers(0, n - 1, n)) % n
    assert np.all(a != b)
    np.testing.assert_allclose(got, X + 0.5 * (X[e] - X) + 0.5 * (X[a] - X[b]), rtol=1e-10, atol=1e-12)


# -- PSO -------------------------------------------------------------------
def test_pso_velocity_update_by_hand():
    X = np.array([[0.0, 0.0], [1.0, -1.0]])
    pbest = np.array([[1.0, 1.0], [4.0, -1.0]])
    v0 = np.array([[1.0, -1.0], [0.0, 0.5]])
    state = hand_state(X, [3.0, 1.0], -5, 5, seed=21, progress=0.5, pbest_X=pbest)
    g = state.best_x
    np.testing.assert_array_equal(g, [1.0, -1.0])
    opt = optimizer("pso")
    opt.setup(state, None)
    np.testing.assert_array_equal(state.memory["velocity"], 0.0)
    state.memory["velocity"] = v0.copy()
    got = opt.step(state, None)
    rng = np.random.default_rng(21)
    r1, r2 = rng.random((2, 2)), rng.random((2, 2))
    w = 0.65  # 0.9 + (0.4 - 0.9) * 0.5
    v = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            raw = w * v0[i, j] + 2 * r1[i, j] * (pbest[i, j] - X[i, j]) + 2 * r2[i, j] * (g[j] - X[i, j])
            v[i, j] = min(max(raw, -2.0), 2.0)  # v_max = 0.2 * (5 - (-5))
    # particle 1 sits on the global best: only inertia and its own pull (pbest - x = (3, 0)) act
    assert v[1, 1] == pytest.approx(w * 0.5, rel=1e-12)
    np.testing.assert_allclose(state.memory["velocity"], v, rtol=1e-12)
    np.testing.assert_allclose(got, X + v, rtol=1e-12)


@pytest.mark.parametrize("rule", ["reverse", "zero", "keep"])
def test_pso_velocity_of_a_move_leaving_the_box(rule):
    # particle 0 sits near the upper bound and is pulled past it in column 0 only
    X = np.array([[4.5, 0.0], [-1.0, 1.0]])
    pbest = np.array([[4.5, 0.0], [-1.0, 1.0]])
    v0 = np.array([[1.5, 0.0], [-0.5, 0.0]])
    state = hand_state(X, [0.5, 2.0], -5, 5, seed=4, progress=0.0, pbest_X=pbest)
    state.memory["velocity"] = v0.copy()
    got = optimizer("pso", bound_velocity=rule).step(state, None)
    rng = np.random.default_rng(4)
    r1, r2 = rng.random((2, 2)), rng.random((2, 2))
    raw = np.clip(0.9 * v0 + 2 * r1 * (pbest - X) + 2 * r2 * (X[0] - X), -2.0, 2.0)
    np.testing.assert_allclose(got, X + raw, rtol=1e-12)  # the move itself; the framework repairs it
    out = (X + raw < -5) | (X + raw > 5)
    assert out.tolist() == [[True, False], [False, False]]
    factor = {"reverse": -0.5, "zero": 0.0, "keep": 1.0}[rule]
    np.testing.assert_allclose(state.memory["velocity"], np.where(out, factor * raw, raw), rtol=1e-12)


def test_pso_does_not_settle_on_a_bound_of_the_shifted_sphere():
    # the old rule (keep the velocity that points out of the box) left 2 of these 8 runs
    # with a coordinate on the bound and a cost above 1000; the default reaches the optimum
    prob = problem("sphere", 10)
    def finals(rule):
        return [run("pso", prob, iterations=1000, population=20, seed=s, bound_velocity=rule) for s in range(8)]
    default = finals("reverse")
    assert max(o.agents[0].fitness for o in default) < 1e-6
    assert not any(np.isin(o.agents[0].best_x, [-100.0, 100.0]).any() for o in default)
    assert sum(np.isin(o.agents[0].best_x, [-100.0, 100.0]).any() for o in finals("keep")) >= 1


# -- random search -----------------------------------------------------------
def test_random_search_redraws_every_row_uniformly():
    n, d = 6, 3
    X, f = _population(4, n, d, -5, 5)
    got = optimizer("random_search").step(hand_state(X, f, -5, 5, seed=9), None)
    want = [[-5.0 + u * 10.0 for u in row] for row in np.random.default_rng(9).random((n, d))]
    np.testing.assert_allclose(got, want, rtol=1e-15)


def test_leaders_are_counted_by_floor_of_the_exact_product():
    from mtjo_bench.plugins.optimizers.ssa import leader_count

    # 0.3 * 30 is 8.999999999999998 in binary: nine leaders, as the ratio means, not eight
    assert [leader_count(0.3, n) for n in (30, 100, 7, 1)] == [9, 30, 2, 1]
    assert [leader_count(0.5, n) for n in (6, 7, 11)] == [3, 3, 5]
    assert leader_count(0.999, 3) == 2
