r"""Any nevergrad optimizer, by name, in ask/tell form (optional extra ``[nevergrad]``).

``optimizer = "nevergrad"`` with ``params.name = "DE"`` (the default) or ``"NGOpt"``,
``"PSO"``, ``"CMA"``, ... any key of ``nevergrad.optimizers.registry``.  (``NGOpt`` fails
inside nevergrad 1.0.12's meta-model with numpy 2.4, hence the default.)  Install the extra
with ``pip install -e ".[nevergrad]"``; without it, the name check at validation
time says so in one line.

How the adapter fits the framework's loop:

* the decision vector is one ``nevergrad.p.Array`` with the problem's bounds
  (nevergrad's default bound handling, so every asked point is inside the box and
  the framework's repair never moves it);
* nevergrad's budget is the run's evaluation budget minus the framework's initial
  uniform population (which is evaluated and counted like for every optimizer, but
  not told to nevergrad: many of its optimizers reject points they did not ask for),
  and ``num_workers`` is the population;
* every iteration asks ``population`` candidates, evaluates them in one batch through
  ``ctx.evaluate`` (counted, cut at the budget) and tells nevergrad each evaluated
  one; ``selection = "replace"``: the framework's population is the last batch;
* nevergrad is told the fitness capped at ``1e20``; under ``comparison =
  "feasibility_first"`` (or an epsilon level) an infeasible row is told a value above
  ``1e20`` that grows with its violation (see :func:`losses`);
* nevergrad's randomness comes from the parametrization's ``RandomState``, seeded from
  this run's Generator.
"""

from __future__ import annotations

import difflib
from typing import Any

import numpy as np
from pydantic import Field, field_validator

from mtjo_bench.framework.optimizer import Evaluated, Optimizer, OptimizerParams

__all__ = ["LOSS_CAP", "Nevergrad", "NevergradParams", "losses", "nevergrad_registry"]

#: largest value told to nevergrad (it clips above 5e20 with a warning)
LOSS_CAP = 1e20
INSTALL_HINT = 'the nevergrad extra is not installed; install it with pip install -e ".[nevergrad]" (or pip install nevergrad)'


def nevergrad_registry():
    """nevergrad's optimizer registry; ``ImportError`` with the install hint when missing."""
    try:
        import nevergrad as ng
    except ImportError:
        raise ImportError(INSTALL_HINT) from None
    return ng.optimizers.registry


class NevergradParams(OptimizerParams):
    name: str = Field("DE", description="nevergrad optimizer name (a key of nevergrad.optimizers.registry), e.g. DE, PSO, CMA, NGOpt")

    @field_validator("name")
    @classmethod
    def _known(cls, v: str) -> str:
        try:
            reg = nevergrad_registry()
        except ImportError as e:
            raise ValueError(str(e)) from None
        if v not in reg:
            near = difflib.get_close_matches(v, sorted(reg), n=5, cutoff=0.5)
            hint = f"; nearest names: {', '.join(near)}" if near else ""
            raise ValueError(f"{v!r} is not a nevergrad optimizer ({len(reg)} are registered{hint}). "
                             "Use one of nevergrad.optimizers.registry")
        return v


class Nevergrad(Optimizer):
    """A nevergrad optimizer chosen by name, asked and told one population per iteration."""

    name = "nevergrad"
    Params = NevergradParams
    selection = "replace"
    requires_modules = (("nevergrad", 'pip install -e ".[nevergrad]" in a checkout (or pip install nevergrad)'),)

    def setup(self, state, ctx) -> None:
        import nevergrad as ng

        reg = nevergrad_registry()
        param = ng.p.Array(shape=(state.d,), lower=state.lower, upper=state.upper)
        param.random_state = np.random.RandomState(int(state.rng.integers(2**32)))
        budget: Any = None
        if ctx.max_evaluations is not None:
            budget = max(ctx.max_evaluations - ctx.evaluations, 1)
        state.memory["nevergrad"] = reg[self.params.name](parametrization=param, budget=budget, num_workers=state.n)

    def step(self, state, ctx) -> Evaluated:
        opt = state.memory["nevergrad"]
        asked = [opt.ask() for _ in range(state.n)]
        X = np.array([np.asarray(c.value, dtype=float) for c in asked])
        out = ctx.evaluate(X)
        for cand, f, ok in zip(asked, losses(out.fitness, out.violation, ctx.comparison), out.evaluated):
            if ok:
                opt.tell(cand, float(f))
        return out


def losses(fitness: np.ndarray, violation: np.ndarray, comparison) -> np.ndarray:
    """The values nevergrad is told: the fitness, capped at :data:`LOSS_CAP` (``+inf`` too).

    nevergrad compares values across batches, so ranks will not do.  Under a
    constraint rule (``"feasibility_first"``, or an epsilon level, whose violations at
    or below epsilon count as 0) a row with violation ``v > 0`` is told
    ``LOSS_CAP (1 + v / (1 + v))``, in ``(LOSS_CAP, 2 LOSS_CAP]``: worse than every
    feasible row, ordered by violation, independent of its own fitness (nevergrad
    clips and warns above 5e20).
    """
    f = np.where(np.isfinite(fitness), np.minimum(fitness, LOSS_CAP), LOSS_CAP)
    if getattr(comparison, "name", comparison) == "fitness":
        return f
    v = comparison.effective(violation) if hasattr(comparison, "effective") else np.asarray(violation, float)
    with np.errstate(invalid="ignore"):
        share = np.where(np.isinf(v), 1.0, v / (1.0 + v))
    return np.where(v > 0, LOSS_CAP * (1.0 + share), f)
