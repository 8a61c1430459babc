"""Feasibility check and summary of a final path set (``OffshoreUAV.describe``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from .cost import segment_geometry

if TYPE_CHECKING:
    from .problem import OffshoreUAV

__all__ = ["describe_team"]


#: the horizontal spacing (km) at which the straight flight between two path samples is tested
#: against the terrain, and the most points tested per segment
BETWEEN_SPACING = 0.05
BETWEEN_MAX_POINTS = 4000


def _clearance_between_samples(env: Any, path: np.ndarray) -> float:
    """The least clearance (km) above the terrain of the straight flight between consecutive
    samples of ``path`` (M, 3), tested every ``BETWEEN_SPACING`` km horizontally: the path
    flown is the polyline through the samples (its length is what the cost counts), and an
    island narrower than a segment can stand between two samples that both clear it."""
    a, b = path[:-1], path[1:]
    horizontal = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    # per segment, its own number of steps: the points tested follow the path's length
    steps = np.clip(np.ceil(horizontal / BETWEEN_SPACING).astype(int), 1, BETWEEN_MAX_POINTS)
    seg = np.repeat(np.arange(len(a)), steps + 1)  # both ends included: the samples too
    first = np.repeat(np.cumsum(steps + 1) - (steps + 1), steps + 1)
    t = (np.arange(seg.size) - first) / steps[seg]
    pts = a[seg] + (b - a)[seg] * t[:, None]
    return float((pts[:, 2] - env.terrain.height(pts[:, 0], pts[:, 1])).min())


def describe_team(problem: "OffshoreUAV", team: Sequence[np.ndarray]) -> dict[str, Any]:
    """JSON-able report: lengths, time windows, pair distances, feasibility (the path samples
    themselves are not stored: they decode from the best decision vectors).

    Checks per UAV: ``terrain`` (every sample strictly above the terrain),
    ``terrain_between_samples`` (so is the straight flight between them, tested every
    ``BETWEEN_SPACING`` km: stricter than the cost, which tests the samples only), ``zones``
    (no inserted sample strictly inside a zone), ``turn`` and ``climb`` (limits).
    Per pair: ``distance_min`` and ``distance_max`` over all time indices.  Fleet:
    ``time_window`` (the arrival windows intersect).  ``failures`` lists every failed
    check in words; ``feasible`` is true when it is empty.
    """
    env, fleet = problem.environment, problem.fleet
    paths, lengths, windows, uavs, failures = [], [], [], [], []
    for i, (enc, u) in enumerate(zip(problem.encodings, fleet)):
        x = np.asarray(team[i], dtype=float)[None, :]
        P = enc.decode(x)
        _, seg_len, turn, climb = segment_geometry(enc.decode_coords(x))
        length = float(seg_len.sum())
        lo, hi = u.window(length)
        clear = P[0, :, 2] - env.terrain.height(P[0, :, 0], P[0, :, 1])
        between = _clearance_between_samples(env, P[0])
        entered: list[int] = []
        if len(env.zones):
            depth = env.zones.depth(enc.decode_zone_samples(x)[0])  # (S, J)
            entered = [int(j) for j in np.flatnonzero((depth > 0).any(0))]
        max_turn = float(turn.max()) if turn.size else 0.0
        max_climb = float(np.abs(climb).max())
        checks = {
            "terrain": bool(clear.min() > 0),
            "terrain_between_samples": bool(between > 0),
            "zones": bool(not entered),
            "turn": bool(max_turn <= u.max_turn + 1e-12),
            "climb": bool(max_climb <= u.max_climb + 1e-12),
        }
        reasons = {
            "terrain": f"{u.name}: path at or below the terrain (min clearance {clear.min():.3f} km)",
            "terrain_between_samples": (f"{u.name}: path at or below the terrain between two of its samples (min "
                                        f"clearance {between:.3f} km on the straight flight between them; the cost "
                                        "tests the samples only, as in the paper)"),
            "zones": f"{u.name}: path enters restricted zone(s) {entered}",
            "turn": f"{u.name}: heading change {np.rad2deg(max_turn):.1f} deg exceeds {np.rad2deg(u.max_turn):.1f} deg",
            "climb": f"{u.name}: climb angle {np.rad2deg(max_climb):.1f} deg exceeds {np.rad2deg(u.max_climb):.1f} deg",
        }
        failures += [reasons[k] for k, ok in checks.items() if not ok]
        paths.append(P[0])
        lengths.append(length)
        windows.append((float(lo), float(hi)))
        uavs.append({
            "name": u.name, "length": length, "time_window": [float(lo), float(hi)],
            "min_clearance": float(clear.min()), "min_clearance_between_samples": between,
            "zones_entered": entered,
            "max_turn_deg": float(np.rad2deg(max_turn)), "max_climb_deg": float(np.rad2deg(max_climb)),
            "checks": checks, "feasible": bool(all(checks.values())),
        })
    pairs = []
    for i in range(len(fleet)):
        for j in range(i + 1, len(fleet)):
            d = np.linalg.norm(paths[i] - paths[j], axis=-1)
            dmin, dmax = fleet.pair_limits(i, j)
            checks = {"distance_min": bool(d.min() >= dmin), "distance_max": bool(d.max() <= dmax)}
            if not checks["distance_min"]:
                failures.append(f"{fleet[i].name}-{fleet[j].name}: distance {d.min():.3f} km below safety {dmin} km")
            if not checks["distance_max"]:
                failures.append(f"{fleet[i].name}-{fleet[j].name}: distance {d.max():.3f} km above communication {dmax} km")
            pairs.append({
                "pair": [fleet[i].name, fleet[j].name], "min_distance": float(d.min()),
                "max_distance": float(d.max()), "limits": [float(dmin), float(dmax)], "checks": checks,
                "feasible": bool(all(checks.values())),
            })
    t_lo = max(w[0] for w in windows)
    t_hi = min(w[1] for w in windows)
    intersect = bool(t_lo <= t_hi)
    if not intersect:
        failures.append(f"time windows do not intersect (latest earliest arrival {t_lo:.4f} h > "
                        f"earliest latest arrival {t_hi:.4f} h)")
    return {
        "uavs": uavs,
        "pairs": pairs,
        "arrival_time": float(t_lo),
        "arrival_window": [float(t_lo), float(t_hi)],
        "windows_intersect": intersect,
        "checks": {"time_window": intersect},
        "failures": failures,
        "feasible": bool(not failures),
    }
