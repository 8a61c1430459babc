"""The ``paper`` reporter: the full report plus a section that sets the replication's
numbers beside a published paper's tables and judges the paper's claims one by one.

What each stored experiment replicates comes from its experiment file, never from its
name: ``[report_options.paper]`` (:class:`PaperOptions`) names the published file,
the table (``comparison``, ``ablation`` or ``sensitivity``; default: the experiment's
``[analysis] role``), the protocol (``paper``: the paper's iteration-matched one, or
``equal-evaluations``), a setting label, and where labels or problem labels differ
from the paper's names, the mapping.  The published file (``published/*.toml``) holds
the paper's numbers, the algorithm it proposes and the rivals its claims name.

The decision rules are printed before any verdict; verdicts are counted per protocol,
the paper's first, never mixed.  A hand-written ``discussion.md`` in the results
folder, if present, is included at the end of the section.
"""

from __future__ import annotations

import dataclasses
import sys

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from mtjo_bench.framework import stats
from mtjo_bench.framework.registry import Registry
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.framework.verdicts import VERDICTS, DecisionRule, better_family

from . import tables as T
from .claims import (NOT_A_CLAIM, Claim, ExperimentPlan, ablation_claims, comparable, comparison_claims, fleet_of,
                     sensitivity_claims, uav_count)
from .document import Document
from .full import FullReport, _slug
from .options import PaperOptions, load_published, paper_option_faults
from .paths import path_data

__all__ = ["PaperReport", "PaperOptions", "load_published", "experiment_plans", "PROTOCOL_TITLES"]

#: the protocols in the order the report counts them: the paper's first
PROTOCOL_TITLES = {"paper": "the paper's protocol (equal iterations)", "equal-evaluations": "equal evaluations"}


def experiment_plans(reporter: "PaperReport", store: ResultStore) -> list[ExperimentPlan]:
    """The stored experiments that name the paper reporter, as the reporter reads them."""
    plans = []
    for exp in store.experiments():
        cfg = store.experiment_config(exp)
        # experiments registered before [analysis] existed say nothing of what they replicate
        if reporter.name not in cfg.get("reporters", []) or "analysis" not in cfg:
            continue
        opts = reporter.options(cfg)
        analysis = reporter.analysis(cfg)
        rule = DecisionRule(alpha=float(analysis["alpha"]), margin=opts.equivalence_margin,
                            resamples=opts.bootstrap_resamples, seed=opts.bootstrap_seed)
        plans.append(ExperimentPlan(exp, opts.table or analysis["role"], opts.protocol, opts.setting,
                                    dict(opts.labels), dict(opts.cases), rule))
    return plans


def _aliases(store: ResultStore, exp: str) -> dict[str, str]:
    """Label -> the first label with the same configuration (labels of one configuration share runs)."""
    v = store.variants_frame()
    v = v[v["experiment"] == exp].drop_duplicates("label").sort_values("position", kind="stable")
    return stats.first_alike(zip(v["label"], v["config_hash"]))


def _once(claims: list[Claim]) -> list[Claim]:
    """The claims with each piece of evidence counted once.

    Two experiments can hold the same runs (an ablation run at two settings of one
    strategy parameter shares its variants without that strategy): the same claim on the
    same case and protocol, on the same runs (their run keys), is then listed under both
    settings but counted only under the first; the repeat says so.  A claim whose runs
    are not recorded is always counted.
    """
    seen: dict[tuple, str] = {}
    out = []
    for c in claims:
        if not c.runs:  # the runs compared are not known: never taken for another claim's
            out.append(c)
            continue
        key = (c.protocol, c.case, c.claim, c.runs)
        if c.counted and key in seen:
            first = seen[key] or "the default setting"
            c = dataclasses.replace(c, counted=False, evidence=f"{c.evidence} (the same runs and numbers as under "
                                                              f"{first}: counted there)")
        elif c.counted:
            seen[key] = c.setting
        out.append(c)
    return out


