r"""CMA-ES through pycma (``cma``, Hansen's reference implementation), in ask/tell form.

Nothing of CMA-ES is re-implemented here: sampling, recombination, cumulative
step-size adaptation, covariance update and pycma's bound handling are pycma's code.
The adapter only connects pycma's ``ask``/``tell`` to the framework's loop:

* **lambda** is the run's population (the experiment's ``population`` or the
  algorithm's own ``population``): each framework iteration is one CMA-ES generation
  of ``population`` offspring (``selection = "replace"``: the framework's population
  is always the current offspring; personal and global bests are kept by the
  framework).  For pycma's default ``4 + floor(3 ln d)`` set the algorithm's
  ``population`` to it.
* **x0** is the best row of the framework's uniform initial population (evaluated
  and counted like every other optimizer's); **sigma0** is ``sigma0`` times the box
  span, per coordinate (pycma's ``CMA_stds``).
* **bounds**: pycma's own ``BoundTransform`` (its default bound handler), not the
  framework's repair.  ``ask`` then returns points already inside the box, so the
  framework's repair never moves them and CMA-ES updates from exactly the points
  that were evaluated; clipping outside pycma would feed the covariance update
  steps that differ from the evaluated ones and bias the step size.
* **randomness**: pycma draws its normal deviates through the ``randn`` option,
  which is bound to this run's Generator; pycma's global seeding is switched off
  (``seed = nan``), so no ``np.random`` global state is used or touched.
* **counting**: every offspring is evaluated through ``ctx.evaluate`` and counted; a
  generation cut by the evaluation budget is not told to pycma (the run ends).
* **restarts**: when pycma's own termination criteria fire (``tolx``, ``tolfun``,
  stagnation, ...) and budget remains, CMA-ES restarts from a uniform random point
  with the same ``sigma0`` and lambda (``restarts = true``, the default); with
  ``restarts = false`` the stopped strategy keeps sampling its final distribution.
* **comparison**: pycma ranks by the values it is told.  Under
  ``comparison = "feasibility_first"``, or when a value is infinite, it is told the
  rank of each offspring under the run's comparison rule instead of its fitness.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Evaluated, Optimizer, OptimizerParams

__all__ = ["CMAES", "CMAESParams", "cma_options"]


class CMAESParams(OptimizerParams):
    sigma0: float = Field(0.2, gt=0.0, le=1.0, description="initial step size as a fraction of the box span (per coordinate)")
    restarts: bool = Field(True, description="restart from a uniform random point when pycma's termination criteria fire")


def cma_options(rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray, popsize: int) -> dict:
    """The pycma options the adapter uses (also what a direct pycma run needs to match it)."""
    return {
        "popsize": int(popsize),
        "bounds": [lower.tolist(), upper.tolist()],
        "CMA_stds": (upper - lower).tolist(),
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": math.nan,
        "maxfevals": math.inf,
        "maxiter": math.inf,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }


class CMAES(Optimizer):
    """CMA-ES (pycma), one generation of ``population`` offspring per iteration."""

    name = "cmaes"
    Params = CMAESParams
    selection = "replace"

    def _start(self, state, x0: np.ndarray):
        import cma

        p: CMAESParams = self.params
        opts = cma_options(state.rng, state.lower, state.upper, state.n)
        return cma.CMAEvolutionStrategy(x0.tolist(), p.sigma0, opts)

    def setup(self, state, ctx) -> None:
        if state.n < 2:
            raise ValueError(f"cmaes needs a population of at least 2; got {state.n}")
        x0 = state.X[int(ranking(state.fitness, state.violation, ctx.comparison)[0])]
        state.memory["cmaes"] = self._start(state, x0)
        state.memory["cmaes_restarts"] = 0

    def step(self, state, ctx) -> Evaluated:
        es = state.memory["cmaes"]
        if self.params.restarts and es.stop():
            x0 = state.lower + state.rng.random(state.d) * state.span
            es = state.memory["cmaes"] = self._start(state, x0)
            state.memory["cmaes_restarts"] += 1
        X = np.asarray(es.ask(), dtype=float)
        out = ctx.evaluate(X)
        if out.evaluated.all():
            f = out.fitness
            if getattr(ctx.comparison, "name", ctx.comparison) != "fitness" or not np.all(np.isfinite(f)):
                f = np.empty(state.n)
                f[ranking(out.fitness, out.violation, ctx.comparison)] = np.arange(state.n, dtype=float)
            es.tell(list(X), f.tolist())
        return out
