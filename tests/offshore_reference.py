"""Plain, loop-based reference of the offshore cost (one path, one point at a time).

Written as directly from the MTJO paper (Sections 2 and 4) and docs/offshore.md as possible,
sharing no code with ``mtjo_bench.plugins.problems.offshore`` except reading its parameters: the
spline is scipy's CubicSpline through the knots of each path, the frame transform is
written out, every sum is a Python loop.  Used to check the vectorized code.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline


def decode(problem, x, agent):
    """World samples (M, 3) of one decision vector, by an explicit spline per path."""
    p = problem.params
    K, M = p.key_points, p.samples
    u = problem.fleet[agent]
    S, T = u.start, u.goal
    theta = math.atan2(T[1] - S[1], T[0] - S[0])
    L = math.hypot(T[0] - S[0], T[1] - S[1])
    knots_x = [L * k / (K + 1) for k in range(K + 2)]
    knots_y = [0.0] + [float(x[k]) for k in range(K)] + [0.0]
    knots_z = [0.0] + [float(x[K + k]) for k in range(K)] + [T[2] - S[2]]
    sy = CubicSpline(knots_x, knots_y, bc_type="not-a-knot")
    sz = CubicSpline(knots_x, knots_z, bc_type="not-a-knot")
    out = []
    for m in range(M):
        xl = L * m / (M - 1)
        yl, zl = float(sy(xl)), float(sz(xl))
        out.append([
            S[0] + math.cos(theta) * xl - math.sin(theta) * yl,
            S[1] + math.sin(theta) * xl + math.cos(theta) * yl,
            S[2] + zl,
        ])
    return out


def terrain_height(env_spec, x, y):
    h = 0.0
    for pk in env_spec.terrain.peaks:
        h += pk.height * math.exp(-((x - pk.centre[0]) / pk.spread[0]) ** 2 - ((y - pk.centre[1]) / pk.spread[1]) ** 2)
    return h


def wind(env_spec, x, y):
    v = [0.0, 0.0, 0.0]
    for vo in env_spec.wind.vortices:
        dx, dy = x - vo.centre[0], y - vo.centre[1]
        r = math.hypot(dx, dy)
        rc = vo.radius * vo.core
        if r > 0:
            ut = vo.intensity / (2 * math.pi * r) * (1 - math.exp(-(r / rc) ** 2))
            v[0] += -ut * dy / r
            v[1] += ut * dx / r
        v[2] += vo.intensity / (math.pi * vo.core**2) * math.exp(-(r / vo.radius / vo.core) ** 2)
    return v


def cost(problem, x, agent, team):
    """Components and fitness of one candidate ``x`` of UAV ``agent`` against ``team``."""
    p = problem.params
    env = p.environment
    w = p.weights
    u = problem.fleet[agent]
    P = decode(problem, x, agent)
    M = len(P)

    Cl = 0.0
    for j in range(M - 1):
        Cl += math.dist(P[j], P[j + 1])

    turn_lim, climb_lim = math.radians(p.fleet.uavs[agent].max_turn_deg), math.radians(p.fleet.uavs[agent].max_climb_deg)
    Cs = 0.0
    for j in range(M - 2):
        a = (P[j + 1][0] - P[j][0], P[j + 1][1] - P[j][1])
        b = (P[j + 2][0] - P[j + 1][0], P[j + 2][1] - P[j + 1][1])
        th = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), a[0] * b[0] + a[1] * b[1])
        if th > turn_lim:
            Cs += th
    phi = []
    for j in range(M - 1):
        h = math.hypot(P[j + 1][0] - P[j][0], P[j + 1][1] - P[j][1])
        phi.append(math.atan2(P[j + 1][2] - P[j][2], h))
    if p.climb_cost in ("change", "both"):
        for j in range(1, M - 1):
            if abs(phi[j] - phi[j - 1]) > climb_lim:
                Cs += abs(phi[j] - phi[j - 1])
    if p.climb_cost in ("angle", "both"):
        for j in range(M - 1):
            if abs(phi[j]) > climb_lim:
                Cs += abs(phi[j])

    acc = 0.0
    for k in range(M):
        j = k if k < M - 1 else M - 2
        d = [P[j + 1][i] - P[j][i] for i in range(3)]
        dn = math.sqrt(sum(c * c for c in d))
        V = wind(env, P[k][0], P[k][1])
        vn = math.sqrt(sum(c * c for c in V))
        if vn == 0 or dn == 0:
            continue
        cos_t = sum(V[i] * d[i] for i in range(3)) / (vn * dn)
        cos_t = max(-1.0, min(1.0, cos_t))
        sin_t = math.sqrt(1 - cos_t * cos_t)
        acc += vn * sin_t - vn * cos_t
    Cv = p.wind_a / (1 + math.exp(-(acc / M) / u.v_max)) - p.wind_b

    s = p.zone_samples
    Cr = 0.0
    for zone in env.zones:
        count, total = 0, 0
        for j in range(M - 1):
            for i in range(s):
                f = i / s
                q = [P[j][c] + f * (P[j + 1][c] - P[j][c]) for c in range(3)]
                total += 1
                if 1 - math.dist(q, zone.centre) / zone.radius > 0:
                    count += 1
        Cr += zone.risk * count / total

    Ct = 0.0
    for q in P:
        if q[2] <= terrain_height(env, q[0], q[1]):
            Ct = math.inf

    Cd = 0.0
    for j, xj in enumerate(team):
        if j == agent:
            continue
        Q = decode(problem, xj, j)
        dmin = max(u.d_safe, problem.fleet[j].d_safe)
        dmax = min(u.d_comm, problem.fleet[j].d_comm)
        for k in range(M):
            d = math.dist(P[k], Q[k])
            if d > dmax:
                Cd += d
            if d < dmin:
                Cd += 10000 / d
    fitness = w.w1 * Cl + w.w2 * Cl * Cr + w.w3 * Cs + w.w4 * Cv + w.w6 * Cd
    if Ct == math.inf and w.w5 > 0:
        fitness = math.inf
    return {"length": Cl, "smoothness": Cs, "wind": Cv, "zone": Cr, "terrain": Ct, "distance": Cd}, fitness
