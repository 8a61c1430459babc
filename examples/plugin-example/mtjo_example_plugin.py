"""A third-party optimizer for mtjo-bench: a Gaussian evolution strategy."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from mtjo_bench import Optimizer, OptimizerParams, hookimpl


class GaussianESParams(OptimizerParams):
    sigma_start: float = Field(0.3, gt=0, description="step size at the start, as a fraction of the span")
    sigma_end: float = Field(0.01, gt=0, description="step size at the end of the budget")


class GaussianES(Optimizer):
    """Gaussian evolution strategy: every individual samples around the global best."""

    name = "gaussian_es"
    Params = GaussianESParams
    selection = "greedy"  # the framework keeps the better of old and new per row

    def step(self, state, ctx) -> np.ndarray:
        p = self.params
        sigma = p.sigma_start * (p.sigma_end / p.sigma_start) ** state.progress
        noise = state.rng.normal(size=state.X.shape) * sigma * state.span
        return state.best_x + noise  # the framework repairs bounds and evaluates


@hookimpl
def mtjo_register_optimizers(registry) -> None:
    registry.add(GaussianES)
