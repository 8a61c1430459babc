"""Report tables and headlines built from small hand-made frames: what they print in edge cases."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from mtjo_bench.plugins.reporters import tables as T


def _totals(values: dict[str, list[float]], problem: str = "p") -> pd.DataFrame:
    rows = []
    for pos, (lab, vals) in enumerate(values.items()):
        for r, v in enumerate(vals):
            rows.append({"experiment": "e", "problem": problem, "position": pos, "label": lab, "run": r,
                         "total": v, "feasible": math.isfinite(v), "evaluations": 10, "wall_time": 0.1})
    return pd.DataFrame(rows)


def test_ablation_improvement_is_positive_for_a_lower_mean_when_costs_are_negative():
    totals = _totals({"B": [-100.0, -100.0], "V": [-110.0, -110.0], "W": [-90.0, -90.0]})
    t = T.ablation_table(totals, {"B": (), "V": ("g",), "W": ("g",)}, ["g"], "B", "k", "t")
    imp = t.frame.set_index("Variant")["Improvement over B (%)"]
    assert imp["V"] == pytest.approx(10.0) and imp["W"] == pytest.approx(-10.0)
    assert T.fmt(imp["B"]) == "0.0000" and not str(T.to_markdown(t.frame)).count("-0.0000")


def test_fmt_prints_negative_zero_as_zero():
    assert T.fmt(-0.0) == "0.0000" and T.fmt(np.float64(-0.0)) == "0.0000"


def _runs(values: dict[str, list[float]], failed: dict[str, list[int]] | None = None,
          problem: str = "p") -> pd.DataFrame:
    rows = []
    for pos, (lab, vals) in enumerate(values.items()):
        for r, v in enumerate(vals):
            bad = r in (failed or {}).get(lab, [])
            rows.append({"experiment": "e", "problem": problem, "position": pos, "label": lab, "run": r,
                         "status": "failed" if bad else "ok", "agent": -1 if bad else 0,
                         "agent_name": "" if bad else "UAV-1", "fitness": np.nan if bad else v,
                         "feasible": (not bad) and math.isfinite(v), "total_evaluations": 10, "wall_time": 0.1})
    return pd.DataFrame(rows)


def test_the_proposed_algorithms_claims_are_inconclusive_not_gone_when_every_run_of_it_failed():
    from mtjo_bench.framework.verdicts import DecisionRule
    from mtjo_bench.plugins.reporters.claims import NOT_A_CLAIM, ExperimentPlan, comparison_claims

    runs = _runs({"P": [1.0] * 12, "R1": [2.0] * 12, "R2": [3.0] * 12}, failed={"P": list(range(12))})
    details = pd.DataFrame({"problem": "p", "status": runs["status"], "label": runs["label"], "run": runs["run"],
                            "position": runs["position"], "summary": [{}] * len(runs)})
    published = {"algorithms": ["P", "R1", "R2"], "proposed": "P", "std_rivals": ["R2"],
                 "cases": {"p": {"wilcoxon": [0.001, 0.2], "tables": "Table 5"}}}
    plan = ExperimentPlan("e", "comparison", "paper", "", {}, {}, DecisionRule())
    claims = comparison_claims(plan, runs, details, published)
    got = [(c.claim, c.verdict, c.counted) for c in claims]
    assert got == [("P costs less than R1 (Wilcoxon)", "inconclusive", True),
                   ("P costs less than R2 (Wilcoxon)", NOT_A_CLAIM, False),
                   ("P's mean cost is lower than R1's", "inconclusive", True),
                   ("P's mean cost is lower than R2's", "inconclusive", True),
                   ("P's standard deviation is lower than R2's", "inconclusive", True)]
    assert all("no finished run of P (12 run(s), all failed)" in c.evidence for c in claims)


def test_the_friedman_headline_says_what_the_post_hoc_finds_of_the_lowest_rank():
    from mtjo_bench.framework import stats
    from mtjo_bench.plugins.reporters.full import _posthoc_text

    labels = ["A", "B", "C"]
    post = pd.DataFrame([[1.0, 0.4, 0.01], [0.4, 1.0, 0.2], [0.01, 0.2, 1.0]], index=labels, columns=labels)
    fr = stats.FriedmanResult(9.0, 0.01, pd.Series([1.2, 1.9, 2.9], index=labels), post, 0.9, 20, 0, 0.05)
    assert _posthoc_text(fr, "A") == "; by the Nemenyi post-hoc A ranks lower than C and is not found different from B"
    post.loc["A", "C"] = post.loc["C", "A"] = 0.3
    assert _posthoc_text(fr, "A") == "; the Nemenyi post-hoc finds A not different from any other (B, C)"


def _wilcoxon_headline(values_per_problem: dict[str, dict[str, list[float]]]) -> str:
    from mtjo_bench.framework import stats
    from mtjo_bench.framework.registry import get_host
    from mtjo_bench.plugins.reporters.full import FullReport

    runs = pd.concat([_runs(v, problem=p) for p, v in values_per_problem.items()], ignore_index=True)
    rep = FullReport(host=get_host())
    rep.headlines, rep.alpha = [], 0.05
    rep._wilcoxon_headline("e", stats.wilcoxon_table(runs, "A"))
    (line,) = rep.headlines
    return line


def test_the_smallest_attainable_p_is_at_most_1_and_all_tied_pairs_say_so():
    one_run = _wilcoxon_headline({p: {"A": [1.0], "B": [2.0], "C": [3.0]} for p in ("p1", "p2")})
    assert "the smallest attainable p is 1.0000, so no difference can reach alpha = 0.05." in one_run
    assert "by chance" not in one_run
    tied = _wilcoxon_headline({p: {"A": [1.0, 2.0], "B": [1.0, 2.0]} for p in ("p1", "p2")})
    assert tied.endswith("B: better in 0, worse in 0 of 2 (all pairs tied in 2). Every pair of runs is tied "
                         "(every difference 0): no test had anything to rank."), tied
    many = {p: {"A": [float(v) for v in range(12)], "B": [v + 0.5 for v in range(12)]} for p in ("p1", "p2", "p3")}
    assert "over the 3 problems, up to about 0.15 of them could show one by chance." in _wilcoxon_headline(many)


def test_a_significant_finding_with_a_negligible_effect_says_so():
    spread = [float(v) for v in range(60)]
    # B costs a hair more in every pair: signed-rank p ~ 1e-11, A12 ~ 0.505 (negligible); C costs 100 more
    line = _wilcoxon_headline({"p": {"A": spread, "B": [v + 0.01 for v in spread], "C": [v + 100 for v in spread]}})
    assert "B: better in 1 (1 of them with a negligible effect), worse in 0 of 1" in line, line
    assert "C: better in 1, worse in 0 of 1" in line


def test_the_wilcoxon_medians_say_they_are_of_all_runs_where_the_other_tables_use_finite_ones():
    from mtjo_bench.framework import stats
    from mtjo_bench.plugins.reporters.claims import _family_claims, ExperimentPlan
    from mtjo_bench.framework.verdicts import DecisionRule

    runs = _runs({"A": [1.0, 2.0, np.inf, np.inf, np.inf], "B": [3.0, 4.0, 5.0, 6.0, 7.0]})
    t = T.wilcoxon_detail_table(stats.wilcoxon_table(runs, "A"))
    assert t.frame.at[0, "ref_median (all runs, inf worst)"] == np.inf
    assert "Medians here are over all runs, inf worst" in t.note
    assert stats.summary_table(runs).at[0, "median"] == 1.5  # the overview's: finite runs
    plan = ExperimentPlan("e", "comparison", "paper", "", {}, {}, DecisionRule())
    (claim,) = _family_claims(plan, "p", [("A", "B")], stats.run_totals(runs), lambda a, b: "A < B", "T")
    assert claim.evidence.startswith("median (all runs, inf worst) inf vs 5.0000;")


def test_the_robust_tables_pairs_print_as_integers():
    from mtjo_bench.framework import stats

    runs = _runs({"A": [1.0, 2.0, 3.0], "B": [2.0, 3.0, np.inf]})
    t = T.robust_table(stats.robust_summary(runs, "A", resamples=20), "k", "t")
    assert [T.fmt(v) for v in t.frame["pairs"]] == ["n/a", "2"]


def test_the_path_table_gives_no_flight_time_where_the_arrival_windows_do_not_intersect():
    """A common arrival time needs every UAV within its speed range: where the windows do not
    intersect, the latest earliest arrival would have a UAV fly below its minimum speed."""
    from mtjo_bench.plugins.reporters.tables import path_table, to_markdown

    summaries = {
        "A": {"names": ["u1", "u2"], "lengths": [10.0, 12.0], "arrival_time": 0.5, "windows_intersect": True,
              "arrival_window": [0.5, 0.6]},
        "B": {"names": ["u1", "u2"], "lengths": [10.0, 30.0], "arrival_time": 0.7, "windows_intersect": False,
              "arrival_window": [0.7, 0.65]},
    }
    table = path_table(summaries, "paths", "best paths")
    times = table.frame[table.frame["Result"] == "Flight time (h)"]
    assert times["A"].tolist() == [0.5, 0.5] and times["B"].isna().all()
    assert "B: no synchronized arrival: the UAVs' arrival windows do not intersect (latest earliest arrival " \
           "0.7000 h > earliest latest arrival 0.6500 h)" in table.note
    assert "A:" not in table.note
    summaries["A"]["terrain_between"] = ["u2"]
    assert ("A: the straight flight between two path samples of u2 meets the terrain"
            in path_table(summaries, "paths", "best paths").note)
    assert "n/a" in to_markdown(table.frame)


def test_the_path_table_calls_a_best_run_feasible_only_when_it_is():
    # the terrain note said "so the run counts as feasible" of a label with no feasible run at all
    from mtjo_bench.plugins.reporters.tables import path_table

    base = {"names": ["u1"], "lengths": [10.0], "arrival_time": 0.5, "terrain_between": ["u1"]}
    note = path_table({"A": {**base, "feasible": True}, "B": {**base, "feasible": False}}, "paths", "p").note
    assert "A: the straight flight between two path samples of u1 meets the terrain; the cost tests the samples " \
           "only (as in the paper), so the run counts as feasible." in note
    assert "B: no feasible run; its best run (lowest total; where every total is infinite, least violation) violates a constraint." in note
    assert note.count("counts as feasible") == 1


def test_the_equal_evaluations_outcome_says_better_where_the_variant_costs_less_there():
    # the outcome column had only been seen at "too few pairs": a flipped side would have passed
    from mtjo_bench.plugins.reporters import tables as T

    runs = np.arange(12)
    base, cheap, dear = 10.0 + runs, 5.0 + runs * 0.9, 20.0 + runs
    tied = base.copy()
    at = pd.DataFrame({"label": ["B"] * 12 + ["C"] * 12 + ["D"] * 12 + ["E"] * 12, "run": np.tile(runs, 4),
                       "total": np.r_[base, cheap, dear, tied], "reached": True})
    totals = at.assign(position=at["label"].map({"B": 0, "C": 1, "D": 2, "E": 3}), evaluations=100.0)
    table = T.equal_evaluations_table(totals, at, "B", 100, "k", "t", alpha=0.05).frame.set_index("variant")
    assert table["outcome vs base"].to_dict() == {"B": "", "C": "better", "D": "worse", "E": "all pairs tied"}


def test_the_robust_csv_holds_each_interval_end_as_a_number_at_full_precision(tmp_path):
    # the CSV held the Markdown's "[82.0637, 94.4891]" strings (4 decimals) although CSVs hold raw numbers
    from mtjo_bench.framework import stats

    rng = np.random.default_rng(3)
    runs = _runs({"A": list(1.0 + rng.random(12) / 3), "B": list(2.0 + rng.random(12) / 3)})
    summary = stats.robust_summary(runs, "A", resamples=50)
    t = T.robust_table(summary, "k", "t")
    (csv,) = [p for p in T.write_table(t, tmp_path) if p.suffix == ".csv"]
    back = pd.read_csv(csv)
    assert "mean 95% CI" not in back.columns and "diff. 95% CI" not in back.columns
    cols = list(back.columns)
    assert cols[cols.index("mean") + 1: cols.index("mean") + 3] == ["mean 95% CI low", "mean 95% CI high"]
    np.testing.assert_array_equal(back["mean 95% CI low"], summary["mean_lo"])
    np.testing.assert_array_equal(back["diff. 95% CI high"], summary["diff_hi"])  # NaN on the reference's row
    assert str(t.frame["mean 95% CI"].iloc[0]).startswith("[")  # the shown table keeps the joined interval


def test_the_path_table_says_when_a_best_run_predates_the_between_samples_check():
    # the committed replication's runs were stored before the final check tested the flight between samples;
    # the table read the missing check as passed, in silence
    from mtjo_bench.plugins.reporters.tables import path_table

    base = {"names": ["u1", "u2"], "lengths": [10.0, 11.0], "arrival_time": 0.5}
    note = path_table({"A": {**base, "between_unchecked": True}, "B": base}, "paths", "p").note
    assert "The best runs of A were stored by an older build, whose final check did not yet test the straight" in note
    both = path_table({"A": {**base, "between_unchecked": True}, "B": {**base, "between_unchecked": True}}, "paths",
                      "p").note
    assert both.count("older build") == 1 and "Every best run here was stored by an older build" in both
    assert "older build" not in path_table({"B": base}, "paths", "p").note
