"""Built-in strategies (MTJO's risk-aware units)."""

from __future__ import annotations

from framework.hookspec import hookimpl


@hookimpl
def mtjo_register_strategies(registry) -> None:
    return None
