"""Statistics of stored results: pure functions of the store's DataFrames.

Inputs are :meth:`ResultStore.runs_frame` (one row per run and agent) and
:meth:`ResultStore.history_frame` (one row per run, agent and iteration).  Nothing
here reads files, draws or formats; the reporters do that.

Infinite costs (an infeasible or unscorable run) are data, never noise:

* descriptive statistics (mean, std, min, median, max) use the finite values only
  and report ``infinite`` (and ``feasible``) counts next to them;
* rank-based statistics (Wilcoxon, Friedman, A12) rank an infinite cost worse than
  every finite one and equal to another infinite one; a difference with an infinite
  side has the largest absolute rank, two infinite sides are a zero difference;
* failed runs (``status != "ok"``, NaN costs) are left out and counted separately;
  a pair or block with a failed run is dropped, and the number dropped is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Hashable, Iterable, Sequence

import numpy as np
import pandas as pd
from scipy import stats

__all__ = [
    "CASE", "finite_mean_std", "run_totals", "summary_table", "describe_costs", "signed_rank_test", "WilcoxonResult",
    "paired_direction", "first_alike",
    "holm", "wilcoxon_table", "vargha_delaney_a12", "a12_magnitude", "friedman_test",
    "FriedmanResult", "critical_difference", "convergence_bands", "pick_reference", "best_runs", "block_ranks",
    "rank_sum_test", "paired_mean_test", "bootstrap_ci", "a12_ci", "robust_summary", "paired_samples", "base_budget",
    "best_at_evaluations", "ranked_fitness", "case_reference", "NO_FINISHED_RUN", "ALL_TIED", "pair_outcome", "holm_floor",
]

#: columns that identify one comparison case (a problem inside an experiment)
CASE = ["experiment", "problem"]


# ------------------------------------------------------------------ descriptive
#: comparison rules under which any feasible result beats every infeasible one
FEASIBILITY_FIRST_RULES = frozenset({"feasibility_first", "epsilon"})


def run_totals(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per successful run: ``total`` = sum of the agents' costs (inf if any is inf).

    A run under a rule that ranks feasibility first (``comparison`` in
    :data:`FEASIBILITY_FIRST_RULES`; the epsilon rule's level ends at 0) that ends
    infeasible has ``total = inf``: under its own experiment's rule it lost to every
    feasible run whatever its cost, so every statistic ranks it with the infinite ones
    (and no mean includes it).  Columns: experiment, problem, position, label, run,
    total, feasible, evaluations, wall_time, violation (summed over the agents) and cost (the
    total before that rule).  Failed runs are not included (see
    :func:`summary_table`).
    """
    ok = runs[runs["status"] == "ok"]
    keys = ["experiment", "problem", "position", "label", "run"]
    # the groups in order of first appearance (pandas' groupby(sort=False), as one integer code
    # per row): a report calls this some hundred times, and a groupby costs ~50 ms each time
    group = np.zeros(len(ok), dtype=np.int64)
    for k in keys:  # refactorised after each key, so the combined code stays below the row count
        col, levels = pd.factorize(ok[k], use_na_sentinel=False)
        group, _ = pd.factorize(group * max(len(levels), 1) + col)
    _, first = np.unique(group, return_index=True)  # group g first appears at row first[g]
    n = len(first)
    fitness = ok["fitness"].to_numpy(float)
    wall = ok["wall_time"].to_numpy(float)
    known = np.flatnonzero(~np.isnan(wall))  # "first" is the first known value of the run
    with_value, at = np.unique(group[known], return_index=True)
    wall_first = np.full(n, np.nan)
    wall_first[with_value] = wall[known[at]]
    cols = {k: ok[k].array.take(first) for k in keys}  # the key columns keep their dtypes
    # the agents' costs summed in row order (agent order), NaN skipped: inf stays inf.  pandas'
    # groupby sum can differ from this in the last bit (its own summation order)
    cols["total"] = np.bincount(group, weights=np.where(np.isnan(fitness), 0.0, fitness), minlength=n).astype(float)
    cols["feasible"] = np.bincount(group, weights=~ok["feasible"].to_numpy(bool), minlength=n) == 0
    cost = cols["total"]
    if "comparison" in ok.columns:
        cols["total"] = _ranked(cols["total"], ok["comparison"].to_numpy()[first], ~cols["feasible"])
    cols["evaluations"] = ok["total_evaluations"].to_numpy()[first]
    cols["wall_time"] = wall_first
    # the agents' violations summed and the total before the rule made an infeasible one infinite: what
    # tells the best of runs that are all infeasible under a feasibility-first rule (best_runs)
    if "violation" in ok.columns:
        viol = ok["violation"].to_numpy(float)
        cols["violation"] = np.bincount(group, weights=np.where(np.isnan(viol), np.inf, viol), minlength=n)
    else:
        cols["violation"] = np.zeros(n)
    cols["cost"] = cost
    return pd.DataFrame(cols)


def overflow_scale(*samples: np.ndarray) -> float:
    """What finite ``samples`` are divided by before a sum, a square or a difference, and the
    result multiplied by after: their largest magnitude where it exceeds 1e150 (a penalty of
    1e308 overflows a plain sum of two), else 1 (the same numbers as without it)."""
    big = max((float(np.max(np.abs(v))) for v in samples if np.size(v)), default=0.0)
    return big if big > 1e150 else 1.0


def median_of(values) -> float:
    """``np.median`` of ``values`` (inf counts as a value, NaN none), computed on the values over
    :func:`overflow_scale` of the finite ones and scaled back: the two middle values of 6e307 and
    1.2e308 averaged to inf.  NaN for no value."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[~np.isnan(v)]
    if not v.size:
        return float("nan")
    k = overflow_scale(v[np.isfinite(v)])
    return float(np.median(v / k)) * k if k != 1.0 else float(np.median(v))


def finite_mean_std(values) -> tuple[float, float]:
    """Mean and sample standard deviation (``ddof=1``) of the finite entries of ``values``.

    The one rule of every table and figure: non-finite entries (``inf`` of penalised
    runs, NaN) are left out, and counted where a table shows them; with no finite
    entry the mean is NaN, with fewer than two the standard deviation is NaN (not
    defined; never 0).  A caller that ranks means says itself how NaN ranks.
    """
    v = np.asarray(values, dtype=float).ravel()
    fin = v[np.isfinite(v)]
    scale = overflow_scale(fin)
    x = fin / scale if scale != 1.0 else fin
    mean = float(x.mean()) * scale if fin.size else float("nan")
    std = float(x.std(ddof=1)) * scale if fin.size > 1 else float("nan")
    return mean, std


def _finite_stats(values: pd.Series) -> dict[str, float | int]:
    v = values.to_numpy(dtype=float)
    fin = v[np.isfinite(v)]
    nan = float("nan")
    mean, std = finite_mean_std(v)
    return {
        "n": int(v.size), "infinite": int(np.isinf(v).sum()),
        "mean": mean,
        "std": std,
        "min": float(fin.min()) if fin.size else nan,
        "median": median_of(fin),
        "max": float(fin.max()) if fin.size else nan,
    }


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (experiment, problem, label): runs, failures, infeasible runs, and statistics
    of the finite total costs (infinite ones are counted, never averaged)."""
    totals = run_totals(runs)
    failed = runs[runs["status"] != "ok"].groupby(["experiment", "problem", "label"]).size()
    rows = []
    # every label, including one whose every run failed (it shows runs = 0 and its failures)
    # in the experiment's own order (problems, then algorithms, as in the file)
    for (exp, _pos, prob, label), _ in runs.groupby(["experiment", "position", "problem", "label"], sort=True):
        grp = totals[(totals["experiment"] == exp) & (totals["problem"] == prob) & (totals["label"] == label)]
        st = _finite_stats(grp["total"])
        rows.append({
            "experiment": exp, "problem": prob, "label": label, "runs": st.pop("n"),
            "failed": int(failed.get((exp, prob, label), 0)), "feasible": int(grp["feasible"].sum()),
            **st, "evaluations": grp["evaluations"].mean() if len(grp) else np.nan,
            "wall_time_s": grp["wall_time"].mean() if len(grp) else np.nan,
        })
    return pd.DataFrame(rows)


