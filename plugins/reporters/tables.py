"""Report tables (the paper's Tables 5-15) built from :mod:`mtjo_bench.framework.stats` output,
written as CSV (raw numbers), Markdown and LaTeX (formatted numbers).

LaTeX is written here by hand (booktabs style) rather than with pandas'
``Styler.to_latex``, which needs jinja2, not a dependency of mtjo-bench.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from mtjo_bench.framework import stats as S
from mtjo_bench.framework.report import markdown_table

__all__ = [
    "Table", "fmt", "to_markdown", "to_latex", "write_table", "agent_stats_table", "path_table",
    "wilcoxon_pvalue_table", "wilcoxon_detail_table", "friedman_table", "ablation_table",
    "sensitivity_table", "robust_table", "equal_evaluations_table", "fmt_interval", "reference_notes", "ALL_RUNS",
]


@dataclass(frozen=True)
class Table:
    """A report table: ``key`` is its file stem, ``frame`` holds raw values; ``raw``, where
    given, is what the CSV holds instead (numbers a shown cell joins, such as an interval's two
    ends, in columns of their own at full precision)."""

    key: str
    title: str
    frame: pd.DataFrame
    note: str = ""
    raw: pd.DataFrame | None = None


def fmt(v: Any) -> str:
    """Format one cell: 4 decimals, scientific for very large/small magnitudes, inf, n/a."""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v) + 0.0  # -0.0 prints as 0
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v != 0 and (abs(v) >= 1e6 or abs(v) < 1e-3):
            return f"{v:.3e}"
        return f"{v:.4f}"
    return str(v)


def to_markdown(df: pd.DataFrame) -> str:
    return markdown_table(df, fmt)


_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
        "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _tex(s: str) -> str:
    return "".join(_TEX.get(ch, ch) for ch in s)


def to_latex(table: Table) -> str:
    df = table.frame
    num = [all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
               for v in df[c]) for c in df.columns]
    spec = "".join("r" if n else "l" for n in num)
    lines = [r"\begin{table}[htbp]", r"\centering", rf"\caption{{{_tex(table.title)}}}",
             rf"\label{{tab:{_tex(table.key)}}}", rf"\begin{{tabular}}{{{spec}}}", r"\toprule",
             " & ".join(_tex(str(c)) for c in df.columns) + r" \\", r"\midrule"]
    for rec in df.itertuples(index=False):
        lines.append(" & ".join(_tex(fmt(v)) for v in rec) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    if table.note:
        lines.append(rf"\par\smallskip\footnotesize {_tex(table.note)}")
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def write_table(table: Table, folder: str | Path) -> list[Path]:
    """Write ``key.csv`` (raw values), ``key.md`` and ``key.tex``; return the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    csv, md, tex = (folder / f"{table.key}.{ext}" for ext in ("csv", "md", "tex"))
    (table.frame if table.raw is None else table.raw).to_csv(csv, index=False)
    body = f"**{table.title}**\n\n{to_markdown(table.frame)}\n"
    md.write_text(body + (f"\n{table.note}\n" if table.note else ""), encoding="utf-8")
    tex.write_text(to_latex(table), encoding="utf-8")
    return [csv, md, tex]


# ------------------------------------------------------------------ builders
def agent_stats_table(desc: pd.DataFrame, key: str, title: str, failed: Mapping[str, int] | None = None) -> Table:
    """Tables 5/7/9/11: per agent (and total) Mean and Std per algorithm, with feasible and
    infinite run counts.  ``desc`` is :func:`mtjo_bench.framework.stats.describe_costs` for one case.

    ``failed`` (label -> failed runs, in the experiment's order) adds a "Failed runs" row when
    a run failed, and a column for each label without a finished run (its statistics n/a)."""
    labels = list(dict.fromkeys(desc.sort_values("position", kind="stable")["label"]))
    failed = dict(failed or {})
    if any(failed.values()):
        labels = list(dict.fromkeys([*failed, *labels]))
    agents = list(dict.fromkeys(desc.sort_values("agent", key=lambda s: s.where(s >= 0, 10**9))["agent_name"]))
    if len(agents) == 2 and "total" in agents:  # single agent: its row is the total
        agents = ["total"]
    rows = []
    for a in agents:
        sub = desc[desc["agent_name"] == a].set_index("label")
        for stat, col in (("Mean", "mean"), ("Std", "std"), ("Feasible runs", "feasible"), ("Infinite runs", "infinite")):
            rows.append({"No": a, "Result": stat, **{lab: sub.at[lab, col] if lab in sub.index else np.nan for lab in labels}})
    note = ("Mean and Std of the finite best costs over the runs; runs with an infinite cost are counted "
            "in 'Infinite runs' and left out of Mean and Std.")
    if any(failed.values()):
        rows.append({"No": "runs", "Result": "Failed runs", **{lab: int(failed.get(lab, 0)) for lab in labels}})
        unfinished = [lab for lab in labels if lab not in set(desc["label"])]
        note += " Failed runs are left out of every statistic." + "".join(
            f" {lab}: {S.NO_FINISHED_RUN}." for lab in unfinished)
    return Table(key, title, pd.DataFrame(rows, dtype=object), note)


