"""``tools/recheck_final.py``: the current final check, run again on stored best plans."""

from __future__ import annotations

from pathlib import Path

from _tools import load_tool
from conftest import small_experiment

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.store import ResultStore

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    return load_tool("recheck_final")


def test_the_recheck_counts_the_stored_verdicts_and_the_current_ones(tmp_path):
    host = get_host()
    raw = small_experiment(runs=3, problem={"name": "offshore_uav", "params": {"environment": "scenario1",
                                                                               "fleet": "two_uav"}})
    run_experiment(resolve_experiment(raw, host=host, base_dir=ROOT / "scenarios"), tmp_path,
                   executor=SerialExecutor(host=host))
    details = ResultStore(tmp_path, create=False).run_details()
    stored = {lab: int(sum(bool(s["feasible"]) for s in g["summary"])) for lab, g in details.groupby("label")}
    assert min(stored.values()) < 3  # five iterations leave some plans infeasible: the recount below can differ
    rows = _tool().recheck(str(tmp_path))
    assert {r["label"]: (r["runs"], r["then"]) for r in rows} == {lab: (3, n) for lab, n in stored.items()}
    # the current check is the one the runs were stored with: nothing changes
    assert all(r["now"] == r["then"] for r in rows)
    # an older store's verdicts: a run stored as feasible that the current check refuses counts in "then" only
    with ResultStore(tmp_path) as store:
        store.conn.execute("UPDATE runs SET summary_json = json_set(summary_json, '$.feasible', json('true'))")
        store.conn.commit()
    rows = _tool().recheck(str(tmp_path))
    assert all(r["then"] == 3 for r in rows)
    assert [r["now"] for r in rows] == [stored[r["label"]] for r in rows]
    # by problem: the same counts, one row per problem (one here), the problem named
    by_problem = _tool().recheck(str(tmp_path), by_problem=True)
    assert [(r["problem"], r["label"], r["runs"], r["then"]) for r in by_problem] == \
        [(details["problem"].iloc[0], r["label"], r["runs"], r["then"]) for r in rows]
