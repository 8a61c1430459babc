r"""Fourier transform optimizer (FTO): a RECONSTRUCTION from its published description.

The MTJO paper compares against a "recently proposed physics-inspired FTO" (its ref.
[39], 2026) and gives only its settings: search in the solution and the frequency
domain through a DFT, frequency filtering with a cutoff decreasing from 0.9 to 0.1,
differential frequency mixing with factor 0.5, a Levy-flight perturbation with
``beta = 1.5`` and ``alpha0 = 0.1``, and an elite ratio of 0.1.  No equations were
available, so the rule below is **designed here** from that description; it is not
the published FTO.

Each solution ``x`` (length ``D``) is treated as a signal over its coordinates; its
spectrum is ``S = rfft(x)`` (``numpy.fft.rfft``, ``K = D // 2 + 1`` bins).  Per
iteration, with ``eta = t / T`` the used budget fraction and ``x_best`` the best
position found so far:

1. cutoff ``kappa = kappa_start + (kappa_end - kappa_start) eta`` (0.9 -> 0.1) and the
   low-pass mask ``M_k = 1`` for the lowest ``ceil(kappa K)`` bins (at least the DC
   bin), 0 above;
2. the elite set ``E`` is the best ``max(1, ceil(elite_ratio n))`` members under the
   run's comparison rule (by fitness with the default rule);
3. every member ``i`` draws an elite ``e`` uniformly from ``E`` and two distinct
   members ``a != b`` uniformly from the population (in that order) and mixes in the
   frequency domain (differential frequency mixing, factor ``phi = 0.5``)::

       dS_i = M * (phi (S_e - S_i) + phi (S_a - S_b))
       y_i  = irfft(S_i + dS_i, n = D)

   Early on most of the spectrum moves (broad, detailed steps); late, only the
   coarse low-frequency content of the difference is exchanged;
4. solution-domain Levy perturbation (cuckoo-search form, step relative to the best)::

       z_i = y_i + alpha0 * L_i * (y_i - x_best),   L_i ~ Levy(beta) per dimension

   (Mantegna's algorithm, :mod:`._levy`; drawn after the indices of step 3);
5. the framework repairs the bounds, evaluates and keeps the better of old and new
   per member (``selection = "greedy"``).

Because the DFT is linear and invertible, step 3 without the mask is the
solution-domain move ``x + phi (x_e - x) + phi (x_a - x_b)``; the filter is what makes
the frequency-domain search different from differential evolution.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams

from ._levy import levy_steps

__all__ = ["FTO", "FTOParams", "cutoff_mask"]


class FTOParams(OptimizerParams):
    kappa_start: float = Field(0.9, gt=0.0, le=1.0, description="fraction of the spectrum kept by the frequency filter at t = 0")
    kappa_end: float = Field(0.1, gt=0.0, le=1.0, description="fraction of the spectrum kept by the frequency filter at t = T (linear in between)")
    mixing: float = Field(0.5, gt=0.0, le=2.0, description="differential frequency mixing factor phi")
    beta: float = Field(1.5, gt=0.0, le=2.0, description="Levy-flight index (Mantegna's algorithm)")
    alpha0: float = Field(0.1, ge=0.0, description="Levy step scale: z = y + alpha0 L (y - x_best)")
    elite_ratio: float = Field(0.1, gt=0.0, le=1.0, description="fraction of the population (at least one) used as elite mixing partners")


def cutoff_mask(d: int, kappa: float) -> np.ndarray:
    """Low-pass mask over the ``d // 2 + 1`` rfft bins keeping ``ceil(kappa K)`` bins (>= 1)."""
    K = d // 2 + 1
    keep = min(K, max(1, math.ceil(kappa * K - 1e-12)))
    mask = np.zeros(K)
    mask[:keep] = 1.0
    return mask


class FTO(Optimizer):
    """Reconstructed Fourier transform optimizer (filtered spectral mixing + Levy)."""

    name = "fto"
    Params = FTOParams
    selection = "greedy"

    def step(self, state, ctx) -> np.ndarray:
        p: FTOParams = self.params
        rng = state.rng
        X = state.X
        n, d = X.shape
        kappa = p.kappa_start + (p.kappa_end - p.kappa_start) * state.progress
        mask = cutoff_mask(d, kappa)
        n_elite = min(n, max(1, math.ceil(p.elite_ratio * n - 1e-12)))
        elite = ranking(state.fitness, state.violation, ctx.comparison)[:n_elite]
        e = elite[rng.integers(0, n_elite, n)]
        a = rng.integers(0, n, n)
        b = (a + 1 + rng.integers(0, max(n - 1, 1), n)) % n if n > 1 else a
        S = np.fft.rfft(X, axis=1)
        dS = mask * (p.mixing * (S[e] - S) + p.mixing * (S[a] - S[b]))
        Y = np.fft.irfft(S + dS, n=d, axis=1)
        L = levy_steps(rng, (n, d), p.beta)
        return Y + p.alpha0 * L * (Y - state.best_x)
