"""A third-party problem for mtjo-bench: the tension/compression spring design.

Minimise the weight ``(N + 2) D d^2`` of a coil spring over its wire diameter ``d``, mean
coil diameter ``D`` and number of active coils ``N``, subject to four constraints
``g_i(x) <= 0``: minimum deflection, shear stress, surge frequency and outer diameter
(Arora, *Introduction to Optimum Design*, 1989; Coello, 2000).  The best value known,
0.0126652327883, is the optimum SLSQP converges to from the literature's solution
``(0.0516891, 0.3567177, 11.2889660)``.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from mtjo_bench import Evaluation, Problem, ProblemParams, hookimpl

#: the four constraints, in the order of their formulas below
CONSTRAINTS = ("deflection", "shear_stress", "surge_frequency", "outer_diameter")


class SpringParams(ProblemParams):
    penalty: float = Field(0.0, ge=0, le=1e12,
                           description="added to the fitness per unit of total violation; 0 (the default) keeps the "
                                       "fitness the pure weight, for comparison = 'feasibility_first' or 'epsilon'")


class SpringDesign(Problem):
    """Tension/compression spring design: 3 variables, 4 inequality constraints."""

    name = "spring_design"
    Params = SpringParams

    def bounds(self, agent: int = 0) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.05, 0.25, 2.0]), np.array([2.0, 1.3, 15.0])

    def evaluate(self, X: np.ndarray, agent: int = 0, team=None) -> Evaluation:
        d, D, N = X[:, 0], X[:, 1], X[:, 2]
        weight = (N + 2.0) * D * d * d
        with np.errstate(divide="ignore", invalid="ignore"):  # d == D: an infinite (or NaN) shear term
            g = np.stack([
                1.0 - D ** 3 * N / (71785.0 * d ** 4),
                (4.0 * D * D - d * D) / (12566.0 * (D * d ** 3 - d ** 4)) + 1.0 / (5108.0 * d * d) - 1.0,
                1.0 - 140.45 * d / (D * D * N),
                (D + d) / 1.5 - 1.0,
            ])
        excess = np.where(np.isnan(g), np.inf, np.maximum(g, 0.0))  # how far each is broken; 0 where it holds
        violation = excess.sum(axis=0)
        fitness = weight + self.params.penalty * violation if self.params.penalty else weight
        return Evaluation(fitness, violation, {"weight": weight, **dict(zip(CONSTRAINTS, excess))})

    def optimum(self, agent: int = 0) -> float:
        return 0.0126652327883

    def describe(self, team) -> dict:
        x = np.asarray(team[0], dtype=float)
        ev = self.evaluate(x[None, :])
        return {"wire_diameter": float(x[0]), "coil_diameter": float(x[1]), "active_coils": float(x[2]),
                "weight": float(ev.components["weight"][0]), "feasible": bool(ev.violation[0] == 0.0)}


@hookimpl
def mtjo_register_problems(registry) -> None:
    registry.add(SpringDesign)
