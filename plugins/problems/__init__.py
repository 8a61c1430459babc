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
