"""The ``offshore_uav`` problem plugin: cooperative multi-UAV offshore path planning.

One agent per UAV.  A candidate of UAV ``agent`` is decoded to a world path and
scored by Eq. 37 against the other UAVs' current best paths (``team``), point k
against point k.  The reference of every parameter and CHOOSE decision is
``docs/offshore.md``.
"""

from __future__ import annotations

import re
from typing import Any, ClassVar, Literal, Mapping, Sequence

import numpy as np
from pydantic import BaseModel, Field, ValidationError, create_model, model_validator

from mtjo_bench.framework.config import format_validation_error, read_toml
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.library import article, data_file, data_kind
from mtjo_bench.framework.models import StrictModel
from mtjo_bench.framework.problem import BlockInfo, Evaluation, Problem, ProblemParams

from .cost import COMPONENTS, CostSettings
from .encoding import PathEncoding
from .environment import Environment, EnvironmentSpec
from .fleet import Fleet, FleetSpec
from .generator import InstanceOptions, generate_instance

__all__ = ["OffshoreUAV", "OffshoreParams", "Weights", "warm_kernel"]


#: the highest key-point altitude allowed (km; CHOOSE, docs/offshore.md): 1e300 overflowed the costs
ALTITUDE_MAX = 1000.0
#: the largest weight, wind constant (|b|) and time weight (CHOOSE, docs/offshore.md): the cost terms are of
#: order 1 to 1e4, and a weight or wind offset of 1e307 overflowed every cost to +inf or -inf
WEIGHT_MAX = 1e6


class Weights(StrictModel):
    w1: float = Field(2.0, ge=0, le=WEIGHT_MAX, description="weight of the path length Cl")
    w2: float = Field(20.0, ge=0, le=WEIGHT_MAX, description="weight of the length-scaled zone risk Cl * Cr")
    w3: float = Field(2.0, ge=0, le=WEIGHT_MAX, description="weight of the smoothness cost Cs")
    w4: float = Field(300.0, ge=0, le=WEIGHT_MAX, description="weight of the wind cost Cv")
    w5: float = Field(1.0, ge=0, le=WEIGHT_MAX, description="weight of the terrain cost Ct (0 or inf; 0 ignores terrain)")
    w6: float = Field(1.0, ge=0, le=WEIGHT_MAX, description="weight of the inter-UAV distance cost Cd")


class OffshoreParams(ProblemParams):
    environment: EnvironmentSpec = Field(description="scenario: a built-in name (e.g. \"scenario1\"), a TOML file path (relative to the experiment file) or an inline table")
    fleet: FleetSpec = Field(description="fleet: a built-in name (e.g. \"two_uav\"), a TOML file path (relative to the experiment file) or an inline table")
    key_points: int = Field(10, ge=1, le=200, description="key points K per UAV; dimension D = 2K")
    samples: int = Field(50, ge=3, le=100_000, description="path samples M on the spline, start and goal included")
    zone_samples: int = Field(10, ge=1, le=1000, description="zone-test samples per segment (fractions 0, 1/s, ...)")
    weights: Weights = Field(default_factory=Weights, description="w1..w6 of Eq. 37")
    lateral_bound: float = Field(30.0, gt=0, le=1e4, description="y' of a key point lies in [-b, b] km")
    altitude: tuple[float, float] = Field((0.5, 6.0), description="world altitude range [z_low, z_high] of the key points, km")
    climb_cost: Literal["change", "angle", "both"] = Field(
        "both", description="climb part of Cs: 'change' counts |phi_j - phi_j-1| beyond the limit (Eq. 39 as "
        "restated), 'angle' counts |phi_j| beyond the limit (the 45 deg climb constraint), 'both' adds the two")
    wind_a: float = Field(1.0, gt=0, le=WEIGHT_MAX, description="sigmoid scale a of Eq. 44: Cv = a / (1 + exp(-x)) - b")
    wind_b: float = Field(0.5, ge=-WEIGHT_MAX, le=WEIGHT_MAX,
                          description="sigmoid offset b of Eq. 44 (a / 2 makes calm air cost 0)")
    clearance_scale: float = Field(1.0, gt=0, description="terrain clearance (km) at which the obstacle block risk falls to 1/e")
    generate: InstanceOptions | None = Field(
        None, description="a generated instance instead of environment and fleet files: the generator's options "
        "(uavs, seed, ...; see docs/offshore.md); resolved into the inlined environment and fleet")
    initialisation: Literal["uniform", "lines"] = Field(
        "uniform", description="initial populations: 'uniform' in the bounds (the paper) or 'lines': around the "
        "straight start-goal line (y' = 0, z' straight from start to goal height) with Gaussian noise")
    init_noise: float = Field(0.1, gt=0, le=1, description="with initialisation = 'lines': noise sd as a fraction "
                              "of the y' bound and of the z' range")
    violation: Literal["sum", "normalized"] = Field(
        "sum", description="violation degree: 'sum' of the families in their own units (as before) or "
        "'normalized': every family made dimensionless by its documented scale (docs/offshore.md) before summing")
    time_weight: float = Field(0.0, ge=0, le=WEIGHT_MAX, description="weight of the arrival-time gap (hours) added to the cost; "
                               "0 keeps Eq. 37 unchanged")

    @model_validator(mode="after")
    def _scenario(self) -> "OffshoreParams":
        lo, hi = self.altitude
        if not lo < hi:
            raise ValueError(f"altitude = {[lo, hi]}: need z_low < z_high (km), e.g. altitude = [0.5, 10]")
        if lo < 0:
            raise ValueError(f"altitude = {[lo, hi]}: z_low must be >= 0 km (sea level: key points fly above the "
                             "sea), e.g. altitude = [0.5, 6]")
        if hi > ALTITUDE_MAX:
            raise ValueError(f"altitude = {[lo, hi]}: z_high must be at most {ALTITUDE_MAX:g} km, e.g. altitude = [0.5, 6]")
        if self.samples < self.key_points + 2:
            raise ValueError(
                f"samples = {self.samples} is below key_points + 2 = {self.key_points + 2}; "
                "sample the spline at least once per knot (default samples = 50)")
        too_many = zone_tests_fault(self.samples, self.zone_samples)
        if too_many:
            raise ValueError(too_many)
        check_scenario(Environment.from_spec(self.environment), Fleet.from_spec(self.fleet))
        check_windows(Fleet.from_spec(self.fleet), self)
        return self


