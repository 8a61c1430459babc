"""Figures of a results folder: each a function of data returning a matplotlib Figure.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, so no
global figure registry, no GUI backend and no "too many open figures" warning);
:func:`save_figure` writes a palette PNG (and, on request, SVG) with the Agg renderer.
Infinite costs are never drawn as numbers: boxplots show the finite runs and name the
count of infinite ones in the axis label.
"""

from __future__ import annotations

import hashlib
import io
import math
import multiprocessing
import os
import pickle
import warnings
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import matplotlib
import numpy as np
import pandas as pd
from matplotlib import ticker
from matplotlib.figure import Figure

from mtjo_bench.framework.stats import FriedmanResult, finite_mean_std, ranked_fitness, run_totals

__all__ = [
    "FigureQueue", "save_figure", "cost_boxplot", "convergence_figure", "ablation_figure", "sensitivity_figure",
    "rank_figure", "environment_figure", "paths_3d_figure", "top_view_figure", "distance_figure",
]

#: 14 qualitative colours, distinguishable side by side (fleets of 12 and more UAVs):
#: the ten of matplotlib's tab10 and four dark ones that stand apart from them
_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
            "#7f7f7f", "#bcbd22", "#000075", "#469990", "#800000", "#f032e6"]
#: colours of a saved PNG's palette
PALETTE = 64
#: at most this many labelled ticks on a log axis (:func:`log_ticks`)
MAX_LOG_TICKS = 8
#: panels per row of every panel grid
MAX_COLUMNS = 4
#: above this many UAV pairs the distance figure draws the closest and the farthest pair
#: at every instant (with the binding pairs named) instead of one curve per pair
MAX_PAIR_CURVES = 6


def _colour(i: int) -> str:
    return _COLOURS[i % len(_COLOURS)]


