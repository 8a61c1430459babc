r"""Improved salp swarm algorithm (ISSA): a documented RECONSTRUCTION.

The MTJO paper compares against an "improved SSA" (its refs. [37, 38]; Mathematics
2024, 12, 48) with the two settings ``p_foll = 0.2`` and ``p_pion = 0.3`` and nothing
else.  That paper is not available to this project, so the update rule below is
**not** the published ISSA: it is canonical SSA (:mod:`.ssa`) plus an improvement
designed here so that both ratios have a clear, testable meaning.  Results labelled
ISSA must be read as "SSA with pioneer/follower ratios", not as the published method.

Per iteration, with ``F`` the food source (best found so far) and ``c1`` the canonical
schedule ``2 exp(-(4 l / L)^2)``:

1. **ranked chain** - the salps are ordered best first under the run's comparison rule
   (by current fitness with the default rule; ties by index), so the chain runs from
   good to poor salps;
2. **pioneers** (ratio ``p_pion``) - the first ``m = max(1, floor(p_pion n))`` salps of
   the ranked chain are leaders and move by canonical Eq. 3.1 around ``F`` (``c2`` and
   ``c3`` per dimension, ``c3 >= 0.5`` adds);
3. **followers** - every other salp draws ``u ~ U[0, 1]``; with probability ``p_foll``
   (``u < p_foll``) it is a *food follower* and moves straight towards the food source,
   ``x' = x + r (F - x)`` with ``r ~ U[0, 1]^D``; otherwise it is a chain follower,
   ``x' = (x + x'_prev) / 2`` with ``x'_prev`` its predecessor's new position in the
   ranked chain (canonical Eq. 3.4).  A food follower's new position is also what
   its successor follows.

``p_pion = 0.5, p_foll = 0`` gives canonical SSA on a fitness-ranked chain.  The
swarm moves unconditionally (``selection = "replace"``), as in SSA.  Draws, in
order: leader ``c2`` and ``c3`` (m, D), ``u`` (n - m), ``r`` (n - m, D).

Parameters: ``p_pion = 0.3``, ``p_foll = 0.2`` (Table 1 of the MTJO paper).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams

from .ssa import c1_schedule, leader_count, leader_moves

__all__ = ["ISSA", "ISSAParams"]


class ISSAParams(OptimizerParams):
    p_pion: float = Field(0.3, gt=0.0, lt=1.0, description="pioneer ratio: fraction of the fitness-ranked chain that leads around the food source (at least 1 salp)")
    p_foll: float = Field(0.2, ge=0.0, le=1.0, description="probability that a follower moves straight towards the food source instead of averaging with its predecessor")


class ISSA(Optimizer):
    """Reconstructed improved SSA: ranked chain, pioneer ratio, food followers."""

    name = "issa"
    Params = ISSAParams
    selection = "replace"

    def step(self, state, ctx) -> np.ndarray:
        p: ISSAParams = self.params
        rng = state.rng
        n, d = state.X.shape
        m = leader_count(p.p_pion, n)  # as SSA counts its leaders
        c1 = c1_schedule(state.progress)
        order = ranking(state.fitness, state.violation, ctx.comparison)
        chain = state.X[order].copy()
        food = state.best_x
        chain[:m] = leader_moves(rng, food, state.lower, state.upper, c1, m)
        u = rng.random(n - m)
        r = rng.random((n - m, d))
        to_food = chain[m:] + r * (food - chain[m:])
        for j, i in enumerate(range(m, n)):
            chain[i] = to_food[j] if u[j] < p.p_foll else 0.5 * (chain[i] + chain[i - 1])
        out = np.empty_like(chain)
        out[order] = chain
        return out