def path_table(summaries: Mapping[str, Mapping[str, Any]], key: str, title: str) -> Table:
    """Tables 6/8/10/12: path length (km) and synchronized flight time (h) per UAV of each
    algorithm's best run.  ``summaries[label]`` is that run's normalised path summary with
    ``names``, ``lengths`` and ``arrival_time``."""
    labels = list(summaries)
    names = next(iter(summaries.values()))["names"] if summaries else []
    # no common arrival time exists where the windows [length / v_max, length / v_min] do not
    # intersect: the latest earliest arrival would need a UAV below its minimum speed
    synced = {lab: bool(summaries[lab].get("windows_intersect", True)) for lab in labels}
    rows = []
    for i, name in enumerate(names):
        rows.append({"No": name, "Result": "Path length (km)", **{lab: float(summaries[lab]["lengths"][i]) for lab in labels}})
        rows.append({"No": name, "Result": "Flight time (h)",
                     **{lab: float(summaries[lab]["arrival_time"]) if synced[lab] else np.nan for lab in labels}})
    note = "Best run = the run with the lowest total cost (feasible runs first)."
    if len(names) > 1 and any(synced.values()):
        note += " Flight times are equal across UAVs by the synchronized-arrival rule."
    elif len(names) == 1:
        note += " Flight time: the path length at the UAV's top speed (one UAV: nothing to synchronize with)."
    for lab in labels:
        feasible = bool(summaries[lab].get("feasible", True))
        if not feasible:
            note += f" {lab}: no feasible run; its best run (lowest total; where every total is infinite, least violation) violates a constraint."
        crossing = summaries[lab].get("terrain_between") or []
        if crossing:
            note += (f" {lab}: the straight flight between two path samples of {', '.join(crossing)} meets the "
                     "terrain; the cost tests the samples only (as in the paper)"
                     + (", so the run counts as feasible." if feasible else "."))
        if not synced[lab]:
            lo, hi = (summaries[lab].get("arrival_window") or [np.nan, np.nan])
            note += (f" {lab}: no synchronized arrival: the UAVs' arrival windows do not intersect (latest earliest "
                     f"arrival {lo:.4f} h > earliest latest arrival {hi:.4f} h), so its flight times are n/a.")
    older = [lab for lab in labels if summaries[lab].get("between_unchecked")]
    if older:
        who = "Every best run here was" if len(older) == len(labels) else f"The best runs of {', '.join(older)} were"
        note += (f" {who} stored by an older build, whose final check did not yet test the straight flight between "
                 "two path samples against the terrain: the verdicts are of the samples only (tools/recheck_final.py "
                 "in the repository runs the current check on the stored plans).")
    return Table(key, title, pd.DataFrame(rows), note)


