"""Geometric multiscale mutation: risks, block limits, selection rule, scales, fallback."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from pydantic import ValidationError

from _strategy_util import BlockSphere, make_state
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.registry import get_host
from mtjo_bench.plugins.optimizers.tjo import TJO, TJOParams
from mtjo_bench.plugins.strategies.geometric_mutation import (
    GeometricMutation, GeometricMutationParams, block_risk, pick_feasibility_first,
)


def _block_problem(K=5):
    return BlockSphere(BlockSphere.Params(blocks=K))


def test_block_risks_lie_in_unit_interval():
    p = GeometricMutationParams()
    rng = np.random.default_rng(0)
    Ub = rng.random((30, 6, 2))
    raw = {"obstacle": rng.normal(0.5, 1.0, (30, 6)), "cooperation": np.full((30, 6), np.nan),
           "smoothness": rng.normal(0.5, 2.0, (30, 6))}
    R, hazard = block_risk(p, Ub, rng.random((6, 2)), raw)
    assert R.shape == (30, 6) and np.all((R >= 0) & (R <= 1))
    assert np.all((hazard >= 0) & (hazard <= 1))
    # extreme inputs: everything maximal gives exactly 1, nothing gives 0
    ones = {k: np.ones((30, 6)) for k in raw}
    R1, _ = block_risk(p, np.ones((30, 6, 2)), np.zeros((6, 2)), ones)
    np.testing.assert_allclose(R1, 1.0)
    zeros = {k: np.zeros((30, 6)) for k in raw}
    flat = np.tile(np.full((1, 6, 2), 0.4), (30, 1, 1))  # equal neighbours, on the best
    R0, h0 = block_risk(p, flat, flat[0], zeros)
    np.testing.assert_allclose(R0, 0.0)
    np.testing.assert_allclose(h0, 0.0)


def test_block_risks_from_a_real_state_are_in_unit_interval():
    gm = GeometricMutation(GeometricMutationParams())
    ctx, st = make_state(_block_problem(), 20, strategies=[gm])
    gm.setup(st, ctx)
    G, R, hazard = gm.trigger_scores(st, ctx)
    assert R.shape == (20, 5) and np.all((R >= 0) & (R <= 1))
    assert hazard is not None and "fallback" not in gm.stats


@pytest.mark.parametrize("max_blocks", [1, 2, 3])
def test_at_most_max_blocks_change_per_individual(max_blocks):
    gm = GeometricMutation(GeometricMutationParams(max_blocks=max_blocks, neighbour_attenuation=0.0,
                                                   threshold=0.0, individual_fraction=1.0))
    ctx, st = make_state(_block_problem(6), 20, seed=2, strategies=[gm])
    gm.setup(st, ctx)
    before = st.X.copy()
    gm.after_update(st, ctx)
    assert gm.last_selection, "nothing was triggered"
    assert all(1 <= len(b) <= max_blocks for b in gm.last_selection.values())
    K = 6
    blocks = np.array([(k, K + k) for k in range(K)])
    changed = np.any(st.X[:, blocks] != before[:, blocks], axis=-1).sum(axis=1)
    assert changed.max() <= max_blocks
    assert gm.stats["evaluations"] == 3 * len(gm.last_selection)
    assert ctx.evaluations == 20 + gm.stats["evaluations"]


def test_neighbours_move_with_attenuation():
    gm = GeometricMutation(GeometricMutationParams(max_blocks=1, neighbour_attenuation=0.5, threshold=0.0,
                                                   individual_fraction=1.0))
    ctx, st = make_state(_block_problem(6), 10, seed=4, strategies=[gm])
    gm.setup(st, ctx)
    G, _, hazard = gm.trigger_scores(st, ctx)
    idx, core = gm.select(G)
    m = gm.directions(st, idx, hazard, ctx.comparison)
    C = gm.candidates(st, idx, core, m)
    K = 6
    blocks = np.array([(k, K + k) for k in range(K)])
    for row, (i, c) in enumerate(zip(idx, core)):
        k = int(np.flatnonzero(c)[0])
        move = C[row, 0] - st.X[i]
        core_move = move[blocks[k]]
        for nb in (k - 1, k + 1):
            if 0 <= nb < K:
                np.testing.assert_allclose(move[blocks[nb]], 0.5 * core_move, atol=1e-12)
        far = [b for b in range(K) if abs(b - k) > 1]
        assert np.all(move[blocks[far]] == 0)


def test_feasibility_first_prefers_feasible_worse_candidate():
    f = np.array([[1.0, 0.5, 3.0], [2.0, 1.0, 0.1]])
    v = np.array([[0.0, 0.3, 0.0], [0.2, 0.2, 0.5]])
    # row 0: feasible 1.0 beats infeasible 0.5; row 1: equal violation, fitness decides
    np.testing.assert_array_equal(pick_feasibility_first(f, v), [0, 1])


def test_selection_uses_feasibility_first_in_the_strategy(monkeypatch):
    gm = GeometricMutation(GeometricMutationParams(threshold=0.0, individual_fraction=1.0, max_blocks=1))
    ctx, st = make_state(_block_problem(4), 6, seed=1, strategies=[gm], comparison="feasibility_first")
    gm.setup(st, ctx)
    real = ctx.problem.evaluate

    def rigged(X, agent=0, team=None):
        ev = real(X, agent, team)
        if X.shape[0] % 3 or X.shape[0] == 6:
            return ev
        # per individual: scale 0 infeasible but best fitness, scale 2 feasible and worst
        f = np.tile([0.0, 1.0, 2.0], X.shape[0] // 3)
        v = np.tile([1.0, 1.0, 0.0], X.shape[0] // 3)
        return type(ev)(f, v, {})

    monkeypatch.setattr(ctx.problem, "evaluate", rigged)
    st.violation.base[:] = 5.0  # everyone infeasible, so a feasible candidate is accepted (.base: as the framework writes)
    gm.after_update(st, ctx)
    assert gm.last_selection
    rows = list(gm.last_selection)
    np.testing.assert_array_equal(st.violation[rows], 0.0)
    np.testing.assert_array_equal(st.fitness[rows], 2.0)


def test_scale_coefficients_stay_in_their_clip_range():
    p = GeometricMutationParams(xi_fit=2.0, xi_suc=2.0, scale_min_factor=0.5, scale_max_factor=2.0)
    gm = GeometricMutation(p)
    S = 3
    order = np.tile(np.arange(S), (10, 1))  # scale 0 always ranked best
    for _ in range(100):
        gm._adapt(order, order[:, 0], np.ones(10, bool), np.ones(10, bool))
        assert np.all(gm.delta >= gm.delta0 * 0.5 - 1e-15) and np.all(gm.delta <= gm.delta0 * 2.0 + 1e-15)
    np.testing.assert_allclose(gm.delta[0], gm.delta0[0] * 2.0)
    np.testing.assert_allclose(gm.delta[2], gm.delta0[2] * 0.5)
    assert gm.stats["scale_0"] == pytest.approx(gm.delta[0])


def test_scales_stay_in_range_over_a_run():
    gm = GeometricMutation(GeometricMutationParams())
    run_search(_block_problem(), [TJO(TJOParams())], [[gm]], Budget(iterations=30), 20, [np.random.default_rng(5)])
    lo, hi = gm.delta0 * gm.params.scale_min_factor, gm.delta0 * gm.params.scale_max_factor
    assert (gm.params.scale_min_factor, gm.params.scale_max_factor) == (0.5, 2.0)
    assert np.all(gm.delta >= lo - 1e-15) and np.all(gm.delta <= hi + 1e-15)
    assert gm.stats["triggered_individuals"] > 0 and gm.stats["evaluations"] > 0


def test_fallback_on_sphere_logs_once(caplog):
    sphere = get_host().problems.get("sphere").obj.from_params({"dim": 8})
    gm = GeometricMutation(GeometricMutationParams())
    with caplog.at_level(logging.INFO, logger="mtjo_bench.strategies"):
        out = run_search(sphere, [TJO(TJOParams())], [[gm]], Budget(iterations=25), 20,
                         [np.random.default_rng(0)])
    records = [r for r in caplog.records if r.name == "mtjo_bench.strategies"]
    assert len(records) == 1 and "falling back" in records[0].getMessage()
    assert gm.stats["fallback"] == 1
    assert gm.stats["evaluations"] > 0
    assert out.agents[0].evaluations == 20 + 25 * 20 + gm.stats["evaluations"]


@pytest.mark.parametrize("kw,field", [({"scales": [0.0, 0.1]}, "scales"), ({"w_obs": 0.5}, "w_obs"),
                                      ({"max_blocks": 0}, "max_blocks")])
def test_bad_parameters_are_rejected(kw, field):
    with pytest.raises(ValidationError, match=field):
        GeometricMutationParams(**kw)


def test_geometric_mutation_never_worsens_a_row_and_counts_its_work():
    gm = GeometricMutation(GeometricMutationParams(threshold=0.0, individual_fraction=1.0))
    ctx, st = make_state(_block_problem(6), 16, seed=8, strategies=[gm])
    gm.setup(st, ctx)
    before_f, before_x, used = st.fitness.copy(), st.X.copy(), ctx.evaluations
    gm.after_update(st, ctx)
    changed = np.any(st.X != before_x, axis=1)
    assert gm.stats["accepted"] == changed.sum() > 0
    assert np.all(st.fitness[changed] < before_f[changed]) and np.all(st.fitness[~changed] == before_f[~changed])
    assert ctx.evaluations - used == gm.stats["evaluations"] == 3 * gm.stats["triggered_individuals"]
