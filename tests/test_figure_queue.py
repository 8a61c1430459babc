"""The report's figure queue: each figure drawn once, the same bytes serial or in processes."""

from __future__ import annotations

import multiprocessing
import os
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from mtjo_bench.plugins.reporters import figures as F

CALLS: list[tuple] = []


@pytest.fixture(autouse=True)
def _few_figures_make_a_pool(monkeypatch):
    """The pool rules at 3 queued figures rather than the report's 8: the same paths
    (serial below the limit, a pool at it, background sending), with fewer figures to draw."""
    monkeypatch.setattr(F.FigureQueue, "MIN_PARALLEL", 3)


def _line_figure(values: np.ndarray, title: str, log: bool = False) -> Figure:
    CALLS.append((title, len(values)))
    fig = Figure(figsize=(3, 2), layout="constrained")
    ax = fig.subplots()
    ax.plot(values, label=title)
    if log:  # log axes' tick labels are mathtext: one such figure per queue, the others are cheaper
        ax.set_yscale("log")
    ax.legend(loc="upper left")
    ax.set_title(title)
    return fig


def _plain_figure(values: np.ndarray) -> Figure:
    fig = Figure(figsize=(3, 2))  # no layout engine: saved with a tight bounding box
    fig.add_subplot().bar(range(len(values)), values)
    return fig


def _queue(tmp_path, n: int) -> F.FigureQueue:
    q = F.FigureQueue()
    rng = np.random.default_rng(7)
    for i in range(n):
        q.add(tmp_path / f"line_{i}", _line_figure, np.exp(rng.normal(size=30)), f"figure {i}", log=i == 0)
    q.add(tmp_path / "plain", _plain_figure, np.arange(1.0, 6.0))
    return q


def test_a_repeated_figure_is_drawn_once_and_points_to_the_first_files(tmp_path):
    q = F.FigureQueue()
    data = np.linspace(1, 10, 20)
    first = q.add(tmp_path / "a", _line_figure, data, "same")
    again = q.add(tmp_path / "b", _line_figure, data.copy(), "same")
    other = q.add(tmp_path / "c", _line_figure, data, "different title")
    assert again == first == [tmp_path / "a.png"]
    assert other == [tmp_path / "c.png"]
    assert len(q) == 2
    CALLS.clear()
    q.draw(jobs=1)
    assert [c[0] for c in CALLS] == ["same", "different title"]
    assert (tmp_path / "a.png").is_file() and (tmp_path / "c.png").is_file()
    assert not (tmp_path / "b.png").exists()
    assert len(q) == 0  # drawing empties the queue


def test_svg_twins_are_listed_and_written(tmp_path):
    q = F.FigureQueue(svg=True)
    files = q.add(tmp_path / "s", _line_figure, np.arange(1.0, 5.0), "svg")
    assert files == [tmp_path / "s.png", tmp_path / "s.svg"]
    q.draw(jobs=1)
    assert all(f.stat().st_size > 0 for f in files)


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="drawing in processes needs fork")
def test_figures_drawn_in_processes_are_byte_identical_to_serial(tmp_path):
    n = F.FigureQueue.MIN_PARALLEL + 2
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    _queue(serial, n).draw(jobs=1)
    CALLS.clear()
    _queue(parallel, n).draw(jobs=2)
    assert CALLS == []  # the parallel builds ran in the child processes
    names = sorted(p.name for p in serial.iterdir())
    assert names == sorted(p.name for p in parallel.iterdir()) and len(names) == n + 1
    for name in names:
        assert (serial / name).read_bytes() == (parallel / name).read_bytes(), name


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_figure_fails_the_drawing_with_its_own_error(tmp_path, jobs):
    def broken(values):
        raise ValueError("no data to draw")

    q = _queue(tmp_path, F.FigureQueue.MIN_PARALLEL)
    q.add(tmp_path / "broken", broken, np.ones(3))
    with pytest.raises(ValueError, match="no data to draw"):
        q.draw(jobs=jobs)