def wilcoxon_pvalue_table(wtab: pd.DataFrame, key: str = "wilcoxon_p", column: str = "p") -> Table:
    """Table 13: one row per case, one column per compared algorithm, the Wilcoxon p-value."""
    if wtab.empty:
        raise ValueError("no Wilcoxon comparisons to tabulate")
    ref = ", ".join(dict.fromkeys(wtab["reference"]))
    others = list(dict.fromkeys(wtab["other"]))
    rows = []
    for (exp, prob), g in wtab.groupby(["experiment", "problem"], sort=False):
        gi = g.set_index("other")
        rows.append({"experiment": exp, "problem": prob, **{o: gi.at[o, column] if o in gi.index else np.nan for o in others}})
    kind = "Holm-adjusted p-values" if column == "p_holm" else "p-values"
    note = (f"Two-sided Wilcoxon signed-rank {kind} of {ref} against each algorithm on the per-run total cost, "
            f"paired by run index (exact for up to {S.SIGNED_RANK_EXACT_MAX} non-zero pairs)."
            + (" n/a: not tested (no finished run)." if (wtab["outcome"] == S.NO_FINISHED_RUN).any() else "")
            + reference_notes(wtab))
    return Table(key, f"Wilcoxon signed-rank test {kind}: {ref} against the other algorithms", pd.DataFrame(rows), note)


#: the sample a rank-based median is of: every finished run, an infinite one counted as the worst
ALL_RUNS = "all runs, inf worst"


def wilcoxon_detail_table(wtab: pd.DataFrame, key: str = "wilcoxon_detail") -> Table:
    cols = ["problem", "reference", "other", "n_pairs", "zeros", "dropped", "ref_median", "other_median",
            "T_plus", "p", "p_holm", "a12", "magnitude", "outcome", "p_ranksum_holm", "ranksum_outcome", "disagree"]
    note = ("Signed-rank test on runs paired by run index (common random numbers), primary. n_pairs: non-zero "
            "differences used; zeros: tied pairs dropped; dropped: pairs missing a run. a12 = probability that a "
            "run of the reference costs less than one of the other (ties count half), each run against every run "
            "of the other over the runs that have a partner: all runs when none failed, tied pairs included "
            "(0.5: no effect). "
            "outcome: better/worse when p_holm < alpha and A12 and the paired differences point the same way, "
            "'mixed' when they do not; 'not significant' is not 'no difference', and 'too few pairs' means the "
            "problem's tests cannot reach alpha at all (the exact test's smallest p is 2 / 2^n, times the number "
            "of tests under Holm). Robustness column: the unpaired rank-sum test on all runs, Holm-corrected the "
            "same way ('too few runs' where its tests cannot reach alpha: untied samples of n1 and n2 runs give an "
            "exact p of at least 2 / C(n1 + n2, n1)); disagree = one test finds a difference the other does not."
            + (f" '{S.NO_FINISHED_RUN}': every run of the other failed; it is not in Holm's family."
               if (wtab["outcome"] == S.NO_FINISHED_RUN).any() else "")
            + (f" '{S.ALL_TIED}': every paired difference is 0, so there is nothing to rank (not a finding of "
               "equality either)." if (wtab["outcome"] == S.ALL_TIED).any() else "") + reference_notes(wtab))
    note += (f" Medians here are over {ALL_RUNS} (as the tests rank them); the other tables' medians are over the "
             "finite runs only.")
    frame = wtab[cols].rename(columns={"ref_median": f"ref_median ({ALL_RUNS})",
                                       "other_median": f"other_median ({ALL_RUNS})"})
    return Table(key, "Wilcoxon signed-rank test, details with Holm correction and A12 effect size",
                 frame.reset_index(drop=True), note)


def reference_notes(frame: pd.DataFrame) -> str:
    """" In <problem>: reference X has no finished run: compared against Y instead." for each
    case of a Wilcoxon table or robust summary whose reference was replaced ("" when none was)."""
    if "reference_note" not in frame.columns:
        return ""
    notes = frame.loc[frame["reference_note"].astype(bool), ["problem", "reference_note"]].drop_duplicates()
    return "".join(f" In {r.problem}: {r.reference_note}." for r in notes.itertuples())


