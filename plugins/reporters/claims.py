"""The paper's claims, each judged by a stated decision rule (:mod:`mtjo_bench.framework.verdicts`).

Which experiment replicates which published table, under which protocol and setting,
comes from the experiment file (``[report_options.paper]``, :class:`PaperOptions` in
:mod:`.paper`); which algorithm the paper proposes, its rivals and its numbers come from
the published file (``published/*.toml``).  Nothing here knows an algorithm's or an
experiment's name.

Every claim is one comparison: a per-rival claim is never bundled with the others.
A comparison the paper itself found not significant is no claim of the paper: it is
listed with this replication's outcome and ``counted = False``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
import pandas as pd

from mtjo_bench.framework import stats
from mtjo_bench.framework.verdicts import DecisionRule, better_family, judge_interval, judge_mean

from . import tables as T

__all__ = ["Claim", "ExperimentPlan", "comparison_claims", "ablation_claims", "sensitivity_claims", "NOT_A_CLAIM"]

#: verdict of a comparison the paper does not claim anything about
NOT_A_CLAIM = "not a claim"


@dataclass(frozen=True)
class Claim:
    protocol: str
    setting: str
    case: str
    claim: str
    source: str
    verdict: str  # "reproduced" | "contradicted" | "inconclusive" | NOT_A_CLAIM
    evidence: str
    counted: bool = True
    #: the run keys of the two samples compared (when known): the same claim on the same runs
    #: in two experiments is one piece of evidence (``paper._once``); not shown
    runs: tuple = ()
    #: judged by a rule that does not keep its level (the standard-deviation claims): listed
    #: with its outcome, tallied apart from the other verdicts
    apart: bool = field(default=False, kw_only=True)


@dataclass(frozen=True)
class ExperimentPlan:
    """One stored experiment as the paper reporter reads it."""

    name: str
    table: str  # "comparison" | "ablation" | "sensitivity"
    protocol: str  # "paper" | "equal-evaluations"
    setting: str
    labels: Mapping[str, str]  # published name -> label in the experiment
    cases: Mapping[str, str]  # published case -> problem label
    rule: DecisionRule

    def label(self, name: str) -> str:
        return self.labels.get(name, name)

    def case(self, name: str) -> str:
        return self.cases.get(name, name)


def uav_count(runs: pd.DataFrame) -> int:
    """The number of agents (UAVs) of one problem's finished runs (0 without one)."""
    ok = runs[runs["status"] == "ok"]
    return int(ok["agent"].nunique()) if len(ok) else 0


def fleet_of(pub: Mapping[str, Any]) -> int | None:
    """The fleet size of a published table: its ``uavs``, or the number of per-UAV rows of a case's means."""
    if "uavs" in pub:
        return int(pub["uavs"])
    return len(pub["mean"]) if isinstance(pub.get("mean"), list) and pub["mean"] and isinstance(pub["mean"][0], list) else None


def comparable(runs: pd.DataFrame, pub: Mapping[str, Any]) -> bool:
    """Whether a problem's runs (of one problem) have the published table's fleet (a claim about two UAVs
    says nothing of six; per-UAV columns would not line up)."""
    want = fleet_of(pub)
    return want is None or uav_count(runs) in (0, want)


def _totals(totals: pd.DataFrame, label: str) -> pd.Series:
    return totals[totals["label"] == label].set_index("run")["total"]


