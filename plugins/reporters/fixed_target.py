r"""Fixed-target analysis (COCO style) for problems with a known optimum.

Every run of a problem that knows its optimum stores ``f_opt`` and a trace of
``(evaluation number, best value so far)`` at every improvement
(:attr:`mtjo_bench.framework.loop.Context.trace`), so its error ``f - f_opt`` is known
at every evaluation.  From it:

* **targets**: 51 values log-spaced from ``1e2`` to ``1e-8`` of ``f - f_opt`` (five per
  decade, COCO's set);
* **runtime** of a (run, target) pair: the number of the first evaluation whose error
  is ``<= target``; ``inf`` when the run never reached it;
* **ECDF**: the fraction of (run, target) pairs whose runtime is ``<= x * dim`` over a
  log grid of ``x`` (evaluations per variable), per function (over its instances) and
  aggregated over every problem of an experiment (the suite view);
* **ERT**: expected running time per target, ``sum of evaluations spent (the runtime
  of successful runs, the whole budget of the others) / number of successful runs``
  (``inf`` without a success), per function;
* **fixed-budget view**: the median error at 10 %, 50 % and 100 % of the budget.

Comparison rule of the headline (fixed before any numbers are looked at): per run, the
area under its own ECDF (the mean of the fraction of the 51 targets reached within
``x * dim`` evaluations over a log grid of x from 1 to the largest budget / dim, 20 points
per decade; 1 = every target within the first ``dim`` evaluations), paired by problem and run index
between two algorithms; two-sided Wilcoxon signed-rank test, Holm-corrected over all
pairs of algorithms of one experiment, ``alpha = 0.01``: "better" / "worse" when
significant and the mean AUC and the side the signed ranks favour agree, "mixed" when
significant and they do not, "all pairs tied" when every paired difference is 0, "too few pairs" when
no test of the family can reach alpha (too few non-zero pairs), "no significant
difference" otherwise.  Labels with the same
configuration (the same config hash) hold the same runs: they are analysed once, under
the first label.

Compute (pure functions of DataFrames), render (functions returning a ``Figure``) and
the reporter that writes ``fixed_target/fixed_target.md`` with PNG figures and
``ert.csv`` are kept apart below.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from mtjo_bench.framework.problem import below_optimum
from mtjo_bench.framework.report import Reporter, markdown_table
from mtjo_bench.framework.stats import ALL_TIED, first_alike, holm, paired_direction, signed_rank_test
from mtjo_bench.framework.store import ResultStore

__all__ = [
    "TARGETS", "ALPHA", "FixedTargetReport", "error_traces", "runtimes", "ecdf", "run_auc", "ert_table",
    "fixed_budget_table", "pairwise_verdicts", "ecdf_figure", "ecdf_grid_figure",
]

#: 1e2 ... 1e-8, five per decade
TARGETS: np.ndarray = 10.0 ** np.linspace(2.0, -8.0, 51)
ALPHA = 0.01
#: points per decade of the ECDF's evaluation grid
GRID_PER_DECADE = 20


# ------------------------------------------------------------------ compute
def _group_name(label: str, summary: dict[str, Any], dim: int) -> str:
    """The function a run belongs to: its problem label without instance and dimension, plus ``d-D``."""
    if "function_name" in summary:
        return f"f{int(summary['function']):02d} {summary['function_name']} {dim}-D"
    base = re.sub(r"(instance|dim)=[^,\]]*,?", "", label).replace(",]", "]").replace("[]", "")
    return f"{base} {dim}-D"


def _functions(groups: pd.Series) -> int:
    """How many functions the groups of :func:`_group_name` are: a group is a function in one
    dimension ("rastrigin 2-D", "rastrigin 5-D": one function)."""
    return len({g.rsplit(" ", 1)[0] for g in groups})


def error_traces(details: pd.DataFrame) -> pd.DataFrame:
    """One row per finished single-agent run that has a known optimum.

    ``details`` is :meth:`ResultStore.run_details`.  Columns: experiment, problem,
    group (the function: the problem without its instance), label, position, run, dim,
    budget (evaluations used), evals and error (the trace: arrays of the evaluation
    numbers and ``f - f_opt`` at each improvement).
    """
    rows = []
    for rec in details.itertuples(index=False):
        if rec.status != "ok" or len(rec.agents) != 1:
            continue
        agent = rec.agents[0]
        if "optimum" not in agent or "trace" not in agent:
            continue
        trace = np.asarray(agent["trace"], dtype=float).reshape(-1, 2)
        f_opt = float(agent["optimum"])
        reached = float(trace[:, 1].min()) if trace.size else math.inf  # the best feasible value evaluated
        dim = len(agent["best_x"])
        rows.append({
            "experiment": rec.experiment, "problem": rec.problem,
            "group": _group_name(rec.problem, rec.summary, dim), "label": rec.label,
            "position": int(rec.position), "run": int(rec.run), "dim": dim,
            "budget": int(agent["evaluations"]), "evals": trace[:, 0],
            "error": np.maximum(trace[:, 1] - f_opt, 0.0),
            # below the optimum by more than rounding: optimum() is wrong (the error above reads it as 0)
            "below": bool(below_optimum(reached, f_opt)),
            "lowest": reached - f_opt,
        })
    return pd.DataFrame(rows, columns=["experiment", "problem", "group", "label", "position", "run", "dim",
                                       "budget", "evals", "error", "below", "lowest"])


def _wrong_optima(traces: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """``traces`` without the problems a run went below the optimum of, and the sentence saying
    so ("" when none did): their targets measure distance to a wrong value, and every such run
    would count as solved to 1e-8."""
    if traces.empty or not traces["below"].any():
        return traces, ""
    bad = traces[traces["below"]].groupby(["experiment", "problem"], sort=False).agg(
        runs=("run", "size"), lowest=("lowest", "min"))
    keep = ~pd.MultiIndex.from_frame(traces[["experiment", "problem"]]).isin(bad.index)
    said = "; ".join(f"{prob} ({exp}): {int(r.runs)} run(s) reached a feasible value below its optimum() "
                     f"(lowest f - f_opt {r.lowest:.4g})" for (exp, prob), r in bad.iterrows())
    return traces[keep], (f"Left out, every run of: {said}. That optimum is wrong, so the targets of the problem "
                          "mean nothing; fix optimum() (`mtjo-bench check PROBLEM` tests it).")


def _first_hits(evals: np.ndarray, error: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Runtime to each target: first evaluation with error <= target (``inf`` if none)."""
    if error.size == 0:
        return np.full(targets.size, np.inf)
    # the error is non-increasing along a trace, so the first hit is a binary search
    idx = np.searchsorted(-error, -targets, side="left")
    out = np.full(targets.size, np.inf)
    ok = idx < error.size
    out[ok] = evals[idx[ok]]
    return out


