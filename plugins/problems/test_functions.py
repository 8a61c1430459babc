"""Standard continuous test functions, vectorized over the population.

Every function takes ``X`` of shape (n, d) and returns shape (n,); optimum value 0.
Default bounds are the customary ones; ``lower``/``upper`` override them.

**Instances.**  By default each ``instance`` moves the optimum: a seeded shift puts
it at a point drawn uniformly from the inner 80 % of the box (as BBOB draws its
optima from ``[-4, 4]`` in ``[-5, 5]``), so a search that drifts to the centre of
the box gains nothing.  ``rotate = true`` adds a seeded random rotation around the
optimum (non-separable variant).  The unshifted textbook form, optimum at the
origin (Rosenbrock: at ``1``), needs the explicit switch ``shift = false``.
Schwefel 2.26 is only defined as a benchmark on ``[-500, 500]``; its instances
mirror coordinates (optimum at ``+-420.97`` per coordinate) instead of translating,
and it cannot be rotated.  The transformation is a pure function of the function
name, ``dim`` and ``instance``: the same instance is the same problem everywhere.
"""

from __future__ import annotations

import math
import zlib
from typing import Any, Callable, ClassVar, Mapping

import numpy as np
from pydantic import Field, model_validator

from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.problem import Evaluation, Problem, ProblemParams

__all__ = ["TEST_FUNCTIONS", "TestFunction"]

#: largest dimension a rotation is offered for (a dense d x d matrix per problem)
MAX_ROTATED_DIM = 2000


class TestFunctionParams(ProblemParams):
    dim: int = Field(10, ge=1, le=100_000, description="number of decision variables")
    lower: float | None = Field(None, description="lower bound of every variable (default: the function's customary one)")
    upper: float | None = Field(None, description="upper bound of every variable (default: the function's customary one)")
    instance: int = Field(1, ge=1, description="instance id >= 1: the seed of the shift (and rotation)")
    shift: bool = Field(True, description="move the optimum off the centre, per instance; false: the textbook form")
    rotate: bool = Field(False, description="also rotate the function around its optimum, per instance")

    @model_validator(mode="after")
    def _order(self) -> "TestFunctionParams":
        if self.lower is not None and self.upper is not None and not self.lower < self.upper:
            raise ValueError(f"lower ({self.lower}) must be below upper ({self.upper})")
        if self.lower is not None and self.upper is not None and not math.isfinite(self.upper - self.lower):
            raise ValueError(f"upper - lower ({self.upper:g} - {self.lower:g}) overflows to infinity; give bounds "
                             "less than about 1.8e308 apart")
        if self.rotate and self.dim > MAX_ROTATED_DIM:
            raise ValueError(f"rotate = true needs dim <= {MAX_ROTATED_DIM} (a dense rotation); got dim = {self.dim}. "
                             "Lower dim or set rotate = false")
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
    expandable: ClassVar[tuple[str, ...]] = ("instance", "dim")
    default_bounds: ClassVar[tuple[float, float]] = (-5.0, 5.0)
    function: ClassVar[Callable[[np.ndarray], np.ndarray]]
    #: where the untransformed function has its minimum (per coordinate)
    native_optimum: ClassVar[float] = 0.0
    #: instances mirror coordinates instead of translating (Schwefel)
    mirror: ClassVar[bool] = False
    optimum_value: ClassVar[float] = 0.0
    #: fewest variables the function is defined for (Rosenbrock couples neighbours: 2)
    min_dim: ClassVar[int] = 1

    def __init__(self, params: TestFunctionParams) -> None:
        super().__init__(params)
        lo = params.lower if params.lower is not None else self.default_bounds[0]
        hi = params.upper if params.upper is not None else self.default_bounds[1]
        d = params.dim
        self._lo = np.full(d, float(lo))
        self._hi = np.full(d, float(hi))
        self._check(params)
        rng = np.random.default_rng(np.random.SeedSequence([zlib.crc32(self.name.encode()), d, params.instance]))
        self._sign = np.ones(d)
        if params.shift and self.mirror:
            self._sign = np.where(rng.random(d) < 0.5, -1.0, 1.0)
            self._x_opt = self._sign * self.native_optimum
        elif params.shift:
            span = self._hi - self._lo
            self._x_opt = self._lo + 0.1 * span + 0.8 * span * rng.random(d)
        else:
            self._x_opt = np.full(d, float(self.native_optimum))
        self._rotation = None
        if params.rotate:
            q, r = np.linalg.qr(rng.standard_normal((d, d)))
            self._rotation = q * np.sign(np.diag(r))  # Haar-distributed orthogonal matrix

    @classmethod
    def _check(cls, params: TestFunctionParams) -> None:
        if params.dim < cls.min_dim:
            raise ConfigError(f"dim: {cls.name} is defined for at least {cls.min_dim} variables (in fewer it is "
                              f"constant); got dim = {params.dim}. Set dim >= {cls.min_dim}")
        if params.rotate and cls.mirror:
            raise ConfigError(f"rotate: {cls.name} cannot be rotated (rotated, it leaves the box where its "
                              "minimum is 0); got rotate = true. Set rotate = false")

    @classmethod
    def resolve_params(cls, raw: Mapping[str, Any], base_dir: Any = None) -> dict[str, Any]:
        params = cls.Params.model_validate(dict(raw))
        cls._check(params)
        return params.model_dump(mode="json")

    def bounds(self, agent: int = 0) -> tuple[np.ndarray, np.ndarray]:
        return self._lo.copy(), self._hi.copy()

    def optimum(self, agent: int = 0) -> float | None:
        """0 when the optimum lies inside the box (always, for shifted instances)."""
        inside = np.all((self._x_opt >= self._lo) & (self._x_opt <= self._hi))
        return float(self.optimum_value) if inside else None

    def optimum_x(self) -> np.ndarray:
        """Location of this instance's optimum, shape (d,)."""
        return self._x_opt.copy()

    def evaluate(self, X, agent=0, team=None) -> Evaluation:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self._lo.shape[0]:
            raise ValueError(f"{self.name}: expected X of shape (n, {self._lo.shape[0]}), got {X.shape}")
        if self.mirror:
            Z = X * self._sign
        else:
            Z = X - self._x_opt
            if self._rotation is not None:
                Z = Z @ self._rotation.T
            if self.native_optimum != 0.0:
                Z = Z + self.native_optimum
        f = type(self).function(Z)
        return Evaluation(f, np.zeros_like(f), {})