class PaperReport(FullReport):
    """The full report plus the comparison with a published paper, claim by claim."""

    name = "paper"
    Options = PaperOptions

    @classmethod
    def option_faults(cls, options: dict[str, Any], labels: list[str], problems: list[str]) -> str | None:
        return paper_option_faults(options, labels, problems)

    def decision_rules(self, doc: Document, store: ResultStore) -> None:
        super().decision_rules(doc, store)
        plans = experiment_plans(self, store)
        if not plans:
            return
        doc.heading("Claims against the published results", 3)
        for rule in dict.fromkeys(p.rule for p in plans):
            doc.bullets(rule.describe())
        doc.text("Every claim is one comparison; a claim about several rivals is judged rival by rival. Verdicts are "
                 "counted per protocol, the paper's protocol first; counts are never pooled across protocols. The "
                 "verdicts are in \"Comparison with the published results\", after the headline findings.")

    def preamble(self, doc: Document, store: ResultStore) -> None:
        runs = store.runs_frame()
        plans = experiment_plans(self, store)
        if runs.empty:
            return
        if not plans:  # asked for by name (--reporter paper) on a folder whose experiments do not name it
            why = ("no stored experiment names the paper reporter (reporters = [..., \"paper\"] with an [analysis] "
                   "role and [report_options.paper])")
            doc.heading("Comparison with the published results", 2)
            doc.text(f"Not built: {why}. The sections below are the full report's.")
            sys.stderr.write(f"warning: reporter paper: {why}; the report holds the full report's sections only\n")
            return
        details = store.run_details()
        history = store.history_frame()
        doc.heading("Comparison with the published results", 2)
        doc.text("The paper's numbers are copied from its tables (plugins/reporters/published/). Absolute costs depend "
                 "on the paper's unpublished terrain and code (this project's terrain is its own, see "
                 "docs/offshore.md), so the comparison is about the shape of the findings: which algorithm wins, by "
                 "how much, how stable it is. No scenario or parameter was tuned to make a number agree. The "
                 "rules of the verdicts below are in \"Claims against the published results\", at the top.")
        claims = []
        unmatched = []
        # per plan, its published file and its runs, without the problems its table cannot be set beside
        read = []
        for plan in plans:
            published = load_published(self.options(store.experiment_config(plan.name)).published)
            er, said = _fitting(plan, runs[runs["experiment"] == plan.name], published)
            read.append((plan, published, er))
            unmatched += said
        for plan, published, er in read:
            if plan.table == "comparison":
                claims += comparison_claims(plan, er, details[details["experiment"] == plan.name], published)
            elif plan.table == "ablation":
                claims += ablation_claims(plan, er, published)
            else:
                claims += sensitivity_claims(plan, er, published, _aliases(store, plan.name))
        if unmatched:
            doc.bullets(unmatched)
        frame = pd.DataFrame([c.__dict__ for c in _once(claims)]).drop(columns=["runs"], errors="ignore")
        if len(frame):
            self._verdict_sections(doc, frame)
        for plan, published, er in read:
            ed = details[details["experiment"] == plan.name]
            eh = history[history["experiment"] == plan.name]
            if plan.table == "comparison":
                for table in side_by_side(plan, er, ed, published, self.host.problems):
                    self._tab(doc, table)
            elif plan.table == "ablation":
                self._tab(doc, ablation_beside_paper(plan, er, published))
                self._gain_section(doc, plan, store, er, eh, published)
            else:
                self._tab(doc, sensitivity_beside_paper(plan, er, published, _aliases(store, plan.name)))
        notes = self.out_dir / "discussion.md"  # beside the results, not in an archive's rebuild
        if notes.exists():
            doc.heading("Discussion", 3)
            for para in notes.read_text(encoding="utf-8").strip().split("\n\n"):
                doc.text(para.strip())

    # ------------------------------------------------------------------ verdicts
    def _verdict_sections(self, doc: Document, frame: pd.DataFrame) -> None:
        lines = []
        for proto, title in PROTOCOL_TITLES.items():
            f = frame[(frame["protocol"] == proto) & frame["counted"] & ~frame["apart"]]
            spread = frame[(frame["protocol"] == proto) & frame["counted"] & frame["apart"]]
            if f.empty and spread.empty:
                continue
            counts = ", ".join(f"{int((f['verdict'] == v).sum())} {v}" for v in VERDICTS)
            by_setting = ""
            if f["setting"].nunique() > 1 or (f["setting"] != "").any():
                by_setting = " (" + "; ".join(
                    f"{s or 'default setting'}: " + ", ".join(f"{int((g['verdict'] == v).sum())} {v}" for v in VERDICTS)
                    for s, g in f.groupby("setting", sort=False)) + ")"
            line = f"Under {title}: {counts} of {len(f)} claims{by_setting}."
            if len(spread):
                line += (f" Standard-deviation claims, tallied apart (their rule does not keep its level): "
                         + ", ".join(f"{int((spread['verdict'] == v).sum())} {v}" for v in VERDICTS)
                         + f" of {len(spread)}.")
            lines.append(line)
        doc.heading("Verdicts per protocol", 3)
        doc.bullets(lines)
        for k, line in enumerate(lines):
            self.headlines.insert(k, "Replication, " + line[0].lower() + line[1:])
        for proto, title in PROTOCOL_TITLES.items():
            f = frame[frame["protocol"] == proto]
            if f.empty:
                continue
            key = "paper_claims" if proto == "paper" else f"paper_claims_{_slug(proto)}"
            shown = f.drop(columns=["protocol", "apart"]).reset_index(drop=True)
            shown["counted"] = [("apart" if a else "yes") if c else "no" for c, a in zip(f["counted"], f["apart"])]
            self._tab(doc, T.Table(key, f"The paper's claims under {title}, one comparison each", shown,
                                   f"verdict by the decision rules above; '{NOT_A_CLAIM}': the paper found no "
                                   "significant difference there, which asserts nothing; it is not counted; "
                                   "counted 'apart': a standard-deviation claim, tallied on its own."))

    # ------------------------------------------------------------------ where the gain comes from
    def _gain_section(self, doc: Document, plan: ExperimentPlan, store: ResultStore, runs: pd.DataFrame,
                      history: pd.DataFrame, published: dict[str, Any]) -> None:
        """The proposed variant against the base at the same evaluations, in sentences with their numbers."""
        cfg = store.experiment_config(plan.name)
        variants = {v["label"]: v for v in cfg.get("variants", [])}
        analysis = self.analysis(cfg)
        variants_pub = published["ablation"]["variants"]
        base, top = plan.label(variants_pub[0]), plan.label(variants_pub[-1])
        if base not in variants or top not in variants:
            return
        # the base optimizer given another budget: same strategies as the base, its own budget
        rivals = [lab for lab, v in variants.items() if lab != base and v.get("budget")
                  and [s[0] for s in v["strategies"]] == [s[0] for s in variants[base]["strategies"]]]
        doc.heading(f"{plan.name}: where the gain comes from; {_context(plan)}", 3)
        rows = []
        for case in dict.fromkeys(runs.sort_values("position")["problem"]):
            totals = stats.run_totals(runs[(runs["problem"] == case) & (runs["status"] == "ok")])
            h = history[history["problem"] == case]
            if not (totals["label"] == top).any() or not (totals["label"] == base).any():
                continue
            against = [base] + [r for r in rivals if (totals["label"] == r).any()]
            fam = better_family([stats.paired_samples(totals, top, b)[:2] for b in against], plan.rule)
            ev = totals.groupby("label")["evaluations"].mean()
            tt = totals[totals["label"] == top]["total"]
            sentences = [f"{top} spends {ev[top]:,.0f} evaluations per run (median of {T.ALL_RUNS} "
                         f"{T.fmt(tt.median())}, mean of finite runs {T.fmt(_fmean(tt))})"]
            for b, r in zip(against, fam):
                tb = totals[totals["label"] == b]["total"]
                rows.append({"case": case, "variant": top, "against": b, "evaluations per run (variant)": ev[top],
                             "evaluations per run (against)": ev[b], f"median, {T.ALL_RUNS} (variant)": tt.median(),
                             f"median, {T.ALL_RUNS} (against)": tb.median(), "finite mean (variant)": _fmean(tt),
                             "finite mean (against)": _fmean(tb),
                             "p": r["p"], "p_holm": r["p_holm"], "A12": r["a12"],
                             "A12 CI": f"[{T.fmt(r['a12_lo'])}, {T.fmt(r['a12_hi'])}]", "verdict": r["verdict"]})
                sentences.append(f"against {b} ({ev[b]:,.0f} evaluations per run, median {T.fmt(tb.median())}, "
                                 f"finite mean {T.fmt(_fmean(tb))}) Holm p = {T.fmt(r['p_holm'])}, A12 = {T.fmt(r['a12'])}: "
                                 f"'{top} costs less than {b}' is {r['verdict']}")
            if not h.empty and (h["label"] == base).any():
                budget = stats.base_budget(h, base)
                at = stats.best_at_evaluations(h, budget)
                # both sides from the histories, scored alike (a final total re-scores the best set
                # against the final team, which a best-so-far during the search was not)
                x = at[at["label"] == top].set_index("run")["total"]
                y = at[at["label"] == base].set_index("run")["total"]
                both = x.index.intersection(y.index)
                if len(both):
                    xs, ys = x.loc[both], y.loc[both]  # the medians are of the pairs the test uses
                    (r,) = better_family([(xs.to_numpy(float), ys.to_numpy(float))], plan.rule)
                    sentences.append(f"after {budget} evaluations per agent ({base}'s whole budget) {top} has median "
                                     f"{T.fmt(xs.median())} against {T.fmt(ys.median())} for {base} at the same count: p = "
                                     f"{T.fmt(r['p'])}, A12 = {T.fmt(r['a12'])}; '{top} costs less at equal "
                                     f"evaluations' is {r['verdict']}")
            doc.text(f"{case}: " + "; ".join(sentences) + f" (alpha = {analysis['alpha']}).")
        if rows:
            self._tab(doc, T.Table(_slug(plan.name, "gain_at_equal_evaluations"),
                                   f"{plan.name}: {top} against {base} and against {base} given other budgets",
                                   pd.DataFrame(rows), "Per-run totals paired by run; Holm over the rows of one case; "
                                   "verdict on 'the variant costs less' by the decision rules above."))


