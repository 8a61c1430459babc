"""How often the paper reporter's mean and standard-deviation rules find a difference that is not there.

    nice -n 10 python tools/claims_calibration.py --reps 1000 > calibration.md

Each case draws two paired samples of n runs whose two distributions have the same mean
and the same standard deviation (the null of both claims), and applies, at the claims'
family level 1 - alpha/m, the rules of ``plugins/reporters/claims.py``: the percentile
bootstrap interval of the mean difference (the rule the mean claims used before), the
paired permutation test of the mean (the rule they use now) and the percentile bootstrap
interval of the standard-deviation difference (the rule the standard-deviation claims
use).  A rule keeps its level when its rate is at most ``alpha/m``.  The numbers are
quoted in docs/reports.md; rerun this to check them.
"""

from __future__ import annotations

import argparse

import numpy as np

from mtjo_bench.framework import stats

#: lognormal(0, 1): its mean and standard deviation, given to the normal case beside it
LOGNORMAL_MEAN = float(np.exp(0.5))
LOGNORMAL_STD = float(np.sqrt((np.e - 1.0) * np.e))

CASES = {
    "both normal": lambda rng, n: (rng.normal(0.0, 1.0, n), rng.normal(0.0, 1.0, n)),
    "both lognormal": lambda rng, n: (rng.lognormal(0.0, 1.0, n), rng.lognormal(0.0, 1.0, n)),
    "lognormal against normal (same mean and std)": lambda rng, n: (
        rng.lognormal(0.0, 1.0, n), rng.normal(LOGNORMAL_MEAN, LOGNORMAL_STD, n)),
}


def _mean_diff(a, b, axis=-1):
    return np.mean(b, axis=axis) - np.mean(a, axis=axis)


def _std_diff(a, b, axis=-1):
    return np.std(b, axis=axis, ddof=1) - np.std(a, axis=axis, ddof=1)


def rates(case: str, n: int, reps: int, level: float, resamples: int, seed: int) -> tuple[float, float, float]:
    """Share of ``reps`` null samples in which each rule finds a difference."""
    rng = np.random.default_rng([seed, n, list(CASES).index(case)])
    found = np.zeros(3)
    for r in range(reps):
        a, b = CASES[case](rng, n)
        lo, hi = stats.bootstrap_ci((a, b), _mean_diff, paired=True, level=level, resamples=resamples, seed=r)
        found[0] += lo > 0 or hi < 0
        found[1] += stats.paired_mean_test(a, b, seed=r) < 1 - level
        lo, hi = stats.bootstrap_ci((a, b), _std_diff, paired=True, level=level, resamples=resamples, seed=r)
        found[2] += lo > 0 or hi < 0
    return tuple(float(v) for v in found / reps)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=1000, help="null samples per case and size (default 1000)")
    ap.add_argument("--sizes", default="10,20,30,100", help="paired runs per sample (default 10,20,30,100)")
    ap.add_argument("--alpha", type=float, default=0.05)
    ap.add_argument("--m", type=int, default=4, help="claims in the Bonferroni family (default 4)")
    ap.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples (the rule's default 2000)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    level = 1.0 - args.alpha / args.m
    print(f"Null samples: {args.reps} per row; level 1 - {args.alpha:g}/{args.m} "
          f"(a rule keeping it finds a difference in at most {100 * (1 - level):.3g} %).\n")
    print("| distributions | pairs | mean: percentile interval | mean: permutation test | std: percentile interval |")
    print("|---|---|---|---|---|")
    for case in CASES:
        for n in (int(s) for s in args.sizes.split(",")):
            r = rates(case, n, args.reps, level, args.resamples, args.seed)
            print(f"| {case} | {n} | " + " | ".join(f"{100 * v:.1f} %" for v in r) + " |", flush=True)


if __name__ == "__main__":
    main()
