"""Uniform random search: the floor every optimizer must clear."""

from __future__ import annotations

import numpy as np

from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams


class RandomSearchParams(OptimizerParams):
    """Random search has no parameters."""


class RandomSearch(Optimizer):
    """Uniform random sampling inside the bounds; keeps the best seen (greedy per row)."""

    name = "random_search"
    Params = RandomSearchParams
    selection = "greedy"

    def step(self, state, ctx) -> np.ndarray:
        return state.lower + state.rng.random(state.X.shape) * state.span