def friedman_table(result, key: str, title: str, left_out: Sequence[str] = ()) -> Table:
    """Average Friedman ranks with the Nemenyi p-value of each algorithm against the best-ranked;
    ``left_out`` are the labels without a finished run, named in the note."""
    best = result.ranks.idxmin()
    frame = pd.DataFrame({"algorithm": result.ranks.index, "average rank": result.ranks.to_numpy(),
                          f"Nemenyi p vs {best}": [result.posthoc.at[lab, best] for lab in result.ranks.index]})
    frame = frame.sort_values("average rank", kind="stable").reset_index(drop=True)
    how = (f" (by {S.FRIEDMAN_RESAMPLES:,} within-run permutations, below {S.FRIEDMAN_PERMUTATION_BELOW} runs)"
           if getattr(result, "method", "chi-square") == "permutation" else "")
    note = (f"Friedman chi-square = {result.statistic:.4f}, p = {fmt(result.pvalue)}{how}, over {result.blocks} complete runs "
            f"({result.dropped} incomplete dropped); Nemenyi critical difference {result.cd:.3f} at alpha = {result.alpha}."
            + (f" Left out: {', '.join(left_out)} (no finished run)." if left_out else ""))
    return Table(key, title, frame, note)


def ablation_table(totals: pd.DataFrame, strategies: Mapping[str, Sequence[str]], all_strategies: Sequence[str],
                   base: str, key: str, title: str) -> Table:
    """Table 14: per variant, a yes/no column per strategy, mean, std and improvement of the
    mean over the base variant (%), from finite totals; infinite runs are counted.

    The improvement is ``100 (mean(base) - mean(variant)) / |mean(base)|``: positive when the
    variant's mean is lower, whatever the sign of the base's mean (a BBOB function with a
    negative optimum); the base's own row is 0, NaN when the base mean is 0 or NaN."""
    rows = []
    stats = {}
    for lab in strategies:
        v = totals.loc[totals["label"] == lab, "total"].to_numpy(float)
        stats[lab] = (*S.finite_mean_std(v), int(np.isinf(v).sum()))
    base_mean = stats[base][0]
    usable = math.isfinite(base_mean) and base_mean != 0
    for lab, used in strategies.items():
        mean, std, inf = stats[lab]
        imp = (0.0 if lab == base else 100.0 * (base_mean - mean) / abs(base_mean)) if usable else np.nan
        rows.append({"Variant": lab, **{s: ("yes" if s in used else "no") for s in all_strategies}, "Mean": mean,
                     "Std": std, "Infinite runs": inf, f"Improvement over {base} (%)": imp})
    note = ("Mean and Std of finite per-run totals; improvement = (mean(base) - mean(variant)) / |mean(base)| "
            "(> 0: the variant's mean is lower, also where costs are negative).")
    return Table(key, title, pd.DataFrame(rows), note)


def sensitivity_table(table: pd.DataFrame, key: str, title: str) -> Table:
    """Table 15: parameter, setting, mean, std (and infinite and failed run counts) of the total cost."""
    cols = ["parameter", "setting", "label", "mean", "std", "infinite", "failed", "base"]
    note = ("The base configuration appears once per parameter at its own setting (base = yes). Mean and std are "
            "over the finite totals of the finished runs; infinite and failed runs are counted apart.")
    return Table(key, title, table[cols].reset_index(drop=True), note)


def robust_table(robust: pd.DataFrame, key: str, title: str) -> Table:
    """Median, IQR, feasible-run rate and bootstrap intervals beside mean and std (one case of
    :func:`mtjo_bench.framework.stats.robust_summary`)."""
    f = robust
    ref = ", ".join(dict.fromkeys(f["reference"]))
    frame = pd.DataFrame({
        "algorithm": f["label"], "runs": f["runs"], "feasible rate": f["feasible_rate"], "infinite": f["infinite"],
        "mean": f["mean"], "mean 95% CI": [fmt_interval(a, b) for a, b in zip(f["mean_lo"], f["mean_hi"])],
        "std": f["std"], "median": f["median"], "IQR": f["iqr"], "q25": f["q25"], "q75": f["q75"],
        f"paired mean diff. to {ref}": f["diff_mean"],
        "diff. 95% CI": [fmt_interval(a, b) for a, b in zip(f["diff_lo"], f["diff_hi"])],
        # a count: printed as an integer (the reference's own row has none)
        "pairs": pd.Series([np.nan if np.isnan(v) else int(v) for v in f["pairs"].to_numpy(float)], dtype=object,
                           index=f.index),
    })
    note = (f"Finite per-run totals. Intervals: percentile bootstrap (seeded; the intervals of scipy.stats.bootstrap), "
            f"n/a below {S.MIN_INTERVAL_N} values; on heavy-tailed costs they cover less than 95 % even above "
            "(about 78 % at 10 and 86 % at 30 lognormal values): read them as rough. Paired "
            f"difference = algorithm minus {ref} over runs with the same index where both are finite (> 0: {ref} "
            "costs less; a run infinite on either side is left out, so the infinite counts must be read beside "
            "it). Feasible rate: share of runs feasible for every agent." + reference_notes(f))
    # the CSV: each interval as its two ends, numbers at full precision (NaN, an empty cell, where n/a)
    raw = frame.drop(columns=["mean 95% CI", "diff. 95% CI"])
    for name, lo, hi, after in (("mean 95% CI", "mean_lo", "mean_hi", "mean"),
                                ("diff. 95% CI", "diff_lo", "diff_hi", f"paired mean diff. to {ref}")):
        at = raw.columns.get_loc(after) + 1
        raw.insert(at, f"{name} high", f[hi].to_numpy(float))
        raw.insert(at, f"{name} low", f[lo].to_numpy(float))
    return Table(key, title, frame, note, raw)


