"""Offshore environment: vortex wind, spherical restricted zones, Gaussian island terrain.

Each part has a pydantic *spec* (the TOML boundary: validated, unknown keys and
non-finite numbers rejected) and a frozen *value object* built from it that evaluates
arrays of points at once.  Units: km and km/h.

TOML layout (``docs/offshore.md`` has the full reference)::

    extent = [[0, 100], [0, 100]]
    [[wind.vortices]]
    centre = [60, 20]
    intensity = 100
    radius = 3        # r_bar
    core = 5          # zeta
    [[zones]]
    centre = [20, 40, 0]
    radius = 12
    risk = 12
    [[terrain.peaks]]
    centre = [45, 60]
    height = 4
    spread = [6, 6]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from pydantic import Field, field_validator

from mtjo_bench.framework.models import StrictModel

__all__ = [
    "VortexSpec", "WindSpec", "ZoneSpec", "PeakSpec", "TerrainSpec", "EnvironmentSpec",
    "LambOseenVortex", "Wind", "RestrictedZone", "Zones", "Terrain", "Environment",
]


class _Spec(StrictModel):
    """Base of the environment specs: strict types, unknown keys refused."""


#: the legal ranges of the environment's sizes (CHOOSE, ``docs/offshore.md``): wide enough for
#: any sea and any obstacle, narrow enough that no cost overflows, divides by zero or loses
#: every digit (a core of 1e-200 divided by zero; an intensity of 1e308 gave NaN wind costs)
LENGTH_RANGE = (1e-3, 1e4)   # km: vortex radius, zone radius, peak spreads
CORE_RANGE = (1e-3, 1e3)     # dimensionless, in units of the vortex radius
HEIGHT_RANGE = (1e-3, 100.0)  # km: peak height
RISK_RANGE = (1e-6, 1e6)     # zone risk coefficient
INTENSITY_MAX = 1e6          # km^2/h: |vortex circulation|
COORDINATE_MAX = 1e6         # km: |x|, |y|, |z| of any centre


def _within(field: str, lo: float, hi: float, unit: str, example: str):
    """A validator refusing values outside ``[lo, hi]`` with the legal range and an example fix."""

    def check(cls, v: float) -> float:
        if not lo <= v <= hi:
            raise ValueError(f"{field} must lie in [{lo:g}, {hi:g}]{unit}, got {v:g}; e.g. {field} = {example}")
        return v

    return field_validator(field)(classmethod(check))


def _centre(cls, v: tuple[float, ...]) -> tuple[float, ...]:
    if max(abs(c) for c in v) > COORDINATE_MAX:
        raise ValueError(f"centre = {[float(c) for c in v]}: every coordinate must lie within "
                         f"+-{COORDINATE_MAX:g} km; place it on the map")
    return v


class VortexSpec(_Spec):
    centre: tuple[float, float] = Field(description="vortex axis position (x0, y0) in km")
    intensity: float = Field(description="circulation lambda (km^2/h); negative turns clockwise")
    radius: float = Field(3.0, description="vortex radius r_bar in km (normalises r), > 0")
    core: float = Field(5.0, description="core parameter zeta (dimensionless, in units of r_bar), > 0")

    _radius = _within("radius", *LENGTH_RANGE, " km", "3")
    _core = _within("core", *CORE_RANGE, " (units of radius)", "5")
    _at = field_validator("centre")(classmethod(_centre))

    @field_validator("intensity")
    @classmethod
    def _strength(cls, v: float) -> float:
        if abs(v) > INTENSITY_MAX:
            raise ValueError(f"intensity must lie in [-{INTENSITY_MAX:g}, {INTENSITY_MAX:g}] km^2/h, got {v:g}; "
                             "e.g. intensity = 100")
        return v


class WindSpec(_Spec):
    vortices: list[VortexSpec] = Field(default_factory=list, description="Lamb-Oseen vortices, superposed")


class ZoneSpec(_Spec):
    centre: tuple[float, float, float] = Field(description="sphere centre (x, y, z) in km")
    radius: float = Field(description="sphere radius in km, > 0")
    risk: float = Field(description="risk coefficient l_j, > 0")

    _radius = _within("radius", *LENGTH_RANGE, " km", "10")
    _risk = _within("risk", *RISK_RANGE, "", "10")
    _at = field_validator("centre")(classmethod(_centre))


class PeakSpec(_Spec):
    centre: tuple[float, float] = Field(description="peak position (x, y) in km")
    height: float = Field(description="peak height h_i in km, > 0")
    spread: tuple[float, float] = Field(description="Gaussian widths (x_s, y_s) in km, each > 0")

    _height = _within("height", *HEIGHT_RANGE, " km", "3")
    _at = field_validator("centre")(classmethod(_centre))

    @field_validator("spread")
    @classmethod
    def _widths(cls, v: tuple[float, float]) -> tuple[float, float]:
        lo, hi = LENGTH_RANGE
        if not all(lo <= w <= hi for w in v):
            raise ValueError(f"spread must lie in [{lo:g}, {hi:g}] km in both widths, got {[float(w) for w in v]}; "
                             "e.g. spread = [6, 6]")
        return v


class TerrainSpec(_Spec):
    peaks: list[PeakSpec] = Field(default_factory=list, description="Gaussian peaks, summed")


class EnvironmentSpec(_Spec):
    extent: tuple[tuple[float, float], tuple[float, float]] = Field(
        ((0.0, 100.0), (0.0, 100.0)), description="map extent [[x_min, x_max], [y_min, y_max]] in km: the plots' frame; validation notes "
        "obstacles that lie wholly off it")
    wind: WindSpec = Field(default_factory=WindSpec, description="wind field")
    zones: list[ZoneSpec] = Field(default_factory=list, description="spherical restricted zones")
    terrain: TerrainSpec = Field(default_factory=TerrainSpec, description="island terrain")

    @field_validator("extent")
    @classmethod
    def _ordered(cls, v):
        for name, (lo, hi) in zip("xy", v):
            if max(abs(lo), abs(hi)) > COORDINATE_MAX:
                raise ValueError(f"extent: {name} range [{lo:g}, {hi:g}] must lie within +-{COORDINATE_MAX:g} km; "
                                 "e.g. [[0, 100], [0, 100]]")
            if not lo < hi:
                raise ValueError(f"extent: {name}_min ({lo}) must be below {name}_max ({hi}); e.g. [[0, 100], [0, 100]]")
        return v


@dataclass(frozen=True)
class LambOseenVortex:
    """Vertical-axis Lamb-Oseen vortex with an updraft (Eq. 1 of the MTJO paper).

    ``u_theta(r) = lambda / (2 pi r) (1 - exp(-(r / (r_bar zeta))^2))`` (0 at the
    axis), ``Vz = lambda / (pi zeta^2) exp(-(r / (r_bar zeta))^2)``: the core radius is
    ``rc = r_bar * zeta`` (CHOOSE, ``docs/offshore.md``).
    """

    x0: float
    y0: float
    intensity: float
    radius: float
    core: float

    @property
    def core_radius(self) -> float:
        return self.radius * self.core

    def velocity_xyz(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Components (Vx, Vy, Vz) at horizontal positions ``x``, ``y`` (any equal shapes)."""
        dx, dy = x - self.x0, y - self.y0
        r2 = dx * dx + dy * dy
        g = np.exp(r2 * (-1.0 / self.core_radius**2))
        safe = np.where(r2 > 0, r2, 1.0)
        # u_theta / r = lambda (1 - g) / (2 pi r^2); its limit at r = 0 is finite and u = 0 there
        k = np.where(r2 > 0, (self.intensity / (2.0 * np.pi)) * (1.0 - g) / safe, 0.0)
        return -k * dy, k * dx, (self.intensity / (np.pi * self.core**2)) * g

    def velocity(self, points: np.ndarray) -> np.ndarray:
        """Wind vector (km/h) at ``points[..., 3]``."""
        p = np.asarray(points, dtype=float)
        return np.stack(self.velocity_xyz(p[..., 0], p[..., 1]), axis=-1)


