"""The fused, compiled cost kernel of the offshore problem (numba).

One pass per path does everything ``evaluate`` needs: decoding the decision vector
into world samples, the six terms of Eq. 37, the constraint violation per constraint
family and, on request, the per-block risks of the geometric mutation.  Nothing is
materialised for the population but the outputs; every row is independent of every
other, so the result of a row does not depend on the population it is evaluated in,
on the row order or on the number of threads.

The equations are those of ``docs/offshore.md`` (the reference restated in
``tests/offshore_reference.py`` one point at a time, against which the kernel is
tested).  Compilation is lazy (first call) and cached on disk (``cache=True``), so it
is paid once per machine; importing this module imports numba, so the problem plugin
imports it only when a problem is built, never at plugin discovery.

Layout of the packed inputs (built by :func:`pack_environment` and
:class:`AgentKernel`):

``vortices`` (V, 5)
    ``x0, y0, -1 / rc^2, lambda / (2 pi), lambda / (pi zeta^2)``
``peaks`` (P, 5)
    ``x0, y0, x_s, y_s, h``
``zones`` (J, 5)
    ``x, y, z, R, risk``
``partners`` (Q, 3, M) and ``limits`` (Q, 2)
    the other UAVs' current best paths and the pair distance range ``d_min, d_max``
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .cost import COMPONENTS, TOUCH, VIOLATIONS

__all__ = [
    "COMPONENTS", "VIOLATIONS", "TOUCH", "AgentKernel", "pack_environment", "decode_path",
    "PARALLEL_MIN_ROWS",
]

#: rows from which the parallel variant is used when more than one numba thread is set
PARALLEL_MIN_ROWS = 256

_LEN, _SMOOTH, _WIND, _ZONE, _TERR, _DIST = range(6)
_V_TERR, _V_ZONE, _V_LIM, _V_SAFE, _V_COMM, _V_TIME = range(6, 12)
_NC = len(COMPONENTS)
# slots of the constant parameter vector of one UAV
_SIN, _COS, _TURN, _CLIMB, _VMIN, _VMAX, _WA, _WB, _CHANGE, _ANGLE, _SCALE, _W = range(12)


@njit(cache=True, fastmath=False, nogil=True)
def decode_path(x, Bk, base, sin_t, cos_t, out):
    """World samples ``out`` (3, M) of one decision vector ``x`` (2K,).

    ``Bk`` (M, K) are the spline weights of the key points, ``base`` (3, M) the
    samples of the path with every key point at 0 (start, goal and the frame).
    """
    M, K = Bk.shape
    for m in range(M):
        yl = 0.0
        zl = 0.0
        for k in range(K):
            w = Bk[m, k]
            yl += w * x[k]
            zl += w * x[K + k]
        out[0, m] = base[0, m] - sin_t * yl
        out[1, m] = base[1, m] + cos_t * yl
        out[2, m] = base[2, m] + zl


@njit(cache=True, nogil=True)
def _path_length(P):
    M = P.shape[1]
    total = 0.0
    for m in range(M - 1):
        dx = P[0, m + 1] - P[0, m]
        dy = P[1, m + 1] - P[1, m]
        dz = P[2, m + 1] - P[2, m]
        total += math.sqrt(dx * dx + dy * dy + dz * dz)
    return total


@njit(cache=True, nogil=True)
def _terrain(peaks, px, py):
    h = 0.0
    for p in range(peaks.shape[0]):
        u = (px - peaks[p, 0]) / peaks[p, 2]
        v = (py - peaks[p, 1]) / peaks[p, 3]
        h += peaks[p, 4] * math.exp(-(u * u) - v * v)
    return h


@njit(cache=True, nogil=True)
def _max_depth(zones, px, py, pz):
    """``max_j 1 - |p - c_j| / R_j`` (``-inf`` without zones), as the cost pass computes it."""
    best = -math.inf
    for j in range(zones.shape[0]):
        ax = px - zones[j, 0]
        ay = py - zones[j, 1]
        az = pz - zones[j, 2]
        dep = 1.0 - math.sqrt(ax * ax + ay * ay + az * az) / zones[j, 3]
        if dep > best:
            best = dep
    return best


@njit(cache=True, nogil=True)
def _one(x, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par,
         block_of, P, comp, obstacle, coop):
    """Score one path: fill ``comp`` (12,) and, if ``obstacle`` is not empty, the block risks.

    ``par`` holds the constants of :data:`_PARAMS`; ``window`` the partners' combined
    arrival window ``(max len / v_max, min len / v_min)``.  Returns the fitness.
    """
    decode_path(x, Bk, base, par[_SIN], par[_COS], P)
    M = P.shape[1]
    max_turn, max_climb, v_min, v_max = par[_TURN], par[_CLIMB], par[_VMIN], par[_VMAX]
    climb_change = par[_CHANGE] != 0.0
    climb_angle = par[_ANGLE] != 0.0
    n_blocks = obstacle.shape[0]
    want_risks = n_blocks > 0
    for c in range(comp.shape[0]):
        comp[c] = 0.0

    # length (Eq. 38), turn and climb angles (Eqs. 39-41)
    Cl = 0.0
    Cs = 0.0
    v_lim = 0.0
    prev_hx = 0.0
    prev_hy = 0.0
    prev_phi = 0.0
    for m in range(M - 1):
        dx = P[0, m + 1] - P[0, m]
        dy = P[1, m + 1] - P[1, m]
        dz = P[2, m + 1] - P[2, m]
        h2 = dx * dx + dy * dy
        Cl += math.sqrt(h2 + dz * dz)
        phi = math.atan2(dz, math.sqrt(h2))
        aphi = abs(phi)
        if climb_angle and aphi > max_climb:
            Cs += aphi
        if aphi > max_climb:
            v_lim += aphi - max_climb
        if m > 0:
            turn = math.atan2(abs(prev_hx * dy - prev_hy * dx), prev_hx * dx + prev_hy * dy)
            if turn > max_turn:
                Cs += turn
                v_lim += turn - max_turn
            dphi = abs(phi - prev_phi)
            if climb_change and dphi > max_climb:
                Cs += dphi
        prev_hx = dx
        prev_hy = dy
        prev_phi = phi

    # wind (Eqs. 42-44): along and across the flight direction; the direction at point
    # k is segment k, the last point reuses the last segment
    acc = 0.0
    for m in range(M):
        s = m if m < M - 1 else M - 2
        dx = P[0, s + 1] - P[0, s]
        dy = P[1, s + 1] - P[1, s]
        dz = P[2, s + 1] - P[2, s]
        seg = math.sqrt(dx * dx + dy * dy + dz * dz)
        vx = 0.0
        vy = 0.0
        vz = 0.0
        for v in range(vortices.shape[0]):
            ex = P[0, m] - vortices[v, 0]
            ey = P[1, m] - vortices[v, 1]
            r2 = ex * ex + ey * ey
            g = math.exp(r2 * vortices[v, 2])
            if r2 > 0.0:
                k = vortices[v, 3] * (1.0 - g) / r2
                vx -= k * ey
                vy += k * ex
            vz += vortices[v, 4] * g
        tang = (vx * dx + vy * dy + vz * dz) / max(seg, 1e-12)
        normal = math.sqrt(max(vx * vx + vy * vy + vz * vz - tang * tang, 0.0))
        acc += normal - tang
    Cv = par[_WA] / (1.0 + math.exp(-(acc / M) / v_max)) - par[_WB]

    # restricted zones (Eq. 45): per zone, risk times the fraction of the samples
    # inserted along the segments that lie strictly inside; a segment whose every
    # sample is provably outside (|a| - |d| >= R, with a margin far above rounding)
    # is skipped
    S = fractions.shape[0]
    total = (M - 1) * S
    Cr = 0.0
    v_zone = 0.0
    depth = P[3]  # deepest zone penetration 1 - |P_m - c| / R of every sample (block risk)
    if want_risks:
        for m in range(M):
            depth[m] = -math.inf
    for j in range(zones.shape[0]):
        R = zones[j, 3]
        r2 = R * R
        count = 0
        dist = 0.0
        for m in range(M - 1):
            ax = P[0, m] - zones[j, 0]
            ay = P[1, m] - zones[j, 1]
            az = P[2, m] - zones[j, 2]
            dx = P[0, m + 1] - P[0, m]
            dy = P[1, m + 1] - P[1, m]
            dz = P[2, m + 1] - P[2, m]
            a2 = ax * ax + ay * ay + az * az
            seg2 = dx * dx + dy * dy + dz * dz
            a = math.sqrt(a2)
            if want_risks:
                dep = 1.0 - a / R
                if dep > depth[m]:
                    depth[m] = dep
            seg = math.sqrt(seg2)
            if a - seg >= R + 1e-7 * (R + a + seg):
                continue
            b = 2.0 * (ax * dx + ay * dy + az * dz)
            for i in range(S):
                f = fractions[i]
                d2 = a2 + b * f + seg2 * (f * f)
                if d2 < r2:
                    count += 1
                    dist += math.sqrt(d2)
        if count > 0:
            Cr += zones[j, 4] * count / total
            v_zone += zones[j, 4] * (count - dist / R) / total

    # terrain (Eq. 46): infinite at or below the surface; the obstacle block risk
    # (terrain clearance, zone depth) is taken at the same samples
    collide = False
    v_terr = 0.0
    scale = par[_SCALE]
    if want_risks:
        for k in range(n_blocks):
            obstacle[k] = 0.0
            coop[k] = 0.0
    for m in range(M):
        gap = _terrain(peaks, P[0, m], P[1, m]) - P[2, m]
        if gap >= 0.0:
            collide = True
            v_terr += gap + TOUCH
        if want_risks:
            blk = block_of[m]
            if blk >= 0:
                r = 1.0 if gap >= 0.0 else math.exp(gap / scale)
                dep = depth[m] if m < M - 1 else _max_depth(zones, P[0, m], P[1, m], P[2, m])
                if dep > r:
                    r = min(dep, 1.0)
                if r > obstacle[blk]:
                    obstacle[blk] = r

    # inter-UAV distances (Eq. 47), point k against point k, and the arrival window
    Cd = 0.0
    v_safe = 0.0
    v_comm = 0.0
    for q in range(partners.shape[0]):
        d_min = limits[q, 0]
        d_max = limits[q, 1]
        for m in range(M):
            ex = P[0, m] - partners[q, 0, m]
            ey = P[1, m] - partners[q, 1, m]
            ez = P[2, m] - partners[q, 2, m]
            d = math.sqrt(ex * ex + ey * ey + ez * ez)
            if d > d_max:
                Cd += d
                v_comm += d - d_max
            if d < d_min:
                Cd += 1e4 / max(d, 1e-12)
                v_safe += d_min - d
            if want_risks:
                blk = block_of[m]
                if blk >= 0:
                    low = (max(d_min - d, 0.0) / d_min) if d_min > 0.0 else 0.0
                    c = min(max(low + max(d - d_max, 0.0) / d_max, 0.0), 1.0)
                    if c > coop[blk]:
                        coop[blk] = c
    t_lo = max(Cl / v_max, window[0])
    t_hi = min(Cl / v_min, window[1])

    comp[_LEN] = Cl
    comp[_SMOOTH] = Cs
    comp[_WIND] = Cv
    comp[_ZONE] = Cr
    comp[_TERR] = math.inf if collide else 0.0
    comp[_DIST] = Cd
    comp[_V_TERR] = v_terr
    comp[_V_ZONE] = v_zone
    comp[_V_LIM] = v_lim
    comp[_V_SAFE] = v_safe
    comp[_V_COMM] = v_comm
    comp[_V_TIME] = max(t_lo - t_hi, 0.0)
    finite = par[_W] * Cl + par[_W + 1] * Cl * Cr + par[_W + 2] * Cs + par[_W + 3] * Cv + par[_W + 5] * Cd
    # w5 * Ct with Ct in {0, inf}: w5 > 0 makes a collision infinite, w5 = 0 ignores it
    if collide and par[_W + 4] > 0.0:
        return math.inf
    return finite


@njit(cache=True, nogil=True)
def _score_row(i, X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par,
               block_of, out, risks, P):
    comp = out[i, 2:]
    out[i, 0] = _one(X[i], Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par,
                     block_of, P, comp, risks[i, 0], risks[i, 1])
    v = 0.0
    for c in range(6, comp.shape[0]):
        v += comp[c]
    out[i, 1] = v


@njit(cache=True, nogil=True)
def _rows_serial(X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par,
                 block_of, out, risks):
    P = np.empty((4, Bk.shape[0]))
    for i in range(X.shape[0]):
        _score_row(i, X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par,
                   block_of, out, risks, P)


@njit(cache=True, nogil=True, parallel=True)
def _rows_parallel(X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par,
                   block_of, out, risks):
    for i in prange(X.shape[0]):
        P = np.empty((4, Bk.shape[0]))
        _score_row(i, X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par,
                   block_of, out, risks, P)


@njit(cache=True, nogil=True)
def _risk_rows(X, Bk, base, peaks, zones, partners, limits, par, block_of, obstacle_too, risks):
    """Block risks (n, 2, K) as in :func:`_one`: cooperation for every row, obstacle
    only for the rows flagged in ``obstacle_too`` (the others are left as they are)."""
    M = Bk.shape[0]
    P = np.empty((3, M))
    scale = par[_SCALE]
    for i in range(X.shape[0]):
        decode_path(X[i], Bk, base, par[_SIN], par[_COS], P)
        obstacle = risks[i, 0]
        coop = risks[i, 1]
        for m in range(M):
            blk = block_of[m]
            if blk < 0:
                continue
            if obstacle_too[i]:
                gap = _terrain(peaks, P[0, m], P[1, m]) - P[2, m]
                r = 1.0 if gap >= 0.0 else math.exp(gap / scale)
                dep = _max_depth(zones, P[0, m], P[1, m], P[2, m])
                if dep > r:
                    r = min(dep, 1.0)
                if r > obstacle[blk]:
                    obstacle[blk] = r
            for q in range(partners.shape[0]):
                d_min = limits[q, 0]
                d_max = limits[q, 1]
                ex = P[0, m] - partners[q, 0, m]
                ey = P[1, m] - partners[q, 1, m]
                ez = P[2, m] - partners[q, 2, m]
                d = math.sqrt(ex * ex + ey * ey + ez * ez)
                low = (max(d_min - d, 0.0) / d_min) if d_min > 0.0 else 0.0
                c = min(max(low + max(d - d_max, 0.0) / d_max, 0.0), 1.0)
                if c > coop[blk]:
                    coop[blk] = c


def pack_environment(env) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(vortices, peaks, zones)`` arrays of an :class:`Environment` (layout above)."""
    vort = np.array([[v.x0, v.y0, -1.0 / v.core_radius**2, v.intensity / (2.0 * np.pi),
                      v.intensity / (np.pi * v.core**2)] for v in env.wind.vortices], dtype=float).reshape(-1, 5)
    t = env.terrain
    peaks = np.column_stack([t.centres, t.spreads, t.heights]).reshape(-1, 5) if len(t.heights) else np.zeros((0, 5))
    z = env.zones
    zones = np.column_stack([z.centres, z.radii, z.risks]).reshape(-1, 5) if len(z) else np.zeros((0, 5))
    return (np.ascontiguousarray(vort), np.ascontiguousarray(peaks, dtype=float),
            np.ascontiguousarray(zones, dtype=float))


