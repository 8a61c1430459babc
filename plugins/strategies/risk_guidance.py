r"""G: risk-opposition collaborative guidance (Eqs. 17-21), on hook point ``guidance``.

Per iteration, with ``eta = state.progress`` (``t / T``) and ``D_bar`` the mean span
of the bounds:

1. high-risk set ``H``: the worst ``high_risk_ratio`` of the population, by rank
   under the run's comparison rule (so ``+inf`` fitness values are simply the
   worst ranks); its centre ``x_h`` (Eq. 17);
2. ``d_o = (x_best - x_h) / ||x_best - x_h||`` (Eq. 18); when the distance is below
   ``min_separation * D_bar`` the original guidance is kept unchanged;
3. ``x_o = clip(x_best + L_o d_o)`` (Eq. 19) with
   ``L_o = D_bar (step_base + step_stage eta + step_stall min(stall / stall_window, 1))``;
4. ``x_g = (1 - mu) x_best + mu x_o`` (Eq. 20) with
   ``mu = fusion_max (mu_floor + (1 - mu_floor) pressure)``,
   ``pressure = max(eta, min(stall / stall_window, 1))``, so ``mu <= fusion_max``;
5. every guidance point is corrected, ``B_i = B0_i + chi D_bar e_i`` (Eq. 21), ``B0_i``
   the original TJO guidance ``(1 - eta) s_i + eta o`` (the paper: "the basic guidance
   position of the i-th individual in the original TJO"), ``e_i`` the unit vector from
   ``x_i`` to ``x_g`` and ``chi = w_dir (1 - eta)^chi_power``.  ``x_g`` acts only
   through ``e_i``; ``replace_centre = true`` (not the paper) also makes it TJO's
   centre ``o``.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Strategy, StrategyParams

__all__ = ["RiskGuidance", "RiskGuidanceParams"]


class RiskGuidanceParams(StrategyParams):
    high_risk_ratio: float = Field(0.25, gt=0.0, lt=1.0, description="fraction of the population, worst by rank, forming the high-risk set H (Table 1: 0.25)")
    fusion_max: float = Field(0.10, ge=0.0, le=1.0, description="upper bound of the fusion coefficient mu (Table 1: 0.10)")
    w_dir: float = Field(0.18, ge=0.0, le=10.0, description="direction correction weight at t = 0; chi = w_dir (1 - t/T)^chi_power (Table 1: 0.18)")
    chi_power: float = Field(1.0, ge=0.0, le=10.0, description="exponent of the (1 - t/T) decay of chi; 1 is the paper's linear decay, 0 keeps chi = w_dir")
    mu_floor: float = Field(0.3, ge=0.0, le=1.0, description="mu / fusion_max at the start of an unstalled search; rises linearly to 1 with the search pressure")
    step_base: float = Field(0.05, ge=0.0, le=10.0, description="L_o / D_bar at the start of an unstalled search")
    step_stage: float = Field(0.10, ge=0.0, le=10.0, description="increase of L_o / D_bar from t = 0 to t = T")
    step_stall: float = Field(0.10, ge=0.0, le=10.0, description="increase of L_o / D_bar at full stagnation (stall >= stall_window)")
    stall_window: int = Field(10, ge=1, le=100_000, description="stall count (iterations without improvement of the best) at which stagnation saturates")
    min_separation: float = Field(1e-6, ge=0.0, le=1.0, description="skip the correction when ||x_best - x_h|| < min_separation * D_bar")
    replace_centre: bool = Field(False, description="also hand x_g to the optimizer as its guidance centre o; false follows Eq. 21, where B0_i is the original TJO guidance and x_g enters only through e_i")


class RiskGuidance(Strategy):
    """Risk-opposition guidance: pull guidance away from the worst individuals' centre (Eqs. 17-21)."""

    name = "risk_guidance"
    references = ("the MTJO paper, Eqs. 17-21 (risk-opposition collaborative guidance)",)
    Params = RiskGuidanceParams
    requires = frozenset({"guidance"})

    def __init__(self, params: RiskGuidanceParams) -> None:
        super().__init__(params)
        self._xg: np.ndarray | None = None

    @property
    def x_g(self) -> np.ndarray | None:
        """The risk-opposition guidance centre of the current iteration (Eq. 20), or None."""
        return None if self._xg is None else self._xg.copy()

    # -- the pieces, public for tests -------------------------------------
    def high_risk_centre(self, state, comparison: str) -> np.ndarray:
        """Centre of the worst ``high_risk_ratio`` rows (Eq. 17), by rank."""
        n = state.n
        order = ranking(state.fitness, state.violation, comparison)
        n_h = min(n, max(1, math.ceil(self.params.high_risk_ratio * n)))
        return state.X[order[n - n_h:]].mean(axis=0)

    def fusion(self, state) -> float:
        """The fusion coefficient ``mu`` (never above ``fusion_max``)."""
        p: RiskGuidanceParams = self.params
        pressure = max(float(state.progress), min(state.stall / p.stall_window, 1.0))
        pressure = min(max(pressure, 0.0), 1.0)
        return p.fusion_max * (p.mu_floor + (1.0 - p.mu_floor) * pressure)

    def step_length(self, state, d_bar: float) -> float:
        p: RiskGuidanceParams = self.params
        stall = min(state.stall / p.stall_window, 1.0)
        return d_bar * (p.step_base + p.step_stage * float(state.progress) + p.step_stall * stall)

    def chi(self, progress: float) -> float:
        p: RiskGuidanceParams = self.params
        return p.w_dir * (1.0 - min(max(float(progress), 0.0), 1.0)) ** p.chi_power

    # -- hook point "guidance" ---------------------------------------------
    def guidance_centre(self, state, ctx, centre):
        p: RiskGuidanceParams = self.params
        self._xg = None
        d_bar = float(np.mean(state.span))
        best = state.best_x
        diff = best - self.high_risk_centre(state, ctx.comparison)
        dist = float(np.linalg.norm(diff))
        if not math.isfinite(dist) or dist < p.min_separation * d_bar or dist == 0.0:
            self.count("skipped_close")
            return centre
        d_o = diff / dist
        L_o = self.step_length(state, d_bar)
        x_o = np.clip(best + L_o * d_o, state.lower, state.upper)
        mu = self.fusion(state)
        self._xg = (1.0 - mu) * best + mu * x_o
        self.count("applied")
        self.count("mu_sum", mu)
        self.stats["mu_last"] = mu
        self.stats["step_last"] = L_o
        return self._xg.copy() if p.replace_centre else centre

    def guidance_points(self, state, ctx, guides):
        if self._xg is None:
            return guides
        d_bar = float(np.mean(state.span))
        chi = self.chi(state.progress)
        towards = self._xg[None, :] - state.X
        norm = np.linalg.norm(towards, axis=1, keepdims=True)
        e = np.divide(towards, norm, out=np.zeros_like(towards), where=norm > 0)
        self.stats["chi_last"] = chi
        return guides + chi * d_bar * e
