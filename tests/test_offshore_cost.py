"""The vectorized offshore cost equals the loop-based reference, component by component."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import offshore_reference as ref
from _offshore_util import scenario

PROBLEMS = {
    ("scenario1", "two_uav"): scenario("scenario1", "two_uav"),
    ("scenario2", "three_uav"): scenario("scenario2", "three_uav"),
    ("scenario2", "two_uav", "change"): scenario("scenario2", "two_uav", climb_cost="change"),
}
NAMES = ["length", "smoothness", "wind", "zone", "terrain", "distance"]


def _close(a: float, b: float) -> bool:
    if np.isinf(a) or np.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9 * max(1.0, abs(b))


@settings(max_examples=30, deadline=None, database=None)
@given(
    key=st.sampled_from(sorted(PROBLEMS)),
    n=st.integers(1, 6),
    agent_seed=st.integers(0, 2),
    unit=arrays(np.float64, (7, 20), elements=st.floats(0, 1)),
    team_unit=arrays(np.float64, (3, 20), elements=st.floats(0, 1)),
)
def test_vectorized_cost_matches_reference(key, n, agent_seed, unit, team_unit):
    prob = PROBLEMS[key]
    agent = agent_seed % prob.n_agents
    lo, hi = prob.bounds(agent)
    X = lo + unit[:n] * (hi - lo)
    team = []
    for j in range(prob.n_agents):
        lj, hj = prob.bounds(j)
        team.append(lj + team_unit[j] * (hj - lj))
    ev = prob.evaluate(X, agent, team)
    for i in range(n):
        comps, fit = ref.cost(prob, X[i], agent, team)
        for name in NAMES:
            assert _close(float(ev.components[name][i]), comps[name]), (name, ev.components[name][i], comps[name])
        assert _close(float(ev.fitness[i]), fit)
        # +inf fitness exactly when the reference finds a terrain collision
        assert np.isinf(ev.fitness[i]) == np.isinf(comps["terrain"])


def test_reference_sees_costly_random_paths():
    """Guard against a vacuous comparison: random paths do hit zones and terrain."""
    prob = PROBLEMS[("scenario2", "three_uav")]
    rng = np.random.default_rng(3)
    lo, hi = prob.bounds(0)
    X = lo + rng.random((40, lo.size)) * (hi - lo)
    ev = prob.evaluate(X, 0, [X[0], X[1], X[2]])
    assert (ev.components["zone"] > 0).any()
    assert np.isinf(ev.fitness).any() and np.isfinite(ev.fitness).any()
    assert (ev.components["smoothness"] > 0).any()


@pytest.mark.parametrize("agent", [0, 1])
def test_violation_zero_iff_components_clean(agent):
    prob = PROBLEMS[("scenario1", "two_uav")]
    rng = np.random.default_rng(5)
    lo, hi = prob.bounds(agent)
    X = lo + rng.random((60, lo.size)) * (hi - lo)
    team = [X[0], X[1]]
    ev = prob.evaluate(X, agent, team)
    c = ev.components
    clean = (c["zone"] == 0) & np.isfinite(ev.fitness) & (c["distance"] == 0) & (c["time_gap"] == 0) & (c["violation_limits"] == 0)
    np.testing.assert_array_equal(ev.violation == 0, clean)
