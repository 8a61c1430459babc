"""Running a whole experiment: expand, skip what is stored, execute, store each run."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .config import ResolvedExperiment
from .executors import Executor, SerialExecutor
from .runs import RunResult, RunSpec, expand_runs
from .store import ResultStore

__all__ = ["ExperimentSummary", "run_experiment", "register_experiment"]


@dataclass(frozen=True)
class ExperimentSummary:
    total: int
    skipped: int
    ok: int
    failed: int
    out: Path


def register_experiment(store: ResultStore, exp: ResolvedExperiment, specs: list[RunSpec]) -> None:
    seen: dict[tuple[str, str], tuple[str, dict]] = {}
    for s in specs:
        seen.setdefault((s.problem_label, s.label), (s.config_hash, s.config))
    rows = []
    for pos, ((prob, label), (h, cfg)) in enumerate(seen.items()):
        rows.append((prob, label, pos, h, cfg))
    store.register_experiment(
        exp.name, exp.source,
        {"raw": exp.raw, "reporters": list(exp.reporters), "analysis": exp.analysis,
         "report_options": exp.report_options, "runs": exp.runs, "seed": exp.seed, "budget": exp.budget,
         "problems": [dataclasses.asdict(p) for p in exp.problems],
         "variants": [dataclasses.asdict(v) for v in exp.variants]},
        rows,
    )


def run_experiment(
    exp: ResolvedExperiment,
    out: str | Path,
    executor: Executor | None = None,
    on_result: Callable[[RunResult, int, int], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
) -> ExperimentSummary:
    """Execute every run of ``exp`` not yet stored in ``out``; store each as it finishes."""
    executor = executor or SerialExecutor()
    specs = expand_runs(exp)
    with ResultStore(out) as store:
        register_experiment(store, exp, specs)
        done = store.finished_keys()
        # identical configurations (same key) under two labels run once
        unique: dict[str, RunSpec] = {}
        for s in specs:
            if s.key not in done:
                unique.setdefault(s.key, s)
        pending = list(unique.values())
        total_unique = len({s.key for s in specs})
        skipped = total_unique - len(pending)
        if on_start is not None:
            on_start(len(pending), skipped)
        ok = failed = 0
        results = executor.map(pending)
        try:
            for i, res in enumerate(results, start=1):
                store.write(res)
                if res.status == "ok":
                    ok += 1
                else:
                    failed += 1
                if on_result is not None:
                    on_result(res, i, len(pending))
        finally:
            # stop the executor's work now, not when the generator is collected
            # (a store error must not wait for every pending run to compute)
            results.close()
            executor.close()
    return ExperimentSummary(total_unique, skipped, ok, failed, Path(out))
