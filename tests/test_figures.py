"""Every figure function draws a non-empty figure from a small stored result set."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mtjo_bench.framework import stats
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.plugins.reporters import figures as F
from mtjo_bench.plugins.reporters.paths import distance_series

from _figure_util import laid_out

HOST = get_host()

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    raw = {"name": "figs", "runs": 4, "seed": 7, "population": 10, "budget": {"iterations": 8},
           "problems": [{"name": "sphere", "params": {"dim": 4}}],
           "algorithms": [{"label": "TJO", "optimizer": "tjo"},
                          {"label": "TJO text", "optimizer": "tjo", "params": {"schedule": "text"}},
                          {"label": "RS", "optimizer": "random_search"}]}
    out = tmp_path_factory.mktemp("figs")
    run_experiment(resolve_experiment(raw, host=HOST), out, executor=SerialExecutor(host=HOST))
    with ResultStore(out, create=False) as s:
        yield s.runs_frame(), s.history_frame()


def _check(fig, tmp_path: Path, name: str) -> None:
    drawn = [ax for ax in fig.axes if ax.get_visible() and (ax.lines or ax.collections or ax.patches or ax.texts)]
    assert drawn, f"{name}: nothing drawn"
    png, svg = F.save_figure(fig, tmp_path / name, svg=True)
    assert png.stat().st_size > 2000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.read_bytes()[25] == 3, "the PNG is stored with a palette (colour type 3)"
    assert "<svg" in svg.read_text(encoding="utf-8")[:2000]
    assert fig.axes, "save_figure leaves the figure as drawn"


def test_a_saved_figure_is_held_by_nothing(tmp_path):
    import gc
    import weakref

    from matplotlib.figure import Figure

    for layout in ("constrained", None):  # drawn directly, or through savefig with a tight box
        fig = Figure(layout=layout)
        fig.add_subplot().plot([1, 2, 3], [3, 1, 2])
        F.save_figure(fig, tmp_path / f"line_{layout}", svg=True)
        ref = weakref.ref(fig)
        del fig
        gc.collect()
        assert ref() is None, "something (a registry, a cache) still holds a saved figure"


def test_cost_boxplot(store, tmp_path):
    runs, _ = store
    _check(F.cost_boxplot(runs, "sphere"), tmp_path, "box")


def test_cost_boxplot_marks_infinite_runs(store, tmp_path):
    runs, _ = store
    runs = runs.copy()
    runs.loc[runs.index[0], "fitness"] = np.inf
    fig = F.cost_boxplot(runs)
    ticks = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert any("1 inf" in t for t in ticks)
    _check(fig, tmp_path, "box_inf")


def test_per_agent_boxes_count_an_infeasible_agent_as_its_rule_does(store):
    # under feasibility_first the per-agent panels drew infeasible agents' penalised costs as boxes
    # while the tables counted them infinite
    runs, _ = store
    two = pd.concat([runs.assign(agent=0, agent_name="A"), runs.assign(agent=1, agent_name="B")], ignore_index=True)
    two = two.assign(comparison="feasibility_first", feasible=True)
    bad = two.index[(two["agent"] == 1) & (two["label"] == "RS")][:3]
    two.loc[bad, "feasible"] = False  # finite fitness, infeasible
    fig = F.cost_boxplot(two)
    panels = {ax.get_title(): [t.get_text() for t in ax.get_xticklabels()] for ax in fig.axes if ax.get_visible()}
    desc = stats.describe_costs(two)
    for agent in ("A", "B", "total"):
        for lab, tick in zip(["TJO", "TJO text", "RS"], panels[agent]):
            n_inf = int(desc.loc[(desc["agent_name"] == agent) & (desc["label"] == lab), "infinite"].iloc[0])
            assert (f"({n_inf} inf)" in tick) == (n_inf > 0), (agent, lab, tick)
    assert "(3 inf)" in panels["B"][2] and "(3 inf)" in panels["total"][2]


@pytest.mark.parametrize("axis", ["iteration", "evaluations"])
def test_convergence_figure(store, tmp_path, axis):
    _, hist = store
    fig = F.convergence_figure(stats.convergence_bands(hist, axis=axis), axis)
    assert len(fig.axes[0].lines) == 3
    _check(fig, tmp_path, f"conv_{axis}")


def test_a_convergence_figure_without_a_finite_median_says_why(store, tmp_path):
    # it was an empty axis with a dummy range
    _, hist = store
    bands = stats.convergence_bands(hist)
    bands.loc[bands["label"] == "RS", "median"] = np.inf
    ax = F.convergence_figure(bands).axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["TJO", "TJO text", "RS (median infinite throughout)"] and not ax.texts
    bands["median"] = np.inf
    fig = F.convergence_figure(bands)
    assert [t.get_text().startswith("no finite median") for t in fig.axes[0].texts] == [True]
    lo, hi = fig.axes[0].get_xlim()  # the iterations, not a dummy range around 0
    assert lo <= bands["x"].min() and hi >= bands["x"].max() and hi - lo <= 1.2 * (bands["x"].max() - bands["x"].min())
    bands[["lo", "hi"]] = np.inf  # nothing finite at all: the axis still spans the iterations
    assert F.convergence_figure(bands).axes[0].get_xlim() == (bands["x"].min(), bands["x"].max())
    _check(fig, tmp_path, "conv_inf")


def test_ablation_figure(store, tmp_path):
    runs, _ = store
    fig = F.ablation_figure(stats.run_totals(runs))
    assert len(fig.axes) == 2 and len(fig.axes[1].patches) == 3
    _check(fig, tmp_path, "ablation")


def test_sensitivity_figure(tmp_path):
    import pandas as pd

    t = pd.DataFrame({"parameter": ["a", "a", "b", "b", "b"], "setting": ["0.1", "0.2", "x", "y", "z"],
                      "mean": [1.0, 2.0, 3.0, 2.5, 2.0], "std": [0.1, 0.2, np.nan, 0.3, 0.1],
                      "base": [True, False, False, True, False]})
    fig = F.sensitivity_figure(t)
    assert len(fig.axes) == 2
    # the undefined std (one finite run) has no bar; it was drawn as a bar of zero height
    bars = [len(seg) for seg in fig.axes[1].collections[0].get_segments()]
    assert bars == [0, 2, 2], bars
    _check(fig, tmp_path, "sens")


def test_rank_figure(store, tmp_path):
    runs, _ = store
    fr = stats.friedman_test(stats.run_totals(runs))
    _check(F.rank_figure(fr), tmp_path, "ranks")


@pytest.fixture(scope="module")
def offshore():
    host = get_host()
    if "offshore_uav" not in host.problems:
        pytest.skip("offshore_uav problem plugin not installed")
    cls = host.problems.get("offshore_uav").obj
    params = cls.resolve_params({"environment": "env/scenario1.toml", "fleet": "fleet/two_uav.toml"}, SCENARIOS)
    problem = cls.from_params(params)
    rng = np.random.default_rng(3)
    paths = {}
    for lab in ("A", "B"):
        ps = []
        for i in range(problem.n_agents):
            lo, hi = problem.bounds(i)
            ps.append(problem.decode((lo + rng.random(lo.shape) * (hi - lo))[None, :], i)[0])
        paths[lab] = ps
    return problem, paths


def test_environment_figure(offshore, tmp_path):
    problem, _ = offshore
    fig = F.environment_figure(problem.environment, problem.fleet)
    assert len(fig.axes) >= 2
    _check(fig, tmp_path, "env")


def test_open_sea_and_calm_draw_without_warnings_or_broken_scales(tmp_path):
    import warnings

    from mtjo_bench.plugins.problems.offshore.environment import Environment

    env = Environment.from_spec({"extent": [[0, 60], [0, 60]],
                                 "zones": [{"centre": [30, 30, 0], "radius": 8, "risk": 14.7784}]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib's divide-by-zero of an all-zero quiver
        fig = F.environment_figure(env)
        _check(fig, tmp_path, "sea")
    terrain_ax, wind_ax, bars = fig.axes[0], fig.axes[1], fig.axes[2:]
    assert terrain_ax.get_title() == "open sea (no terrain) and restricted zones"
    assert len(bars) == 1 and bars[0].get_ylim() == (0.0, 1.0)  # terrain: 0 to 1 km, not a sliver round 0
    assert "risk 14.8" in [t.get_text().split("\n")[1] for t in terrain_ax.texts]
    assert wind_ax.get_title().endswith("calm") and "no wind" in wind_ax.texts[0].get_text()


@pytest.mark.parametrize("extent", [[[-12, 100], [0, 100]], [[0, 200], [0, 50]], [[0, 40], [0, 100]]])
def test_top_view_titles_and_legend_stay_inside_a_figure_of_any_view_shape(extent):
    # a wide view (a zone reaching past the map, say) had the layout push the titles out of the figure
    from mtjo_bench.plugins.problems.offshore.environment import Environment

    env = Environment.from_spec({"extent": extent})
    (x0, x1), (y0, y1) = extent
    paths = [np.array([[x0 + 2, y0 + 2, 1.0], [x1 - 2, y1 - 2, 1.0]])]
    for n in (1, 4, 6):
        fig = F.top_view_figure(env, {f"A{k}": paths for k in range(n)})
        r = laid_out(fig)
        for ax in [ax for ax in fig.axes if ax.get_visible()]:
            box = ax.title.get_window_extent(r)
            assert 0 <= box.y0 and box.y1 <= fig.bbox.height + 0.5, (extent, n, box, fig.bbox)
            (a0, a1), (b0, b1) = ax.get_xlim(), ax.get_ylim()  # the map and a margin round it
            assert a0 < x0 < x1 < a1 and b0 < y0 < y1 < b1 and a1 - a0 < 1.1 * (x1 - x0)
        assert fig.legends[0].get_window_extent(r).y0 >= 0


def test_a_strait_is_drawn_not_to_scale_and_says_so_and_a_square_sea_to_scale():
    # a 500 x 20 km strait at equal scale was a 0.2 in strip in each top-view panel and the environment figure
    from mtjo_bench.plugins.problems.offshore.environment import Environment

    for extent, scaled in (([[0, 500], [0, 20]], False), ([[0, 100], [0, 100]], True), ([[0, 100], [0, 30]], True)):
        env = Environment.from_spec({"extent": extent})
        (x0, x1), (y0, y1) = extent
        paths = {"A": [np.array([[x0 + 2, y0 + 2, 1.0], [x1 - 2, y1 - 2, 1.0]])]}
        for fig in (F.top_view_figure(env, paths), F.environment_figure(env)):
            maps = [ax for ax in fig.axes if ax.get_visible() and ax.get_xlabel().startswith("x")]
            assert maps and all((ax.get_aspect() == 1.0) == scaled for ax in maps), (extent, [ax.get_aspect() for ax in maps])
            assert all(ax.get_title().endswith("(axes not to scale)") != scaled for ax in maps)


def test_labels_of_concentric_zones_do_not_print_over_each_other():
    from mtjo_bench.plugins.problems.offshore.environment import Environment

    env = Environment.from_spec({"extent": [[0, 100], [0, 100]], "zones": [
        {"centre": [45, 20, 0], "radius": 3, "risk": 7}, {"centre": [45, 20, 0], "radius": 2, "risk": 20},
        {"centre": [80, 80, 0], "radius": 5, "risk": 1}]})
    fig = F.environment_figure(env)
    spots = [t.get_position() for t in fig.axes[0].texts if t.get_text().startswith("R")]
    assert len(spots) == 3 and spots[2] == (80.0, 80.0)  # a label alone stays at its centre
    assert spots[0] == (45.0, 20.0) and spots[1][0] == 45.0 and spots[1][1] > 20.0 + 0.05 * 100


def test_the_environment_figure_of_an_open_sea_without_zones_says_so():
    from mtjo_bench.plugins.problems.offshore.environment import Environment

    fig = F.environment_figure(Environment.from_spec({"extent": [[0, 60], [0, 60]]}))
    assert fig.axes[0].get_title() == "open sea (no terrain), no restricted zone"


def test_paths_3d_and_top_view(offshore, tmp_path):
    problem, paths = offshore
    _check(F.paths_3d_figure(problem.environment, paths, problem.fleet), tmp_path, "p3d")
    fig = F.top_view_figure(problem.environment, paths, problem.fleet)
    assert len(fig.axes[0].lines) >= 2 * len(problem.fleet)  # paths, starts, goals
    _check(fig, tmp_path, "top")


def test_distance_figure(offshore, tmp_path):
    problem, paths = offshore
    names = problem.agent_names()
    series = {lab: distance_series(ps, names, 1.7) for lab, ps in paths.items()}
    (t, d), = series["A"].values()
    assert t[-1] == pytest.approx(1.7) and d == pytest.approx(np.linalg.norm(paths["A"][0] - paths["A"][1], axis=-1))
    fig = F.distance_figure(series, problem.fleet.pair_limits(0, 1))
    assert [ln.get_ydata()[0] for ln in fig.axes[0].lines[1:3]] == pytest.approx(list(problem.fleet.pair_limits(0, 1)))
    # every panel shows the same pair and limits: one legend for the figure, none per panel
    assert len(series) > 1 and [ax.get_legend() for ax in fig.axes if ax.get_visible()] == [None] * len(series)
    lo, hi = problem.fleet.pair_limits(0, 1)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [*series["A"], f"safety {lo:g} km",
                                                                   f"communication {hi:g} km"]
    _check(fig, tmp_path, "dist")


def test_distance_panels_keep_their_own_legends_when_they_differ(offshore):
    problem, paths = offshore
    names = problem.agent_names()
    series = {lab: distance_series(ps, names, 1.7) for lab, ps in paths.items()}
    other = {"A": series["A"], "B": {"UAV-X-UAV-Y": next(iter(series["B"].values()))}}  # another pair's name
    fig = F.distance_figure(other, (3.0, 40.0))
    assert fig.legends == []
    assert [[t.get_text() for t in ax.get_legend().get_texts()][0] for ax in fig.axes[:2]] == [*series["A"],
                                                                                               "UAV-X-UAV-Y"]
    fig = F.distance_figure({"one": series["A"]}, (3.0, 40.0))  # a single panel: its own legend
    assert fig.legends == [] and fig.axes[0].get_legend() is not None


@pytest.mark.parametrize("lo, hi, expected", [
    (150.0, 3000.0, [200, 300, 500, 1000, 2000, 3000]),  # 1, 2, 3, 5 of each decade
    (15.0, 9000.0, [20, 50, 100, 200, 500, 1000, 2000, 5000]),  # 1, 2, 3, 5 would give 11: 1, 2, 5
    (0.9, 1.1e5, [1, 10, 100, 1000, 10000, 100000]),  # the decades
    (2e-3, 5e12, [0.01, 1, 100, 1e4, 1e6, 1e8, 1e10, 1e12]),  # every other decade: at most 8
    (1e-300, 1e300, [10.0 ** e for e in range(-228, 229, 76)]),  # every 76th decade: 7 (every 75th: 9)
])
def test_log_ticks_are_few_round_values_within_the_range(lo, hi, expected):
    ticks = F.log_ticks(lo, hi)
    assert ticks == pytest.approx(expected, rel=1e-12)
    assert all(lo <= t <= hi for t in ticks) and len(ticks) <= F.MAX_LOG_TICKS


def test_log_ticks_of_a_narrow_range_are_evenly_spaced():
    ticks = F.log_ticks(380.0, 420.0)
    assert len(ticks) >= 2 and all(380 <= t <= 420 for t in ticks)
    assert np.allclose(np.diff(ticks), ticks[1] - ticks[0])
    assert F.log_ticks(0.0, 5.0) == [] and F.log_ticks(3.0, 2.0) == [] and F.log_ticks(1.0, np.inf) == []


def test_log_axes_have_plain_labels_and_no_minor_ticks(store, tmp_path):
    runs, history = store
    bands = stats.convergence_bands(history, axis="iteration")
    for fig in (F.cost_boxplot(runs.assign(fitness=np.geomspace(1.0, 5e3, len(runs)))),
                F.convergence_figure(bands, log=True)):
        log_axes = [ax for ax in fig.axes if ax.get_visible() and ax.get_yscale() == "log"]
        assert log_axes, "no log axis drawn"
        for ax in log_axes:
            lo, hi = ax.get_ylim()
            assert list(ax.get_yticks()) == F.log_ticks(lo, hi) and ax.yaxis.get_minorticklocs().size == 0
            labels = [t.get_text() for t in ax.get_yticklabels()]
            assert labels and all(lab and "$" not in lab for lab in labels), labels


def test_boxes_show_what_matplotlibs_boxplot_shows():
    from matplotlib.figure import Figure

    rng = np.random.default_rng(4)
    samples = [rng.lognormal(5.0, 1.0, n) for n in (30, 7, 2)] + [np.array([3.0, 3.0, 3.0, 40.0])]
    pos = [1, 2, 4, 5]
    ref = Figure().subplots().boxplot(samples, positions=pos, widths=0.6, showmeans=True)
    ax = Figure().subplots()
    F._boxes(ax, samples, pos)
    outline, medians = ax.collections[0].get_segments(), ax.collections[1].get_segments()
    boxes, rest = outline[0::5], [s for i, s in enumerate(outline) if i % 5]
    for k in range(len(samples)):
        np.testing.assert_allclose(boxes[k], np.c_[ref["boxes"][k].get_xdata(), ref["boxes"][k].get_ydata()])
        np.testing.assert_allclose(medians[k], np.c_[ref["medians"][k].get_xdata(), ref["medians"][k].get_ydata()])
        for j, line in enumerate(ref["whiskers"][2 * k: 2 * k + 2] + ref["caps"][2 * k: 2 * k + 2]):
            np.testing.assert_allclose(rest[4 * k + j], np.c_[line.get_xdata(), line.get_ydata()])
    fliers, means = ax.lines
    want = np.concatenate([np.c_[f.get_xdata(), f.get_ydata()] for f in ref["fliers"]])
    np.testing.assert_allclose(np.c_[fliers.get_xdata(), fliers.get_ydata()], want)
    np.testing.assert_allclose(np.c_[means.get_xdata(), means.get_ydata()],
                               np.concatenate([np.c_[m.get_xdata(), m.get_ydata()] for m in ref["means"]]))
    lo, hi = ax.get_ylim()
    assert lo < min(s.min() for s in samples) and hi > max(s.max() for s in samples)


def test_a_sensitivity_figure_of_long_grid_settings_keeps_its_panels_readable():
    import pandas as pd

    rows = [{"parameter": "strategies.gqi.stall_trigger", "setting": str(v), "mean": 10.0 + v, "std": 1.0,
             "base": v == 3} for v in (2, 3, 5)]
    rows += [{"parameter": "grid: strategies.gqi.stall_trigger, strategies.geometric_mutation.individual_fraction",
              "setting": f"strategies.gqi.stall_trigger={a},strategies.geometric_mutation.individual_fraction={b}",
              "mean": 10.0 + a * b, "std": 1.0, "base": False} for a in (2, 5) for b in (0.1, 0.3)]
    fig = F.sensitivity_figure(pd.DataFrame(rows))
    r = laid_out(fig)
    for ax in [ax for ax in fig.axes if ax.get_visible()]:
        box = ax.get_window_extent(r)
        assert box.height > 1.5 * fig.dpi, box  # not squashed by the other panel's long ticks
        title = ax.title.get_window_extent(r)
        assert title.y1 <= fig.bbox.height + 0.5
        for t in ax.get_xticklabels():
            e = t.get_window_extent(r)
            assert e.y0 >= -0.5 and e.x0 >= -0.5 and e.x1 <= fig.bbox.width + 0.5, (t.get_text(), e)


def test_a_grid_sweep_panel_joins_no_settings_with_a_line():
    # the combinations of a grid were joined as if they lay on an ordered axis
    t = pd.DataFrame({"parameter": ["a", "a", "grid: b, c", "grid: b, c"], "setting": ["0.1", "0.2", "b=1,c=2", "b=2,c=1"],
                      "mean": [1.0, 2.0, 3.0, 2.5], "std": [0.1, 0.2, 0.3, 0.1], "base": [True, False, False, True]})
    fig = F.sensitivity_figure(t)
    styles = {ax.get_title(): ax.lines[0].get_linestyle() for ax in fig.axes if ax.get_visible() and ax.lines}
    assert styles["a"] == "-" and styles["grid: b, c"] == "None", styles


def test_sensitivity_and_ablation_bars_count_the_infinite_runs_they_leave_out():
    # the means of 1 finite run of 5 read as a setting's mean; all-infinite settings were blank ticks
    t = pd.DataFrame({"parameter": ["a", "a", "a"], "setting": ["0.1", "0.2", "0.3"], "mean": [1.0, 2.0, np.nan],
                      "std": [0.1, np.nan, np.nan], "infinite": [0, 4, 5], "failed": [0, 0, 1],
                      "base": [True, False, False]})
    fig = F.sensitivity_figure(t)
    assert [x.get_text() for x in fig.axes[0].get_xticklabels()] == ["0.1", "0.2\n(4 inf)", "0.3\n(5 inf)\n(1 failed)"]
    totals = pd.DataFrame({"label": ["A"] * 3 + ["B"] * 3, "total": [1.0, 2.0, 3.0, np.inf, 2.0, np.inf],
                           "run": [0, 1, 2] * 2, "position": [0] * 3 + [1] * 3})
    fig = F.ablation_figure(totals, ["A", "B"])
    for ax in fig.axes:  # the boxplot and the bars alike
        assert [x.get_text() for x in ax.get_xticklabels()] == ["A", "B\n(2 inf)"]
