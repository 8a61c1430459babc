"""Encoding and geometry of the offshore problem; time windows; describe()."""

from __future__ import annotations

import numpy as np
import pytest

from _offshore_util import TWO, inline, scenario, straight
from mtjo_bench.plugins.problems.offshore.encoding import LocalFrame, PathEncoding, spline_matrix

EMPTY: dict = {}


def test_spline_operator_interpolates_knots():
    for K in (1, 4, 10):
        B = spline_matrix(K, np.linspace(0, 1, K + 2))
        np.testing.assert_allclose(B, np.eye(K + 2), atol=1e-12)


def test_decoded_path_passes_through_every_key_point():
    prob = scenario("scenario1", "two_uav")
    K = prob.params.key_points
    rng = np.random.default_rng(0)
    for agent in range(prob.n_agents):
        u = prob.fleet[agent]
        enc = PathEncoding(u, K, K + 2, 10)  # samples exactly at the knots
        lo, hi = prob.bounds(agent)
        X = lo + rng.random((5, 2 * K)) * (hi - lo)
        knots = enc.frame.to_world(enc.key_points_local(X))
        np.testing.assert_allclose(enc.decode(X), knots, atol=1e-9)
        np.testing.assert_allclose(knots[:, 0], np.broadcast_to(u.start, (5, 3)), atol=1e-9)
        np.testing.assert_allclose(knots[:, -1], np.broadcast_to(u.goal, (5, 3)), atol=1e-9)
        # the 50-sample path starts and ends at S and T too
        P = prob.decode(X, agent)
        assert P.shape == (5, prob.params.samples, 3)
        np.testing.assert_allclose(P[:, 0], np.broadcast_to(u.start, (5, 3)), atol=1e-9)
        np.testing.assert_allclose(P[:, -1], np.broadcast_to(u.goal, (5, 3)), atol=1e-9)


def test_local_frame_round_trip_and_axis():
    prob = scenario("scenario1", "three_uav")
    rng = np.random.default_rng(1)
    pts = rng.uniform(-50, 150, (7, 3))
    for u in prob.fleet:
        fr = LocalFrame.of(u)
        np.testing.assert_allclose(fr.to_world(fr.to_local(pts)), pts, atol=1e-10)
        np.testing.assert_allclose(fr.to_local(pts[None])[0], fr.to_local(pts), atol=1e-12)
        g = fr.to_local(u.goal)
        assert g[0] == pytest.approx(np.hypot(*(u.goal - u.start)[:2]))
        assert g[1] == pytest.approx(0.0, abs=1e-12)
        assert g[2] == pytest.approx(u.goal[2] - u.start[2])


def test_straight_clear_path_costs_only_length():
    prob = inline(EMPTY, TWO)
    for agent in range(2):
        x = straight(prob, agent)
        team = [straight(prob, j) for j in range(2)]
        ev = prob.evaluate(x[None], agent, team)
        c = ev.components
        u = prob.fleet[agent]
        assert c["smoothness"][0] == 0 and c["zone"][0] == 0 and c["terrain"][0] == 0 and c["wind"][0] == 0
        assert c["length"][0] == pytest.approx(np.linalg.norm(u.goal - u.start), rel=1e-12)
        assert ev.violation[0] == 0
        assert ev.fitness[0] == pytest.approx(2 * c["length"][0], rel=1e-12)
        np.testing.assert_allclose(prob.decode(x[None], agent)[0],
                                   np.linspace(u.start, u.goal, prob.params.samples), atol=1e-9)


def test_zone_cost_positive_and_ordered_by_risk():
    fleet = {"uavs": [TWO["uavs"][0]]}
    costs, fits = [], []
    for risk in (2.0, 8.0, 12.0):
        env = {"zones": [{"centre": [48, 52, 0], "radius": 8, "risk": risk}]}
        prob = inline(env, fleet)
        ev = prob.evaluate(straight(prob, 0)[None], 0, None)
        costs.append(ev.components["zone"][0])
        fits.append(ev.fitness[0])
        assert ev.violation[0] > 0
        assert not prob.describe([straight(prob, 0)])["uavs"][0]["checks"]["zones"]
    assert 0 < costs[0] < costs[1] < costs[2]
    assert costs[1] / costs[0] == pytest.approx(4.0)
    assert fits[0] < fits[1] < fits[2]


