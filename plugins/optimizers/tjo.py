r"""Traffic Jam Optimizer (TJO), as specified in the MTJO paper, Section 3.1.

Per iteration ``t`` with ``eta = t / T`` (``state.progress``: the used fraction of the
budget, so an evaluation budget works too), for every driver ``i``:

1. guidance ``x*_i = (1 - eta) s_i + eta o`` (``s_i`` personal best, ``o`` global best);
2. autonomous driving ``omega_i = gamma (1 - eta) exp(-eta) sin(r3) cos(r4)`` with
   ``r3, r4 ~ U[0, 2 pi]`` one scalar per driver, and
   ``x_I = x*_i + omega_i (r2 (u - l) + l)``, ``r2 ~ U[0, 1]^D``;
3. self-adjustment, in place and drivers in order, partner ``k`` uniform over all
   drivers (``k = i`` allowed): if ``R > 0.5``,
   ``x_II = x_I + gamma sin(r5) (x_I[k] - x_I)``, else
   ``x_II = x_I + gamma sin(r6) (x*_k - x_I)``, ``r5, r6 ~ U[0, pi]`` scalars;
4. enforcement ``x_III = x*_i + alpha sin(r7) (x*_i - x_II)``, ``r7 ~ U[0, 2 pi]`` scalar;
5. the framework clips to the bounds (Eq. 15), evaluates and keeps the better of old
   and new per driver (greedy, Eq. 16), refreshing ``s`` and ``o``.

Hook point ``guidance``: strategies may move the centre ``o`` and then the per-driver
guidance points ``x*`` (MTJO's risk-opposition guidance does).

Schedules (CHOOSE, ``docs/choices.md``): the paper's text gives ``gamma`` 1.5 -> 0.5
and ``alpha`` 0.5 -> 1.5 (Eqs. 12, 14), its Table 1 "a_t and c_t decrease linearly from
2 to 0". The default is ``table1``, the configuration the reported experiments state;
``text`` and ``custom`` (any linear start/end pair) are one parameter away.
Scalars per driver for ``r3..r7`` are a reconstruction choice (the paper does not
say whether they are drawn per dimension).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams

_SCHEDULES = {"table1": (2.0, 0.0, 2.0, 0.0), "text": (1.5, 0.5, 0.5, 1.5)}


class TJOParams(OptimizerParams):
    schedule: Literal["table1", "text", "custom"] = Field(
        "table1", description="'table1': gamma and alpha 2 -> 0; 'text': gamma 1.5 -> 0.5, alpha 0.5 -> 1.5; 'custom': the four values below")
    gamma_start: float | None = Field(None, ge=0, description="gamma at eta = 0 (custom schedule)")
    gamma_end: float | None = Field(None, ge=0, description="gamma at eta = 1 (custom schedule)")
    alpha_start: float | None = Field(None, ge=0, description="alpha at eta = 0 (custom schedule)")
    alpha_end: float | None = Field(None, ge=0, description="alpha at eta = 1 (custom schedule)")
    adjust_threshold: float = Field(0.5, ge=0, le=1, description="R above this follows a driver's new position, else its guidance")

    @model_validator(mode="after")
    def _custom(self) -> "TJOParams":
        vals = (self.gamma_start, self.gamma_end, self.alpha_start, self.alpha_end)
        if self.schedule == "custom" and any(v is None for v in vals):
            raise ValueError("schedule 'custom' needs gamma_start, gamma_end, alpha_start and alpha_end")
        if self.schedule != "custom" and any(v is not None for v in vals):
            raise ValueError(f"gamma_*/alpha_* are only used with schedule = 'custom' (schedule is {self.schedule!r})")
        return self

    def coefficients(self, eta: float) -> tuple[float, float]:
        g0, g1, a0, a1 = _SCHEDULES.get(self.schedule) or (self.gamma_start, self.gamma_end, self.alpha_start, self.alpha_end)
        return g0 + (g1 - g0) * eta, a0 + (a1 - a0) * eta


class TJO(Optimizer):
    """Traffic Jam Optimizer (guidance, autonomous driving, self-adjustment, enforcement)."""

    name = "tjo"
    references = ("the MTJO paper, Section 3.1 (the Traffic Jam Optimizer as it specifies it)",)
    Params = TJOParams
    hook_points = frozenset({"guidance"})
    selection = "greedy"

    def step(self, state, ctx) -> np.ndarray:
        p: TJOParams = self.params
        rng = state.rng
        n, d = state.X.shape
        eta = state.progress
        gamma, alpha = p.coefficients(eta)
        lo, hi = state.lower, state.upper
        centre = ctx.guidance_centre(state.best_x.copy())
        guides = (1.0 - eta) * state.pbest_X + eta * centre[None, :]
        guides = ctx.guidance_points(guides)
        # 2. autonomous driving
        r3 = rng.uniform(0.0, 2 * np.pi, n)
        r4 = rng.uniform(0.0, 2 * np.pi, n)
        omega = gamma * (1.0 - eta) * np.exp(-eta) * np.sin(r3) * np.cos(r4)
        r2 = rng.random((n, d))
        X1 = guides + omega[:, None] * (r2 * (hi - lo) + lo)
        # 3. self-adjustment, in place, drivers in order
        R = rng.random(n)
        partners = rng.integers(0, n, n)
        r56 = rng.uniform(0.0, np.pi, n)
        X2 = self_adjust(X1, guides, R > p.adjust_threshold, partners, gamma * np.sin(r56))
        # 4. enforcement
        r7 = rng.uniform(0.0, 2 * np.pi, n)
        return guides + alpha * np.sin(r7)[:, None] * (guides - X2)


def self_adjust(X1: np.ndarray, guides: np.ndarray, follow: np.ndarray, partners: np.ndarray,
                coef: np.ndarray) -> np.ndarray:
    """Step 3 exactly as the in-place loop over drivers ``i = 0..n-1`` computes it.

    Driver ``i`` moves ``x_i += coef_i (target - x_i)`` with target ``x[k]`` (``follow``)
    or ``x*_k``.  In the sequential loop ``x[k]`` is already updated when ``k < i`` and
    still the autonomous-driving position otherwise, so a driver depends on another
    one's result only when it follows an earlier driver.  Drivers are updated in waves
    of that dependency depth, each wave vectorized; every row gets the same operations
    on the same operands as in the loop, so the result is bit-identical.
    """
    n = X1.shape[0]
    dep = follow & (partners < np.arange(n))
    depth = [0] * n
    for i, (d, k) in enumerate(zip(dep.tolist(), partners.tolist())):
        if d:
            depth[i] = depth[k] + 1
    depth = np.asarray(depth)
    out = X1.copy()
    target = np.where(follow[:, None], X1[partners], guides[partners])
    for w in range(int(depth.max()) + 1 if n else 0):
        rows = np.flatnonzero(depth == w)
        t = out[partners[rows]] if w else target[rows]
        out[rows] = X1[rows] + coef[rows, None] * (t - X1[rows])
    return out
