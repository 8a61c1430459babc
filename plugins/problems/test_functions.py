"""Standard continuous test functions, vectorized over the population.

Every function takes ``X`` of shape (n, d) and returns shape (n,); optimum value 0.
Default bounds are the customary ones; ``lower``/``upper`` override them.
"""

from __future__ import annotations

from typing import Callable, ClassVar

import numpy as np
from pydantic import Field, model_validator

from mtjo_bench.framework.problem import Evaluation, Problem, ProblemParams

__all__ = ["TEST_FUNCTIONS", "TestFunction"]


class TestFunctionParams(ProblemParams):
    dim: int = Field(10, ge=1, le=100_000, description="number of decision variables")
    lower: float | None = Field(None, description="lower bound of every variable (default: the function's customary one)")
    upper: float | None = Field(None, description="upper bound of every variable (default: the function's customary one)")

    @model_validator(mode="after")
    def _order(self) -> "TestFunctionParams":
        if self.lower is not None and self.upper is not None and not self.lower < self.upper:
            raise ValueError(f"lower ({self.lower}) must be below upper ({self.upper})")
        return self


def _sphere(X: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", X, X)


def _rastrigin(X: np.ndarray) -> np.ndarray:
    return 10.0 * X.shape[1] + np.sum(X * X - 10.0 * np.cos(2 * np.pi * X), axis=1)


def _rosenbrock(X: np.ndarray) -> np.ndarray:
    a, b = X[:, :-1], X[:, 1:]
    return np.sum(100.0 * (b - a * a) ** 2 + (1.0 - a) ** 2, axis=1)


def _ackley(X: np.ndarray) -> np.ndarray:
    d = X.shape[1]
    s1 = np.sqrt(np.sum(X * X, axis=1) / d)
    s2 = np.sum(np.cos(2 * np.pi * X), axis=1) / d
    return -20.0 * np.exp(-0.2 * s1) - np.exp(s2) + 20.0 + np.e


def _griewank(X: np.ndarray) -> np.ndarray:
    i = np.sqrt(np.arange(1, X.shape[1] + 1))
    return 1.0 + np.sum(X * X, axis=1) / 4000.0 - np.prod(np.cos(X / i), axis=1)


def _schwefel(X: np.ndarray) -> np.ndarray:
    return 418.9828872724338 * X.shape[1] - np.sum(X * np.sin(np.sqrt(np.abs(X))), axis=1)


class TestFunction(Problem):
    """Base of the test functions (not registered itself)."""

    __test__ = False  # not a pytest class
    Params = TestFunctionParams
    default_bounds: ClassVar[tuple[float, float]] = (-5.0, 5.0)
    function: ClassVar[Callable[[np.ndarray], np.ndarray]]
    optimum: ClassVar[float] = 0.0

    def __init__(self, params: TestFunctionParams) -> None:
        super().__init__(params)
        lo = params.lower if params.lower is not None else self.default_bounds[0]
        hi = params.upper if params.upper is not None else self.default_bounds[1]
        self._lo = np.full(params.dim, float(lo))
        self._hi = np.full(params.dim, float(hi))

    def bounds(self, agent: int = 0) -> tuple[np.ndarray, np.ndarray]:
        return self._lo.copy(), self._hi.copy()

    def evaluate(self, X, agent=0, team=None) -> Evaluation:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self._lo.shape[0]:
            raise ValueError(f"{self.name}: expected X of shape (n, {self._lo.shape[0]}), got {X.shape}")
        f = type(self).function(X)
        return Evaluation(f, np.zeros_like(f), {})


def _make(name: str, fn, bounds: tuple[float, float], doc: str) -> type[TestFunction]:
    return type(name.capitalize(), (TestFunction,), {
        "name": name, "function": staticmethod(fn), "default_bounds": bounds, "__doc__": doc,
        "__module__": __name__,
    })


TEST_FUNCTIONS: tuple[type[TestFunction], ...] = (
    _make("sphere", _sphere, (-100.0, 100.0), "Sphere: sum x_i^2; unimodal, separable; bounds [-100, 100]."),
    _make("rastrigin", _rastrigin, (-5.12, 5.12), "Rastrigin: 10 d + sum(x^2 - 10 cos 2 pi x); multimodal; bounds [-5.12, 5.12]."),
    _make("rosenbrock", _rosenbrock, (-30.0, 30.0), "Rosenbrock: sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2; curved valley; bounds [-30, 30]."),
    _make("ackley", _ackley, (-32.768, 32.768), "Ackley: multimodal with a narrow global basin; bounds [-32.768, 32.768]."),
    _make("griewank", _griewank, (-600.0, 600.0), "Griewank: 1 + sum x^2/4000 - prod cos(x_i/sqrt i); bounds [-600, 600]."),
    _make("schwefel", _schwefel, (-500.0, 500.0), "Schwefel 2.26: 418.98 d - sum x sin sqrt|x|; deceptive; bounds [-500, 500]."),
)