def test_path_below_terrain_is_infinite_and_infeasible():
    env = {"terrain": {"peaks": [{"centre": [48, 52], "height": 8, "spread": [6, 6]}]}}
    prob = inline(env, TWO)
    team = [straight(prob, j) for j in range(2)]
    ev = prob.evaluate(team[0][None], 0, team)
    assert np.isinf(ev.fitness[0]) and np.isinf(ev.components["terrain"][0])
    assert ev.violation[0] > 0
    d = prob.describe(team)
    assert d["feasible"] is False
    assert d["uavs"][0]["checks"]["terrain"] is False
    assert any("terrain" in f and "UAV-1" in f for f in d["failures"])


def test_an_island_between_two_samples_passes_the_cost_but_not_the_final_check():
    """The cost tests the terrain at the path samples (Eq. 46, as in the paper); the final check
    of ``describe`` also tests the straight flight between them, which crosses a narrow island
    standing midway between two samples."""
    fleet = {"uavs": [{"start": [0, 0, 2], "goal": [98, 0, 2]}]}  # samples every 2 km along y = 0
    # a 3 km peak of spread 0.15 km at x = 49 (midway between the samples at 48 and 50): at
    # altitude 2 it is sqrt(ln 1.5) * 0.3 = 0.19 km wide; the samples' own clearance is 2 km
    env = {"terrain": {"peaks": [{"centre": [49, 0], "height": 3, "spread": [0.15, 0.15]}]}}
    prob = inline(env, fleet, samples=50)
    x = straight(prob, 0)
    ev = prob.evaluate(x[None], 0, None)
    assert ev.violation[0] == 0 and ev.components["terrain"][0] == 0  # every sample is clear
    d = prob.describe([x])
    uav = d["uavs"][0]
    assert uav["checks"]["terrain"] is True and uav["min_clearance"] == pytest.approx(2.0, abs=1e-6)
    assert uav["checks"]["terrain_between_samples"] is False
    assert uav["min_clearance_between_samples"] < -0.9  # near the 3 km summit, tested every 50 m
    assert d["feasible"] is False
    assert any("between two of its samples" in f for f in d["failures"])
    # without the island, the flight between the samples is as clear as the samples
    clear = inline({}, fleet, samples=50).describe([x])["uavs"][0]
    assert clear["checks"]["terrain_between_samples"] is True
    assert clear["min_clearance_between_samples"] == pytest.approx(2.0, abs=1e-9)


def test_synchronized_arrival_time_is_longest_path_over_vmax():
    prob = scenario("scenario1", "three_uav")
    rng = np.random.default_rng(2)
    team = [lo + rng.random(lo.size) * (hi - lo) for lo, hi in (prob.bounds(j) for j in range(3))]
    d = prob.describe(team)
    lengths = [prob.evaluate(team[j][None], j, team).components["length"][0] for j in range(3)]
    assert d["arrival_time"] == pytest.approx(max(lengths) / 60.0, rel=1e-12)
    assert [u["length"] for u in d["uavs"]] == pytest.approx(lengths, rel=1e-12)
    assert d["windows_intersect"] == (max(lengths) / 60 <= min(lengths) / 40)
    # the paper's check: 97.2696 km at 60 km/h is 1.6212 h
    assert 97.2696 / prob.fleet[0].v_max == pytest.approx(1.6212, abs=1e-4)


