r"""Harris hawks optimization (HHO), Heidari et al., Future Gener. Comput. Syst. 97 (2019) 849-872.

Per iteration, with ``t / T`` the used budget fraction (``state.progress``), the
rabbit ``X_r`` the best position found so far and ``X_m`` the per-dimension mean
vector of the current population (Eq. 2; mealpy averages over all entries to one
scalar, which is not the paper's rule), every hawk ``i`` draws the scalars
``E0 ~ U[-1, 1]``, ``q, r, r1..r5 ~ U[0, 1]`` and sets

* escaping energy ``E = E1 E0`` with ``E1 = 2 (1 - t / T)`` (Eq. 3);
* jump strength ``J = 2 (1 - r5)``.

``|E| >= 1``, exploration (Eq. 1), ``X_k`` a hawk chosen uniformly::

    q >= 0.5:  X' = X_k - r1 |X_k - 2 r2 X|
    q <  0.5:  X' = (X_r - X_m) - r3 (lb + r4 (ub - lb))

``|E| < 1``, exploitation (``dX = X_r - X``):

* ``r >= 0.5, |E| >= 0.5``, soft besiege (Eq. 4): ``X' = dX - E |J X_r - X|``;
* ``r >= 0.5, |E| < 0.5``, hard besiege (Eq. 6): ``X' = X_r - E |dX|``;
* ``r < 0.5, |E| >= 0.5``, soft besiege with progressive rapid dives (Eqs. 7-10):
  ``Y = X_r - E |J X_r - X|``, ``Z = Y + S * LF(D)``;
* ``r < 0.5, |E| < 0.5``, hard besiege with progressive rapid dives (Eqs. 11-13):
  ``Y = X_r - E |J X_r - X_m|``, ``Z = Y + S * LF(D)``;

with ``S ~ U[0, 1]^D`` and ``LF = levy_scale * u / |v|^(1 / beta)`` (Eq. 9, Mantegna,
``beta = 1.5``, ``sigma = 0.6966``; see :mod:`._levy`).  A diving hawk moves to ``Y``
if ``F(Y) < F(X)``, otherwise to ``Z`` if ``F(Z) < F(X)``, otherwise stays (an
explicit ``stays`` mask: the hawk is handed back with its current row and evaluation,
which the framework's replace selection leaves as it is); as in the
authors' code, ``Z`` is only evaluated when ``Y`` failed.  ``Y`` and ``Z`` are
evaluated through ``ctx.evaluate`` and count against the budget: one iteration
costs ``n`` evaluations plus one per hawk whose ``Y`` failed.  The other hawks move
unconditionally (``selection = "replace"``); the rabbit is the framework's best.

Parameters (Table 1 of the MTJO paper): ``beta = 1.5``; ``levy_scale = 0.01`` (Eq. 9
of the HHO paper; the authors' MATLAB ``Levy`` omits the factor, i.e. ``1.0``).

Choices (``docs/optimizers.md``): all hawks are updated from the population at the
start of the iteration (``X_m``, ``X_k`` are not refreshed hawk by hawk as in the
authors' sequential loop); dive candidates are repaired to the bounds before they
are evaluated and, if accepted, the repaired point is kept.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from mtjo_bench.framework.optimizer import Evaluated, Optimizer, OptimizerParams
from mtjo_bench.framework.problem import Evaluation

from ._levy import levy_steps

__all__ = ["HHO", "HHOParams"]


class HHOParams(OptimizerParams):
    beta: float = Field(1.5, gt=0.0, le=2.0, description="Levy-flight index of the rapid dives (Mantegna's algorithm)")
    levy_scale: float = Field(0.01, gt=0.0, description="factor in front of the Levy step, 0.01 in Eq. 9 of the HHO paper (1.0 in the authors' code)")


def _scatter(part: Evaluated, rows: np.ndarray, X: np.ndarray) -> Evaluated:
    """A full-size Evaluated holding ``part`` in ``rows`` and unevaluated rows elsewhere."""
    n = X.shape[0]
    full_X = X.copy()
    full_X[rows] = part.X
    f = np.full(n, np.inf)
    v = np.full(n, np.inf)
    f[rows] = part.fitness
    v[rows] = part.violation
    comps = {}
    for k, c in part.ev.components.items():
        full = np.full(n, np.nan)
        full[rows] = c
        comps[k] = full
    ev = np.zeros(n, dtype=bool)
    ev[rows] = part.evaluated
    return Evaluated(full_X, Evaluation(f, v, comps), ev)


class HHO(Optimizer):
    """Harris hawks optimization with counted progressive rapid dives."""

    name = "hho"
    references = ("Heidari et al., Harris hawks optimization (HHO), Future Gener. Comput. Syst. 97 (2019) 849-872",)
    Params = HHOParams
    selection = "replace"

    def step(self, state, ctx) -> Evaluated:
        p: HHOParams = self.params
        rng = state.rng
        X = state.X
        n, d = X.shape
        lo, hi = state.lower, state.upper
        rabbit = state.best_x
        Xm = X.mean(axis=0)  # per-dimension mean vector (Eq. 2)

        E = 2.0 * (1.0 - state.progress) * rng.uniform(-1.0, 1.0, n)
        q, r, r5 = rng.random(n), rng.random(n), rng.random(n)
        J = 2.0 * (1.0 - r5)
        r1, r2, r3, r4 = rng.random((4, n))[:, :, None]
        k = rng.integers(0, n, n)
        S = rng.random((n, d))
        LF = p.levy_scale * levy_steps(rng, (n, d), p.beta)

        Ec, Jc = E[:, None], J[:, None]
        explore = np.abs(E) >= 1.0
        soft = np.abs(E) >= 0.5
        dive = ~explore & (r < 0.5)

        perch = np.where(
            (q >= 0.5)[:, None],
            X[k] - r1 * np.abs(X[k] - 2.0 * r2 * X),
            (rabbit - Xm) - r3 * (lo + r4 * (hi - lo)),
        )
        besiege = np.where(
            soft[:, None],
            (rabbit - X) - Ec * np.abs(Jc * rabbit - X),
            rabbit - Ec * np.abs(rabbit - X),
        )
        Y = np.where(
            soft[:, None],
            rabbit - Ec * np.abs(Jc * rabbit - X),
            rabbit - Ec * np.abs(Jc * rabbit - Xm),
        )
        first = np.where(explore[:, None], perch, np.where(dive[:, None], Y, besiege))
        cand = ctx.evaluate(first)

        took_y = dive & cand.evaluated & ctx.better(cand.fitness, cand.violation, state.fitness, state.violation)
        z_rows = np.flatnonzero(dive & ~took_y)
        took_z = np.zeros(n, dtype=bool)
        z = None
        if z_rows.size:
            z = _scatter(ctx.evaluate(Y[z_rows] + S[z_rows] * LF[z_rows]), z_rows, X)
            took_z = z.evaluated & ctx.better(z.fitness, z.violation, state.fitness, state.violation)
        stays = dive & ~took_y & ~took_z  # Y and Z both failed: the hawk keeps its position
        moved = cand if z is None else cand.where(~dive | took_y, z)
        # a staying hawk is handed back with its current row and evaluation, so that
        # "evaluated" keeps its one meaning (False: cut by the budget)
        current = Evaluated(X.copy(), Evaluation(state.fitness.copy(), state.violation.copy(), {}),
                            np.ones(n, dtype=bool))
        return moved.where(~stays, current)
