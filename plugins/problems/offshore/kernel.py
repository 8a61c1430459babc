"""The fused, compiled cost kernel of the offshore problem (numba).

One pass per path does everything ``evaluate`` needs: decoding the decision vector
into world samples, the six terms of Eq. 37 and the constraint violation per
constraint family.  A second, lighter pass gives the per-block risks of the geometric
mutation (decoding, terrain clearance, zone depth, partner distances).  Nothing is
materialised for the population but the outputs; every row is independent of every
other, so the result of a row does not depend on the population it is evaluated in,
on the row order or on the number of threads.

The cost pass skips the ``atan2`` of angles that are certainly inside their limits
and the terrain height of samples certainly above the terrain's bound.  Those are
calls whose result could add nothing, so every number is bit for bit what computing
everything gives, given a faithfully rounded ``atan2`` (see ``_INSIDE``).  This is
tested on polylines just inside and outside each threshold.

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
import os

import numba
import numpy as np
from numba import njit, prange

from .cost import COMPONENTS, TOUCH, VIOLATIONS


def _user_cache_dir() -> str | None:
    """Where the compiled kernel is cached unless ``NUMBA_CACHE_DIR`` says otherwise.

    numba's default is a ``__pycache__`` beside this file.  In an installed (non-editable)
    package that is site-packages: ``pip uninstall`` leaves those files behind, and the
    leftover ``mtjo_bench/`` folder then shadows a later editable install as an empty
    namespace package.  A per-user folder avoids that; numba keys its files by the source
    path, so several checkouts share it safely.  ``None`` (numba's own choice) when the
    folder cannot be created.
    """
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = os.path.join(base, "mtjo-bench", "numba")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return None
    return folder


if not numba.config.CACHE_DIR:  # must be set before the @njit(cache=True) functions below are made
    numba.config.CACHE_DIR = _user_cache_dir() or ""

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
_SIN, _COS, _TURN, _CLIMB, _VMIN, _VMAX, _WA, _WB, _CHANGE, _ANGLE, _SCALE, _TAN_TURN, _TAN_CLIMB, _W = range(14)
#: the angle prefilters of :func:`_one` skip an ``atan2`` only when the tangent is this
#: factor inside the limit's (far more than the one-ulp error of ``np.tan``), and only
#: when the product compared against is a normal number (``_NORMAL`` and up: its
#: rounding is then relative, at most half an ulp).  The exact angle of a skipped call
#: is then below the limit, and a faithfully rounded ``atan2`` (within one ulp, as
#: common libms are) cannot return more than the limit for it
_INSIDE = 1.0 - 1e-12
_NORMAL = 2.2250738585072014e-308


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
def _terrain_gap(peaks, px, py, pz):
    """``terrain(px, py) - pz`` where it may be >= 0; ``-inf`` where it is certainly < 0.

    Only for a caller that tests ``gap >= 0`` (the cost pass): ``-inf`` is no clearance.
    Where the clearance itself is needed (the block risks), use :func:`_terrain`.

    Each peak contributes ``h exp(-t)`` with ``t = u^2 + v^2``, and ``exp(-t) <= 1 / (1 +
    t + t^2 / 2)``: when the sum of those bounds lies below ``pz`` (with a margin), the
    exponentials are not needed.  Otherwise the result is :func:`_terrain`'s, bit for bit.
    """
    bound = 0.0
    for p in range(peaks.shape[0]):
        u = (px - peaks[p, 0]) / peaks[p, 2]
        v = (py - peaks[p, 1]) / peaks[p, 3]
        t = u * u + v * v
        bound += max(peaks[p, 4], 0.0) / (1.0 + t * (1.0 + 0.5 * t))
    if bound * (1.0 + 1e-9) < pz:
        return -math.inf
    return _terrain(peaks, px, py) - pz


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
def _one(x, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par, P, comp):
    """Score one path: fill ``comp`` (12,) and return the fitness.

    ``par`` holds the UAV's constants (slots ``_SIN`` ...); ``window`` the partners'
    combined arrival window ``(max len / v_max, min len / v_min)``.  ``P`` (8, M) is
    scratch: rows 0-2 the decoded samples, 3-7 per segment dx, dy, dz, |d|^2, |d|.
    """
    decode_path(x, Bk, base, par[_SIN], par[_COS], P)
    M = P.shape[1]
    max_turn, max_climb, v_min, v_max = par[_TURN], par[_CLIMB], par[_VMIN], par[_VMAX]
    climb_change = par[_CHANGE] != 0.0
    climb_angle = par[_ANGLE] != 0.0

    # length (Eq. 38), turn and climb angles (Eqs. 39-41); the segments are kept.  An
    # angle is computed only where it can count: a climb angle below half the limit
    # (|dz| <= tan(limit / 2) |d_xy|) adds nothing, nor does its change against a
    # neighbour also below half the limit; a turn whose tangent is inside the limit's
    # adds nothing.  Every term that is added is the same atan2 as without the skips
    tan_turn = par[_TAN_TURN]
    tan_climb = par[_TAN_CLIMB]
    Cl = 0.0
    Cs = 0.0
    v_lim = 0.0
    prev_phi = 0.0
    prev_hs = 0.0
    prev_known = False
    prev_small = False
    for m in range(M - 1):
        dx = P[0, m + 1] - P[0, m]
        dy = P[1, m + 1] - P[1, m]
        dz = P[2, m + 1] - P[2, m]
        h2 = dx * dx + dy * dy
        seg2 = h2 + dz * dz
        seg = math.sqrt(seg2)
        P[3, m] = dx
        P[4, m] = dy
        P[5, m] = dz
        P[6, m] = seg2
        P[7, m] = seg
        Cl += seg
        hs = math.sqrt(h2)
        bound = tan_climb * hs
        small = _NORMAL <= bound < math.inf and abs(dz) <= bound
        phi = 0.0  # not read while ``known`` is False
        known = not small
        if known:
            phi = math.atan2(dz, hs)
            aphi = abs(phi)
            if aphi > max_climb:
                v_lim += aphi - max_climb
                if climb_angle:
                    Cs += aphi
        if m > 0:
            px = P[3, m - 1]
            py = P[4, m - 1]
            cross = abs(px * dy - py * dx)
            dot = px * dx + py * dy
            bound = dot * tan_turn  # tan_turn < 0 (limits of 90 degrees and more) never skips
            if not (dot > 0.0 and _NORMAL <= bound < math.inf and cross <= bound):
                turn = math.atan2(cross, dot)
                if turn > max_turn:
                    Cs += turn
                    v_lim += turn - max_turn
            if climb_change and not (small and prev_small):
                if not known:
                    phi = math.atan2(dz, hs)
                    known = True
                if not prev_known:
                    prev_phi = math.atan2(P[5, m - 1], prev_hs)
                dphi = abs(phi - prev_phi)
                if dphi > max_climb:
                    Cs += dphi
        prev_phi = phi
        prev_hs = hs
        prev_known = known
        prev_small = small

    # wind (Eqs. 42-44): along and across the flight direction; the direction at point
    # k is segment k, the last point reuses the last segment
    acc = 0.0
    for m in range(M):
        s = m if m < M - 1 else M - 2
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
        tang = (vx * P[3, s] + vy * P[4, s] + vz * P[5, s]) / max(P[7, s], 1e-12)
        normal = math.sqrt(max(vx * vx + vy * vy + vz * vz - tang * tang, 0.0))
        acc += normal - tang
    Cv = par[_WA] / (1.0 + math.exp(-(acc / M) / v_max)) - par[_WB]

    # restricted zones (Eq. 45): per zone, risk times the fraction of the samples
    # inserted along the segments that lie strictly inside.  Every sample of segment m
    # lies within |d| of P_m, so |a|^2 >= ((R + |d|)(1 + 1e-6))^2 proves all of them
    # outside (a margin far above rounding); only the other segments are sampled
    S = fractions.shape[0]
    total = (M - 1) * S
    Cr = 0.0
    v_zone = 0.0
    for j in range(zones.shape[0]):
        R = zones[j, 3]
        r2 = R * R
        count = 0
        dist = 0.0
        for m in range(M - 1):
            ax = P[0, m] - zones[j, 0]
            ay = P[1, m] - zones[j, 1]
            az = P[2, m] - zones[j, 2]
            a2 = ax * ax + ay * ay + az * az
            reach = (R + P[7, m]) * (1.0 + 1e-6)
            if a2 >= reach * reach:
                continue
            b = 2.0 * (ax * P[3, m] + ay * P[4, m] + az * P[5, m])
            seg2 = P[6, m]
            for i in range(S):
                f = fractions[i]
                d2 = a2 + b * f + seg2 * (f * f)
                if d2 < r2:
                    count += 1
                    dist += math.sqrt(d2)
        if count > 0:
            Cr += zones[j, 4] * count / total
            v_zone += zones[j, 4] * (count - dist / R) / total

    # terrain (Eq. 46): infinite at or below the surface (only the clearance where the
    # surface may be reached is computed)
    collide = False
    v_terr = 0.0
    for m in range(M):
        gap = _terrain_gap(peaks, P[0, m], P[1, m], P[2, m])
        if gap >= 0.0:
            collide = True
            v_terr += gap + TOUCH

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
def _score_row(i, X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par, out, P):
    comp = out[i, 2:]
    out[i, 0] = _one(X[i], Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par, P, comp)
    v = 0.0
    for c in range(6, comp.shape[0]):
        v += comp[c]
    out[i, 1] = v


@njit(cache=True, nogil=True)
def _rows_serial(X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par, out):
    P = np.empty((8, Bk.shape[0]))
    for i in range(X.shape[0]):
        _score_row(i, X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par, out, P)


@njit(cache=True, nogil=True, parallel=True)
def _rows_parallel(X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par, out):
    for i in prange(X.shape[0]):
        P = np.empty((8, Bk.shape[0]))
        _score_row(i, X, Bk, base, vortices, peaks, zones, fractions, partners, limits, window, par, out, P)


@njit(cache=True, nogil=True)
def _risk_rows(X, Bk, base, peaks, zones, partners, limits, par, block_of, risks):
    """Block risks ``risks`` (n, 2, K): obstacle (terrain clearance, zone depth) and
    cooperation (relative distance violation) maxima over each block's samples."""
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
            float(settings.climb_cost in ("angle", "both")), float(clearance_scale),
            np.tan(u.max_turn) * _INSIDE if u.max_turn < np.pi / 2 else -1.0,  # -1: never skip a turn
            np.tan(u.max_climb / 2) * _INSIDE, *settings.weights,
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
            threads: int = 1) -> np.ndarray:
        """``out`` (n, 14): fitness, violation degree, then the :data:`COMPONENTS`.

        ``threads > 1`` with at least :data:`PARALLEL_MIN_ROWS` rows runs the rows in
        parallel on numba's threads (the same numbers: each row is computed alone).
        """
        X = np.ascontiguousarray(X, dtype=float)
        out = np.empty((X.shape[0], 2 + _NC))
        rows = _rows_parallel if threads > 1 and X.shape[0] >= PARALLEL_MIN_ROWS else _rows_serial
        rows(X, self.Bk, self.base, self.vortices, self.peaks, self.zones, self.fractions,
             partners, limits, window, self.par, out)
        return out

    def risks(self, X: np.ndarray, partners: np.ndarray, limits: np.ndarray) -> np.ndarray:
        """Block risks (n, 2, K) of ``X``: obstacle, cooperation."""
        X = np.ascontiguousarray(X, dtype=float)
        risks = np.zeros((X.shape[0], 2, self.n_key))
        _risk_rows(X, self.Bk, self.base, self.peaks, self.zones, partners, limits, self.par,
                   self.block_of, risks)
        return risks
