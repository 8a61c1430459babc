"""The UAV fleet: start, goal, speed range, inter-UAV distance limits, angle limits.

TOML layout: one ``[[uavs]]`` table per UAV; everything but ``start`` and ``goal``
defaults to the paper's Tables 2 and 3 (40..60 km/h, 3..40 km, 45 deg, 45 deg)::

    [[uavs]]
    start = [6, 34, 2]
    goal = [90, 70, 5]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from pydantic import Field, model_validator

from mtjo_bench.framework.config import NonEmptyLabel
from mtjo_bench.framework.models import StrictModel

from .environment import COORDINATE_MAX  # one bound for every place on the map

__all__ = ["UAVSpec", "FleetSpec", "UAV", "Fleet"]

#: legal ranges (CHOOSE, ``docs/offshore.md``): a speed of 1e-300 km/h gave arrival times of 300 digits
SPEED_RANGE = (1e-2, 1e5)  # km/h
DISTANCE_MAX = 1e6         # km: communication distance


class UAVSpec(StrictModel):
    name: NonEmptyLabel | None = Field(None, description="display name, one line (default 'UAV-<i>')")
    start: tuple[float, float, float] = Field(description="start position (x, y, z) in km")
    goal: tuple[float, float, float] = Field(description="goal position (x, y, z) in km")
    speed: tuple[float, float] = Field((40.0, 60.0), description="speed range [v_min, v_max] in km/h, 0 < v_min <= v_max")
    distance: tuple[float, float] = Field(
        (3.0, 40.0), description="inter-UAV distance range [safety, communication] in km, 0 <= safety <= communication")
    max_turn_deg: float = Field(45.0, gt=0, le=180, description="max heading change between segments, degrees (0, 180]")
    max_climb_deg: float = Field(45.0, gt=0, lt=90, description="max climb angle, degrees (0, 90)")

    @model_validator(mode="after")
    def _ranges(self) -> "UAVSpec":
        vmin, vmax = self.speed
        if not 0 < vmin <= vmax:
            raise ValueError(
                f"speed = {list(self.speed)}: need 0 < v_min <= v_max (km/h); "
                f"swap or fix the values, e.g. speed = [40, 60]")
        if not (SPEED_RANGE[0] <= vmin and vmax <= SPEED_RANGE[1]):
            raise ValueError(f"speed = {[float(v) for v in self.speed]}: both speeds must lie in "
                             f"[{SPEED_RANGE[0]:g}, {SPEED_RANGE[1]:g}] km/h; e.g. speed = [40, 60]")
        for what, point in (("start", self.start), ("goal", self.goal)):
            if max(abs(c) for c in point) > COORDINATE_MAX:
                raise ValueError(f"{what} = {[float(c) for c in point]}: every coordinate must lie within "
                                 f"+-{COORDINATE_MAX:g} km; place it on the map")
        dmin, dmax = self.distance
        if dmax > DISTANCE_MAX:
            raise ValueError(f"distance = {[float(d) for d in self.distance]}: the communication distance must be at "
                             f"most {DISTANCE_MAX:g} km; e.g. distance = [3, 40]")
        if dmin < 0 or dmin > dmax or dmax <= 0:
            raise ValueError(
                f"distance = {list(self.distance)}: the safety distance must lie in [0, communication "
                f"distance] and the communication distance must be > 0 (km); e.g. distance = [3, 40]")
        if np.allclose(self.start[:2], self.goal[:2]):
            raise ValueError(
                f"start {list(self.start)} and goal {list(self.goal)} share (x, y); the local frame needs "
                "a horizontal start-goal direction: move the goal")
        return self


class FleetSpec(StrictModel):
    uavs: list[UAVSpec] = Field(min_length=1, description="one table per UAV, any number >= 1")

    @model_validator(mode="after")
    def _unique_names(self) -> "FleetSpec":
        names = [u.name or f"UAV-{i + 1}" for i, u in enumerate(self.uavs)]
        for i, n in enumerate(names):
            if n in names[:i]:
                first = names.index(n)
                raise ValueError(f"uavs[{i}] is named {n!r} like uavs[{first}]; names label a UAV's rows, paths "
                                 f"and panels and must differ: rename one (or leave name out for 'UAV-<i>')")
        return self


@dataclass(frozen=True)
class UAV:
    name: str
    start: np.ndarray  # (3,)
    goal: np.ndarray  # (3,)
    v_min: float
    v_max: float
    d_safe: float
    d_comm: float
    max_turn: float  # radians
    max_climb: float  # radians

    def window(self, length: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Arrival-time window ``[D / v_max, D / v_min]`` (hours) for path length ``D``."""
        d = np.asarray(length, dtype=float)
        return d / self.v_max, d / self.v_min


@dataclass(frozen=True)
class Fleet:
    uavs: tuple[UAV, ...]

    def __len__(self) -> int:
        return len(self.uavs)

    def __iter__(self):
        return iter(self.uavs)

    def __getitem__(self, i: int) -> UAV:
        return self.uavs[i]

    def pair_limits(self, i: int, j: int) -> tuple[float, float]:
        """Distance range of pair (i, j): the stricter of the two UAVs' limits."""
        a, b = self.uavs[i], self.uavs[j]
        return max(a.d_safe, b.d_safe), min(a.d_comm, b.d_comm)

    @classmethod
    def from_spec(cls, spec: FleetSpec | Mapping[str, Any]) -> "Fleet":
        s = spec if isinstance(spec, FleetSpec) else FleetSpec.model_validate(dict(spec))
        return cls(tuple(
            UAV(u.name or f"UAV-{i + 1}", np.array(u.start, float), np.array(u.goal, float),
                u.speed[0], u.speed[1], u.distance[0], u.distance[1],
                float(np.deg2rad(u.max_turn_deg)), float(np.deg2rad(u.max_climb_deg)))
            for i, u in enumerate(s.uavs)))
