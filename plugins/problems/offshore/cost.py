"""The cost of Eq. 37 and the constraint-violation degree, vectorized over paths.

The functions take world paths coordinate-major, ``C`` of shape (n, 3, M) (``C[:, 0]``
the x of every sample of every candidate; see ``PathEncoding.decode_coords``), and
return per-candidate arrays.  There is no Python loop over candidates or points;
the only loops run over the other UAVs of the team, the zones and the vortices.

``C = w1 Cl + w2 Cl Cr + w3 Cs + w4 Cv + w5 Ct + w6 Cd``; ``Ct`` is 0 or ``+inf``,
so a path touching the terrain has fitness ``+inf`` whenever ``w5 > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.special import expit

from .environment import Environment
from .fleet import UAV

__all__ = ["CostSettings", "Partner", "path_cost", "segment_geometry", "TOUCH"]

#: violation added per path point that touches the terrain exactly (km), so that
#: ``z == Z(x, y)`` is infeasible (Eq. 46 says "at or below") with a positive degree
TOUCH = 1e-6


@dataclass(frozen=True)
class CostSettings:
    weights: tuple[float, float, float, float, float, float]
    wind_a: float
    wind_b: float
    climb_cost: str = "both"  # "change", "angle" or "both"


@dataclass(frozen=True)
class Partner:
    """Another UAV's current best path as seen by the UAV being scored."""

    coords: np.ndarray  # (3, M)
    length: float
    v_min: float
    v_max: float
    d_min: float  # pair limits (stricter of the two UAVs)
    d_max: float


def segment_geometry(C: np.ndarray):
    """Segments, lengths, horizontal turn and climb angles of paths ``C`` (n, 3, M).

    Returns ``(dx, dy, dz)`` each (n, M-1), ``seg_len`` (n, M-1), ``turn`` (n, M-2)
    in [0, pi] (Eq. 39, on the Oxy projection) and ``climb`` (n, M-1) in
    [-pi/2, pi/2] (Eq. 40).
    """
    d = np.diff(C, axis=2)
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    h2 = dx * dx + dy * dy
    seg_len = np.sqrt(h2 + dz * dz)
    cross = dx[:, :-1] * dy[:, 1:] - dy[:, :-1] * dx[:, 1:]
    dot = dx[:, :-1] * dx[:, 1:] + dy[:, :-1] * dy[:, 1:]
    turn = np.arctan2(np.abs(cross), dot)
    climb = np.arctan2(dz, np.sqrt(h2))
    return (dx, dy, dz), seg_len, turn, climb


