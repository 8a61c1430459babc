"""Shared helpers of the strategy tests: a hand-built search state and context."""

from __future__ import annotations

import numpy as np

from mtjo_bench.framework.loop import Context, _evaluate_initial, _initial_state
from mtjo_bench.framework.optimizer import framework_set
from mtjo_bench.framework.problem import BlockInfo, Evaluation, Problem, ProblemParams


def make_state(problem: Problem, n: int, seed: int = 0, strategies=(), X: np.ndarray | None = None,
               comparison: str = "fitness", max_evaluations: int | None = None):
    """A Context and SearchState after initialisation, as run_search builds them."""
    rng = np.random.default_rng(seed)
    st = _initial_state(problem, 0, n, rng, comparison)
    ctx = Context(problem=problem, agent=0, state=st, team=[], max_evaluations=max_evaluations,
                  strategies=strategies, rng=rng)
    if X is not None:
        framework_set(st, "X", X)
    _evaluate_initial(ctx)
    return ctx, st


class BlockProblemParams(ProblemParams):
    blocks: int = 5


class BlockSphere(Problem):
    """Sphere on 2K variables laid out like the UAV encoding: y'_1..y'_K, z'_1..z'_K.

    Block risks are deterministic functions of X: ``obstacle`` is high for low z',
    ``cooperation`` for large |y'|, plus a ``smoothness`` key deliberately out of
    [0, 1] (the strategy must clip it).
    """

    name = "block_sphere"
    Params = BlockProblemParams

    def bounds(self, agent=0):
        d = 2 * self.params.blocks
        return np.full(d, -10.0), np.full(d, 10.0)

    def evaluate(self, X, agent=0, team=None):
        X = np.asarray(X, dtype=float)
        f = np.sum(X * X, axis=1)
        return Evaluation(f, np.zeros_like(f), {})

    def block_info(self, agent=0):
        K = self.params.blocks
        return BlockInfo(tuple((k, K + k) for k in range(K)))

    def block_risks(self, X, agent=0, team=None):
        X = np.atleast_2d(X)
        K = self.params.blocks
        y, z = X[:, :K], X[:, K:]
        return {
            "obstacle": np.clip((-z) / 10.0, 0.0, 1.0),
            "cooperation": np.abs(y) / 10.0,
            "smoothness": 1.5 * np.abs(np.gradient(z, axis=1)) - 0.2,
        }
