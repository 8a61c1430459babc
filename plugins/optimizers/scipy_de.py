r"""Differential evolution through SciPy's own solver (trusted baseline).

Trial vectors come from :class:`scipy.optimize._differentialevolution.DifferentialEvolutionSolver`,
the engine behind :func:`scipy.optimize.differential_evolution` (Storn & Price 1997),
stepped one generation at a time with ``next(solver)`` and given a vectorized
objective.  Nothing of the DE rule is re-implemented here: mutation (``best1bin`` by
default: ``v = x_best + F (x_r1 - x_r2)``), dithering of ``F`` once per generation,
binomial/exponential crossover and SciPy's bound rule (a coordinate that leaves the
box is redrawn uniformly) are SciPy's code, drawing from this run's Generator
(``state.rng`` is handed to SciPy as ``rng``).

How the adapter fits the framework's loop:

* **population** - the framework's (size ``N`` from the config, uniform initial
  sample, already evaluated); SciPy's ``popsize`` and Latin-hypercube start are not
  used.  ``setup`` builds the solver with ``init=state.X``.
* **each step** - the solver's population and energies are overwritten with the
  framework's current population (so strategies that edit ``state.X`` are seen), the
  best row is swapped into row 0 (SciPy's convention for ``best*`` strategies, the
  swap is undone on return), then ``next(solver)`` runs one deferred generation.
  SciPy calls the objective once with all ``N`` trials; the objective is
  ``ctx.evaluate``, so every trial is repaired, counted and cut at the evaluation
  budget exactly (rows beyond it get ``+inf`` and are never accepted).
* **selection** - the trial of row ``i`` competes with row ``i`` under the
  framework's greedy rule (``selection = "greedy"``: strictly better, by the run's
  comparison rule).  SciPy's internal acceptance (``<=``) in that generation is
  discarded by the next overwrite; the two differ only on exact ties.
* **no polishing** (``polish=False``) and no SciPy stopping test: the framework's
  budget decides.

Parameters: ``strategy = "best1bin"``, ``mutation_min = 0.5``, ``mutation_max = 1.0``
(dithered ``F``), ``recombination = 0.7`` (SciPy's defaults).

SciPy versions (CHOOSE, ``docs/optimizers.md``): the solver class lives in a private
SciPy module, because the public :func:`~scipy.optimize.differential_evolution` cannot
be stepped: one call per generation would restart SciPy's own state (the index
permutation its mutation shuffles in place), so seeded results would change.  The
adapter therefore supports the SciPy it is tested against, 1.17 or newer (also the
floor in ``pyproject.toml``): an older SciPy is a one-line configuration error when the
parameters are validated, and a solver without the attributes the adapter sets is a
one-line error at ``setup``.
"""

from __future__ import annotations

import re
from importlib.metadata import version
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Evaluated, Optimizer, OptimizerParams
from mtjo_bench.framework.problem import Evaluation

__all__ = ["MIN_SCIPY", "ScipyDE", "ScipyDEParams", "check_scipy_version"]

#: the oldest SciPy the adapter is tested against (pyproject.toml has the same floor)
MIN_SCIPY = (1, 17)
#: solver attributes the adapter overwrites every generation
_SOLVER_STATE = ("population", "population_energies", "feasible", "constraint_violation", "_unscale_parameters")

Strategy = Literal[
    "best1bin", "best1exp", "rand1bin", "rand1exp", "rand2bin", "rand2exp",
    "randtobest1bin", "randtobest1exp", "currenttobest1bin", "currenttobest1exp",
    "best2bin", "best2exp",
]


def check_scipy_version(installed: str) -> None:
    """Raise a one-line ``ValueError`` when SciPy ``installed`` is older than :data:`MIN_SCIPY`."""
    m = re.match(r"(\d+)\.(\d+)", installed)
    if m is None or (int(m.group(1)), int(m.group(2))) < MIN_SCIPY:
        need = ".".join(map(str, MIN_SCIPY))
        raise ValueError(f"scipy_de is tested with SciPy >= {need}; SciPy {installed} is installed: "
                         f"pip install 'scipy>={need}' (or choose another optimizer)")