#: the most zone-test points per path, (samples - 1) * zone_samples (the defaults make 490)
MAX_ZONE_TESTS = 200_000


def zone_tests_fault(samples: int, zone_samples: int) -> str | None:
    """Why ``samples`` and ``zone_samples`` (each legal alone) are too many together, or None."""
    inserted = (samples - 1) * zone_samples
    if inserted <= MAX_ZONE_TESTS:
        return None
    return (f"samples = {samples} with zone_samples = {zone_samples} tests {inserted:,} points per path for the "
            f"zones, above {MAX_ZONE_TESTS:,} ((samples - 1) * zone_samples, which a path's evaluation and its "
            f"final check hold in memory); lower either, e.g. zone_samples = {max(1, MAX_ZONE_TESTS // (samples - 1))}")


#: parameters added after the paper replication: left out of the resolved parameters while
#: at their defaults, so the run keys of experiments that do not use them stay as they were
_NEW_DEFAULTS: dict[str, Any] = {"generate": None, "initialisation": "uniform", "init_noise": 0.1,
                                 "violation": "sum", "time_weight": 0.0}


def longest_path_bound(length_xy: float, dz: float, p: "OffshoreParams") -> float:
    """An upper bound (km) on the length of any decodable path of a UAV.

    Every sample's y' and z' lie within ``lam`` times the knots' range, ``lam`` the
    largest absolute row sum of the spline matrix; each of the ``M - 1`` segments is
    then at most ``hypot(L / (M - 1), 2 lam b, lam dz_range)`` long.
    """
    from .encoding import spline_matrix

    lam = float(np.abs(spline_matrix(p.key_points, np.linspace(0, 1, p.samples))).sum(1).max())
    span_z = max(p.altitude[1] - p.altitude[0], abs(dz))
    seg = float(np.hypot(np.hypot(length_xy / (p.samples - 1), 2 * lam * p.lateral_bound), lam * span_z))
    return (p.samples - 1) * seg


def violation_scales(problem: "OffshoreUAV", agent: int) -> dict[str, tuple[float, bool]]:
    """Scale of every violation family of UAV ``agent`` for ``violation = "normalized"``.

    Family -> (factor, divided by the number of partners).  Each family becomes a mean
    relative excess over its checkpoints: terrain depth per path sample in units of
    ``clearance_scale``; zone depth (``1 - d / R`` per inserted sample) per unit of the
    zones' mean risk; heading/climb excess per sample in units of the UAV's limit;
    safety and communication shortfall/excess per sample and partner in units of the
    distance limit; the arrival-window gap in units of the UAV's fastest straight
    flight time.
    """
    p = problem.params
    u = problem.fleet[agent]
    M = p.samples
    env = problem.environment
    risk = float(np.mean(env.zones.risks)) if len(env.zones) else 1.0
    others = [j for j in range(len(problem.fleet)) if j != agent]
    lims = [problem.fleet.pair_limits(agent, j) for j in others] or [(u.d_safe, u.d_comm)]
    d_safe = max(float(np.mean([a for a, _ in lims])), 1e-9)
    d_comm = float(np.mean([b for _, b in lims]))
    straight = float(np.linalg.norm(u.goal - u.start)) / u.v_max
    return {
        "violation_terrain": (1.0 / (M * p.clearance_scale), False),
        "violation_zone": (1.0 / risk, False),
        "violation_limits": (1.0 / (M * min(u.max_turn, u.max_climb)), False),
        "violation_safety": (1.0 / (M * d_safe), True),
        "violation_communication": (1.0 / (M * d_comm), True),
        "time_gap": (1.0 / straight, False),
    }