def _dashes(i: int) -> str:
    """The line style of series ``i``: solid for the first round of :data:`_COLOURS`, then
    dashed, dotted and dash-dotted, so a fleet of more than 14 UAVs (or as many curves)
    never draws two series alike."""
    return ("-", "--", ":", "-.")[(i // len(_COLOURS)) % 4]


def save_figure(fig: Figure, stem: str | Path, dpi: int = 90, svg: bool = False) -> list[Path]:
    """Write ``stem.png`` (and ``stem.svg`` with ``svg``).

    The PNG is stored with a :data:`PALETTE`-colour palette (fast octree, no dithering) at
    zlib's default level: plots have few colours, and this makes the file three to four
    times smaller than 24-bit PNG; terrain colour maps show slight banding.  (Median cut
    with zlib's best level took a sixth of a report's drawing time, and its files were 7 %
    larger.)  Files are byte-identical for identical figures: no dates,
    fixed SVG element ids.  Returns the paths written.  The figure is left as drawn:
    nothing else holds it once the caller lets it go (no pyplot), and clearing it took
    6 % of a report's drawing time.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = [stem.with_suffix(".png")]
    tight = None if fig.get_layout_engine() is not None else "tight"  # a laid-out figure fills its canvas
    if tight is None:
        # the pixels straight from the renderer: no PNG written by matplotlib and read back
        fig.set_dpi(dpi)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        with Image.new("RGB", rgba.size, "white") as im:
            im.paste(rgba, mask=rgba.getchannel("A"))
            pal = im.quantize(PALETTE, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    else:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches=tight, metadata={"Software": None})
        buf.seek(0)
        with Image.open(buf) as im:
            pal = im.convert("RGB").quantize(PALETTE, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    pal.save(out[0], format="PNG", compress_level=6)
    if svg:
        out.append(stem.with_suffix(".svg"))
        with matplotlib.rc_context({"svg.hashsalt": stem.name}):
            fig.savefig(out[1], bbox_inches=tight, metadata={"Date": None})
    return out


class FigureQueue:
    """The figures of one report: queued, drawn once each, then drawn all together.

    :meth:`add` records a builder (a function of data returning a
    :class:`~matplotlib.figure.Figure`) with its arguments and returns the files the
    figure will have.  A figure whose builder and arguments equal an earlier one's (the
    same environment shown in several experiments, say) is not drawn again: :meth:`add`
    returns the earlier files.  :meth:`draw` builds and saves every queued figure; with
    ``jobs > 1`` and a platform that can fork, in that many processes (each figure is
    built and saved in one process, so the files are byte-identical to a serial
    drawing).

    ``background=True`` (with ``jobs > 1``) starts drawing while the report is still
    being computed: once :data:`MIN_PARALLEL` figures are queued, a pool of ``jobs``
    forked processes is started and every figure whose builder and arguments can be
    pickled is sent to it as it is queued, so the figures are drawn alongside the
    statistics instead of after them.  The drawing processes run at a lower priority
    (:data:`BACKGROUND_NICENESS`): the statistics are the longer chain, and on a machine
    with as many cores as drawing processes they would otherwise get two thirds of a
    core.  :meth:`draw` then draws what is left (figures
    that cannot be pickled, in this process) and waits for the pool,
    raising the first failing figure's own error.  Call :meth:`close` if the report is
    abandoned before :meth:`draw`.
    """

    #: fewer figures than this are drawn in this process: starting processes would cost more
    #: (forking two drawing processes costs less than drawing four figures one after another)
    MIN_PARALLEL = 4

    def __init__(self, svg: bool = False, *, jobs: int = 1, background: bool = False) -> None:
        self.svg = svg
        self.tasks: list[tuple[Path, Callable[..., Figure], tuple, dict]] = []
        self._seen: dict[str, list[Path]] = {}
        self._background = bool(background) and int(jobs) > 1 and "fork" in multiprocessing.get_all_start_methods()
        self._jobs = int(jobs)
        self._pool: Any = None
        self._sent: list[Any] = []  # AsyncResults of the figures sent to the pool, in queue order

    def add(self, stem: str | Path, builder: Callable[..., Figure], *args: Any, **kwargs: Any) -> list[Path]:
        stem = Path(stem)
        try:
            key = hashlib.sha256(pickle.dumps((builder.__module__, builder.__qualname__, args,
                                               sorted(kwargs.items())), protocol=5)).hexdigest()
        except (pickle.PicklingError, TypeError, AttributeError):
            key = None  # arguments that cannot be pickled are never recognised as repeats
        if key is not None and key in self._seen:
            return self._seen[key]
        files = [stem.with_suffix(".png")] + ([stem.with_suffix(".svg")] if self.svg else [])
        self.tasks.append((stem, builder, args, kwargs))
        if key is not None:
            self._seen[key] = files
        if self._background and len(self.tasks) + len(self._sent) >= self.MIN_PARALLEL:
            self._send()
        return files

    def _send(self) -> None:
        """Start the pool if it is not running and hand it every picklable queued figure."""
        if self._pool is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # fork with BLAS threads: see draw
                self._pool = multiprocessing.get_context("fork").Pool(self._jobs, initializer=_lower_priority)
        kept = []
        for task in self.tasks:
            try:
                payload = pickle.dumps((task, self.svg), protocol=5)
            except (pickle.PicklingError, TypeError, AttributeError):
                kept.append(task)  # a local builder, say: drawn by draw() in this process
                continue
            self._sent.append(self._pool.apply_async(_draw_pickled, (payload,)))
        self.tasks = kept

    def close(self) -> None:
        """Stop the background pool without waiting for its figures (a report that failed)."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None
        self._sent = []

    def __len__(self) -> int:
        return len(self.tasks)

    def draw(self, jobs: int = 1) -> None:
        """Build and save every queued figure (in ``jobs`` processes where that pays); empties the queue."""
        try:
            # with a background pool running, what is left could not be pickled (rare): drawn here
            self._draw_left(1 if self._pool is not None else jobs)
            for res in self._sent:  # the background pool's figures: the first failure is raised
                res.get()
            if self._pool is not None:
                self._pool.close()
                self._pool.join()
                self._pool = None
        finally:
            self.close()

    def _draw_left(self, jobs: int) -> None:
        global _QUEUE
        tasks, self.tasks = self.tasks, []
        workers = min(int(jobs), len(tasks))
        if workers < 2 or len(tasks) < self.MIN_PARALLEL or "fork" not in multiprocessing.get_all_start_methods():
            for i in range(len(tasks)):
                _draw_task(tasks[i], self.svg)
            return
        _QUEUE = (tasks, self.svg)
        try:
            with warnings.catch_warnings():
                # Python >= 3.12 warns on fork in a multi-threaded process (BLAS worker
                # threads here); the children only draw with Agg and write their own files
                warnings.simplefilter("ignore", DeprecationWarning)
                with multiprocessing.get_context("fork").Pool(workers) as pool:
                    # one figure per task: their drawing times differ by 10x
                    pool.map(_draw_queued, range(len(tasks)), chunksize=1)
        finally:
            _QUEUE = None


#: added to the niceness of the background drawing processes
BACKGROUND_NICENESS = 10


def _lower_priority() -> None:
    os.nice(BACKGROUND_NICENESS)


#: the queue being drawn, inherited by the forked drawing processes
_QUEUE: tuple[list, bool] | None = None


def _draw_task(task: tuple[Path, Callable[..., Figure], tuple, dict], svg: bool) -> None:
    stem, builder, args, kwargs = task
    save_figure(builder(*args, **kwargs), stem, svg=svg)


def _draw_pickled(payload: bytes) -> None:
    task, svg = pickle.loads(payload)
    _draw_task(task, svg)


def _draw_queued(i: int) -> None:
    assert _QUEUE is not None, "a drawing process without a queue"
    _draw_task(_QUEUE[0][i], _QUEUE[1])


def report_jobs(jobs: int | None) -> int:
    """Processes to draw a report's figures in: ``jobs``, or the cores this process may use."""
    if jobs is not None:
        return max(1, int(jobs))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def log_ticks(lo: float, hi: float, most: int = MAX_LOG_TICKS) -> list[float]:
    """Tick values of a log axis from ``lo`` to ``hi``: 1, 2, 3 and 5 of each decade, or
    fewer of them (1, 2, 5; 1, 3; the decades; every k-th decade) so that at most
    ``most`` fall in the range.  A range too narrow to hold two of them gets
    evenly spaced round values instead, as a linear axis would.
    """
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        return []
    e0, e1 = math.floor(math.log10(lo)), math.ceil(math.log10(hi))

    def within(values) -> list[float]:
        return [float(v) for v in values if lo <= v <= hi]

    for subs in ((1, 2, 3, 5), (1, 2, 5), (1, 3), (1,)):
        ticks = within(s * 10.0 ** e for e in range(e0, e1 + 1) for s in subs)
        if len(ticks) < 2 and subs == (1, 2, 3, 5):
            return within(ticker.MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi))
        if len(ticks) <= most:
            return ticks
    decades = [e for e in range(e0, e1 + 1) if lo <= 10.0 ** e <= hi]
    k = 2  # every k-th decade, the smallest k that leaves at most `most`
    while sum(e % k == 0 for e in decades) > most:
        k += 1
    return [10.0 ** e for e in decades if e % k == 0]