def _fitting(plan: ExperimentPlan, runs: pd.DataFrame, published: dict[str, Any]) -> tuple[pd.DataFrame, list[str]]:
    """``plan``'s runs without the problems its ablation or sensitivity table cannot be set beside (a
    fleet that is not the table's), and a sentence for each problem left out; for a comparison the
    runs as they are (each case is matched to its own problem where it is read) and a sentence for a
    case whose problem has another fleet, or for no problem that is a published case or mapped to one."""
    problems = list(dict.fromkeys(runs.sort_values("position")["problem"]))
    said = []
    if plan.table == "comparison":
        matched = [(name, plan.case(name)) for name in published["cases"] if plan.case(name) in problems]
        for name, case in matched:
            pub = published["cases"][name]
            if not comparable(runs[runs["problem"] == case], pub):
                said.append(f"{plan.name}: {case} is a problem of {uav_count(runs[runs['problem'] == case])} agent(s), "
                            f"the paper's case {name} ({pub['tables']}) one of {fleet_of(pub)} UAVs: not set beside "
                            "it, no claim judged")
        if not matched:
            said.append(f"{plan.name}: no problem is one of the paper's cases ({', '.join(published['cases'])}) or "
                        "mapped to one ([report_options.paper] cases): no claim judged")
        return runs, said
    pub = published[plan.table]
    unfit = [case for case in problems if not comparable(runs[runs["problem"] == case], pub)]
    for case in unfit:
        said.append(f"{plan.name}: {case} is a problem of {uav_count(runs[runs['problem'] == case])} agent(s), "
                    f"the paper's {pub['table']} one of {fleet_of(pub)} UAVs: not set beside it, no claim judged")
    return runs[~runs["problem"].isin(unfit)], said


