"""Figures for big fleets: fleet names, each pair's own limits, readable distances, box grid, palette."""

from __future__ import annotations

import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
import pytest

from mtjo_bench.plugins.problems.offshore import OffshoreUAV
from mtjo_bench.plugins.problems.offshore.generator import generate_instance
from mtjo_bench.plugins.reporters import figures as F
from mtjo_bench.plugins.reporters.paths import distance_series

from _figure_util import laid_out


def _fleet_problem(uavs: int, rename: bool = True, limits=None):
    inst = generate_instance({"uavs": uavs, "seed": 5})
    fleet = {"uavs": [dict(u) for u in inst.fleet["uavs"]]}
    for i, u in enumerate(fleet["uavs"]):
        if rename:
            u["name"] = f"Kestrel {chr(65 + i)}"
        if limits is not None:
            u["distance"] = list(limits[i])
    p = OffshoreUAV.from_params(OffshoreUAV.resolve_params({"environment": inst.environment, "fleet": fleet}))
    team = [np.asarray(c["x"], float) for c in inst.certificate["paths"]]
    paths = [p.decode(x[None], i)[0] for i, x in enumerate(team)]
    return p, paths


def test_palette_has_at_least_12_distinguishable_colours():
    rgb = np.array([mcolors.to_rgb(c) for c in F._COLOURS])
    assert len(set(F._COLOURS)) >= 12
    d = np.linalg.norm(rgb[:, None] - rgb[None], axis=-1)
    assert d[np.triu_indices(len(rgb), 1)].min() > 0.15


@pytest.mark.parametrize("figure", [F.paths_3d_figure, F.top_view_figure])
def test_path_legends_use_fleet_names(figure):
    p, paths = _fleet_problem(3)
    fig = figure(p.environment, {"A": paths}, p.fleet)
    # below the panels for any fleet: inside one it covered zones and their labels
    assert fig.axes[0].get_legend() is None
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["Kestrel A", "Kestrel B", "Kestrel C"]


def test_a_top_view_shows_the_terrain_wherever_it_draws_a_zone_or_a_path():
    # a zone off the map was drawn over a blank strip: the terrain grid covered the map extent only
    p, paths = _fleet_problem(3)
    (x0, x1), (y0, y1) = p.environment.extent
    moved = [q - np.array([x1 - x0, 0.0, 0.0]) * 0.3 for q in paths]  # a third of the paths west of the map
    X, _, _ = F._grid(p.environment, 10, p.fleet, {"A": moved})
    west = min(float(q[:, 0].min()) for q in moved)
    assert X.min() <= west and X.max() >= x1
    fig = F.top_view_figure(p.environment, {"A": moved}, p.fleet)
    assert fig.axes[0].get_xlim()[0] <= west


def test_twelve_uav_legend_goes_below_the_panels():
    p, paths = _fleet_problem(12)
    fig = F.top_view_figure(p.environment, {"A": paths, "B": paths}, p.fleet)
    assert fig.axes[0].get_legend() is None
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == [f"Kestrel {chr(65 + i)}" for i in range(12)]
    assert len({ln.get_color() for ln in fig.axes[0].lines if ln.get_label().startswith("Kestrel")}) == 12


def test_each_pair_is_drawn_with_its_own_limits():
    p, paths = _fleet_problem(3, limits=[(3, 40), (3, 50), (4, 45)])
    names = p.agent_names()
    lim = {f"{names[i]}-{names[j]}": p.fleet.pair_limits(i, j) for i in range(3) for j in range(i + 1, 3)}
    assert len(set(lim.values())) == 3
    fig = F.distance_figure({"A": distance_series(paths, names, 1.5)}, lim)
    hlines = {ln.get_label(): ln.get_ydata()[0] for ln in fig.axes[0].lines if ln.get_label().endswith(" km")}
    for pair, (lo, hi) in lim.items():
        assert hlines[f"{pair} safety {lo:g} km"] == lo
        assert hlines[f"{pair} communication {hi:g} km"] == hi


def test_distance_figure_at_twelve_uavs_names_the_binding_pairs():
    p, paths = _fleet_problem(12)
    names = p.agent_names()
    series = distance_series(paths, names, 1.5)
    assert len(series) == 66
    lim = {f"{names[i]}-{names[j]}": p.fleet.pair_limits(i, j) for i in range(12) for j in range(i + 1, 12)}
    fig = F.distance_figure({"A": series}, lim)
    ax = fig.axes[0]
    assert len(ax.lines) == 4  # closest, farthest, two limits: not 66 curves
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    D = np.array([d for _, d in series.values()])
    closest = list(series)[int(np.unravel_index(D.argmin(), D.shape)[0])]
    farthest = list(series)[int(np.unravel_index(D.argmax(), D.shape)[0])]
    assert f"binding: {closest}, {D.min():.2f} km" in legend[0]
    assert f"binding: {farthest}, {D.max():.2f} km" in legend[1]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), D.min(0))
    # the legend's long labels sit below the panel, never over the curves
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # lays the figure out
    renderer = canvas.get_renderer()
    box = ax.get_legend().get_window_extent(renderer)
    assert box.y1 <= ax.get_window_extent(renderer).y0, (box, ax.get_window_extent(renderer))


