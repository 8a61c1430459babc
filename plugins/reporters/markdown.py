"""A short Markdown summary of every experiment in a results folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from framework.report import Reporter
from framework.store import ResultStore


def run_totals(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per run: total fitness over agents (inf if any agent is infinite), feasibility."""
    ok = runs[runs["status"] == "ok"]
    g = ok.groupby(["experiment", "problem", "position", "label", "run"], sort=False)
    out = g.agg(total=("fitness", "sum"), feasible=("feasible", "all"),
                evaluations=("total_evaluations", "first"), wall_time=("wall_time", "first")).reset_index()
    return out


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (experiment, problem, label): runs, failures, infeasible runs, and statistics
    of the finite total fitness values (infinite ones are counted, never averaged)."""
    totals = run_totals(runs)
    failed = runs[runs["status"] != "ok"].groupby(["experiment", "problem", "label"]).size()
    rows = []
    for (exp, prob, pos, label), grp in totals.groupby(["experiment", "problem", "position", "label"], sort=True):
        finite = grp["total"][np.isfinite(grp["total"])]
        rows.append({
            "experiment": exp, "problem": prob, "label": label, "runs": len(grp),
            "failed": int(failed.get((exp, prob, label), 0)),
            "feasible": int(grp["feasible"].sum()), "infinite": int((~np.isfinite(grp["total"])).sum()),
            "mean": finite.mean() if len(finite) else np.nan, "std": finite.std(ddof=1) if len(finite) > 1 else np.nan,
            "min": finite.min() if len(finite) else np.nan, "median": finite.median() if len(finite) else np.nan,
            "max": finite.max() if len(finite) else np.nan,
            "evaluations": grp["evaluations"].mean(), "wall_time_s": grp["wall_time"].mean(),
        })
    return pd.DataFrame(rows)


def _md(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for rec in df.itertuples(index=False):
        cells = []
        for v in rec:
            if isinstance(v, float):
                cells.append("n/a" if np.isnan(v) else f"{v:.6g}")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


class MarkdownSummary(Reporter):
    """summary.md: per experiment and problem, the fitness statistics of every algorithm."""

    name = "markdown"

    def build(self, store: ResultStore, out_dir: Path) -> list[Path]:
        runs = store.runs_frame()
        parts = ["# Results summary", "",
                 "Statistics of the total best fitness per run (summed over agents). Runs with an "
                 "infinite cost are counted in `infinite` and left out of mean/std/min/median/max.", ""]
        if runs.empty:
            parts.append("No runs stored yet.")
        else:
            table = summary_table(runs)
            for (exp, prob), grp in table.groupby(["experiment", "problem"], sort=False):
                parts += [f"## {exp}: {prob}", "", _md(grp.drop(columns=["experiment", "problem"])), ""]
        target = out_dir / "summary.md"
        target.write_text("\n".join(parts) + "\n", encoding="utf-8")
        return [target]
