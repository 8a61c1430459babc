"""Who won: the results of a folder as one terminal table per problem (``mtjo-bench show``).

:func:`results_table` is a pure function of the store's tidy runs frame;
:func:`print_results` renders it with rich.  Costs are the per-run totals of
:func:`~mtjo_bench.framework.stats.run_totals` (the sum over agents, inf when a run is
unscorable); mean and median are over the finite totals only, the feasible-run rate
counts the runs whose every agent is feasible, and the Friedman rank is the average
within-run rank over the runs every algorithm of the problem completed (1 = best).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .problem import below_optimum
from .stats import CASE, best_runs, block_ranks, first_alike, run_totals, summary_table

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from rich.console import Console

__all__ = ["results_table", "print_results", "show_folder"]


def results_table(runs: "pd.DataFrame") -> "pd.DataFrame":
    """One row per (experiment, problem, label), in the experiment file's order.

    Columns: experiment, problem, label, runs, failed, mean, median, best (the total of the
    best run as the reports pick it: the lowest total among the feasible runs, else among
    all), best_feasible (whether that run is feasible), below_optimum (a feasible run lies
    below the known optimum by more than rounding: the problem's optimum() is wrong), best_error (best minus the known optimum, summed over agents: ``f - f_opt`` of the
    best run; NaN where the problem knows no optimum), feasible_rate (0..1, NaN without
    a finished run), rank (average Friedman rank; NaN with fewer than two complete
    runs), same_as (the first label with the same configuration, i.e. the same run
    keys; empty for a label of its own).
    """
    import pandas as pd

    summary = summary_table(runs)
    totals = run_totals(runs)
    # labels that name the same configuration (a sweep's default value, say) have the same run
    # keys: they are ranked once, under the first label, and share its rank
    alias: dict[tuple[str, str, str], str] = {}
    if "key" in runs.columns:
        for (exp, prob), grp in runs.groupby(CASE, sort=False):
            labels = grp.sort_values("position", kind="stable").groupby("label", sort=False)
            same = first_alike((lab, frozenset(g["key"])) for lab, g in labels)
            alias.update({(exp, prob, lab): orig for lab, orig in same.items() if orig != lab})
    ranks: dict[tuple[str, str, str], float] = {}
    for (exp, prob), grp in totals.groupby(CASE, sort=False):
        grp = grp[[(exp, prob, lab) not in alias for lab in grp["label"]]]
        order, r, _dropped = block_ranks(grp)
        if len(r) >= 2 or (len(order) == 1 and len(r)):
            ranks.update({(exp, prob, lab): float(v) for lab, v in zip(order, r.mean(axis=0))})
    for (exp, prob, lab), orig in alias.items():
        if (exp, prob, orig) in ranks:
            ranks[(exp, prob, lab)] = ranks[(exp, prob, orig)]
    errors = _best_errors(runs, totals)
    bests = {(b.experiment, b.problem, b.label): (float(b.total), bool(b.feasible))
             for b in best_runs(totals).itertuples(index=False)} if len(totals) else {}
    rows = []
    for rec in summary.itertuples(index=False):
        key = (rec.experiment, rec.problem, rec.label)
        rows.append({
            "experiment": rec.experiment, "problem": rec.problem, "label": rec.label, "runs": rec.runs,
            "failed": rec.failed, "mean": rec.mean, "median": rec.median,
            "best": bests.get(key, (float("nan"), False))[0], "best_feasible": bests.get(key, (0.0, False))[1],
            "best_error": errors.get(key, (float("nan"), False))[0],
            "below_optimum": errors.get(key, (float("nan"), False))[1], "infinite": rec.infinite,
            "feasible_rate": rec.feasible / rec.runs if rec.runs else float("nan"),
            "rank": ranks.get(key, float("nan")), "same_as": alias.get(key, ""),
        })
    return pd.DataFrame(rows, columns=["experiment", "problem", "label", "runs", "failed", "mean", "median",
                                       "best", "best_feasible", "best_error", "below_optimum", "infinite", "feasible_rate", "rank", "same_as"])


def _best_errors(runs: "pd.DataFrame", totals: "pd.DataFrame") -> dict[tuple[str, str, str], tuple[float, bool]]:
    """Per (experiment, problem, label) whose finished runs all know their optimum: the
    lowest total of a feasible run minus the optima summed over agents (``f - f_opt``, >= 0;
    NaN without a feasible run: an infeasible point's fitness may lie below the optimum)."""
    import pandas as pd

    if "optimum" not in runs.columns:
        return {}
    ok = runs[runs["status"] == "ok"]
    keys = ["experiment", "problem", "label", "run"]
    opt = ok.groupby(keys, sort=False)["optimum"].agg(lambda v: v.sum() if v.notna().all() else float("nan"))
    t = totals.set_index(keys)
    f_opt = opt.reindex(t.index)
    err = (t["total"] - f_opt).where(t["feasible"].astype(bool), np.inf)
    below = pd.Series(below_optimum(t["total"], f_opt) & t["feasible"].astype(bool).to_numpy(), index=t.index)
    out = {}
    for k, g in err.groupby(level=[0, 1, 2], sort=False):
        if g.notna().all():
            best = float(g.min())
            out[k] = (best if math.isfinite(best) else float("nan"), bool(below.loc[g.index].any()))
    return out


def _num(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.6g}" if abs(v) < 1e6 else f"{v:.4e}"


def _single(ordered: list, printed) -> bool:
    """Whether the first of ``ordered`` (ascending) leads alone as printed: the runner-up prints differently."""
    return len(ordered) == 1 or printed(ordered[0]) != printed(ordered[1])


def print_results(table: "pd.DataFrame", console: "Console",
                  expected: "dict[tuple[str, str, str], int] | None" = None) -> None:
    """One rich table per problem; the best mean and the best rank in bold (see the legend printed).

    ``expected`` ((experiment, problem, label) -> the runs its experiment asks for) marks
    what is not stored yet (an interrupted or running experiment): ``k/N`` runs, a row for
    a label with none, a line for a problem with none."""
    from rich.markup import escape
    from rich.table import Table

    expected = dict(expected or {})
    incomplete = False
    below_optimum = False
    for (exp, prob), grp in table.groupby(["experiment", "problem"], sort=False):
        t = Table(title=escape(f"{exp}: {prob}"), title_justify="left")
        with_error = bool(grp["best_error"].notna().any()) if "best_error" in grp.columns else False
        # where the problem knows its optimum the best run is shown as its distance to it (f - f_opt), the
        # measure of the BBOB literature; the mean and median stay raw costs
        best_col = "best - f_opt" if with_error else "best"
        for col, justify in (("algorithm", "left"), ("runs", "right"), ("mean", "right"), ("median", "right"),
                             (best_col, "right"), ("feasible", "right"), ("rank", "right")):
            t.add_column(col, justify=justify, no_wrap=col != "algorithm",
                         overflow="fold" if col == "algorithm" else "ellipsis",  # labels are shown whole
                         min_width=12 if col == "algorithm" else None)
        # bold: the one row with the fewest infinite or failed runs (neither has a cost to average, as in
        # the full report's headline) and, among those, the lowest mean, and the one lowest average rank;
        # nothing when rows tie as printed (every run alike, or means equal to the digits shown)
        # a label with another's configuration (same_as) is that label's runs again: not a second row in a tie
        same = grp["same_as"] if "same_as" in grp.columns else [""] * len(grp)
        order = [(int(r.infinite) + int(r.failed), float("inf") if math.isnan(r.mean) else float(r.mean))
                 for r in grp.itertuples()]
        own = sorted(k for k, s in zip(order, same) if not s)
        best_mean = own[0] if own and math.isfinite(own[0][1]) and _single(own, lambda k: (k[0], _num(k[1]))) \
            else None
        # the rank of a label with failed runs is over the blocks it finished only: like its mean, it
        # cannot lead a label that failed fewer runs
        fewest = min((int(f) for f, s in zip(grp["failed"], same) if not s), default=0)
        ranked = sorted(float(v) for v, s, f in zip(grp["rank"], same, grp["failed"])
                        if not math.isnan(v) and not s and int(f) == fewest)
        best_rank = ranked[0] if ranked and _single(ranked, lambda v: f"{v:.2f}") else None
        for r, key in zip(grp.itertuples(index=False), order):
            want = expected.pop((exp, prob, r.label), None)
            short = want is not None and r.runs + r.failed < want
            incomplete |= short
            runs = (f"{r.runs}/{want}" if short else f"{r.runs}") + (f" (+{r.failed} failed)" if r.failed else "")
            mean = _num(r.mean) + (f" ({r.infinite} inf)" if r.infinite else "")
            mean = f"[bold]{mean}[/bold]" if best_mean is not None and key == best_mean else mean
            rank = "-" if math.isnan(r.rank) else f"{r.rank:.2f}"
            rank = f"[bold]{rank}[/bold]" if best_rank is not None and r.rank == best_rank else rank
            feas = "-" if math.isnan(r.feasible_rate) else f"{100 * r.feasible_rate:.0f} %"
            best = _num(r.best_error) if with_error else _num(r.best) + (
                " *" if not math.isnan(r.best) and not getattr(r, "best_feasible", True) else "")
            if with_error and getattr(r, "below_optimum", False):  # a feasible run below the stated optimum
                best += " !"
                below_optimum = True
            t.add_row(escape(r.label), runs, mean, _num(r.median), best, feas, rank)
        for (e, pr, lab), want in list(expected.items()):
            if (e, pr) == (exp, prob):  # a label of this problem with no run stored yet
                del expected[(e, pr, lab)]
                incomplete = True
                t.add_row(escape(lab), f"0/{want}", "-", "-", "-", "-", "-")
        console.print(t)
    missing: dict[tuple[str, str], list[int]] = {}
    for (exp, prob, _lab), want in expected.items():  # problems with no run stored at all
        missing.setdefault((exp, prob), []).append(want)
    for (exp, prob), wants in missing.items():
        incomplete = True
        console.print(f"{exp}: {prob}: no run stored yet ({len(wants)} label(s), {max(wants)} run(s) each)",
                      markup=False)
    if below_optimum:
        console.print("! = a feasible run scored below the problem's optimum(): that optimum is wrong (mtjo-bench "
                      "check PROBLEM tests it), so best - f_opt there means nothing", style="bold")
    if incomplete:
        console.print("k/N = k of the N runs the experiment asks for are stored: it was interrupted or is still "
                      "running; rerun the same command to finish it", style="dim")
    console.print("mean and median over the finite run totals (inf counted apart); best = lowest total of a feasible "
                  "run (the reports' best run), or of any run where none is feasible, then marked *; "
                  "best - f_opt (in place of best where the problem knows its optimum) = the best feasible run's distance to "
                  "it (- without a feasible run); "
                  "feasible = share of runs with every agent's violation 0 (the test the search uses; a final check of the "
                  "problem's, such as the offshore flight between path samples, may be stricter); rank = average Friedman rank over the runs every "
                  "label of the problem finished (with two labels or more, - for all where fewer than two such runs are, "
                  "which the failed runs of one label can cause; 1 = best; a "
                  "label with another's configuration shares its rank); bold = the single lowest mean among the "
                  "fewest infinite or failed runs and the single lowest rank among the fewest failed runs, as printed: "
                  "a description, not a test "
                  "(mtjo-bench report DIR --reporter full has the tests)", style="dim")


def show_folder(folder: str | Path, console: "Console", experiment: str | None = None) -> int:
    """Print the tables of a results folder; return the number of algorithm rows shown."""
    from .store import ResultStore

    with ResultStore(folder, create=False) as store:
        runs = store.runs_frame(experiment)
        order = {name: i for i, name in enumerate(store.experiments())}  # the reports' order, not the alphabet's
        names = store.experiments() if runs.empty and experiment is not None else None
        expected: dict[tuple[str, str, str], int] = {}
        if not runs.empty:
            shown = set(runs["experiment"])
            expected = {k: n for k, n in store.expected_runs().items() if k[0] in shown}
    if runs.empty:
        if names is not None and experiment not in names:
            from .errors import ConfigError

            raise ConfigError(f"--experiment {experiment!r}: no such experiment in {folder}; stored: "
                              f"{', '.join(names) or 'none'}")
        console.print(f"{folder}: no stored runs" + (f" for experiment {experiment!r}" if experiment else ""),
                      markup=False)
        return 0
    table = results_table(runs)
    table = table.iloc[table["experiment"].map(order).fillna(len(order)).argsort(kind="stable")]
    print_results(table, console, expected)
    return len(table)