@dataclass(frozen=True)
class Wind:
    vortices: tuple[LambOseenVortex, ...]

    def velocity_xyz(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Summed components (Vx, Vy, Vz) of every vortex at ``x``, ``y``."""
        vx, vy, vz = np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)
        for v in self.vortices:
            a, b, c = v.velocity_xyz(x, y)
            vx, vy, vz = vx + a, vy + b, vz + c
        return vx, vy, vz

    def velocity(self, points: np.ndarray) -> np.ndarray:
        """Wind vector (km/h) at ``points[..., 3]``; returns shape ``points.shape``."""
        p = np.asarray(points, dtype=float)
        return np.stack(self.velocity_xyz(p[..., 0], p[..., 1]), axis=-1)


@dataclass(frozen=True)
class RestrictedZone:
    centre: np.ndarray  # (3,)
    radius: float
    risk: float

    def contains(self, points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(points) - self.centre, axis=-1) < self.radius


@dataclass(frozen=True)
class Zones:
    """All restricted zones as arrays: ``centres`` (J, 3), ``radii`` (J,), ``risks`` (J,)."""

    items: tuple[RestrictedZone, ...]

    def __post_init__(self) -> None:
        c = np.array([z.centre for z in self.items], dtype=float).reshape(-1, 3)
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "radii", np.array([z.radius for z in self.items], dtype=float))
        object.__setattr__(self, "risks", np.array([z.risk for z in self.items], dtype=float))

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self):
        return iter(self.items)

    def __getitem__(self, i: int) -> RestrictedZone:
        return self.items[i]

    def depth(self, points: np.ndarray) -> np.ndarray:
        """``1 - d / R_j`` for every point and zone: shape ``points.shape[:-1] + (J,)``."""
        p = np.asarray(points, dtype=float)
        # |p - c|^2 = |p|^2 - 2 p.c + |c|^2: one matrix product instead of an (..., J, 3) array
        d2 = (p * p).sum(-1)[..., None] - 2.0 * (p @ self.centres.T) + (self.centres**2).sum(-1)
        return 1.0 - np.sqrt(np.maximum(d2, 0.0)) / self.radii


@dataclass(frozen=True)
class Terrain:
    """``Z(x, y) = sum_i h_i exp(-((x - x_i)/xs_i)^2 - ((y - y_i)/ys_i)^2)`` (Eq. 3)."""

    centres: np.ndarray  # (P, 2)
    heights: np.ndarray  # (P,)
    spreads: np.ndarray  # (P, 2)

    def height(self, x: Any, y: Any) -> np.ndarray:
        """Terrain height (km) at ``(x, y)``; the arrays broadcast."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if x.ndim == 0:
            u = (x[..., None] - self.centres[:, 0]) / self.spreads[:, 0]
            v = (y[..., None] - self.centres[:, 1]) / self.spreads[:, 1]
            return np.exp(-(u * u) - v * v) @ self.heights
        # peak-major (P, N) so that every operation runs along the long axis, then the
        # very same stacked (..., P) @ (P,) product as the point-major form: the BLAS
        # calls, hence the bits, are those of the plain expression
        c, w = self.centres[:, :, None], self.spreads[:, :, None]
        u = (x.reshape(1, -1) - c[:, 0]) / w[:, 0]
        v = (y.reshape(1, -1) - c[:, 1]) / w[:, 1]
        g = np.exp(-(u * u) - v * v)
        return np.ascontiguousarray(g.T).reshape(x.shape + (-1,)) @ self.heights


@dataclass(frozen=True)
class Environment:
    wind: Wind
    zones: Zones
    terrain: Terrain
    extent: tuple[tuple[float, float], tuple[float, float]]

    @classmethod
    def from_spec(cls, spec: EnvironmentSpec | Mapping[str, Any]) -> "Environment":
        s = spec if isinstance(spec, EnvironmentSpec) else EnvironmentSpec.model_validate(dict(spec))
        wind = Wind(tuple(LambOseenVortex(v.centre[0], v.centre[1], v.intensity, v.radius, v.core)
                          for v in s.wind.vortices))
        zones = Zones(tuple(RestrictedZone(np.array(z.centre, dtype=float), z.radius, z.risk) for z in s.zones))
        pk = s.terrain.peaks
        terrain = Terrain(
            np.array([p.centre for p in pk], dtype=float).reshape(-1, 2),
            np.array([p.height for p in pk], dtype=float),
            np.array([p.spread for p in pk], dtype=float).reshape(-1, 2),
        )
        return cls(wind, zones, terrain, s.extent)