class AgentKernel:
    """The kernel's constant inputs for one UAV: decoding, limits, weights, blocks.

    Parameters
    ----------
    encoding : PathEncoding
        The UAV's encoding (spline weights, frame, zone fractions, blocks).
    env_arrays : tuple
        :func:`pack_environment` of the scenario.
    settings : CostSettings
        Weights and wind constants.
    clearance_scale : float
        Terrain clearance (km) at which the obstacle block risk is ``1/e``.
    """

    def __init__(self, encoding, env_arrays, settings, clearance_scale: float) -> None:
        enc = encoding
        K = enc.n_key
        self.n_key = K
        self.Bk = np.ascontiguousarray(enc.B[:, 1:K + 1])
        self.base = np.ascontiguousarray(enc.c.reshape(3, -1))
        self.vortices, self.peaks, self.zones = env_arrays
        self.fractions = np.ascontiguousarray(enc.zone_fractions, dtype=float)
        u = enc.uav
        self.par = np.array([
            np.sin(enc.frame.theta), np.cos(enc.frame.theta), u.max_turn, u.max_climb, u.v_min, u.v_max,
            settings.wind_a, settings.wind_b, float(settings.climb_cost in ("change", "both")),
            float(settings.climb_cost in ("angle", "both")), float(clearance_scale), *settings.weights,
        ], dtype=float)
        self.sin_t, self.cos_t = float(self.par[_SIN]), float(self.par[_COS])
        self.block_of = np.ascontiguousarray(enc.block_of, dtype=np.int64)

    def decode(self, X: np.ndarray) -> np.ndarray:
        """World samples, coordinate-major (n, 3, M), as the kernel sees them."""
        X = np.ascontiguousarray(np.atleast_2d(X), dtype=float)
        out = np.empty((X.shape[0], 3, self.Bk.shape[0]))
        for i in range(X.shape[0]):
            decode_path(X[i], self.Bk, self.base, self.sin_t, self.cos_t, out[i])
        return out

    def length(self, P: np.ndarray) -> float:
        """Length of one decoded path ``P`` (3, M), summed as the kernel does."""
        return float(_path_length(P))

    def run(self, X: np.ndarray, partners: np.ndarray, limits: np.ndarray, window: np.ndarray,
            want_risks: bool, threads: int = 1):
        """``out`` (n, 14) and the block risks of ``X`` (n, 2K).

        ``out[:, 0]`` is the fitness, ``out[:, 1]`` the violation degree, ``out[:, 2:]``
        the :data:`COMPONENTS`.  The block risks are ``(n, 2, K)`` (obstacle,
        cooperation) when ``want_risks``, otherwise ``None``.  ``threads > 1`` with at
        least :data:`PARALLEL_MIN_ROWS` rows runs the rows in parallel (same numbers).
        """
        X = np.ascontiguousarray(X, dtype=float)
        n = X.shape[0]
        out = np.empty((n, 2 + _NC))
        risks = np.zeros((n, 2, self.n_key)) if want_risks else np.zeros((n, 2, 0))
        rows = _rows_parallel if threads > 1 and n >= PARALLEL_MIN_ROWS else _rows_serial
        rows(X, self.Bk, self.base, self.vortices, self.peaks, self.zones, self.fractions,
             partners, limits, window, self.par, self.block_of, out, risks)
        return out, risks if want_risks else None

    def risks(self, X: np.ndarray, partners: np.ndarray, limits: np.ndarray,
              obstacle: np.ndarray | None = None) -> np.ndarray:
        """Block risks (n, 2, K) of ``X`` (obstacle, cooperation) without the cost.

        ``obstacle`` (n, K) with NaN rows: the obstacle risks already known (rows
        without NaN are kept, the others computed); ``None`` computes all.
        """
        X = np.ascontiguousarray(X, dtype=float)
        n = X.shape[0]
        risks = np.zeros((n, 2, self.n_key))
        if obstacle is None:
            todo = np.ones(n, dtype=np.bool_)
        else:
            todo = np.isnan(obstacle[:, 0])
            risks[~todo, 0] = obstacle[~todo]
        _risk_rows(X, self.Bk, self.base, self.peaks, self.zones, partners, limits, self.par,
                   self.block_of, todo, risks)
        return risks
