"""``tools/perf_scaling.py``: the problems it times are valid ones (its scaling section crashed on a
fleet that validation refuses: ends 80 km apart under a 40 km communication distance)."""

from __future__ import annotations

import numpy as np
import pytest

from _tools import load_tool


@pytest.mark.parametrize("uavs", [2, 3, 5, 8])
def test_the_scaling_sections_spread_fleets_validate_and_evaluate(uavs):
    tool = load_tool("perf_scaling")
    prob = tool.problem(uavs)
    assert prob.n_agents == uavs
    X, team = tool.population(prob, 4)
    ev = prob.evaluate(X, 0, team)
    assert len(ev) == 4 and not np.isnan(ev.fitness).any()