def describe_costs(runs: pd.DataFrame) -> pd.DataFrame:
    """Per case, label and agent (plus ``agent_name = "total"``, the sum over agents).

    Columns: experiment, problem, position, label, agent, agent_name, n, feasible,
    infinite, mean, std, min, median, max.  ``agent = -1`` is the per-run total.
    Statistics are of finite values; ``infinite`` counts the rest.  Under a rule that ranks
    feasibility first an agent whose best is infeasible counts as infinite, as the run's total
    does (:func:`run_totals`), not by its penalised fitness.
    """
    ok = runs[runs["status"] == "ok"]
    ok = ok.assign(fitness=ranked_fitness(ok))
    rows = []
    keys = ["experiment", "problem", "position", "label"]
    for k, grp in ok.groupby(keys + ["agent", "agent_name"], sort=True):
        rows.append({**dict(zip(keys + ["agent", "agent_name"], k)), "feasible": int(grp["feasible"].sum()),
                     **_finite_stats(grp["fitness"])})
    for k, grp in run_totals(runs).groupby(keys, sort=True):
        rows.append({**dict(zip(keys, k)), "agent": -1, "agent_name": "total",
                     "feasible": int(grp["feasible"].sum()), **_finite_stats(grp["total"])})
    cols = keys + ["agent", "agent_name", "n", "feasible", "infinite", "mean", "std", "min", "median", "max"]
    out = pd.DataFrame(rows, columns=cols)
    return out.sort_values(keys + ["agent"], key=lambda s: s.where(s != -1, 10**9) if s.name == "agent" else s,
                           kind="stable").reset_index(drop=True)


def pick_reference(labels: Sequence[str], reference: str | None = None) -> str:
    """The reference label: ``reference`` if given (must exist), else the first label."""
    labels = list(labels)
    if not labels:
        raise ValueError("no algorithm labels to choose a reference from")
    if reference is not None:
        if reference not in labels:
            raise ValueError(f"reference algorithm {reference!r} is not among the labels {labels}")
        return reference
    return labels[0]


#: the outcome of a comparison with a label none of whose runs finished
NO_FINISHED_RUN = "no finished run: not tested"
#: the outcome of a signed-rank test whose every pair is tied (every difference 0: nothing to rank)
ALL_TIED = "all pairs tied"
#: the rank-sum test's outcome where its family cannot reach alpha with so few runs (its "too few pairs")
TOO_FEW_RUNS = "too few runs"


def case_reference(labels: Sequence[str], finished: Iterable[str], reference: str | None = None) -> tuple[str, str]:
    """The reference of one case and, when it is not the one asked for, why.

    ``labels`` are the case's labels in the experiment's order (failed ones included),
    ``finished`` those with at least one finished run.  The reference is ``reference``
    (else the first label) when it has a finished run; otherwise the first label that
    has one, and the second value says so ("reference X has no finished run: compared
    against Y instead"); it is empty when nothing was replaced.
    """
    labels, done = list(labels), set(finished)
    usable = [lab for lab in labels if lab in done]
    if not usable:
        raise ValueError(f"no label of {labels} has a finished run to serve as the reference")
    wanted = reference if reference is not None else labels[0]
    if wanted in done:
        return wanted, ""
    why = "has no finished run" if wanted in labels else "is not among the labels"
    what = "reference" if reference is not None else "first label (the default reference)"
    return usable[0], f"{what} {wanted} {why}: compared against {usable[0]} instead"


def _case_labels(runs: pd.DataFrame) -> list[str]:
    """One case's labels in the experiment's order, those without a finished run included."""
    return list(dict.fromkeys(runs.sort_values("position", kind="stable")["label"]))


def best_runs(totals: pd.DataFrame) -> pd.DataFrame:
    """Per case and label, the best run of :func:`run_totals` rows: feasible runs first,
    then the lowest total cost; among runs that tie there (every run infeasible under a rule that
    ranks feasibility first makes every total infinite) the least violation, then the lowest cost
    before that rule, then the lowest run index."""
    keys = ["_inf", "total"] + [k for k in ("violation", "cost") if k in totals.columns] + ["run"]
    t = totals.assign(_inf=~totals["feasible"].astype(bool)).sort_values(keys, kind="stable")
    return t.groupby(["experiment", "problem", "label"], sort=False).head(1).drop(columns="_inf").reset_index(drop=True)


# ------------------------------------------------------------------ ranks
def _rank_abs(d: np.ndarray) -> np.ndarray:
    """Average ranks of |d|; ``inf`` ranks above every finite value, ties share ranks."""
    return stats.rankdata(np.abs(d), method="average")