def test_time_window_gap_when_lengths_differ_too_much():
    # goals 80.6 km apart: a communication range to match (the check refuses fixed points beyond it)
    fleet = {"uavs": [{"start": [0, 0, 2], "goal": [100, 0, 2], "distance": [3, 90]},
                      {"start": [0, 10, 2], "goal": [20, 10, 2], "distance": [3, 90]}]}
    prob = inline(EMPTY, fleet)
    team = [straight(prob, j) for j in range(2)]
    ev = prob.evaluate(team[1][None], 1, team)
    # windows [100/60, 100/40] and [20/60, 20/40] do not intersect
    assert ev.components["time_gap"][0] == pytest.approx(100 / 60 - 20 / 40)
    d = prob.describe(team)
    assert d["windows_intersect"] is False and not d["feasible"]


def test_distance_limits_point_against_point():
    fleet = {"uavs": [{"start": [0, 0, 2], "goal": [100, 0, 2]}, {"start": [0, 5, 2], "goal": [100, 5, 2]}]}
    prob = inline(EMPTY, fleet)
    team = [straight(prob, j) for j in range(2)]
    ev = prob.evaluate(team[0][None], 0, team)
    assert ev.components["distance"][0] == 0 and ev.violation[0] == 0
    # both ends within 20 km of each other, the middle of UAV-2's path 25 km aside: beyond 20 km
    fleet = {"uavs": [{"start": [0, 0, 2], "goal": [100, 0, 2], "distance": [3, 20]},
                      {"start": [0, 5, 2], "goal": [100, 5, 2], "distance": [3, 20]}]}
    prob = inline(EMPTY, fleet)
    team = [straight(prob, j) for j in range(2)]
    K = prob.encodings[1].n_key
    team[1][:K] = 25.0
    ev = prob.evaluate(team[0][None], 0, team)
    P, Q = prob.decode(team[0][None], 0)[0], prob.decode(team[1][None], 1)[0]
    d = np.linalg.norm(P - Q, axis=1)
    assert d[0] < 20 and d[-1] < 20 and (d > 20).sum() > 5
    assert ev.components["distance"][0] == pytest.approx(d[d > 20].sum())
    pair = prob.describe(team)["pairs"][0]
    assert pair["max_distance"] == pytest.approx(d.max()) and pair["checks"]["distance_max"] is False


def test_block_structure_and_risks():
    prob = scenario("scenario2", "two_uav")
    K = prob.params.key_points
    assert prob.block_info(0).blocks == tuple((k, K + k) for k in range(K))
    assert prob.agent_names() == ["UAV-1", "UAV-2"]
    rng = np.random.default_rng(4)
    lo, hi = prob.bounds(0)
    X = lo + rng.random((30, 2 * K)) * (hi - lo)
    risks = prob.block_risks(X, 0, [X[0], X[1]])
    assert set(risks) == {"obstacle", "cooperation", "smoothness"}
    for r in risks.values():
        assert r.shape == (30, K) and (r >= 0).all() and (r <= 1).all()
    # a colliding path has obstacle risk 1 somewhere; the straight line is perfectly smooth
    ev = prob.evaluate(X, 0, [X[0], X[1]])
    hit = np.isinf(ev.fitness)
    assert hit.any() and (risks["obstacle"][hit].max(1) == 1).all()
    flat = prob.block_risks(straight(prob, 0)[None], 0, None)
    assert np.all(flat["smoothness"] < 1e-12) and np.all(flat["cooperation"] == 0)


def test_public_environment_api():
    prob = scenario("scenario2", "two_uav")
    env = prob.environment
    h = env.terrain.height(np.array([[50.0, 60.0]]), np.array([[60.0], [37.0]]))
    assert h.shape == (2, 2) and (h > 0).all()
    v = env.wind.velocity(np.zeros((4, 5, 3)) + [70.0, 20.0, 1.0])
    assert v.shape == (4, 5, 3) and v[0, 0, 1] > 0  # counter-clockwise for lambda > 0
    assert len(env.zones) == 4 and env.zones[0].centre.shape == (3,) and env.zones[0].radius == 12
    assert [z.risk for z in env.zones] == [12, 8, 10, 10]
    assert prob.fleet[0].v_min == 40 and prob.fleet[0].d_comm == 40