class ScipyDEParams(OptimizerParams):
    strategy: Strategy = Field("best1bin", description="SciPy's mutation/crossover strategy name")
    mutation_min: float = Field(0.5, ge=0.0, lt=2.0, description="lower end of the dithered differential weight F (equal ends: constant F)")
    mutation_max: float = Field(1.0, ge=0.0, lt=2.0, description="upper end of the dithered differential weight F")
    recombination: float = Field(0.7, ge=0.0, le=1.0, description="crossover probability CR")

    @model_validator(mode="after")
    def _order(self) -> "ScipyDEParams":
        if self.mutation_min > self.mutation_max:
            raise ValueError(
                f"mutation_min ({self.mutation_min}) must not exceed mutation_max ({self.mutation_max})"
            )
        check_scipy_version(version("scipy"))  # metadata only: SciPy is not imported here
        return self


class ScipyDE(Optimizer):
    """SciPy's differential evolution, one generation per framework iteration."""

    name = "scipy_de"
    Params = ScipyDEParams
    selection = "greedy"
    min_population = 5  # SciPy's limit

    def setup(self, state, ctx) -> None:
        p: ScipyDEParams = self.params
        if state.n < 5:
            raise ValueError(f"scipy_de needs a population of at least 5 (SciPy's limit); got {state.n}")
        # imported here, not at plugin discovery: scipy.optimize takes ~0.3 s to import and
        # every worker process discovers every plugin
        from scipy.optimize._differentialevolution import DifferentialEvolutionSolver

        link: dict = {}

        def objective(x: np.ndarray) -> np.ndarray:  # x: (D, S), SciPy's vectorized layout
            out = link["ctx"].evaluate(x.T)
            link["out"] = out
            return out.fitness

        mutation = p.mutation_min if p.mutation_min == p.mutation_max else (p.mutation_min, p.mutation_max)
        solver = DifferentialEvolutionSolver(
            objective, bounds=np.column_stack([state.lower, state.upper]), strategy=p.strategy,
            mutation=mutation, recombination=p.recombination, rng=state.rng, polish=False,
            init=state.X.copy(), updating="deferred", vectorized=True, tol=0.0,
        )
        missing = [a for a in _SOLVER_STATE if not hasattr(solver, a)]
        if missing:
            raise RuntimeError(f"scipy_de: SciPy {version('scipy')}'s DifferentialEvolutionSolver has no "
                               f"{', '.join(missing)}; this adapter supports the tested SciPy {MIN_SCIPY[0]}.{MIN_SCIPY[1]}")
        state.memory["scipy_de"] = (solver, link)

    def step(self, state, ctx) -> Evaluated:
        solver, link = state.memory["scipy_de"]
        n = state.n
        perm = np.arange(n)
        j = int(ranking(state.fitness, state.violation, ctx.comparison)[0])
        perm[[0, j]] = perm[[j, 0]]  # a swap: its own inverse
        solver.population = np.clip(solver._unscale_parameters(state.X[perm]), 0.0, 1.0)
        energies = state.fitness[perm].astype(float)
        solver.population_energies = np.where(np.isfinite(energies), energies, np.finfo(float).max)
        solver.feasible = np.ones(n, dtype=bool)
        solver.constraint_violation = np.zeros((n, 1))
        link["ctx"], link["out"] = ctx, None
        next(solver)
        out: Evaluated = link.pop("out")
        link.pop("ctx")
        if out is None or out.X.shape[0] != n:
            raise RuntimeError("scipy_de: SciPy did not evaluate one trial per population member")
        comps = {k: c[perm] for k, c in out.ev.components.items()}
        return Evaluated(out.X[perm], Evaluation(out.fitness[perm], out.violation[perm], comps), out.evaluated[perm])
