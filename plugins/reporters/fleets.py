"""Fleet report: feasible-run rates, costs and wall time by fleet size, algorithm and comparison rule.

Pools every stored run of a multi-agent problem by (fleet size, algorithm label,
comparison rule): the instances of one size are a family, as in BBOB.  A run is
feasible when the problem's final verdict (``summary["feasible"]``, the ``describe``
check) says so.  Writes ``fleets.md`` and PNG figures under ``fleets/`` (no SVG:
the committed report stays small).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from mtjo_bench.framework import stats as S
from mtjo_bench.framework.registry import Registry
from mtjo_bench.framework.report import Reporter, markdown_table
from mtjo_bench.framework.store import ResultStore

from . import figures as F

__all__ = ["FleetReport", "fleet_runs", "rate_table", "cost_table", "failure_table", "rate_figure"]

#: failure kinds of the final verdict, by the words its messages use
_KINDS = (("terrain", "terrain"), ("zone", "restricted zone"), ("heading", "heading change"),
          ("climb", "climb angle"), ("safety", "below safety"), ("communication", "above communication"),
          ("time window", "time windows"))


def fleet_runs(details: pd.DataFrame) -> pd.DataFrame:
    """One row per stored run (deduplicated by key) of a problem with several agents.

    Columns: experiment, instance, label, rule, uavs, feasible, total, wall_time,
    initialisation, failures (list of the verdict's messages).
    """
    ok = details[details["status"] == "ok"]
    rows = []
    for rec in ok.itertuples(index=False):
        agents = rec.agents
        if len(agents) < 2:
            continue
        summary = rec.summary
        rows.append({
            "key": rec.key, "experiment": rec.experiment, "instance": rec.problem, "label": rec.label,
            "position": rec.position, "rule": rec.config.comparison.name, "uavs": len(agents),
            "feasible": bool(summary.get("feasible", False)),
            "total": float(sum(a["fitness"] for a in agents)), "wall_time": float(rec.wall_time),
            "initialisation": summary.get("initialisation", "uniform"),
            "failures": list(summary.get("failures", [])),
        })
    cols = ["key", "experiment", "instance", "label", "position", "rule", "uavs", "feasible", "total",
            "wall_time", "initialisation", "failures"]
    return pd.DataFrame(rows, columns=cols).drop_duplicates("key")


def _order(frame: pd.DataFrame, col: str) -> list:
    return list(dict.fromkeys(frame.sort_values("position", kind="stable")[col])) if col == "label" else \
        sorted(frame[col].unique())


def rate_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Feasible runs / runs (and percent) per fleet size and rule (rows) and algorithm (columns)."""
    g = runs.groupby(["uavs", "rule", "label"]).agg(feasible=("feasible", "sum"), runs=("feasible", "size"))
    g["cell"] = [f"{int(f)}/{int(n)} ({100 * f / n:.0f} %)" for f, n in zip(g["feasible"], g["runs"])]
    t = g["cell"].unstack("label")
    t = t.reindex(columns=[lab for lab in _order(runs, "label") if lab in t.columns])
    t.columns.name = None
    return t.fillna("-").reset_index()


def cost_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Total cost of the feasible runs (median, min, max, n) and median wall time of all runs."""
    rows = []
    for (n, lab, rule), g in runs.groupby(["uavs", "label", "rule"], sort=True):
        c = g.loc[g["feasible"], "total"].to_numpy(float)
        rows.append({"uavs": n, "algorithm": lab, "rule": rule, "feasible runs": int(c.size),
                     "median cost": S.median_of(c),
                     "min cost": float(c.min()) if c.size else np.nan,
                     "max cost": float(c.max()) if c.size else np.nan,
                     "median wall time (s)": float(g["wall_time"].median()),
                     "runs": int(len(g))})
    return pd.DataFrame(rows)


def failure_table(runs: pd.DataFrame) -> pd.DataFrame:
    """How many infeasible runs failed each check of the final verdict, per fleet size."""
    bad = runs[~runs["feasible"]]
    rows = []
    for n, g in bad.groupby("uavs"):
        row = {"uavs": n, "infeasible runs": int(len(g))}
        for kind, word in _KINDS:
            row[kind] = int(sum(any(word in m for m in f) for f in g["failures"]))
        rows.append(row)
    return pd.DataFrame(rows, columns=["uavs", "infeasible runs"] + [k for k, _ in _KINDS])


def rate_figure(runs: pd.DataFrame) -> Figure:
    """Feasible-run rate per fleet size: one panel per comparison rule, one bar per algorithm."""
    rules = sorted(runs["rule"].unique())
    labels = _order(runs, "label")
    sizes = sorted(runs["uavs"].unique())
    fig, rows, cols = F._panel_grid(len(rules), 4.4, 3.4)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    w = 0.8 / max(len(labels), 1)
    for ax, rule in zip(axes, rules):
        r = runs[runs["rule"] == rule]
        for i, lab in enumerate(labels):
            g = r[r["label"] == lab].groupby("uavs")["feasible"]
            rate = g.mean().reindex(sizes)
            ax.bar(np.arange(len(sizes)) + (i - (len(labels) - 1) / 2) * w, 100 * rate.to_numpy(float), w,
                   color=F._colour(i), label=lab)
        ax.set_xticks(range(len(sizes)), [f"{n} UAVs" for n in sizes])
        ax.set_ylim(0, 105)
        ax.set_title(f"comparison = {rule}", fontsize=9)
        ax.set_ylabel("feasible runs (%)")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower left")
    for ax in axes[len(rules):]:
        ax.set_visible(False)
    return fig


def best_fleet_figures(details: pd.DataFrame, runs: pd.DataFrame, problems: Registry) -> tuple[Figure, Figure, str] | None:
    """Top view and distance figure of the cheapest feasible run of the largest fleet
    (its problem rebuilt from ``problems``, the session's problem registry)."""
    from .paths import distance_series

    ok = runs[runs["feasible"]]
    if ok.empty:
        return None
    best = ok[ok["uavs"] == ok["uavs"].max()].sort_values("total", kind="stable").iloc[0]
    rec = details[details["key"] == best["key"]].iloc[0]
    cfg = rec["config"].problem
    problem = problems.get(cfg.name).obj.from_params(cfg.params)
    if not all(hasattr(problem, a) for a in ("environment", "fleet", "decode")):
        return None
    agents = sorted(rec["agents"], key=lambda a: a["agent"])
    paths = [problem.decode(np.asarray(a["best_x"], float)[None, :], a["agent"])[0] for a in agents]
    names = [a["name"] for a in agents]
    what = f"{best['instance']}, {best['label']} / {best['rule']}"
    top = F.top_view_figure(problem.environment, {what: paths}, problem.fleet)
    limits = {f"{names[i]}-{names[j]}": problem.fleet.pair_limits(i, j)
              for i in range(len(names)) for j in range(i + 1, len(names))}
    dist = F.distance_figure({what: distance_series(paths, names, float(rec["summary"]["arrival_time"]))}, limits)
    return top, dist, what


def _md(df: pd.DataFrame) -> str:
    def cell(v) -> str:
        if isinstance(v, float):
            return "-" if np.isnan(v) else f"{v:.1f}"
        return str(v)

    return markdown_table(df, cell)


class FleetReport(Reporter):
    """fleets.md: feasible-run rates, costs of feasible runs and wall time by fleet size, algorithm and rule."""

    name = "fleets"

    def build(self, store: ResultStore, out_dir: Path) -> list[Path]:
        details = store.run_details()
        runs = fleet_runs(details) if not details.empty else fleet_runs(details.assign(agents=[], summary=[]))
        out_dir = Path(out_dir)
        fig_dir = out_dir / "fleets"
        fig_dir.mkdir(parents=True, exist_ok=True)
        written: list[Path] = []
        parts = ["# Fleet report", ""]
        if runs.empty:
            parts.append("No multi-UAV runs stored yet.")
        else:
            inits = ", ".join(sorted(runs["initialisation"].unique()))
            parts += [
                f"{len(runs)} runs of {runs['instance'].nunique()} instances; fleet sizes "
                f"{', '.join(map(str, sorted(runs['uavs'].unique())))}; initialisation: {inits}. "
                f"A run is feasible when the problem's final verdict declares its path set feasible. "
                f"Sum of the runs' wall times: {runs['wall_time'].sum() / 60:.1f} min.", "",
                "## Feasible runs per fleet size, algorithm and comparison rule", "",
                _md(rate_table(runs)), ""]
            stem = F.save_figure(rate_figure(runs), fig_dir / "feasible_rate", dpi=100)[0]
            written.append(stem)
            parts += [f"![feasible-run rate](fleets/{stem.name})", "",
                      "## Cost of the feasible runs and wall time", "",
                      "Total cost (Eq. 37 summed over the UAVs, plus the time-gap term where the instance "
                      "sets one) of the feasible runs only; wall time of all runs.", "",
                      _md(cost_table(runs)), "",
                      "## What the infeasible runs failed", "",
                      "Runs failing each check of the final verdict (a run may fail several).", "",
                      _md(failure_table(runs)), ""]
            shown = best_fleet_figures(details, runs, self.host.problems)
            if shown is not None:
                top, dist, what = shown
                parts += ["## The cheapest feasible plan of the largest fleet", "", f"{what}.", ""]
                for fig, stem in ((top, "best_largest_top"), (dist, "best_largest_distance")):
                    target = F.save_figure(fig, fig_dir / stem, dpi=90)[0]
                    written.append(target)
                    parts += [f"![{stem}](fleets/{target.name})", ""]
        target = out_dir / "fleets.md"
        target.write_text("\n".join(parts) + "\n", encoding="utf-8")
        return [target, *written]