def runtimes(traces: pd.DataFrame, targets: np.ndarray = TARGETS) -> pd.DataFrame:
    """One row per (run, target): runtime (evaluations, ``inf`` when not reached)."""
    parts = []
    for rec in traces.itertuples(index=False):
        rt = _first_hits(rec.evals, rec.error, targets)
        parts.append(pd.DataFrame({
            "experiment": rec.experiment, "problem": rec.problem, "group": rec.group, "label": rec.label,
            "position": rec.position, "run": rec.run, "dim": rec.dim, "budget": rec.budget,
            "target": targets, "runtime": rt,
        }))
    if not parts:
        return pd.DataFrame(columns=["experiment", "problem", "group", "label", "position", "run", "dim", "budget",
                                     "target", "runtime"])
    return pd.concat(parts, ignore_index=True)


def _grid(rt: pd.DataFrame) -> np.ndarray:
    top = float((rt["budget"] / rt["dim"]).max())
    decades = max(np.log10(top), 0.1)
    return np.logspace(0.0, np.log10(top), int(np.ceil(decades * GRID_PER_DECADE)) + 1)


def ecdf(rt: pd.DataFrame, by: list[str], grid: np.ndarray | None = None) -> pd.DataFrame:
    """Fraction of (run, target) pairs solved within ``x * dim`` evaluations, per ``by`` group.

    Columns: the ``by`` keys, ``x`` (evaluations / dim) and ``fraction``.
    """
    grid = _grid(rt) if grid is None else grid
    out = []
    for key, g in rt.groupby(by, sort=False):
        scaled = np.sort((g["runtime"] / g["dim"]).to_numpy())
        frac = np.searchsorted(scaled, grid, side="right") / scaled.size
        key = key if isinstance(key, tuple) else (key,)
        out.append(pd.DataFrame({**dict(zip(by, key)), "x": grid, "fraction": frac}))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame(columns=[*by, "x", "fraction"])


