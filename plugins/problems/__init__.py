"""Built-in problems: standard test functions, the BBOB suite and the offshore multi-UAV problem."""

from __future__ import annotations

from mtjo_bench.framework.hookspec import hookimpl

from .bbob import BBOB
from .offshore import OffshoreUAV
from .test_functions import TEST_FUNCTIONS


@hookimpl
def mtjo_register_problems(registry) -> None:
    for cls in TEST_FUNCTIONS:
        registry.add(cls)
    registry.add(BBOB)
    registry.add(OffshoreUAV)


@hookimpl
def mtjo_warm_up(problems) -> None:
    """Load the offshore kernel's compiled functions (from numba's cache) into this process,
    unless the runs to come are of other problems only."""
    if problems is not None and OffshoreUAV.name not in problems:
        return
    from .offshore.problem import warm_kernel

    warm_kernel()
