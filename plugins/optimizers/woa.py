r"""Whale optimization algorithm (WOA), Mirjalili & Lewis, Adv. Eng. Softw. 95 (2016) 51-67.

Per iteration, with ``t / T`` the used budget fraction and ``X*`` the best position
found so far, ``a = a_start (1 - t / T)`` decreases linearly from 2 to 0.  Every whale
``i`` draws the scalars ``r1, r2, p ~ U[0, 1]`` and ``l ~ U[-1, 1]`` (in that order)
and sets ``A = 2 a r1 - a`` and ``C = 2 r2`` (Eqs. 2.3-2.4; one value per whale, as
in the authors' code), then::

    p <  0.5, |A| <  1:  X' = X* - A |C X* - X|            (encircling, Eqs. 2.1-2.2)
    p <  0.5, |A| >= 1:  X' = X_k - A |C X_k - X|          (search for prey, Eqs. 2.7-2.8)
    p >= 0.5:            X' = |X* - X| e^(b l) cos(2 pi l) + X*   (spiral, Eq. 2.5)

``X_k`` is a whale drawn uniformly from the population (one index per whale, drawn
after ``l``).  The swarm moves unconditionally (``selection = "replace"``).

Parameters (Table 1 of the MTJO paper): ``a`` from ``a_start = 2`` to 0, ``b = 1``,
``l ~ U[-1, 1]`` (the paper's Eq. 2.5 range; the authors' code draws
``l ~ U[a2, 1]`` with ``a2`` from -1 to -2, which ``l_lower_end = -2`` reproduces).

Choice (``docs/optimizers.md``): all whales move from the population at the start of
the iteration (the authors' loop updates in place, so later whales may pick an
already moved ``X_k``).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams

__all__ = ["WOA", "WOAParams"]


class WOAParams(OptimizerParams):
    a_start: float = Field(2.0, gt=0.0, description="value of a at t = 0; a decreases linearly to 0 at t = T")
    b: float = Field(1.0, description="logarithmic-spiral shape constant b in Eq. 2.5")
    l_lower_end: float = Field(-1.0, le=-1.0, description="lower end of l's range at t = T; the range is [-1 + (l_lower_end + 1) t/T, 1]: -1 keeps l ~ U[-1, 1] (paper), -2 is the authors' code")


class WOA(Optimizer):
    """Whale optimization: encircling, random search and bubble-net spiral."""

    name = "woa"
    references = ("Mirjalili & Lewis, Whale optimization algorithm (WOA), Adv. Eng. Softw. 95 (2016) 51-67",)
    Params = WOAParams
    selection = "replace"

    def step(self, state, ctx) -> np.ndarray:
        p: WOAParams = self.params
        rng = state.rng
        X = state.X
        n = X.shape[0]
        eta = state.progress
        a = p.a_start * (1.0 - eta)
        r1, r2, prob = rng.random(n), rng.random(n), rng.random(n)
        l_lo = -1.0 + (p.l_lower_end + 1.0) * eta
        l = l_lo + (1.0 - l_lo) * rng.random(n)
        k = rng.integers(0, n, n)
        A = (2.0 * a * r1 - a)[:, None]
        C = (2.0 * r2)[:, None]
        lc = l[:, None]
        best = state.best_x[None, :]
        target = np.where((np.abs(A) < 1.0), best, X[k])
        shrink = target - A * np.abs(C * target - X)
        spiral = np.abs(best - X) * np.exp(p.b * lc) * np.cos(2.0 * np.pi * lc) + best
        return np.where((prob >= 0.5)[:, None], spiral, shrink)
