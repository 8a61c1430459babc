"""The committable results archive: a folder rebuilds byte-identically from it."""

from __future__ import annotations

import hashlib
import json
import lzma
import os
import shutil
from pathlib import Path

import pytest

from mtjo_bench.framework.archive import (ARCHIVE_NAME, LEGACY_ARCHIVE_NAME, archived_view, is_unchanged_copy,
                                         load_archive, write_archive)
from mtjo_bench.framework.cli import main
from mtjo_bench.framework.errors import StoreError
from mtjo_bench.framework.store import ResultStore

# the module's tests share one folder fixture: one worker builds it (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("archive_committed")

EXPERIMENT = """
name = "arch"
runs = 6
seed = 11
population = 8
reporters = ["markdown", "full"]
[budget]
iterations = 6
[[problems]]
name = "sphere"
params = { dim = 3 }
[[algorithms]]
label = "TJO"
optimizer = "tjo"
[[algorithms]]
label = "RS"
optimizer = "random_search"
"""

# one problem each (the report's figures are drawn per problem), the second on another one
SECOND = (EXPERIMENT.replace('name = "arch"', 'name = "arch2"').replace("seed = 11", "seed = 12")
          .replace('name = "sphere"', 'name = "rastrigin"'))


def _tracked(folder: Path) -> dict[str, str]:
    """What a repository would commit: everything but the SQLite files, HTML and SVG."""
    skip = (".sqlite", ".sqlite-wal", ".sqlite-shm", ".html", ".svg")
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and not p.name.endswith(skip)}


@pytest.fixture(scope="module")
def committed(tmp_path_factory):
    base = tmp_path_factory.mktemp("archive")
    cfgs = [base / "a.toml", base / "b.toml"]
    cfgs[0].write_text(EXPERIMENT)
    cfgs[1].write_text(SECOND)
    out = base / "out"
    assert main(["run", *map(str, cfgs), "--out", str(out), "--executor", "serial", "--quiet", "--archive"]) == 0
    return cfgs, out


def test_the_archive_holds_every_run_and_no_time_stamp_of_the_rerun(committed):
    _, out = committed
    text = lzma.decompress((out / ARCHIVE_NAME).read_bytes()).decode()
    assert text.count('"table":"runs"') == 24 and text.count('"table":"experiments"') == 2
    assert '"updated"' not in text
    # layout 2: every column as the database holds it (JSON columns as their text)
    with ResultStore(out, create=False) as store:
        agents, = store.conn.execute("SELECT agents_json FROM runs ORDER BY key LIMIT 1").fetchone()
        history, = store.conn.execute("SELECT history_json FROM histories ORDER BY key, agent LIMIT 1").fetchone()
    assert json.dumps(agents) in text and json.dumps(history) in text


def test_a_fresh_clone_rebuilds_the_same_tree_and_a_rerun_changes_nothing(committed, tmp_path, capsys):
    cfgs, out = committed
    clone = tmp_path / "clone"
    shutil.copytree(out, clone, ignore=shutil.ignore_patterns("*.sqlite*", "*.html", "*.svg"))
    before = _tracked(clone)
    assert before == _tracked(out) and ARCHIVE_NAME in before and "report/report.md" in before
    capsys.readouterr()
    # the regeneration command, as on the folder a repository holds
    assert main(["run", *map(str, cfgs), "--out", str(clone), "--executor", "serial", "--quiet"]) == 0
    printed = " ".join(capsys.readouterr().out.split())  # rich wraps long paths at the terminal's width
    assert f"rebuilt results.sqlite from {ARCHIVE_NAME} (24 runs)" in printed
    assert "0 run(s) done, 0 failed, 12 already stored" in printed
    assert _tracked(clone) == before, "a rerun must leave every committed file byte-identical"
    # and once more, now that the database exists (the report was compared above)
    assert main(["run", *map(str, cfgs), "--out", str(clone), "--executor", "serial", "--quiet",
                 "--no-report"]) == 0
    assert _tracked(clone) == before
    with ResultStore(out, create=False) as a, ResultStore(clone, create=False) as b:
        assert a.experiments() == b.experiments() == ["arch", "arch2"]
        ra, rb = a.runs_frame(), b.runs_frame()
    assert ra.equals(rb)


