"""TJO (MTJO paper, Section 3.1): one step against its equations, and the sequential
self-adjustment against its vectorized form.

The reference recomputes every equation driver by driver with scalar loops from a
clone of the generator, in the draw order of ``plugins/optimizers/tjo.py``; it
shares no code with the optimizer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _optimizer_helpers import hand_context, hand_state, optimizer, problem
from mtjo_bench.plugins.optimizers.tjo import self_adjust


def self_adjust_sequential(X1, guides, follow, partners, coef):
    """Step 3 as the paper's loop runs it: drivers in order, positions updated in place."""
    X = [list(map(float, row)) for row in X1]
    for i in range(len(X)):
        k = int(partners[i])
        target = list(X[k]) if follow[i] else [float(g) for g in guides[k]]
        X[i] = [x + float(coef[i]) * (t - x) for x, t in zip(X[i], target)]
    return np.asarray(X, dtype=float).reshape(np.shape(X1))


@settings(max_examples=300, deadline=None)
@given(n=st.integers(1, 40), d=st.integers(1, 4), p_follow=st.floats(0.0, 1.0),
       seed=st.integers(0, 2**32 - 1))
def test_vectorized_self_adjustment_equals_the_sequential_loop(n, d, p_follow, seed):
    rng = np.random.default_rng(seed)
    X1 = rng.normal(0.0, 10.0, (n, d))
    guides = rng.normal(0.0, 10.0, (n, d))
    follow = rng.random(n) < p_follow
    partners = rng.integers(0, n, n)
    coef = rng.uniform(-2.0, 2.0, n)
    got = self_adjust(X1, guides, follow, partners, coef)
    np.testing.assert_array_equal(got, self_adjust_sequential(X1, guides, follow, partners, coef))


def test_self_adjustment_chain_uses_updated_positions():
    """Driver 2 follows driver 1, which follows driver 0: the updated values propagate."""
    X1 = np.array([[0.0], [10.0], [20.0]])
    guides = np.array([[100.0], [200.0], [300.0]])
    got = self_adjust(X1, guides, np.array([False, True, True]), np.array([2, 0, 1]), np.array([0.5, 0.5, 0.5]))
    # x0 -> guide of 2 (300): 150; x1 -> new x0: 10 + 0.5 (150 - 10) = 80; x2 -> new x1: 50
    np.testing.assert_array_equal(got, [[150.0], [80.0], [50.0]])


@pytest.mark.parametrize(("schedule", "g0", "g1", "a0", "a1"),
                         [("table1", 2.0, 0.0, 2.0, 0.0), ("text", 1.5, 0.5, 0.5, 1.5)])
@pytest.mark.parametrize("progress", [0.0, 0.35, 0.9])
def test_tjo_step_matches_equations(schedule, g0, g1, a0, a1, progress):
    n, d, lo, hi = 7, 3, -4.0, 6.0
    data = np.random.default_rng(5)
    X = data.uniform(lo, hi, (n, d))
    pbest = data.uniform(lo, hi, (n, d))
    f = np.sum(X * X, axis=1)
    state = hand_state(X, f, lo, hi, seed=17, progress=progress, pbest_X=pbest)
    ctx = hand_context(problem("sphere", d, lower=lo, upper=hi), state)
    got = optimizer("tjo", schedule=schedule).step(state, ctx)

    eta = progress
    gamma = g0 + (g1 - g0) * eta  # Eq. 12 (linear schedule)
    alpha = a0 + (a1 - a0) * eta  # Eq. 14
    o = state.best_x
    rng = np.random.default_rng(17)
    r3 = rng.uniform(0.0, 2 * math.pi, n)
    r4 = rng.uniform(0.0, 2 * math.pi, n)
    r2 = rng.random((n, d))
    R = rng.random(n)
    partners = rng.integers(0, n, n)
    r56 = rng.uniform(0.0, math.pi, n)
    r7 = rng.uniform(0.0, 2 * math.pi, n)
    # Eq. 10: guidance; Eq. 11: autonomous driving
    guide = [[(1 - eta) * pbest[i][j] + eta * o[j] for j in range(d)] for i in range(n)]
    XI = []
    for i in range(n):
        omega = gamma * (1 - eta) * math.exp(-eta) * math.sin(r3[i]) * math.cos(r4[i])
        XI.append([guide[i][j] + omega * (r2[i][j] * (hi - lo) + lo) for j in range(d)])
    # Eq. 13: self-adjustment, in place, drivers in order
    for i in range(n):
        k = int(partners[i])
        target = XI[k] if R[i] > 0.5 else guide[k]
        XI[i] = [XI[i][j] + gamma * math.sin(r56[i]) * (target[j] - XI[i][j]) for j in range(d)]
    # Eq. 14: enforcement
    want = [[guide[i][j] + alpha * math.sin(r7[i]) * (guide[i][j] - XI[i][j]) for j in range(d)]
            for i in range(n)]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