def sampling_notes(spec: EnvironmentSpec, fleet: Fleet, samples: int, z_low: float) -> list[str]:
    """Warnings: islands narrower than the spacing of the path samples.

    The terrain is tested at the path samples only.  An island is ``w = 2 s sqrt(ln(h / z_low))``
    km wide at the lowest key-point altitude (``s`` its smaller spread, ``h`` its height);
    where ``w`` is below the spacing of a UAV's samples along its straight line, a path
    can cross it between two samples and count as clear of the terrain.
    """
    if z_low <= 0.0:  # at or below sea level a Gaussian island has no edge: nothing to step over
        return []
    peaks = spec.terrain.peaks
    notes = []
    for k, pk in enumerate(peaks):
        if pk.height <= z_low:
            continue  # below every key point
        width = 2.0 * min(pk.spread) * float(np.sqrt(np.log(pk.height / z_low)))
        for u in fleet:
            length = float(np.linalg.norm((u.goal - u.start)[:2]))
            spacing = length / (samples - 1)
            if width < spacing:
                need = int(np.ceil(2.0 * length / width)) + 1  # two samples across the island
                notes.append(f"terrain.peaks[{k}] is {width:.2f} km wide at altitude {z_low} km, less than the "
                             f"{spacing:.2f} km between {u.name}'s path samples (samples = {samples}): a path may "
                             f"cross it between two samples and count as clear of the terrain; raise samples "
                             f"to {need} or more")
                break
    return notes


def placement_notes(spec: EnvironmentSpec, fleet: Fleet, lateral_bound: float) -> list[str]:
    """Warnings: obstacles that cannot matter where they are.

    A zone, island or vortex wholly outside the map extent and every start and goal, widened
    by ``lateral_bound`` (how far a path can swing off its start-goal line), or a zone wholly
    below sea level (key points fly at or above it), is most likely a typo in its centre.
    """
    (x0, x1), (y0, y1) = spec.extent
    ends = np.array([p for u in fleet for p in (u.start, u.goal)], dtype=float)
    x0, x1 = min(x0, ends[:, 0].min()) - lateral_bound, max(x1, ends[:, 0].max()) + lateral_bound
    y0, y1 = min(y0, ends[:, 1].min()) - lateral_bound, max(y1, ends[:, 1].max()) + lateral_bound

    def outside(cx: float, cy: float, reach: float) -> bool:
        return cx + reach < x0 or cx - reach > x1 or cy + reach < y0 or cy - reach > y1

    where = (f"outside [[{x0:g}, {x1:g}], [{y0:g}, {y1:g}]] km (the map and every start and goal, widened by "
             f"the lateral bound {lateral_bound:g} km)")
    notes = []
    for j, z in enumerate(spec.zones):
        if outside(z.centre[0], z.centre[1], z.radius):
            notes.append(f"zones[{j}] (centre {list(z.centre)}, radius {z.radius:g} km) lies wholly {where}: "
                         "no path comes near it; check its centre")
        elif z.centre[2] + z.radius <= 0.0:
            notes.append(f"zones[{j}] (centre {list(z.centre)}, radius {z.radius:g} km) lies wholly below sea level, "
                         "where no path flies: it has no effect; check its centre's z")
    for k, pk in enumerate(spec.terrain.peaks):
        if outside(pk.centre[0], pk.centre[1], 3.0 * max(pk.spread)):
            notes.append(f"terrain.peaks[{k}] (centre {list(pk.centre)}) lies wholly {where}: "
                         "no path comes near it; check its centre")
    for k, v in enumerate(spec.wind.vortices):
        if outside(v.centre[0], v.centre[1], 3.0 * v.radius * v.core):
            notes.append(f"wind.vortices[{k}] (centre {list(v.centre)}) lies wholly {where}: "
                         "its wind hardly reaches the paths; check its centre")
    for i, u in enumerate(fleet):  # key points may swing lateral_bound off a line far shorter than that
        d = float(np.hypot(*(np.asarray(u.goal, float) - np.asarray(u.start, float))[:2]))
        if lateral_bound > 2.0 * d:
            notes.append(f"fleet.uavs[{i}] ({u.name}): start and goal are {d:.3g} km apart, and lateral_bound = "
                         f"{lateral_bound:g} km lets its key points swing up to that far to the side: most decoded "
                         f"paths are detours that break the turn limits; a lateral_bound near {max(d / 2, 0.1):.2g} km "
                         "fits this UAV")
    return notes


