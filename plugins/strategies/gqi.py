r"""Q: generalized-quadratic-interpolation (GQI) reconfiguration of the best (Eqs. 30-33).

Triggered at the end of an iteration when the best has not improved for more than
``stall_trigger`` iterations, the iteration now ending included (Algorithm 1 updates
the stagnation counter before the test), or when more than ``late_fraction`` of the
budget is used.  The best ``x_i`` and two other high-quality individuals ``x_j, x_k`` form
the reference set (Eq. 30); they are ordered by fitness, ``f_i <= f_j <= f_k``, and
every dimension is rebuilt with the QIO paper's generalized quadratic
interpolation (Eq. 31 kernel, case analysis below, first match wins):

.. math::

    \mathrm{Interp}(x_i, x_j, x_k) =
    \frac{(x_j^2 - x_k^2) f_i + (x_k^2 - x_i^2) f_j + (x_i^2 - x_j^2) f_k}
         {2 [(x_j - x_k) f_i + (x_k - x_i) f_j + (x_i - x_j) f_k] + \varepsilon}

1. ``x_i`` between ``x_j`` and ``x_k``: ``Interp(x_i, x_j, x_k)``;
2. ``x_k >= x_j >= x_i``: ``I = Interp(x_i, x_j, x_k)``; keep ``I`` if ``I < x_j``,
   else ``Interp(x_i, x_j, 3 x_i - 2 x_j)``;
3. ``x_i >= x_j >= x_k``: keep ``I`` if ``I > x_j``, else
   ``Interp(x_i, x_j, 3 x_i - 2 x_j)``;
4. otherwise (``x_j >= x_k >= x_i`` or ``x_i >= x_k >= x_j``):
   ``Interp(x_i, 2 x_i - x_k, x_k)``.

Extrapolated points keep the fitness label of the point they replace.  A value that
is NaN, infinite or outside the bounds is replaced by a uniform draw inside the
bounds.  A degenerate denominator (the three points carry no curvature
information: equal coordinates or equal fitness) gives the best's coordinate
(``on_degenerate = "keep_best"``, default) or a uniform draw (``"uniform"``).

The candidate is evaluated (counted) and accepted only if strictly better than the
best under the run's comparison rule (Eq. 33); it then replaces the population's
worst row (so the old best stays in the population as well).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Evaluated, Strategy, StrategyParams

__all__ = ["GQI", "GQIParams", "gqi_point", "interp"]


def interp(xi, xj, xk, fi, fj, fk, eps: float = 1e-12):
    """The GQI kernel (Eq. 31), element-wise; returns ``(value, degenerate)``.

    ``degenerate`` is True where the denominator vanishes relative to its terms
    (equal coordinates or equal fitness values), i.e. where no parabola vertex exists;
    non-finite inputs are not degenerate but invalid (the value is NaN or infinite).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        num = (xj * xj - xk * xk) * fi + (xk * xk - xi * xi) * fj + (xi * xi - xj * xj) * fk
        terms = (xj - xk) * fi + (xk - xi) * fj + (xi - xj) * fk
        scale = np.abs(xj - xk) * np.abs(fi) + np.abs(xk - xi) * np.abs(fj) + np.abs(xi - xj) * np.abs(fk)
        value = num / (2.0 * terms + eps)
        degenerate = np.isfinite(scale) & ~(np.abs(terms) > 1e-10 * scale + eps)
    return value, degenerate


