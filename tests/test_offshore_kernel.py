"""The compiled cost kernel against the loop-based reference, on random scenarios.

Hypothesis draws the scenario (zones, islands, vortices), the fleet (one to three
UAVs), the discretisation and the population; every cost component, every
constraint family, the fitness and the block risks must equal the reference of
``tests/offshore_reference.py`` to 1e-12 relative.  Edge cases get their own tests:
a segment tangent to a zone, no wind, a single UAV.  The kernel's rows do not depend
on the population they are evaluated in, nor on the parallel variant.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import offshore_reference as ref
from _offshore_util import inline, scenario, straight
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.plugins.problems.offshore.cost import COMPONENTS, TOUCH, VIOLATIONS
from mtjo_bench.plugins.problems.offshore.kernel import PARALLEL_MIN_ROWS

COST = ["length", "smoothness", "wind", "zone", "terrain", "distance"]
REL = 1e-12


def _close(a: float, b: float) -> bool:
    if np.isinf(a) or np.isinf(b):
        return a == b
    return abs(a - b) <= REL * max(1.0, abs(b))


def _check_rows(prob, X, agent, team) -> None:
    ev = prob.evaluate(X, agent, team)
    risks = prob.block_risks(X, agent, team)
    for i, x in enumerate(X):
        comps, fit = ref.cost(prob, x, agent, team or [])
        for name in COST:
            assert _close(float(ev.components[name][i]), comps[name]), (name, ev.components[name][i], comps[name])
        assert _close(float(ev.fitness[i]), fit), (ev.fitness[i], fit)
        viol = ref.violations(prob, x, agent, team)
        for name in VIOLATIONS:
            assert _close(float(ev.components[name][i]), viol[name]), (name, ev.components[name][i], viol[name])
        assert _close(float(ev.violation[i]), sum(viol.values()))
        obstacle, coop = ref.block_risks(prob, x, agent, team)
        for k in range(len(obstacle)):
            assert _close(float(risks["obstacle"][i, k]), obstacle[k]), ("obstacle", k)
            assert _close(float(risks["cooperation"][i, k]), coop[k]), ("cooperation", k)


def _no_ties(K: int, M: int) -> bool:
    """No path sample lies exactly half-way between two knots (its block is then a matter of rounding)."""
    for m in range(M):
        f = Fraction(m, M - 1) * (K + 1)
        if f.denominator == 2:
            return False
    return True


coord = st.floats(5.0, 95.0, allow_nan=False)


@st.composite
def problems(draw):
    zones = [{"centre": [draw(coord), draw(coord), draw(st.floats(-5.0, 5.0))],
              "radius": draw(st.floats(1.0, 15.0)), "risk": draw(st.floats(0.5, 15.0))}
             for _ in range(draw(st.integers(0, 4)))]
    peaks = [{"centre": [draw(coord), draw(coord)], "height": draw(st.floats(0.5, 5.0)),
              "spread": [draw(st.floats(2.0, 10.0)), draw(st.floats(2.0, 10.0))]}
             for _ in range(draw(st.integers(0, 4)))]
    vortices = [{"centre": [draw(coord), draw(coord)], "intensity": draw(st.floats(-150.0, 150.0)),
                 "radius": draw(st.floats(1.0, 5.0)), "core": draw(st.floats(1.0, 8.0))}
                for _ in range(draw(st.integers(0, 2)))]
    uavs = []
    for _ in range(draw(st.integers(1, 3))):
        lo, hi = draw(st.floats(30.0, 50.0)), draw(st.floats(10.0, 60.0))
        uavs.append({"start": [draw(st.floats(0.0, 15.0)), draw(coord), draw(st.floats(1.0, 8.0))],
                     "goal": [draw(st.floats(80.0, 100.0)), draw(coord), draw(st.floats(1.0, 8.0))],
                     "speed": [lo, lo + hi], "distance": [draw(st.floats(0.0, 5.0)), draw(st.floats(10.0, 50.0))],
                     "max_turn_deg": draw(st.floats(10.0, 90.0)), "max_climb_deg": draw(st.floats(10.0, 60.0))})
    K = draw(st.integers(1, 8))
    M = draw(st.integers(K + 2, 40))
    assume(_no_ties(K, M))
    params = {"key_points": K, "samples": M, "zone_samples": draw(st.integers(1, 12)),
              "climb_cost": draw(st.sampled_from(["change", "angle", "both"])),
              "clearance_scale": draw(st.floats(0.2, 3.0)),
              "weights": {"w5": draw(st.sampled_from([0.0, 1.0]))}}
    env = {"zones": zones, "terrain": {"peaks": peaks}, "wind": {"vortices": vortices}}
    try:
        return inline(env, {"uavs": uavs}, **params)
    except (ConfigError, ValueError):
        assume(False)


@settings(max_examples=60, deadline=None, database=None)
@given(prob=problems(), data=st.data())
def test_kernel_matches_reference_on_random_scenarios(prob, data):
    agent = data.draw(st.integers(0, prob.n_agents - 1))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    n = data.draw(st.integers(1, 5))
    lo, hi = prob.bounds(agent)
    X = lo + rng.random((n, lo.size)) * (hi - lo)
    team = [lj + rng.random(lj.size) * (hj - lj) for lj, hj in (prob.bounds(j) for j in range(prob.n_agents))]
    _check_rows(prob, X, agent, team if prob.n_agents > 1 else None)


def test_segment_tangent_to_a_zone():
    """Straight level path at z = 2 along y = 50: one zone touches it from below, one from the side."""
    env = {"zones": [{"centre": [50.3, 50.0, 0.0], "radius": 2.0, "risk": 5.0},
                     {"centre": [30.7, 53.0, 2.0], "radius": 3.0, "risk": 5.0},
                     {"centre": [70.2, 50.0, 2.5], "radius": 1.0, "risk": 5.0}]}
    fleet = {"uavs": [{"start": [0.0, 50.0, 2.0], "goal": [100.0, 50.0, 2.0]}]}
    prob = inline(env, fleet)
    x = straight(prob, 0)
    ev = prob.evaluate(x[None, :])
    P = prob.decode(x[None, :])[0]
    assert np.all(P[:, 1] == 50.0) and np.all(P[:, 2] == 2.0)
    comps, _ = ref.cost(prob, x, 0, [])
    assert comps["zone"] > 0  # the third zone is crossed: the test can see a zone
    _check_rows(prob, x[None, :], 0, None)
    # only the crossed zone counts: the two tangent ones add nothing
    samples = prob.encodings[0].decode_zone_samples(x[None, :])[0]
    inside = np.linalg.norm(samples - [70.2, 50.0, 2.5], axis=1) < 1.0
    assert float(ev.components["zone"][0]) == pytest.approx(5.0 * inside.mean(), rel=1e-12)


def _polyline(prob, P3):
    """The kernel's components (12,) of an arbitrary polyline ``P3`` (3, M) of UAV 0:
    zero spline weights make the decoded path the polyline itself, bit for bit."""
    from mtjo_bench.plugins.problems.offshore import kernel

    kern = prob.kernels[0]
    M = P3.shape[1]
    comp = np.zeros(12)
    paths, limits, window = prob._alone
    kernel._one(np.zeros(2 * kern.n_key), np.zeros((M, kern.n_key)), np.ascontiguousarray(P3, dtype=float),
                kern.vortices, kern.peaks, kern.zones, kern.fractions, np.zeros((0, 3, M)), limits, window,
                kern.par, np.empty((8, M)), comp)
    return dict(zip(COMPONENTS, comp))


def _angles_counted(P3, turn_lim, climb_lim):
    """Eqs. 39-41 with every angle computed (``climb_cost = both``), as the kernel adds them."""
    d = np.diff(P3, axis=1).tolist()  # Python floats: inf - inf is nan without a warning
    Cs = v = 0.0
    prev = 0.0
    for m in range(len(d[0])):
        dx, dy, dz = d[0][m], d[1][m], d[2][m]
        phi = math.atan2(dz, math.sqrt(dx * dx + dy * dy))
        if abs(phi) > climb_lim:
            v += abs(phi) - climb_lim
            Cs += abs(phi)
        if m > 0:
            px, py = d[0][m - 1], d[1][m - 1]
            turn = math.atan2(abs(px * dy - py * dx), px * dx + py * dy)
            if turn > turn_lim:
                Cs += turn
                v += turn - turn_lim
            if abs(phi - prev) > climb_lim:
                Cs += abs(phi - prev)
        prev = phi
    return Cs, v


def test_angles_and_heights_left_out_are_those_that_cannot_count():
    """The kernel skips an atan2 whose angle is inside its limit (a climb angle inside
    half the limit, with its neighbour) and a terrain height certainly below the path.
    Angles just inside and just outside each threshold, and samples just above and
    just below an island, must give exactly what computing everything gives."""
    turn_deg, climb_deg = 40.0, 30.0
    env = {"zones": [], "wind": {"vortices": []},
           "terrain": {"peaks": [{"centre": [50.0, 50.0], "height": 3.0, "spread": [4.0, 4.0]}]}}
    fleet = {"uavs": [{"start": [0.0, 20.0, 2.0], "goal": [100.0, 20.0, 2.0],
                       "max_turn_deg": turn_deg, "max_climb_deg": climb_deg}]}
    prob = inline(env, fleet, climb_cost="both")
    T, C = math.radians(turn_deg), math.radians(climb_deg)
    heading, pts = 0.0, [np.array([0.0, 20.0, 2.0])]
    turns = [T * (1 - 1e-9), T * (1 + 1e-9), -T * (1 + 1e-9), 0.3 * T, -0.99 * T, 1.5 * T, 0.0, 0.0, 0.0, 0.0, 0.0]
    climbs = [0.49 * C, -0.49 * C, 0.51 * C, -0.51 * C, 0.3 * C, C * (1 + 1e-9), C * (1 - 1e-9),
              0.5 * C * (1 + 1e-9), -0.5 * C * (1 + 1e-9), 0.0, -0.2 * C, 0.2 * C]
    for turn, climb in zip([0.0] + turns, climbs):
        heading += turn
        step = np.array([math.cos(heading), math.sin(heading), math.tan(climb)]) * 3.0
        pts.append(pts[-1] + step)
    P3 = np.array(pts).T
    comps = _polyline(prob, P3)
    Cs, v = _angles_counted(P3, T, C)
    assert Cs > 0 and v > 0  # the polyline has angles beyond both limits
    assert comps["smoothness"] == Cs and comps["violation_limits"] == v
    # products that underflow: their rounding is absolute, and a 45 degree turn (or a
    # climb change beyond a tiny limit) must still count
    tiny = 2.5e-162
    Q = np.array([[0.0, tiny, 2 * tiny], [0.0, 0.0, tiny], [3.0, 3.0, 3.0]])
    comps = _polyline(prob, Q)
    assert comps["smoothness"] == _angles_counted(Q, T, C)[0] == math.pi / 4
    c_tiny = 3.397e-162
    flat = inline(env, {"uavs": [{**fleet["uavs"][0], "max_climb_deg": c_tiny}]}, climb_cost="change")
    Q = np.array([[0.0, 1e-160, 2e-160], [20.0, 20.0, 20.0], [0.0, 5e-324, 0.0]])
    comps = _polyline(flat, Q)
    (dx0, dx1), (dz0, dz1) = np.diff(Q[0]).tolist(), np.diff(Q[2]).tolist()
    change = abs(math.atan2(dz1, math.sqrt(dx1 * dx1)) - math.atan2(dz0, math.sqrt(dx0 * dx0)))
    assert change > math.radians(c_tiny) and comps["smoothness"] == change
    # infinite coordinates: inf <= inf must not pass for an angle inside the limit
    for bad in ([np.inf, 20.0, np.inf], [np.inf, np.inf, 2.0], [30.0, 20.0, -np.inf]):
        Q = P3.copy()
        Q[:, 4] = bad
        comps = _polyline(prob, Q)
        np.testing.assert_equal([comps["smoothness"], comps["violation_limits"]], list(_angles_counted(Q, T, C)))

    # one sample 1e-9 km below the island's top, one 1e-9 km above, the rest high or far
    top = 3.0
    P3 = np.array([[10.0, 50.0, 50.0, 50.0, 90.0], [20.0, 50.0, 50.0, 50.0, 20.0],
                   [2.0, top - 1e-9, top + 1e-9, top + 0.5, 0.2]])
    comps = _polyline(prob, P3)
    assert comps["terrain"] == math.inf
    assert comps["violation_terrain"] == (top - (top - 1e-9)) + TOUCH
    P3[2, 1] = top + 2e-9
    comps = _polyline(prob, P3)
    assert comps["terrain"] == 0.0 and comps["violation_terrain"] == 0.0


def test_zero_wind_costs_nothing():
    prob = inline({"zones": [], "wind": {"vortices": []}}, {"uavs": [{"start": [0, 10, 2], "goal": [90, 60, 4]}]})
    rng = np.random.default_rng(3)
    lo, hi = prob.bounds(0)
    X = lo + rng.random((4, lo.size)) * (hi - lo)
    ev = prob.evaluate(X)
    np.testing.assert_array_equal(ev.components["wind"], 0.0)  # a / 2 - b with a = 1, b = 0.5
    _check_rows(prob, X, 0, None)


def test_single_uav_has_no_cooperation_terms():
    prob = scenario("scenario1", "two_uav")
    single = inline({"zones": [{"centre": [20, 40, 0], "radius": 12, "risk": 12}]},
                    {"uavs": [{"start": [6, 34, 2], "goal": [90, 70, 5]}]})
    rng = np.random.default_rng(4)
    lo, hi = single.bounds(0)
    X = lo + rng.random((6, lo.size)) * (hi - lo)
    ev = single.evaluate(X)
    for name in ("distance", "violation_safety", "violation_communication", "time_gap"):
        np.testing.assert_array_equal(ev.components[name], 0.0)
    np.testing.assert_array_equal(single.block_risks(X)["cooperation"], 0.0)
    _check_rows(single, X, 0, None)
    assert prob.n_agents == 2 and single.n_agents == 1


@pytest.mark.parametrize("agent", [0, 1, 2])
def test_rows_do_not_depend_on_the_population(agent):
    """Row i alone, in a population, reversed, and on the parallel path: the same bits."""
    prob = scenario("scenario2", "three_uav")
    rng = np.random.default_rng(agent)
    lo, hi = prob.bounds(agent)
    X = lo + rng.random((PARALLEL_MIN_ROWS + 3, lo.size)) * (hi - lo)
    team = [lj + rng.random(lj.size) * (hj - lj) for lj, hj in (prob.bounds(j) for j in range(3))]
    kern = prob.kernels[agent]
    partners = prob._partners(agent, team)
    full = kern.run(X, *partners)
    np.testing.assert_array_equal(full, kern.run(X, *partners, threads=2))
    np.testing.assert_array_equal(full, kern.run(X[::-1], *partners)[::-1])
    np.testing.assert_array_equal(full[5:6], kern.run(X[5:6], *partners))
    risks = kern.risks(X, partners[0], partners[1])
    np.testing.assert_array_equal(risks[7:9], kern.risks(X[7:9], partners[0], partners[1]))


def test_component_columns_are_the_documented_families():
    prob = scenario("scenario1", "two_uav")
    ev = prob.evaluate(straight(prob, 0)[None, :], 0, [straight(prob, j) for j in range(2)])
    assert tuple(ev.components) == COMPONENTS
    np.testing.assert_allclose(ev.violation, sum(ev.components[k] for k in VIOLATIONS), rtol=1e-15)


def test_the_compiled_kernel_is_cached_outside_the_package_folder():
    """numba's default cache sits beside kernel.py; for a non-editable install that is
    site-packages, and the files left there by `pip uninstall` shadow a later editable
    install.  Unless NUMBA_CACHE_DIR is set, the cache lives in a per-user folder."""
    import os
    from pathlib import Path

    from mtjo_bench.plugins.problems.offshore import kernel

    cache = Path(kernel._one._cache._cache_path).resolve()
    package = Path(kernel.__file__).resolve().parent
    assert package not in cache.parents and cache != package / "__pycache__"
    if not os.environ.get("NUMBA_CACHE_DIR"):
        assert Path(kernel._user_cache_dir()).resolve() in cache.parents
