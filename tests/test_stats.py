"""mtjo_bench.framework.stats against hand-computed and textbook values."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as ss

from mtjo_bench.framework import stats


def _brute_force_p(d: list[float]) -> float:
    """Two-sided exact signed-rank p by enumerating all 2**n sign patterns (zeros dropped)."""
    d = [v for v in d if v != 0]
    ranks = ss.rankdata(np.abs(d))
    t_obs = sum(r for r, v in zip(ranks, d) if v > 0)
    totals = [sum(r for r, s in zip(ranks, signs) if s) for signs in itertools.product([0, 1], repeat=len(d))]
    lower = sum(t <= t_obs + 1e-12 for t in totals) / len(totals)
    upper = sum(t >= t_obs - 1e-12 for t in totals) / len(totals)
    return min(1.0, 2 * min(lower, upper))


def test_wilcoxon_all_positive_ten_pairs_is_two_over_1024():
    x = np.arange(10, dtype=float) + 1.0
    res = stats.signed_rank_test(x + 1.5, x)
    assert res.pvalue == pytest.approx(2 / 1024)  # the paper's 0.0020 for 10 runs
    assert res.n == 10 and res.statistic == 55 and res.method == "exact"


def test_wilcoxon_matches_enumeration_and_scipy_without_ties():
    d = [1.2, -0.4, 2.5, 3.1, -0.9, 4.4, 0.7, -2.2]
    y = np.linspace(10, 20, len(d))
    res = stats.signed_rank_test(y + np.array(d), y)
    assert res.pvalue == pytest.approx(_brute_force_p(d))
    assert res.pvalue == pytest.approx(ss.wilcoxon(np.array(d), method="exact").pvalue)
    assert res.statistic == pytest.approx(1 + 3 + 6 + 7 + 8 + 2)  # ranks of 1.2, 2.5, 3.1, 4.4, 0.7 ... positive


def test_wilcoxon_ties_and_zeros_exact_by_enumeration():
    d = [2.0, -2.0, 3.0, 3.0, 0.0, 5.0, -1.0, 0.0]
    x = np.array(d) + 7.0
    res = stats.signed_rank_test(x, np.full(len(d), 7.0))
    assert res.zeros == 2 and res.n == 6
    assert res.pvalue == pytest.approx(_brute_force_p(d))


def test_wilcoxon_infinite_side_is_ranked_largest_and_inf_inf_is_a_tie():
    x = np.array([np.inf, 1.0, 2.0, 3.0, 4.0, 5.0, np.inf])
    y = np.array([0.0, 2.0, 1.0, 5.0, 3.0, 8.0, np.inf])
    res = stats.signed_rank_test(x, y)
    # inf - 0 is the largest |difference|; inf vs inf is a zero difference, dropped
    same = stats.signed_rank_test(np.where(np.isinf(x), 1e9, x)[:6], y[:6])
    assert res.zeros == 1 and res.n == 6
    assert res.pvalue == pytest.approx(same.pvalue)
    assert res.statistic == pytest.approx(6 + 2 + 2)  # d = [inf, -1, 1, -2, 1, -3]: ranks 6, 2, 2 positive


def test_wilcoxon_rejects_nan():
    with pytest.raises(ValueError, match="NaN"):
        stats.signed_rank_test([1.0, np.nan], [0.0, 1.0])


def test_holm_known_vector():
    p = [0.01, 0.04, 0.03, 0.005]
    # sorted 0.005*4 = 0.02, 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 -> max(0.06, 0.04)
    assert stats.holm(p) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    out = stats.holm([0.5, np.nan, 0.01])
    assert np.isnan(out[1]) and out == pytest.approx([0.5, np.nan, 0.02], nan_ok=True)
    assert stats.holm([0.9, 0.8]) == pytest.approx([1.0, 1.0])  # 2 * 0.8 capped at 1


def test_a12_tiny_samples_and_labels():
    assert stats.vargha_delaney_a12([1, 2, 3], [2, 2]) == pytest.approx(0.5)
    assert stats.vargha_delaney_a12([3, 4], [1, 2]) == 1.0
    # (1, inf) <, (1, 0) >, (inf, inf) =, (inf, 0) > : (1 + 0.5 + 1) / 4
    a = stats.vargha_delaney_a12([1.0, np.inf], [np.inf, 0.0])
    assert a == pytest.approx(0.625)
    assert [stats.a12_magnitude(v) for v in (0.5, 0.625, 0.3, 0.95)] == ["negligible", "small", "medium", "large"]


def _totals(table: dict[str, list[float]]) -> pd.DataFrame:
    rows = []
    for pos, (lab, vals) in enumerate(table.items()):
        for r, v in enumerate(vals):
            rows.append({"experiment": "e", "problem": "p", "position": pos, "label": lab, "run": r,
                         "total": v, "feasible": math.isfinite(v)})
    return pd.DataFrame(rows)


def test_friedman_average_ranks_tiny_table_with_inf():
    t = _totals({"A": [1, 2, 1], "B": [2, 1, 1], "C": [3, 3, np.inf]})
    res = stats.friedman_test(t)
    assert res.ranks.to_dict() == pytest.approx({"A": 1.5, "B": 1.5, "C": 3.0})
    ref = ss.friedmanchisquare([1, 2, 1], [2, 1, 1], [3, 3, 99])
    assert res.statistic == pytest.approx(ref.statistic)
    assert res.method == "permutation"  # 3 runs: the chi-square p is not used
    assert res.blocks == 3 and res.dropped == 0
    assert res.posthoc.loc["A", "B"] == pytest.approx(1.0)
    assert res.cd == pytest.approx(2.343 * math.sqrt(3 * 4 / 18), rel=1e-3)  # Demsar's q_0.05 for k = 3


def test_the_friedman_p_of_few_runs_is_the_permutation_p_and_of_many_chi_squares():
    # three runs with one order in every block: exactly 6 of the 6^3 equally likely shuffles are as extreme
    t = _totals({"A": [1, 1, 1], "B": [2, 2, 2], "C": [3, 3, 3]})
    res = stats.friedman_test(t)
    assert res.method == "permutation" and res.pvalue == pytest.approx(6 / 216, abs=0.004)
    assert stats.friedman_test(t).pvalue == res.pvalue  # seeded: a report is a function of its results
    rng = np.random.default_rng(5)
    r = np.array([rng.permutation(6) + 1.0 for _ in range(4)])
    assert stats.friedman_permutation_p(r) == stats.friedman_permutation_p(r[:, ::-1])  # the labels' order aside
    # two runs of five algorithms: the exact p enumerates the 120 orders of the second run
    import itertools

    first, second = [1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 1.0, 3.0, 5.0, 4.0]
    two = _totals({f"L{i}": [first[i], second[i]] for i in range(5)})
    observed = sum((a + b) ** 2 for a, b in zip(first, second))
    exact = np.mean([sum((a + b) ** 2 for a, b in zip(first, o)) >= observed for o in itertools.permutations(second)])
    perm = stats.friedman_test(two)
    chi = ss.friedmanchisquare(*[[a, b] for a, b in zip(first, second)])
    assert perm.pvalue == pytest.approx(exact, abs=0.01) and abs(chi.pvalue - exact) > 0.05, (perm, chi, exact)
    rng = np.random.default_rng(3)
    many = _totals({lab: list(rng.normal(size=12) + shift) for lab, shift in (("A", 0), ("B", 0.5), ("C", 1))})
    big = stats.friedman_test(many)
    ref = ss.friedmanchisquare(*[many.loc[many["label"] == lab, "total"] for lab in "ABC"])
    assert big.method == "chi-square" and big.pvalue == pytest.approx(ref.pvalue)


def _runs(values: dict[str, list[float]], failed: dict[str, list[int]] | None = None) -> pd.DataFrame:
    rows = []
    for pos, (lab, vals) in enumerate(values.items()):
        for r, v in enumerate(vals):
            bad = r in (failed or {}).get(lab, [])
            rows.append({"experiment": "e", "problem": "p", "position": pos, "label": lab, "run": r,
                         "status": "failed" if bad else "ok", "agent": -1 if bad else 0,
                         "agent_name": "" if bad else "UAV-1", "fitness": np.nan if bad else v,
                         "feasible": (not bad) and math.isfinite(v), "total_evaluations": 10, "wall_time": 0.1})
    return pd.DataFrame(rows)


def test_describe_costs_counts_infinite_and_never_averages_it():
    runs = _runs({"A": [1.0, 3.0, np.inf, 5.0]})
    d = stats.describe_costs(runs)
    tot = d[d["agent_name"] == "total"].iloc[0]
    assert tot["mean"] == pytest.approx(3.0) and tot["infinite"] == 1 and tot["feasible"] == 3
    assert tot["median"] == pytest.approx(3.0) and tot["std"] == pytest.approx(2.0)
    s = stats.summary_table(runs)
    assert s.iloc[0]["infinite"] == 1 and s.iloc[0]["mean"] == pytest.approx(3.0)


def test_wilcoxon_table_pairs_by_run_drops_failed_and_applies_holm():
    runs = _runs({"MTJO": [1, 2, 3, 4, 5, 6, 7], "B": [2, 3, 4, 5, 6, 7, 8], "C": [1.5, 1, 4, 3, 6, 5, 9]},
                 failed={"C": [6]})
    w = stats.wilcoxon_table(runs, "MTJO").set_index("other")
    assert set(w["reference"]) == {"MTJO"}
    assert w.at["B", "n_pairs"] == 7 and w.at["B", "p"] == pytest.approx(2 / 128)
    assert w.at["C", "dropped"] == 1 and w.at["C", "n_pairs"] == 6
    assert list(w["p_holm"]) == pytest.approx(list(stats.holm(w["p"])))
    assert w.at["B", "a12"] > 0.5 and w.at["B", "outcome"] == "better"


def test_wilcoxon_table_flags_where_signed_rank_and_rank_sum_disagree():
    # a constant shift of 0.05 on widely spread runs: every pair favours B (signed-rank p = 2/1024),
    # yet the two samples overlap almost completely (rank-sum p far above alpha)
    base = [float(v) for v in range(0, 100, 10)]
    runs = _runs({"A": [v + 0.05 for v in base], "B": base})
    w = stats.wilcoxon_table(runs, "A", alpha=0.05).iloc[0]
    assert w["p"] == pytest.approx(2 / 1024) and w["outcome"] == "worse"
    assert w["p_ranksum"] > 0.5 and w["ranksum_outcome"] == "not significant" and bool(w["disagree"])
    ref = ss.mannwhitneyu(np.array(base) + 0.05, base, alternative="two-sided").pvalue
    assert w["p_ranksum"] == pytest.approx(ref)


@pytest.mark.parametrize("n, outcome, ranksum", [(3, "too few pairs", "too few runs"),
                                                 (5, "too few pairs", "not significant"), (6, "worse", None)])
def test_an_outcome_the_pairs_cannot_reach_is_too_few_pairs_not_no_difference(n, outcome, ranksum):
    # B lower in every pair: the exact p is 2 / 2^n (0.0625 at 5 pairs, 0.03125 at 6); the rank-sum test of
    # 3 runs against 3 cannot go below 2 / C(6, 3) = 0.1 (it said "not significant"), of 5 against 5 it can
    runs = _runs({"A": [float(v) + 1.5 for v in range(n)], "B": [float(v) for v in range(n)]})  # no ties
    w = stats.wilcoxon_table(runs, "A", alpha=0.05).iloc[0]
    assert w["p"] == pytest.approx(2 / 2 ** n) and w["outcome"] == outcome
    if outcome == "too few pairs":  # neither test finds anything: they do not disagree
        assert w["ranksum_outcome"] == ranksum and not bool(w["disagree"])


def test_the_rank_sum_floor_is_the_smallest_exact_p_times_the_family():
    from math import comb

    assert stats.ranksum_floor(1, [(2, 2)]) == pytest.approx(2 / comb(4, 2))  # 1/3
    assert stats.ranksum_floor(2, [(2, 2)]) == pytest.approx(2 / 3)
    assert stats.ranksum_floor(3, [(5, 5), (5, 4)]) == pytest.approx(3 * 2 / comb(10, 5))
    assert stats.ranksum_floor(0, []) == 1.0 and stats.ranksum_floor(9, [(2, 2)]) == 1.0
    # two runs each, the reference lower in both: significant by neither test, and said so
    w = stats.wilcoxon_table(_runs({"A": [0.0, 1.0], "B": [5.0, 6.0], "C": [7.0, 8.0]}), "A", alpha=0.05)
    assert set(w["outcome"]) == {"too few pairs"} and set(w["ranksum_outcome"]) == {"too few runs"}
    # ties (infinite totals): the tie-corrected p is no exact p and can go below the floor, so no floor is
    # claimed (B was "better" beside C's "too few runs" in one family)
    w = stats.wilcoxon_table(_runs({"A": [1., 2., 3., 4.], "B": [np.inf] * 4, "C": [5., 6., 7., .5]}), "A",
                             alpha=0.05).set_index("other")
    assert w.at["B", "ranksum_outcome"] == "better" and w.at["C", "ranksum_outcome"] == "not significant"
    noisy = _runs({"A": [1.0, 5.0, 2.0, 8.0, 3.0, 9.0, 4.0], "B": [2.0, 4.0, 3.0, 7.0, 4.0, 8.0, 5.0]})
    assert stats.wilcoxon_table(noisy, "A", alpha=0.05).iloc[0]["outcome"] == "not significant"


def test_outcome_direction_comes_from_the_pairs_and_a12_together():
    ref = [float(v) for v in range(10, 201, 10)]
    other = [v + 1.0 for v in ref]
    other[-1] = 55.0  # the reference is lower in 19 of 20 pairs; A12 over the pairs is 0.4875
    w = stats.wilcoxon_table(_runs({"R": ref, "O": other}), "R", alpha=0.05).iloc[0]
    assert w["p_holm"] < 0.05 and w["a12"] < 0.5 and w["outcome"] == "mixed"


def test_a12_uses_the_pairs_the_test_uses():
    # O fails on the reference's five hardest runs and costs more on every other pair
    ref = [float(v) for v in range(1, 21)]
    other = [v + 0.5 for v in ref]
    runs = _runs({"R": ref, "O": other}, failed={"O": [15, 16, 17, 18, 19]})
    w = stats.wilcoxon_table(runs, "R", alpha=0.05).iloc[0]
    assert w["n_pairs"] == 15 and w["dropped"] == 5
    assert w["a12"] > 0.5 and w["outcome"] == "better"  # over all runs A12 would be below 0.5


def test_too_few_pairs_counts_the_holm_family():
    # 6 pairs: a single test could reach p = 0.031, but Holm over 7 rivals cannot go below 0.22
    rng = np.random.default_rng(4)
    values = {"R": [float(v) for v in range(6)]}
    for k in range(7):
        values[f"O{k}"] = [v + float(rng.normal(0, 1)) for v in values["R"]]
    w = stats.wilcoxon_table(_runs(values), "R", alpha=0.05)
    assert (w["n_pairs"] <= 6).all() and set(w["outcome"]) == {"too few pairs"}


def test_rank_sum_ranks_infinite_worst():
    assert stats.rank_sum_test([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == pytest.approx(1.0)
    assert stats.rank_sum_test([5.0, 5.0], [5.0, 5.0]) == 1.0
    p_inf = stats.rank_sum_test([np.inf] * 6, [1.0, 2, 3, 4, 5, 6])
    p_big = stats.rank_sum_test([1e9] * 6, [1.0, 2, 3, 4, 5, 6])
    assert p_inf == pytest.approx(p_big) and p_inf < 0.01


def test_bootstrap_intervals_are_seeded_and_cover_the_truth():
    rng = np.random.default_rng(3)
    x = rng.normal(10.0, 1.0, 200)
    lo, hi = stats.bootstrap_ci((x,), np.mean, seed=5)
    assert lo < 10.0 < hi and hi - lo < 0.5
    assert stats.bootstrap_ci((x,), np.mean, seed=5) == (lo, hi)
    assert stats.bootstrap_ci((x,), np.mean, seed=6) != (lo, hi)
    assert stats.bootstrap_ci((np.full(5, 2.0),), np.mean) == (2.0, 2.0)
    assert all(math.isnan(v) for v in stats.bootstrap_ci((np.array([1.0]),), np.mean))
    # a statistic finite on the sample but infinite on a third of the resamples: no interval,
    # not the zero-width [point, point] that a verdict would read as decisive
    def finite_with_its_minimum(v, axis=-1):
        return np.where(np.min(v, axis=axis) > 1.0, np.inf, np.mean(v, axis=axis))

    values = np.arange(1.0, 21.0)
    assert np.isfinite(finite_with_its_minimum(values))
    assert all(math.isnan(v) for v in stats.bootstrap_ci((values,), finite_with_its_minimum, seed=1))
    y = x + 1.0 + rng.normal(0, 0.1, 200)
    a_lo, a_hi = stats.a12_ci(y, x)
    assert a_lo <= stats.vargha_delaney_a12(y, x) <= a_hi


def _scipy_interval(data, statistic, paired, level, seed):
    res = ss.bootstrap(data, statistic, paired=paired, vectorized=True, confidence_level=level, n_resamples=700,
                       method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _diff_std(x, y, axis=-1):
    return np.std(y, axis=axis, ddof=1) - np.std(x, axis=axis, ddof=1)


@pytest.mark.parametrize("case", range(12))
def test_bootstrap_intervals_are_scipys_bit_for_bit(case):
    """The resampling and the interval are scipy.stats.bootstrap's (percentile): same seed, same numbers."""
    rng = np.random.default_rng(100 + case)
    n1, n2 = int(rng.integers(2, 40)), int(rng.integers(2, 40))
    x = np.round(rng.lognormal(5.0, 1.0, n1), int(rng.integers(0, 3)))  # rounded: ties
    y = np.round(rng.lognormal(5.2, 1.0, n2), int(rng.integers(0, 3)))
    if case % 3 == 0:
        x[: n1 // 3] = np.inf  # infeasible runs: A12 ranks them worst, tied with each other
    level, seed = (0.90, 0.95, 0.99)[case % 3], int(rng.integers(0, 1000))
    assert stats.a12_ci(x, y, level=level, resamples=700, seed=seed) == _scipy_interval(
        (x, y), stats._a12_axis, False, level, seed)
    fx = x[np.isfinite(x)]
    if fx.size >= 2:
        assert stats.bootstrap_ci((fx,), np.mean, level=level, resamples=700, seed=seed) == _scipy_interval(
            (fx,), np.mean, False, level, seed)
    m = min(n1, n2, fx.size)
    if m >= 2:
        pair = (fx[:m], y[:m])
        assert stats.bootstrap_ci(pair, _diff_std, paired=True, level=level, resamples=700, seed=seed) == \
            _scipy_interval(pair, _diff_std, True, level, seed)


def test_a12_interval_of_samples_beyond_the_pair_limit_is_scipys_too(monkeypatch):
    rng = np.random.default_rng(11)
    x, y = np.round(rng.lognormal(5.0, 1.0, 60)), np.round(rng.lognormal(5.1, 1.0, 50))
    counted = stats.a12_ci(x, y, resamples=300, seed=3)
    monkeypatch.setattr(stats, "A12_PAIRS_LIMIT", 60 * 50 - 1)  # now ranked
    ranked = stats.a12_ci(x, y, resamples=300, seed=3)
    res = ss.bootstrap((x, y), stats._a12_axis, vectorized=True, confidence_level=0.90, n_resamples=300,
                       method="percentile", rng=np.random.default_rng(3))
    assert counted == ranked == (float(res.confidence_interval.low), float(res.confidence_interval.high))


def test_a12_interval_of_samples_with_nan_is_nan_as_their_ranks_are():
    x, y = np.array([1.0, np.nan, 3.0, 4.0]), np.array([2.0, 2.5, 5.0])
    assert all(math.isnan(v) for v in stats.a12_ci(x, y, resamples=300, seed=1))


def test_robust_summary_medians_iqr_rates_and_paired_differences():
    runs = _runs({"R": [1.0, 2.0, 3.0, 4.0, np.inf], "B": [2.0, 3.0, 4.0, 5.0, 6.0]})
    r = stats.robust_summary(runs, "R", resamples=500).set_index("label")
    assert r.at["R", "median"] == pytest.approx(2.5) and r.at["R", "iqr"] == pytest.approx(1.5)
    assert r.at["R", "feasible_rate"] == pytest.approx(0.8) and r.at["R", "infinite"] == 1
    assert r.at["B", "pairs"] == 4 and r.at["B", "diff_mean"] == pytest.approx(1.0)
    assert math.isnan(r.at["R", "diff_mean"])
    # 4 or 5 values: no interval (a percentile bootstrap there covers well below its level)
    assert all(math.isnan(r.at[lab, c]) for lab in "RB" for c in ("mean_lo", "mean_hi"))
    assert math.isnan(r.at["B", "diff_lo"]) and math.isnan(r.at["B", "diff_hi"])
    runs = _runs({"R": [float(v) for v in range(1, 13)] + [np.inf], "B": [float(v) + 1 for v in range(1, 14)]})
    r = stats.robust_summary(runs, "R", resamples=500).set_index("label")
    assert r.at["R", "mean_lo"] <= 6.5 <= r.at["R", "mean_hi"]
    assert (r.at["B", "diff_lo"], r.at["B", "diff_hi"]) == (1.0, 1.0)  # every paired difference is 1


def test_best_at_evaluations_reads_each_run_at_a_common_count():
    h = _history([[5.0, 3.0, 1.0], [4.0, 4.0, 2.0]], [[10, 20, 30], [10, 25, 40]])
    at = stats.best_at_evaluations(h, 25).set_index("run")
    assert list(at["total"]) == [3.0, 4.0] and list(at["reached"]) == [True, True]
    assert stats.best_at_evaluations(h, 5)["total"].tolist() == [np.inf, np.inf]
    assert stats.best_at_evaluations(h, 35).set_index("run").at[0, "reached"] == False  # noqa: E712
    assert stats.base_budget(h, "A") == 30


def test_pick_reference():
    assert stats.pick_reference(["TJO", "MTJO"]) == "TJO"  # no algorithm name is special
    assert stats.pick_reference(["TJO", "MTJO"], "MTJO") == "MTJO"
    with pytest.raises(ValueError, match="not among"):
        stats.pick_reference(["TJO"], "HHO")


def _history(vals: list[list[float]], evals: list[list[int]]) -> pd.DataFrame:
    rows = []
    for r, (vs, es) in enumerate(zip(vals, evals)):
        for it, (v, e) in enumerate(zip(vs, es)):
            rows.append({"experiment": "e", "problem": "p", "position": 0, "label": "A", "run": r, "agent": 0,
                         "iteration": it, "evaluations": e, "best_fitness": v, "best_violation": 0.0})
    return pd.DataFrame(rows)


def test_convergence_bands_per_iteration_with_inf():
    h = _history([[np.inf, 4.0, 2.0], [5.0, 3.0, 3.0], [7.0, 6.0, 1.0]], [[10, 20, 30]] * 3)
    b = stats.convergence_bands(h, quantiles=(0.25, 0.75))
    assert list(b["x"]) == [0, 1, 2]
    assert list(b["median"]) == pytest.approx([7.0, 4.0, 2.0])
    assert b.iloc[0]["hi"] == np.inf and b.iloc[0]["lo"] == pytest.approx(6.0) and b.iloc[0]["infinite"] == 1
    assert b.iloc[1]["lo"] == pytest.approx(3.5) and b.iloc[1]["hi"] == pytest.approx(5.0)


def test_convergence_bands_on_an_evaluation_grid():
    h = _history([[8.0, 4.0], [6.0, 2.0]], [[10, 30], [20, 30]])
    b = stats.convergence_bands(h, axis="evaluations", grid_points=3)
    assert list(b["x"]) == pytest.approx([10, 20, 30])
    # at 10 evaluations run 1 has no record yet (inf): median of (8, inf) is inf
    assert b.iloc[0]["median"] == np.inf
    assert list(b["median"])[1:] == pytest.approx([7.0, 3.0])
    with pytest.raises(ValueError, match="axis"):
        stats.convergence_bands(h, axis="time")


def test_iteration_bands_keep_agents_that_stopped_early():
    import pandas as pd

    from mtjo_bench.framework.stats import convergence_bands

    rows = []
    for it in range(4):
        rows.append(("e", "p", 0, "A", 0, 0, it, it * 10, 100.0 - it, 0.0))
    for it in range(3):  # agent 1 ran out of budget one iteration earlier
        rows.append(("e", "p", 0, "A", 0, 1, it, it * 10, 200.0 - it, 0.0))
    hist = pd.DataFrame(rows, columns=["experiment", "problem", "position", "label", "run", "agent",
                                       "iteration", "evaluations", "best_fitness", "best_violation"])
    bands = convergence_bands(hist, axis="iteration")
    assert bands["median"].tolist() == [300.0, 298.0, 296.0, 295.0]


def test_finite_mean_std_one_rule_for_every_table():
    from mtjo_bench.framework.stats import finite_mean_std

    mean, std = finite_mean_std([1.0, np.inf, 3.0, np.nan, 5.0])
    assert mean == 3.0 and std == 2.0  # inf and NaN left out; sample std (ddof=1)
    m1, s1 = finite_mean_std(pd.Series([4.0, np.inf]))
    assert m1 == 4.0 and np.isnan(s1)  # one finite value: no spread, not 0
    for empty in ([], [np.inf, np.inf], [np.nan]):
        m0, s0 = finite_mean_std(empty)
        assert np.isnan(m0) and np.isnan(s0)
    # totals near the float limit: the mean of two finite values is finite (the plain sum overflowed to inf)
    with np.errstate(over="raise"):
        big_mean, big_std = finite_mean_std([1e308, 1.5e308, np.inf])
    assert big_mean == pytest.approx(1.25e308, rel=1e-12) and big_std == pytest.approx(np.sqrt(0.125) * 1e308, rel=1e-12)


# ---------------------------------------------------------------- evaluation-axis readings against a plain reference
def _random_history(seed: int, n_agents: int) -> pd.DataFrame:
    """Runs of unequal length per agent, evaluation counts that tie, rows shuffled."""
    rng = np.random.default_rng(seed)
    rows = []
    for label in ("A", "B"):
        for run in range(4):
            for agent in range(n_agents):
                n = int(rng.integers(1, 9))
                ev = np.sort(rng.integers(1, 40, n))  # repeats: ties on evaluations
                best = np.minimum.accumulate(rng.random(n) * 100)
                rows += [{"experiment": "e", "problem": "p", "position": 0, "label": label, "run": run,
                          "agent": agent, "iteration": i, "evaluations": int(ev[i]), "best_fitness": float(best[i])}
                         for i in range(n)]
    h = pd.DataFrame(rows)
    return h.sample(frac=1.0, random_state=seed).reset_index(drop=True)


def _reference_best(ag: pd.DataFrame, count: float) -> float:
    """The last record (in evaluation, then original order) not after ``count``; inf before the first."""
    ag = ag.sort_values(["evaluations", "iteration"], kind="stable")
    before = ag[ag["evaluations"] <= count]
    return float(before["best_fitness"].iloc[-1]) if len(before) else math.inf


@pytest.mark.parametrize(("seed", "n_agents"), [(1, 1), (2, 2), (3, 12)])
def test_best_at_evaluations_matches_a_per_run_loop(seed, n_agents):
    h = _random_history(seed, n_agents).sort_values(["run", "agent", "iteration"]).sample(frac=1, random_state=0)
    for count in (0, 7, 20, 39, 100):
        got = stats.best_at_evaluations(h, count)
        assert len(got) == 8 and list(got["label"]) == ["A"] * 4 + ["B"] * 4
        for _, row in got.iterrows():
            runs = h[(h["label"] == row["label"]) & (h["run"] == row["run"])]
            want = 0.0
            for _a, ag in sorted(runs.groupby("agent"), key=lambda t: t[0]):
                want += _reference_best(ag, count)
            assert row["total"] == want or (math.isinf(want) and math.isinf(row["total"]))
            assert row["reached"] == bool(runs.groupby("agent")["evaluations"].max().min() >= count)


@pytest.mark.parametrize(("seed", "n_agents"), [(4, 1), (5, 3), (6, 12)])
def test_convergence_bands_on_evaluations_match_a_per_run_loop(seed, n_agents):
    h = _random_history(seed, n_agents)
    bands = stats.convergence_bands(h, axis="evaluations", grid_points=9)
    for label, b in bands.groupby("label"):
        g = h[h["label"] == label]
        grid = np.linspace(g["evaluations"].min(), g["evaluations"].max(), 9)
        np.testing.assert_array_equal(b["x"].to_numpy(), grid)
        totals = np.array([[sum(_reference_best(ag, x) for _a, ag in sorted(rg.groupby("agent"), key=lambda t: t[0]))
                            for x in grid] for _r, rg in sorted(g.groupby("run"), key=lambda t: t[0])])
        np.testing.assert_array_equal(b["infinite"].to_numpy(), np.isinf(totals).sum(axis=0))
        finite = np.isfinite(totals).all(axis=0)
        np.testing.assert_allclose(b["median"].to_numpy()[finite], np.median(totals[:, finite], axis=0), rtol=1e-12)


def _reference_iteration_totals(g: pd.DataFrame) -> tuple[list[int], dict[int, list[float]]]:
    """Per run, the agents' summed best-so-far at each iteration, by dictionaries: a cell is
    its first non-NaN record, carried forward; NaN before an agent's first record or for
    a run that lacks an agent."""
    g = g[g["best_fitness"].notna()]
    iters = sorted(set(g["iteration"]))
    agents = sorted(set(g["agent"]))
    out: dict[int, list[float]] = {}
    for run, rg in g.groupby("run"):
        per = []
        for agent in agents:
            first: dict[int, float] = {}
            for rec in rg[rg["agent"] == agent].itertuples():
                first.setdefault(rec.iteration, rec.best_fitness)
            last, col = math.nan, []
            for it in iters:
                last = first.get(it, last)
                col.append(last)
            per.append(col)
        out[run] = [sum(p[i] for p in per) if all(not math.isnan(p[i]) for p in per) else math.nan
                    for i in range(len(iters))]
        if not len(rg):
            out[run] = [math.nan] * len(iters)
    return iters, out


@pytest.mark.parametrize(("seed", "n_agents"), [(7, 1), (8, 2), (9, 5)])
def test_convergence_bands_per_iteration_match_dictionaries(seed, n_agents):
    h = _random_history(seed, n_agents)
    rng = np.random.default_rng(seed)
    h.loc[rng.choice(len(h), 6, replace=False), "best_fitness"] = np.inf
    h.loc[rng.choice(len(h), 4, replace=False), "best_fitness"] = np.nan  # a missing value: left out
    h = pd.concat([h, h.iloc[:5].assign(best_fitness=-1.0)], ignore_index=True)  # repeated cells: the first counts
    if n_agents > 1:  # a run without its last agent has no total
        h = h[~((h["label"] == "B") & (h["run"] == 2) & (h["agent"] == n_agents - 1))]
    bands = stats.convergence_bands(h, axis="iteration")
    for label, b in bands.groupby("label"):
        iters, totals = _reference_iteration_totals(h[h["label"] == label])
        np.testing.assert_array_equal(b["x"].to_numpy(), np.asarray(iters, float))
        a = np.array([totals[r] for r in sorted(totals)])
        assert (b["runs"] == a.shape[0]).all()
        np.testing.assert_array_equal(b["infinite"].to_numpy(), np.isinf(a).sum(axis=0))
        np.testing.assert_array_equal(b["median"].to_numpy(), stats._quantile_inf(a, 0.5))
        np.testing.assert_array_equal(b["lo"].to_numpy(), stats._quantile_inf(a, 0.25))


# ---------------------------------------------------------------- run totals against pandas' groupby
def _groupby_totals(runs: pd.DataFrame) -> pd.DataFrame:
    """The plain reading: group the successful rows by run, in order of first appearance."""
    ok = runs[runs["status"] == "ok"]
    g = ok.groupby(["experiment", "problem", "position", "label", "run"], sort=False)
    return g.agg(total=("fitness", "sum"), feasible=("feasible", "all"),
                 evaluations=("total_evaluations", "first"), wall_time=("wall_time", "first")).reset_index()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_run_totals_match_a_groupby_with_inf_nan_failed_and_shuffled_rows(seed):
    rng = np.random.default_rng(seed)
    rows = []
    for exp, prob, (pos, lab) in itertools.product(("e1", "e2"), ("p", "q"), enumerate(("A", "B", "C"))):
        for run in range(5):
            status = "failed" if rng.random() < 0.1 else "ok"
            evals, wall = int(rng.integers(10, 99)), float(rng.random())
            for agent in range(int(rng.integers(1, 4))):
                fit = rng.choice([rng.random() * 100, np.inf, np.nan], p=[0.8, 0.15, 0.05])
                rows.append({"experiment": exp, "problem": prob, "position": pos, "label": lab, "run": run,
                             "status": status, "agent": agent, "fitness": fit, "feasible": bool(rng.random() < 0.7),
                             "total_evaluations": evals,
                             "wall_time": np.nan if rng.random() < 0.2 else wall})
    runs = pd.DataFrame(rows).astype({"experiment": "string", "label": "string"})
    runs = runs.sample(frac=1.0, random_state=seed).reset_index(drop=True)
    for frame in (runs, runs.iloc[:0], runs.iloc[:1], runs[runs["experiment"] == "e2"]):
        got, want = stats.run_totals(frame), _groupby_totals(frame)
        # the same runs, in the same order, with the same keys, flags, counts and times
        pd.testing.assert_frame_equal(got.drop(columns=["total", "violation", "cost"]), want.drop(columns="total"),
                                      check_exact=True)
        # no comparison column: the cost is the total; without a violation column every violation is 0
        assert got["cost"].tolist() == got["total"].tolist() and (got["violation"] == 0).all()
        # totals: the agents' costs summed in row order, NaN left out (pandas' own order can
        # differ in the last bit)
        ok = frame[frame["status"] == "ok"]
        keys = ["experiment", "problem", "position", "label", "run"]
        exact = []
        for r in got[keys].itertuples(index=False):
            rows = ok.loc[(ok[keys] == list(r)).all(axis=1), "fitness"]
            exact.append(sum(float(v) for v in rows if not math.isnan(v)))
        assert got["total"].tolist() == exact
        np.testing.assert_allclose(got["total"], want["total"], rtol=1e-14)
    assert np.isinf(stats.run_totals(runs)["total"]).any()  # the cases above include inf totals


def _pandas_paired(totals: pd.DataFrame, a: str, b: str):
    pa = totals[totals["label"] == a].set_index("run")["total"]
    pb = totals[totals["label"] == b].set_index("run")["total"]
    both = pa.index.intersection(pb.index)
    return pa.loc[both].to_numpy(float), pb.loc[both].to_numpy(float), len(pa.index.union(pb.index)) - len(both)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_pairs_by_run_match_pandas_index_alignment(seed):
    rng = np.random.default_rng(seed)
    rows = [{"label": lab, "run": r, "total": float(rng.choice([rng.random(), np.inf]))}
            for lab in ("A", "B") for r in range(12) if rng.random() > 0.2]  # missing runs on either side
    totals = pd.DataFrame(rows).astype({"label": "string"})
    if seed % 2:
        totals = totals.sample(frac=1.0, random_state=seed).reset_index(drop=True)  # not in run order
    for a, b in (("A", "B"), ("B", "A"), ("A", "A"), ("A", "none")):
        got, want = stats._paired(totals, a, b), _pandas_paired(totals, a, b)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        assert got[2] == want[2]


@pytest.mark.parametrize("values", [np.array([3, 1, 3, 7, 1, 0]), np.array([-4, 2, -4, 9]), np.array([5, 10**9, 5]),
                                    np.array([], dtype=int), np.array([2.5, 1.0, 2.5])])
def test_codes_are_numpys_unique_with_inverse(values):
    uniq, inverse = stats._codes(values)
    want_u, want_i = np.unique(values, return_inverse=True)
    np.testing.assert_array_equal(uniq, want_u)
    np.testing.assert_array_equal(inverse, want_i.ravel())


def test_two_labels_without_a_common_run_get_no_effect_size_and_no_finding():
    runs = _runs({"A": [1.0, 2, 3, 4, 5, 6], "B": [2.0, 3, 4, 5, 6, 7]}, failed={"A": [3, 4, 5], "B": [0, 1, 2]})
    w = stats.wilcoxon_table(runs, "A").iloc[0]
    assert w["n_pairs"] == 0 and np.isnan(w["a12"]) and w["magnitude"] == "n/a"
    assert w["outcome"] == "too few pairs"


def test_a_single_pair_gets_no_effect_size_label():
    # one run each: A12 is 0 or 1, which "large" would present as a finding next to "too few pairs"
    w = stats.wilcoxon_table(_runs({"A": [1.0], "B": [2.0]}), "A").iloc[0]
    assert w["outcome"] == "too few pairs" and w["a12"] == 1.0 and w["magnitude"] == "n/a"


@pytest.mark.parametrize("n", [2, 5, 9, 16])
def test_paired_mean_test_is_scipys_exact_permutation_test(n):
    from scipy import stats as sps

    rng = np.random.default_rng(n)
    x, y = rng.lognormal(size=n), rng.lognormal(size=n) + 0.4
    want = sps.permutation_test((x, y), lambda a, b, axis=-1: np.mean(b - a, axis=axis), permutation_type="samples",
                                n_resamples=np.inf, vectorized=True).pvalue
    assert stats.paired_mean_test(x, y) == pytest.approx(want, rel=1e-12)


def test_paired_mean_test_above_the_exact_size_is_seeded_and_never_zero():
    rng = np.random.default_rng(3)
    x = rng.lognormal(size=40)
    y = x + 1.0  # every pattern but the observed one (and its mirror) is closer to 0
    p = stats.paired_mean_test(x, y, permutations=5000, seed=1)
    assert p == pytest.approx(1 / 5001)
    z = x + rng.normal(0, 1, 40)
    assert stats.paired_mean_test(x, z, seed=2) == stats.paired_mean_test(x, z, seed=2)
    assert 0 < stats.paired_mean_test(x, z, seed=2) <= 1
    assert stats.paired_mean_test(x, x) == 1.0  # no difference at all
    with pytest.raises(ValueError, match="finite"):
        stats.paired_mean_test([1.0, np.inf], [2.0, 3.0])


def test_paired_mean_test_keeps_its_level_where_the_percentile_interval_does_not():
    # two samples of one skewed distribution: the rule's level 1 - 0.05/4 (1.25 % two-sided)
    rng = np.random.default_rng(11)
    level, reps, n = 1 - 0.05 / 4, 400, 10

    def mean_diff(a, b, axis=-1):
        return np.mean(b, axis=axis) - np.mean(a, axis=axis)

    perm = boot = 0
    for r in range(reps):
        a, b = rng.lognormal(0, 1, n), rng.lognormal(0, 1, n)
        perm += stats.paired_mean_test(a, b) < 1 - level
        lo, hi = stats.bootstrap_ci((a, b), mean_diff, paired=True, level=level, resamples=1000, seed=r)
        boot += lo > 0 or hi < 0
    assert perm <= 12  # at most 3 %: the exact test's rate is 1.25 % (5 of 400 expected)
    assert boot > perm  # the interval it replaced finds more differences that are not there


@pytest.mark.parametrize("rule, infeasible_total", [("fitness", 1.0), ("feasibility_first", np.inf),
                                                    ("epsilon", np.inf)])
def test_an_infeasible_run_counts_as_infinite_under_a_rule_that_ranks_feasibility_first(rule, infeasible_total):
    # a problem whose fitness leaves its penalty out: run 0 of A is cheap but infeasible
    runs = _runs({"A": [1.0, 5.0, 6.0], "B": [4.0, 4.5, 5.5]})
    runs.loc[(runs["label"] == "A") & (runs["run"] == 0), "feasible"] = False
    runs["comparison"] = rule
    totals = stats.run_totals(runs)
    assert totals.loc[(totals["label"] == "A") & (totals["run"] == 0), "total"].item() == infeasible_total
    ranks = stats.friedman_test(totals).ranks
    # under the experiment's own rule the infeasible run loses its block; under fitness it wins it
    assert ranks["A"] == (pytest.approx(2.0) if rule != "fitness" else pytest.approx(5 / 3))


def test_the_runs_and_history_frames_carry_each_runs_comparison_rule(tmp_path):
    from conftest import small_experiment

    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment
    from mtjo_bench.framework.registry import get_host
    from mtjo_bench.framework.store import ResultStore

    host = get_host()
    run_experiment(resolve_experiment(small_experiment(runs=1, comparison="feasibility_first"), host=host),
                   tmp_path, executor=SerialExecutor(host=host))
    store = ResultStore(tmp_path)
    assert set(store.runs_frame()["comparison"]) == set(store.history_frame()["comparison"]) == {"feasibility_first"}


def _rule_history(rule: str) -> pd.DataFrame:
    """Two runs of one label, one agent, three iterations of 10 evaluations.  Run 0's best is
    infeasible (cheap, penalty left out of its fitness) until iteration 2; run 1 is feasible."""
    rows = []
    for run, records in enumerate([[(5.0, 0.3), (4.0, 0.1), (9.0, 0.0)], [(12.0, 0.0), (11.0, 0.0), (10.0, 0.0)]]):
        for it, (f, v) in enumerate(records):
            rows.append({"experiment": "e", "problem": "p", "position": 0, "label": "A", "run": run, "agent": 0,
                         "iteration": it, "evaluations": 10 * (it + 1), "best_fitness": f, "best_violation": v,
                         "comparison": rule})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("rule", ["fitness", "feasibility_first", "epsilon"])
def test_history_statistics_rank_an_infeasible_best_as_the_runs_rule_does(rule):
    history = _rule_history(rule)
    bands = stats.convergence_bands(history)
    at_20 = stats.best_at_evaluations(history, 20).set_index("run")["total"]
    if rule == "fitness":  # the penalised fitness is what the rule ranks
        assert bands["median"].tolist() == [8.5, 7.5, 9.5] and at_20.tolist() == [4.0, 11.0]
        assert bands["infinite"].tolist() == [0, 0, 0]
    else:  # an infeasible best so far is worse than any feasible one: infinite, as run_totals counts it
        assert bands["median"].tolist() == [np.inf, np.inf, 9.5] and at_20.tolist() == [np.inf, 11.0]
        assert bands["infinite"].tolist() == [1, 1, 0]
        # the best-so-far curve of a run never rises: 5 -> 4 -> 9 did under the penalised fitness
        ev = stats.convergence_bands(history[history["run"] == 0], axis="evaluations", grid_points=3)
        assert ev["median"].tolist() == [np.inf, np.inf, 9.0]


def test_a_reference_without_a_finished_run_is_replaced_and_the_replacement_said():
    runs = _runs({"A": [1.0, 2, 3, 4, 5, 6], "R": [1.0] * 6, "B": [2.0, 3, 4, 5, 6, 7]},
                 failed={"R": list(range(6))})
    w = stats.wilcoxon_table(runs, "R").set_index("other")
    assert set(w["reference"]) == {"A"}
    assert set(w["reference_note"]) == {"reference R has no finished run: compared against A instead"}
    r = stats.robust_summary(runs, "R", resamples=50)
    assert set(r["reference"]) == {"A"} and set(r["reference_note"]) == set(w["reference_note"])
    assert stats.case_reference(["A", "B"], ["A", "B"], "B") == ("B", "")
    assert stats.case_reference(["A", "B"], ["B"]) == (
        "B", "first label (the default reference) A has no finished run: compared against B instead")


def test_a_label_whose_every_run_failed_is_listed_not_tested_and_left_out_of_holm():
    runs = _runs({"A": [1.0, 2, 3, 4, 5, 6], "Dead": [1.0] * 6, "B": [2.0, 3, 4, 5, 6, 7]},
                 failed={"Dead": list(range(6))})
    w = stats.wilcoxon_table(runs, "A").set_index("other")
    assert list(w.index) == ["Dead", "B"]
    assert w.at["Dead", "outcome"] == stats.NO_FINISHED_RUN and math.isnan(w.at["Dead", "p"])
    assert w.at["Dead", "dropped"] == 6 and not w.at["Dead", "disagree"]
    assert w.at["B", "p_holm"] == pytest.approx(w.at["B", "p"])  # a family of one test
    r = stats.robust_summary(runs, "A", resamples=50).set_index("label")
    assert r.at["Dead", "runs"] == 0 and r.at["Dead", "pairs"] == 0


def test_a_test_whose_every_pair_is_tied_is_all_pairs_tied_not_too_few_pairs():
    runs = _runs({"A": [1.0, 2, 3, 4, 5, 6], "B": [1.0, 2, 3, 4, 5, 6], "C": [2.0, 3, 4, 5, 6, 7]})
    w = stats.wilcoxon_table(runs, "A").set_index("other")
    assert w.at["B", "outcome"] == stats.ALL_TIED and w.at["B", "zeros"] == 6
    assert w.at["C", "outcome"] == "too few pairs"  # 6 pairs, Holm over 2: 2 x 2 / 64 = 0.0625
    one = stats.wilcoxon_table(_runs({"A": [1.0], "B": [2.0], "C": [3.0]}), "A")
    assert set(one["outcome"]) == {"too few pairs"}


@pytest.mark.parametrize("rule, agent_mean, agent_inf", [("feasibility_first", 2.0, 1), ("epsilon", 2.0, 1),
                                                         ("fitness", 4.0, 0)])
def test_an_agents_infeasible_best_counts_as_the_total_does(rule, agent_mean, agent_inf):
    # under feasibility first the per-agent rows averaged penalised costs the total counted as infinite
    rows = []
    for r, (f1, ok1, f2) in enumerate([(1.0, True, 2.0), (3.0, True, 4.0), (8.0, False, 6.0)]):
        for a, (f, ok) in enumerate(((f1, ok1), (f2, True))):
            rows.append({"experiment": "e", "problem": "p", "position": 0, "label": "A", "run": r, "status": "ok",
                         "agent": a, "agent_name": f"UAV-{a + 1}", "fitness": f, "feasible": ok, "comparison": rule,
                         "total_evaluations": 10, "wall_time": 0.1})
    d = stats.describe_costs(pd.DataFrame(rows)).set_index("agent_name")
    assert d.at["UAV-1", "mean"] == pytest.approx(agent_mean) and d.at["UAV-1", "infinite"] == agent_inf
    assert d.at["UAV-2", "mean"] == pytest.approx(4.0) and d.at["UAV-2", "infinite"] == 0
    assert d.at["total", "infinite"] == agent_inf  # the run with the infeasible agent


def test_the_best_of_runs_all_infeasible_under_feasibility_first_is_the_least_violating():
    # every total is infinite under the rule: the best run was the lowest run index, whatever it violated
    runs = _runs({"PSO": [84296.1, 81602.6, 90000.0]}).assign(
        feasible=False, violation=[13.158, 13.033, 13.033], comparison="feasibility_first")
    totals = stats.run_totals(runs)
    assert np.isinf(totals["total"]).all()
    best = stats.best_runs(totals).iloc[0]
    assert best["run"] == 1 and best["violation"] == 13.033 and best["cost"] == 81602.6
    # a feasible run still comes first, and under the fitness rule the (penalised) total decides
    assert stats.best_runs(stats.run_totals(runs.assign(feasible=[False, False, True]))).iloc[0]["run"] == 2
    fit = stats.run_totals(runs.assign(comparison="fitness"))
    assert stats.best_runs(fit).iloc[0]["run"] == 1 and np.isfinite(fit["total"]).all()


def test_robust_summary_of_costs_near_the_float_limit_does_not_overflow():
    # 16 totals around 8e307: the mean's interval was n/a (every resample's sum overflowed) and the paired
    # mean difference printed -inf although every pair was finite
    rng = np.random.default_rng(5)
    ref = 6e307 + rng.random(16) * 4e307
    other = ref * rng.uniform(0.05, 0.3, 16)
    r = stats.robust_summary(_runs({"R": list(ref), "O": list(other)}), "R", resamples=400).set_index("label")
    # the same numbers as on the values / 1e300, scaled back
    small = stats.robust_summary(_runs({"R": list(ref / 1e300), "O": list(other / 1e300)}), "R",
                                 resamples=400).set_index("label")
    for col in ("mean", "mean_lo", "mean_hi", "diff_mean", "diff_lo", "diff_hi"):
        for lab in ("R", "O"):
            want = small.at[lab, col] * 1e300
            got = r.at[lab, col]
            assert (np.isnan(got) and np.isnan(want)) or got == pytest.approx(want, rel=1e-12), (lab, col, got, want)
    assert np.isfinite(r.at["R", "mean_lo"]) and r.at["O", "diff_mean"] < 0 and np.isfinite(r.at["O", "diff_lo"])


def test_the_median_of_two_costs_near_the_float_limit_is_finite():
    # 6.098e307 and 1.224e308 averaged to inf in the run summary and the report's statistics table
    assert stats.median_of([6.098e307, 1.224e308]) == pytest.approx(9.169e307, rel=1e-4)
    assert stats.median_of([1.0, 2.0, np.inf, np.nan]) == 2.0 and np.isnan(stats.median_of([np.nan]))
    assert stats.median_of([1.0, 4.0]) == float(np.median([1.0, 4.0]))  # the same numbers below the scale
    s = stats.summary_table(_runs({"A": [6.098e307, 1.224e308]})).iloc[0]
    assert np.isfinite(s["median"]) and s["median"] == pytest.approx(9.169e307, rel=1e-4)
