"""The ``paper`` reporter: the full report plus a section that sets the replication's
numbers beside the published Tables 5-15 and checks the paper's claims one by one.

The published numbers live in ``published/jmse_2026_14_1187.toml`` (copied from the
paper's tables). Experiments are recognised by name: ``paper-comparison`` (the paper's
iteration-matched protocol), ``paper-comparison-fe`` (equal evaluation budgets),
``paper_ablation`` and ``paper_sensitivity``; cases by their problem labels
(``2UAV-S1`` ...). A hand-written ``discussion.md`` in the results folder, if present,
is included after the claim checks.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mtjo_bench.framework import stats
from mtjo_bench.framework.store import ResultStore

from . import tables as T
from .document import Document
from .full import FullReport, _slug
from .paths import path_data

__all__ = ["PaperReport", "load_published", "claim_checks"]

PUBLISHED = Path(__file__).with_name("published") / "jmse_2026_14_1187.toml"
PROTOCOLS = {"paper-comparison": "iteration-matched (the paper's)", "paper-comparison-fe": "evaluation-matched"}
ABLATION, SENSITIVITY = "paper_ablation", "paper_sensitivity"


def load_published() -> dict[str, Any]:
    return tomllib.loads(PUBLISHED.read_text(encoding="utf-8"))


@dataclass(frozen=True)
class Claim:
    claim: str
    source: str
    case: str
    protocol: str
    verdict: str  # "reproduced" | "not reproduced" | "no data"
    evidence: str


def _verdict(ok: bool | None) -> str:
    return "no data" if ok is None else ("reproduced" if ok else "not reproduced")


def claim_checks(runs: pd.DataFrame, details: pd.DataFrame, published: dict[str, Any], alpha: float = 0.05) -> list[Claim]:
    claims: list[Claim] = []
    algs = published["algorithms"]
    for exp, proto in PROTOCOLS.items():
        er, ed = runs[runs["experiment"] == exp], details[details["experiment"] == exp]
        if er.empty:
            continue
        wt = stats.wilcoxon_table(er, "MTJO", alpha)
        for case, pub in published["cases"].items():
            cr = er[(er["problem"] == case) & (er["status"] == "ok")]
            if cr.empty:
                continue
            src = pub["tables"]
            g = cr.groupby(["label", "agent_name"])["fitness"]
            means = g.apply(lambda s: s[np.isfinite(s)].mean() if np.isfinite(s).any() else np.inf).unstack()
            stds = g.apply(lambda s: s[np.isfinite(s)].std(ddof=1) if np.isfinite(s).sum() > 1 else np.nan).unstack()
            infs = g.apply(lambda s: int((~np.isfinite(s)).sum())).unstack()
            present = [a for a in algs if a in means.index]
            if "MTJO" not in present or len(present) < 2:
                continue
            # 1. lowest mean cost for every UAV (infinite runs count as worse than any finite mean)
            lows = []
            for uav in means.columns:
                key = pd.DataFrame({"inf": infs[uav], "mean": means[uav]}).loc[present].sort_values(["inf", "mean"])
                lows.append((uav, key.index[0]))
            ok = all(b == "MTJO" for _, b in lows)
            claims.append(Claim("MTJO has the lowest mean cost for every UAV", src, case, proto, _verdict(ok),
                                "; ".join(f"{u}: lowest {b}" for u, b in lows)))
            # 2. lower std than HHO, WOA, ISSA and TJO for every UAV
            rivals = [a for a in ("HHO", "WOA", "ISSA", "TJO") if a in present]
            worse = [f"{u} vs {a}" for u in stds.columns for a in rivals
                     if not (stds.at["MTJO", u] < stds.at[a, u])]
            claims.append(Claim("MTJO's standard deviation is lower than HHO's, WOA's, ISSA's and TJO's", src, case, proto,
                                _verdict(not worse), "not lower: " + ", ".join(worse) if worse else "lower in every comparison"))
            # 3. shortest synchronized flight time of the best run
            totals = stats.run_totals(cr)
            pdata = path_data(ed[ed["problem"] == case], totals)
            if pdata is not None and pdata.summaries:
                t = {lab: s["arrival_time"] for lab, s in pdata.summaries.items() if lab in present}
                best = min(t, key=t.get)
                claims.append(Claim("MTJO's best run has the shortest synchronized flight time", src, case, proto,
                                    _verdict(best == "MTJO"),
                                    ", ".join(f"{lab} {T.fmt(v)} h" for lab, v in sorted(t.items(), key=lambda kv: kv[1]))))
            # 4. Wilcoxon (raw p, as the paper reports) against each algorithm, and the direction
            w = wt[wt["problem"] == case].set_index("other")
            expected = {a: p < alpha for a, p in zip(algs[:-1], pub["wilcoxon"])}
            agree, notes = True, []
            for a, sig in expected.items():
                if a not in w.index:
                    continue
                ours_sig = bool(w.at[a, "p"] < alpha) and w.at[a, "a12"] > 0.5
                agree &= ours_sig == sig
                notes.append(f"{a}: p = {T.fmt(w.at[a, 'p'])} (paper {T.fmt(pub['wilcoxon'][algs.index(a)])}), "
                             f"A12 = {T.fmt(w.at[a, 'a12'])}")
            claims.append(Claim("Wilcoxon: MTJO significantly better exactly where the paper finds p < 0.05",
                                "Table 13", case, proto, _verdict(agree if notes else None), "; ".join(notes)))
    ab = runs[(runs["experiment"] == ABLATION) & (runs["status"] == "ok")]
    if not ab.empty:
        tot = stats.run_totals(ab)
        order = published["ablation"]["variants"]
        m = {v: tot.loc[tot["label"] == v, "total"] for v in order if (tot["label"] == v).any()}
        fm = {v: float(s[np.isfinite(s)].mean()) for v, s in m.items()}
        fs = {v: float(s[np.isfinite(s)].std(ddof=1)) for v, s in m.items()}
        seq = [fm[v] for v in order if v in fm]
        claims.append(Claim("Each added strategy lowers the mean total cost (TJO > TJO+G > TJO+G+M > MTJO)", "Table 14",
                            "2UAV-S2", "iteration-matched", _verdict(len(seq) == 4 and all(a > b for a, b in zip(seq, seq[1:]))),
                            ", ".join(f"{v} {T.fmt(fm[v])}" for v in order if v in fm)))
        if "TJO+G" in fs and "TJO+G+M" in fs:
            claims.append(Claim("Adding the mutation strategy cuts the standard deviation sharply (TJO+G -> TJO+G+M)",
                                "Table 14", "2UAV-S2", "iteration-matched", _verdict(fs["TJO+G+M"] < 0.5 * fs["TJO+G"]),
                                f"std {T.fmt(fs['TJO+G'])} -> {T.fmt(fs['TJO+G+M'])} (paper 143.42 -> 20.61)"))
    se = runs[(runs["experiment"] == SENSITIVITY) & (runs["status"] == "ok")]
    if not se.empty:
        tot = stats.run_totals(se)
        for row in published["sensitivity"]["rows"]:
            vals = {}
            for setting in row["settings"]:
                lab = f"MTJO[{row['parameter']}={setting}]"
                s = tot.loc[tot["label"] == lab, "total"]
                if len(s):
                    vals[setting] = float(s[np.isfinite(s)].mean())
            if len(vals) == len(row["settings"]):
                best = min(vals, key=vals.get)
                claims.append(Claim(f"The default {row['parameter'].split('.')[-1]} = {row['default']} gives the lowest mean",
                                    "Table 15", "2UAV-S2", "iteration-matched", _verdict(best == row["default"]),
                                    ", ".join(f"{k}: {T.fmt(v)}" for k, v in vals.items())))
    return claims


def side_by_side(runs: pd.DataFrame, details: pd.DataFrame, published: dict[str, Any], exp: str) -> list[T.Table]:
    """Per case: paper mean/std and ours per UAV and algorithm; best-run length and flight time."""
    out = []
    algs = published["algorithms"]
    er, ed = runs[runs["experiment"] == exp], details[details["experiment"] == exp]
    for case, pub in published["cases"].items():
        cr = er[(er["problem"] == case) & (er["status"] == "ok")]
        if cr.empty:
            continue
        rows = []
        names = sorted(cr["agent_name"].unique())
        totals = stats.run_totals(cr)
        pdata = path_data(ed[ed["problem"] == case], totals)
        for a in algs:
            ca = cr[cr["label"] == a]
            if ca.empty:
                continue
            row: dict[str, Any] = {"algorithm": a}
            for k, uav in enumerate(names):
                f = ca.loc[ca["agent_name"] == uav, "fitness"].to_numpy(float)
                fin = f[np.isfinite(f)]
                row[f"{uav} mean (paper)"] = pub["mean"][k][algs.index(a)]
                row[f"{uav} mean (ours)"] = fin.mean() if fin.size else np.inf
                row[f"{uav} std (paper)"] = pub["std"][k][algs.index(a)]
                row[f"{uav} std (ours)"] = fin.std(ddof=1) if fin.size > 1 else np.nan
            if pdata is not None and a in pdata.summaries:
                s = pdata.summaries[a]
                for k, uav in enumerate(names):
                    row[f"{uav} length (paper)"] = pub["length"][k][algs.index(a)]
                    row[f"{uav} length (ours)"] = s["lengths"][k]
                row["time h (paper)"] = pub["time"][algs.index(a)]
                row["time h (ours)"] = s["arrival_time"]
            row["infinite runs (ours)"] = int((~np.isfinite(ca["fitness"])).sum())
            rows.append(row)
        out.append(T.Table(_slug(exp, case, "vs_paper"),
                           f"{case}: the paper's {pub['tables']} beside this replication ({PROTOCOLS.get(exp, exp)} protocol)",
                           pd.DataFrame(rows),
                           "Mean and std of the best cost per UAV over the runs (ours: finite runs only, infinite ones "
                           "counted); path length per UAV and synchronized flight time of each algorithm's best run."))
    return out


class PaperReport(FullReport):
    """The full report plus the comparison with the published Tables 5-15, claim by claim."""

    name = "paper"

    def preamble(self, doc: Document, store: ResultStore) -> None:
        runs = store.runs_frame()
        if runs.empty:
            return
        published = load_published()
        details = store.run_details()
        doc.heading("Comparison with the published results", 2)
        doc.text("The paper's numbers are copied from its Tables 5-15. Absolute costs depend on the paper's "
                 "unpublished terrain and code (this project's terrain is its own, see docs/offshore.md), so the "
                 "comparison is about the shape of the findings: which algorithm wins, by how much, how stable it is. "
                 "No scenario or parameter was tuned to make a number agree.")
        claims = claim_checks(runs, details, published, self.alpha)
        if claims:
            frame = pd.DataFrame([c.__dict__ for c in claims])
            self._tab(doc, T.Table("paper_claims", "The paper's claims, checked one by one", frame,
                                   "verdict: whether this replication shows the same finding under that protocol."))
            n_rep = int((frame["verdict"] == "reproduced").sum())
            self.headlines.insert(0, f"Replication: {n_rep} of {len(frame)} claim checks of the paper reproduced "
                                     "(see 'Comparison with the published results').")
        for exp in PROTOCOLS:
            for table in side_by_side(runs, details, published, exp):
                self._tab(doc, table)
        ab = runs[(runs["experiment"] == ABLATION) & (runs["status"] == "ok")]
        if not ab.empty:
            tot = stats.run_totals(ab)
            pub = published["ablation"]
            rows = []
            for v, m, s in zip(pub["variants"], pub["mean"], pub["std"]):
                x = tot.loc[tot["label"] == v, "total"].to_numpy(float)
                fin = x[np.isfinite(x)]
                rows.append({"variant": v, "mean (paper)": m, "mean (ours)": fin.mean() if fin.size else np.inf,
                             "std (paper)": s, "std (ours)": fin.std(ddof=1) if fin.size > 1 else np.nan,
                             "infinite runs (ours)": int(np.isinf(x).sum())})
            self._tab(doc, T.Table("paper_ablation_vs_paper", "Ablation: the paper's Table 14 beside this replication",
                                   pd.DataFrame(rows)))
        se = runs[(runs["experiment"] == SENSITIVITY) & (runs["status"] == "ok")]
        if not se.empty:
            tot = stats.run_totals(se)
            rows = []
            for row in published["sensitivity"]["rows"]:
                for setting, m, s in zip(row["settings"], row["mean"], row["std"]):
                    x = tot.loc[tot["label"] == f"MTJO[{row['parameter']}={setting}]", "total"].to_numpy(float)
                    fin = x[np.isfinite(x)]
                    rows.append({"parameter": row["parameter"], "setting": setting, "mean (paper)": m,
                                 "mean (ours)": fin.mean() if fin.size else np.nan, "std (paper)": s,
                                 "std (ours)": fin.std(ddof=1) if fin.size > 1 else np.nan})
            self._tab(doc, T.Table("paper_sensitivity_vs_paper", "Sensitivity: the paper's Table 15 beside this replication",
                                   pd.DataFrame(rows)))
        notes = Path(store.folder) / "discussion.md"
        if notes.exists():
            doc.heading("Discussion", 3)
            for para in notes.read_text(encoding="utf-8").strip().split("\n\n"):
                doc.text(para.strip())
