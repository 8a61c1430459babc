"""Speed of report building: the ``full`` report of a small offshore comparison, with its
figures drawn in this process (``jobs = 1``) and in two processes (``jobs = 2``), and the
store's history frame.

The results folder is made once per session (``scenarios/demo.toml``: two algorithms, two
UAVs, a few runs; serial executor).  The two ``full`` benchmarks share a group, so
pytest-benchmark prints their ratio; on a machine without a free core ``jobs = 2``
cannot gain.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from mtjo_bench.framework.cli import main
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.report import build_reports
from mtjo_bench.framework.store import ResultStore

DEMO = Path(__file__).resolve().parents[2] / "scenarios" / "demo.toml"


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bench-report") / "demo"
    assert main(["run", str(DEMO), "--out", str(out), "--executor", "serial", "--quiet", "--no-report"]) == 0
    return out


@pytest.mark.parametrize("jobs", [1, 2])
def test_bench_full_report(benchmark, folder, tmp_path, jobs):
    benchmark.group = "full report of scenarios/demo.toml's results"
    work = tmp_path / "copy"
    shutil.copytree(folder, work)

    def build():
        return build_reports(work, ["full"], host=get_host(), jobs=jobs)

    written = benchmark.pedantic(build, rounds=3, iterations=1, warmup_rounds=1)
    assert any(p.suffix == ".png" for p in written) and (work / "report" / "report.md").is_file()


def test_bench_history_frame(benchmark, folder):
    benchmark.group = "store reads"
    with ResultStore(folder, create=False) as store:
        frame = benchmark(store.history_frame)
    assert len(frame) > 0 and frame["iteration"].min() == 0