def _pair(totals: pd.DataFrame, a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
    x, y, _ = stats.paired_samples(totals, a, b)
    return x, y


def _interval_claim(x: np.ndarray, y: np.ndarray, statistic: Callable, level: float,
                    rule: DecisionRule) -> tuple[str, float, tuple[float, float], int]:
    """Verdict from the paired bootstrap interval of statistic(y) - statistic(x) over finite pairs."""
    ok = np.isfinite(x) & np.isfinite(y)
    xs, ys = x[ok], y[ok]

    def diff(a, b, axis=-1):
        return statistic(b, axis=axis) - statistic(a, axis=axis)

    if xs.size < 3:
        return "inconclusive", np.nan, (np.nan, np.nan), int(xs.size)
    ci = stats.bootstrap_ci((xs, ys), diff, paired=True, level=level, resamples=rule.resamples, seed=rule.seed)
    return judge_interval(ci, int(xs.size), rule), float(diff(xs, ys)), ci, int(xs.size)


def _mean_claim(x: np.ndarray, y: np.ndarray, m: int, rule: DecisionRule) -> tuple[str, float, float, int]:
    """Verdict on "x's mean is lower than y's" from the paired permutation test over finite pairs,
    in a Bonferroni family of ``m``: (verdict, mean of y - x, p, pairs)."""
    ok = np.isfinite(x) & np.isfinite(y)
    xs, ys = x[ok], y[ok]
    if xs.size < 2:
        return "inconclusive", np.nan, np.nan, int(xs.size)
    p = stats.paired_mean_test(xs, ys, permutations=rule.permutations, seed=rule.seed)
    d = float(np.mean(ys - xs))
    return judge_mean(p, d, m, int(xs.size), rule), d, p, int(xs.size)


def _std(a, axis=-1):
    return np.std(a, axis=axis, ddof=1)


def _run_keys(keys: Mapping[str, frozenset] | None, a: str, b: str) -> tuple:
    """The run keys of labels ``a`` and ``b`` (:attr:`Claim.runs`), or () when not known."""
    return (tuple(sorted(keys[a])), tuple(sorted(keys[b]))) if keys and a in keys and b in keys else ()


def _family_claims(plan: ExperimentPlan, case: str, pairs: list[tuple[str, str]], totals: pd.DataFrame,
                   text: Callable[[str, str], str], source: str, claimed: Callable[[str, str], bool] | None = None,
                   note: Callable[[str, str], str] | None = None,
                   keys: Mapping[str, frozenset] | None = None) -> list[Claim]:
    """One "first costs less than second" claim per pair, Holm over the pairs."""
    pairs = [(a, b) for a, b in pairs if (totals["label"] == a).any() and (totals["label"] == b).any()]
    samples = [stats.paired_samples(totals, a, b) for a, b in pairs]
    fam = better_family([(x, y) for x, y, _ in samples], plan.rule)
    out = []
    for (a, b), r, (_, _, dropped) in zip(pairs, fam, samples):
        counted = claimed(a, b) if claimed is not None else True
        ev = (f"median ({T.ALL_RUNS}) {T.fmt(float(_totals(totals, a).median()))} vs "
              f"{T.fmt(float(_totals(totals, b).median()))}; "
              f"signed-rank p = {T.fmt(r['p'])}, Holm p = {T.fmt(r['p_holm'])} (m = {len(pairs)}), "
              f"A12 = {T.fmt(r['a12'])} [{T.fmt(r['a12_lo'])}, {T.fmt(r['a12_hi'])}], {r['n']} pairs")
        if dropped:  # a failed run leaves its partner out: not at random if failures hit the hard seeds
            ev += f" ({dropped} run(s) without a partner, e.g. a failed run, left out)"
        if note is not None:
            ev += "; " + note(a, b)
        runs = _run_keys(keys, a, b)
        out.append(Claim(plan.protocol, plan.setting, case, text(a, b), source,
                         r["verdict"] if counted else NOT_A_CLAIM, ev, counted, runs))
    return out


def comparison_claims(plan: ExperimentPlan, runs: pd.DataFrame, details: pd.DataFrame,
                      published: dict[str, Any]) -> list[Claim]:
    """Tables 5-13: per case and rival, the proposed algorithm's lower cost (Wilcoxon, Table 13),
    lower mean (Tables 5/7/9/11), lower standard deviation, and shorter flight times (Tables 6-12)."""
    algs = published["algorithms"]
    proposed = published["proposed"]
    me = plan.label(proposed)
    alpha = plan.rule.alpha
    claims: list[Claim] = []
    for case_name, pub in published["cases"].items():
        case = plan.case(case_name)
        every = runs[runs["problem"] == case]
        cr = every[every["status"] == "ok"]
        if not comparable(every, pub):
            continue
        if not (cr["label"] == me).any():
            if (every["label"] == me).any():  # it ran and every run failed: its claims stay, inconclusive
                claims += _unfinished_claims(plan, case, pub, published, every,
                                             not flight_times(details[details["problem"] == case]).empty)
            continue
        totals = stats.run_totals(cr)
        rivals = [a for a in algs if a != proposed and (totals["label"] == plan.label(a)).any()]
        if not rivals:
            continue
        published_p = dict(zip([a for a in algs if a != proposed], pub["wilcoxon"]))
        by_label = {plan.label(a): a for a in rivals}
        # Table 13, comparison by comparison
        claims += _family_claims(
            plan, case, [(me, plan.label(a)) for a in rivals], totals,
            lambda a, b: f"{proposed} costs less than {by_label[b]} (Wilcoxon)", "Table 13",
            claimed=lambda a, b: published_p[by_label[b]] < alpha,
            note=lambda a, b: f"paper p = {T.fmt(published_p[by_label[b]])}")
        # lower mean total cost than each rival (Tables 5/7/9/11), Bonferroni over the rivals
        for a in rivals:
            x, y = _pair(totals, me, plan.label(a))
            verdict, d, p, n = _mean_claim(x, y, len(rivals), plan.rule)
            claims.append(Claim(plan.protocol, plan.setting, case, f"{proposed}'s mean cost is lower than {a}'s",
                                pub["tables"], verdict,
                                f"paired mean difference {a} - {proposed} = {T.fmt(d)}, permutation p = {T.fmt(p)} "
                                f"(threshold {T.fmt(alpha / len(rivals))}, m = {len(rivals)}), {n} finite pairs"))
        # lower standard deviation than the rivals the paper names
        std_rivals = [a for a in published.get("std_rivals", []) if a in rivals]
        if std_rivals:
            level = 1.0 - alpha / len(std_rivals)
            for a in std_rivals:
                x, y = _pair(totals, me, plan.label(a))
                verdict, d, ci, n = _interval_claim(x, y, _std, level, plan.rule)
                claims.append(Claim(plan.protocol, plan.setting, case,
                                    f"{proposed}'s standard deviation is lower than {a}'s", pub["tables"], verdict,
                                    f"std {a} - std {proposed} = {T.fmt(d)}, {100 * level:.4g} % CI "
                                    f"[{T.fmt(ci[0])}, {T.fmt(ci[1])}], {n} finite pairs", apart=True))
        # synchronized flight time, over every run (the paper shows the best run only)
        times = flight_times(details[details["problem"] == case])
        if not times.empty:
            claims += _family_claims(
                plan, case, [(me, plan.label(a)) for a in rivals], times,
                lambda a, b: f"{proposed}'s synchronized flight time is shorter than {by_label[b]}'s",
                pub["tables"] + " (flight time)")
    return claims


def _unfinished_claims(plan: ExperimentPlan, case: str, pub: Mapping[str, Any], published: dict[str, Any],
                       runs: pd.DataFrame, timed: bool) -> list[Claim]:
    """The claims of :func:`comparison_claims` on one case where the proposed algorithm has no
    finished run: each listed "inconclusive", its evidence the failed-run count (the flight-time
    claims when the case's finished runs record a flight time: ``timed``)."""
    algs, proposed = published["algorithms"], published["proposed"]
    me = plan.label(proposed)
    failed = runs.loc[runs["label"] == me, "run"].nunique()
    rivals = [a for a in algs if a != proposed and (runs["label"] == plan.label(a)).any()]
    published_p = dict(zip([a for a in algs if a != proposed], pub["wilcoxon"]))
    ev = f"no finished run of {proposed} ({failed} run(s), all failed): not tested"
    claims = []
    for a in rivals:
        counted = published_p[a] < plan.rule.alpha
        claims.append(Claim(plan.protocol, plan.setting, case, f"{proposed} costs less than {a} (Wilcoxon)",
                            "Table 13", "inconclusive" if counted else NOT_A_CLAIM,
                            f"{ev}; paper p = {T.fmt(published_p[a])}", counted))
    claims += [Claim(plan.protocol, plan.setting, case, f"{proposed}'s mean cost is lower than {a}'s", pub["tables"],
                     "inconclusive", ev) for a in rivals]
    claims += [Claim(plan.protocol, plan.setting, case, f"{proposed}'s standard deviation is lower than {a}'s",
                     pub["tables"], "inconclusive", ev) for a in published.get("std_rivals", []) if a in rivals]
    claims += [Claim(plan.protocol, plan.setting, case, f"{proposed}'s synchronized flight time is shorter than "
                     f"{a}'s", pub["tables"] + " (flight time)", "inconclusive", ev) for a in rivals if timed]
    return claims


def flight_times(details: pd.DataFrame) -> pd.DataFrame:
    """Per successful run: label, run, position and ``total`` = the synchronized arrival time (h)."""
    rows = [{"label": r.label, "run": r.run, "position": r.position, "total": float(r.summary["arrival_time"])}
            for r in details[details["status"] == "ok"].itertuples(index=False)
            if isinstance(r.summary, dict) and "arrival_time" in r.summary]
    return pd.DataFrame(rows, columns=["label", "run", "position", "total"])


def ablation_claims(plan: ExperimentPlan, runs: pd.DataFrame, published: dict[str, Any]) -> list[Claim]:
    """Table 14, per case: each added strategy lowers the cost (one claim per step), the full
    variant beats the base, and the mutation step cuts the standard deviation."""
    pub = published["ablation"]
    variants = list(pub["variants"])
    claims: list[Claim] = []
    for case in dict.fromkeys(runs.sort_values("position")["problem"]):
        cr = runs[(runs["problem"] == case) & (runs["status"] == "ok")]
        totals = stats.run_totals(cr)
        present = [v for v in variants if (totals["label"] == plan.label(v)).any()]
        if len(present) < 2:
            continue
        steps = [(b, a) for a, b in zip(present, present[1:])]
        if (present[-1], present[0]) not in steps:
            steps.append((present[-1], present[0]))
        names = {plan.label(v): v for v in present}
        mean = dict(zip(variants, pub["mean"]))
        keys = ({lab: frozenset(g["key"]) for lab, g in cr.groupby("label")} if "key" in cr.columns else None)
        claims += _family_claims(
            plan, case, [(plan.label(a), plan.label(b)) for a, b in steps], totals,
            lambda a, b: f"{names[a]} costs less than {names[b]}", pub["table"],
            note=lambda a, b: f"paper means {T.fmt(mean[names[a]])} vs {T.fmt(mean[names[b]])}", keys=keys)
        std = dict(zip(variants, pub["std"]))
        for before, after in zip(present, present[1:]):
            if std[after] < 0.5 * std[before]:  # the steps the paper reports as a sharp cut in std
                x, y = _pair(totals, plan.label(after), plan.label(before))
                verdict, d, ci, n = _interval_claim(x, y, _std, 1.0 - plan.rule.alpha, plan.rule)
                claims.append(Claim(plan.protocol, plan.setting, case,
                                    f"{after}'s standard deviation is lower than {before}'s", pub["table"], verdict,
                                    f"std {before} - std {after} = {T.fmt(d)}, {100 * (1 - plan.rule.alpha):.4g} % CI "
                                    f"[{T.fmt(ci[0])}, {T.fmt(ci[1])}], {n} finite pairs "
                                    f"(paper {T.fmt(std[before])} -> {T.fmt(std[after])})", apart=True,
                                    runs=_run_keys(keys, plan.label(after), plan.label(before))))
    return claims


def sensitivity_claims(plan: ExperimentPlan, runs: pd.DataFrame, published: dict[str, Any],
                       aliases: Mapping[str, str]) -> list[Claim]:
    """Table 15: per parameter, the default setting costs less than each other setting
    (one claim per setting, Holm over all of them)."""
    pub = published["sensitivity"]
    base = plan.label(published["proposed"])
    claims: list[Claim] = []
    for case in dict.fromkeys(runs.sort_values("position")["problem"]):
        cr = runs[(runs["problem"] == case) & (runs["status"] == "ok")]
        totals = stats.run_totals(cr)
        pairs, info = [], {}
        for row in pub["rows"]:
            default = aliases.get(f"{base}[{row['parameter']}={row['default']}]", f"{base}[{row['parameter']}={row['default']}]")
            for setting, m in zip(row["settings"], row["mean"]):
                if setting == row["default"]:
                    continue
                lab = f"{base}[{row['parameter']}={setting}]"
                pairs.append((default, lab))
                info[lab] = (row, setting, m)
        pairs = [(a, b) for a, b in pairs if (totals["label"] == a).any() and (totals["label"] == b).any()]
        if not pairs:
            continue
        claims += _family_claims(
            plan, case, pairs, totals,
            lambda a, b: (f"{info[b][0]['parameter'].split('.')[-1]}: the default {info[b][0]['default']} "
                          f"costs less than {info[b][1]}"), pub["table"],
            note=lambda a, b: (f"paper means {T.fmt(info[b][0]['mean'][info[b][0]['settings'].index(info[b][0]['default'])])}"
                               f" vs {T.fmt(info[b][2])}"))
    return claims
