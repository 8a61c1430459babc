"""Decision rules: every verdict path of every claim kind, on constructed paired samples."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework import verdicts as V

RULE = V.DecisionRule(alpha=0.05, margin=0.1, resamples=500, seed=1)


def _pairs(shift: float, n: int = 30, spread: float = 1.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(100.0, spread, n)
    return x, x + shift + rng.normal(0.0, 0.05 * spread, n)


def test_a_clear_gain_is_reproduced():
    x, y = _pairs(+1.0)  # y costs more: "x costs less than y"
    (r,) = V.better_family([(x, y)], RULE)
    assert r["p_holm"] < 0.05 and r["a12"] > 0.5 and r["verdict"] == "reproduced"


def test_a_clear_loss_is_contradicted():
    x, y = _pairs(-1.0)
    (r,) = V.better_family([(x, y)], RULE)
    assert r["p_holm"] < 0.05 and r["a12"] < 0.5 and r["verdict"] == "contradicted"


def test_equivalent_samples_contradict_a_claimed_gain():
    # many runs, no shift: the A12 interval sits inside [0.4, 0.6]
    rng = np.random.default_rng(2)
    x, y = rng.normal(0, 1, 400), rng.normal(0, 1, 400)
    (r,) = V.better_family([(x, y)], RULE)
    assert r["p_holm"] >= 0.05 and 0.4 <= r["a12_lo"] and r["a12_hi"] <= 0.6
    assert r["verdict"] == "contradicted"
    assert V.judge_same(r["p_holm"], r["a12"], (r["a12_lo"], r["a12_hi"]), RULE) == "reproduced"


def test_too_few_runs_are_inconclusive():
    rng = np.random.default_rng(4)
    x, y = rng.normal(0, 1, 20), rng.normal(0.2, 1, 20)  # enough pairs, too little signal
    (r,) = V.better_family([(x, y)], RULE)
    assert r["p_holm"] >= 0.05 and r["a12_hi"] - r["a12_lo"] > 0.2 and r["verdict"] == "inconclusive"
    assert V.judge_same(r["p_holm"], r["a12"], (r["a12_lo"], r["a12_hi"]), RULE) == "inconclusive"


def test_holm_runs_over_the_family():
    fam = V.better_family([_pairs(0.02, n=10, seed=s) for s in range(3)], RULE)
    raw = [r["p"] for r in fam]
    assert [r["p_holm"] for r in fam] == pytest.approx(list(np.minimum(1, np.maximum.accumulate(
        np.array(sorted(raw)) * np.array([3, 2, 1])))[np.argsort(np.argsort(raw))]))


def test_judge_same_contradicted_by_a_large_significant_difference():
    assert V.judge_same(0.001, 0.9, (0.8, 0.97), RULE) == "contradicted"
    assert V.judge_same(0.001, 0.55, (0.52, 0.58), RULE) == "reproduced"  # significant but negligible


def test_too_few_pairs_are_inconclusive_whatever_the_numbers():
    x, y = _pairs(+1.0, n=9)  # every pair favours x: signed-rank p = 2/512 < 0.05
    (r,) = V.better_family([(x, y)], RULE)
    assert r["p_holm"] < 0.05 and r["verdict"] == "inconclusive"
    assert V.judge_interval((0.5, 2.0), 9, RULE) == "inconclusive"
    assert V.judge_interval((0.5, 2.0), 10, RULE) == "reproduced"


def test_interval_verdicts():
    assert V.judge_interval((0.5, 2.0)) == "reproduced"
    assert V.judge_interval((-2.0, -0.1)) == "contradicted"
    assert V.judge_interval((-1.0, 1.0)) == "inconclusive"
    assert V.judge_interval((float("nan"), float("nan"))) == "inconclusive"


def test_the_rule_is_stated_with_its_numbers():
    text = " ".join(RULE.describe())
    assert "p < 0.05" in text and "[0.4, 0.6]" in text and "90 %" in text and "500 resamples" in text
    assert "fewer than 10 paired runs" in text


@pytest.mark.parametrize("kw, match", [({"alpha": 0.0}, "alpha"), ({"margin": 0.5}, "margin"),
                                       ({"resamples": 10}, "resamples"), ({"min_pairs": 1}, "min_pairs")])
def test_bad_rules_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        V.DecisionRule(**kw)


def test_a_significant_test_whose_pairs_and_a12_disagree_decides_nothing():
    # A lower than B in 19 of 20 pairs (signed-rank p about 2e-4), yet A12 = 0.4875: one huge
    # pair of B is lower than most of A's runs. The ranks of the differences favour A, A12 favours B.
    x = np.arange(10.0, 201.0, 10.0)
    y = x + 1.0
    y[-1] = 55.0
    (r,) = V.better_family([(x, y)], RULE)
    assert r["p_holm"] < 0.05 and r["a12"] < 0.5 and r["direction"] == -1
    assert r["verdict"] == "inconclusive"  # was "contradicted": the direction came from A12 alone
    assert V.judge_better(0.01, 0.7, (0.6, 0.8), RULE, direction=1) == "inconclusive"
    assert V.judge_better(0.01, 0.7, (0.6, 0.8), RULE, direction=-1) == "reproduced"