def fmt_interval(lo: float, hi: float) -> str:
    return "n/a" if not (np.isfinite(lo) and np.isfinite(hi)) else f"[{fmt(lo)}, {fmt(hi)}]"


def equal_evaluations_table(totals: pd.DataFrame, at: pd.DataFrame, base: str, budget: int, key: str,
                            title: str, alpha: float = 0.05) -> Table:
    """Each ablation variant's best total cost after the base variant's evaluations per agent,
    beside its final cost, with the signed-rank test against the base's best at that count
    (both from the histories) and its outcome under the Wilcoxon tables' rule (Holm over the variants)."""
    labels = list(dict.fromkeys(totals.sort_values("position", kind="stable")["label"]))
    b = at[at["label"] == base].set_index("run")["total"]
    rows, ps, tests = [], [], []
    for lab in labels:
        t = totals[totals["label"] == lab]
        a = at[at["label"] == lab].set_index("run")
        both = a.index.intersection(b.index)
        x, y = a.loc[both, "total"].to_numpy(float), b.loc[both].to_numpy(float)
        res = S.signed_rank_test(x, y) if lab != base and len(both) else None
        p = res.pvalue if res is not None else np.nan
        ps.append(p)
        tests.append(res)
        rows.append({"variant": lab, "evaluations per run": t["evaluations"].mean(),
                     "final total (median)": t["total"].median(),
                     f"total after {budget} evaluations per agent (median)": a["total"].median() if len(a) else np.nan,
                     f"{base} at that point (median)": float(np.median(y)) if len(y) else np.nan,
                     "runs reaching it": int(a["reached"].sum()) if len(a) else 0, "p vs base": p,
                     "A12 vs base": S.vargha_delaney_a12(y, x) if lab != base and len(both) else np.nan})
    frame = pd.DataFrame(rows)
    frame["p vs base (Holm)"] = S.holm(ps)
    most = max((r.n for r in tests if r is not None), default=0)
    floor = S.holm_floor(sum(r is not None for r in tests), most)
    frame["outcome vs base"] = [
        "" if r is None else S.ALL_TIED if r.n == 0  # every pair tied, as the Wilcoxon tables say it
        else S.pair_outcome(float(ph), alpha, float(a12), r.n, S.paired_direction(r), floor)
        for r, ph, a12 in zip(tests, frame["p vs base (Holm)"], frame["A12 vs base"])]
    note = (f"Outcome (alpha = {alpha:g}, Holm over the variants): better / worse when the Holm p is below alpha "
            "and the pairs and A12 agree (better: the variant costs less there), too few pairs when no p can reach "
            "alpha, all pairs tied when every pair is equal (its p of 1 is no test), else not significant. "
            f"At {budget} evaluations per agent ({base}'s whole budget), the best-so-far total cost of each run, "
            f"paired by run with {base}'s best-so-far at the same count (both from the convergence histories; a "
            "final total re-scores the best set against the final team, so it can differ from the last "
            "best-so-far); A12 > 0.5: the variant costs less there. A variant that "
            "spends more than the base has had no more evaluations than the base at this point: its gain here is "
            "the gain per evaluation, its gain in the final total includes the extra evaluations. Medians are "
            "over all runs, an infinite total ranked worst (as the test ranks it).")
    return Table(key, title, frame, note)