def _plain(value: float, _pos: object = None) -> str:
    return f"{value:g}"


def _log_y(ax) -> None:
    """A log y axis with a few plain-number ticks and no minor ticks (call it after plotting).

    Matplotlib's default log axis labels its ticks in mathtext and puts up to eight
    minor ticks in each decade; those took a third of the drawing time of a boxplot or
    a convergence figure.
    """
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(ticker.FixedLocator(log_ticks(*ax.get_ylim())))
    ax.yaxis.set_minor_locator(ticker.NullLocator())
    ax.yaxis.set_major_formatter(ticker.FuncFormatter(_plain))


def _labels_in_order(frame: pd.DataFrame) -> list[str]:
    return list(dict.fromkeys(frame.sort_values("position", kind="stable")["label"]))


def _log_rule(values: Sequence[np.ndarray]) -> bool:
    """One axis rule per figure: log when all finite values are positive and span > 4x."""
    fin = np.concatenate([np.asarray(v, float)[np.isfinite(v)] for v in values]) if len(values) else np.empty(0)
    return bool(fin.size and fin.min() > 0 and fin.max() / fin.min() > 4)


def _boxes(ax, samples: Sequence[np.ndarray], positions: Sequence[float], width: float = 0.6) -> None:
    """Box plots as matplotlib's ``boxplot(..., showmeans=True)`` draws them (its statistics,
    ``cbook.boxplot_stats`` with whiskers at 1.5 IQR; its default colours and markers),
    in four artists per panel instead of eight per box: ``boxplot`` builds every part of
    every box as a line of its own, which was a third of a boxplot figure's time.
    """
    from matplotlib import cbook
    from matplotlib.collections import LineCollection

    half, cap = width / 2, width / 4
    outline, medians = [], []
    fliers: list[tuple[float, float]] = []
    means: list[tuple[float, float]] = []
    for p, st in zip(positions, cbook.boxplot_stats(list(samples), whis=1.5)):
        q1, q3 = st["q1"], st["q3"]
        outline += [[(p - half, q1), (p + half, q1), (p + half, q3), (p - half, q3), (p - half, q1)],
                    [(p, q1), (p, st["whislo"])], [(p, q3), (p, st["whishi"])],
                    [(p - cap, st["whislo"]), (p + cap, st["whislo"])], [(p - cap, st["whishi"]), (p + cap, st["whishi"])]]
        medians.append([(p - half, st["med"]), (p + half, st["med"])])
        fliers += [(p, v) for v in st["fliers"]]
        means.append((p, st["mean"]))
    ax.add_collection(LineCollection(outline, colors="black", linewidths=1.0))
    ax.add_collection(LineCollection(medians, colors="C1", linewidths=1.0))
    if fliers:
        ax.plot(*zip(*fliers), ls="none", marker="o", mfc="none", mec="black", ms=6)
    if means:
        ax.plot(*zip(*means), ls="none", marker="^", mfc="C2", mec="C2", ms=6)
    ax.autoscale_view()


#: tick labels longer than this (characters) stand upright: slanted, they run into their neighbours
UPRIGHT_TICKS = 14


def _tick_room(names: Sequence[str], width: float, height: float) -> tuple[float, float]:
    """``(width, height)`` in inches of a panel whose x ticks are ``names``: wide enough for
    one tick every 0.42 in, tall enough for upright long labels (about 0.075 in a character
    at 8 pt) beside a plotting area of the nominal height."""
    longest = max((len(line) for n in names for line in str(n).split("\n")), default=0)
    extra = 0.075 * min(longest, 80) if longest > UPRIGHT_TICKS else 0.0
    # at most 30 in a panel (about 70 boxes): a sweep of hundreds is read from its table, not its ticks
    return min(max(width, 0.42 * len(names) + 0.9), 30.0), height + extra


def _set_ticks(ax, positions, ticks: Sequence[str]) -> None:
    upright = max((len(line) for t in ticks for line in str(t).split("\n")), default=0) > UPRIGHT_TICKS
    ax.set_xticks(positions, ticks, rotation=90 if upright else 30, ha="center" if upright else "right",
                  rotation_mode="default" if upright else "anchor", fontsize=8)


def _with_inf(names: Sequence[str], groups: Sequence[np.ndarray]) -> list[str]:
    """Tick labels that count each group's infinite values under its name ("name\n(3 inf)")."""
    return [f"{n}\n({int(np.isinf(g).sum())} inf)" if np.isinf(g).any() else n for n, g in zip(names, groups)]