def _context(plan: ExperimentPlan) -> str:
    """"the paper's protocol (equal iterations)" or "equal evaluations", and the setting if any."""
    return PROTOCOL_TITLES[plan.protocol] + (f", {plan.setting}" if plan.setting else "")


def _fmean(s: pd.Series) -> float:
    return stats.finite_mean_std(s)[0]


def side_by_side(plan: ExperimentPlan, runs: pd.DataFrame, details: pd.DataFrame, published: dict[str, Any],
                 problems: Registry) -> list[T.Table]:
    """Per case: paper mean/std and ours per UAV and algorithm; best-run length and flight time."""
    out = []
    algs = published["algorithms"]
    for case_name, pub in published["cases"].items():
        case = plan.case(case_name)
        cr = runs[(runs["problem"] == case) & (runs["status"] == "ok")]
        if cr.empty or not comparable(cr, pub):
            continue
        rows = []
        names = sorted(cr["agent_name"].unique())
        totals = stats.run_totals(cr)
        pdata = path_data(details[details["problem"] == case], totals, problems)
        for a in algs:
            lab = plan.label(a)
            ca = cr[cr["label"] == lab]
            if ca.empty:
                continue
            row: dict[str, Any] = {"algorithm": a}
            for k, uav in enumerate(names):
                f = ca.loc[ca["agent_name"] == uav, "fitness"].to_numpy(float)
                fin = f[np.isfinite(f)]
                mean, std = stats.finite_mean_std(f)
                row[f"{uav} mean (paper)"] = pub["mean"][k][algs.index(a)]
                row[f"{uav} mean (ours)"] = mean
                row[f"{uav} median (ours)"] = float(np.median(fin)) if fin.size else np.nan
                row[f"{uav} std (paper)"] = pub["std"][k][algs.index(a)]
                row[f"{uav} std (ours)"] = std
            if pdata is not None and lab in pdata.summaries:
                s = pdata.summaries[lab]
                for k, uav in enumerate(names):
                    row[f"{uav} length (paper)"] = pub["length"][k][algs.index(a)]
                    row[f"{uav} length (ours)"] = s["lengths"][k]
                row["time h (paper)"] = pub["time"][algs.index(a)]
                row["time h (ours)"] = s["arrival_time"]
            row["feasible runs (ours)"] = int(totals.loc[totals["label"] == lab, "feasible"].sum())
            row["runs (ours)"] = int((totals["label"] == lab).sum())
            rows.append(row)
        out.append(T.Table(_slug(plan.name, case, "vs_paper"),
                           f"{case}: the paper's {pub['tables']} beside this replication; {_context(plan)}",
                           pd.DataFrame(rows),
                           "Mean, median and std of the best cost per UAV over the runs (ours: finite runs only); path "
                           "length per UAV and synchronized flight time of each algorithm's best run."))
    return out