def test_show_and_report_read_a_folder_that_has_only_the_archive(committed, tmp_path, capsys):
    _, out = committed
    clone = tmp_path / "clone"
    clone.mkdir()
    shutil.copy(out / ARCHIVE_NAME, clone)
    assert main(["show", str(clone), "--width", "120"]) == 0
    shown = capsys.readouterr().out
    assert "rebuilt results.sqlite" in shown and "arch: sphere" in shown and "arch2: rastrigin" in shown
    assert main(["report", str(clone)]) == 0
    assert (clone / "report" / "report.md").is_file() and (clone / "results.sqlite").is_file()
    again = tmp_path / "again"  # report first: it rebuilds the database itself
    again.mkdir()
    shutil.copy(out / ARCHIVE_NAME, again)
    capsys.readouterr()
    assert main(["report", str(again)]) == 0
    assert "rebuilt results.sqlite" in capsys.readouterr().out
    assert (again / "report" / "report.md").read_bytes() == (clone / "report" / "report.md").read_bytes()


@pytest.mark.parametrize("command", ["show", "report"])  # report rebuilds in a thread, importing meanwhile
def test_a_damaged_archive_is_one_error_and_changes_nothing(tmp_path, capsys, command):
    (tmp_path / ARCHIVE_NAME).write_bytes(b"not xz")
    assert main([command, str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mtjo-bench: error:") and "not a readable results archive" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [ARCHIVE_NAME]


def test_loading_never_overwrites_a_database(committed, tmp_path):
    _, out = committed
    folder = tmp_path / "f"
    shutil.copytree(out, folder)
    db = (folder / "results.sqlite").read_bytes()
    with pytest.raises(StoreError, match="a results database exists already"):
        load_archive(folder)
    assert (folder / "results.sqlite").read_bytes() == db
    stamp = (folder / ARCHIVE_NAME).stat().st_mtime_ns
    write_archive(folder)  # same results: the file is not even rewritten
    assert (folder / ARCHIVE_NAME).stat().st_mtime_ns == stamp


def test_history_rounding_keeps_counts_exactly_and_values_to_six_digits():
    from mtjo_bench.framework.archive import _round_history

    rows = [[0.0, 100.0, 5.5, 0.0], [1.0, 200.0, 5.5, 0.0], [2.0, 300.0, 0.1 + 0.2, float("inf")],
            [3.0, 417.0, 0.3, 1e-300], [4.0, 517.0, 231.81654813379288, 0.0]]
    expected = [[0.0, 100.0, 5.5, 0.0], [1.0, 200.0, 5.5, 0.0], [2.0, 300.0, 0.3, float("inf")],
                [3.0, 417.0, 0.3, 1e-300], [4.0, 517.0, 231.817, 0.0]]
    for case, want in ((rows, expected), ([], []), ([[1, 2.0], [2, 3.0]], [[1, 2.0], [2, 3.0]]),
                       ([[1.0, 2.0], [3.0]], [[1.0, 2.0], [3.0]]), ([[0.0, 1.0, {"$float": "inf"}]],) * 2):
        back = _round_history(case, 6)
        assert back == want and [list(map(type, r)) for r in back] == [list(map(type, r)) for r in want]
        # rounding is idempotent: an archive rewritten from its own rebuild is the same
        assert _round_history(back, 6) == back
    # the iteration and evaluation columns are never rounded
    big = [[float(i), 123456789.0 + i, 1.0 / (i + 3), 0.0] for i in range(5)]
    back = _round_history(big, 6)
    assert [r[:2] for r in back] == [r[:2] for r in big]
    assert all(abs(b[2] - r[2]) <= 5e-6 * abs(r[2]) for b, r in zip(back, big))
    assert sum(b[2] != r[2] for b, r in zip(back, big)) == 3  # 1/3, 1/6, 1/7 rounded; 1/4, 1/5 exact


def test_history_digits_are_chosen_once_and_kept_by_every_rewrite(committed, tmp_path):
    from mtjo_bench.framework.archive import archive_digits

    _, out = committed
    folder = tmp_path / "digits"
    shutil.copytree(out, folder)
    assert archive_digits(folder) is None  # lossless unless asked
    lossless = (folder / ARCHIVE_NAME).read_bytes()
    write_archive(folder, history_digits=4)
    assert archive_digits(folder) == 4
    rounded = (folder / ARCHIVE_NAME).read_bytes()
    write_archive(folder)  # a later rewrite (run on the folder) keeps the choice
    assert (folder / ARCHIVE_NAME).read_bytes() == rounded != lossless
    with pytest.raises(StoreError, match="history_digits = 2 is out of range: use 3-17"):
        write_archive(folder, history_digits=2)
    assert (folder / ARCHIVE_NAME).read_bytes() == rounded  # nothing changed by the refused call
    # the database rebuilt from the rounded archive writes the same archive again
    clone = tmp_path / "clone"
    clone.mkdir()
    shutil.copy(folder / ARCHIVE_NAME, clone)
    load_archive(clone)
    write_archive(clone)
    assert (clone / ARCHIVE_NAME).read_bytes() == rounded


def test_a_database_rebuilt_from_the_archive_is_read_in_place_until_something_changes(committed, tmp_path):
    import sqlite3

    cfgs, out = committed
    assert not is_unchanged_copy(out)  # written by runs, not rebuilt from the archive
    with archived_view(out) as view:
        assert view != out  # reported from a rebuild of the archive
    folder = tmp_path / "f"
    folder.mkdir()
    shutil.copy(out / ARCHIVE_NAME, folder)
    load_archive(folder)
    assert is_unchanged_copy(folder)
    with archived_view(folder) as view:
        assert view == folder  # no second rebuild
    with ResultStore(folder, create=False) as store:  # reading leaves it a copy
        assert len(store.runs_frame()) == 24
    assert is_unchanged_copy(folder)
    # another archive in the folder (rounded histories): the database is not its copy
    other = tmp_path / "other"
    shutil.copytree(folder, other)
    write_archive(other, history_digits=4)
    assert not is_unchanged_copy(other)
    # a run on the folder registers its experiments: a change, so no longer a copy
    assert main(["run", *map(str, cfgs), "--out", str(folder), "--executor", "serial", "--quiet", "--no-report"]) == 0
    assert not is_unchanged_copy(folder)
    # and any change to a results table made outside mtjo-bench
    again = tmp_path / "again"
    again.mkdir()
    shutil.copy(out / ARCHIVE_NAME, again)
    load_archive(again)
    con = sqlite3.connect(again / "results.sqlite")
    with con:
        con.execute("UPDATE histories SET agent = agent WHERE rowid = (SELECT MIN(rowid) FROM histories)")
    con.close()
    assert not is_unchanged_copy(again)
    with archived_view(again) as view:
        assert view != again


# Layout-1 archives (results.jsonl.bz2, written before layout 2) of the experiment in
# tests/data/archive_layout1/experiment.toml: lossless, and with --archive-digits 4.
LAYOUT1 = Path(__file__).parent / "data" / "archive_layout1"
_ORDERS = (("variants", "experiment, problem, label"), ("runs", "key"), ("histories", "key, agent"))
# sha256 of these tables' rows (json.dumps of each row, in this order) in the stores the
# two archives were written from; for the rounded one, of its histories rounded to 4 digits
# (framework.archive._round_history): what the archive kept of them
LOSSLESS_STORE = "d96878916c456765ecd4b25e7c39d6d8a74204195ce2a7daf918c0b7520dc81d"
ROUNDED_STORE_RUNS = "f9cbcf063b6d9b5b265e6f9bd9aeb0047cf9df7658928fe0f7de16716cf9f828"
ROUNDED_STORE_HISTORIES_4 = "774fe0c25312194fc0188fbe0f7fd112c8e9be2658c20d835096c93da96fa4f1"


def _rows_digest(folder: Path, tables) -> str:
    import sqlite3

    h = hashlib.sha256()
    con = sqlite3.connect(folder / "results.sqlite")
    try:
        for table, order in tables:
            for row in con.execute(f"SELECT * FROM {table} ORDER BY {order}"):
                h.update(json.dumps(row).encode())
    finally:
        con.close()
    return h.hexdigest()


@pytest.mark.parametrize("fixture, digits", [("lossless", None), ("rounded", 4)])
def test_a_layout_1_archive_is_read_and_replaced_by_layout_2_with_the_same_rows(tmp_path, capsys, fixture, digits):
    from mtjo_bench.framework.archive import archive_digits

    old = tmp_path / "old"
    old.mkdir()
    shutil.copy(LAYOUT1 / f"{fixture}.jsonl.bz2", old / LEGACY_ARCHIVE_NAME)
    assert archive_digits(old) == digits
    assert main(["show", str(old), "--width", "120"]) == 0  # any reading command rebuilds from it
    assert f"rebuilt results.sqlite from {LEGACY_ARCHIVE_NAME} (6 runs)" in " ".join(capsys.readouterr().out.split())
    if digits is None:
        assert _rows_digest(old, _ORDERS) == LOSSLESS_STORE
    else:
        assert _rows_digest(old, _ORDERS[:2]) == ROUNDED_STORE_RUNS
        assert _rows_digest(old, _ORDERS[2:]) == ROUNDED_STORE_HISTORIES_4
    # the next rewrite writes layout 2 in its place, with the same precision; the database
    # rebuilt from the old archive holds what the new one holds, and is known to
    assert is_unchanged_copy(old)
    write_archive(old)
    assert sorted(p.name for p in old.iterdir()) == [ARCHIVE_NAME, "results.sqlite"]
    assert archive_digits(old) == digits and is_unchanged_copy(old)
    new = tmp_path / "new"
    new.mkdir()
    shutil.copy(old / ARCHIVE_NAME, new)
    assert load_archive(new) == 6
    for tables in (_ORDERS[:1], _ORDERS[1:2], _ORDERS[2:]):
        assert _rows_digest(new, tables) == _rows_digest(old, tables)
    stamp = (new / ARCHIVE_NAME).stat().st_mtime_ns
    write_archive(new)  # its own rebuild: unchanged, not rewritten
    assert (new / ARCHIVE_NAME).stat().st_mtime_ns == stamp


def _edited(out: Path, folder: Path, table: str, edit) -> int:
    """``out``'s archive in ``folder`` with the first ``table`` line replaced by ``edit(record)``
    (``None``: the line left out); returns the line's number."""
    lines = lzma.decompress((out / ARCHIVE_NAME).read_bytes()).decode().splitlines()
    n = next(i for i, line in enumerate(lines) if f'"table":"{table}"' in line)
    rec = edit(json.loads(lines[n]))
    lines[n:n + 1] = [] if rec is None else [json.dumps(rec)]
    folder.mkdir(exist_ok=True)
    (folder / ARCHIVE_NAME).write_bytes(lzma.compress(("\n".join(lines) + "\n").encode()))
    return n + 1


def _with(rec: dict, **values) -> dict:
    return {k: v for k, v in {**rec, **values}.items() if v is not _DROP}


_DROP = object()


@pytest.mark.parametrize("table, values, message", [
    ("histories", {"history_json": [[0.0, 6.0, 1.5, 0.0]]}, "line {n} is damaged .*history_json holds list"),
    ("experiments", {"order": _DROP}, "line {n} is damaged .*KeyError.*order"),
    ("experiments", {"order": "first"}, "line {n} is damaged .*ValueError"),
])
def test_a_damaged_layout_2_line_names_the_line(committed, tmp_path, table, values, message):
    _, out = committed
    n = _edited(out, tmp_path, table, lambda rec: _with(rec, **values))
    with pytest.raises(StoreError, match=message.format(n=n)):
        load_archive(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [ARCHIVE_NAME]


@pytest.mark.parametrize("table, values, message", [
    ("runs", {"agents_json": "[{bad"}, r"unreadable JSON \(runs: 1 row\(s\)"),
    ("histories", {"history_json": "[[1,"}, r"unreadable JSON \(histories: 1 row\(s\)"),
    ("runs", {"status": None}, "rows the results database cannot take .*NOT NULL"),
    ("runs", {"run_index": 10 ** 30}, "rows the results database cannot take"),
    ("runs", {"error": ["not", "text"]}, "rows the results database cannot take"),
])
def test_an_archive_the_database_cannot_hold_is_refused_and_leaves_the_folder_alone(committed, tmp_path, capsys,
                                                                                      table, values, message):
    _, out = committed
    _edited(out, tmp_path, table, lambda rec: _with(rec, **values))
    with pytest.raises(StoreError, match=message):
        load_archive(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [ARCHIVE_NAME]
    assert main(["show", str(tmp_path)]) == 2  # the commands: one line, nothing written
    err = capsys.readouterr().err
    assert err.startswith("mtjo-bench: error:") and err.count("\n") == 1 and ARCHIVE_NAME in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [ARCHIVE_NAME]


def test_a_header_with_another_layout_is_refused(committed, tmp_path):
    _, out = committed
    lines = lzma.decompress((out / ARCHIVE_NAME).read_bytes()).decode().splitlines()
    for layout in (3, True, "2"):
        head = json.loads(lines[0]) | {"layout": layout}
        (tmp_path / ARCHIVE_NAME).write_bytes(lzma.compress(("\n".join([json.dumps(head), *lines[1:]])).encode()))
        with pytest.raises(StoreError, match="not a results archive of schema version"):
            load_archive(tmp_path)
        assert sorted(p.name for p in tmp_path.iterdir()) == [ARCHIVE_NAME]


def _xz_dictionary(data: bytes) -> int:
    """The LZMA2 dictionary size an .xz stream's first block header records."""
    block = data[12:]  # after the stream header
    flags = block[1]
    assert flags & 0xC0 == 0 and block[2] == 0x21 and block[3] == 1, "one LZMA2 filter, no size fields"
    code = block[4]
    return (2 | (code & 1)) << (code // 2 + 11)


@pytest.mark.parametrize("size, dictionary", [(100, 4096), (5_000, 8192), (70_000, 131_072), (131_072, 131_072)])
def test_the_xz_dictionary_is_no_larger_than_the_archive_needs(size, dictionary):
    from mtjo_bench.framework.archive import _xz

    data = bytes(range(256)) * (size // 256) + b"x" * (size % 256)
    packed = _xz(data)
    assert lzma.decompress(packed) == data and _xz(data) == packed
    assert _xz_dictionary(packed) == dictionary
    # xz -9e's own dictionary (64 MiB) for anything that needs it
    assert _xz_dictionary(lzma.compress(b"x", preset=9 | lzma.PRESET_EXTREME)) == 1 << 26


def test_a_damaged_layout_1_history_names_its_line(tmp_path):
    import bz2

    lines = bz2.decompress((LAYOUT1 / "lossless.jsonl.bz2").read_bytes()).decode().splitlines()
    n = next(i for i, line in enumerate(lines) if '"table":"histories"' in line)
    rec = json.loads(lines[n])
    rec["history_json"]["columns"][2] = {"values": [[1.0]]}  # a run-length pair without its count
    lines[n] = json.dumps(rec)
    (tmp_path / LEGACY_ARCHIVE_NAME).write_bytes(bz2.compress(("\n".join(lines) + "\n").encode()))
    with pytest.raises(StoreError, match=f"line {n + 1} is damaged .*ValueError"):
        load_archive(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [LEGACY_ARCHIVE_NAME]


_PREPARED = """
import sys
from mtjo_bench.framework import cli, report

real = report.build_reports

def build_reports(*args, **kwargs):
    # every reporter's modules are loaded before any report is built: during the rebuild
    missing = [m for m in ("matplotlib", "mtjo_bench.plugins.reporters.full", "mtjo_bench.plugins.reporters.paper",
                           "mtjo_bench.plugins.reporters.fixed_target") if m not in sys.modules]
    print("missing:", missing)
    return real(*args, **kwargs)

report.build_reports = build_reports
sys.exit(cli.main(["report", sys.argv[1]]))
"""


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_report_loads_the_reporters_modules_while_it_rebuilds_the_database(committed, tmp_path):
    import subprocess
    import sys

    _, out = committed
    clone = tmp_path / "clone"
    clone.mkdir()
    shutil.copy(out / ARCHIVE_NAME, clone)
    done = subprocess.run([sys.executable, "-c", _PREPARED, str(clone)], capture_output=True, text=True,
                          timeout=1800, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "missing: []" in done.stdout and "rebuilt results.sqlite" in done.stdout
    assert (clone / "report" / "report.md").is_file()


def _archive_only(out: Path, folder: Path) -> Path:
    folder.mkdir()
    shutil.copy(out / ARCHIVE_NAME, folder)
    return folder


def test_a_rebuilding_process_that_dies_is_one_error(committed, tmp_path, capsys, monkeypatch):
    import os

    from mtjo_bench.framework import cli

    _, out = committed
    folder = _archive_only(out, tmp_path / "f")
    monkeypatch.setattr(cli, "_rebuild_in_child", lambda folder, send: os._exit(3))  # killed, say
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mtjo-bench: error:") and "ended with code 3" in err and err.count("\n") == 1
    assert sorted(p.name for p in folder.iterdir()) == [ARCHIVE_NAME]


class _TwoArguments(Exception):
    """Pickles, but does not unpickle (its constructor wants two arguments)."""

    def __init__(self, what, where):
        super().__init__(f"{what} at {where}")


@pytest.mark.parametrize("error, text", [("local", "Local: the disk said no"),
                                         ("two", "_TwoArguments: the disk said no at sector 7")])
def test_a_rebuild_error_that_cannot_travel_arrives_as_its_text(committed, tmp_path, monkeypatch, error, text):
    from mtjo_bench.framework import archive

    class Local(Exception):  # a local class: the child cannot pickle it
        pass

    def fails(folder):
        raise Local("the disk said no") if error == "local" else _TwoArguments("the disk said no", "sector 7")

    _, out = committed
    folder = _archive_only(out, tmp_path / "f")
    monkeypatch.setattr(archive, "restore_if_needed", fails)
    with pytest.raises(RuntimeError, match=text):
        main(["report", str(folder)])


def test_an_interrupted_rebuild_leaves_nothing_behind(committed, tmp_path, monkeypatch):
    from mtjo_bench.framework import archive

    def interrupted(conn):
        raise KeyboardInterrupt

    _, out = committed
    folder = _archive_only(out, tmp_path / "f")
    monkeypatch.setattr(archive, "damaged_json_rows", interrupted)  # after the inserts, before the rename
    with pytest.raises(KeyboardInterrupt):
        load_archive(folder)
    assert sorted(p.name for p in folder.iterdir()) == [ARCHIVE_NAME]


def test_reporters_are_prepared_only_beside_a_rebuild_and_a_failure_waits_for_its_reporter(committed, tmp_path,
                                                                                          monkeypatch, capsys):
    from mtjo_bench.framework.registry import get_host

    calls = []

    def broken(cls):
        calls.append(cls.name)
        raise ImportError(f"{cls.name}: a module is missing")

    for name in ("fleets", "markdown"):
        monkeypatch.setattr(get_host().reporters.get(name).obj, "prepare", classmethod(broken))
    _, out = committed
    # markdown is asked for and broken: its error, raised as it starts, fails that reporter
    capsys.readouterr()
    assert main(["report", str(_archive_only(out, tmp_path / "a")), "--reporter", "markdown"]) == 1
    assert "reporter 'markdown' failed: ImportError: markdown: a module is missing" in capsys.readouterr().err
    assert calls == ["markdown"]
    # every reporter is prepared without --reporter; the broken fleets is not used: no harm
    calls.clear()
    folder = _archive_only(out, tmp_path / "b")
    monkeypatch.setattr(get_host().reporters.get("markdown").obj, "prepare", classmethod(lambda cls: None))
    assert main(["report", str(folder)]) == 0
    assert calls == ["fleets"] and (folder / "report" / "report.md").is_file()
    # with its database there is no rebuild to overlap: nothing is prepared (a broken
    # prepare would fail this report)
    calls.clear()
    monkeypatch.setattr(get_host().reporters.get("markdown").obj, "prepare", classmethod(broken))
    assert main(["report", str(folder), "--reporter", "markdown"]) == 0
    assert calls == []


def test_without_fork_the_rebuild_runs_in_a_thread(committed, tmp_path, capsys, monkeypatch):
    import multiprocessing

    _, out = committed
    folder = _archive_only(out, tmp_path / "f")
    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    assert main(["report", str(folder)]) == 0
    assert "rebuilt results.sqlite" in capsys.readouterr().out and (folder / "report" / "report.md").is_file()


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_a_rebuild_waits_for_the_folders_lock_so_two_commands_rebuild_it_once(committed, tmp_path):
    """Two commands on a fresh clone: the one that comes second waits for the first's rebuild
    (held here by the test), then finds the database; neither builds it beside the other."""
    import subprocess
    import sys
    import time

    from mtjo_bench.framework.locks import folder_lock

    _, out = committed
    clone = tmp_path / "clone"
    clone.mkdir()
    shutil.copy(out / ARCHIVE_NAME, clone)
    with folder_lock(clone):
        proc = subprocess.Popen([sys.executable, "-m", "mtjo_bench.framework.cli", "export", str(clone)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(3.0)
        assert proc.poll() is None and not (clone / "results.sqlite").exists()  # waiting, nothing built
        assert not list(clone.glob("results.sqlite*"))
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert "rebuilt results.sqlite" in stdout and (clone / "runs.csv").is_file()


def test_a_database_whose_creation_fails_is_not_left_behind(tmp_path, monkeypatch):
    from mtjo_bench.framework import store

    monkeypatch.setattr(store, "_SCHEMA", "CREATE TABLE broken (;")  # fails as a full disk would, mid-creation
    with pytest.raises(StoreError, match="cannot create the results database .*nothing was stored"):
        ResultStore(tmp_path / "new")
    assert list((tmp_path / "new").iterdir()) == []  # no 0-byte file to refuse the folder for ever


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_two_reports_of_one_folder_take_turns(committed, tmp_path):
    import subprocess
    import sys
    import time

    from mtjo_bench.framework.locks import folder_lock

    _, out = committed
    folder = tmp_path / "f"
    shutil.copytree(out, folder)
    shutil.rmtree(folder / "report")
    (folder / "summary.md").unlink()
    with folder_lock(folder):  # another report of the folder is being built
        proc = subprocess.Popen([sys.executable, "-m", "mtjo_bench.framework.cli", "report", str(folder),
                                 "--reporter", "markdown"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(3.0)
        assert proc.poll() is None and not (folder / "summary.md").exists()  # it waits its turn
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert (folder / "summary.md").is_file()


@pytest.mark.parametrize("damage", [b"", b"\xfd7zXZ\x00 truncated"], ids=["empty", "truncated"])
def test_a_damaged_archive_beside_its_database_is_written_anew_from_it(committed, tmp_path, damage):
    cfgs, out = committed
    folder = tmp_path / "f"
    shutil.copytree(out, folder)
    (folder / ARCHIVE_NAME).write_bytes(damage)
    assert main(["run", *map(str, cfgs), "--out", str(folder), "--executor", "serial", "--quiet", "--no-report",
                 "--archive"]) == 0
    assert (folder / ARCHIVE_NAME).read_bytes() == (out / ARCHIVE_NAME).read_bytes()  # the same content again


def test_a_view_left_by_a_dead_process_is_removed_by_the_next(committed, tmp_path, monkeypatch):
    import subprocess
    import sys
    import tempfile

    from mtjo_bench.framework import archive

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)
    stale = tmp_path / "tmp" / f"mtjo-archived-{dead}-abc"
    alive = tmp_path / "tmp" / f"mtjo-archived-{os.getpid()}-def"
    for d in (stale, alive):
        d.mkdir()
        (d / "results.sqlite").write_bytes(b"x")
    _, out = committed
    folder = tmp_path / "f"
    shutil.copytree(out, folder)
    with ResultStore(folder) as store:  # a change: the database is no longer a copy of the archive
        store.conn.execute("UPDATE runs SET wall_time = wall_time + 1")
        store.conn.commit()
    with archive.archived_view(folder) as view:
        assert view != folder and view.parent == tmp_path / "tmp"
    assert not stale.exists() and alive.exists()  # a live process's view is left alone


def test_a_report_says_when_the_database_has_moved_on_from_the_archive(committed, tmp_path, capsys):
    _, out = committed
    folder = tmp_path / "f"
    shutil.copytree(out, folder)
    assert main(["report", str(folder), "--reporter", "markdown"]) == 0
    assert "warning:" not in capsys.readouterr().err  # the database and the archive agree
    with ResultStore(folder) as store:  # an interrupted run: runs stored, the archive not rewritten
        store.conn.execute("DELETE FROM runs WHERE run_index = 0")
        store.conn.commit()
    assert main(["report", str(folder), "--reporter", "markdown"]) == 0
    err = capsys.readouterr().err
    assert "its database holds 20 runs (20 finished), its archive results.jsonl.xz 24 (24 finished)" in err, err
    assert "the report is built from the archive" in err


def test_a_damaged_archive_beside_a_database_is_named_as_the_users_file(committed, tmp_path, capsys):
    _, out = committed
    folder = tmp_path / "f"
    shutil.copytree(out, folder)
    with ResultStore(folder) as store:  # not a copy of the archive: the report rebuilds a view from it
        store.conn.execute("UPDATE runs SET wall_time = wall_time + 1")
        store.conn.commit()
    (folder / ARCHIVE_NAME).write_bytes(b"not xz")
    assert main(["report", str(folder), "--reporter", "markdown"]) == 2
    err = capsys.readouterr().err
    assert str(folder / ARCHIVE_NAME) in err and "mtjo-archived-" not in err, err