def test_the_envelope_of_pairs_with_their_own_limits_is_labelled_as_margins():
    lims = [(3, 40), (3, 50), (4, 45), (2, 60), (3, 40)]
    p, paths = _fleet_problem(5, limits=lims)
    names = p.agent_names()
    series = distance_series(paths, names, 1.5)
    lim = {f"{names[i]}-{names[j]}": p.fleet.pair_limits(i, j) for i in range(5) for j in range(i + 1, 5)}
    assert len(series) == 10 and len(set(lim.values())) > 1
    ax = F.distance_figure({"A": series}, lim).axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    margin = np.array([series[k][1] - lim[k][0] for k in series])  # distance minus the pair's safety distance
    binding = list(series)[int(np.unravel_index(margin.argmin(), margin.shape)[0])]
    assert legend[0] == f"safety margin, smallest of 10 pairs (binding: {binding}, {margin.min():.2f} km)", legend
    assert legend[1].startswith("communication margin, smallest (binding: "), legend
    assert ax.get_ylabel() == "margin to the pair's limit (km)"


def test_boxplots_wrap_at_four_per_row_with_one_axis_rule():
    rng = np.random.default_rng(0)
    rows = []
    for lab in ("MTJO", "TJO", "PSO"):
        for r in range(5):
            for a in range(12):
                f = rng.uniform(100, 120) * (50 if (lab == "PSO" and a == 3) else 1)
                rows.append({"label": lab, "position": ("MTJO", "TJO", "PSO").index(lab), "run": r, "agent": a,
                             "agent_name": f"UAV-{a + 1}", "fitness": f, "status": "ok", "experiment": "e",
                             "problem": "p", "feasible": True, "total_evaluations": 10, "wall_time": 1.0})
    fig = F.cost_boxplot(pd.DataFrame(rows))
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 13  # 12 UAVs and the total
    xs = sorted({round(ax.get_position().x0, 3) for ax in shown})
    assert len(xs) == 4  # at most four panels per row
    assert {ax.get_yscale() for ax in shown} == {"log"}  # one rule: the outlier panel decides for all
    w, h = fig.get_size_inches()
    assert w / h < 2.0  # a grid, not one long row


def test_more_uavs_than_colours_are_told_apart_by_their_line_style():
    p, paths = _fleet_problem(16)
    fig = F.top_view_figure(p.environment, {"A": paths}, p.fleet)
    lines = {ln.get_label(): ln for ln in fig.axes[0].lines if ln.get_label().startswith("Kestrel")}
    assert len(lines) == 16
    styles = {(ln.get_color(), ln.get_linestyle()) for ln in lines.values()}
    assert len(styles) == 16  # the 15th and 16th reuse colours 1 and 2, dashed
    assert lines["Kestrel A"].get_linestyle() == "-" and lines["Kestrel O"].get_linestyle() == "--"


def test_boxplots_of_long_sweep_labels_keep_their_panels_and_separate_ticks():

    labels = [f"PSO[params.c1={a},params.c2={b}]" for a in (1.0, 1.5, 2.0) for b in (1.0, 2.0)] + ["PSO"]
    rng = np.random.default_rng(1)
    rows = [{"label": lab, "position": i, "run": r, "agent": a, "agent_name": f"UAV-{a + 1}",
             "fitness": rng.uniform(100, 120), "status": "ok", "experiment": "e", "problem": "p", "feasible": True,
             "total_evaluations": 10, "wall_time": 1.0}
            for i, lab in enumerate(labels) for r in range(4) for a in range(2)]
    fig = F.cost_boxplot(pd.DataFrame(rows))
    renderer = laid_out(fig)
    for ax in [ax for ax in fig.axes if ax.get_visible()]:
        box = ax.get_window_extent(renderer)
        assert box.height > 0.4 * fig.dpi * 4.2 and box.width > 0.8 * fig.dpi * 3.6, box  # not a thumbnail
        ticks = [t.get_window_extent(renderer) for t in ax.get_xticklabels()]
        assert len(ticks) == len(labels)
        assert all(a.x1 <= b.x0 + 1 for a, b in zip(ticks, ticks[1:])), [(t.x0, t.x1) for t in ticks]


def test_a_communication_limit_far_above_the_distances_does_not_flatten_them():
    t = np.linspace(0, 1, 20)
    series = {"A": {"U1-U2": (t, 5 + 10 * t), "U1-U3": (t, 8 + 5 * t)}}
    ax = F.distance_figure(series, (3.0, 1000.0)).axes[0]
    assert ax.get_ylim()[1] < 20  # the curves reach 15 km: not an axis to 1000
    legend = [x.get_text() for x in ax.get_legend().get_texts()] if ax.get_legend() else \
        [x.get_text() for x in ax.figure.legends[0].get_texts()]
    assert "communication 1000 km (above the axis)" in legend and "safety 3 km" in legend, legend
    near = F.distance_figure(series, (3.0, 40.0)).axes[0]
    assert near.get_ylim()[1] >= 40  # a limit near the curves stays in view
