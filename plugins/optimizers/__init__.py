"""Built-in optimizers: TJO, the MTJO paper's comparison set, two baselines, random search.

Paper set (Table 1 of the MTJO paper): ``tjo``, ``hho``, ``woa``, ``issa`` (a documented
reconstruction) and ``fto`` (a documented reconstruction); ``ssa`` is canonical SSA,
ISSA's base.  Trusted baselines nobody here designed: ``scipy_de`` (SciPy's
differential evolution engine) and ``pso`` (Shi & Eberhart's inertia-weight PSO).
``cmaes`` (pycma's CMA-ES) is the strong black-box baseline; ``nevergrad`` reaches any
nevergrad optimizer by name (optional extra).  ``random_search`` is the floor.  See ``docs/optimizers.md``.
"""

from __future__ import annotations

from mtjo_bench.framework.hookspec import hookimpl

from .cmaes import CMAES
from .fto import FTO
from .hho import HHO
from .issa import ISSA
from .nevergrad_adapter import Nevergrad
from .pso import PSO
from .random_search import RandomSearch
from .scipy_de import ScipyDE
from .ssa import SSA
from .tjo import TJO
from .woa import WOA

__all__ = ["CMAES", "FTO", "HHO", "ISSA", "Nevergrad", "PSO", "RandomSearch", "SSA", "ScipyDE", "TJO", "WOA"]


@hookimpl
def mtjo_register_optimizers(registry) -> None:
    for cls in (RandomSearch, TJO, HHO, WOA, SSA, ISSA, FTO, ScipyDE, PSO, CMAES, Nevergrad):
        registry.add(cls)
