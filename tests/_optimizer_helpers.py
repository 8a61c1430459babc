"""Shared helpers of the optimizer tests (not a test module)."""

from __future__ import annotations

import numpy as np

from mtjo_bench.framework.loop import Budget, Context, run_search
from mtjo_bench.framework.optimizer import SearchState
from mtjo_bench.framework.registry import Preset, get_host

BUILTIN_PACKAGE = "mtjo_bench.plugins."


def builtin(kind: str) -> list[str]:
    """Names of the registered ``kind`` plugins this project ships (classes, no presets).

    Asked of the registry, so a new built-in is tested as soon as it is registered; a
    third-party plugin installed next to the project is not (it has no golden file).
    """
    return [e.name for e in get_host().registry(kind).entries()
            if not isinstance(e.obj, Preset) and e.obj.__module__.startswith(BUILTIN_PACKAGE)]


ALL_OPTIMIZERS = tuple(builtin("optimizer"))


def problem(name: str, dim: int = 10, **params):
    return get_host().problems.get(name).obj.from_params({"dim": dim, **params})


def optimizer(name: str, **params):
    cls = get_host().optimizers.get(name).obj
    return cls(cls.Params(**params))


def run(opt_name: str, prob, iterations=None, evaluations=None, population=20, seed=0, **params):
    """One seeded single-agent run; returns the RunOutcome."""
    return run_search(
        prob, [optimizer(opt_name, **params)], [[]], Budget(iterations=iterations, evaluations=evaluations), population,
        [np.random.default_rng(seed)],
    )


def hand_state(X, fitness, lower, upper, seed, progress=0.0, t=1, pbest_X=None, comparison="fitness"):
    """A tiny SearchState built by hand (global best = best row of ``X``)."""
    X = np.asarray(X, dtype=float)
    f = np.asarray(fitness, dtype=float)
    n, d = X.shape
    b = int(np.argmin(f))
    pb = X.copy() if pbest_X is None else np.asarray(pbest_X, dtype=float)
    return SearchState(
        X=X.copy(), fitness=f.copy(), violation=np.zeros(n), pbest_X=pb, pbest_f=f.copy(),
        pbest_v=np.zeros(n), best_x=X[b].copy(), best_f=float(f[b]), best_v=0.0,
        lower=np.full(d, float(lower)), upper=np.full(d, float(upper)),
        rng=np.random.default_rng(seed), t=t, progress=progress, ind_stall=np.zeros(n, dtype=int),
        comparison=comparison,
    )


def hand_context(prob, state, max_evaluations=None):
    """The context of ``state`` (its comparison rule included) on ``prob``."""
    return Context(problem=prob, agent=0, state=state, team=[], max_evaluations=max_evaluations)
