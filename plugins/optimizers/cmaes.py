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
* **huge boxes**: where a bound or the span exceeds 1e100 in size, pycma searches the
  unit box, ``(x - lower) / span`` (the same search in exact arithmetic: ``CMA_stds`` is
  the span): its bound transform squares distances, which overflowed at 1e156.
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
* **comparison**: pycma ranks by the values it is told.  Under ``comparison =
  "fitness"`` it is told the fitness; an infinite fitness is told as a finite value
  above the generation's worst finite one (in the rule's order), so the best told
  value stays the generation's real best (a generation with no finite value is told
  its ranks).  Under the rules that rank feasibility first (``feasibility_first``,
  ``epsilon``) it is told each offspring's rank under the rule, 0 = best.  Ranks carry
  no scale from one generation to the next, so pycma's termination criteria on
  function values (``tolfun``, ``tolfunhist``, ``tolstagnation``) are switched off
  under those rules: with ranks the best told value is 0 in every generation and
  ``tolfunhist`` would stop (and restart) CMA-ES every 10 generations.  The
  criteria on the search distribution (``tolx``, ``noeffectaxis``,
  ``conditioncov``, ...) stay on.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Evaluated, Optimizer, OptimizerParams

__all__ = ["CMAES", "CMAESParams", "cma_options", "told_values"]


class CMAESParams(OptimizerParams):
    sigma0: float = Field(0.2, gt=0.0, le=1.0, description="initial step size as a fraction of the box span (per coordinate)")
    restarts: bool = Field(True, description="restart from a uniform random point when pycma's termination criteria fire")


def cma_options(rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray, popsize: int) -> dict:
    """The pycma options the adapter uses (also what a direct pycma run needs to match it)."""
    span = upper - lower
    return {
        "popsize": int(popsize),
        "bounds": [lower.tolist(), upper.tolist()],
        # per-coordinate scales from 2-D up.  pycma's 1-D path fails where it scales or caps a
        # coordinate's std (_stds_into_limits: IndexError, then "not yet initialized"): in 1-D the
        # scale is a plain factor on sigma0 (cma_sigma0) and the cap at a share of the bounds'
        # range is left out (the bounds still hold every point)
        **({"CMA_stds": span.tolist()} if span.size > 1 else {"maxstd": math.inf}),
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": math.nan,
        "maxfevals": math.inf,
        "maxiter": math.inf,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }


def cma_sigma0(sigma0: float, lower: np.ndarray, upper: np.ndarray) -> float:
    """pycma's initial step: ``sigma0`` in units of the span, which ``CMA_stds`` carries from 2-D
    up and this factor carries in 1-D (see :func:`cma_options`)."""
    return float(sigma0) if lower.size > 1 else float(sigma0) * float(upper[0] - lower[0])


class CMAES(Optimizer):
    """CMA-ES (pycma), one generation of ``population`` offspring per iteration."""

    name = "cmaes"
    Params = CMAESParams
    selection = "replace"

    def _start(self, state, x0: np.ndarray, ranks: bool):
        import cma

        p: CMAESParams = self.params
        unit = state.memory["cmaes_unit"]
        # the bounds pycma sees: the box itself, or [0, 1] per coordinate in unit coordinates
        lower, upper = (np.zeros(state.d), np.ones(state.d)) if unit else (state.lower, state.upper)
        opts = cma_options(state.rng, lower, upper, state.n)
        if ranks:  # told values are ranks: function-value criteria would fire on their flat best
            opts.update(tolfun=0.0, tolfunhist=0.0, tolstagnation=math.inf)
        x0 = (x0 - state.lower) / state.span if unit else x0
        return cma.CMAEvolutionStrategy(x0.tolist(), cma_sigma0(p.sigma0, lower, upper), opts)

    def setup(self, state, ctx) -> None:
        if state.n < 2:
            raise ValueError(f"cmaes needs a population of at least 2; got {state.n}")
        x0 = state.X[int(ranking(state.fitness, state.violation, ctx.comparison)[0])]
        state.memory["cmaes_ranks"] = _rule_name(ctx.comparison) != "fitness"
        state.memory["cmaes_unit"] = _unit(state)  # the box is fixed: decided once
        state.memory["cmaes"] = self._start(state, x0, state.memory["cmaes_ranks"])
        state.memory["cmaes_restarts"] = 0

    def step(self, state, ctx) -> Evaluated:
        es = state.memory["cmaes"]
        if self.params.restarts and es.stop():
            x0 = state.lower + state.rng.random(state.d) * state.span
            es = state.memory["cmaes"] = self._start(state, x0, state.memory["cmaes_ranks"])
            state.memory["cmaes_restarts"] += 1
        asked = np.asarray(es.ask(), dtype=float)
        # in unit coordinates (bounds near the float limit) the points are mapped back, kept inside the box
        X = (np.clip(state.lower + asked * state.span, state.lower, state.upper) if state.memory["cmaes_unit"]
             else asked)
        out = ctx.evaluate(X)
        if out.evaluated.all():
            es.tell(list(asked), told_values(out.fitness, out.violation, ctx.comparison,
                                             state.memory["cmaes_ranks"]).tolist())
        return out


#: bounds beyond this magnitude (or a span beyond it) are searched in unit coordinates: pycma's bound
#: transform squares distances to the bounds, which overflowed at 1e156 and gave infinite candidates
UNIT_BEYOND = 1e100


def _unit(state) -> bool:
    """Whether pycma runs on ``(x - lower) / span`` in [0, 1] (bounds near the float limit) instead of x."""
    return bool(max(np.max(np.abs(state.lower)), np.max(np.abs(state.upper)), np.max(state.span)) > UNIT_BEYOND)



def _rule_name(comparison) -> str:
    return str(getattr(comparison, "name", comparison))


def told_values(fitness: np.ndarray, violation: np.ndarray, comparison, ranks: bool) -> np.ndarray:
    """What pycma is told for one generation (see the module docstring, **comparison**)."""
    order = ranking(fitness, violation, comparison)
    f = np.asarray(fitness, dtype=float).copy()
    finite = np.isfinite(f)
    if ranks or not finite.any():
        out = np.empty(len(f))
        out[order] = np.arange(len(f), dtype=float)
        return out
    if not finite.all():
        worst = float(f[finite].max())
        bad = order[~finite[order]]  # the infinite rows, in the rule's order
        f[bad] = worst + 1.0 + np.arange(len(bad), dtype=float)
    return f
