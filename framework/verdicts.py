"""Decision rules: from paired per-run costs to *reproduced*, *contradicted* or *inconclusive*.

A claim is judged by a rule fixed before the numbers are looked at
(:class:`DecisionRule`, whose :meth:`~DecisionRule.describe` text a report prints
ahead of its verdicts).  Three kinds of claim:

* **"A costs less than B"** (:func:`judge_better`): *reproduced* when the two-sided
  Wilcoxon signed-rank test on the runs paired by common random numbers, Holm-corrected
  over the claim's family, has p < alpha and both A12 and the paired differences favour
  A; *contradicted* when it is significant the other way (both pointing to B), or when
  the interval of A12 lies inside the equivalence
  margin ``0.5 +/- margin`` (no practically relevant difference, so A is not better);
  *inconclusive* otherwise.
* **"A and B do not differ"** (:func:`judge_same`): *reproduced* when the A12 interval
  lies inside the margin; *contradicted* when the test is significant and the A12
  point estimate is outside the margin; *inconclusive* otherwise.  "No significant
  difference" alone is never read as "no difference".
* **"A's mean is lower than B's"** (:func:`judge_mean`): the paired permutation test
  of the mean difference (:func:`stats.paired_mean_test`), Bonferroni over the claim's
  family: *reproduced* when p < alpha / m and B's mean is the higher, *contradicted*
  when p < alpha / m and A's is, *inconclusive* otherwise.
* **"A's standard deviation is lower than B's"**, a statistic without an exact test
  (:func:`judge_interval`): *reproduced* when the bootstrap interval of (B's - A's)
  lies above 0, *contradicted* when it lies below 0, *inconclusive* when it contains 0.

The A12 interval is a percentile bootstrap interval at level ``1 - 2 alpha`` (the
interval form of two one-sided tests at alpha); difference intervals are at
``1 - alpha / m`` for a family of m claims (Bonferroni).

The mean claims were judged by a percentile interval too, until its error was measured
under the null (``tools/claims_calibration.py``; figures in docs/reports.md): on skewed
costs it finds a difference several times more often than its level says, while the
permutation test's rate is the nominal one by construction.  The standard deviation has
no such test (a permutation test of it rejects far too often as soon as the two
distributions differ in shape), so it keeps the interval, and the rule text says how
weak that is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import stats

__all__ = ["DecisionRule", "VERDICTS", "judge_better", "judge_same", "judge_mean", "judge_interval", "better_family"]

#: the three verdicts, in the order reports count them
VERDICTS = ("reproduced", "contradicted", "inconclusive")


@dataclass(frozen=True, kw_only=True)
class DecisionRule:
    """The stated rule: significance level, equivalence margin on A12, bootstrap settings."""

    alpha: float = 0.05
    margin: float = 0.10
    resamples: int = 2000
    seed: int = 0
    #: fewer paired runs than this make a claim inconclusive whatever the numbers (a percentile
    #: bootstrap of a handful of runs is far too narrow)
    min_pairs: int = 10
    #: random sign patterns of the mean claims' permutation test (all of them up to 16 pairs)
    permutations: int = 20_000

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha < 0.5:
            raise ValueError(f"alpha must be in (0, 0.5), got {self.alpha}")
        if not 0.0 < self.margin < 0.5:
            raise ValueError(f"margin must be in (0, 0.5), got {self.margin}")
        if self.resamples < 100:
            raise ValueError(f"resamples must be at least 100, got {self.resamples}")
        if self.min_pairs < 2:
            raise ValueError(f"min_pairs must be at least 2, got {self.min_pairs}")
        if self.permutations < 1000:
            raise ValueError(f"permutations must be at least 1000, got {self.permutations}")

    @property
    def equivalence_level(self) -> float:
        return 1.0 - 2.0 * self.alpha

    def describe(self) -> list[str]:
        """The rule in words, one item per claim kind (printed before any verdict)."""
        a, m = self.alpha, self.margin
        lo, hi = 0.5 - m, 0.5 + m
        lvl = f"{100 * self.equivalence_level:g} %"
        return [
            f"'A costs less than B': reproduced if the two-sided Wilcoxon signed-rank test of the per-run total "
            f"costs, paired by run (common random numbers), Holm-corrected over the claim's family, gives "
            f"p < {a:g}, A12 (the probability that a run of A costs less than one of B) is above 0.5 and the paired "
            f"differences favour A (their signed-rank sum T+ of A - B below its null mean n(n+1)/4); contradicted "
            f"if it gives p < {a:g} with A12 below 0.5 and the pairs favouring B, or if the {lvl} bootstrap "
            f"interval of A12 lies inside [{lo:g}, {hi:g}] (equivalent: no practically relevant difference); "
            "inconclusive otherwise (a significant test whose pairs and A12 point different ways included).",
            f"'A and B do not differ': reproduced if the {lvl} bootstrap interval of A12 lies inside "
            f"[{lo:g}, {hi:g}]; contradicted if the Holm-corrected test gives p < {a:g} and A12 lies outside that "
            "margin; inconclusive otherwise. A non-significant test alone never counts as 'no difference'.",
            f"'A's mean cost is lower than B's': reproduced if the two-sided paired permutation test of the mean "
            f"difference (each pair's two runs exchangeable under the null: every sign pattern of the differences, "
            f"or {self.permutations} random ones above 16 pairs) gives p < {a:g}/m for a family of m such claims and "
            f"B's mean is the higher; contradicted if p < {a:g}/m and A's mean is the higher; inconclusive otherwise.",
            f"'A's standard deviation is lower than B's': reproduced if the paired percentile bootstrap "
            f"interval of B's minus A's, at level 1 - {a:g}/m for a family of m such claims, lies above 0; "
            "contradicted if it lies below 0; inconclusive if it contains 0. No exact test exists for it, and this "
            "interval is too narrow on skewed costs at these run counts (it finds a difference between two samples "
            "of one distribution several times more often than its level says; measured in docs/reports.md): a "
            "standard-deviation verdict is weaker evidence than the others.",
            f"Bootstrap: percentile method, {self.resamples} resamples from a numpy Generator seeded with "
            f"{self.seed}, drawn as scipy.stats.bootstrap draws them (the same intervals).",
            f"A claim with fewer than {self.min_pairs} paired runs is inconclusive whatever its numbers.",
            "A claim the paper does not make (a comparison it found not significant) is listed with our outcome "
            "and not counted.",
        ]


def judge_better(p_holm: float, a12: float, a12_interval: tuple[float, float], rule: DecisionRule,
                 direction: int | None = None) -> str:
    """Verdict on "A costs less than B"; ``a12`` = A12(B, A) (> 0.5 favours A); ``direction``
    the side the paired test's differences favour (-1: A, +1: B; :func:`stats.paired_direction`),
    which must agree with A12 for a significant test to decide."""
    if p_holm < rule.alpha:
        if a12 > 0.5 and direction in (None, -1):
            return "reproduced"
        if a12 < 0.5 and direction in (None, 1):
            return "contradicted"
        return "inconclusive"
    if _inside(a12_interval, rule.margin):
        return "contradicted"
    return "inconclusive"


def judge_same(p_holm: float, a12: float, a12_interval: tuple[float, float], rule: DecisionRule) -> str:
    """Verdict on "A and B do not differ"."""
    if _inside(a12_interval, rule.margin):
        return "reproduced"
    if p_holm < rule.alpha and abs(a12 - 0.5) > rule.margin:
        return "contradicted"
    return "inconclusive"


def judge_mean(p: float, difference: float, m: int, n: int | None = None, rule: DecisionRule | None = None) -> str:
    """Verdict on "A's mean is lower than B's" from the permutation p of the paired mean
    ``difference`` (B's - A's) over ``n`` pairs, in a Bonferroni family of ``m`` claims."""
    rule = rule if rule is not None else DecisionRule()
    if n is not None and n < rule.min_pairs:
        return "inconclusive"
    if not (np.isfinite(p) and np.isfinite(difference)) or p >= rule.alpha / max(1, int(m)):
        return "inconclusive"
    return "reproduced" if difference > 0 else "contradicted" if difference < 0 else "inconclusive"


def judge_interval(interval: tuple[float, float], n: int | None = None, rule: DecisionRule | None = None) -> str:
    """Verdict on "A's statistic is lower than B's" from the interval of (B's - A's) over ``n`` pairs
    (inconclusive below ``rule.min_pairs``)."""
    lo, hi = interval
    if n is not None and rule is not None and n < rule.min_pairs:
        return "inconclusive"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "inconclusive"
    return "reproduced" if lo > 0 else "contradicted" if hi < 0 else "inconclusive"


def _inside(interval: tuple[float, float], margin: float) -> bool:
    lo, hi = interval
    return bool(np.isfinite(lo) and np.isfinite(hi) and 0.5 - margin <= lo and hi <= 0.5 + margin)


def better_family(pairs: Sequence[tuple[np.ndarray, np.ndarray]], rule: DecisionRule) -> list[dict[str, object]]:
    """Judge a family of "x costs less than y" claims, one per ``(x, y)`` of paired per-run totals.

    Holm runs over the family.  Each result holds n (pairs), p, p_holm, a12
    (= A12(y, x)), a12_lo, a12_hi and verdict.
    """
    out: list[dict[str, object]] = []
    for x, y in pairs:
        x, y = np.asarray(x, float), np.asarray(y, float)
        if x.size == 0:
            out.append({"n": 0, "p": np.nan, "a12": np.nan, "a12_lo": np.nan, "a12_hi": np.nan})
            continue
        res = stats.signed_rank_test(x, y)
        a = stats.vargha_delaney_a12(y, x)
        lo, hi = stats.a12_ci(y, x, level=rule.equivalence_level, resamples=rule.resamples, seed=rule.seed)
        out.append({"n": int(x.size), "p": res.pvalue, "a12": a, "a12_lo": lo, "a12_hi": hi,
                    "direction": stats.paired_direction(res)})
    adj = stats.holm([float(r["p"]) for r in out])
    for r, ph in zip(out, adj):
        r["p_holm"] = float(ph)
        r["verdict"] = ("inconclusive" if r["n"] < rule.min_pairs else
                        judge_better(float(ph), float(r["a12"]), (float(r["a12_lo"]), float(r["a12_hi"])), rule,
                                     r.get("direction")))
    return out