def test_laid_out_figures_keep_their_size_in_pixels(tmp_path):
    from PIL import Image

    F.save_figure(_line_figure(np.arange(1.0, 9.0), "size"), tmp_path / "sized", dpi=90)
    with Image.open(tmp_path / "sized.png") as im:
        assert im.size == (270, 180)  # 3 x 2 inches at 90 dpi, nothing cropped
        assert im.mode == "P"  # palette PNG


def _failing_figure(values: np.ndarray) -> Figure:
    raise ValueError("this figure has no data")


def _background_queue(tmp_path, n: int) -> F.FigureQueue:
    q = F.FigureQueue(jobs=2, background=True)
    rng = np.random.default_rng(7)
    for i in range(n):
        q.add(tmp_path / f"line_{i}", _line_figure, np.exp(rng.normal(size=30)), f"figure {i}", log=i == 0)
    q.add(tmp_path / "plain", _plain_figure, np.arange(1.0, 6.0))
    return q


FORK = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="drawing in processes needs fork")


@FORK
def test_background_drawing_starts_before_draw_and_gives_the_serial_bytes(tmp_path):
    n = F.FigureQueue.MIN_PARALLEL + 2
    serial, background = tmp_path / "serial", tmp_path / "background"
    _queue(serial, n).draw(jobs=1)
    CALLS.clear()
    q = _background_queue(background, n)
    assert q._pool is not None and len(q.tasks) == 0  # all n + 1 sent to the pool as they were queued

    def local(values):  # cannot be pickled: left for draw(), which draws it in this process
        return _plain_figure(values)

    q.add(background / "local", local, np.arange(2.0, 7.0))
    assert len(q.tasks) == 1
    q.draw(jobs=2)
    assert CALLS == [] and q._pool is None and not multiprocessing.active_children()
    for name in sorted(p.name for p in serial.iterdir()):
        assert (serial / name).read_bytes() == (background / name).read_bytes(), name
    assert (background / "local.png").is_file()


@FORK
def test_a_failing_background_figure_raises_its_own_error_and_leaves_no_process(tmp_path):
    q = _background_queue(tmp_path, F.FigureQueue.MIN_PARALLEL)
    q.add(tmp_path / "broken", _failing_figure, np.ones(3))
    with pytest.raises(ValueError, match="this figure has no data"):
        q.draw(jobs=2)
    assert q._pool is None and not multiprocessing.active_children()


@FORK
def test_closing_an_abandoned_background_queue_stops_its_processes(tmp_path):
    q = _background_queue(tmp_path, F.FigureQueue.MIN_PARALLEL + 4)
    assert multiprocessing.active_children()
    q.close()
    assert q._pool is None and not multiprocessing.active_children()


def _niceness_figure(record: str) -> Figure:
    Path(record).write_text(str(os.nice(0)))
    return _plain_figure(np.arange(1.0, 4.0))


@FORK
def test_background_figures_are_drawn_at_a_lower_priority_than_the_statistics(tmp_path):
    q = F.FigureQueue(jobs=2, background=True)
    for i in range(F.FigureQueue.MIN_PARALLEL):
        q.add(tmp_path / f"n{i}", _niceness_figure, str(tmp_path / f"n{i}.txt"))
    assert q._pool is not None
    q.draw(jobs=2)
    here = os.nice(0)
    seen = {int((tmp_path / f"n{i}.txt").read_text()) for i in range(F.FigureQueue.MIN_PARALLEL)}
    assert seen == {min(here + F.BACKGROUND_NICENESS, 19)}


def test_background_is_off_with_one_job(tmp_path):
    q = F.FigureQueue(jobs=1, background=True)
    for i in range(F.FigureQueue.MIN_PARALLEL + 1):
        q.add(tmp_path / f"p{i}", _plain_figure, np.arange(1.0, 3.0 + i))
    assert q._pool is None and len(q) == F.FigureQueue.MIN_PARALLEL + 1
    q.draw(jobs=1)
    assert len(list(tmp_path.glob("*.png"))) == F.FigureQueue.MIN_PARALLEL + 1
