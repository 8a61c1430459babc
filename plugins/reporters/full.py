"""The ``full`` reporter: headline findings, every table and every figure of a results folder.

Writes ``DIR/report/report.md`` (with ``html=True`` also a self-contained ``DIR/report/report.html``),
``DIR/report/figures/*.png|svg`` and ``DIR/report/tables/*.csv|md|tex``.  Which
sections appear follows the store's content (rules in ``docs/reports.md``):

* every experiment gets an overview table, and per problem ("case") the per-agent
  statistics, boxplots and convergence curves; with two or more algorithms also the
  Wilcoxon tests of the reference algorithm (Holm, A12); with three or more the
  Friedman test with Nemenyi post-hoc and a rank plot;
* an experiment whose ``[analysis] role`` is ``ablation`` gets the ablation table,
  its figure, the best cost at the base variant's evaluations and the strategies'
  efficiency (improvements of the best per 1,000 evaluations);
* an experiment whose role is ``sensitivity`` (the default with ``[[sweeps]]``) gets
  the sensitivity table and plot;
* every case gets robust summaries (median, IQR, feasible-run rate, bootstrap
  intervals of the mean and of the paired difference to the reference);
* a problem that offers ``environment`` and ``decode`` (``offshore_uav``) gets the
  environment figure, the best paths in 3-D and from the top, the inter-UAV
  distance over time and the path length / flight time table.
"""

from __future__ import annotations

import re
import shutil
from functools import cache, partial
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import pandas as pd

from mtjo_bench.framework import stats
from mtjo_bench.framework.config import algorithm_of, sweep_setting, sweep_variants
from mtjo_bench.framework.registry import PluginHost
from mtjo_bench.framework.report import Reporter, UniqueNames, incomplete_note
from mtjo_bench.framework.runconfig import AlgorithmConfig
from mtjo_bench.framework.store import ResultStore

from . import figures as F
from . import tables as T
from .document import Document, Figure
from .options import FullOptions
from .paths import path_data

__all__ = ["FullReport", "FullOptions", "ablation_plan", "sensitivity_rows", "strategy_activity",
           "strategy_efficiency"]