def climb_notes(fleet: Fleet, altitude: Sequence[float], key_points: int) -> list[str]:
    """Warnings: UAVs whose climb limit their start and goal, or the key points' altitude
    range, make hard or impossible to keep.

    The key points lie within ``altitude`` (world z), at x' fractions ``k / (K + 1)`` of the
    start-goal distance ``L``: a start or goal outside that range is reached over the first
    or last section, about ``L / (K + 1)`` along the line, whose climb is estimated as the
    altitude gap over that length.  A start and goal whose straight line climbs above the limit
    need a longer path.  Estimates (a path swinging sideways is longer), so notes, not refusals.
    """
    z_low, z_high = float(altitude[0]), float(altitude[1])
    notes = []
    for i, u in enumerate(fleet):
        d = float(np.hypot(*(np.asarray(u.goal, float) - np.asarray(u.start, float))[:2]))
        limit = float(np.rad2deg(u.max_climb))
        rise = abs(float(u.goal[2]) - float(u.start[2]))
        direct = float(np.rad2deg(np.arctan2(rise, d)))
        said = False
        for end, z in (("start", float(u.start[2])), ("goal", float(u.goal[2]))):
            gap = max(z - z_high, z_low - z, 0.0)
            section = d / (key_points + 1)
            angle = float(np.rad2deg(np.arctan2(gap, section)))
            if gap > 0.0 and angle > limit:
                side = "above" if z > z_high else "below"
                fix = (f"raise altitude's upper end to {z:g} km or more" if z > z_high
                       else f"lower altitude's lower end to {max(z, 0.0):g} km or less")
                notes.append(f"fleet.uavs[{i}] ({u.name}): its {end} at z = {z:g} km lies {gap:g} km {side} the key "
                             f"points' altitude range {[z_low, z_high]} km, to be covered over the {section:.3g} km "
                             f"of its {'first' if end == 'start' else 'last'} section: a climb of about {angle:.0f} "
                             f"deg, above its limit of {limit:g} deg, so most paths break it; {fix}")
                said = True
        if not said and direct > limit:
            notes.append(f"fleet.uavs[{i}] ({u.name}): its start and goal are {d:.3g} km apart with {rise:g} km of "
                         f"altitude between them, a straight climb of {direct:.0f} deg, above its limit of "
                         f"{limit:g} deg: only a path much longer than the straight line can keep it; check the "
                         "start and goal")
    return notes


def window_notes(fleet: Fleet) -> list[str]:
    """Warnings: UAVs whose straight flight cannot meet the fleet's latest earliest arrival."""
    notes = []
    d = [float(np.linalg.norm(u.goal - u.start)) for u in fleet]
    early = [di / u.v_max for di, u in zip(d, fleet)]
    j = int(np.argmax(early))
    for i, u in enumerate(fleet):
        need = early[j] * u.v_min / d[i]
        if need > 1.0 + 1e-12:
            notes.append(
                f"fleet.uavs[{i}] ({u.name}): the arrival windows can only intersect if it flies at least "
                f"{need:.2f} x its straight distance {d[i]:.1f} km ({fleet[j].name} cannot arrive before "
                f"{early[j]:.3f} h, and {u.name} at v_min = {u.v_min} km/h covers {d[i]:.1f} km by "
                f"{d[i] / u.v_min:.3f} h); check its speed range or goal")
    return notes


def check_windows(fleet: Fleet, p: "OffshoreParams") -> None:
    """Raise :class:`ConfigError` when no decodable paths can make the arrival windows intersect."""
    d = [float(np.linalg.norm(u.goal - u.start)) for u in fleet]
    early = [di / u.v_max for di, u in zip(d, fleet)]
    j = int(np.argmax(early))
    for i, u in enumerate(fleet):
        need = early[j] * u.v_min
        bound = longest_path_bound(float(np.hypot(*(u.goal - u.start)[:2])), float(u.goal[2] - u.start[2]), p)
        if need > bound:
            raise ConfigError(
                f"fleet.uavs[{i}] ({u.name}): impossible time windows: to arrive no earlier than {fleet[j].name} "
                f"({early[j]:.3f} h) at v_min = {u.v_min} km/h it must fly {need:.1f} km, longer than any path the "
                f"encoding can decode ({bound:.1f} km); lower its v_min or raise {fleet[j].name}'s v_max")


