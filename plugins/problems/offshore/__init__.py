"""Offshore multi-UAV cooperative path planning (the MTJO paper, Sections 2 and 4; model and choices in docs/offshore.md)."""

from __future__ import annotations

from .encoding import LocalFrame, PathEncoding
from .environment import Environment, EnvironmentSpec, LambOseenVortex, RestrictedZone, Terrain, Wind, Zones
from .fleet import UAV, Fleet, FleetSpec
from .problem import OffshoreParams, OffshoreUAV, Weights, check_scenario

__all__ = [
    "OffshoreUAV", "OffshoreParams", "Weights", "check_scenario", "Environment", "EnvironmentSpec",
    "LambOseenVortex", "Wind", "RestrictedZone", "Zones", "Terrain", "Fleet", "FleetSpec", "UAV",
    "LocalFrame", "PathEncoding",
]