def _slug(*parts: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", "_".join(parts)).strip("_").lower()[:90]


def ablation_plan(variant_cfgs: dict[str, AlgorithmConfig], base: str | None = None) -> tuple[str, dict[str, tuple[str, ...]], list[str]]:
    """``(base label, {label: strategy names}, all strategy names)`` of an ablation experiment.

    ``base`` is the experiment's ``[analysis] base`` (validated when the file was
    loaded); without it, the first variant with the fewest strategies.
    """
    if not variant_cfgs:
        raise ValueError("an ablation needs at least one variant")
    sets = {lab: c.strategy_names for lab, c in variant_cfgs.items()}
    if base is None or base not in sets:
        base = min(sets, key=lambda lab: len(sets[lab]))  # dicts keep position order: first of the fewest
    order = [n for n in max(sets.values(), key=len)]
    return base, sets, order


def _as_float(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def sensitivity_rows(raw: dict[str, Any], totals: pd.DataFrame, hashes: dict[str, str],
                     cfgs: dict[str, AlgorithmConfig] | None = None,
                     unrun: dict[str, AlgorithmConfig] | None = None,
                     failed: dict[str, int] | None = None) -> pd.DataFrame:
    """Rows (parameter, setting, label, mean, std, infinite, failed, base) of every sweep of one case.

    ``failed`` (label -> failed runs; none when omitted) is counted beside the infinite
    runs: a failed run has no total in ``totals``, so mean, std and infinite are over the
    finished runs only.

    The base configuration appears once per parameter, at its own setting (``base``
    True): as the swept label that has its configuration (the base's config hash, or,
    for a base that was not run (``keep_base = false``), its configuration in ``unrun``
    equal to the label's in ``cfgs``), or, when its value is not
    among the swept ones (and the base is kept: ``keep_base``), as the base label itself,
    its setting read from ``cfgs`` and placed in numeric order among ascending settings.
    """
    rows = []

    failed = failed or {}

    def stats_of(lab: str) -> tuple[float, float, int, int]:
        v = totals.loc[totals["label"] == lab, "total"].to_numpy(float)
        mean, std = stats.finite_mean_std(v)
        return mean, std, int(np.isinf(v).sum()), int(failed.get(lab, 0))

    for sw in raw.get("sweeps", []):
        base = sw["base"]
        mode = sw.get("mode", "one_at_a_time")
        grid = mode == "grid"
        params = _grid_order(base, sw["parameters"], hashes) if grid else sw["parameters"]
        found_rows: dict[str, list[dict[str, Any]]] = {}
        # the variants this sweep made (not every label that starts like them: a grid and a
        # one-at-a-time sweep of one base make labels of both shapes)
        made = dict(sweep_variants(base, params, mode))
        for lab in hashes:
            if lab not in made:
                continue
            if grid:
                pname, setting = "grid: " + ", ".join(params), lab[len(base) + 1:-1]
            else:
                pname = made[lab][0][0]
                setting = lab[len(base) + len(pname) + 2:-1]
            mean, std, inf, fail = stats_of(lab)
            same = (hashes[base] == hashes[lab] if base in hashes else
                    base in (unrun or {}) and lab in (cfgs or {}) and cfgs[lab].as_dict() == unrun[base].as_dict())
            found_rows.setdefault(pname, []).append(
                {"parameter": pname, "setting": setting, "label": lab, "mean": mean, "std": std,
                 "infinite": inf, "failed": fail, "base": same})
        kept = base in hashes and cfgs is not None and base in cfgs and (totals["label"] == base).any()
        for pname, group in found_rows.items():  # in the order of the variants, as before
            if kept and group and not any(r["base"] for r in group):
                values = [sweep_setting(cfgs[base], p) for p in (params if grid else [pname])]
                if all(v is not None for v in values):
                    setting = ",".join(f"{p}={v}" for p, v in zip(params, values)) if grid else values[0]
                    mean, std, inf, fail = stats_of(base)
                    row = {"parameter": pname, "setting": setting, "label": base, "mean": mean, "std": std,
                           "infinite": inf, "failed": fail, "base": True}
                    nums = [_as_float(r["setting"]) for r in group]
                    at = _as_float(setting)
                    where = len(group)
                    if at is not None and None not in nums and nums == sorted(nums):
                        where = sum(n < at for n in nums)
                    group.insert(where, row)
            rows.extend(group)
    return pd.DataFrame(rows, columns=["parameter", "setting", "label", "mean", "std", "infinite", "failed", "base"])


def _grid_order(base: str, params: dict[str, list[Any]], labels: Iterable[str]) -> dict[str, list[Any]]:
    """``params`` in the order of the experiment file, as the grid's variant labels hold it.

    The store keeps a configuration as canonical JSON, keys sorted, so a stored sweep's
    parameters come back alphabetical, while the labels of a grid's variants name them
    in the file's order (``base[k1=v,k2=v]``): the order in which the keys stand in a stored
    label of the grid, checked by building every label of the grid in that order.
    ``params`` as given when no stored label fits (no variant stored).
    """
    labels = set(labels)
    head = f"{base}["
    for lab in sorted(labels):
        if not (lab.startswith(head) and lab.endswith("]")):
            continue
        body = lab[len(head) - 1:-1]  # "[k1=v,k2=v" with its opening bracket
        where = {k: min((body.find(f"{sep}{k}=") for sep in "[," if f"{sep}{k}=" in body), default=-1)
                 for k in params}
        if min(where.values()) < 0:
            continue
        ordered = {k: params[k] for k in sorted(params, key=where.__getitem__)}
        if all(made in labels for made, _ in sweep_variants(base, ordered, "grid")):
            return ordered
    return params


def _number(value: Any) -> float | None:
    """A stored stat as a float when it is a number (a bool counts 0 or 1), else None."""
    return float(value) if isinstance(value, (int, float)) else None


def _failed_runs(runs: pd.DataFrame) -> dict[str, int]:
    """Label -> its failed runs in ``runs`` (one case's runs frame), in the experiment file's order."""
    order = runs.sort_values("position", kind="stable")
    return {lab: int(g.loc[g["status"] != "ok", "run"].nunique()) for lab, g in order.groupby("label", sort=False)}


def _strategy_records(details: pd.DataFrame):
    """``(position, label, run, strategy, counters)`` of every agent of every finished run, once
    per strategy attached to the agent (the loop stores a dict, maybe empty, for each)."""
    for run, rec in enumerate(details[details["status"] == "ok"].itertuples(index=False)):
        for agent in rec.agents:
            for strategy, counters in agent.get("strategy_stats", {}).items():
                yield rec.position, rec.label, run, strategy, counters


def strategy_activity(details: pd.DataFrame) -> pd.DataFrame:
    """Mean per run and agent of every strategy counter, per label (rows: label, strategy, counter).

    A counter is a stat whose value is a number; stats holding strings, lists or dicts
    (which a strategy may store) are left out.  A strategy creates a counter the first
    time it counts, so an agent the strategy was attached to and whose stats lack a
    counter that it holds elsewhere under the same label counted 0 of it: the mean is over
    every such agent, not only over those where the counter was created.
    """
    records = list(_strategy_records(details))
    seen: dict[tuple, dict[str, None]] = {}
    for position, label, _, strategy, counters in records:
        names = seen.setdefault((position, label, strategy), {})
        for counter, value in counters.items():
            if _number(value) is not None:
                names[counter] = None
    rows = []
    for position, label, _, strategy, counters in records:
        for counter in seen[(position, label, strategy)]:
            rows.append((position, label, strategy, counter, _number(counters.get(counter)) or 0.0))
    if not rows:
        return pd.DataFrame(columns=["label", "strategy", "counter", "mean"])
    frame = pd.DataFrame(rows, columns=["position", "label", "strategy", "counter", "value"])
    out = frame.groupby(["position", "label", "strategy", "counter"], sort=True)["value"].mean().reset_index()
    return out.drop(columns="position").rename(columns={"value": "mean"})


def strategy_efficiency(details: pd.DataFrame) -> pd.DataFrame:
    """Per label and strategy, per run (summed over agents): evaluations spent, rows accepted,
    improvements of an agent's best, and improvements of the best per 1,000 evaluations.

    From the counters ``evaluations``, ``accepted`` and ``best_improved`` the strategies
    record (a non-number under one of those names counts as absent); a strategy that has
    an ``evaluations`` counter in no run of a label is left out for that label (it spends
    none, or does not count what it spends).  Otherwise every run the strategy was attached
    to counts, a counter it did not create there as 0 (a strategy creates a counter the
    first time it counts).
    """
    records = list(_strategy_records(details))
    counted = {(position, label, strategy) for position, label, _, strategy, counters in records
               if _number(counters.get("evaluations")) is not None}
    per: dict[tuple, dict[str, float]] = {}
    for position, label, run, strategy, counters in records:
        if (position, label, strategy) not in counted:
            continue
        acc = per.setdefault((position, label, run, strategy),
                             {"evaluations": 0.0, "accepted": 0.0, "best_improved": 0.0})
        for key in acc:
            acc[key] += _number(counters.get(key)) or 0.0
    rows = [{"position": position, "label": label, "strategy": strategy, **acc}
            for (position, label, _, strategy), acc in per.items()]
    cols = ["label", "strategy", "runs", "evaluations per run", "accepted per run", "best improved per run",
            "improvements per 1,000 evaluations"]
    if not rows:
        return pd.DataFrame(columns=cols)
    frame = pd.DataFrame(rows)
    g = frame.groupby(["position", "label", "strategy"], sort=True)
    out = g.agg(runs=("evaluations", "size"), ev=("evaluations", "mean"), acc=("accepted", "mean"),
                imp=("best_improved", "mean"), ev_sum=("evaluations", "sum"), imp_sum=("best_improved", "sum"))
    out = out.reset_index()
    per_k = np.where(out["ev_sum"] > 0, 1000.0 * out["imp_sum"] / out["ev_sum"].where(out["ev_sum"] > 0, 1.0), np.nan)
    return pd.DataFrame({"label": out["label"], "strategy": out["strategy"], "runs": out["runs"],
                         "evaluations per run": out["ev"], "accepted per run": out["acc"],
                         "best improved per run": out["imp"], "improvements per 1,000 evaluations": per_k},
                        columns=cols)


def _leaders(g: pd.DataFrame, bad: str, mean: str) -> int:
    """How many of the first rows of ``g`` (sorted by ``bad``, then ``mean``) lead together: the
    same count of infinite or failed runs and means that print alike (the tables' rule: rows that
    print alike are a tie, so a difference in the tenth digit names no leader)."""
    top = (g[bad].iloc[0], T.fmt(float(g[mean].iloc[0])))
    return int(sum(1 for k, m in zip(g[bad], g[mean]) if (k, T.fmt(float(m))) == top)) if len(g) else 0


def _change(percent: float) -> str:
    """"12.3 % lower mean; ", or "the same mean; " where the two print alike."""
    text = T.fmt(abs(percent))
    if float(text) == 0.0:
        return "the same mean; "
    return f"{text} % {'lower' if percent > 0 else 'higher'} mean; "


def _posthoc_text(fr: stats.FriedmanResult, best: str) -> str:
    """"; by the Nemenyi post-hoc X ranks lower than A and is not found different from B": what the
    lowest average rank means pair by pair, at the test's alpha."""
    others = fr.ranks.drop(best).sort_values(kind="stable").index
    lower = [lab for lab in others if fr.posthoc.at[best, lab] < fr.alpha]
    same = [lab for lab in others if lab not in lower]
    if not lower:
        return f"; the Nemenyi post-hoc finds {best} not different from any other ({', '.join(same)})"
    return (f"; by the Nemenyi post-hoc {best} ranks lower than {', '.join(lower)}"
            + (f" and is not found different from {', '.join(same)}" if same else ""))


def _experiment_history(history: Callable[[], pd.DataFrame], exp: str) -> pd.DataFrame:
    h = history()
    return h[h["experiment"] == exp]


def _case_history(history: Callable[[], pd.DataFrame], aliases: list[str], prob: str) -> pd.DataFrame:
    """One problem's histories, without the labels that repeat another label's runs."""
    h = history()
    return h[~h["label"].isin(aliases) & (h["problem"] == prob)]


#: the files of each report subfolder that the full reporter owns (others there are left alone)
_OWNED = {"figures": (".png", ".svg"), "tables": (".csv", ".md", ".tex")}


def _move_into_place(stage: Path, root: Path, *, html: bool) -> None:
    """Replace the report in ``root`` by the whole one built in ``stage``.

    The new files are moved in first (a rename, or a copy where a folder is on another file
    system), report.md last; only then do stale figures and tables go.  Files of other kinds in
    those folders stay.  A move that fails leaves the old report.md linking files that all
    still exist."""
    stale: list[Path] = []
    for sub, exts in _OWNED.items():
        folder = root / sub
        folder.mkdir(parents=True, exist_ok=True)
        fresh = {new.name for new in (stage / sub).iterdir()}
        stale += [old for old in folder.iterdir() if old.suffix in exts and old.name not in fresh]
        for name in sorted(fresh):
            shutil.move(stage / sub / name, folder / name)
    if (stage / "report.html").exists():
        shutil.move(stage / "report.html", root / "report.html")
    shutil.move(stage / "report.md", root / "report.md")  # it links what is now in place
    if not html:  # an HTML page from earlier results would contradict report.md
        stale.append(root / "report.html")
    for old in stale:
        old.unlink(missing_ok=True)


#: evaluations per run that differ by more than this factor between algorithms are said in the headlines
UNEQUAL_EFFORT = 1.05


class FullReport(Reporter):
    """report/report.md (and on request a self-contained report.html) with headline findings, all tables
    and figures.

    The reference algorithm, the significance level and the experiment's role come from
    each stored experiment's ``[analysis]``; bootstrap settings from ``[report_options.full]``.
    """

    name = "full"
    Options = FullOptions

    #: with ``html=True`` it also writes report.html and an SVG beside every PNG
    formats = frozenset({"html"})

    def __init__(self, *, host: PluginHost, html: bool = False) -> None:
        super().__init__(host=host)
        self.html = html

    def build(self, store: ResultStore, out_dir: Path) -> list[Path]:
        # the results folder itself: ``store`` may read a rebuild of its archive elsewhere, but the
        # hand-written files beside the results (a discussion) are read from here
        self.out_dir = Path(out_dir)
        root = self.out_dir / "report"
        # built beside the report in force and moved into place when whole: an interrupted or
        # failed build leaves the previous report as it was, not half of each
        stage = self.out_dir / ".report.partial"
        shutil.rmtree(stage, ignore_errors=True)
        self.fig_dir, self.tab_dir = stage / "figures", stage / "tables"
        for folder in (self.fig_dir, self.tab_dir):
            folder.mkdir(parents=True)
        self.written: list[Path] = []
        # figures are drawn in the background, alongside the statistics, with this many processes
        self.figures = F.FigureQueue(svg=self.html, jobs=F.report_jobs(self.jobs), background=True)
        try:
            try:
                files = self._build(store, stage)
            finally:
                self.figures.close()  # a report that failed leaves no drawing process behind
            _move_into_place(stage, root, html=self.html)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        return [root / f.relative_to(stage) if f.is_relative_to(stage) else f for f in files]

    def _build(self, store: ResultStore, root: Path) -> list[Path]:
        self._paths_shown: dict[str, str] = {}  # problem -> the experiment that shows its best paths
        self.headlines: list[str] = []
        self._stem = UniqueNames(_slug)  # "Sphere A" and "sphere-a" must not share a figure file
        body = Document("body")
        runs = store.runs_frame()
        if runs.empty:
            self.headlines.append("No runs are stored in this folder yet.")
        else:
            # the histories are read when the first case needs them: by then the first
            # figures (boxplot, best paths) are queued and drawing beside the read
            history = cache(store.history_frame)
            details = store.run_details()
            variants = store.variants_frame()
            expected = store.expected_runs()
            for exp in store.experiments():
                note = incomplete_note(exp, runs, expected)
                if note:  # before the experiment's own findings: they are of part of its runs
                    self.headlines.append(note)
                if (runs["experiment"] == exp).any():
                    self._experiment(body, exp, store.experiment_config(exp), runs[runs["experiment"] == exp],
                                     cache(partial(_experiment_history, history, exp)),
                                     details[details["experiment"] == exp], variants[variants["experiment"] == exp])
        pre = Document("preamble")
        self.preamble(pre, store)
        doc = Document("Benchmark report")
        self.decision_rules(doc, store)  # the rules first, then the numbers they judge
        doc.heading("Headline findings")
        doc.bullets(self.headlines)
        doc.blocks += pre.blocks + body.blocks
        self.figures.draw(F.report_jobs(self.jobs))
        md, page = root / "report.md", root / "report.html"
        md.write_text(doc.markdown(root) + "\n", encoding="utf-8")
        if not self.html:
            return [md, *self.written]
        page.write_text(doc.html(), encoding="utf-8")
        return [md, page, *self.written]

    def decision_rules(self, doc: Document, store: ResultStore) -> None:
        """The rules every verdict of the report follows, placed before the headline findings."""
        doc.heading("Decision rules (fixed before the numbers)")
        alphas = {exp: self.analysis(store.experiment_config(exp))["alpha"] for exp in store.experiments()}
        levels = "; ".join(f"{exp} {a:g}" for exp, a in alphas.items())
        doc.text("Costs are the best fitness per run; a run's total is the sum over its agents. Runs with an infinite "
                 "total (a cost the problem could not score, or, under a comparison rule that ranks feasibility "
                 "first, a run that ended infeasible) are counted, never averaged; rank-based tests rank them worst. "
                 "Failed runs are counted and left out of every statistic. "
                 "Significance: two-sided, at each experiment's alpha ([analysis] alpha"
                 + (f": {levels}" if levels else "") + "), Holm-corrected within "
                 "each case. The signed-rank test (runs paired by common random numbers) is primary; the rank-sum "
                 "test is a robustness column, and a disagreement between them is flagged. Where the runs cannot "
                 "decide, the verdict says so (not significant is not no difference).")
        doc.bullets([
            "Leader of a case: the fewest infinite or failed runs, then the lowest mean of the finite totals; rows "
            "that print alike are a tie. A description of the runs, not a test.",
            "Pairwise verdict (the reference against each other algorithm): Wilcoxon signed-rank over the runs both "
            f"finished (exact p up to {stats.SIGNED_RANK_EXACT_MAX} non-zero pairs, else the normal approximation), "
            "Holm over the other "
            "algorithms of the case. \"better\" or \"worse\" only when the Holm p is below alpha and the "
            "side the signed ranks favour agrees with Vargha-Delaney's A12; \"mixed\" when they disagree; "
            "\"all pairs tied\" when every difference is 0; \"too few pairs\" when no test of the family can "
            "reach alpha (an exact p is at least 2 / 2^n for n non-zero pairs, times the family's size under "
            "Holm); else \"not significant\".",
            "Effect size: A12 (the probability that a reference run costs less; 0.5: no effect), labelled by "
            "|A12 - 0.5|: " + ", ".join(f"below {bound:g} {label}" for bound, label in stats.A12_BOUNDS)
            + ", else large (n/a where there are too few pairs). A12 compares the two sets of runs (unpaired); a "
            "significant finding whose effect is negligible says so.",
            f"Average ranks: with three or more algorithms, the Friedman test over the runs every algorithm "
            f"finished (ranks within a run, ties averaged, infinite last); its p from chi-square with "
            f"{stats.FRIEDMAN_PERMUTATION_BELOW} or more runs, below by {stats.FRIEDMAN_RESAMPLES:,} seeded "
            "within-run permutations; the Nemenyi post-hoc at the same alpha. One Friedman test per problem, not "
            "corrected across problems: the headline gives their number.",
        ])

    def preamble(self, doc: Document, store: ResultStore) -> None:
        """Sections placed after the headline findings, before the experiments (subclasses)."""

    # ------------------------------------------------------------------ helpers
    def _fig(self, doc: Document, stem: str, caption: str, builder, *args) -> None:
        """Queue ``builder(*args)`` as figure ``stem`` (drawn once, at the end of :meth:`build`)."""
        files = self.figures.add(self.fig_dir / stem, builder, *args)
        if files[0].with_suffix("") == self.fig_dir / stem:  # a repeated figure is listed once
            self.written += files
        doc.figure(Figure(caption, files[0], files[1] if self.html else None))

    def _tab(self, doc: Document, table: T.Table) -> None:
        self.written += T.write_table(table, self.tab_dir)
        doc.table(table)

    # ------------------------------------------------------------------ sections
    def _experiment(self, doc: Document, exp: str, config: dict[str, Any], runs: pd.DataFrame,
                    history: Callable[[], pd.DataFrame], details: pd.DataFrame, variants: pd.DataFrame) -> None:
        raw = config.get("raw", {})
        analysis = self.analysis(config)
        opts = self.options(config)
        self.alpha = float(analysis["alpha"])
        self.boot = {"resamples": opts.bootstrap_resamples, "seed": opts.bootstrap_seed}
        self.path_figures = opts.path_figures if analysis["role"] == "comparison" or opts.path_figures != "comparison" \
            else "none"
        doc.heading(f"Experiment {exp}", 2)
        if raw.get("description"):
            doc.text(raw["description"])
        cfgs = {r.label: r.config.algorithm for r in variants.drop_duplicates("label").itertuples()}
        hashes = {r.label: r.config_hash for r in variants.drop_duplicates("label").itertuples()}
        summary = stats.summary_table(runs)
        self._tab(doc, T.Table(self._stem(exp, "overview"), f"{exp}: runs and total-cost statistics",
                               summary.drop(columns=["experiment"]), "Statistics of finite per-run totals."))
        failed = int((runs["status"] != "ok").sum())
        if failed:
            per = summary.groupby("label", sort=False)[["failed", "runs"]].sum()
            who = ", ".join(f"{lab} {int(r.failed)} of {int(r.failed + r.runs)}"
                            for lab, r in per[per["failed"] > 0].iterrows())
            self.headlines.append(f"{exp}: {failed} run(s) failed ({who}); they are left out of every statistic "
                                  "(their tracebacks are in the store).")
        inf = summary[summary["infinite"] > 0]
        if len(inf):
            parts = ", ".join(f"{r.label} on {r.problem}: {r.infinite} of {r.runs}" for r in inf.itertuples())
            self.headlines.append(f"{exp}: runs with an infinite total cost (unscorable, or infeasible under a feasibility-first rule): {parts}.")
        # labels that name the same configuration (e.g. a sweep's default value) share their
        # runs: the tests and figures count such runs once, under the first label
        aliases = {lab: orig for lab, orig in stats.first_alike(hashes.items()).items() if lab != orig}
        if aliases:
            doc.text("Same configuration, same runs, analysed once under the first label: "
                     + "; ".join(f"{lab} = {orig}" for lab, orig in aliases.items()) + ".")
        uniq = runs[~runs["label"].isin(list(aliases))]
        first = "comparison" in uniq.columns and uniq["comparison"].isin(stats.FEASIBILITY_FIRST_RULES).any()
        self._best_mean_headline(exp, stats.summary_table(uniq), feasibility_first=bool(first))
        # a reference that names another label's configuration is compared under that label
        declared = analysis["reference"]
        self.reference = aliases.get(declared, declared)
        if self.reference != declared:
            doc.text(f"The reference {declared} has the configuration of {self.reference}: it is compared as "
                     f"{self.reference}.")
        wtab = stats.wilcoxon_table(uniq, self.reference, self.alpha)
        plan = ablation_plan(cfgs, analysis.get("base")) if analysis["role"] == "ablation" else None
        self._friedman_tests = 0
        for prob in dict.fromkeys(runs.sort_values("position")["problem"]):
            case_history = cache(partial(_case_history, history, list(aliases), prob))
            case_details = details[~details["label"].isin(list(aliases)) & (details["problem"] == prob)]
            self._case(doc, exp, prob, uniq[uniq["problem"] == prob], case_history, case_details,
                       wtab[wtab["problem"] == prob])
            case = runs[runs["problem"] == prob]
            totals = stats.run_totals(case)
            if plan is not None:
                self._ablation(doc, exp, prob, totals, plan, case_history(), case_details, case,
                               wtab[wtab["problem"] == prob])
            if analysis["role"] == "sensitivity" and raw.get("sweeps"):
                self._sensitivity(doc, exp, prob, raw, totals, hashes, cfgs, _failed_runs(case))
        if self._friedman_tests > 1:
            k = self._friedman_tests
            self.headlines.append(f"{exp}: {k} Friedman tests, one per problem, each at alpha = {self.alpha}: over the "
                                  f"{k} problems, up to about {k * self.alpha:.2g} of them could show a difference by "
                                  "chance.")
        if len(wtab):
            self._wilcoxon_headline(exp, wtab)
            doc.heading(f"{exp}: Wilcoxon signed-rank tests over all problems", 3)
            self._tab(doc, T.wilcoxon_pvalue_table(wtab, self._stem(exp, "wilcoxon_p")))
            self._tab(doc, T.wilcoxon_pvalue_table(wtab, self._stem(exp, "wilcoxon_p_holm"), column="p_holm"))

    def _best_mean_headline(self, exp: str, summary: pd.DataFrame, feasibility_first: bool = False) -> None:
        """``feasibility_first``: the experiment's rule ranks feasibility first (an infeasible run's total is
        infinite)."""
        cases = summary.groupby("problem", sort=False)
        if summary["label"].nunique() < 2:
            if len(summary):
                self.headlines.append(f"{exp}: one algorithm ({summary['label'].iloc[0]}): nothing to compare; its "
                                      "results are in the tables below.")
            return
        wins: dict[str, list[str]] = {}
        tied: list[str] = []
        fewer: list[str] = []  # where the leader by mean has fewer feasible runs than another label
        unsolved = [str(prob) for prob, g in cases
                    if g["feasible"].sum() == 0 and (g["runs"].sum() + g["infinite"].sum()) > 0]
        for prob, g in cases:
            # a failed run counts as an infinite one: neither has a cost to average
            g = g.assign(_mean=g["mean"].fillna(np.inf), _bad=g["infinite"] + g["failed"])
            g = g.sort_values(["_bad", "_mean"], kind="stable")
            lead = g.iloc[0]
            first = _leaders(g, "_bad", "_mean")
            if first > 1:  # no single lowest mean to name: the labels that share it are
                tied.append(f"{prob}: {', '.join(map(str, g['label'].iloc[:first]))}")
                continue
            wins.setdefault(lead["label"], []).append(str(prob))
            # shares, not counts (an interrupted experiment has unequal run counts), and only where the
            # leader has an infeasible run that its penalised cost could have ranked
            share = g["feasible"] / (g["runs"] + g["failed"]).clip(lower=1)
            most = g.loc[share.sort_values(ascending=False, kind="stable").index[0]]
            if not feasibility_first and share[most.name] > share[lead.name] and lead["feasible"] < lead["runs"]:
                fewer.append(f"{prob}: {lead['label']} has {int(lead['feasible'])} feasible run(s) of "
                             f"{int(lead['runs'] + lead['failed'])}, {most['label']} {int(most['feasible'])} of "
                             f"{int(most['runs'] + most['failed'])}")
        n = len(cases)
        ranked = sorted(wins.items(), key=lambda kv: -len(kv[1]))
        text = "; ".join(f"{lab} in {len(p)} of {n} ({', '.join(p)})" for lab, p in ranked)
        if tied:
            text += ("; " if text else "") + f"tied in {len(tied)} of {n} ({'; '.join(tied)})"
        self.headlines.append(f"{exp}: fewest infinite or failed runs, then lowest mean total cost (a description "
                              f"of these runs, not a test): {text}.")
        if fewer:
            self.headlines.append(f"{exp}: the comparison rule ranks an infeasible run by its penalised cost, and "
                                  f"the leader by mean has fewer feasible runs than another algorithm in "
                                  f"{len(fewer)} of {n}: {'; '.join(fewer)}.")
        if unsolved:
            scored = {str(prob): int(g["runs"].sum()) > 0 for prob, g in cases}
            if feasibility_first:
                why = "every total there is infinite under the experiment's rule, so nothing is ranked by cost"
            elif not any(scored[p] for p in unsolved):
                why = "every total there is infinite (the problem could not score any run), so nothing is ranked by cost"
            else:
                why = "the costs compared there include penalties, and the lowest is infeasible"
            self.headlines.append(f"{exp}: no run of any algorithm found a feasible solution on {len(unsolved)} of {n} "
                                  f"problem{'s' if n != 1 else ''} ({', '.join(unsolved)}): {why}.")
        self._unequal_effort_headline(exp, cases)

    def _unequal_effort_headline(self, exp: str, cases) -> None:
        """Where the algorithms spent evaluations per run that differ by more than
        :data:`UNEQUAL_EFFORT` (an iteration budget, a population sweep, own budgets), the case with
        the widest spread: the costs above compare unequal searches."""
        widest = None
        for prob, g in cases:
            if "evaluations" not in g.columns:  # a summary without counts (built by hand): nothing to compare
                return
            ev = g.set_index("label")["evaluations"].dropna()
            ev = ev[ev > 0]
            if len(ev) < 2:
                continue
            ratio = float(ev.max() / ev.min())
            if ratio > UNEQUAL_EFFORT and (widest is None or ratio > widest[0]):
                widest = (ratio, prob, ev.idxmin(), float(ev.min()), ev.idxmax(), float(ev.max()))
        if widest is None:
            return
        ratio, prob, lo, e_lo, hi, e_hi = widest
        self.headlines.append(f"{exp}: the algorithms spent unequal evaluations per run (all agents' together; "
                              f"widest on {prob}: {lo} "
                              f"{e_lo:,.0f}, {hi} {e_hi:,.0f}, {ratio:.2f}x), so the costs above compare unequal "
                              "searches; one [budget] of evaluations compares them at equal cost.")

    def _wilcoxon_headline(self, exp: str, wtab: pd.DataFrame) -> None:
        for ref, g in wtab.groupby("reference", sort=False):
            n = g["problem"].nunique()
            parts = []
            for other, go in g.groupby("other", sort=False):
                untested = int((go["outcome"] == stats.NO_FINISHED_RUN).sum())
                tied = int((go["outcome"] == stats.ALL_TIED).sum())
                if untested == len(go):
                    parts.append(f"{other}: {stats.NO_FINISHED_RUN}")
                    continue
                b, w = int((go["outcome"] == "better").sum()), int((go["outcome"] == "worse").sum())
                mixed = int((go["outcome"] == "mixed").sum())
                # a significant finding whose effect is negligible (A12 within 0.06 of 0.5) says so
                small = {o: int(((go["outcome"] == o) & (go["magnitude"] == "negligible")).sum())
                         for o in ("better", "worse")}
                tiny = {o: f" ({k} of them with a negligible effect)" if k else "" for o, k in small.items()}
                parts.append(f"{other}: better in {b}{tiny['better']}, worse in {w}{tiny['worse']}"
                             + (f", mixed in {mixed}" if mixed else "")
                             + f" of {len(go)}" + (f" (not tested in {untested}: no finished run)" if untested else "")
                             + (f" (all pairs tied in {tied})" if tied else ""))
            # the smallest p Holm can give in each problem (m tests of at most n non-zero pairs, at most 1), over
            # the problems with a pair to rank; a test whose pairs are all tied is in Holm's family (p = 1)
            family = g[g["outcome"] != stats.NO_FINISHED_RUN]
            floors = {prob: min(1.0, len(gp) * 2.0 / 2.0 ** int(gp["n_pairs"].max()))
                      for prob, gp in family.groupby("problem", sort=False) if gp["n_pairs"].max() > 0}
            reachable = bool(floors) and min(floors.values()) < self.alpha
            caveat = ""
            if floors and not reachable:
                caveat = (f" With at most {int(family['n_pairs'].max())} non-zero pairs and Holm over the rivals of a "
                          f"problem, the smallest attainable p is {T.fmt(min(floors.values()))}, so no difference can "
                          f"reach alpha = {self.alpha}.")
            elif not floors and (g["outcome"] == stats.ALL_TIED).any():
                caveat = " Every pair of runs is tied (every difference 0): no test had anything to rank."
            chance = (f" Holm holds the chance of any false finding to alpha within each problem; over the "
                      f"{len(floors)} problems, up to about {len(floors) * self.alpha:.2g} of them could show one by "
                      "chance." if reachable and len(floors) > 1 else "")
            self.headlines.append(f"{exp}: {ref} against the others (Wilcoxon, Holm-corrected, {n} problem(s)): "
                                  + "; ".join(parts) + "." + T.reference_notes(g) + caveat + chance)

    def _case(self, doc: Document, exp: str, prob: str, runs: pd.DataFrame, history: Callable[[], pd.DataFrame],
              details: pd.DataFrame, wtab: pd.DataFrame) -> None:
        doc.heading(f"{exp}: {prob}", 3)
        desc = stats.describe_costs(runs)
        failed = _failed_runs(runs)
        self._tab(doc, T.agent_stats_table(desc, self._stem(exp, prob, "agent_stats"),
                                           f"{exp} / {prob}: statistics of the best cost per agent and algorithm",
                                           failed))
        if (runs["status"] == "ok").any():
            self._fig(doc, self._stem(exp, prob, "boxplot"),
                      f"{prob}: best cost per algorithm (boxes over finite runs, triangles = means)",
                      F.cost_boxplot, runs, f"{exp} / {prob}")
        # the best paths need no history: queued now (they take the longest to draw), shown below
        totals = stats.run_totals(runs)
        shown = Document("paths")
        pdata = None
        if self.path_figures == "all" or (self.path_figures == "comparison" and prob not in self._paths_shown):
            pdata = path_data(details, totals, self.host.problems)
        elif self.path_figures == "comparison":
            shown.text(f"Best-path figures of {prob}: shown once, in experiment {self._paths_shown[prob]} "
                       "([report_options.full] path_figures = \"all\" draws them for every experiment).")
        if pdata is not None:
            self._paths_shown.setdefault(prob, exp)
            self._paths(shown, exp, prob, pdata)
        history = history()
        if not history.empty:
            for axis in ("iteration", "evaluations"):
                bands = stats.convergence_bands(history, axis=axis)
                self._fig(doc, self._stem(exp, prob, "convergence", axis),
                          f"{prob}: median best-so-far total cost with 25-75 % band, against {axis}",
                          F.convergence_figure, bands, axis, f"{exp} / {prob}")
        if (runs["status"] == "ok").any():
            robust = stats.robust_summary(runs, self.reference, resamples=self.boot["resamples"],
                                          seed=self.boot["seed"])
            self._tab(doc, T.robust_table(robust, self._stem(exp, prob, "robust"),
                                          f"{exp} / {prob}: robust summaries of the total cost"))
        if len(wtab):
            self._tab(doc, T.wilcoxon_detail_table(wtab, self._stem(exp, prob, "wilcoxon")))
            flagged = wtab[wtab["disagree"]]
            if len(flagged):
                doc.text(f"Signed-rank and rank-sum tests disagree for {prob}: "
                         + "; ".join(f"{r.reference} vs {r.other} (signed-rank {r.outcome}, Holm p = "
                                     f"{T.fmt(r.p_holm)}; rank-sum {r.ranksum_outcome}, Holm p = "
                                     f"{T.fmt(r.p_ranksum_holm)})" for r in flagged.itertuples()) + ".")
        self._friedman(doc, exp, prob, totals, [lab for lab in failed if not (totals["label"] == lab).any()],
                       failed)
        doc.blocks += shown.blocks
        activity = strategy_activity(details)
        if not activity.empty:
            self._tab(doc, T.Table(self._stem(exp, prob, "strategies"), f"{exp} / {prob}: what the strategies did",
                                   activity, "Mean per run and agent of each counter a strategy recorded "
                                   "(evaluations: candidates it evaluated, charged to the budget; accepted: "
                                   "candidates that replaced an individual or the best)."))

    def _friedman(self, doc: Document, exp: str, prob: str, totals: pd.DataFrame, unfinished: list[str],
                  failed: dict[str, int]) -> None:
        """The Friedman test over the labels with a finished run (``unfinished`` are left out, and said;
        ``failed``: label -> its failed runs, whose blocks the test leaves out, and says so)."""
        n_labels = len(failed)
        left_out = f"; left out: {', '.join(unfinished)} (no finished run)" if unfinished else ""
        partly = [f"{lab} {n}" for lab, n in failed.items() if n and lab not in unfinished]
        if partly:
            left_out += (f"; the runs an algorithm failed are left out for every algorithm (failed: "
                         f"{', '.join(partly)})")
        finished = totals["label"].nunique()
        if finished < 3:
            if n_labels >= 3:
                doc.text(f"Friedman test not computed: {finished} label(s) with a finished run, 3 needed{left_out}.")
            return
        try:
            fr = stats.friedman_test(totals, self.alpha)
        except ValueError as e:
            doc.text(f"Friedman test not computed: {e}{left_out}.")
            return
        self._tab(doc, T.friedman_table(fr, self._stem(exp, prob, "friedman"), f"{exp} / {prob}: Friedman average ranks",
                                        unfinished))
        self._fig(doc, self._stem(exp, prob, "ranks"),
                  f"{prob}: average ranks; bars join algorithms closer than the Nemenyi critical difference",
                  F.rank_figure, fr)
        best = fr.ranks.idxmin()
        lowest = fr.ranks[fr.ranks == fr.ranks[best]].index.tolist()
        who = (f"lowest average rank {best} ({fr.ranks[best]:.2f})" if len(lowest) == 1 else
               f"lowest average rank shared by {', '.join(map(str, lowest))} ({fr.ranks[best]:.2f})")
        rough = (f" (p by {stats.FRIEDMAN_RESAMPLES:,} within-run permutations: the chi-square approximation is "
                 f"poor with fewer than {stats.FRIEDMAN_PERMUTATION_BELOW} runs)" if fr.method == "permutation" else "")
        self._friedman_tests += 1
        if fr.pvalue < self.alpha:
            self.headlines.append(f"{exp} / {prob}: the average ranks differ (Friedman p = {T.fmt(fr.pvalue)} "
                                  f"over {fr.blocks} runs{rough}{left_out}); {who}"
                                  + (_posthoc_text(fr, best) if len(lowest) == 1 else "") + ".")
        else:
            self.headlines.append(f"{exp} / {prob}: the average ranks do not differ significantly (Friedman "
                                  f"p = {T.fmt(fr.pvalue)} over {fr.blocks} runs{rough}{left_out}); {who}, not a finding.")

    def _paths(self, doc: Document, exp: str, prob: str, pdata) -> None:
        env, fleet = pdata.environment, pdata.fleet
        # the captions name what the scenario holds: an open sea without zones or wind says so
        # (an environment the path data does not carry is taken to hold all three)
        peaks, zones, wind = ((True, True, True) if env is None else
                              (len(env.terrain.heights) > 0, len(env.zones) > 0, len(env.wind.vortices) > 0))
        held = [w for w, has in (("terrain", peaks), ("restricted zones", zones), ("wind field", wind)) if has]
        self._fig(doc, self._stem(exp, prob, "environment"),
                  f"{prob}: {', '.join(held) if held else 'open sea (no terrain, zones or wind)'}, starts (^) and "
                  "goals (*)",
                  F.environment_figure, env, fleet)
        # a label without a feasible run is drawn with its best infeasible run, and says so in its panel
        bad = set(pdata.infeasible)
        said = (f"; {', '.join(pdata.infeasible)}: no feasible run; a panel marked (infeasible) shows that "
                "algorithm's best infeasible run (lowest total; where every total is infinite, least violation)" if bad else "")

        def marked(d):
            return {(f"{lab} (infeasible)" if lab in bad else lab): v for lab, v in d.items()}

        self._fig(doc, self._stem(exp, prob, "paths_3d"),
                  f"{prob}: best run's paths of each algorithm over the {'terrain' if peaks else 'sea'}"
                  + (", with the restricted spheres" if zones else "") + said,
                  F.paths_3d_figure, env, marked(pdata.paths), fleet)
        self._fig(doc, self._stem(exp, prob, "paths_top"),
                  f"{prob}: best run's paths, top view"
                  + (f" with {' and '.join(w for w, has in (('terrain contours', peaks), ('zones', zones)) if has)}"
                     if peaks or zones else "") + said,
                  F.top_view_figure, env, marked(pdata.paths), fleet)
        if pdata.distances:
            # the time axis places sample k at k / (M - 1) of the common arrival time, which a run
            # whose arrival windows do not intersect does not have (the path table says n/a)
            nominal = [lab for lab in pdata.distances
                       if not pdata.summaries.get(lab, {}).get("windows_intersect", True)]
            self._fig(doc, self._stem(exp, prob, "distance"),
                      f"{prob}: inter-UAV distance over time of each algorithm's best run, with its limits"
                      + (f"; {', '.join(nominal)}: no synchronized arrival (the arrival windows do not intersect), "
                         "so the time axis is nominal: sample k at k / (M - 1) of the compromise arrival time"
                         if nominal else "") + said,
                      F.distance_figure, marked(pdata.distances), pdata.limits)
        if pdata.summaries:
            uavs = max(len(s["names"]) for s in pdata.summaries.values())
            timed = "flight time" if uavs == 1 else "synchronized flight time"
            self._tab(doc, T.path_table(pdata.summaries, self._stem(exp, prob, "paths"),
                                        f"{exp} / {prob}: path length and {timed} of the best run"))

    def _ablation(self, doc: Document, exp: str, prob: str, totals: pd.DataFrame, plan, history: pd.DataFrame,
                  details: pd.DataFrame, case: pd.DataFrame, family: pd.DataFrame) -> None:
        base, sets, names = plan
        doc.heading(f"{exp}: {prob}: ablation", 4)
        table = T.ablation_table(totals, sets, names, base, self._stem(exp, prob, "ablation"),
                                 f"{exp} / {prob}: ablation (strategies included per variant)")
        self._tab(doc, table)
        if totals.empty:  # every run of every variant failed: nothing to draw
            doc.text("No variant has a finished run: no ablation figure.")
        else:
            self._fig(doc, self._stem(exp, prob, "ablation"),
                      f"{prob}: ablation, total cost per variant (boxplot; mean +/- std)",
                      F.ablation_figure, totals, list(sets))
        f = table.frame.set_index("Variant")
        adders = [v for v in sets if len(sets[v]) > len(sets[base])]  # the variants that add a strategy
        full = max(adders, key=lambda v: len(sets[v])) if adders else None
        if full is None:  # only the base and controls of it (own budgets): no strategy to attribute anything to
            said = f"no variant adds a strategy to the ablation base {base}: nothing to attribute to a strategy"
            doc.text(said[0].upper() + said[1:] + ".")
            self.headlines.append(f"{exp} / {prob} (ablation): {said}.")
        elif not (totals["label"] == base).any():  # every run of the base failed: nothing to measure against
            said = (f"the ablation base {base} has no finished run: no improvement over it and no comparison at "
                    "its evaluations")
            doc.text(said[0].upper() + said[1:] + ".")
            self.headlines.append(f"{exp} / {prob} (ablation): {said}.")
        else:
            self._ablation_against_base(doc, exp, prob, totals, base, full, f, history, case, family)
        eff = strategy_efficiency(details)
        if not eff.empty:
            self._tab(doc, T.Table(self._stem(exp, prob, "strategy_efficiency"),
                                   f"{exp} / {prob}: where the evaluations go and what they buy", eff,
                                   "Per run, summed over agents, from the strategies' counters: evaluations spent, "
                                   "rows accepted, iterations in which the strategy improved an agent's best; "
                                   "improvements per 1,000 evaluations = 1,000 x all improvements / all evaluations."))

    def _ablation_against_base(self, doc: Document, exp: str, prob: str, totals: pd.DataFrame, base: str, full: str,
                               f: pd.DataFrame, history: pd.DataFrame, case: pd.DataFrame,
                               family: pd.DataFrame) -> None:
        """The ablation headline (the full variant against the base, with their own signed-rank test, whatever
        the experiment's reference) and every variant at the base's evaluations."""
        imp = f.at[full, f"Improvement over {base} (%)"]
        finite = totals[np.isfinite(totals["total"].to_numpy(float))]
        med = finite.groupby("label")["total"].agg(stats.median_of)  # over finite totals, as in the tables
        shares = {lab: (int((finite["label"] == lab).sum()), int((totals["label"] == lab).sum())) for lab in (base, full)}
        # means and medians are of the finite runs: say over how many, where some are infinite
        over = ("; over the finite runs only: " + ", ".join(f"{k} of {n} for {lab}" for lab, (k, n) in shares.items())
                if any(k < n for k, n in shares.values()) else "")
        self.headlines.append(f"{exp} / {prob} (ablation): mean total cost {T.fmt(f.at[base, 'Mean'])} for {base}, "
                              f"{T.fmt(f.at[full, 'Mean'])} for {full} ("
                              + (_change(imp) if np.isfinite(imp) else "") + "medians "
                              f"{T.fmt(float(med.get(base, np.nan)))} and {T.fmt(float(med.get(full, np.nan)))}{over}); "
                              + self._base_against_full(case, base, full, family) + ".")
        if not history.empty:
            budget = stats.base_budget(history, base)
            at = stats.best_at_evaluations(history, budget)
            table = T.equal_evaluations_table(totals, at, base, budget, self._stem(exp, prob, "equal_evaluations"),
                                              f"{exp} / {prob}: every variant at {base}'s evaluations", self.alpha)
            self._tab(doc, table)

    def _base_against_full(self, case: pd.DataFrame, base: str, full: str, family: pd.DataFrame) -> str:
        """The signed-rank test of ``full`` against ``base`` alone (the Wilcoxon tables test the
        experiment's reference, which may be neither), under the rule of those tables; ``family`` is
        this problem's Wilcoxon table, where the same pair is read too when the reference is one of them."""
        w = stats.wilcoxon_table(case[case["label"].isin([base, full])], base, self.alpha)
        if w.empty or w.iloc[0]["outcome"] == stats.NO_FINISHED_RUN:
            return f"no test ({full} has no finished run)"
        r = w.iloc[0]
        said = {"better": f"{base} costs less", "worse": f"{full} costs less"}.get(r["outcome"], r["outcome"])
        text = (f"{full} against {base}: signed-rank p = {T.fmt(float(r['p']))} over {int(r['n_pairs'])} "
                f"non-tied pairs, {said} (one test at alpha = {self.alpha})")
        # the same pair in the Wilcoxon table's family (the reference against every other variant, Holm over
        # them), where it may read otherwise: both said, so the two verdicts are not taken for a contradiction
        ref = family["reference"].iloc[0] if len(family) else None  # the one the table used (a stand-in too)
        if ref in (base, full):
            other = full if ref == base else base
            row = family[family["other"] == other]
            tested = int((family["outcome"] != stats.NO_FINISHED_RUN).sum())
            if len(row) and tested > 1 and row.iloc[0]["outcome"] != stats.NO_FINISHED_RUN:
                # the table's outcome is the reference's side: said as who costs less, as above
                less = {"better": ref, "worse": other}.get(row.iloc[0]["outcome"])
                fam_said = f"{less} costs less" if less else row.iloc[0]["outcome"]
                text += (f"; in the Wilcoxon table's family of {tested} tests against {ref} (Holm), p = "
                         f"{T.fmt(float(row.iloc[0]['p_holm']))}: {fam_said}")
        return text

    def _sensitivity(self, doc: Document, exp: str, prob: str, raw: dict[str, Any], totals: pd.DataFrame,
                     hashes: dict[str, str], cfgs: dict[str, AlgorithmConfig], failed: dict[str, int]) -> None:
        # a sweep base that was not run (keep_base = false) is still the configuration a swept setting may equal
        unrun = {sw["base"] for sw in raw.get("sweeps", [])} - set(cfgs)
        bases = {lab: cfg for lab in unrun if (cfg := algorithm_of(raw, lab, host=self.host)) is not None}
        rows = sensitivity_rows(raw, totals, hashes, cfgs, bases, failed)
        if rows.empty:
            return
        doc.heading(f"{exp}: {prob}: parameter sensitivity", 4)
        self._tab(doc, T.sensitivity_table(rows, self._stem(exp, prob, "sensitivity"), f"{exp} / {prob}: parameter sensitivity"))
        self._fig(doc, self._stem(exp, prob, "sensitivity"),
                  f"{prob}: mean +/- std of the total cost per setting (filled marker: base setting"
                  + ("; no bar: fewer than two finite runs, so no std)" if rows["std"].isna().any() else ")"),
                  F.sensitivity_figure, rows)
        for p, g in rows.groupby("parameter", sort=False):
            # as the headline of the comparison: the fewest infinite or failed runs first, then the lowest mean
            g = g.assign(_m=g["mean"].fillna(np.inf), _bad=g["infinite"] + g["failed"])
            g = g.sort_values(["_bad", "_m"], kind="stable")
            b = g[g["base"]]
            base_txt = f"; base setting {b.iloc[0]['setting']}" if len(b) else ""
            lead = list(zip(g["_bad"].head(2), g["_m"].head(2)))
            first = _leaders(g, "_bad", "_m")
            tie = [str(x) for x in g["setting"].iloc[:first]]
            where = (f"tied between {', '.join(tie[:-1])} and {tie[-1]}" if first > 1 else f"at {tie[0]}")
            if not np.isfinite(lead[0][1]):
                self.headlines.append(f"{exp} / {prob} (sensitivity): {p}: no setting has a finite mean total cost "
                                      f"(every run infinite or failed){base_txt}.")
                continue
            rule = ("fewest infinite or failed runs, then lowest mean total cost" if (g["_bad"] > 0).any()
                    else "lowest mean total cost")
            # a mean that leaves runs out says so: it may rest on a run or two
            left = (f", where {int(lead[0][0])} run(s) are infinite or failed and the mean is of the others"
                    if lead[0][0] > 0 else "")
            self.headlines.append(f"{exp} / {prob} (sensitivity): {p}: {rule} {where}{left}{base_txt} "
                                  "(a description; the tests are in the Wilcoxon table).")
