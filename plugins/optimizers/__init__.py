"""Built-in optimizers."""

from __future__ import annotations

from framework.hookspec import hookimpl

from .random_search import RandomSearch
from .tjo import TJO


@hookimpl
def mtjo_register_optimizers(registry) -> None:
    registry.add(RandomSearch)
    registry.add(TJO)
