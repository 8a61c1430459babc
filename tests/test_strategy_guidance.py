"""Risk-opposition guidance: direction, fusion bound, correction decay, inf handling."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from _strategy_util import BlockSphere, make_state
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.optimizer import Strategy, StrategyParams, framework_set
from mtjo_bench.framework.registry import get_host
from mtjo_bench.plugins.optimizers.tjo import TJO, TJOParams
from mtjo_bench.plugins.strategies.risk_guidance import RiskGuidance, RiskGuidanceParams


def _sphere(dim=2):
    return get_host().problems.get("sphere").obj.from_params({"dim": dim})


def _clustered():
    """Best at (1, 1); the worst quarter clustered around (50, 60)."""
    X = np.array([[1.0, 1.0], [2.0, -1.0], [-3.0, 2.0], [5.0, 5.0],
                  [-6.0, 4.0], [7.0, -7.0], [50.0, 60.0], [52.0, 58.0]])
    return X


def test_opposition_points_away_from_the_high_risk_centre():
    g = RiskGuidance(RiskGuidanceParams())
    ctx, st = make_state(_sphere(), 8, X=_clustered(), strategies=[g])
    framework_set(st, "progress", 0.5)
    x_h = g.high_risk_centre(st, "fitness")
    np.testing.assert_allclose(x_h, [51.0, 59.0])
    centre = g.guidance_centre(st, ctx, st.best_x.copy())
    np.testing.assert_array_equal(centre, st.best_x)  # Eq. 21: B0_i keeps TJO's own centre
    shift = g.x_g - st.best_x
    assert np.linalg.norm(shift) > 0
    assert np.dot(shift, x_h - st.best_x) < 0
    # exactly along -(x_h - x_best): Eqs. 18-20
    d_o = (st.best_x - x_h) / np.linalg.norm(st.best_x - x_h)
    np.testing.assert_allclose(shift / np.linalg.norm(shift), d_o, rtol=1e-12)
    assert np.linalg.norm(shift) == pytest.approx(g.fusion(st) * g.step_length(st, 200.0))


def test_corrected_guidance_moves_each_point_by_chi_times_mean_span_towards_x_g():
    g = RiskGuidance(RiskGuidanceParams(w_dir=0.18))
    ctx, st = make_state(_sphere(), 8, X=_clustered(), strategies=[g])
    framework_set(st, "progress", 0.25)
    g.guidance_centre(st, ctx, st.best_x.copy())
    x_g = g.x_g
    B0 = np.zeros_like(st.X)
    B = g.guidance_points(st, ctx, B0)
    moved = B - B0
    chi = 0.18 * 0.75
    np.testing.assert_allclose(np.linalg.norm(moved, axis=1), chi * 200.0)
    towards = x_g - st.X
    cos = np.sum(moved * towards, axis=1) / np.linalg.norm(moved, axis=1) / np.linalg.norm(towards, axis=1)
    np.testing.assert_allclose(cos, 1.0)


def test_tjo_guidance_is_the_original_one_plus_the_eq21_correction():
    """B_i = B0_i + chi D_bar e_i with B0_i = (1 - eta) s_i + eta o, o the unmodified best."""
    g = RiskGuidance(RiskGuidanceParams())
    ctx, st = make_state(_sphere(), 8, X=_clustered(), strategies=[g])
    eta = 0.4
    framework_set(st, "progress", eta)
    seen = {}

    class Probe(Strategy):
        name = "probe"

        def guidance_points(self, state, ctx, guides):
            seen["B0"] = guides.copy()
            return guides

    ctx.strategies = [g, Probe(StrategyParams())]
    g.guidance_points = lambda state, ctx, guides: guides  # observe B0 behind g's centre
    TJO(TJOParams()).step(st, ctx)
    np.testing.assert_allclose(seen["B0"], (1 - eta) * st.pbest_X + eta * st.best_x[None, :])
    # the replacing variant is kept as an explicit, non-default option
    g2 = RiskGuidance(RiskGuidanceParams(replace_centre=True))
    centre = g2.guidance_centre(st, ctx, st.best_x.copy())
    np.testing.assert_array_equal(centre, g2.x_g)
    assert not np.array_equal(centre, st.best_x)


def test_fusion_never_exceeds_its_bound():
    rng = np.random.default_rng(11)
    grid = [(0.0, 0), (1.0, 0), (0.0, 10**6), (1.0, 10**6)] + [
        (float(rng.random()), int(rng.integers(0, 1000))) for _ in range(200)]
    for bound in (0.0, 0.05, 0.1, 0.15, 1.0):
        for floor in (0.0, 0.3, 1.0):
            g = RiskGuidance(RiskGuidanceParams(fusion_max=bound, mu_floor=floor))
            for progress, stall in grid:
                class S:
                    pass
                S.progress, S.stall = progress, stall
                mu = g.fusion(S)
                assert bound * floor - 1e-15 <= mu <= bound + 1e-15


def test_fusion_reaches_its_bound_late_or_stalled():
    g = RiskGuidance(RiskGuidanceParams(fusion_max=0.1, stall_window=10))

    class S:
        progress, stall = 1.0, 0

    assert g.fusion(S) == pytest.approx(0.1)
    S.progress, S.stall = 0.0, 10
    assert g.fusion(S) == pytest.approx(0.1)
    S.stall = 0
    assert g.fusion(S) == pytest.approx(0.1 * 0.3)


@pytest.mark.parametrize("power,expected", [(1.0, [0.18, 0.09, 0.0]), (2.0, [0.18, 0.045, 0.0]),
                                            (0.0, [0.18, 0.18, 0.18])])
def test_correction_weight_decays_as_configured(power, expected):
    g = RiskGuidance(RiskGuidanceParams(w_dir=0.18, chi_power=power))
    assert [g.chi(t) for t in (0.0, 0.5, 1.0)] == pytest.approx(expected)


def test_run_records_the_decay_and_bound():
    g = RiskGuidance(RiskGuidanceParams(fusion_max=0.05))
    run_search(_sphere(5), [TJO(TJOParams())], [[g]], Budget(iterations=20), 10, [np.random.default_rng(1)])
    assert g.stats["applied"] == 20
    assert g.stats["mu_sum"] <= 20 * 0.05 + 1e-12
    assert g.stats["chi_last"] == pytest.approx(0.0)  # t = T


def test_infinite_fitness_rows_are_the_highest_risk():
    g = RiskGuidance(RiskGuidanceParams(high_risk_ratio=0.25))
    ctx, st = make_state(_sphere(), 8, X=_clustered(), strategies=[g])
    st.fitness.base[[2, 3]] = np.inf  # as the framework writes: through the read-only view's base
    x_h = g.high_risk_centre(st, "fitness")
    np.testing.assert_allclose(x_h, st.X[[2, 3]].mean(axis=0))
    centre = g.guidance_centre(st, ctx, st.best_x.copy())
    assert np.all(np.isfinite(centre))


def test_tiny_separation_keeps_the_original_guidance():
    g = RiskGuidance(RiskGuidanceParams())
    X = np.tile([[3.0, -4.0]], (8, 1))
    ctx, st = make_state(_sphere(), 8, X=X, strategies=[g])
    original = st.best_x.copy()
    np.testing.assert_array_equal(g.guidance_centre(st, ctx, original.copy()), original)
    guides = np.ones_like(X)
    np.testing.assert_array_equal(g.guidance_points(st, ctx, guides), guides)
    assert g.stats["skipped_close"] == 1


@pytest.mark.parametrize("field,value", [("high_risk_ratio", 1.0), ("fusion_max", 1.5), ("w_dir", -0.1)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValidationError, match=field):
        RiskGuidanceParams(**{field: value})


def test_risk_guidance_costs_no_evaluations_and_is_deterministic():
    def run(seed):
        opt = TJO(TJOParams())
        g = RiskGuidance(RiskGuidanceParams())
        return run_search(BlockSphere(BlockSphere.Params(blocks=4)), [opt], [[g]], Budget(iterations=15), 12,
                          [np.random.default_rng(seed)])

    a, b, c = run(4), run(4), run(5)
    assert a.evaluations == 12 + 15 * 12  # guidance moves the centre, it evaluates nothing
    np.testing.assert_array_equal(a.agents[0].history, b.agents[0].history)
    assert a.agents[0].fitness != c.agents[0].fitness


def test_with_w_dir_zero_tjo_plus_guidance_is_tjo_exactly():
    """G acts only through its correction term (replace_centre = false): at w_dir = 0 a
    TJO+G run is bit-identical to a TJO run.  So switching the term off says nothing
    about G's strength; its sensitivity sweep over w_dir does (docs/strategies.md)."""
    from _offshore_util import scenario

    problem = scenario()

    def run(strategies):
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(5).spawn(problem.n_agents)]
        opts = [TJO(TJOParams()) for _ in range(problem.n_agents)]
        return run_search(problem, opts, [list(strategies()) for _ in range(problem.n_agents)],
                          Budget(iterations=8), 20, rngs)

    plain = run(lambda: [])
    off = run(lambda: [RiskGuidance(RiskGuidanceParams(w_dir=0.0))])
    on = run(lambda: [RiskGuidance(RiskGuidanceParams())])
    assert [a.best_x.tolist() for a in off.agents] == [a.best_x.tolist() for a in plain.agents]
    assert [a.fitness for a in off.agents] == [a.fitness for a in plain.agents]
    assert [a.best_x.tolist() for a in on.agents] != [a.best_x.tolist() for a in plain.agents]