def check_scenario(env: Environment, fleet: Fleet) -> None:
    """Raise :class:`ConfigError` if a start or goal is unusable (terrain, zone, spacing).

    Spacing: the starts of every pair, and their goals, must lie within the pair's
    distance range [safety, communication], since every path passes through them.
    """
    for i, u in enumerate(fleet):
        for what, p in (("start", u.start), ("goal", u.goal)):
            field = f"fleet.uavs[{i}].{what}"
            h = float(env.terrain.height(p[0], p[1]))
            if p[2] <= h:
                height = f"{h:.3f}" if abs(h) < 1e6 else f"{h:.6g}"  # never a 300-digit number
                raise ConfigError(
                    f"{field} = {p.tolist()} is at or below the terrain (height {height} km there); "
                    f"its z must exceed {height} km: raise z"
                    + (" or move the point or lower the terrain peak" if len(env.terrain.heights) else
                       " (with no terrain peak the surface is the sea at 0 km)"))
            for j, z in enumerate(env.zones):
                d = float(np.linalg.norm(p - z.centre))
                if d < z.radius:
                    raise ConfigError(
                        f"{field} = {p.tolist()} lies inside restricted zone environment.zones[{j}] "
                        f"(centre {z.centre.tolist()}, radius {z.radius}): its distance {d:.3f} km must be "
                        f">= {z.radius}; move the point or shrink the zone")
    for i in range(len(fleet)):
        for j in range(i + 1, len(fleet)):
            dmin, dmax = fleet.pair_limits(i, j)
            if dmin > dmax:
                raise ConfigError(
                    f"fleet.uavs[{i}] and fleet.uavs[{j}]: the pair's safety distance {dmin} km exceeds its "
                    f"communication distance {dmax} km (each pair uses the larger safety and the smaller "
                    "communication distance); make every safety distance <= every communication distance")
            # every path begins at its start and ends at its goal: a pair whose fixed points break
            # the distance limits violates them in every run, whatever the optimizer does
            for what in ("start", "goal"):
                d = float(np.linalg.norm(getattr(fleet[i], what) - getattr(fleet[j], what)))
                if d < dmin:
                    raise ConfigError(
                        f"fleet.uavs[{i}].{what} and fleet.uavs[{j}].{what} are {d:.3f} km apart, below the "
                        f"pair's safety distance {dmin} km; every {what} pair must be >= {dmin} km apart "
                        f"(else every run violates it): move a {what} or lower distance[0]")
                if d > dmax:
                    raise ConfigError(
                        f"fleet.uavs[{i}].{what} and fleet.uavs[{j}].{what} are {d:.3f} km apart, beyond the "
                        f"pair's communication distance {dmax} km; every {what} pair must be <= {dmax} km apart "
                        f"(else every run violates it): move a {what} or raise distance[1]")


_SIZES = ("key_points", "samples", "zone_samples")


def _sizes(raw: Mapping[str, Any], where: str) -> dict[str, int]:
    """The discretisation sizes in ``raw``, validated as the problem's own fields are
    (they reach the generator before the problem's parameters are validated); errors
    start with ``where`` unless it is empty (``format_validation_error``'s source)."""
    given = {k: raw[k] for k in _SIZES if k in raw}
    if not given:
        return {}
    model = create_model("Sizes", __base__=StrictModel,
                         **{k: (int, OffshoreParams.model_fields[k]) for k in given})
    try:
        sizes = model.model_validate(given).model_dump()
    except ValidationError as e:
        raise ConfigError(" ".join(format_validation_error(where, "", e, model).split("\n"))) from None
    fault = zone_tests_fault(sizes.get("samples", OffshoreParams.model_fields["samples"].default),
                             sizes.get("zone_samples", OffshoreParams.model_fields["zone_samples"].default))
    if fault:  # before the generator samples its certificate with them
        raise ConfigError(f"{where}: {fault}" if where else fault)
    return sizes


def _file_key(flag: str) -> str:
    """The key of an experiment file that the generator's command-line flag ``flag`` (without ``--``) is: the
    problem's own parameters (the sizes, lateral_bound) as they are, the generator's options as generate.*."""
    key = flag.replace("-", "_")
    return key if key in (*_SIZES, "lateral_bound") else f"generate.{key}"


