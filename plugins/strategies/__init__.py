"""Built-in strategies: MTJO's three risk-aware units, and the ``mtjo`` preset.

``risk_guidance`` (G, hook ``guidance``), ``geometric_mutation`` (M, ``after_update``)
and ``gqi`` (Q, ``end_of_iteration``) are independent: any subset can be attached to
an optimizer offering their hook points.  ``mtjo`` is TJO with all three.
"""

from __future__ import annotations

from mtjo_bench.framework.hookspec import hookimpl

from .geometric_mutation import GeometricMutation
from .gqi import GQI
from .risk_guidance import RiskGuidance

__all__ = ["GQI", "GeometricMutation", "RiskGuidance"]


@hookimpl
def mtjo_register_strategies(registry) -> None:
    registry.add(RiskGuidance)
    registry.add(GeometricMutation)
    registry.add(GQI)


@hookimpl
def mtjo_register_optimizers(registry) -> None:
    registry.add_preset(
        "mtjo",
        optimizer="tjo",
        strategies=[("risk_guidance", {}), ("geometric_mutation", {}), ("gqi", {})],
        doc="MTJO: TJO with risk-opposition guidance, geometric multiscale mutation and GQI "
            "reconfiguration (the paper's Section 3.2 and Table 1 defaults).",
    )