def _differences(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x - y with the infinite rule: inf - inf = 0 (a tie), inf - finite = +inf."""
    both = np.isinf(x) & np.isinf(y) & (np.sign(x) == np.sign(y))
    with np.errstate(invalid="ignore"):
        d = x - y
    d[both] = 0.0
    return d


def _signed_rank_null(twice_ranks: np.ndarray) -> np.ndarray:
    """Exact null distribution of 2*T+ under random signs: counts for each integer sum."""
    total = int(twice_ranks.sum())
    dist = np.zeros(total + 1, dtype=float)
    dist[0] = 1.0
    for r in twice_ranks.astype(int):
        dist[r:] = dist[r:] + dist[:-r].copy()
    return dist / dist.sum()


@dataclass(frozen=True)
class WilcoxonResult:
    """Outcome of :func:`signed_rank_test`.

    ``statistic`` is T+ (sum of ranks of positive differences x - y), ``n`` the
    number of non-zero differences used, ``zeros`` the zero differences dropped,
    ``method`` ``"exact"`` or ``"normal"``.
    """

    statistic: float
    pvalue: float
    n: int
    zeros: int
    method: str


#: the most non-zero pairs whose signed-rank p is exact (above: the normal approximation)
SIGNED_RANK_EXACT_MAX = 50


def signed_rank_test(x: Sequence[float], y: Sequence[float], exact_max_n: int = SIGNED_RANK_EXACT_MAX) -> WilcoxonResult:
    """Two-sided Wilcoxon signed-rank test of paired samples ``x`` and ``y``.

    Zero differences are dropped (Wilcox's rule), absolute differences get average
    ranks (ties share), an infinite difference ranks above every finite one.  For
    ``n <= exact_max_n`` the p-value is exact: the distribution of T+ over all
    ``2**n`` sign patterns of the (possibly tied) ranks, computed by dynamic
    programming; two-sided ``p = min(1, 2 min(P[T+ <= t], P[T+ >= t]))``.  Above that
    the normal approximation with tie correction and continuity correction is used.
    Pairs with a NaN are not accepted: drop failed runs first.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"paired samples must be 1-D and of equal length; got shapes {x.shape} and {y.shape}")
    if np.isnan(x).any() or np.isnan(y).any():
        raise ValueError("paired samples contain NaN (a failed run); drop those pairs before testing")
    d = _differences(x, y)
    zeros = int((d == 0).sum())
    d = d[d != 0]
    n = d.size
    if n == 0:
        return WilcoxonResult(0.0, 1.0, 0, zeros, "exact")
    ranks = _rank_abs(d)
    t_plus = float(ranks[d > 0].sum())
    if n <= exact_max_n:
        twice = np.rint(2 * ranks).astype(int)
        dist = _signed_rank_null(twice)
        t2 = int(round(2 * t_plus))
        lower = dist[: t2 + 1].sum()
        upper = dist[t2:].sum()
        p = min(1.0, 2.0 * min(lower, upper))
        return WilcoxonResult(t_plus, float(p), n, zeros, "exact")
    mean = n * (n + 1) / 4.0
    _, counts = np.unique(ranks, return_counts=True)
    var = n * (n + 1) * (2 * n + 1) / 24.0 - (counts**3 - counts).sum() / 48.0
    z = (abs(t_plus - mean) - 0.5) / math.sqrt(var)
    return WilcoxonResult(t_plus, float(min(1.0, 2 * stats.norm.sf(max(z, 0.0)))), n, zeros, "normal")


def paired_mean_test(x: Sequence[float], y: Sequence[float], *, permutations: int = 20_000, seed: int = 0,
                     exact_max_n: int = 16) -> float:
    """Two-sided p of the paired permutation (Fisher-Pitman) test of ``mean(y - x) = 0``.

    Under the null each pair's two values are exchangeable, so every difference keeps
    its size and takes either sign; the p-value is the share of sign patterns whose
    difference sum is at least as far from 0 as the observed one.  For
    ``n <= exact_max_n`` all ``2**n`` patterns are counted (``scipy.stats.permutation_test``
    with ``permutation_type="samples"`` gives the same p); above, ``permutations``
    random patterns from a Generator seeded with ``seed``, with ``p = (1 + k) / (1 +
    permutations)`` (never 0, a valid p-value).  The values must be finite.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"paired samples must be 1-D and of equal length; got shapes {x.shape} and {y.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("paired_mean_test: the values must be finite (drop failed or infinite runs first)")
    d = y - x
    n = d.size
    if n == 0 or not d.any():
        return 1.0
    observed = abs(math.fsum(d))
    # a pattern's sum equal to the observed one up to rounding counts as reaching it
    reach = observed - 1e-12 * float(np.abs(d).sum())
    if n <= exact_max_n:
        signs = 1 - 2 * ((np.arange(2**n)[:, None] >> np.arange(n)) & 1)
        return float(np.mean(np.abs(signs @ d) >= reach))
    if int(permutations) < 1:
        raise ValueError(f"paired_mean_test: permutations must be a positive integer, not {permutations!r}")
    rng = np.random.default_rng(seed)
    signs = 1 - 2 * rng.integers(0, 2, (int(permutations), n))
    k = int(np.count_nonzero(np.abs(signs @ d) >= reach))
    return (1 + k) / (1 + int(permutations))


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values (NaN entries stay NaN and are not counted)."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full_like(p, np.nan)
    idx = np.flatnonzero(~np.isnan(p))
    m = idx.size
    if m == 0:
        return out
    order = idx[np.argsort(p[idx], kind="stable")]
    adj = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    out[order] = adj
    return out


def _two_samples(x: Sequence[float], y: Sequence[float], what: str) -> tuple[np.ndarray, np.ndarray]:
    """Two independent samples as float arrays; both non-empty and free of NaN (failed runs)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size == 0 or y.size == 0:
        raise ValueError(f"{what} needs two non-empty samples")
    if np.isnan(x).any() or np.isnan(y).any():
        raise ValueError(f"{what} samples contain NaN (a failed run); drop them first")
    return x, y


def vargha_delaney_a12(x: Sequence[float], y: Sequence[float]) -> float:
    """Vargha-Delaney A12 = P[X > Y] + 0.5 P[X = Y] over all pairs (inf > finite, inf = inf)."""
    x, y = _two_samples(x, y, "A12")
    gt = (x[:, None] > y[None, :]).sum()
    eq = (x[:, None] == y[None, :]).sum()
    return float((gt + 0.5 * eq) / (x.size * y.size))


#: Vargha and Delaney's bounds on |A - 0.5| below which an effect is negligible, small, medium (else large)
A12_BOUNDS = ((0.06, "negligible"), (0.14, "small"), (0.21, "medium"))


def a12_magnitude(a: float) -> str:
    """Vargha and Delaney's labels on |A - 0.5| (:data:`A12_BOUNDS`): <0.06 negligible, <0.14 small,
    <0.21 medium, else large."""
    if not np.isfinite(a):
        return "n/a"
    e = abs(a - 0.5)
    return next((label for bound, label in A12_BOUNDS if e < bound), "large")


def _paired(totals: pd.DataFrame, a: str, b: str) -> tuple[np.ndarray, np.ndarray, int]:
    """The totals of ``a`` and ``b`` on the runs both have, in ``a``'s row order, and the
    number of runs only one of them has (a failed run, say)."""
    label = totals["label"]
    run, total = totals["run"].to_numpy(), totals["total"].to_numpy(float)
    in_a, in_b = (label == a).to_numpy(bool), (label == b).to_numpy(bool)
    ra, rb = run[in_a], run[in_b]
    both = np.isin(ra, rb)
    where_b = pd.Index(rb).get_indexer(ra[both])
    return total[in_a][both], total[in_b][where_b], int(len(np.union1d(ra, rb)) - both.sum())


def first_alike(pairs: Iterable[tuple[str, Hashable]]) -> dict[str, str]:
    """Each label of ``(label, key)`` pairs -> the first label, in the order given, with the
    same key (itself when none came before): labels that name one configuration (the same
    config hash, the same run keys) hold the same runs."""
    first: dict[Hashable, str] = {}
    return {lab: first.setdefault(key, lab) for lab, key in pairs}


def paired_direction(res: "WilcoxonResult") -> int:
    """The side a signed-rank test's pairs favour: -1 when x costs less (T+ below its null
    mean n(n+1)/4), +1 when y does, 0 when neither."""
    centre = res.n * (res.n + 1) / 4.0
    return -1 if res.statistic < centre else 1 if res.statistic > centre else 0


def holm_floor(tests: int, most_pairs: int) -> float:
    """The smallest p Holm's correction can give a family of ``tests`` signed-rank tests of at
    most ``most_pairs`` non-zero pairs: ``tests x 2 / 2^most_pairs`` (the exact test's smallest
    p is 2 / 2^n), at most 1."""
    return min(1.0, tests * 2.0 / 2.0 ** most_pairs)


def ranksum_floor(tests: int, sizes: Sequence[tuple[int, int]]) -> float:
    """The smallest p Holm's correction can give a family of ``tests`` rank-sum tests of untied
    samples of ``sizes`` (runs of the reference, runs of the other): ``tests`` times the smallest p
    of :func:`rank_sum_test` on two samples wholly apart, for the sizes that reach the lowest (two
    samples of 2 runs: 1/3; Holm over two tests: 2/3), at most 1; 1 without a test.  Samples with
    ties take the normal approximation, which can go below it (``wilcoxon_table`` then claims none)."""
    lows = [rank_sum_test(np.arange(n1, dtype=float), np.arange(n1, n1 + n2, dtype=float))
            for n1, n2 in set(sizes) if n1 and n2]
    return min(1.0, tests * min(lows)) if lows else 1.0


def pair_outcome(p: float, alpha: float, a12: float, n_pairs: int | None, direction: int | None = None,
             floor: float | None = None) -> str:
    """A test's outcome for "reference against other".

    "better"/"worse" when significant and the direction is clear: A12 (> 0.5: the
    reference costs less) and, for the paired test, the side its pairs favour
    (``direction``, :func:`paired_direction`) must agree; "mixed" when they do not
    (the ranks of the differences point one way, the probability of a lower cost the
    other).  Else "not significant", or "too few pairs" when no p of the family can
    reach ``alpha``: ``floor`` is the smallest p the family's Holm correction can give
    (m 2 / 2^n for m tests of at most n pairs), and a single test's own smallest exact p
    is 2 / 2^n.  A non-significant test is never "no difference": that needs an
    equivalence margin (``verdicts``).
    """
    if p < alpha:
        side = "better" if a12 > 0.5 else "worse" if a12 < 0.5 else None
        if side is None or direction is not None and direction != (-1 if side == "better" else 1):
            return "mixed"
        return side
    if n_pairs is not None and (2.0 / 2.0 ** n_pairs >= alpha or (floor is not None and floor >= alpha)):
        return "too few pairs"
    return "not significant"


def _finding(outcome: str) -> str | None:
    return outcome if outcome in ("better", "worse", "mixed") else None


def wilcoxon_table(runs: pd.DataFrame, reference: str | None = None, alpha: float = 0.05) -> pd.DataFrame:
    """Reference label against every other label, per case, on per-run total costs paired by run index.

    Columns: experiment, problem, reference, other, n_pairs (non-zero differences
    used), zeros, dropped (pairs missing a side, e.g. a failed run), ref_median,
    other_median, T_plus (ranks of ref - other > 0), p, p_holm (Holm over the others
    within the case), a12 (= A12(other, ref): the probability that a reference run costs less than a
    run of the other, ties counting half, each run against every run of the other over the
    runs that have a partner (all runs when none failed; tied pairs included, which the
    signed-rank test drops); 0.5 is no effect), magnitude, outcome ("better"/"worse" when
    p_holm < alpha and the pairs and A12 agree on the direction, "mixed" when they do not,
    else "not significant", or "too few pairs" when no p can reach alpha: :func:`pair_outcome`).

    A test whose every pair is tied (every difference 0) has the outcome :data:`ALL_TIED`.
    A label whose every run failed gets a row with :data:`NO_FINISHED_RUN` as its
    outcomes, NaN statistics, and is not counted in Holm's family.  The reference is
    :func:`case_reference`'s: when the one asked for has no finished run in a case,
    another stands in and ``reference_note`` says so (empty otherwise).

    The signed-rank test is primary (runs are paired by common random numbers);
    the rank-sum test on the same runs, unpaired, is a robustness column:
    p_ranksum, p_ranksum_holm, ranksum_outcome, and ``disagree`` (True when the
    two outcomes differ).
    """
    totals = run_totals(runs)
    rows = []
    for (exp, prob), case in runs.groupby(CASE, sort=False):
        labels = _case_labels(case)
        grp = totals[(totals["experiment"] == exp) & (totals["problem"] == prob)]
        if len(labels) < 2 or grp.empty:
            continue
        ref, why = case_reference(labels, grp["label"], reference)
        case_rows = []
        sides = []  # per row: the side the pairs favour, and A12 over all runs (the rank-sum test's)
        run_counts = []  # per row: the finished runs of the reference and of the other (the rank-sum test's)
        tied = []  # per row: whether its two samples hold equal values (the rank-sum p is then not the exact one)
        for other in labels:
            if other == ref:
                continue
            xa = grp.loc[grp["label"] == ref, "total"].to_numpy(float)
            ya = grp.loc[grp["label"] == other, "total"].to_numpy(float)
            run_counts.append((xa.size, ya.size))
            tied.append(np.unique(np.concatenate([xa, ya])).size < xa.size + ya.size)
            if ya.size == 0:  # every run of it failed: listed, never tested, not in Holm's family
                case_rows.append({
                    "experiment": exp, "problem": prob, "reference": ref, "other": other, "n_pairs": 0,
                    "zeros": 0, "dropped": int(case.loc[case["label"].isin([ref, other]), "run"].nunique()),
                    "ref_median": median_of(xa), "other_median": float("nan"), "T_plus": float("nan"),
                    "p": float("nan"), "method": "", "a12": float("nan"), "magnitude": "n/a",
                    "p_ranksum": float("nan"), "reference_note": why,
                })
                sides.append(None)
                continue
            x, y, dropped = _paired(grp, ref, other)
            res = signed_rank_test(x, y)
            # unpaired, over the runs with a partner (a run whose partner failed is out, a tied pair is in);
            # none: no effect size
            a = vargha_delaney_a12(y, x) if x.size else float("nan")
            rs = rank_sum_test(xa, ya)
            case_rows.append({
                "experiment": exp, "problem": prob, "reference": ref, "other": other,
                "n_pairs": res.n, "zeros": res.zeros, "dropped": dropped,
                "ref_median": median_of(xa), "other_median": median_of(ya),
                "T_plus": res.statistic, "p": res.pvalue, "method": res.method, "a12": a,
                "magnitude": a12_magnitude(a), "p_ranksum": rs, "reference_note": why,
            })
            sides.append((paired_direction(res), vargha_delaney_a12(ya, xa)))
        adj = holm([r["p"] for r in case_rows])
        adj_rs = holm([r["p_ranksum"] for r in case_rows])
        tested = [r for r, side in zip(case_rows, sides) if side is not None]
        most = max((r["n_pairs"] for r in tested), default=0)
        floor = holm_floor(len(tested), most)
        # the floor holds for the exact distribution of untied samples: with ties (infinite totals, a shared
        # optimum) SciPy's tie-corrected normal approximation can go lower, and no floor is claimed
        floor_rs = (0.0 if any(t for t, side in zip(tied, sides) if side is not None) else
                    ranksum_floor(len(tested), [sizes for sizes, side in zip(run_counts, sides) if side is not None]))
        for r, ph, phr, side in zip(case_rows, adj, adj_rs, sides):
            r["p_holm"] = float(ph)
            r["p_ranksum_holm"] = float(phr)
            if side is None:
                r["outcome"] = r["ranksum_outcome"] = NO_FINISHED_RUN
                r["disagree"] = False
                continue
            direction, a12_all = side
            r["outcome"] = (ALL_TIED if r["n_pairs"] == 0 and r["zeros"] > 0
                            else pair_outcome(ph, alpha, r["a12"], r["n_pairs"], direction, floor))
            if r["outcome"] == "too few pairs":  # a label from a pair or two would read as a finding
                r["magnitude"] = "n/a"
            r["ranksum_outcome"] = pair_outcome(phr, alpha, a12_all, None)  # its own estimand: all runs
            if r["ranksum_outcome"] == "not significant" and floor_rs >= alpha:
                r["ranksum_outcome"] = TOO_FEW_RUNS
            # the tests disagree when one finds a difference the other does not (or the other way round);
            # "too few pairs" and "not significant" are both no finding
            r["disagree"] = _finding(r["outcome"]) != _finding(r["ranksum_outcome"])
        rows += case_rows
    cols = ["experiment", "problem", "reference", "other", "n_pairs", "zeros", "dropped", "ref_median",
            "other_median", "T_plus", "p", "p_holm", "method", "a12", "magnitude", "outcome", "p_ranksum",
            "p_ranksum_holm", "ranksum_outcome", "disagree", "reference_note"]
    return pd.DataFrame(rows, columns=cols)


# ------------------------------------------------------------------ Friedman
@dataclass(frozen=True)
class FriedmanResult:
    """Friedman test over complete blocks (runs) of one case.

    ``ranks`` is a Series of average ranks (1 = lowest cost) indexed by label,
    ``posthoc`` the Nemenyi p-value matrix, ``cd`` the Nemenyi critical difference
    at ``alpha``, ``blocks`` the number of complete runs used, ``dropped`` the
    incomplete ones left out.
    """

    statistic: float
    pvalue: float
    ranks: pd.Series
    posthoc: pd.DataFrame
    cd: float
    blocks: int
    dropped: int
    alpha: float
    #: how ``pvalue`` was found: "chi-square" or "permutation" (:data:`FRIEDMAN_PERMUTATION_BELOW`)
    method: str = "chi-square"


def critical_difference(k: int, n: int, alpha: float = 0.05) -> float:
    """Nemenyi critical difference q_alpha * sqrt(k (k + 1) / (6 n)), q from the studentized range."""
    q = stats.studentized_range.ppf(1 - alpha, k, np.inf) / math.sqrt(2.0)
    return float(q * math.sqrt(k * (k + 1) / (6.0 * n)))


def block_ranks(totals: pd.DataFrame) -> tuple[list[str], np.ndarray, int]:
    """Within-run ranks of one case's per-run totals (``run_totals`` rows of one problem).

    Returns the labels in the experiment's order, the ``(blocks, labels)`` rank matrix
    of the run indices present for every label (1 = lowest cost, average ranks for
    ties, inf worst) and the number of incomplete runs left out.
    """
    wide = totals.pivot_table(index="run", columns="label", values="total", aggfunc="first")
    order = list(dict.fromkeys(totals.sort_values("position")["label"]))
    complete = wide[order].dropna()
    ranks = stats.rankdata(complete.to_numpy(float), axis=1, method="average") if len(complete) else \
        np.empty((0, len(order)))
    return order, ranks, int(len(wide) - len(complete))


#: below this many blocks (runs) the Friedman p is a permutation p, not chi-square's
FRIEDMAN_PERMUTATION_BELOW = 10
#: resamples and seed of that permutation p (fixed: a report is a function of its results)
FRIEDMAN_RESAMPLES = 20_000
FRIEDMAN_SEED = 20260611


def friedman_permutation_p(ranks: np.ndarray, resamples: int = FRIEDMAN_RESAMPLES,
                           seed: int = FRIEDMAN_SEED) -> float:
    """The Friedman p of within-block ranks ``ranks`` (n, k) by permutation: under the null
    hypothesis every order of a block's ranks is as likely, so each resample shuffles every
    block independently; p = (1 + resamples at least as extreme) / (1 + resamples).  The
    tie correction is the same in every resample, so the sum of squared rank sums decides.
    """
    ranks = np.asarray(ranks, dtype=float)
    n, k = ranks.shape
    # one order of the columns whatever the labels' order (each column by its ranks, block by block):
    # the same shuffles then meet the same matrix, and the p does not depend on how labels are listed
    ranks = ranks[:, np.lexsort(ranks[::-1])]
    rng = np.random.default_rng(seed)
    observed = float((ranks.sum(axis=0) ** 2).sum())
    hits = 0
    chunk = max(1, 2_000_000 // max(n * k, 1))  # resamples per batch: bounded memory
    done = 0
    while done < resamples:
        m = min(chunk, resamples - done)
        order = np.argsort(rng.random((m, n, k)), axis=2)
        shuffled = np.take_along_axis(np.broadcast_to(ranks, (m, n, k)), order, axis=2)
        sums = (shuffled.sum(axis=1) ** 2).sum(axis=1)
        hits += int((sums >= observed * (1.0 - 1e-12)).sum())
        done += m
    return (1.0 + hits) / (1.0 + resamples)


def friedman_test(totals: pd.DataFrame, alpha: float = 0.05) -> FriedmanResult:
    """Friedman test of one case's per-run totals (``run_totals`` rows of one problem).

    Blocks are run indices present for every label; costs are ranked within a
    block (average ranks for ties, inf worst).  The statistic is the tie-corrected
    chi-square form; p from chi-square with k - 1 degrees of freedom from
    :data:`FRIEDMAN_PERMUTATION_BELOW` blocks on, below by permutation
    (:func:`friedman_permutation_p`: with few blocks the chi-square approximation can be
    far off, either way).
    """
    order, ranks, dropped = block_ranks(totals)
    n, k = ranks.shape
    if k < 2 or n < 2:
        raise ValueError(f"Friedman needs at least 2 labels and 2 complete runs; got {k} labels, {n} runs")
    rbar = ranks.mean(axis=0)
    ssr = n * ((rbar - (k + 1) / 2.0) ** 2).sum()
    ties = sum(((c**3 - c).sum()) for c in (np.unique(row, return_counts=True)[1] for row in ranks))
    denom = 1.0 - ties / (n * k * (k * k - 1))
    stat = 12.0 * ssr / (k * (k + 1)) / denom if denom > 0 else 0.0
    method = "chi-square"
    if denom <= 0:
        p = 1.0
    elif n < FRIEDMAN_PERMUTATION_BELOW:
        p, method = friedman_permutation_p(ranks), "permutation"
    else:
        p = float(stats.chi2.sf(stat, k - 1))
    import scikit_posthocs as sp  # loaded on first use: it pulls in matplotlib.pyplot

    post = sp.posthoc_nemenyi_friedman(ranks)
    post.index = post.columns = order
    return FriedmanResult(float(stat), p, pd.Series(rbar, index=order, name="average rank"), post,
                          critical_difference(k, n, alpha), n, dropped, alpha, method)


# ------------------------------------------------------------------ convergence
def _quantile_inf(a: np.ndarray, q: float) -> np.ndarray:
    """Linear-interpolation quantile along axis 0; a quantile touching an inf value is inf."""
    s = np.sort(a, axis=0)
    n = s.shape[0]
    h = (n - 1) * q
    lo, hi = int(math.floor(h)), int(math.ceil(h))
    frac = h - lo
    a_lo, a_hi = s[lo], s[hi]
    if frac == 0:
        return a_lo
    with np.errstate(invalid="ignore"):
        out = a_lo + (a_hi - a_lo) * frac
    return np.where(np.isinf(a_hi), np.inf, out)


def _ranked(values, rules, infeasible) -> np.ndarray:
    """``values`` with ``inf`` where the rule ranks feasibility first and the point is infeasible:
    the one masking of :func:`run_totals`, :func:`describe_costs` and :func:`ranked_best`."""
    values = np.asarray(values, dtype=float)
    mask = np.isin(np.asarray(rules, dtype=object), list(FEASIBILITY_FIRST_RULES)) & np.asarray(infeasible, bool)
    return np.where(mask, np.inf, values) if mask.any() else values


def ranked_fitness(runs: pd.DataFrame) -> np.ndarray:
    """Each row's ``fitness`` as its run's rule ranks it: ``inf`` for an agent whose best is
    infeasible under a rule that ranks feasibility first (as :func:`describe_costs` counts it and
    :func:`run_totals` counts the run).  A frame without a ``comparison`` column is taken as is."""
    if "comparison" not in runs.columns:
        return runs["fitness"].to_numpy(float)
    return _ranked(runs["fitness"], runs["comparison"].to_numpy(), ~runs["feasible"].to_numpy(bool))


def ranked_best(history: pd.DataFrame) -> np.ndarray:
    """The history's ``best_fitness`` as the report ranks it: ``inf`` where the run's rule ranks
    feasibility first (``comparison`` in :data:`FEASIBILITY_FIRST_RULES`) and the best so far
    is infeasible (``best_violation > 0``), as :func:`run_totals` counts a run that ends so.

    Under those rules any feasible point beats every infeasible one, whatever their
    fitness: a finite penalised cost of an infeasible best would rank it (in medians,
    curves and tests) as the rule never does.  A frame without the two columns is taken as is.
    """
    best = history["best_fitness"].to_numpy(float)
    if "comparison" not in history.columns or "best_violation" not in history.columns:
        return best
    return _ranked(best, history["comparison"].to_numpy(), history["best_violation"].to_numpy(float) > 0)


def _agent_slices(frame: pd.DataFrame, group: np.ndarray) -> tuple[np.ndarray, ...]:
    """``frame``'s records sorted by (group, agent, evaluations, iteration), and the
    ``[start, end)`` of each (group, agent) slice in that order.

    Records that tie on evaluations (an iteration that spent none) stay in iteration
    order.  Returns ``order`` (the sort), the sorted ``group``, evaluations and
    best_fitness, then ``starts`` and ``ends``.
    """
    agent = frame["agent"].to_numpy()
    ev = frame["evaluations"].to_numpy()
    order = np.lexsort((frame["iteration"].to_numpy(), ev, agent, group))
    group, agent, ev = group[order], agent[order], ev[order]
    bf = ranked_best(frame)[order]
    starts = np.r_[0, np.flatnonzero((group[1:] != group[:-1]) | (agent[1:] != agent[:-1])) + 1]
    ends = np.r_[starts[1:], group.size]
    return order, group, ev, bf, starts, ends


def _best_on_grid(g: pd.DataFrame, grid: np.ndarray) -> np.ndarray:
    """Per run (columns, ascending), the agents' summed best-so-far at each grid point.

    Each (run, agent) contributes its ``best_fitness`` at its last record (by
    evaluations, then iteration) whose evaluation count is not after the grid point,
    ``inf`` before its first record.  One sort of the whole frame, then a binary
    search per (run, agent) slice: no pandas group or sort per slice.
    """
    _, run, ev, bf, starts, ends = _agent_slices(g, g["run"].to_numpy())
    cols: list[np.ndarray] = []
    per: list[np.ndarray] = []
    for i, (a, b) in enumerate(zip(starts, ends)):
        pos = np.searchsorted(ev[a:b], grid, side="right") - 1
        per.append(np.where(pos >= 0, bf[a:b][np.clip(pos, 0, None)], np.inf))
        if i + 1 == starts.size or run[ends[i]] != run[a]:  # the run's last agent: sum in agent order
            cols.append(np.sum(per, axis=0))
            per = []
    return np.column_stack(cols)


def _codes(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(values, return_inverse=True)`` for integers, by counting where their
    range is small (iterations, runs, agents): no sort."""
    values = np.asarray(values)
    if values.size and values.dtype.kind in "iu":
        lo, hi = int(values.min()), int(values.max())
        if hi - lo <= 4 * values.size + 1024:
            present = np.zeros(hi - lo + 1, dtype=bool)
            present[values - lo] = True
            rank = np.cumsum(present) - 1
            return np.flatnonzero(present) + lo, rank[values - lo]
    uniq, inverse = np.unique(values, return_inverse=True)
    return uniq, inverse.ravel()


def _best_per_iteration(g: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Iterations (ascending) and per run (columns, ascending) the agents' summed
    best-so-far at each of them.

    A (run, agent)'s value at an iteration is its first non-NaN record there; an agent
    whose budget ran out earlier keeps its last value (carried forward), and has none
    (NaN) before its first record.  A run's total is the sum over its agents in agent
    order, as :func:`run_totals` sums; NaN where an agent has no value yet, or where the
    run lacks an agent that the group's other runs have.  Iterations and (run, agent)
    pairs with no non-NaN record are left out.
    """
    bf = ranked_best(g)
    keep = ~np.isnan(bf)
    it, run, agent, bf = (g["iteration"].to_numpy()[keep], g["run"].to_numpy()[keep],
                          g["agent"].to_numpy()[keep], bf[keep])
    if bf.size == 0:
        return np.empty(0), np.empty((0, 0))
    x, row = _codes(it)
    runs_of, run_code = _codes(run)
    agents_of, agent_code = _codes(agent)
    used, col = _codes(run_code * agents_of.size + agent_code)  # (run, agent) pairs, by run, then agent
    n_pairs, n_agents = used.size, agents_of.size  # every agent and run kept has a pair
    wide = np.full((x.size, n_pairs), np.nan)
    first = np.full(wide.size, bf.size)
    np.minimum.at(first, row * n_pairs + col, np.arange(bf.size))  # the first record of each cell
    filled = np.flatnonzero(first < bf.size)
    wide.ravel()[filled] = bf[first[filled]]
    seen = np.where(np.isnan(wide), 0, np.arange(x.size)[:, None])
    wide = wide[np.maximum.accumulate(seen, axis=0), np.arange(n_pairs)]  # carried forward
    starts = np.searchsorted(used // n_agents, np.arange(runs_of.size))  # each run's first pair
    ends = np.r_[starts[1:], n_pairs]
    vals = np.full((x.size, runs_of.size), np.nan)
    for j, (a, b) in enumerate(zip(starts, ends)):
        if b - a == n_agents:
            total = wide[:, a].copy()
            for c in range(a + 1, b):
                total += wide[:, c]
            vals[:, j] = total
    return x.astype(float), vals


def convergence_bands(history: pd.DataFrame, axis: str = "iteration", quantiles: tuple[float, float] = (0.25, 0.75),
                      grid_points: int = 60, per_agent: bool = False) -> pd.DataFrame:
    """Median and quantile band of the best-so-far cost over runs.

    ``axis="iteration"``: at every iteration.  ``axis="evaluations"``: on a common
    grid of ``grid_points`` evaluation counts (per agent) from the smallest first
    record to the largest last one; each run contributes its best-so-far value at
    the last record not after the grid point (inf before its first record).
    Without ``per_agent`` the agents' costs are summed per run (inf if any is).
    Columns: experiment, problem, position, label, agent, x, median, lo, hi,
    infinite (runs whose value is inf there), runs.  ``agent = -1`` is the total.
    """
    if axis not in ("iteration", "evaluations"):
        raise ValueError(f"axis must be 'iteration' or 'evaluations', got {axis!r}")
    lo_q, hi_q = quantiles
    if not 0 <= lo_q <= 0.5 <= hi_q <= 1:
        raise ValueError(f"quantiles must satisfy 0 <= lo <= 0.5 <= hi <= 1, got {quantiles}")
    keys = ["experiment", "problem", "position", "label"]
    out = []
    for k, grp in history.groupby(keys, sort=True):
        agents = sorted(grp["agent"].unique()) if per_agent else [-1]
        for agent in agents:
            g = grp if agent == -1 else grp[grp["agent"] == agent]
            if axis == "iteration":
                x, vals = _best_per_iteration(g)
            else:
                x = np.linspace(g["evaluations"].min(), g["evaluations"].max(), grid_points)
                vals = _best_on_grid(g, x)
            a = vals.T
            out.append(pd.DataFrame({
                **dict(zip(keys, k)), "agent": agent, "x": x, "median": _quantile_inf(a, 0.5),
                "lo": _quantile_inf(a, lo_q), "hi": _quantile_inf(a, hi_q),
                "infinite": np.isinf(a).sum(axis=0), "runs": a.shape[0],
            }))
    cols = keys + ["agent", "x", "median", "lo", "hi", "infinite", "runs"]
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame(columns=cols)


# ------------------------------------------------------------------ robust summaries and intervals
def rank_sum_test(x: Sequence[float], y: Sequence[float]) -> float:
    """Two-sided Wilcoxon rank-sum (Mann-Whitney U) p-value of two independent samples.

    ``inf`` ranks above every finite value and ties another ``inf`` (average ranks);
    SciPy chooses the exact distribution for small untied samples, else the normal
    approximation with tie and continuity corrections.  Two samples of one repeated
    value have p = 1.
    """
    x, y = _two_samples(x, y, "the rank-sum test")
    both = np.concatenate([x, y])
    if np.all(both == both[0]):
        return 1.0
    # ranks, not values: the test only sees the order, and finite stand-ins keep SciPy's arithmetic finite
    r = stats.rankdata(both)
    return float(stats.mannwhitneyu(r[: x.size], r[x.size:], alternative="two-sided").pvalue)


def _percentile_interval(theta: np.ndarray, level: float) -> tuple[float, float]:
    """The percentile interval of a bootstrap distribution, computed as ``scipy.stats.bootstrap`` does."""
    alpha = np.asarray((1 - level) / 2, dtype=theta.dtype)
    ci = stats.quantile(theta, np.stack((alpha, 1 - alpha), axis=-1), axis=-1)
    return float(ci[..., 0]), float(ci[..., 1])


def bootstrap_ci(data: tuple[np.ndarray, ...], statistic, *, paired: bool = False, level: float = 0.95,
                 resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` (vectorized, ``axis=-1``).

    The resamples are drawn as ``scipy.stats.bootstrap`` draws them (one
    ``integers(0, n, (resamples, n))`` per sample, in order; one for all samples when
    ``paired``) from a fresh ``numpy`` Generator seeded with ``seed``, and the interval
    is SciPy's: the same numbers as ``scipy.stats.bootstrap(..., method="percentile")``
    (tested), without its per-call overhead (a report asks for hundreds).  A sample with
    fewer than two values gives ``(nan, nan)``; a statistic that is the same on every
    resample (e.g. a constant sample) gives that value twice; one that is not finite on
    some resamples (an infinite value in a sample) gives ``(nan, nan)``.
    """
    def resampled(data: tuple[np.ndarray, ...], draws: list[np.ndarray]) -> np.ndarray:
        return statistic(*[d[..., i] for d, i in zip(data, draws)], axis=-1)

    return _bootstrap(data, statistic, resampled, paired=paired, level=level, resamples=resamples, seed=seed)


def _bootstrap(data: tuple[np.ndarray, ...], statistic, theta: Callable[[tuple[np.ndarray, ...], list[np.ndarray]], np.ndarray],
               *, paired: bool, level: float, resamples: int, seed: int) -> tuple[float, float]:
    """:func:`bootstrap_ci`'s rules and draws; ``theta(data, draws)`` is the statistic of
    each resample, ``draws`` one index array (resamples, n) per sample."""
    data = tuple(np.asarray(d, dtype=float) for d in data)
    if min(d.size for d in data) < 2:
        return (math.nan, math.nan)
    point = float(statistic(*data, axis=-1))
    if all(np.all(d == d[0]) for d in data):
        return (point, point)
    if int(resamples) < 1:
        raise ValueError(f"bootstrap: resamples must be a positive integer, not {resamples!r}")
    rng = np.random.default_rng(seed)
    if paired:
        n = data[0].size
        if any(d.size != n for d in data):
            raise ValueError("bootstrap_ci: paired samples must have the same length")
        draws = [rng.integers(0, n, (int(resamples), n))] * len(data)
    else:
        draws = [rng.integers(0, d.size, (int(resamples), d.size)) for d in data]
    lo, hi = _percentile_interval(np.asarray(theta(data, draws), dtype=float), level)
    # resamples whose statistic is not finite (an infinite value drawn) leave no interval: NaN,
    # never a zero-width one that a verdict would read as decisive
    return (lo, hi) if np.isfinite(lo) and np.isfinite(hi) else (math.nan, math.nan)


def _a12_axis(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    """A12(x, y) along ``axis`` from the rank sum of ``x`` in the pooled sample (ties count half)."""
    x = np.moveaxis(np.asarray(x, float), axis, -1)
    y = np.moveaxis(np.asarray(y, float), axis, -1)
    n1, n2 = x.shape[-1], y.shape[-1]
    r = stats.rankdata(np.concatenate([x, y], axis=-1), axis=-1)[..., :n1].sum(axis=-1)
    return (r / n1 - (n1 + 1) / 2.0) / n2


#: a12_ci counts pairs up to this many (x, y) pairs, a pair matrix of 32 MB (2,000 x 2,000
#: runs; at 800 x 800 counting took 56 ms and ranking 558 ms)
A12_PAIRS_LIMIT = 4_000_000


def _counts(idx: np.ndarray, n: int) -> np.ndarray:
    """Per row of ``idx`` (resamples, k), how often each of 0..n-1 was drawn."""
    rows = idx.shape[0]
    return np.bincount((idx + n * np.arange(rows)[:, None]).ravel(), minlength=rows * n).reshape(rows, n).astype(float)


def a12_ci(x: Sequence[float], y: Sequence[float], *, level: float = 0.90, resamples: int = 2000,
           seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of A12(x, y), each sample resampled on its own.

    The same numbers as :func:`bootstrap_ci` with :func:`_a12_axis`, without ranking
    every resample: a resample's rank sum of ``x`` is ``n1 (n1 + 1) / 2`` plus its
    count of (x, y) pairs with x > y, ties counting half, which is ``wx' C wy`` for the
    pair matrix ``C`` of the original values and the draw counts ``wx``, ``wy`` (exact
    in floating point: sums of halves).  Samples with NaN, and samples whose pair matrix
    would be too big (``n1 n2`` above :data:`A12_PAIRS_LIMIT`), take the ranking path.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if (min(x.size, y.size) < 2 or x.size * y.size > A12_PAIRS_LIMIT or np.isnan(x).any()
            or np.isnan(y).any()):
        return bootstrap_ci((x, y), _a12_axis, level=level, resamples=resamples, seed=seed)
    return _bootstrap((x, y), _a12_axis, _a12_of_draws, paired=False, level=level, resamples=resamples, seed=seed)


def _a12_of_draws(data: tuple[np.ndarray, np.ndarray], draws: list[np.ndarray]) -> np.ndarray:
    """A12 of each resample from the draw counts and the pair matrix (see :func:`a12_ci`)."""
    (x, y), (ix, iy) = data, draws
    n1, n2 = x.size, y.size
    pairs = (x[:, None] > y[None, :]) + 0.5 * (x[:, None] == y[None, :])
    r = ((_counts(ix, n1) @ pairs) * _counts(iy, n2)).sum(axis=-1) + n1 * (n1 + 1) / 2
    return (r / n1 - (n1 + 1) / 2.0) / n2


def _mean_axis(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis)


def _diff_mean_axis(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(y - x, axis=axis)


def paired_samples(totals: pd.DataFrame, a: str, b: str) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-run totals of labels ``a`` and ``b`` of one case paired by run index, and the
    number of runs present for only one of them."""
    return _paired(totals, a, b)


#: below this many values :func:`robust_summary` gives no bootstrap interval: a percentile
#: interval of a mean of heavy-tailed costs covers far less than its level there (95 %
#: intervals of lognormal(0, 1) means, 400 samples each: 64 % at n = 3, 73 % at 5, 78 % at 10,
#: 86 % at 30)
MIN_INTERVAL_N = 10


def robust_summary(runs: pd.DataFrame, reference: str | None = None, *, level: float = 0.95,
                   resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Per case and label, robust summaries of the per-run total cost beside the mean and std.

    Columns: experiment, problem, label, runs, feasible_rate (share of runs feasible
    for every agent), infinite, mean, std, median, q25, q75, iqr, mean_lo, mean_hi
    (percentile bootstrap interval of the mean of the finite totals), and against the
    case's reference label: pairs (runs where both totals are finite), diff_mean
    (mean of label - reference over those pairs; > 0: the reference costs less),
    diff_lo, diff_hi (paired bootstrap interval).  Quantiles use the finite totals.
    Every bootstrap uses a Generator seeded with ``seed``; an interval of fewer than
    :data:`MIN_INTERVAL_N` values is NaN (not computed).  A label without a finished run
    has a row with ``runs = 0``; ``reference_note`` is :func:`case_reference`'s (empty
    when the reference asked for is the one used).
    """
    totals = run_totals(runs)
    rows = []
    for (exp, prob), case in runs.groupby(CASE, sort=False):
        grp = totals[(totals["experiment"] == exp) & (totals["problem"] == prob)]
        if grp.empty:
            continue
        labels = _case_labels(case)
        ref, why = case_reference(labels, grp["label"], reference)
        for lab in labels:
            g = grp[grp["label"] == lab]
            v = g["total"].to_numpy(float)
            fin = v[np.isfinite(v)]
            q25, q50, q75 = (np.quantile(fin, [0.25, 0.5, 0.75]) if fin.size else (np.nan,) * 3)
            m_std = finite_mean_std(fin)
            k = overflow_scale(fin)  # means of values near the float limit: on the values / k, scaled back
            m_lo, m_hi = (np.multiply(bootstrap_ci((fin / k,), _mean_axis, level=level, resamples=resamples,
                                                   seed=seed), k)
                          if fin.size >= MIN_INTERVAL_N else (np.nan, np.nan))
            row = {"experiment": exp, "problem": prob, "label": lab, "runs": int(v.size),
                   "feasible_rate": float(g["feasible"].mean()) if len(g) else np.nan,
                   "infinite": int(np.isinf(v).sum()), "mean": m_std[0], "std": m_std[1], "median": float(q50),
                   "q25": float(q25), "q75": float(q75), "iqr": float(q75 - q25), "mean_lo": m_lo, "mean_hi": m_hi,
                   "reference": ref, "reference_note": why}
            if lab == ref:
                row.update(pairs=np.nan, diff_mean=np.nan, diff_lo=np.nan, diff_hi=np.nan)
            else:
                x, y, _ = _paired(grp, ref, lab)
                ok = np.isfinite(x) & np.isfinite(y)
                k = overflow_scale(x[ok], y[ok])
                xs, ys = x[ok] / k, y[ok] / k
                d_lo, d_hi = (np.multiply(bootstrap_ci((xs, ys), _diff_mean_axis, paired=True, level=level,
                                                       resamples=resamples, seed=seed), k)
                              if ok.sum() >= MIN_INTERVAL_N else (np.nan, np.nan))
                row.update(pairs=int(ok.sum()), diff_mean=float(np.mean(ys - xs)) * k if ok.any() else np.nan,
                           diff_lo=float(d_lo), diff_hi=float(d_hi))
            rows.append(row)
    cols = ["experiment", "problem", "label", "runs", "feasible_rate", "infinite", "mean", "std", "median", "q25",
            "q75", "iqr", "mean_lo", "mean_hi", "reference", "pairs", "diff_mean", "diff_lo", "diff_hi",
            "reference_note"]
    return pd.DataFrame(rows, columns=cols)


# ------------------------------------------------------------------ equal evaluations
def base_budget(history: pd.DataFrame, label: str) -> int:
    """The evaluations per agent every run of ``label`` reached (the smallest final count) in one case."""
    h = history[history["label"] == label]
    if h.empty:
        raise ValueError(f"no history of label {label!r}")
    return int(h.groupby(["run", "agent"])["evaluations"].max().min())


def best_at_evaluations(history: pd.DataFrame, evaluations: int) -> pd.DataFrame:
    """Per case, label and run: the best-so-far total cost after ``evaluations`` per agent.

    Each agent contributes its best at its last record (by evaluations, then
    iteration) not after ``evaluations`` (inf before its first record); the total is
    their sum, added in agent order.  ``reached`` is False when a run
    ended before that count (its value is then its final best).  Columns: experiment,
    problem, position, label, run, total, reached.
    """
    keys = ["experiment", "problem", "position", "label", "run"]
    if history.empty:
        return pd.DataFrame(columns=keys + ["total", "reached"])
    # one slice per (run, agent); its last record not after the count, found by binary search
    order, gid, ev, bf, starts, ends = _agent_slices(history, history.groupby(keys, sort=True).ngroup().to_numpy())
    value = np.empty(starts.size)
    for i, (a, b) in enumerate(zip(starts, ends)):
        pos = int(np.searchsorted(ev[a:b], evaluations, side="right")) - 1
        value[i] = bf[a + pos] if pos >= 0 else np.inf
    n = int(gid[-1]) + 1
    total = np.zeros(n)
    np.add.at(total, gid[starts], value)  # in agent order, one addition at a time, as a loop would
    reached = np.ones(n, dtype=bool)
    np.logical_and.at(reached, gid[starts], ev[ends - 1] >= evaluations)
    first = history.iloc[order[starts]]  # one row per (run, agent), in run order
    out = first.loc[~pd.Series(gid[starts]).duplicated().to_numpy(), keys].reset_index(drop=True)
    out["total"] = total
    out["reached"] = reached
    return out
