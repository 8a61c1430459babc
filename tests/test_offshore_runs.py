"""TJO runs through the framework produce feasible cooperative path sets.

Plain TJO does not always converge to a feasible set (the paper's point: that is
what MTJO's strategies address): at the paper's budget it finds one in about five
runs out of six here.  The test therefore asks for a feasible set in most runs and,
for any infeasible one, that ``describe`` names the failed constraints.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from _offshore_util import SCEN
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.runs import execute_run, expand_runs
from mtjo_bench.framework.registry import get_host

HOST = get_host()


def _experiment(fleet: str, runs: int) -> dict:
    return {
        "name": f"tjo_{fleet}", "runs": runs, "seed": 7, "population": 100,
        "budget": {"iterations": 100},
        "problem": {"name": "offshore_uav",
                    "params": {"environment": "env/scenario1.toml", "fleet": f"fleet/{fleet}.toml"}},
        "algorithms": [{"label": "TJO", "optimizer": "tjo"}],
    }


@pytest.mark.parametrize("fleet,n", [("two_uav", 2), ("three_uav", 3)])
def test_tjo_runs_give_feasible_paths(fleet, n):
    exp = resolve_experiment(_experiment(fleet, 3), base_dir=SCEN, host=HOST)
    feasible = 0
    for spec in expand_runs(exp):
        res = execute_run(spec, HOST)
        assert res.status == "ok", res.error
        s = res.summary
        json.dumps(s)  # JSON-able, as the store needs
        assert len(s["uavs"]) == n and len(s["pairs"]) == n * (n - 1) // 2
        lengths = [u["length"] for u in s["uavs"]]
        assert s["arrival_time"] == pytest.approx(max(lengths) / 60.0)
        if not s["feasible"]:
            assert s["failures"]
            failed = [k for u in s["uavs"] for k, ok in u["checks"].items() if not ok]
            failed += [k for p in s["pairs"] for k, ok in p["checks"].items() if not ok]
            failed += [k for k, ok in s["checks"].items() if not ok]
            assert failed
            continue
        feasible += 1
        assert s["failures"] == [] and s["windows_intersect"]
        for a, u in zip(res.agents, s["uavs"]):
            assert a["violation"] == 0 and np.isfinite(a["fitness"])
            # a good path costs about twice its length
            assert 2 * u["length"] - 5 <= a["fitness"] < 2 * u["length"] + 60
            assert a["name"] == u["name"]
    assert feasible >= 2
