"""Running a whole experiment: expand, skip what is stored, execute, store each run."""

from __future__ import annotations

import dataclasses
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .config import ProblemSetup, ResolvedExperiment, Variant
from .errors import StoreError
from .executors import Executor
from .runs import RunResult, RunSpec, expand_runs, package_version
from .store import ResultStore, VariantRecord

__all__ = ["ExperimentSummary", "run_experiment", "register_experiment"]


@dataclass(frozen=True, kw_only=True)
class ExperimentSummary:
    """Counts of one :func:`run_experiment` call (distinct runs: identical configurations run once)."""

    total: int
    skipped: int
    ok: int
    failed: int
    out: Path
    #: runs left to other live processes computing them in the same folder, by process
    busy: dict[str, int] = dataclasses.field(default_factory=dict)
    #: the name the experiment is stored under (``NAME.vK`` with ``new_version``)
    name: str = ""
    #: finished runs it reuses that another build of mtjo-bench made, by that build's version
    other_builds: dict[str, int] = dataclasses.field(default_factory=dict)


def _variant_rows(specs: list[RunSpec]) -> list[VariantRecord]:
    seen: dict[tuple[str, str], RunSpec] = {}
    for s in specs:
        seen.setdefault((s.problem_label, s.label), s)
    return [VariantRecord(problem=prob, label=label, position=pos, config_hash=s.config_hash, config=s.config)
            for pos, ((prob, label), s) in enumerate(seen.items())]


def _setup(obj: ProblemSetup | Variant) -> dict:
    """A problem's or variant's stored form; its ``plugins`` only when there are any, so the stored
    form of a built-in-only experiment is the one it had before plugin versions were recorded."""
    d = dataclasses.asdict(obj)
    if not d["plugins"]:
        del d["plugins"]
    return d


def _stored_config(exp: ResolvedExperiment) -> dict:
    return {"raw": exp.raw, "reporters": list(exp.reporters), "analysis": exp.analysis,
            "report_options": exp.report_options, "runs": exp.runs, "seed": exp.seed, "budget": exp.budget.as_dict(),
            "problems": [_setup(p) for p in exp.problems],
            "variants": [_setup(v) for v in exp.variants]}


def register_experiment(store: ResultStore, exp: ResolvedExperiment, specs: list[RunSpec]) -> None:
    """Record ``exp`` in ``store``; refused (nothing written) if it would hide stored runs."""
    store.register_experiment(exp.name, exp.source, _stored_config(exp), _variant_rows(specs))


def _new_version(store: ResultStore, exp: ResolvedExperiment) -> ResolvedExperiment:
    """``exp`` itself if its name is free or compatible, else ``exp`` named ``NAME.vK`` (first such)."""
    name, k = exp.name, 1
    while True:
        candidate = dataclasses.replace(exp, name=name)
        if not store.conflicts(name, exp.runs, _variant_rows(expand_runs(candidate))):
            return candidate
        k += 1
        name = f"{exp.name}.v{k}"


def run_experiment(
    exp: ResolvedExperiment,
    out: str | Path,
    *,
    executor: Executor,
    on_result: Callable[[RunResult, int, int], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    new_version: bool = False,
) -> ExperimentSummary:
    """Execute every run of ``exp`` not yet stored in ``out``; store each as it finishes.

    Runs are claimed in the store first, so a second process on the same folder
    computes only what nobody else is computing.  A changed definition under a stored
    name is refused (:class:`StoreError`) unless ``new_version``, which stores it as
    ``NAME.v2`` (``.v3``, ...) beside the old one.  ``executor``: e.g.
    ``SerialExecutor(host=host)`` or ``make_executor("process", host=host)``.
    """
    with ResultStore(out) as store:
        if new_version:
            exp = _new_version(store, exp)
        specs = expand_runs(exp)
        register_experiment(store, exp, specs)
        # identical configurations (same key) under two labels run once
        unique: dict[str, RunSpec] = {}
        for s in specs:
            unique.setdefault(s.key, s)
        try:
            pending, skipped, busy = store.claim(unique.values())
        except sqlite3.DatabaseError as e:
            raise StoreError(f"{store.path}: cannot claim runs ({e}); nothing was computed. "
                             "Free space or fix the folder, then rerun the same command.") from None
        total_unique = len(unique)
        if skipped:  # the stored runs this experiment reuses: its own keys that were not claimed to compute
            todo = {s.key for s in pending}
            reused = store.run_versions(exp.name, (k for k in unique if k not in todo))
            other_builds = {v: n for v, n in reused.items() if v != package_version()}
        else:
            other_builds = {}
        if on_start is not None:
            on_start(len(pending), skipped)
        ok = failed = 0
        results = executor.map(pending)
        try:
            for i, res in enumerate(results, start=1):
                res = store.write(res)  # what was stored: a result it cannot encode is stored failed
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
            store.release()
    return ExperimentSummary(total=total_unique, skipped=skipped, ok=ok, failed=failed, out=Path(out), busy=busy,
                             name=exp.name, other_builds=other_builds)
