"""Offshore multi-UAV cooperative path planning (PAPER_SPEC sections 1-5)."""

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