def _make(name: str, fn, bounds: tuple[float, float], doc: str, native: float = 0.0,
          mirror: bool = False, min_dim: int = 1) -> type[TestFunction]:
    return type(name.capitalize(), (TestFunction,), {
        "name": name, "function": staticmethod(fn), "default_bounds": bounds, "__doc__": doc,
        "__module__": __name__, "native_optimum": native, "mirror": mirror, "min_dim": min_dim,
    })


TEST_FUNCTIONS: tuple[type[TestFunction], ...] = (
    _make("sphere", _sphere, (-100.0, 100.0), "Sphere: sum x_i^2; unimodal, separable; bounds [-100, 100]."),
    _make("rastrigin", _rastrigin, (-5.12, 5.12), "Rastrigin: 10 d + sum(x^2 - 10 cos 2 pi x); multimodal; bounds [-5.12, 5.12]."),
    _make("rosenbrock", _rosenbrock, (-30.0, 30.0), "Rosenbrock: sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2; curved valley; bounds [-30, 30]; dim >= 2.",
          native=1.0, min_dim=2),
    _make("ackley", _ackley, (-32.768, 32.768), "Ackley: multimodal with a narrow global basin; bounds [-32.768, 32.768]."),
    _make("griewank", _griewank, (-600.0, 600.0), "Griewank: 1 + sum x^2/4000 - prod cos(x_i/sqrt i); bounds [-600, 600]."),
    _make("schwefel", _schwefel, (-500.0, 500.0), "Schwefel 2.26: 418.98 d - sum x sin sqrt|x|; deceptive; bounds [-500, 500].",
          native=420.9687463, mirror=True),
)
