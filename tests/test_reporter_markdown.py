"""The ``markdown`` reporter: summary.md on a small real store."""

from __future__ import annotations

import numpy as np

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.report import build_reports
from mtjo_bench.framework.stats import run_totals
from mtjo_bench.framework.store import ResultStore

HOST = get_host()

RAW = {"name": "md", "runs": 3, "seed": 4, "population": 8, "budget": {"iterations": 4},
       "problems": [{"name": "sphere", "params": {"dim": 3}}],
       "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}]}


def test_markdown_summary_has_one_row_per_algorithm_with_its_statistics(tmp_path):
    run_experiment(resolve_experiment(RAW, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    paths = build_reports(tmp_path, ["markdown"], host=HOST)
    text = (tmp_path / "summary.md").read_text()
    assert [p.name for p in paths] == ["summary.md"]
    assert "## md: sphere" in text
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines() if line.startswith("| TJO") or line.startswith("| RS")}
    assert set(rows) == {"TJO", "RS"}
    store = ResultStore(tmp_path)
    try:
        totals = run_totals(store.runs_frame())
    finally:
        store.close()
    for label, line in rows.items():
        mean = totals.loc[totals["label"] == label, "total"].mean()
        assert f"{mean:.6g}" in line.split(" | "), f"{label}: mean {mean:.6g} not in {line}"
        assert np.isfinite(mean)
