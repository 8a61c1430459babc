"""The fleet reporter: rates, costs and failures pooled by fleet size, algorithm and rule."""

from __future__ import annotations

import pandas as pd

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.plugins.reporters.fleets import FleetReport, fleet_runs, rate_table

HOST = get_host()


def _exp(rule: str) -> dict:
    return {
        "name": f"f-{rule}", "runs": 2, "seed": 3, "population": 6, "comparison": rule,
        "budget": {"iterations": 2},
        "problems": [{"label": f"{n}UAV-i1", "name": "offshore_uav",
                      "params": {"generate": {"uavs": n, "seed": 1}, "initialisation": "lines",
                                 "key_points": 4, "samples": 12, "violation": "normalized"}} for n in (2, 3)],
        "algorithms": [{"label": "PSO", "optimizer": "pso"}, {"label": "RS", "optimizer": "random_search"}],
    }


def test_fleets_report_pools_runs_by_size_algorithm_and_rule(tmp_path):
    for rule in ("feasibility_first", "epsilon"):
        run_experiment(resolve_experiment(_exp(rule), host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    with ResultStore(tmp_path, create=False) as store:
        details = store.run_details()
        paths = FleetReport(host=HOST).build(store, tmp_path)
    runs = fleet_runs(details)
    assert len(runs) == 2 * 2 * 2 * 2  # rules x sizes x algorithms x runs
    assert set(runs["uavs"]) == {2, 3} and set(runs["initialisation"]) == {"lines"}
    # feasibility is the final verdict stored with each run
    verdicts = {r.key: r.summary["feasible"] for r in details.itertuples()}
    assert all(runs["feasible"] == runs["key"].map(verdicts))
    table = rate_table(runs)
    assert list(table.columns) == ["uavs", "rule", "PSO", "RS"]
    for rec in table.itertuples(index=False):
        sel = runs[(runs["uavs"] == rec.uavs) & (runs["rule"] == rec.rule) & (runs["label"] == "PSO")]
        assert rec.PSO.startswith(f"{int(sel['feasible'].sum())}/{len(sel)} ")
    md = (tmp_path / "fleets.md").read_text()
    assert "## Feasible runs per fleet size" in md and "fleets/feasible_rate.png" in md
    assert all(p.exists() for p in paths) and not list(tmp_path.rglob("*.svg"))


def test_single_agent_runs_are_left_out():
    frame = pd.DataFrame([{"status": "ok", "agents": [{"fitness": 1.0}], "summary": {}, "key": "k",
                           "experiment": "e", "problem": "p", "label": "a", "position": 0,
                           "config": {"comparison": "fitness"}, "wall_time": 1.0}])
    assert fleet_runs(frame).empty