def path_cost(
    C: np.ndarray, fractions: np.ndarray, uav: UAV, env: Environment, partners: Sequence[Partner],
    settings: CostSettings,
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Fitness (n,), violation (n,) and named components of the paths ``C``.

    Parameters
    ----------
    C : ndarray (n, 3, M)
        World path samples, coordinate-major.
    fractions : ndarray (s,)
        Fractions ``0, 1/s, ...`` of the samples inserted along every segment (Eq. 45).
    """
    w1, w2, w3, w4, w5, w6 = settings.weights
    n = C.shape[0]
    x, y, z = C[:, 0], C[:, 1], C[:, 2]
    (dx, dy, dz), seg_len, turn, climb = segment_geometry(C)
    Cl = seg_len.sum(1)

    # Eqs. 39-41: turns beyond the limit; climb-angle changes and/or climb angles beyond it
    Cs = np.where(turn > uav.max_turn, turn, 0.0).sum(1)
    if settings.climb_cost in ("change", "both"):
        dphi = np.abs(np.diff(climb, axis=1))
        Cs = Cs + np.where(dphi > uav.max_climb, dphi, 0.0).sum(1)
    if settings.climb_cost in ("angle", "both"):
        aphi = np.abs(climb)
        Cs = Cs + np.where(aphi > uav.max_climb, aphi, 0.0).sum(1)
    v_limits = (np.maximum(turn - uav.max_turn, 0.0).sum(1)
                + np.maximum(np.abs(climb) - uav.max_climb, 0.0).sum(1))

    # Eqs. 42-44: wind along (tail wind > 0) and across the flight direction; the
    # direction at point k is segment k (the last point reuses the last segment)
    vx, vy, vz = env.wind.velocity_xyz(x, y)
    inv = 1.0 / np.maximum(seg_len, 1e-12)
    tang = np.empty_like(x)
    tang[:, :-1] = (vx[:, :-1] * dx + vy[:, :-1] * dy + vz[:, :-1] * dz) * inv
    tang[:, -1] = (vx[:, -1] * dx[:, -1] + vy[:, -1] * dy[:, -1] + vz[:, -1] * dz[:, -1]) * inv[:, -1]
    normal = np.sqrt(np.maximum(vx * vx + vy * vy + vz * vz - tang * tang, 0.0))
    Cv = settings.wind_a * expit((normal - tang).mean(1) / uav.v_max) - settings.wind_b

    # Eq. 45: per zone, risk times the fraction of inserted samples strictly inside.
    # Sample j of segment i is P_i + f_j d_i; with a = P_i - c its squared distance is
    # |a|^2 + 2 f_j a.d_i + f_j^2 |d_i|^2, so the samples are never materialised.
    Cr = np.zeros(n)
    v_zone = np.zeros(n)
    if len(env.zones):
        _zone_terms(x, y, z, (dx, dy, dz), seg_len, fractions, env, Cr, v_zone)

    # Eq. 46: infinite at or below the terrain
    gap = env.terrain.height(x, y) - z
    hit = gap >= 0.0
    collide = hit.any(1)
    Ct = np.where(collide, np.inf, 0.0)
    v_terrain = np.where(hit, gap + TOUCH, 0.0).sum(1)

    # Eq. 47 and the time windows, against the partners' current best paths
    Cd = np.zeros(n)
    v_dist = np.zeros(n)
    t_lo = Cl / uav.v_max
    t_hi = Cl / uav.v_min
    for q in partners:
        ex, ey, ez = x - q.coords[0], y - q.coords[1], z - q.coords[2]
        d = np.sqrt(ex * ex + ey * ey + ez * ez)
        far, near = d > q.d_max, d < q.d_min
        if far.any():
            Cd += np.where(far, d, 0.0).sum(1)
            v_dist += np.where(far, d - q.d_max, 0.0).sum(1)
        if near.any():
            Cd += np.where(near, 1e4 / np.maximum(d, 1e-12), 0.0).sum(1)
            v_dist += np.where(near, q.d_min - d, 0.0).sum(1)
        t_lo = np.maximum(t_lo, q.length / q.v_max)
        t_hi = np.minimum(t_hi, q.length / q.v_min)
    v_time = np.maximum(t_lo - t_hi, 0.0)

    finite = w1 * Cl + w2 * Cl * Cr + w3 * Cs + w4 * Cv + w6 * Cd
    # w5 * Ct with Ct in {0, inf}: w5 > 0 makes a collision infinite, w5 = 0 ignores it
    fitness = np.where(collide, np.inf, finite) if w5 > 0 else finite
    violation = v_terrain + v_zone + v_dist + v_time + v_limits
    comps = {
        "length": Cl, "smoothness": Cs, "wind": Cv, "zone": Cr, "terrain": Ct, "distance": Cd,
        "time_gap": v_time, "violation_terrain": v_terrain, "violation_zone": v_zone,
        "violation_distance": v_dist, "violation_limits": v_limits,
    }
    return fitness, violation, comps


def _zone_terms(x, y, z, d, seg_len, fractions, env, Cr, v_zone) -> None:
    """Add every zone's Cr and violation share to ``Cr`` and ``v_zone`` (n,) in place.

    Only segments that can reach a zone are expanded into their samples: every sample
    of segment ``i`` lies within ``|d_i|`` of ``P_i``, so ``|a| - |d_i| >= R`` (with a
    relative safety margin far above rounding) proves that none is inside.  All zones
    are screened at once on (J, n, M - 1) arrays; the kept segments' samples are laid
    out sample-major, (s, kept), so every array operation runs along a long axis.  The
    squared distances use the same expression, element for element, as a full
    (n, M - 1, s) evaluation, the per-candidate distance sums run over blocks of the
    full per-candidate shape, and the zones are added in order, so the result is
    bit-identical to the plain evaluation.
    """
    dx, dy, dz = d
    zones = env.zones
    n, s = x.shape[0], fractions.shape[0]
    J, nseg = len(zones), seg_len.shape[1]
    f = fractions[:, None]
    ff = f * f
    seg2 = dx * dx + dy * dy + dz * dz
    cen = zones.centres[:, :, None, None]  # (J, 3, 1, 1)
    R = zones.radii[:, None, None]
    ax, ay, az = x[None, :, :-1] - cen[:, 0], y[None, :, :-1] - cen[:, 1], z[None, :, :-1] - cen[:, 2]
    a2 = ax * ax + ay * ay + az * az
    a = np.sqrt(a2)
    near = (a - seg_len < R + 1e-7 * (R + a + seg_len)).ravel()
    idx = np.flatnonzero(near)
    if idx.size == 0:
        return
    adot = ax * dx + ay * dy + az * dz
    seg_idx = idx % (n * nseg)  # (candidate, segment) of every kept (zone, candidate, segment)
    b = 2.0 * adot.ravel()[idx]
    d2 = a2.ravel()[idx] + b * f + seg2.ravel()[seg_idx] * ff  # (s, kept)
    r2 = np.array([zone.radius**2 for zone in zones])
    pair = idx // nseg  # zone * n + candidate
    inside = d2 < r2[pair // n]
    seg_in = inside.any(0)
    if not seg_in.any():
        return
    count = np.bincount(pair, weights=inside.sum(0), minlength=J * n).reshape(J, n)
    # distance sums over (M - 1, s) blocks shaped as in the plain evaluation; the
    # square root is taken only where a sample is inside
    hit = np.zeros(J * n, dtype=bool)
    hit[pair[seg_in]] = True
    slot = np.cumsum(hit) - 1
    keep = hit[pair]
    dk = d2[:, keep]
    block = np.zeros((int(hit.sum()), nseg, s))
    block[slot[pair[keep]], idx[keep] % nseg] = np.sqrt(dk, out=np.zeros_like(dk), where=inside[:, keep]).T
    dist = np.zeros(J * n)
    dist[hit] = block.sum((1, 2))
    dist = dist.reshape(J, n)
    S = nseg * s
    for j, zone in enumerate(zones):
        if count[j].any():
            Cr += zone.risk * count[j] / S
            v_zone += zone.risk * (count[j] - dist[j] / zone.radius) / S