def _robust_columns(x: np.ndarray, plan: ExperimentPlan) -> dict[str, Any]:
    fin = x[np.isfinite(x)]
    # below MIN_INTERVAL_N finite runs a bootstrap interval covers far less than 95 %: n/a, as everywhere else
    lo, hi = (stats.bootstrap_ci((fin,), np.mean, resamples=plan.rule.resamples, seed=plan.rule.seed)
              if fin.size >= stats.MIN_INTERVAL_N else (np.nan, np.nan))
    q25, q50, q75 = np.quantile(fin, [0.25, 0.5, 0.75]) if fin.size else (np.nan,) * 3
    mean, std = stats.finite_mean_std(fin)
    return {"mean (ours)": mean, "mean 95% CI": T.fmt_interval(lo, hi),
            "std (ours)": std, "median (ours)": q50, "IQR (ours)": q75 - q25,
            "runs": int(x.size), "infinite runs": int(np.isinf(x).sum())}


def ablation_beside_paper(plan: ExperimentPlan, runs: pd.DataFrame, published: dict[str, Any]) -> T.Table:
    """Table 14 beside this replication, per case, with robust columns and feasible-run rates."""
    pub = published["ablation"]
    rows = []
    for case in dict.fromkeys(runs.sort_values("position")["problem"]):
        tot = stats.run_totals(runs[(runs["problem"] == case) & (runs["status"] == "ok")])
        for v, m, s in zip(pub["variants"], pub["mean"], pub["std"]):
            t = tot[tot["label"] == plan.label(v)]
            if t.empty:
                continue
            rows.append({"case": case, "variant": v, "mean (paper)": m, "std (paper)": s,
                         **_robust_columns(t["total"].to_numpy(float), plan),
                         "feasible rate": float(t["feasible"].mean()), "evaluations per run": t["evaluations"].mean()})
    title = f"Ablation: the paper's {pub['table']} beside this replication; {_context(plan)}"
    return T.Table(_slug(plan.name, "vs_paper"), title, pd.DataFrame(rows),
                   "Per-run total cost (sum over UAVs); ours: finite runs, bootstrap CI of the mean (seeded; n/a below "
                   f"{stats.MIN_INTERVAL_N} finite runs).")


def sensitivity_beside_paper(plan: ExperimentPlan, runs: pd.DataFrame, published: dict[str, Any],
                             aliases: dict[str, str]) -> T.Table:
    """Table 15 beside this replication, with robust columns."""
    pub = published["sensitivity"]
    base = plan.label(published["proposed"])
    rows = []
    for case in dict.fromkeys(runs.sort_values("position")["problem"]):
        tot = stats.run_totals(runs[(runs["problem"] == case) & (runs["status"] == "ok")])
        for row in pub["rows"]:
            for setting, m, s in zip(row["settings"], row["mean"], row["std"]):
                lab = f"{base}[{row['parameter']}={setting}]"
                t = tot[tot["label"] == aliases.get(lab, lab)]
                if t.empty:
                    continue
                rows.append({"case": case, "parameter": row["parameter"], "setting": setting, "mean (paper)": m,
                             "std (paper)": s, **_robust_columns(t["total"].to_numpy(float), plan)})
    return T.Table(_slug(plan.name, "vs_paper"),
                   f"Sensitivity: the paper's {pub['table']} beside this replication; {_context(plan)}",
                   pd.DataFrame(rows), "Per-run total cost; ours: finite runs, bootstrap CI of the mean (seeded; n/a below "
                   f"{stats.MIN_INTERVAL_N} finite runs).")
