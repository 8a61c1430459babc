r"""Any nevergrad optimizer, by name, in ask/tell form (optional extra ``[nevergrad]``).

``optimizer = "nevergrad"`` with ``params.name = "NGOpt"`` (or ``"DE"``, ``"PSO"``,
``"CMA"``, ... any key of ``nevergrad.optimizers.registry``).  Install the extra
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
* nevergrad's randomness comes from the parametrization's ``RandomState``, seeded from
  this run's Generator.
"""

from __future__ import annotations

import difflib
from typing import Any

import numpy as np
from pydantic import Field, field_validator

from mtjo_bench.framework.optimizer import Evaluated, Optimizer, OptimizerParams

__all__ = ["Nevergrad", "NevergradParams", "nevergrad_registry"]

INSTALL_HINT = 'the nevergrad extra is not installed; install it with pip install -e ".[nevergrad]" (or pip install nevergrad)'


def nevergrad_registry():
    """nevergrad's optimizer registry; ``ImportError`` with the install hint when missing."""
    try:
        import nevergrad as ng
    except ImportError:
        raise ImportError(INSTALL_HINT) from None
    return ng.optimizers.registry


class NevergradParams(OptimizerParams):
    name: str = Field("NGOpt", description="nevergrad optimizer name (a key of nevergrad.optimizers.registry)")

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
        for cand, f, ok in zip(asked, out.fitness, out.evaluated):
            if ok:
                opt.tell(cand, float(f))
        return out