def gqi_point(xi, xj, xk, fi, fj, fk, lower, upper, rng: np.random.Generator,
              eps: float = 1e-12, on_degenerate: str = "keep_best") -> np.ndarray:
    """One GQI point, dimension by dimension (vectorized).

    Parameters
    ----------
    xi, xj, xk : array_like, shape (d,)
        The three reference vectors, in any order.
    fi, fj, fk : float or array_like broadcastable to (d,)
        Their fitness values; the references are sorted by them per dimension
        (stable, so ties keep the argument order).
    lower, upper : array_like, shape (d,)
        Bounds; invalid or out-of-bounds values are replaced by uniform draws.
    rng : numpy.random.Generator
    eps : float
        The kernel's denominator guard.
    on_degenerate : {"keep_best", "uniform"}
        What a dimension with a degenerate denominator gets.

    Returns
    -------
    ndarray, shape (d,)
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    X = np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (xi, xj, xk))))
    F = np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (fi, fj, fk)), X[0]))[:3]
    order = np.argsort(F, axis=0, kind="stable")
    a, b, c = np.take_along_axis(X, order, axis=0)
    fa, fb, fc = np.take_along_axis(F, order, axis=0)

    base, deg_base = interp(a, b, c, fa, fb, fc, eps)
    ext_k, deg_ext_k = interp(a, b, 3.0 * a - 2.0 * b, fa, fb, fc, eps)
    ext_j, deg_ext_j = interp(a, 2.0 * a - c, c, fa, fb, fc, eps)

    between = ((b <= a) & (a <= c)) | ((c <= a) & (a <= b))
    ascending = (c >= b) & (b >= a)
    descending = (a >= b) & (b >= c)
    keep_asc = ascending & (base < b)
    keep_desc = descending & (base > b)
    use_base = between | keep_asc | keep_desc
    use_ext_k = ~between & ((ascending & ~keep_asc) | (descending & ~keep_desc))
    out = np.where(use_base, base, np.where(use_ext_k, ext_k, ext_j))
    degenerate = np.where(use_base, deg_base, np.where(use_ext_k, deg_ext_k, deg_ext_j))

    if on_degenerate == "keep_best":
        out = np.where(degenerate, a, out)
        invalid = ~degenerate & (~np.isfinite(out) | (out < lower) | (out > upper))
    else:
        invalid = degenerate | ~np.isfinite(out) | (out < lower) | (out > upper)
    if invalid.any():
        fresh = lower + rng.random(out.shape) * (upper - lower)
        out = np.where(invalid, fresh, out)
    return out


class GQIParams(StrategyParams):
    stall_trigger: int = Field(5, ge=0, description="trigger when the best has not improved for more than this many iterations, the current one included (Table 1: stall-count > 5)")
    late_fraction: float = Field(0.7, ge=0.0, le=1.0, description="trigger when more than this fraction of the budget is used (Table 1: t > 0.7 T)")
    elite_fraction: float = Field(0.2, gt=0.0, le=1.0, description="the two other references are drawn without replacement from this top fraction of the population (at least 2 rows)")
    candidates: int = Field(1, ge=1, le=100, description="GQI points generated and evaluated per trigger (each from its own reference draw)")
    eps: float = Field(1e-12, gt=0.0, le=1e-3, description="denominator guard of the interpolation kernel (Eq. 31)")
    on_degenerate: Literal["keep_best", "uniform"] = Field("keep_best", description="value of a dimension whose denominator is degenerate: the best's coordinate or a uniform draw")


class GQI(Strategy):
    """GQI decision-vector reconfiguration of the best when stalled or late (Eqs. 30-33)."""

    name = "gqi"
    references = ("the MTJO paper, Eqs. 30-33 (GQI reconfiguration)",)
    Params = GQIParams
    requires = frozenset({"end_of_iteration"})

    def __init__(self, params: GQIParams) -> None:
        super().__init__(params)
        self._ref: tuple[float, float] | None = None

    def setup(self, state, ctx) -> None:
        self._ref = (state.best_f, state.best_v)

    def stall_count(self, state, ctx) -> int:
        """The stagnation counter *including* the iteration now ending.

        Algorithm 1 updates the counter before it tests the GQI trigger, while the
        framework's ``state.stall`` is refreshed only after ``end_of_iteration``: it
        still counts the iterations before this one.  The best recorded at the end of
        the previous call (or at ``setup``) is the best at the start of this iteration.
        """
        if self._ref is not None and bool(ctx.better(state.best_f, state.best_v, *self._ref)):
            return 0
        return state.stall + 1

    def end_of_iteration(self, state, ctx) -> None:
        self._refine(state, ctx)
        self._ref = (state.best_f, state.best_v)

    def _refine(self, state, ctx) -> None:
        p: GQIParams = self.params
        stall = self.stall_count(state, ctx)
        if not (stall > p.stall_trigger or state.progress > p.late_fraction):
            return
        if ctx.remaining == 0:
            return
        self.count("triggers")
        rank = ranking(state.fitness, state.violation, ctx.comparison)
        rank = rank[np.isfinite(state.fitness[rank])]
        rank = rank[np.any(state.X[rank] != state.best_x, axis=1)]
        if rank.size < 2 or not math.isfinite(state.best_f):
            self.count("skipped_no_references")
            return
        pool = rank[: max(2, math.ceil(p.elite_fraction * state.n))]
        rng = state.rng
        points = []
        for _ in range(p.candidates):
            j, k = rng.choice(pool, size=2, replace=False)
            x = gqi_point(state.best_x, state.X[j], state.X[k], state.best_f, state.fitness[j],
                          state.fitness[k], state.lower, state.upper, rng, p.eps, p.on_degenerate)
            points.append(x)
        P = np.asarray(points)
        fresh = np.any(P != state.best_x, axis=1)
        if not fresh.all():
            self.count("identical_points", int((~fresh).sum()))  # not evaluated
        if not fresh.any():
            return
        cand = ctx.evaluate(P[fresh])
        self.count("evaluations", int(cand.evaluated.sum()))
        wins = cand.evaluated & ctx.better(cand.fitness, cand.violation, state.best_f, state.best_v)
        if not wins.any():
            return
        w = np.flatnonzero(wins)
        top = w[ranking(cand.fitness[w], cand.violation[w], ctx.comparison)[0]]
        worst = int(ranking(state.fitness, state.violation, ctx.comparison)[-1])
        chosen = Evaluated(cand.X[[top]], cand.ev.take([top]), cand.evaluated[[top]])
        best_before = (state.best_f, state.best_v)
        taken = ctx.accept(np.array([worst]), chosen)
        self.count("accepted", int(taken.sum()))
        self.count("best_improved", float(bool(ctx.better(state.best_f, state.best_v, *best_before))))
