"""The BBOB suite (24 noiseless functions) through IOHexperimenter (``ioh``).

Problem ``bbob``: ``function`` 1-24, ``instance`` >= 1, ``dim`` >= 2, on the box
``[-5, 5]^dim``.  Each instance is the suite's own transformation of the function:
its optimum moved (uniformly in ``[-4, 4]^dim``), a rotation where the function has
one, and an offset ``f_opt``.  The optimum value is known (:meth:`BBOB.optimum`), so
every run stores ``f_opt`` and the error ``f - f_opt`` of every recorded best.

An experiment file may list functions, instances and dimensions; the framework
expands the lists into one problem per combination::

    [[problems]]
    name = "bbob"
    params = { function = [1, 2, 3], instance = [1, 2, 3, 4, 5], dim = [5, 20] }

Why ``ioh`` and not ``coco-experiment``: ``ioh`` evaluates a whole population in one
call (``(n, d)`` in, ``(n,)`` out), exposes the optimum (``problem.optimum.y``) of every
instance directly, and writes and reads the IOHprofiler format our export targets;
``cocoex`` evaluates one point per call, gives ``f_opt`` only indirectly (as
``final_target_fvalue1 - 1e-8``) and was not importable in this environment.
See ``docs/choices.md``.
"""

from __future__ import annotations

import difflib
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, field_validator

from mtjo_bench.framework.problem import Evaluation, Problem, ProblemParams

__all__ = ["BBOB", "BBOBParams", "BBOB_FUNCTIONS"]

#: function id -> name, as IOHexperimenter names them
BBOB_FUNCTIONS: dict[int, str] = {
    1: "Sphere", 2: "Ellipsoid", 3: "Rastrigin", 4: "BuecheRastrigin", 5: "LinearSlope",
    6: "AttractiveSector", 7: "StepEllipsoid", 8: "Rosenbrock", 9: "RosenbrockRotated",
    10: "EllipsoidRotated", 11: "Discus", 12: "BentCigar", 13: "SharpRidge", 14: "DifferentPowers",
    15: "RastriginRotated", 16: "Weierstrass", 17: "Schaffers10", 18: "Schaffers1000",
    19: "GriewankRosenbrock", 20: "Schwefel", 21: "Gallagher101", 22: "Gallagher21",
    23: "Katsuura", 24: "LunacekBiRastrigin",
}


class BBOBParams(ProblemParams):
    function: int = Field(1, ge=1, le=24, description="BBOB function id 1-24, or its name as ioh spells it, any case "
                                                       "(1 \"Sphere\" ... 24 \"LunacekBiRastrigin\")")
    instance: int = Field(1, ge=1, le=2**31 - 1,
                          description="instance id: each one moves and rotates the function differently")
    dim: int = Field(5, ge=2, le=10_000, description="number of decision variables")

    @field_validator("function", mode="before")
    @classmethod
    def _function(cls, v: Any) -> Any:
        if isinstance(v, str):
            hit = {n.lower(): i for i, n in BBOB_FUNCTIONS.items()}.get(v.lower())
            if hit is None:
                near = difflib.get_close_matches(v, list(BBOB_FUNCTIONS.values()), n=3, cutoff=0.5)
                hint = f" (nearest: {', '.join(near)})" if near else ""
                raise ValueError(f"{v!r} is not a BBOB function name{hint}; give an id 1-24 or one of the names")
            return hit
        if isinstance(v, bool) or not isinstance(v, int) or v not in BBOB_FUNCTIONS:
            raise ValueError(f"function {v!r} is not a BBOB function id; the suite has ids 1-24. Use one of 1-24")
        return v


class BBOB(Problem):
    """One BBOB function instance in one dimension (noiseless suite, via ``ioh``)."""

    name = "bbob"
    Params = BBOBParams
    expandable: ClassVar[tuple[str, ...]] = ("function", "instance", "dim")

    def __init__(self, params: BBOBParams) -> None:
        super().__init__(params)
        import ioh  # imported here: plugin discovery in workers stays cheap

        self._problem = ioh.get_problem(params.function, params.instance, params.dim, ioh.ProblemClass.BBOB)
        self._lo = np.asarray(self._problem.bounds.lb, dtype=float)
        self._hi = np.asarray(self._problem.bounds.ub, dtype=float)
        self._f_opt = float(self._problem.optimum.y)

    def bounds(self, agent: int = 0) -> tuple[np.ndarray, np.ndarray]:
        return self._lo.copy(), self._hi.copy()

    def optimum(self, agent: int = 0) -> float:
        return self._f_opt

    def optimum_x(self) -> np.ndarray:
        """Location of this instance's optimum, shape (d,)."""
        return np.asarray(self._problem.optimum.x, dtype=float)

    def evaluate(self, X, agent=0, team=None) -> Evaluation:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self._lo.shape[0]:
            raise ValueError(f"bbob: expected X of shape (n, {self._lo.shape[0]}), got {X.shape}")
        f = np.asarray(self._problem(np.ascontiguousarray(X)), dtype=float).reshape(X.shape[0])
        return Evaluation(f, np.zeros_like(f), {})

    def describe(self, team) -> dict[str, Any]:
        p: BBOBParams = self.params
        return {"suite": "bbob", "function": p.function, "function_name": BBOB_FUNCTIONS[p.function],
                "instance": p.instance, "dim": p.dim, "f_opt": self._f_opt}
