"""``tools/perf_scaling.py``: the problems it times are valid ones (its scaling section crashed on a
fleet that validation refuses: ends 80 km apart under a 40 km communication distance)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("perf_scaling", ROOT / "tools" / "perf_scaling.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["perf_scaling"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("uavs", [2, 3, 5, 8])
def test_the_scaling_sections_spread_fleets_validate_and_evaluate(uavs):
    tool = _tool()
    prob = tool.problem(uavs)
    assert prob.n_agents == uavs
    X, team = tool.population(prob, 4)
    ev = prob.evaluate(X, 0, team)
    assert len(ev) == 4 and not np.isnan(ev.fitness).any()
