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


def partners(problem, agent, team):
    """``(j, path, d_min, d_max)`` of every other UAV: its decoded path and the pair limits."""
    u = problem.fleet[agent]
    out = []
    for j, xj in enumerate(team or []):
        if j != agent:
            out.append((j, decode(problem, xj, j), max(u.d_safe, problem.fleet[j].d_safe),
                        min(u.d_comm, problem.fleet[j].d_comm)))
    return out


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
    for j, Q, dmin, dmax in partners(problem, agent, team):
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


def _angles(P):
    """Turn angles (M - 2) and climb angles (M - 1) of the path ``P``, one at a time."""
    turns, climbs = [], []
    M = len(P)
    for j in range(M - 1):
        h = math.hypot(P[j + 1][0] - P[j][0], P[j + 1][1] - P[j][1])
        climbs.append(math.atan2(P[j + 1][2] - P[j][2], h))
    for j in range(M - 2):
        a = (P[j + 1][0] - P[j][0], P[j + 1][1] - P[j][1])
        b = (P[j + 2][0] - P[j + 1][0], P[j + 2][1] - P[j + 1][1])
        turns.append(math.atan2(abs(a[0] * b[1] - a[1] * b[0]), a[0] * b[0] + a[1] * b[1]))
    return turns, climbs


def violations(problem, x, agent, team):
    """The constraint families of one candidate (docs/offshore.md, "Violation degree")."""
    p = problem.params
    env = p.environment
    u = problem.fleet[agent]
    P = decode(problem, x, agent)
    M = len(P)
    out = {}
    v = 0.0
    for q in P:
        h = terrain_height(env, q[0], q[1])
        if q[2] <= h:
            v += h - q[2] + 1e-6
    out["violation_terrain"] = v
    s = p.zone_samples
    v = 0.0
    for zone in env.zones:
        depth_sum = 0.0
        for j in range(M - 1):
            for i in range(s):
                f = i / s
                q = [P[j][c] + f * (P[j + 1][c] - P[j][c]) for c in range(3)]
                depth_sum += max(0.0, 1 - math.dist(q, zone.centre) / zone.radius)
        v += zone.risk * depth_sum / ((M - 1) * s)
    out["violation_zone"] = v
    turns, climbs = _angles(P)
    turn_lim = math.radians(p.fleet.uavs[agent].max_turn_deg)
    climb_lim = math.radians(p.fleet.uavs[agent].max_climb_deg)
    out["violation_limits"] = sum(max(t - turn_lim, 0.0) for t in turns) + sum(max(abs(c) - climb_lim, 0.0) for c in climbs)
    safe = comm = 0.0
    length = sum(math.dist(P[j], P[j + 1]) for j in range(M - 1))
    t_lo, t_hi = length / u.v_max, length / u.v_min
    for j, Q, dmin, dmax in partners(problem, agent, team):
        for k in range(M):
            d = math.dist(P[k], Q[k])
            safe += max(dmin - d, 0.0)
            comm += max(d - dmax, 0.0)
        lq = sum(math.dist(Q[i], Q[i + 1]) for i in range(M - 1))
        t_lo = max(t_lo, lq / problem.fleet[j].v_max)
        t_hi = min(t_hi, lq / problem.fleet[j].v_min)
    out["violation_safety"] = safe
    out["violation_communication"] = comm
    out["time_gap"] = max(t_lo - t_hi, 0.0)
    return out


def block_risks(problem, x, agent, team):
    """Obstacle and cooperation risk of every key-point block (docs/offshore.md)."""
    p = problem.params
    env = p.environment
    K, M = p.key_points, p.samples
    P = decode(problem, x, agent)
    others = [(Q, dmin, dmax) for _, Q, dmin, dmax in partners(problem, agent, team)]
    obstacle, coop = [0.0] * K, [0.0] * K
    for m in range(M):
        frac = m / (M - 1)
        knot = min(range(K + 2), key=lambda k: abs(frac - k / (K + 1)))  # first nearest on ties
        if not 1 <= knot <= K:
            continue
        b = knot - 1
        q = P[m]
        clear = q[2] - terrain_height(env, q[0], q[1])
        r = 1.0 if clear <= 0 else math.exp(-clear / p.clearance_scale)
        for zone in env.zones:
            r = max(r, min(1.0, 1 - math.dist(q, zone.centre) / zone.radius))
        obstacle[b] = max(obstacle[b], r)
        for Q, dmin, dmax in others:
            d = math.dist(q, Q[m])
            low = max(dmin - d, 0.0) / dmin if dmin > 0 else 0.0
            coop[b] = max(coop[b], min(1.0, low + max(d - dmax, 0.0) / dmax))
    return obstacle, coop