def _finite_box(ax, groups: Sequence[np.ndarray], names: Sequence[str], ylabel: str, log: bool | None = None) -> None:
    finite = [g[np.isfinite(g)] for g in groups]
    ticks = _with_inf(names, groups)
    pos = [i + 1 for i, f in enumerate(finite) if f.size]
    _boxes(ax, [f for f in finite if f.size], pos)
    _set_ticks(ax, range(1, len(names) + 1), ticks)
    ax.set_xlim(0.4, len(names) + 0.6)
    if _log_rule(finite) if log is None else log:
        _log_y(ax)  # a few penalised runs would otherwise flatten every good box
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def cost_boxplot(runs: pd.DataFrame, title: str = "") -> Figure:
    """Boxplots of the best cost per algorithm: one panel per agent (if several) and one of the total.

    ``runs`` is the runs frame of one case (experiment and problem).  Panels wrap into
    rows of at most :data:`MAX_COLUMNS`; one y-axis rule (log or linear) holds for all.
    """
    ok = runs[runs["status"] == "ok"]
    if ok.empty:
        raise ValueError("cost_boxplot: no successful runs to plot")
    labels = _labels_in_order(ok)
    agents = list(dict.fromkeys(ok.sort_values("agent")["agent_name"]))
    totals = run_totals(ok)
    # an agent's cost as its rule ranks it (infeasible under feasibility first: infinite), as the tables count it
    ok = ok.assign(fitness=ranked_fitness(ok))
    panels = ([(a, ok[ok["agent_name"] == a], "fitness") for a in agents] if len(agents) > 1 else [])
    panels.append(("total" if len(agents) > 1 else "cost", totals, "total"))
    fig, rows, cols = _panel_grid(len(panels), *_tick_room(labels, 3.6, 4.2))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    groups = [[frame.loc[frame["label"] == lab, col].to_numpy(float) for lab in labels] for _, frame, col in panels]
    log = _log_rule([g for gs in groups for g in gs])
    for ax, (name, _, _), gs in zip(axes, panels, groups):
        _finite_box(ax, gs, labels, f"best cost ({name})", log=log)
        ax.set_title(name)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return fig