def run_auc(rt: pd.DataFrame, grid: np.ndarray | None = None) -> pd.DataFrame:
    """Per run, the area under its own ECDF on the log grid (mean fraction of targets reached).

    Columns: experiment, problem, label, position, run, auc, final (fraction reached in the budget).
    """
    grid = _grid(rt) if grid is None else grid
    rows = []
    for key, g in rt.groupby(["experiment", "problem", "label", "position", "run"], sort=False):
        scaled = np.sort((g["runtime"] / g["dim"]).to_numpy())
        frac = np.searchsorted(scaled, grid, side="right") / scaled.size
        rows.append({**dict(zip(["experiment", "problem", "label", "position", "run"], key)),
                     "auc": float(frac.mean()), "final": float(np.isfinite(scaled).mean())})
    return pd.DataFrame(rows)


def ert_table(rt: pd.DataFrame) -> pd.DataFrame:
    """ERT per (experiment, group, label, target), with successes and trials."""
    g = rt.assign(success=np.isfinite(rt["runtime"]),
                  spent=np.where(np.isfinite(rt["runtime"]), rt["runtime"], rt["budget"]))
    agg = g.groupby(["experiment", "group", "label", "dim", "target"], sort=False).agg(
        spent=("spent", "sum"), successes=("success", "sum"), trials=("success", "size")).reset_index()
    agg["ert"] = np.where(agg["successes"] > 0, agg["spent"] / agg["successes"].clip(lower=1), np.inf)
    return agg.drop(columns="spent")


def fixed_budget_table(traces: pd.DataFrame, fractions: tuple[float, ...] = (0.1, 0.5, 1.0)) -> pd.DataFrame:
    """Median error ``f - f_opt`` over the runs of each (experiment, group, label) at budget fractions."""
    rows = []
    for key, g in traces.groupby(["experiment", "group", "label"], sort=False):
        row = dict(zip(["experiment", "group", "label"], key))
        for q in fractions:
            vals = []
            for rec in g.itertuples(index=False):
                k = np.searchsorted(rec.evals, q * rec.budget, side="right") - 1
                vals.append(rec.error[k] if k >= 0 else np.inf)
            row[f"{q:g}"] = float(np.median(vals))
        rows.append(row)
    return pd.DataFrame(rows)


def pairwise_verdicts(auc: pd.DataFrame, alpha: float = ALPHA) -> pd.DataFrame:
    """Every pair of algorithms of each experiment, by the rule in the module docstring.

    Columns: experiment, a, b, n, median_a, median_b, p, nonzero (non-zero differences the
    test ranks), p_holm, verdict (for ``a`` against ``b``): "all pairs tied" where every
    difference is 0, "too few pairs" where the
    family's tests cannot reach ``alpha`` at all (2 / 2^n per test, times the family's size
    under Holm), else "no significant difference" when not significant.
    """
    rows = []
    for exp, g in auc.groupby("experiment", sort=False):
        labels = list(dict.fromkeys(g.sort_values("position", kind="stable")["label"]))
        wide = g.pivot_table(index=["problem", "run"], columns="label", values="auc")
        pairs = []
        for i, a in enumerate(labels):
            for b in labels[i + 1:]:
                both = wide[[a, b]].dropna()
                res = signed_rank_test(both[a].to_numpy(), both[b].to_numpy())
                pairs.append({"experiment": exp, "a": a, "b": b, "n": len(both),
                              "median_a": float(both[a].median()), "median_b": float(both[b].median()),
                              "mean_a": float(both[a].mean()), "mean_b": float(both[b].mean()),
                              "p": res.pvalue, "nonzero": res.n, "diff": float((both[a] - both[b]).median()),
                              # +1: the ranks favour a (a larger area than b), -1: b, 0: neither
                              "side": paired_direction(res) if res.n else 0})
        adj = holm([p["p"] for p in pairs])
        # the smallest p Holm can give over the family: m tests of at most n non-zero pairs (2 / 2^n each)
        floor = min(1.0, len(pairs) * 2.0 / 2.0 ** max((p["nonzero"] for p in pairs), default=0))
        for p, q in zip(pairs, adj):
            if q < alpha:
                by_mean = 1 if p["mean_a"] > p["mean_b"] else -1 if p["mean_a"] < p["mean_b"] else 0
                verdict = ("better" if by_mean > 0 else "worse") if by_mean and by_mean == p.pop("side") else "mixed"
            elif p["n"] and not p["nonzero"]:
                verdict = ALL_TIED  # every difference 0: nothing to rank
            elif floor >= alpha or 2.0 / 2.0 ** p["nonzero"] >= alpha:
                verdict = "too few pairs"
            else:
                verdict = "no significant difference"
            p.pop("side", None)
            rows.append({**p, "p_holm": float(q), "verdict": verdict})
    return pd.DataFrame(rows)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


