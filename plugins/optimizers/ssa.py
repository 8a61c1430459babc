r"""Salp swarm algorithm (SSA), Mirjalili et al., Adv. Eng. Softw. 114 (2017) 163-191.

The canonical single-objective SSA.  Salps ``0 .. floor(n/2) - 1`` lead, the rest
follow in index order.  Per iteration, with ``l / L`` the used budget fraction
(``state.progress``) and ``F`` the food source (best position found so far):

* ``c1 = 2 exp(-(4 l / L)^2)`` (Eq. 3.2);
* leader ``i``, per dimension ``j``, ``c2, c3 ~ U[0, 1]`` (Eq. 3.1)::

      x_ij = F_j + c1 ((ub_j - lb_j) c2 + lb_j)   if c3 >= 0.5
      x_ij = F_j - c1 ((ub_j - lb_j) c2 + lb_j)   otherwise

* follower ``i`` (Eq. 3.4, with the paper's simplification to the mean)::

      x_i = (x_i + x_{i-1}) / 2

  where ``x_{i-1}`` is the predecessor's *new* position (the chain is updated in
  order, as in the authors' code; the first follower follows the last leader).

The chain moves unconditionally (``selection = "replace"``).  The draws are ``c2``
then ``c3``, each an (n_leaders, D) array.  SSA has no tunable parameters in its
paper; :class:`SSAParams` exposes the ``c1`` constants and the leader fraction, whose
defaults are the canonical values.

ISSA (:mod:`.issa`) reuses :func:`leader_moves` and :func:`follow_chain`.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams

__all__ = ["SSA", "SSAParams", "c1_schedule", "leader_moves", "follow_chain"]


class SSAParams(OptimizerParams):
    c1_peak: float = Field(2.0, gt=0.0, description="c1 at l = 0 in c1 = c1_peak exp(-(c1_rate l / L)^2)")
    c1_rate: float = Field(4.0, gt=0.0, description="decay rate in c1 = c1_peak exp(-(c1_rate l / L)^2)")
    leader_fraction: float = Field(0.5, gt=0.0, lt=1.0, description="fraction of the chain that leads (first floor(fraction n) salps, at least 1)")


def c1_schedule(progress: float, peak: float = 2.0, rate: float = 4.0) -> float:
    """Eq. 3.2: ``c1 = peak exp(-(rate l / L)^2)`` with ``l / L = progress``."""
    return float(peak * np.exp(-((rate * progress) ** 2)))


def leader_count(fraction: float, n: int) -> int:
    """``floor(fraction n)`` leaders, at least 1 and at most ``n``; the product is rounded to the
    nearest integer first when within 1e-9 of it (``0.3 * 30`` is 8.999999999999998 in binary)."""
    prod = fraction * n
    near = round(prod)
    whole = near if abs(prod - near) <= 1e-9 else int(np.floor(prod))
    return min(n, max(1, int(whole)))


def leader_moves(rng: np.random.Generator, food: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 c1: float, m: int) -> np.ndarray:
    """Eq. 3.1 for ``m`` leaders, shape (m, D); draws ``c2`` then ``c3``."""
    d = food.shape[0]
    c2 = rng.random((m, d))
    c3 = rng.random((m, d))
    step = c1 * ((upper - lower) * c2 + lower)
    return np.where(c3 >= 0.5, food + step, food - step)


def follow_chain(X: np.ndarray, start: int) -> np.ndarray:
    """Eq. 3.4 in place, in chain order, from row ``start`` on: ``x_i = (x_i + x_{i-1}) / 2``.

    Inherently sequential: every follower uses its predecessor's new position.
    """
    for i in range(start, X.shape[0]):
        X[i] = 0.5 * (X[i] + X[i - 1])
    return X


class SSA(Optimizer):
    """Canonical salp swarm: leaders around the food source, followers average."""

    name = "ssa"
    references = ("Mirjalili et al., Salp swarm algorithm (SSA), Adv. Eng. Softw. 114 (2017) 163-191",)
    Params = SSAParams
    selection = "replace"

    def step(self, state, ctx) -> np.ndarray:
        p: SSAParams = self.params
        n = state.n
        m = leader_count(p.leader_fraction, n)
        c1 = c1_schedule(state.progress, p.c1_peak, p.c1_rate)
        X = state.X.copy()
        X[:m] = leader_moves(state.rng, state.best_x, state.lower, state.upper, c1, m)
        return follow_chain(X, m)
