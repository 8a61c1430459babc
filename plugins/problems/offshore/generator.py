"""Seeded scenario instances for fleets of any size, each with a feasibility certificate.

Same rules, different seeds (like BBOB's instances): for ``uavs`` UAVs and a ``seed``
the generator lays out a corridor of parallel lanes (one per UAV, ``spacing`` km
apart, start points staggered along the lanes), bends it sideways by up to ``bend``
km, and builds a certificate: one decision vector per UAV whose spline follows its
lane (``y'_k = A sin(pi k / (K + 1))``, ``z'`` straight from start to goal height).
Islands, restricted zones and vortices are then drawn on the map around it; an island
or zone is kept only when the certificate stays clear of it, and half of them are
drawn on the straight start-goal lines, so that flying straight is not the answer.
The instance is accepted only when the problem's own final verdict
(:func:`~.report.describe_team`) declares the certificate feasible.

Requests that cannot be met are refused before any drawing, with one line naming the
option, the value and the fix: more UAVs than the communication distance can hold at
the spacing, a spacing below the safety distance, a bend beyond the lateral bound,
speed ranges whose arrival windows cannot be made to intersect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field

from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.models import StrictModel

__all__ = ["InstanceOptions", "Instance", "generate_instance", "verify_certificate", "to_toml"]

#: clearances the certificate keeps (km): from a zone surface, below its path to the terrain
ZONE_MARGIN = 1.0
TERRAIN_MARGIN = 0.5
#: terrain height allowed under a start or goal (km): starts and goals are on open sea
SEA_LEVEL = 0.05


class InstanceOptions(StrictModel):
    """Options of the instance generator (``mtjo-bench generate`` and ``params.generate``)."""

    uavs: int = Field(ge=1, le=64, description="number of UAVs N")
    seed: int = Field(ge=0, description="instance seed (same options and seed -> same instance)")
    islands: int = Field(6, ge=0, le=50, description="terrain peaks")
    zones: int = Field(4, ge=0, le=50, description="restricted zones")
    vortices: int = Field(2, ge=0, le=20, description="Lamb-Oseen vortices")
    length: float = Field(80.0, ge=20.0, le=500.0, description="start-goal distance of the lanes (km)")
    safety: float = Field(3.0, gt=0.0, description="safety distance of every UAV (km)")
    spacing: float | None = Field(None, gt=0.0, description="lane spacing (km); default 1.5 x safety")
    communication: float | None = Field(
        None, gt=0.0, description="communication distance (km); default 40, or the smallest multiple of 5 "
        "that holds the fleet with 25 % to spare")
    stagger: float = Field(6.0, ge=0.0, description="starts lie up to this far (km) along their lanes apart")
    bend: float = Field(12.0, ge=0.0, description="largest sideways bend of the corridor (km)")
    lateral_bound: float = Field(30.0, gt=0.0, description="the problem's lateral_bound the certificate must respect (km)")
    speed_low: tuple[float, float] = Field((38.0, 42.0), description="range v_min is drawn from (km/h)")
    speed_high: tuple[float, float] = Field((58.0, 62.0), description="range v_max is drawn from (km/h)")
    start_z: float = Field(2.0, gt=SEA_LEVEL, description="altitude of every start (km)")
    goal_z: tuple[float, float] = Field((3.0, 5.0), description="range of the goals' common altitude (km)")


@dataclass(frozen=True)
class Instance:
    """A generated scenario: TOML-ready ``environment`` and ``fleet`` tables and the certificate."""

    options: InstanceOptions
    environment: dict[str, Any]
    fleet: dict[str, Any]
    #: ``{"key_points", "samples", "zone_samples", "paths": [{"name", "x"}]}``
    certificate: dict[str, Any]


def _refuse(msg: str) -> None:
    raise ConfigError(f"generate: {msg}")


def _fleet_span(o: InstanceOptions, spacing: float) -> float:
    return math.hypot((o.uavs - 1) * spacing, o.stagger)


def _check(o: InstanceOptions) -> tuple[float, float]:
    """Refuse impossible requests; return (spacing, communication)."""
    spacing = o.spacing if o.spacing is not None else 1.5 * o.safety
    if spacing < 1.05 * o.safety:
        _refuse(f"spacing = {spacing} km is below 1.05 x safety ({1.05 * o.safety:.3f} km): lanes that close "
                "leave no room for the search; raise --spacing or lower --safety")
    span = _fleet_span(o, spacing)
    comm = o.communication
    if comm is None:
        comm = 40.0 if span <= 0.75 * 40.0 else 5.0 * math.ceil(span / 0.75 / 5.0)
    if span > 0.9 * comm:
        _refuse(f"uavs = {o.uavs}: {o.uavs} lanes {spacing} km apart (stagger {o.stagger} km) span {span:.1f} km, "
                f"more than 90 % of the communication distance {comm} km; use at most "
                f"{max(1, int(math.sqrt(max((0.9 * comm) ** 2 - o.stagger**2, 0.0)) // spacing) + 1)} UAVs, "
                "a smaller --spacing or a larger --communication")
    if o.bend > o.lateral_bound - 2.0:
        _refuse(f"bend = {o.bend} km: the certificate's key points must stay within lateral_bound - 2 = "
                f"{o.lateral_bound - 2.0} km; lower --bend or raise --lateral-bound")
    for name, (lo, hi) in (("speed_low", o.speed_low), ("speed_high", o.speed_high), ("goal_z", o.goal_z)):
        if not 0 < lo <= hi:
            _refuse(f"{name} = {[lo, hi]}: give a range 0 < low <= high, e.g. {name} = "
                    f"{[38, 42] if name == 'speed_low' else [58, 62] if name == 'speed_high' else [3, 5]}")
    if o.stagger >= 0.5 * o.length:
        _refuse(f"stagger = {o.stagger} km: keep it below half the lane length ({0.5 * o.length} km)")
    # arrival windows [D / v_max, D / v_min] of lanes of lengths D in [length - stagger, length]
    # intersect for every draw iff the slowest v_max over the shortest lane is not later
    # than the fastest v_min over the longest lane
    ratio = o.speed_high[0] / o.speed_low[1]
    need = o.length / (o.length - o.stagger)
    if ratio < need * 1.02:
        _refuse(f"speed_low = {list(o.speed_low)}, speed_high = {list(o.speed_high)}: arrival windows cannot be "
                f"made to intersect for every draw (lowest v_max / highest v_min = {ratio:.3f}, the lanes need "
                f">= {need * 1.02:.3f}); lower speed_low or raise speed_high, or lower --stagger")
    return spacing, comm


def _certificate_x(K: int, bend: float, dz: float) -> np.ndarray:
    k = np.arange(1, K + 1) / (K + 1)
    return np.concatenate([bend * np.sin(np.pi * k), dz * k])


def generate_instance(options: InstanceOptions | dict[str, Any], key_points: int = 10, samples: int = 50,
                      zone_samples: int = 10, max_tries: int = 400, altitude: Any = None) -> Instance:
    """Build the instance of ``options`` (same options -> same instance, bit for bit); its certificate
    is verified in the search box of ``options.lateral_bound`` and ``altitude`` (None: the default)."""
    from .encoding import PathEncoding
    from .environment import Environment
    from .fleet import Fleet

    o = options if isinstance(options, InstanceOptions) else InstanceOptions.model_validate(dict(options))
    spacing, comm = _check(o)
    rng = np.random.default_rng(np.random.SeedSequence(o.seed, spawn_key=(o.uavs,)))
    N = o.uavs
    heading = rng.uniform(0.0, 2.0 * np.pi)
    t = np.array([math.cos(heading), math.sin(heading)])
    nrm = np.array([-t[1], t[0]])
    bend = o.bend * rng.uniform(0.6, 1.0) * rng.choice([-1.0, 1.0])
    goal_z = float(rng.uniform(*o.goal_z))
    offsets = (np.arange(N) - (N - 1) / 2.0) * spacing
    shift = rng.uniform(0.0, o.stagger, N)
    # a provisional frame centred at the origin; translated onto the map below
    starts = offsets[:, None] * nrm + shift[:, None] * t
    goals = offsets[:, None] * nrm + o.length * t
    v_min = rng.uniform(*o.speed_low, N)
    v_max = rng.uniform(*o.speed_high, N)

    def fleet_table(origin: np.ndarray) -> dict[str, Any]:
        return {"uavs": [{
            "name": f"UAV-{i + 1}",
            "start": [*(starts[i] + origin).round(6).tolist(), o.start_z],
            "goal": [*(goals[i] + origin).round(6).tolist(), goal_z],
            "speed": [round(float(v_min[i]), 4), round(float(v_max[i]), 4)],
            "distance": [o.safety, comm],
        } for i in range(N)]}

    # map: the lanes with the bend, plus 15 km all round
    probe = Fleet.from_spec(fleet_table(np.zeros(2)))
    X = [_certificate_x(key_points, bend, goal_z - o.start_z) for _ in range(N)]
    encs = [PathEncoding(u, key_points, samples, zone_samples) for u in probe]
    pts = np.concatenate([e.decode(x[None])[0][:, :2] for e, x in zip(encs, X)])
    lo, hi = pts.min(0) - 15.0, pts.max(0) + 15.0
    origin = -lo
    extent = [[0.0, round(float(hi[0] - lo[0]), 3)], [0.0, round(float(hi[1] - lo[1]), 3)]]
    fleet = fleet_table(origin)
    F = Fleet.from_spec(fleet)
    encs = [PathEncoding(u, key_points, samples, zone_samples) for u in F]
    paths = np.concatenate([e.decode(x[None])[0] for e, x in zip(encs, X)])  # (N M, 3)
    zone_pts = np.concatenate([e.decode_zone_samples(x[None])[0] for e, x in zip(encs, X)])
    ends = np.array([p for u in F for p in (u.start, u.goal)])
    lines = [(u.start[:2], u.goal[:2]) for u in F]
    size = np.array([extent[0][1], extent[1][1]])

    def centre(on_line: bool) -> np.ndarray:
        if on_line:
            a, b = lines[int(rng.integers(N))]
            return a + rng.uniform(0.2, 0.8) * (b - a) + rng.normal(0.0, 2.0, 2)
        return rng.uniform(0.0, 1.0, 2) * size

    zones: list[dict[str, Any]] = []
    for j in range(o.zones):
        for _ in range(max_tries):
            c = np.array([*centre(j % 2 == 0), 0.0])
            r = float(rng.uniform(6.0, 12.0))
            if (np.linalg.norm(zone_pts - c, axis=1).min() >= r + ZONE_MARGIN
                    and np.linalg.norm(ends - c, axis=1).min() >= r + ZONE_MARGIN):
                zones.append({"centre": c.round(4).tolist(), "radius": round(r, 4),
                              "risk": round(float(rng.uniform(8.0, 15.0)), 4)})
                break
        else:
            _refuse(f"zones = {o.zones}: could place only {len(zones)} zones clear of the certificate in "
                    f"{max_tries} tries; ask for fewer zones or a longer --length")
    peaks: list[dict[str, Any]] = []
    height = np.zeros(paths.shape[0])
    height_ends = np.zeros(ends.shape[0])
    for j in range(o.islands):
        for _ in range(max_tries):
            c = centre(j % 2 == 0)
            h = float(rng.uniform(2.5, 6.5))
            s = rng.uniform(3.0, 7.0, 2)
            g = h * np.exp(-(((paths[:, 0] - c[0]) / s[0]) ** 2) - ((paths[:, 1] - c[1]) / s[1]) ** 2)
            ge = h * np.exp(-(((ends[:, 0] - c[0]) / s[0]) ** 2) - ((ends[:, 1] - c[1]) / s[1]) ** 2)
            if (height + g <= paths[:, 2] - TERRAIN_MARGIN).all() and (height_ends + ge <= SEA_LEVEL).all():
                height, height_ends = height + g, height_ends + ge
                peaks.append({"centre": c.round(4).tolist(), "height": round(h, 4),
                              "spread": s.round(4).tolist()})
                break
        else:
            _refuse(f"islands = {o.islands}: could place only {len(peaks)} islands clear of the certificate in "
                    f"{max_tries} tries; ask for fewer islands or a longer --length")
    vortices = [{"centre": (rng.uniform(0.0, 1.0, 2) * size).round(4).tolist(),
                 "intensity": round(float(rng.uniform(60.0, 140.0) * rng.choice([-1.0, 1.0])), 4),
                 "radius": 3.0, "core": 5.0} for _ in range(o.vortices)]
    environment = {"extent": extent, "wind": {"vortices": vortices}, "zones": zones, "terrain": {"peaks": peaks}}
    certificate = {"key_points": key_points, "samples": samples, "zone_samples": zone_samples,
                   "paths": [{"name": f"UAV-{i + 1}", "x": X[i].round(12).tolist()} for i in range(N)]}
    inst = Instance(o, environment, fleet, certificate)
    verdict = verify_certificate(inst, altitude)
    if not verdict["feasible"]:  # the construction guarantees it in the default box; refuse loudly if it does not hold
        boxed = any("outside the search box" in f for f in verdict["failures"])
        fix = ("widen altitude to hold the starts' and goals' heights (--start-z, --goal-z), or lower them"
               if boxed else "change --bend or --spacing")
        _refuse(f"uavs = {N}, seed = {o.seed}: the constructed plan fails the final verdict"
                f"{'' if altitude is None else f' in altitude = {list(altitude)}'} "
                f"({'; '.join(verdict['failures'][:3])}); {fix}")
    return inst


def verify_certificate(inst: Instance, altitude: Any = None) -> dict[str, Any]:
    """The problem's own final verdict (``describe``) on the instance's certificate, in the search
    box of the generator's ``lateral_bound`` and of ``altitude`` (the problem's default if None)."""
    from .problem import OffshoreParams, OffshoreUAV

    c = inst.certificate
    extra = {} if altitude is None else {"altitude": tuple(altitude)}
    params = OffshoreParams(environment=inst.environment, fleet=inst.fleet, key_points=c["key_points"],
                            samples=c["samples"], zone_samples=c["zone_samples"],
                            lateral_bound=inst.options.lateral_bound, **extra)
    problem = OffshoreUAV(params)
    team = [np.asarray(p["x"], dtype=float) for p in c["paths"]]
    K = int(c["key_points"])
    for i, x in enumerate(team):
        lo, hi = problem.bounds(i)
        out = np.flatnonzero((x < lo) | (x > hi))
        if out.size:
            j = int(out[0])
            what = (f"lateral offset y' = {x[j]:.3g} km outside +-{hi[j]:g} km (lateral_bound)" if j < K else
                    f"key-point altitude outside the altitude range (its z' {x[j]:.3g} against [{lo[j]:.3g}, "
                    f"{hi[j]:.3g}])")
            return {"feasible": False, "failures": [f"{c['paths'][i]['name']}: certificate outside the search box: "
                                                    f"{what}"]}
    return problem.describe(team)


# ---------------------------------------------------------------- TOML output
def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(table: dict[str, Any], header: str = "", _prefix: str = "") -> str:
    """TOML text of nested tables of numbers, strings and lists (arrays of tables as ``[[...]]``)."""
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    simple = {k: v for k, v in table.items()
              if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
    for k, v in simple.items():
        lines.append(f"{k} = {_value(v)}")
    for k, v in table.items():
        if k in simple:
            continue
        name = f"{_prefix}{k}"
        if isinstance(v, dict):
            lines += ["", f"[{name}]", to_toml(v, _prefix=f"{name}.")]
        else:
            for item in v:
                lines += ["", f"[[{name}]]", to_toml(item, _prefix=f"{name}.")]
    return "\n".join(lines).strip("\n") + "\n"


def write_instance(inst: Instance) -> dict[str, str]:
    """File name -> TOML text: ``scenario.toml``, ``fleet.toml``, ``certificate.toml``."""
    o = inst.options
    what = f"generated instance: {o.uavs} UAV{'s' if o.uavs != 1 else ''}, seed {o.seed} (mtjo-bench generate)"
    return {
        "scenario.toml": to_toml(inst.environment, header=what),
        "fleet.toml": to_toml(inst.fleet, header=what),
        "certificate.toml": to_toml(
            {"options": o.model_dump(mode="json", exclude_none=True), **inst.certificate},
            header=f"{what}\nfeasibility certificate: one decision vector per UAV (y' then z' of the key "
                   "points) that the problem's final verdict declares feasible"),
    }