# ------------------------------------------------------------------ render
_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
            "#7f7f7f", "#bcbd22"]


def _style(i: int) -> dict[str, Any]:
    return {"color": _COLOURS[i % len(_COLOURS)], "linestyle": ["-", "--", "-.", ":"][(i // len(_COLOURS)) % 4]}


def ecdf_figure(curves: pd.DataFrame, labels: list[str], title: str = "") -> Figure:
    """One panel: the ECDF of every algorithm (``curves`` from :func:`ecdf` by label)."""
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for i, lab in enumerate(labels):
        c = curves[curves["label"] == lab]
        ax.step(c["x"], c["fraction"], where="post", label=lab, lw=1.6, **_style(i))
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("evaluations / dimension")
    ax.set_ylabel("fraction of (run, target) pairs")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    return fig


def ecdf_grid_figure(curves: pd.DataFrame, labels: list[str], title: str = "") -> Figure:
    """One small ECDF panel per function (``curves`` from :func:`ecdf` by group and label)."""
    groups = list(dict.fromkeys(curves["group"]))
    cols = min(len(groups), 4)
    rows = -(-len(groups) // cols)
    fig = Figure(figsize=(3.2 * cols, 2.4 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    for k, grp in enumerate(groups):
        ax = axes[k // cols][k % cols]
        for i, lab in enumerate(labels):
            c = curves[(curves["group"] == grp) & (curves["label"] == lab)]
            ax.step(c["x"], c["fraction"], where="post", label=lab, lw=1.2, **_style(i))
        ax.set_xscale("log")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(grp, fontsize=8)
        ax.grid(True, which="both", alpha=0.25)
    for k in range(len(groups), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    handles, names = axes[0][0].get_legend_handles_labels()
    # the title heads the legend: a separate suptitle and a legend collide in constrained layout
    fig.legend(handles, names, loc="outside upper center", ncols=min(len(labels), 8), fontsize=8,
               title=title or None, title_fontsize=10, frameon=False)
    fig.supxlabel("evaluations / dimension", fontsize=9)
    fig.supylabel("fraction of (run, target) pairs", fontsize=9)
    return fig


def _save_png(fig: Figure, path: Path) -> Path:
    """A palette PNG, as every report figure (:func:`figures.save_figure`)."""
    from .figures import save_figure

    return save_figure(fig, Path(path).with_suffix(""), dpi=100)[0]


def _left_out(details: pd.DataFrame) -> str:
    """The sentence naming the runs this analysis leaves out, and why ("" when none is)."""
    if details.empty:
        return ""
    failed = details[details["status"] != "ok"]
    ok = details[details["status"] == "ok"]
    multi = int(sum(len(a) != 1 for a in ok["agents"]))
    unknown = int(sum(len(a) == 1 and ("optimum" not in a[0] or "trace" not in a[0]) for a in ok["agents"]))
    said = []
    if len(failed):
        per = failed.groupby("label", sort=False).size()
        total = details.groupby("label", sort=False).size()
        said.append(f"{len(failed)} failed run(s) (" + ", ".join(f"{lab} {n} of {total[lab]}" for lab, n in per.items())
                    + "; their errors are in `mtjo-bench export DIR --table runs`)")
    if multi:
        said.append(f"{multi} run(s) of multi-agent problems (the analysis is of one objective per run)")
    if unknown:
        said.append(f"{unknown} run(s) of problems without a known optimum")
    return ("Left out of every table and figure below: " + "; ".join(said) + ".") if said else ""


# ------------------------------------------------------------------ the reporter
def _fmt(v: float) -> str:
    if not np.isfinite(v):
        return "inf"
    return f"{v:.3g}"


def _md(df: pd.DataFrame) -> str:
    return markdown_table(df, lambda v: _fmt(v) if isinstance(v, float) else str(v))


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


class FixedTargetReport(Reporter):
    """fixed_target/fixed_target.md: ECDFs (per function and aggregated), ERT, fixed-budget errors."""

    name = "fixed_target"
    #: targets shown in the Markdown ERT tables (all 51 are in ert.csv)
    SHOWN = (1e1, 1e-1, 1e-3, 1e-8)

    def build(self, store: ResultStore, out_dir: Path) -> list[Path]:
        folder = Path(out_dir) / "fixed_target"
        folder.mkdir(parents=True, exist_ok=True)
        details = store.run_details()
        traces = error_traces(details)
        parts = ["# Fixed-target analysis", ""]
        left = _left_out(details)
        if left:
            parts += [left, ""]
        # labels that name one configuration hold the same runs: tested once, under the first label
        variants = store.variants_frame().drop_duplicates(["experiment", "label"]).sort_values("position",
                                                                                              kind="stable")
        aliases = {(exp, lab): orig for exp, v in variants.groupby("experiment", sort=False)
                   for lab, orig in first_alike(zip(v["label"], v["config_hash"])).items() if lab != orig}
        if aliases:
            parts += ["Same configuration, same runs, analysed once under the first label: "
                      + "; ".join(f"{lab} = {orig} ({exp})" for (exp, lab), orig in aliases.items()) + ".", ""]
            traces = traces[[(e, lab) not in aliases for e, lab in zip(traces["experiment"], traces["label"])]]
        traces, wrong = _wrong_optima(traces)  # counted once per run: after the aliases are dropped
        if wrong:
            parts += [wrong, ""]
        written: list[Path] = []
        if traces.empty:
            parts.append("Nothing left to analyse." if wrong else
                         "No finished run of a problem with a known optimum: nothing to analyse.")
            target = folder / "fixed_target.md"
            target.write_text("\n".join(parts) + "\n", encoding="utf-8")
            return [target]
        parts += [
            f"Targets: {TARGETS.size} values of `f - f_opt` log-spaced from 1e2 to 1e-8. Runtime: the first "
            "evaluation reaching a target. ECDF: fraction of (run, target) pairs solved within "
            "`x * dim` evaluations. ERT: evaluations spent by all runs (the whole budget for an unsuccessful "
            "run) per successful run, divided by `dim` in the tables below.", "",
            f"Rule for every verdict (fixed before the numbers): per run, the area under its ECDF; paired by "
            f"problem and run; two-sided Wilcoxon signed-rank test, Holm-corrected over all pairs of one "
            f"experiment, alpha = {ALPHA}; 'better'/'worse' by the mean area where the signed ranks favour the "
            "same side, 'mixed' where they do not; 'too few pairs': the family's tests cannot reach alpha with "
            "so few non-zero pairs (n: pairs, nonzero: pairs that differ; 2 / 2^nonzero per test, times the "
            "number of tests under Holm).", ""]
        rt = runtimes(traces)
        auc = run_auc(rt)
        verdicts = pairwise_verdicts(auc)
        ert = ert_table(rt)
        ert.to_csv(folder / "ert.csv", index=False)  # full precision, as every CSV of the reports
        written.append(folder / "ert.csv")
        for exp, t_exp in traces.groupby("experiment", sort=False):
            r_exp = rt[rt["experiment"] == exp]
            labels = list(dict.fromkeys(t_exp.sort_values("position", kind="stable")["label"]))
            dims = sorted(set(t_exp["dim"]))
            budget = int(t_exp["budget"].max())
            parts += [f"## {exp}", "",
                      f"{_count(t_exp['problem'].nunique(), 'problem')} ({_count(_functions(t_exp['group']), 'function')}), "
                      f"dimension {', '.join(map(str, dims))}, {_count(len(labels), 'algorithm')}, "
                      f"{_count(len(t_exp), 'run')}, budget up to {budget} evaluations.", ""]
            agg = ecdf(r_exp, ["label"])
            written.append(_save_png(ecdf_figure(agg, labels, f"{exp}: all problems"),
                                     folder / f"{_slug(exp)}_ecdf.png"))
            parts += [f"![aggregated ECDF]({_slug(exp)}_ecdf.png)", ""]
            a_exp = auc[auc["experiment"] == exp]
            summary = a_exp.groupby("label", sort=False).agg(
                runs=("auc", "size"), mean_auc=("auc", "mean"), targets_reached=("final", "mean")).reindex(labels)
            summary = summary.sort_values("mean_auc", ascending=False).reset_index()
            parts += ["### Aggregated ECDF, per algorithm", "",
                      "`mean_auc`: mean area under the per-run ECDF: the fraction of the 51 targets reached within x * dim "
                      "evaluations, averaged over a log grid of x from 1 to the largest budget / dim (1 = every "
                      "target within the first dim evaluations); "
                      "`targets_reached`: fraction of (run, target) pairs reached within the budget.", "",
                      _md(summary), ""]
            v = verdicts[verdicts["experiment"] == exp] if "experiment" in verdicts.columns else verdicts
            parts += ["### Pairwise verdicts (area under the ECDF)", ""]
            parts += ([_md(v[["a", "b", "n", "nonzero", "mean_a", "mean_b", "p_holm", "verdict"]]), ""] if len(v) else
                      ["One algorithm: nothing to compare.", ""])
            per = ecdf(r_exp, ["group", "label"])
            written.append(_save_png(ecdf_grid_figure(per, labels, f"{exp}: ECDF per function"),
                                     folder / f"{_slug(exp)}_ecdf_per_function.png"))
            parts += ["### ECDF per function (over its instances and runs)", "",
                      f"![ECDF per function]({_slug(exp)}_ecdf_per_function.png)", ""]
            e_exp = ert[ert["experiment"] == exp]
            for tgt in self.SHOWN:
                # relative match only: np.isclose's default atol (1e-8) would take 1e-8 and 1.6e-8 as one
                # target, and the pivot would average them
                sel = e_exp[np.isclose(e_exp["target"], tgt, rtol=1e-9, atol=0.0)]
                wide = sel.assign(v=sel["ert"] / sel["dim"]).pivot_table(
                    index="group", columns="label", values="v", sort=False)[labels].reset_index()
                succ = sel.pivot_table(index="group", columns="label", values="successes", sort=False)[labels]
                tri = sel.pivot_table(index="group", columns="label", values="trials", sort=False)[labels]
                cells = wide.copy()
                for lab in labels:  # each function's own trials (functions may have different instances)
                    cells[lab] = [f"{_fmt(x)} ({int(s)}/{int(t)})" for x, s, t in zip(wide[lab], succ[lab], tri[lab])]
                parts += [f"### ERT / dim to reach f - f_opt <= {tgt:g} (successes/trials)", "", _md(cells), ""]
            fb = fixed_budget_table(t_exp)
            fb = fb[fb["experiment"] == exp].drop(columns=["experiment"])
            parts += ["### Fixed budget: median f - f_opt at 10 %, 50 % and 100 % of the budget", ""]
            cols = [c for c in fb.columns if c not in ("group", "label")]
            wide = fb.pivot_table(index="group", columns="label", values="1", sort=False)[labels].reset_index()
            parts += ["At the full budget:", "", _md(wide), ""]
            long = fb.rename(columns={c: f"at {float(c):.0%}" for c in cols})
            parts += ["Every budget fraction:", "", _md(long), ""]
        target = folder / "fixed_target.md"
        target.write_text("\n".join(parts) + "\n", encoding="utf-8")
        return [target, *written]