def _generated(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Environment and fleet of ``raw["generate"]``; the options as resolved."""
    for key in ("environment", "fleet"):
        if key in raw:
            raise ConfigError(f"generate and {key} are both given: a generated instance brings its own "
                              f"environment and fleet; remove {key} or generate")
    opts = dict(raw["generate"]) if isinstance(raw["generate"], Mapping) else raw["generate"]
    if not isinstance(opts, dict):
        raise ConfigError(f"generate: give a table of generator options (uavs, seed, ...), got {opts!r}")
    sizes_given = [k for k in _SIZES if k in opts]
    if sizes_given:
        k = sizes_given[0]
        raise ConfigError(f"generate.{k}: {', '.join(_SIZES)} are the problem's own parameters, not the "
                          f"generator's (its certificate uses the problem's): set {k} = {opts[k]!r} beside generate, "
                          "not inside it")
    own = raw.get("lateral_bound", OffshoreParams.model_fields["lateral_bound"].default)
    if "lateral_bound" in opts and opts["lateral_bound"] != own:
        raise ConfigError(f"generate.lateral_bound = {opts['lateral_bound']!r} and lateral_bound = {own!r}"
                          f"{'' if 'lateral_bound' in raw else ' (its default)'} differ: the certificate would be built "
                          "in a box the search does not have; give lateral_bound once, beside generate (the generator "
                          "takes the problem's)")
    opts.setdefault("lateral_bound", raw.get("lateral_bound", 30.0))
    try:
        o = InstanceOptions.model_validate(opts)
    except ValidationError as e:
        raise ConfigError(format_validation_error("generator options", "generate", e, InstanceOptions)) from None
    try:  # the certificate is checked in this problem's own box: its altitude range too
        inst = generate_instance(o, altitude=raw.get("altitude"), **_sizes(raw, ""))  # the caller names the section
    except ConfigError as e:  # the generator speaks in command-line flags; in a file they are generate.* keys
        raise ConfigError(re.sub(r"--([a-z][a-z_-]*)", lambda m: _file_key(m.group(1)), str(e))) from None
    return {"environment": inst.environment, "fleet": inst.fleet, "generate": o.model_dump(mode="json")}


def _load_section(key: str, value: Any, base_dir: Any, spec: type[BaseModel]) -> dict[str, Any]:
    if isinstance(value, Mapping):
        return dict(value)
    if not isinstance(value, str):
        raise ConfigError(f"{key}: give a TOML file path (string) or an inline table, got {value!r}")
    path = data_file(key, value, base_dir)  # a path, else a built-in name such as "scenario1"
    try:
        data = read_toml(path)
    except ConfigError as e:
        raise ConfigError(f"{key} = {value!r}: {e}") from None
    kind = "experiment" if {"algorithms", "problem", "problems"} & data.keys() else data_kind(data)
    if kind not in (None, key):  # an experiment, or the other kind of section (a fleet given as the environment)
        why = (("it has [[algorithms]]" if "algorithms" in data else "it has problems") if kind == "experiment"
               else f"it has {', '.join(sorted(data))}")
        raise ConfigError(f"{key} = {value!r}: {path} is {article(kind)} {kind} file ({why}), not {article(key)} {key} "
                          f"file; give the path of {article(key)} {key} file or a built-in name "
                          f"(`mtjo-bench scenarios` lists them)")
    try:
        spec.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(str(path), key, e, spec)) from None
    return data


class OffshoreUAV(Problem):
    """Risk-aware cooperative path planning of a UAV fleet over an offshore scenario."""

    name: ClassVar[str] = "offshore_uav"
    references: ClassVar[tuple[str, ...]] = ("the MTJO paper, Sections 2 and 4 (the offshore model; the choices made here are in docs/offshore.md)",)
    Params: ClassVar[type[ProblemParams]] = OffshoreParams
    #: what `mtjo-bench check offshore_uav` builds when given no params (built-in names)
    example_params: ClassVar[dict[str, Any]] = {"environment": "scenario1", "fleet": "two_uav"}
    #: per-UAV checks of the final verdict (``describe``) that later builds added: a stored summary without
    #: one was made by an older build (the path table says so)
    final_checks: ClassVar[tuple[str, ...]] = ("terrain_between_samples",)

    def __init__(self, params: OffshoreParams) -> None:
        super().__init__(params)
        p = params
        self.environment = Environment.from_spec(p.environment)
        self.fleet = Fleet.from_spec(p.fleet)
        self.n_agents = len(self.fleet)
        self.encodings = [PathEncoding(u, p.key_points, p.samples, p.zone_samples) for u in self.fleet]
        w = p.weights
        self.settings = CostSettings((w.w1, w.w2, w.w3, w.w4, w.w5, w.w6), p.wind_a, p.wind_b, p.climb_cost)
        K = p.key_points
        self._bounds = []
        for u in self.fleet:
            zl, zh = p.altitude[0] - u.start[2], p.altitude[1] - u.start[2]
            lo = np.concatenate([np.full(K, -p.lateral_bound), np.full(K, zl)])
            hi = np.concatenate([np.full(K, p.lateral_bound), np.full(K, zh)])
            self._bounds.append((lo, hi))
        self._blocks = BlockInfo(tuple((k, K + k) for k in range(K)))
        # numba is imported here, when a problem is built, never at plugin discovery
        from .kernel import AgentKernel, pack_environment

        # rows run on numba's threads (NUMBA_NUM_THREADS) from PARALLEL_MIN_ROWS rows on;
        # any thread count gives the same numbers, each row being computed alone.  The
        # configured count, not numba.get_num_threads(): that call starts numba's thread
        # pool, and a pool worker forked from a process whose (GNU OpenMP) pool is running
        # is killed by OpenMP the first time it runs a parallel loop (the fork server
        # builds a problem to warm up; see framework/warm.py)
        import numba

        self._threads = int(numba.config.NUMBA_NUM_THREADS)
        arrays = pack_environment(self.environment)
        self.kernels = [AgentKernel(enc, arrays, self.settings, p.clearance_scale) for enc in self.encodings]
        M = p.samples
        self._alone = (np.zeros((0, 3, M)), np.zeros((0, 2)), np.array([-np.inf, np.inf]))
        self._partner_cache: dict[tuple[int, bytes], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._scales = [violation_scales(self, i) for i in range(self.n_agents)]

    @classmethod
    def resolve_params(cls, raw: Mapping[str, Any], base_dir: Any = None) -> dict[str, Any]:
        raw = dict(raw)
        if raw.get("generate") is not None:
            raw.update(_generated(raw))
        files = {}
        for key, spec in (("environment", EnvironmentSpec), ("fleet", FleetSpec)):
            if key in raw:
                if isinstance(raw[key], str):
                    files[key] = str(data_file(key, raw[key], base_dir))
                raw[key] = _load_section(key, raw[key], base_dir, spec)
        try:
            out = cls.Params.model_validate(raw).model_dump(mode="json")
        except ConfigError as e:  # a start in a zone, windows that cannot meet: name the files the values are in
            if not files:
                raise
            where = "; ".join(f"{k} = {v}" for k, v in files.items())
            raise ConfigError(f"{e} (from {where})") from None
        return {k: v for k, v in out.items() if not (k in _NEW_DEFAULTS and v == _NEW_DEFAULTS[k])}

    @classmethod
    def notes(cls, resolved: Mapping[str, Any]) -> list[str]:
        """Validation warnings: arrival windows that need detours to intersect, islands that
        path samples can step over, obstacles that cannot matter where they are, climbs that
        the starts, goals and key-point altitude range make hard to keep."""
        fleet = Fleet.from_spec(resolved["fleet"])
        env = EnvironmentSpec.model_validate(dict(resolved["environment"]))
        fields = cls.Params.model_fields
        samples = int(resolved.get("samples", fields["samples"].default))
        altitude = resolved.get("altitude", fields["altitude"].default)
        z_low = float(altitude[0])
        lateral = float(resolved.get("lateral_bound", fields["lateral_bound"].default))
        key_points = int(resolved.get("key_points", fields["key_points"].default))
        return (window_notes(fleet) + sampling_notes(env, fleet, samples, z_low) + placement_notes(env, fleet, lateral)
                + climb_notes(fleet, altitude, key_points))

    @classmethod
    def generate(cls, options: Mapping[str, Any]) -> dict[str, str]:
        """``mtjo-bench generate``: scenario, fleet and certificate files of one instance."""
        from .generator import write_instance

        opts = dict(options)
        sizes = _sizes(opts, "generate")
        for k in sizes:
            del opts[k]
        try:
            o = InstanceOptions.model_validate(opts)
        except ValidationError as e:  # with the model: unknown options get the list of the known ones
            # the sizes are options too (taken out above): an unknown option is offered them as well
            known = create_model("GenerateOptions", __base__=InstanceOptions,
                                 **{k: (int | None, None) for k in _SIZES})
            raise ConfigError("; ".join(format_validation_error("generate", "", e, known).split("\n"))) from None
        return write_instance(generate_instance(o, **sizes))

    def initial_population(self, n: int, agent: int, rng: np.random.Generator) -> np.ndarray | None:
        """``initialisation = "lines"``: around the straight start-goal line; else ``None`` (uniform)."""
        p = self.params
        if p.initialisation == "uniform":
            return None
        K = p.key_points
        lo, hi = self._bounds[agent]
        u = self.fleet[agent]
        z_line = (u.goal[2] - u.start[2]) * np.arange(1, K + 1) / (K + 1)
        centre = np.concatenate([np.zeros(K), z_line])
        sd = np.concatenate([np.full(K, p.init_noise * p.lateral_bound),
                             np.full(K, p.init_noise * (hi[K] - lo[K]))])
        return centre + rng.standard_normal((n, 2 * K)) * sd

    # -- geometry ----------------------------------------------------------
    def bounds(self, agent: int = 0) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self._bounds[agent]
        return lo.copy(), hi.copy()

    def agent_names(self) -> list[str]:
        return [u.name for u in self.fleet]

    def decode(self, X: np.ndarray, agent: int = 0) -> np.ndarray:
        """World path samples of UAV ``agent``'s decision vectors: (n, samples, 3)."""
        return self.encodings[agent].decode(np.asarray(X, dtype=float))

    def _partners(self, agent: int, team: Sequence[np.ndarray] | None):
        """Kernel inputs of the other UAVs: paths (Q, 3, M), limits (Q, 2), window (2,).

        Cached on the team's bytes: the team changes far less often than it is read.
        """
        if team is None or len(team) <= 1:
            return self._alone
        key = (agent, b"".join(np.asarray(x, dtype=float).tobytes() for x in team))
        hit = self._partner_cache.get(key)
        if hit is not None:
            return hit
        paths, limits = [], []
        window = np.array([-np.inf, np.inf])
        for j, xj in enumerate(team):
            if j == agent:
                continue
            kern, u = self.kernels[j], self.fleet[j]
            P = kern.decode(np.asarray(xj, dtype=float)[None, :])[0]
            length = kern.length(P)
            paths.append(P)
            limits.append(self.fleet.pair_limits(agent, j))
            window[0] = max(window[0], length / u.v_max)
            window[1] = min(window[1], length / u.v_min)
        hit = (np.ascontiguousarray(paths), np.asarray(limits, dtype=float), window)
        if len(self._partner_cache) >= 4 * self.n_agents:
            self._partner_cache.clear()
        self._partner_cache[key] = hit
        return hit

    def _check(self, X, agent: int) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        K = self.encodings[agent].n_key
        if X.ndim != 2 or X.shape[1] != 2 * K:
            raise ValueError(f"offshore_uav: expected X of shape (n, {2 * K}), got {X.shape}")
        return X

    # -- evaluation ----------------------------------------------------------
    def evaluate(self, X, agent=0, team=None) -> Evaluation:
        X = self._check(X, agent)
        out = self.kernels[agent].run(X, *self._partners(agent, team), threads=self._threads)
        return self._finish(out[:, 0], out[:, 1], dict(zip(COMPONENTS, out[:, 2:].T)), agent, team)

    def _finish(self, f, v, comps, agent, team) -> Evaluation:
        """The options on top of Eq. 37: normalized violation, time-gap cost term."""
        p = self.params
        if p.violation == "normalized":
            partners = max(self.n_agents - 1, 1) if team is not None else 1
            v = sum(scale * comps[name] / (partners if per_partner else 1)
                    for name, (scale, per_partner) in self._scales[agent].items() if name in comps)
        if p.time_weight > 0:
            f = f + p.time_weight * comps["time_gap"]
        return Evaluation(f, v, comps)

    def block_info(self, agent: int = 0) -> BlockInfo:
        return self._blocks

    def block_risks(self, X, agent=0, team=None) -> dict[str, np.ndarray]:
        X = self._check(np.atleast_2d(X), agent)
        enc = self.encodings[agent]
        paths, limits, _ = self._partners(agent, team)
        risks = self.kernels[agent].risks(X, paths, limits)
        knots = enc.key_points_local(X)[:, :, 1:]
        s = np.linalg.norm(knots[:, :-2] - 2 * knots[:, 1:-1] + knots[:, 2:], axis=-1)
        h = enc.length_xy / (enc.n_key + 1)
        return {"obstacle": risks[:, 0], "cooperation": risks[:, 1], "smoothness": s / (s + h)}

    # -- reporting ---------------------------------------------------------------
    def describe(self, team: Sequence[np.ndarray]) -> dict[str, Any]:
        from .report import describe_team

        out = describe_team(self, team)
        out["initialisation"] = self.params.initialisation
        return out



#: whether :func:`warm_kernel` ran in this process
_warmed = False


def warm_kernel() -> None:
    """Import numba and load every compiled kernel function a run uses (a compile on a
    machine whose cache is empty), by evaluating the built-in two-UAV case once.

    The plugins' warm-up hook: a worker forked after it evaluates at once, and the serial
    executor's first run does not pay the load in its wall time.  Runs the serial kernel
    only, so numba starts no thread here.  Once per process: a second call returns at once.
    """
    global _warmed
    if _warmed:
        return
    _warmed = True
    problem = OffshoreUAV.from_params(OffshoreUAV.resolve_params({"environment": "scenario1", "fleet": "two_uav"}))
    team = [(lo + hi) / 2 for lo, hi in (problem.bounds(j) for j in range(problem.n_agents))]
    problem.evaluate(team[0][None, :], 0, team)
    problem.block_risks(team[0][None, :], 0, team)
