"""A short Markdown summary of every experiment in a results folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from mtjo_bench.framework.report import Reporter, incomplete_note, markdown_table
from mtjo_bench.framework.stats import run_totals, summary_table
from mtjo_bench.framework.store import ResultStore

__all__ = ["MarkdownSummary", "run_totals", "summary_table"]  # the helpers live in mtjo_bench.framework.stats


def _cell(v) -> str:
    if isinstance(v, float):
        return "n/a" if np.isnan(v) else f"{v:.6g}"
    return str(v)


def _md(df: pd.DataFrame) -> str:
    return markdown_table(df, _cell)


class MarkdownSummary(Reporter):
    """summary.md: per experiment and problem, the fitness statistics of every algorithm."""

    name = "markdown"

    def build(self, store: ResultStore, out_dir: Path) -> list[Path]:
        runs = store.runs_frame()
        parts = ["# Results summary", "",
                 "Statistics of the total best fitness per run (summed over agents). Runs with an "
                 "infinite cost are counted in `infinite` and left out of mean/std/min/median/max. `feasible` counts the "
                 "runs with every agent's violation 0 (the problem's own test, which the search uses; a problem's "
                 "final check may be stricter, as the offshore problem's test of the flight between path samples "
                 "in the full and fleets reports).", ""]
        if runs.empty:
            parts.append("No runs stored yet.")
        else:
            table = summary_table(runs)
            expected = store.expected_runs()
            notes = [n for n in (incomplete_note(e, runs, expected) for e in store.experiments()) if n]
            parts += [f"- {n}" for n in notes] + ([""] if notes else [])
            for (exp, prob), grp in table.groupby(["experiment", "problem"], sort=False):
                parts += [f"## {exp}: {prob}", "", _md(grp.drop(columns=["experiment", "problem"])), ""]
        target = out_dir / "summary.md"
        target.write_text("\n".join(parts) + "\n", encoding="utf-8")
        return [target]