def convergence_figure(bands: pd.DataFrame, axis: str = "iteration", title: str = "", log: bool | None = None) -> Figure:
    """Median best-so-far cost with its quantile band per algorithm (``convergence_bands`` of one case).

    ``log`` picks a logarithmic y axis; by default it is used when all finite values
    are positive and span more than one decade.
    """
    if bands.empty:
        raise ValueError("convergence_figure: no convergence data")
    fig = Figure(figsize=(7, 4.2), layout="constrained")
    ax = fig.subplots()
    for i, lab in enumerate(_labels_in_order(bands)):
        b = bands[bands["label"] == lab]
        med = b["median"].to_numpy(float)
        # a label whose median is never finite draws no line: its legend entry says why
        shown = lab if np.isfinite(med).any() else f"{lab} (median infinite throughout)"
        ax.plot(b["x"], np.where(np.isfinite(med), med, np.nan), color=_colour(i), ls=_dashes(i), label=shown, lw=1.6)
        lo = b["lo"].to_numpy(float)
        hi = b["hi"].to_numpy(float)
        ok = np.isfinite(lo) & np.isfinite(hi)
        ax.fill_between(b["x"].to_numpy(float), np.where(ok, lo, np.nan), np.where(ok, hi, np.nan),
                        color=_colour(i), alpha=0.18, lw=0)
    vals = bands[["median", "lo", "hi"]].to_numpy(float)
    fin = vals[np.isfinite(vals)]
    if not np.isfinite(bands["median"].to_numpy(float)).any():
        ax.text(0.5, 0.5, "no finite median: at every point at least half of each algorithm's runs have an\n"
                "infinite best so far (no finite cost, or no feasible point under a feasibility-first rule)",
                transform=ax.transAxes, ha="center", va="center", fontsize=9)
        if not fin.size:
            ax.set_yticks([])
            xs = bands["x"].to_numpy(float)
            if xs.size and xs.min() < xs.max():  # nothing drawn to span the axis: the iterations do
                ax.set_xlim(xs.min(), xs.max())
    if log is None:
        log = bool(fin.size and fin.min() > 0 and fin.max() / fin.min() > 10)
    if log:
        _log_y(ax)
    ax.set_xlabel("iteration" if axis == "iteration" else "function evaluations (per agent)")
    ax.set_ylabel("best cost so far (median, band)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    if title:
        ax.set_title(title)
    return fig


def ablation_figure(totals: pd.DataFrame, order: Sequence[str] | None = None, title: str = "") -> Figure:
    """Left: boxplot of total cost per variant; right: mean +/- std bars (finite runs only)."""
    if totals.empty:
        raise ValueError("ablation_figure: no runs")
    labels = list(order) if order is not None else _labels_in_order(totals)
    groups = [totals.loc[totals["label"] == lab, "total"].to_numpy(float) for lab in labels]
    w, h = _tick_room(labels, 5.0, 4.2)
    fig = Figure(figsize=(2 * w, h), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    _finite_box(ax1, groups, labels, "total best cost")
    ax1.set_title("distribution")
    means, stds = (list(c) for c in zip(*(finite_mean_std(g) for g in groups)))
    x = np.arange(len(labels))
    ax2.bar(x, means, yerr=stds, capsize=4, color=[_colour(i) for i in range(len(labels))], alpha=0.8)
    # the bars are of the finite runs: as in the boxplot, the infinite ones are counted under the tick
    _set_ticks(ax2, x, _with_inf(labels, groups))
    ax2.set_ylabel("mean +/- std of finite totals")
    ax2.set_title("mean and standard deviation")
    ax2.grid(axis="y", alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def sensitivity_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """One panel per swept parameter: mean +/- std of the total cost against the setting.

    ``table`` has columns parameter, setting, mean, std and ``base`` (True for the
    base configuration's setting, drawn as a filled marker).
    """
    if table.empty:
        raise ValueError("sensitivity_figure: empty table")
    params = list(dict.fromkeys(table["parameter"]))
    # each panel as wide and tall as its settings' ticks need (a grid's settings are long), in rows
    rooms = [_tick_room([str(v) for v in table.loc[table["parameter"] == p, "setting"]], 3.4, 3.6) for p in params]
    fig, rows, cols = _panel_grid(len(params), max(w for w, _ in rooms), max(h for _, h in rooms))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[len(params):]:
        ax.set_visible(False)
    for i, (ax, p) in enumerate(zip(axes, params)):
        t = table[table["parameter"] == p]
        x = np.arange(len(t))
        # a grid's settings are combinations with no order between them: markers only, no line
        unordered = str(p).startswith("grid:")
        # a setting with fewer than two finite runs has no std (NaN): no bar, rather than a bar of zero
        ax.errorbar(x, t["mean"], yerr=t["std"], fmt="o" if unordered else "-o", color=_colour(i),
                    capsize=4, mfc="white")
        base = t["base"].to_numpy(bool)
        # filled, above the hollow markers of the other settings (drawn first, it was covered by them)
        ax.plot(x[base], t["mean"].to_numpy(float)[base], "o", color=_colour(i), mfc=_colour(i), ms=8, zorder=4)
        # a setting's infinite and failed runs under its tick: its mean is of the others (none: no marker)
        bad = t.reindex(columns=["infinite", "failed"], fill_value=0).astype(int).itertuples(index=False)
        ticks = [str(s) + "".join(f"\n({n} {what})" for n, what in zip(b, ("inf", "failed")) if n)
                 for s, b in zip(t["setting"], bad)]
        _set_ticks(ax, x, ticks)  # upright when long: a grid setting is not cut
        ax.set_title(p, fontsize=9)
        ax.set_ylabel("total cost (mean +/- std)")
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def rank_figure(result: FriedmanResult, title: str = "") -> Figure:
    """Critical-difference style plot: average Friedman ranks on an axis, and bars joining
    algorithms whose rank difference is below the Nemenyi critical difference."""
    ranks = result.ranks.sort_values()
    k = len(ranks)
    longest = max(len(str(lab)) for lab in ranks.index) + 7
    # labels stand left and right of the axis: leave them room (sweep labels are long)
    fig = Figure(figsize=(max(7.0, 4.0 + 0.16 * longest), 1.6 + 0.32 * k), layout="constrained")
    ax = fig.subplots()
    ax.set_xlim(0.8, k + 0.2)
    ax.set_ylim(-(k + 1) * 0.5 - 0.5, 1.6)
    ax.hlines(0, 1, k, color="black")
    for r in range(1, k + 1):
        ax.vlines(r, 0, 0.15, color="black")
        ax.text(r, 0.3, str(r), ha="center", fontsize=8)
    for i, (lab, r) in enumerate(ranks.items()):
        y = -0.5 * (i + 1)
        left = i < (k + 1) // 2
        xt = 0.85 if left else k + 0.15
        ax.plot([r, r, xt], [0, y, y], color=_colour(i), lw=1)
        ax.text(xt, y, f"{lab} ({r:.2f})", ha="right" if left else "left", va="center", fontsize=8)
    vals = ranks.to_numpy(float)
    cliques = []
    for i in range(k):
        j = int(np.searchsorted(vals, vals[i] + result.cd, side="right")) - 1
        if j > i and not any(a <= i and j <= b for a, b in cliques):
            cliques.append((i, j))
    for c, (i, j) in enumerate(cliques):
        y = -0.12 - 0.12 * c
        ax.hlines(y, vals[i] - 0.03, vals[j] + 0.03, color="black", lw=3)
    ax.hlines(1.2, 1, 1 + result.cd, color="black", lw=1.5)
    ax.text(1 + result.cd / 2, 1.3, f"CD = {result.cd:.2f} (Nemenyi, alpha = {result.alpha})", ha="center", fontsize=8)
    ax.axis("off")
    ax.set_title(title or f"average ranks over {result.blocks} runs (Friedman p = {result.pvalue:.3g})", fontsize=9)
    return fig


# ------------------------------------------------------------------ environment and paths
def _view(environment, fleet=None, paths: Mapping[str, Sequence[np.ndarray]] | None = None
          ) -> tuple[tuple[float, float], tuple[float, float]]:
    """The region a top view shows: the map extent widened to every zone, start, goal and path,
    so no object is drawn where the terrain was not (a zone off the map left a blank strip), and
    by 3 % of its span on each side, so a zone's circle or a goal's star at the edge is not cut."""
    (x0, x1), (y0, y1) = environment.extent
    xs, ys = [x0, x1], [y0, y1]
    for z in environment.zones:
        c = np.asarray(z.centre, float)
        xs += [c[0] - z.radius, c[0] + z.radius]
        ys += [c[1] - z.radius, c[1] + z.radius]
    for u in fleet or ():
        for q in (u.start, u.goal):
            xs.append(float(q[0]))
            ys.append(float(q[1]))
    for ps in (paths or {}).values():
        for q in ps:
            q = np.asarray(q, float)
            xs += [float(q[:, 0].min()), float(q[:, 0].max())]
            ys += [float(q[:, 1].min()), float(q[:, 1].max())]
    dx, dy = 0.03 * (max(xs) - min(xs)), 0.03 * (max(ys) - min(ys))
    return (min(xs) - dx, max(xs) + dx), (min(ys) - dy, max(ys) + dy)


def _grid(environment, n: int = 80, fleet=None, paths=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    (x0, x1), (y0, y1) = _view(environment, fleet, paths)
    X, Y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    return X, Y, np.asarray(environment.terrain.height(X, Y), dtype=float)


def _zones_top(ax, environment) -> None:
    t = np.linspace(0, 2 * np.pi, 90)
    placed: list[tuple[float, float]] = []  # label positions so far
    # a label is about 6 % of the view across: one nearer an earlier label than that would print over it
    near = 0.06 * max(float(np.ptp(ax.get_xlim())), float(np.ptp(ax.get_ylim())), 1e-12)
    for j, z in enumerate(environment.zones):
        c = np.asarray(z.centre, dtype=float)
        ax.fill(c[0] + z.radius * np.cos(t), c[1] + z.radius * np.sin(t), color="red", alpha=0.12 + 0.05 * min(z.risk, 10) / 10)
        ax.plot(c[0] + z.radius * np.cos(t), c[1] + z.radius * np.sin(t), color="red", lw=0.8)
        # a label is placed at its zone's centre, or, where an earlier label sits near it (concentric or
        # nearly concentric zones printed one over the other), moved up until it is clear of the others
        x, y = float(c[0]), float(c[1])
        for _ in range(len(placed)):
            if not any(np.hypot(x - px, y - py) < near for px, py in placed):
                break
            y += near
        placed.append((x, y))
        ax.text(x, y, f"R{j + 1}\nrisk {z.risk:.3g}", ha="center", va="center", fontsize=7, color="darkred")


def _names(fleet, n: int) -> list[str]:
    """The fleet's UAV names (``UAV-<i>`` where there is no fleet)."""
    if fleet is not None and len(fleet) >= n:
        return [u.name for u in fleet][:n]
    return [f"UAV-{i + 1}" for i in range(n)]


def _legend(fig: Figure, ax, n: int) -> None:
    """The fleet legend, below the figure (inside a panel it covered zones and their labels)."""
    handles, labels = ax.get_legend_handles_labels()
    # as many columns as the figure's width holds (a 7-point character is about 0.055 in,
    # a handle and its padding 0.45 in), at most 6: a narrow figure must not cut its legend
    per_column = 0.45 + 0.055 * max((len(t) for t in labels), default=1)
    fits = max(1, int(fig.get_figwidth() / per_column))
    fig.legend(handles, labels, loc="outside lower center", ncols=min(n, 6, fits), fontsize=7)


def _ends_top(ax, fleet) -> None:
    if fleet is None:
        return
    for i, u in enumerate(fleet):
        s, g = np.asarray(u.start, float), np.asarray(u.goal, float)
        # a white halo under each marker: the first UAV's blue is the terrain colour map's sea
        ax.plot(s[0], s[1], "^", color="white", ms=12, mec="white")
        ax.plot(g[0], g[1], "*", color="white", ms=16, mec="white")
        ax.plot(s[0], s[1], "^", color=_colour(i), ms=8, mec="black")
        ax.plot(g[0], g[1], "*", color=_colour(i), ms=11, mec="black")


#: a top view whose height-to-width ratio lies outside [1 / ASPECT_LIMIT, ASPECT_LIMIT] is drawn
#: with unequal axis scales (its panels said so): at equal scale a 500 x 20 km strait was a 0.2 in strip
ASPECT_LIMIT = 4.0


def _scaled(ax, ratio: float) -> None:
    """Equal axis scales, unless the view ``ratio`` (height / width) is too far from square."""
    if 1.0 / ASPECT_LIMIT <= ratio <= ASPECT_LIMIT:
        ax.set_aspect("equal")
    else:
        ax.set_title(ax.get_title() + " (axes not to scale)", fontsize=ax.title.get_fontsize())


def environment_figure(environment, fleet=None, altitude: float | None = None, title: str = "") -> Figure:
    """The environment: terrain height (filled contours), horizontal wind (quiver) at
    ``altitude`` (default: mid height of the terrain + 1 km), restricted zones (top view)."""
    X, Y, Z = _grid(environment, 90, fleet)
    z = float(altitude) if altitude is not None else float(Z.max() / 2 + 1.0)
    ratio = float(np.ptp(Y)) / max(float(np.ptp(X)), 1e-12)
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    flat = float(np.ptp(Z)) <= 1e-9 * max(1.0, abs(float(Z.max())))
    # a flat terrain (no peaks: open sea) gets a fixed 0-1 km scale, its sea in the colour map's blue
    levels = np.linspace(float(Z.min()), float(Z.min()) + 1.0, 15) if flat else 14
    cs = ax1.contourf(X, Y, Z, levels=levels, cmap="terrain")
    fig.colorbar(cs, ax=ax1, label="terrain height (km)")
    _zones_top(ax1, environment)
    _ends_top(ax1, fleet)
    ground = "open sea (no terrain)" if flat else "terrain"
    ax1.set_title(f"{ground} and restricted zones" if len(environment.zones) else f"{ground}, no restricted zone")
    Xq, Yq, _ = _grid(environment, 21, fleet)
    pts = np.stack([Xq.ravel(), Yq.ravel(), np.full(Xq.size, z)], axis=-1)
    V = np.asarray(environment.wind.velocity(pts), dtype=float)
    speed = np.hypot(V[:, 0], V[:, 1])
    top = float(speed.max()) if speed.size else 0.0
    if top > 0.0:
        q = ax2.quiver(Xq.ravel(), Yq.ravel(), V[:, 0], V[:, 1], speed, cmap="viridis")
        if np.ptp(speed) <= 1e-12 * top:  # a uniform wind: a scale from 0, not a sliver around its speed
            q.set_clim(0.0, top)
        fig.colorbar(q, ax=ax2, label="horizontal wind speed (km/h)")
        ax2.set_title(f"wind field at z = {z:.1f} km")
    else:  # no wind: arrows of length 0 cannot be scaled; say so instead
        (x0, x1), (y0, y1) = _view(environment, fleet)
        ax2.set_xlim(x0, x1)
        ax2.set_ylim(y0, y1)
        ax2.text(0.5, 0.97, "no wind (speed 0 everywhere)", transform=ax2.transAxes, ha="center", va="top",
                 color="0.35")  # at the top, clear of the zones
        ax2.set_title(f"wind field at z = {z:.1f} km: calm")
    _zones_top(ax2, environment)
    for ax in (ax1, ax2):
        _scaled(ax, ratio)
        ax.set_xlabel("x (km)")
        ax.set_ylabel("y (km)")
    if title:
        fig.suptitle(title)
    return fig


def _sphere(ax, centre: np.ndarray, r: float, zmax: float | None = None) -> None:
    """The zone sphere above sea level, cut at ``zmax`` (the plot's ceiling), so a 12 km
    sphere does not dwarf a 6 km-high airspace."""
    lo = 0.0 if zmax is None else float(np.arccos(np.clip((zmax - centre[2]) / r, -1.0, 1.0)))
    hi = np.pi if centre[2] - r >= 0 else float(np.arccos(np.clip(-centre[2] / r, -1.0, 1.0)))
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(lo, hi, 12))
    ax.plot_surface(centre[0] + r * np.cos(u) * np.sin(v), centre[1] + r * np.sin(u) * np.sin(v),
                    centre[2] + r * np.cos(v), color="red", alpha=0.15, lw=0, rasterized=True)


def _panel_grid(n: int, width: float, height: float) -> tuple[Figure, int, int]:
    """A figure for ``n`` panels, at most :data:`MAX_COLUMNS` per row."""
    cols = min(n, MAX_COLUMNS)
    rows = -(-n // cols)
    return Figure(figsize=(width * cols, height * rows), layout="constrained"), rows, cols


def paths_3d_figure(environment, paths: Mapping[str, Sequence[np.ndarray]], fleet=None, title: str = "") -> Figure:
    """One 3-D panel per algorithm: its best run's UAV paths over the terrain surface,
    with the restricted spheres.  ``paths[label]`` is a list of (samples, 3) arrays."""
    if not paths:
        raise ValueError("paths_3d_figure: no paths")
    X, Y, Z = _grid(environment, 50, fleet, paths)
    (x0, x1), (y0, y1) = _view(environment, fleet, paths)
    fig, rows, cols = _panel_grid(len(paths), 4.6, 4.2)
    top = max(float(Z.max()), max(float(np.asarray(p)[:, 2].max()) for ps in paths.values() for p in ps))
    names = _names(fleet, max(len(ps) for ps in paths.values()))
    for k, (label, ps) in enumerate(paths.items()):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        ax.plot_surface(X, Y, Z, cmap="terrain", alpha=0.55, lw=0, rstride=2, cstride=2, rasterized=True)
        for zone in environment.zones:
            _sphere(ax, np.asarray(zone.centre, float), zone.radius, zmax=top * 1.1)
        for i, p in enumerate(ps):
            p = np.asarray(p, float)
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=_colour(i), ls=_dashes(i), lw=2, label=names[i])
            ax.scatter(*p[0], color=_colour(i), marker="^", s=30)
            ax.scatter(*p[-1], color=_colour(i), marker="*", s=60)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_zlim(0, top * 1.1)
        ax.set_xlabel("x (km)", fontsize=7)
        ax.set_ylabel("y (km)", fontsize=7)
        ax.set_zlabel("z (km)", fontsize=7)
        ax.set_title(label, fontsize=9)
        if k == 0:
            _legend(fig, ax, len(ps))
    if title:
        fig.suptitle(title)
    return fig


def top_view_figure(environment, paths: Mapping[str, Sequence[np.ndarray]], fleet=None, title: str = "") -> Figure:
    """One top-view panel per algorithm: terrain contours, zones, starts (^), goals (*) and paths."""
    if not paths:
        raise ValueError("top_view_figure: no paths")
    X, Y, Z = _grid(environment, 80, fleet, paths)
    # equal-aspect panels: each panel's height follows the view's height-to-width ratio (a square
    # view keeps 4.0 in), else the layout fitted a wide view by pushing the titles out of the figure
    ratio = float(np.ptp(Y)) / max(float(np.ptp(X)), 1e-12)
    # about 1.2 in of title, ticks and labels beside the map, whose height follows the view (4.0 in square)
    fig, rows, cols = _panel_grid(len(paths), 4.4, 1.2 + 2.8 * min(max(ratio, 1.0 / ASPECT_LIMIT), ASPECT_LIMIT))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    names = _names(fleet, max(len(ps) for ps in paths.values()))
    for ax, (label, ps) in zip(axes, paths.items()):
        if np.ptp(Z) > 0:  # open sea: no contour to draw (matplotlib warns of an empty set)
            ax.contour(X, Y, Z, levels=10, cmap="terrain", linewidths=0.7)
        ax.set_xlim(float(X.min()), float(X.max()))  # the view, whether or not contours were drawn
        ax.set_ylim(float(Y.min()), float(Y.max()))
        _zones_top(ax, environment)
        _ends_top(ax, fleet)
        for i, p in enumerate(ps):
            p = np.asarray(p, float)
            ax.plot(p[:, 0], p[:, 1], color=_colour(i), ls=_dashes(i), lw=1.8, label=names[i])
        ax.set_title(label, fontsize=9)
        _scaled(ax, ratio)
        ax.set_xlabel("x (km)", fontsize=8)
        ax.set_ylabel("y (km)", fontsize=8)
    _legend(fig, axes[0], len(next(iter(paths.values()))))
    for ax in axes[len(paths):]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return fig


def distance_figure(series: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]],
                    limits: tuple[float, float] | Mapping[str, tuple[float, float]] = (3.0, 40.0),
                    title: str = "") -> Figure:
    """Inter-UAV distance over time: ``series[label][pair] = (times_h, distances_km)``,
    one panel per algorithm, with each pair's own limits (``limits[pair]``, or one
    ``(safety, communication)`` for every pair).

    Up to :data:`MAX_PAIR_CURVES` pairs get one curve each.  Beyond, each panel draws the
    closest and the farthest pair at every instant and names the binding pairs (the
    pair that comes closest and the one that drifts farthest); when the pairs' limits
    differ, the curves are the margins to each pair's own limits instead (negative =
    violated).

    When every panel's legend would read the same (the same pairs and limits in each),
    the figure has one legend below the panels; otherwise each panel has its own, below
    the panel (never over the curves).
    """
    if not series:
        raise ValueError("distance_figure: no distance series")
    n = len(series)
    fig, rows, cols = _panel_grid(n, 4.4, 3.2)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    keys = []
    for ax, (label, pairs) in zip(axes, series.items()):
        lim = {p: (tuple(limits[p]) if isinstance(limits, Mapping) else tuple(limits)) for p in pairs}
        if len(pairs) <= MAX_PAIR_CURVES:
            _pair_curves(ax, pairs, lim)
        else:
            _pair_envelope(ax, pairs, lim)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("time (h)", fontsize=8)
        ax.grid(alpha=0.3)
        keys.append(ax.get_legend_handles_labels())
    if n > 1 and all(labels == keys[0][1] for _, labels in keys):
        fig.legend(*keys[0], loc="outside lower center", ncols=min(len(keys[0][1]), 6), fontsize=7)
    else:  # below each panel: inside, a legend of long labels hides the curves near the top
        for ax in axes[:n]:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncols=1, frameon=False)
    for ax in axes[n:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return fig


def _pair_curves(ax, pairs, lim) -> None:
    for i, (pair, (t, d)) in enumerate(pairs.items()):
        ax.plot(t, d, color=_colour(i), ls=_dashes(i), lw=1.5, label=pair)
    shared = len(set(lim.values())) == 1
    finite = [float(np.nanmax(np.asarray(d, float))) for _, d in pairs.values() if np.isfinite(d).any()]
    top = max(finite, default=0.0)
    # a communication limit far above every distance (1000 km, say) would flatten the curves to a line:
    # the axis stops above the curves and the safety limit, and the legend says where the limit is
    far = top > 0 and max(hi for _, hi in lim.values()) > 10.0 * top
    for i, pair in enumerate(list(pairs)[:1] if shared else pairs):
        lo, hi = lim[pair]
        for v, ls, what in ((lo, "--", "safety"), (hi, ":", "communication")):
            note = " (above the axis)" if far and what == "communication" and v > 10.0 * top else ""
            if shared:
                ax.axhline(v, color="red" if what == "safety" else "black", ls=ls, lw=1,
                           label=f"{what} {v:g} km{note}")
            else:  # every pair its own limits, in its colour
                ax.axhline(v, color=_colour(i), ls=ls, lw=1, label=f"{pair} {what} {v:g} km{note}")
    if far:  # every limit not said to be above the axis stays in view
        shown = [lo for lo, _ in lim.values()] + [hi for _, hi in lim.values() if hi <= 10.0 * top]
        ax.set_ylim(0.0, 1.15 * max(top, *shown))
    ax.set_ylabel("distance (km)", fontsize=8)


def _pair_envelope(ax, pairs, lim) -> None:
    names = list(pairs)
    t = np.asarray(pairs[names[0]][0], float)
    D = np.array([np.asarray(pairs[p][1], float) for p in names])  # (pairs, samples)
    lo = np.array([lim[p][0] for p in names])[:, None]
    hi = np.array([lim[p][1] for p in names])[:, None]
    shared = len(set(lim.values())) == 1
    if shared:
        near, far = D, D
        ylabel = "distance (km)"
    else:
        near, far = D - lo, hi - D  # margins to each pair's own limits
        ylabel = "margin to the pair's limit (km)"
    a = np.unravel_index(np.argmin(near), near.shape)[0]
    b = np.unravel_index(np.argmax(far), far.shape)[0] if shared else np.unravel_index(np.argmin(far), far.shape)[0]
    closest = near.min(0)
    what = f"closest of {len(names)} pairs" if shared else f"safety margin, smallest of {len(names)} pairs"
    ax.plot(t, closest, color=_colour(0), lw=1.6, label=f"{what} (binding: {names[a]}, {near[a].min():.2f} km)")
    if shared:
        ax.plot(t, far.max(0), color=_colour(1), lw=1.6,
                label=f"farthest pair (binding: {names[b]}, {far[b].max():.2f} km)")
        ax.axhline(float(lo[0, 0]), color="red", ls="--", lw=1, label=f"safety {float(lo[0, 0]):g} km")
        ax.axhline(float(hi[0, 0]), color="black", ls=":", lw=1, label=f"communication {float(hi[0, 0]):g} km")
    else:
        ax.plot(t, far.min(0), color=_colour(1), lw=1.6,
                label=f"communication margin, smallest (binding: {names[b]}, {far[b].min():.2f} km)")
        ax.axhline(0.0, color="red", ls="--", lw=1, label="limit")
    ax.set_ylabel(ylabel, fontsize=8)
