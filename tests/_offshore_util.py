"""Builders shared by the offshore tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mtjo_bench.plugins.problems.offshore import OffshoreUAV

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"


def scenario(env: str = "scenario1", fleet: str = "two_uav", **params) -> OffshoreUAV:
    raw = {"environment": f"env/{env}.toml", "fleet": f"fleet/{fleet}.toml", **params}
    return OffshoreUAV.from_params(OffshoreUAV.resolve_params(raw, SCEN))


def inline(env: dict, fleet: dict, **params) -> OffshoreUAV:
    return OffshoreUAV.from_params(OffshoreUAV.resolve_params({"environment": env, "fleet": fleet, **params}))


def population(problem: OffshoreUAV, agent: int, unit: np.ndarray) -> np.ndarray:
    lo, hi = problem.bounds(agent)
    return lo + unit * (hi - lo)


def straight(problem: OffshoreUAV, agent: int) -> np.ndarray:
    """Decision vector of the straight start-goal segment (y' = 0, z' linear)."""
    enc = problem.encodings[agent]
    K = enc.n_key
    return np.concatenate([np.zeros(K), enc.knot_fractions[1:K + 1] * enc.goal_local[2]])


TWO = {"uavs": [{"start": [6, 34, 2], "goal": [90, 70, 5]}, {"start": [12, 20, 2], "goal": [80, 65, 5]}]}
