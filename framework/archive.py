"""The compact, committable form of a results store: ``results.jsonl.xz``.

A results folder that goes into version control (``reports/paper``) holds this file
instead of ``results.sqlite``: the same rows, as sorted JSON lines compressed with xz
(which, like bzip2 and unlike gzip, stores no time stamp).  The file depends only on the
stored results, so rewriting it after a rerun that added nothing leaves it untouched
(SQLite pages and the experiments' update times would not).  When a folder has the
archive but no database, the commands that read or extend a folder rebuild the
database from it first, and ``mtjo-bench run`` rewrites the archive of a folder that
has one (or is given ``--archive``).

What it keeps: every run with its seed, configuration, agents, summary, version, host,
wall time and finish time; every history; the experiments with their configuration
and order; the variant tables.  What it leaves out: the experiments' last-update
time stamps (their order is kept instead).

**Layout 2** (this version writes it): one line per row, each column as the database
holds it, so a JSON column is a JSON string holding the database's text.  Rebuilding
the database is then decompressing, one ``json.loads`` per line and the inserts: no
JSON is decoded and encoded again (that took two thirds of the rebuild of the paper
replication, 4,600 runs, with layout 1).  A configuration's parameters are written once
per configuration hash, not once per run.  xz at its strongest preset decompresses
about twice as fast as bzip2 and makes up for most of the larger text.  Since the texts
are copied unread, the rebuilt database's JSON is checked as a store's is when opened
(:func:`~mtjo_bench.framework.store.damaged_json_rows`) before it replaces anything.

**Layout 1** (``results.jsonl.bz2``, written up to this version) is still read: it
stored the JSON columns decoded and the histories column-wise as run lengths.  The
next rewrite of such a folder (``mtjo-bench run`` on it) replaces it with layout 2.

**History precision, on request.**  By default the archive is lossless.  Written with
``history_digits = N`` (``mtjo-bench run --archive-digits N``), the best-so-far values of
the convergence histories (one per agent and iteration) are kept to N significant
digits; a run's final results (best fitness, violation, decision vector, cost
components, summary) always stay exact.  The paper replication uses 6: its costs are
in the hundreds and thousands, its tables show four significant digits.  Do not round
where a history is read near an optimum (the BBOB fixed-target targets go down to
1e-8): keep those lossless.  The choice is written in the archive's header and kept by
every later rewrite; rounding is idempotent, so an archive rewritten from a database
rebuilt from it is the same.  A folder that has an archive is reported from the
archive's content (:func:`archived_view`), so its report is the one anyone rebuilds
from the committed files; the folder's own ``results.sqlite`` keeps full precision.
"""

from __future__ import annotations

import bz2
import contextlib
import hashlib
import json
import lzma
import math
import os
import shutil
import sqlite3
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

from .errors import StoreError
from .locks import folder_lock
from .store import _SCHEMA, DB_NAME, SCHEMA_VERSION, ResultStore, damaged_json_rows

__all__ = ["ARCHIVE_NAME", "LEGACY_ARCHIVE_NAME", "archive_path", "archive_digits", "write_archive", "load_archive",
           "restore_if_needed", "has_archive", "archived_view"]

ARCHIVE_NAME = "results.jsonl.xz"
#: the layout-1 archive's name (read, and replaced by :data:`ARCHIVE_NAME` when rewritten)
LEGACY_ARCHIVE_NAME = "results.jsonl.bz2"
_FORMAT = "mtjo-bench results archive"
_LAYOUT = 2  # columns as the database holds them; configs once per hash
_LAYOUTS = (1, 2)  # what load_archive reads
#: xz's strongest preset: the slow compression is paid only when the results changed
_XZ_PRESET = 9 | lzma.PRESET_EXTREME
#: the dictionary of that preset (64 MiB; its compressor needs about ten times that)
_XZ_DICT_MAX = 1 << 26
#: the range of ``history_digits`` (None: lossless)
DIGITS_RANGE = (3, 17)

# table -> (columns in schema order, ORDER BY, columns holding JSON text)
_TABLES: dict[str, tuple[tuple[str, ...], str, tuple[str, ...]]] = {
    "experiments": (("name", "source", "config_json"), "updated, name", ("config_json",)),
    "variants": (("experiment", "problem", "label", "position", "config_hash", "config_json"),
                 "experiment, problem, label", ("config_json",)),
    "runs": (("key", "config_hash", "run_index", "experiment", "problem", "label", "params_json", "seed_entropy",
              "spawn_key", "status", "error", "total_fitness", "agents_json", "summary_json", "iterations",
              "evaluations", "wall_time", "version", "host", "finished"), "key",
             ("params_json", "spawn_key", "agents_json", "summary_json")),
    "histories": (("key", "agent", "history_json"), "key, agent", ("history_json",)),
}


def _dumps(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def archive_path(folder: str | Path) -> Path | None:
    """The archive of ``folder``: ``results.jsonl.xz``, else a layout-1 ``results.jsonl.bz2``, else None."""
    folder = Path(folder)
    for name in (ARCHIVE_NAME, LEGACY_ARCHIVE_NAME):
        if (folder / name).is_file():
            return folder / name
    return None


def has_archive(folder: str | Path) -> bool:
    return archive_path(folder) is not None


def _decompress(src: Path, data: bytes) -> bytes:
    return bz2.decompress(data) if src.name.endswith(".bz2") else lzma.decompress(data, format=lzma.FORMAT_XZ)


def _unreadable(src: Path, e: BaseException) -> StoreError:
    return StoreError(f"{src}: not a readable results archive ({e}); restore it from version control")


# -- layout 1 (read only) ------------------------------------------------------------

def _unrle(pairs: list[list[Any]]) -> list[Any]:
    return [v for v, n in pairs for _ in range(n)]


def _decode_column(col: dict[str, Any]) -> list[Any]:
    if "steps" in col:
        steps = _unrle(col["steps"])
        out = [steps[0]]
        for d in steps[1:]:
            out.append(out[-1] + d)
        return out
    return _unrle(col["values"])


def _decode_history(enc: dict[str, Any]) -> list[list[Any]]:
    """A layout-1 history: rows as given, or columns of run lengths (of the values, or of
    their steps, summed back in order)."""
    if "rows" in enc:
        return enc["rows"]
    cols = [_decode_column(c) for c in enc["columns"]]
    return [list(r) for r in zip(*cols)] if cols else [[] for _ in range(enc["n"])]


def _layout1_row(rec: dict[str, Any], cols: tuple[str, ...], json_cols: tuple[str, ...]) -> tuple:
    if rec["table"] == "histories":
        rec["history_json"] = _decode_history(rec["history_json"])
    return tuple(_dumps(rec[c]) if c in json_cols else rec[c] for c in cols)


# -- layout 2 --------------------------------------------------------------------------

def _rounded(v: Any, digits: int) -> Any:
    """``v`` to ``digits`` significant digits (a finite non-integral float; else ``v``)."""
    if type(v) is float and math.isfinite(v) and not v.is_integer():
        return float(f"{v:.{digits}g}")
    return v


def _round_history(rows: list[list[Any]], digits: int) -> list[list[Any]]:
    """A convergence history with the values after the first two columns (iteration,
    evaluations) rounded to ``digits`` significant digits."""
    return [list(r[:2]) + [_rounded(v, digits) for v in r[2:]] for r in rows]


def _layout2_row(rec: dict[str, Any], cols: tuple[str, ...], json_cols: tuple[str, ...]) -> tuple:
    row = tuple(rec[c] for c in cols)
    for c in json_cols:
        if type(rec[c]) is not str:
            raise TypeError(f"column {c} holds {type(rec[c]).__name__}, not the database's JSON text")
    return row


def _lines(conn: sqlite3.Connection, digits: int | None) -> Iterator[str]:
    head: dict[str, Any] = {"format": _FORMAT, "schema_version": SCHEMA_VERSION, "layout": _LAYOUT}
    if digits is not None:
        head["history_digits"] = digits
    yield _dumps(head)
    # a configuration's parameters once, not once per run (every run of a hash has the same)
    configs: dict[str, str] = {}
    for h, params in conn.execute("SELECT config_hash, MIN(params_json) FROM runs GROUP BY config_hash "
                                  "ORDER BY config_hash"):
        configs[h] = params
        yield _dumps({"table": "configs", "config_hash": h, "params_json": params})
    for table, (cols, order, _) in _TABLES.items():
        for pos, row in enumerate(conn.execute(f"SELECT {', '.join(cols)} FROM {table} ORDER BY {order}")):
            rec: dict[str, Any] = {"table": table, **dict(zip(cols, row))}
            if table == "experiments":
                rec["order"] = pos
            elif table == "runs" and configs.get(rec["config_hash"]) == rec["params_json"]:
                del rec["params_json"]  # the configuration's, above
            elif table == "histories" and digits is not None:
                rec["history_json"] = _dumps(_round_history(json.loads(rec["history_json"]), digits))
            yield _dumps(rec)


def _header(src: Path, first: str) -> dict[str, Any]:
    try:
        head = json.loads(first)
    except json.JSONDecodeError:
        head = None
    if (not isinstance(head, dict) or head.get("format") != _FORMAT or head.get("schema_version") != SCHEMA_VERSION
            or type(head.get("layout")) is not int or head["layout"] not in _LAYOUTS):
        raise StoreError(f"{src}: not a results archive of schema version {SCHEMA_VERSION} (header {first[:200]!r}); "
                         "use the mtjo-bench version that wrote it")
    return head


def archive_digits(folder: str | Path) -> int | None:
    """The ``history_digits`` of ``folder``'s archive (None: lossless, or no archive)."""
    src = archive_path(folder)
    if src is None:
        return None
    opener = bz2.open if src.name.endswith(".bz2") else lzma.open
    try:
        with opener(src, "rt", encoding="utf-8") as f:
            first = f.readline()
    except (OSError, ValueError, EOFError, lzma.LZMAError) as e:
        raise _unreadable(src, e) from None
    return _header(src, first).get("history_digits")


_KEEP = object()


def _archive_text(src: Path) -> str | None:
    """The text of the archive ``src`` (None when it cannot be read)."""
    try:
        return _decompress(src, src.read_bytes()).decode("utf-8")
    except (OSError, ValueError, EOFError, lzma.LZMAError, UnicodeDecodeError):
        return None


def _xz(data: bytes) -> bytes:
    """``data`` compressed with :data:`_XZ_PRESET`, its dictionary cut to the smallest power
    of two that holds ``data`` (4 KiB at least): the same compression, with the memory and
    time of a small archive's compression scaling with its size."""
    size = min(_XZ_DICT_MAX, max(1 << 12, 1 << max(0, (len(data) - 1).bit_length())))
    return lzma.compress(data, format=lzma.FORMAT_XZ,
                         filters=[{"id": lzma.FILTER_LZMA2, "preset": _XZ_PRESET, "dict_size": size}])


def write_archive(folder: str | Path, history_digits: Any = _KEEP) -> Path:
    """Write ``folder/results.jsonl.xz`` from ``folder/results.sqlite``; return its path.

    ``history_digits``: significant digits of the histories' best-so-far values (None:
    lossless); by default the existing archive's choice, lossless for a new one.  An
    archive that already holds these lines is not rewritten (not even its modification
    time moves).  The file is written to a temporary name and renamed, so a failure
    leaves the old archive in place; a layout-1 archive beside it is removed once the
    new one is in place.
    """
    folder = Path(folder)
    target = folder / ARCHIVE_NAME
    try:
        kept = archive_digits(folder)
    except StoreError:
        # an unreadable archive (empty, truncated) beside the database it is written from: the
        # database holds every run, so the archive is written anew from it (lossless, its digits unknown)
        kept = None
    digits = kept if history_digits is _KEEP else history_digits
    if digits is not None and not (DIGITS_RANGE[0] <= int(digits) <= DIGITS_RANGE[1]):
        raise StoreError(f"history_digits = {digits} is out of range: use {DIGITS_RANGE[0]}-{DIGITS_RANGE[1]} "
                         "significant digits, or none for a lossless archive")
    # a database rebuilt from the archive in place, written again at the same precision,
    # holds exactly what the new archive holds: it stays the archive's copy (is_unchanged_copy)
    copy = is_unchanged_copy(folder) and digits == kept
    with ResultStore(folder, create=False) as store:
        text = "\n".join(_lines(store.conn, None if digits is None else int(digits))) + "\n"
    legacy = folder / LEGACY_ARCHIVE_NAME
    # unchanged: compared as text, so another xz version never rewrites it
    if not (target.is_file() and _archive_text(target) == text):
        tmp = target.with_name(target.name + ".tmp")
        try:
            tmp.write_bytes(_xz(text.encode("utf-8")))
            tmp.replace(target)
        except OSError as e:
            tmp.unlink(missing_ok=True)
            raise StoreError(f"{target}: cannot write the results archive ({e.strerror}); the results database "
                             "is intact. Free space or fix the folder's permissions, then rerun.") from None
    legacy.unlink(missing_ok=True)
    if copy:
        _set_copy_digest(folder / DB_NAME, hashlib.sha256(target.read_bytes()).hexdigest())
    return target


def load_archive(folder: str | Path, archive: Path | None = None) -> int:
    """Build ``folder/results.sqlite`` from the folder's archive (:func:`archive_path`), or
    from the archive file ``archive`` where it is; return the number of runs.

    Refuses to touch an existing database.
    """
    folder = Path(folder)
    src, db = archive if archive is not None else archive_path(folder), folder / DB_NAME
    if src is None:
        raise StoreError(f"{folder}: no results archive ({ARCHIVE_NAME}) to rebuild the database from")
    if db.exists():
        raise StoreError(f"{db}: a results database exists already; the archive {src.name} was not loaded "
                         "(move the database away to rebuild it from the archive)")
    try:
        raw = src.read_bytes()
        text = _decompress(src, raw).decode("utf-8")
    except (OSError, ValueError, EOFError, lzma.LZMAError, UnicodeDecodeError) as e:
        raise _unreadable(src, e) from None
    lines = text.splitlines()
    head = _header(src, lines[0] if lines else "")
    to_row = _layout1_row if head["layout"] == 1 else _layout2_row
    rows: dict[str, list[tuple]] = {t: [] for t in _TABLES}
    configs: dict[str, Any] = {}
    for n, line in enumerate(lines[1:], start=2):
        try:
            rec = json.loads(line)
            table = rec["table"]
            if table == "configs":
                configs[rec["config_hash"]] = rec["params_json"]
                continue
            if table == "runs" and "params_json" not in rec:
                rec["params_json"] = configs[rec["config_hash"]]
            cols, _, json_cols = _TABLES[table]
            row = to_row(rec, cols, json_cols)
            if table == "experiments":
                row = (*row, float(rec["order"]))  # the order of the experiments, in place of their update times
        except (ValueError, KeyError, TypeError, IndexError, AttributeError) as e:
            raise StoreError(f"{src}: line {n} is damaged ({e!r}); restore the file from version control") from None
        rows[table].append(row)
    tmp = folder / (DB_NAME + ".loading")
    tmp.unlink(missing_ok=True)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        # build under a temporary name: an interrupted load never leaves a half-filled store behind
        conn = sqlite3.connect(tmp)
        try:
            conn.executescript(_SCHEMA)
            with conn:
                conn.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
                conn.executemany("INSERT INTO experiments VALUES (?,?,?,?)", rows["experiments"])
                for table in ("variants", "runs", "histories"):
                    width = len(_TABLES[table][0])
                    conn.executemany(f"INSERT INTO {table} VALUES ({','.join('?' * width)})", rows[table])
                _mark_as_copy(conn, hashlib.sha256(raw).hexdigest())
            # layout 2 copies the JSON texts unread: an archive that holds one the store
            # cannot decode is refused here, not left behind as a damaged database
            bad = damaged_json_rows(conn) if head["layout"] != 1 else {}
        finally:
            conn.close()
        if bad:
            where = "; ".join(f"{t}: {len(k)} row(s), e.g. {sorted(k)[0]!r}" for t, k in bad.items())
            raise StoreError(f"{src}: the archive holds unreadable JSON ({where}); restore the file from version "
                             "control")
        tmp.replace(db)
    except BaseException as e:  # failed or interrupted (Ctrl-C): no half-built database left behind
        tmp.unlink(missing_ok=True)
        if isinstance(e, (sqlite3.IntegrityError, sqlite3.InterfaceError, sqlite3.ProgrammingError, OverflowError)):
            # rows the schema refuses (a missing value, a repeated key, a wrong type)
            raise StoreError(f"{src}: the archive holds rows the results database cannot take ({e}); restore the "
                             "file from version control") from None
        if isinstance(e, (OSError, sqlite3.Error)):
            raise StoreError(f"{db}: cannot rebuild the results database from {src.name} ({e}); "
                             "free space or fix the folder's permissions, then rerun") from None
        raise
    return len(rows["runs"])


def restore_if_needed(folder: str | Path) -> int | None:
    """Rebuild the database of ``folder`` from its archive when only the archive is there.

    Returns the number of runs loaded, or ``None`` when nothing had to be done.
    """
    folder = Path(folder)
    if has_archive(folder) and not (folder / DB_NAME).exists():
        # two commands on a fresh clone rebuild it once: the second waits, then finds the database
        with folder_lock(folder):
            if not (folder / DB_NAME).exists():
                return load_archive(folder)
    return None


# A database built by load_archive holds exactly the archive's content.  It records the
# archive's digest in meta, and triggers delete that record at the first change to a
# results table, so "built from this archive and not changed since" can be read back
# (archived_view then reads the folder itself instead of rebuilding the archive again).
_COPY_KEY = "built_from_archive_sha256"
_COPY_TRIGGER = "archive_copy_changed"


def _mark_as_copy(conn: sqlite3.Connection, digest: str) -> None:
    conn.execute("INSERT INTO meta VALUES (?, ?)", (_COPY_KEY, digest))
    for table in _TABLES:
        for event in ("INSERT", "UPDATE", "DELETE"):
            conn.execute(f"CREATE TRIGGER {_COPY_TRIGGER}_{table}_{event.lower()} AFTER {event} ON {table} "
                         f"BEGIN DELETE FROM meta WHERE key = '{_COPY_KEY}'; END")


def _set_copy_digest(db: Path, digest: str) -> None:
    """Record ``digest`` as the archive the database ``db`` is a copy of (its results
    tables are untouched, so the triggers keep watching them)."""
    try:
        conn = sqlite3.connect(db)
        try:
            with conn:
                conn.execute("UPDATE meta SET value = ? WHERE key = ?", (digest, _COPY_KEY))
        finally:
            conn.close()
    except sqlite3.Error as e:
        raise StoreError(f"{db}: the archive was written, but the database could not record it ({e}); "
                         "delete results.sqlite: the next command rebuilds it from the archive") from None


def is_unchanged_copy(folder: str | Path) -> bool:
    """True when ``folder``'s database was built from its archive, as the archive is now,
    and no results table has changed since (read-only; any doubt answers False)."""
    folder = Path(folder)
    db, src = folder / DB_NAME, archive_path(folder)
    if src is None or not db.is_file():
        return False
    try:
        conn = sqlite3.connect(db.resolve().as_uri() + "?mode=ro", uri=True)
        try:
            row = conn.execute("SELECT value FROM meta WHERE key = ?", (_COPY_KEY,)).fetchone()
            triggers = conn.execute("SELECT COUNT(*) FROM sqlite_master WHERE type = 'trigger' AND name LIKE ?",
                                    (_COPY_TRIGGER + "%",)).fetchone()[0]
        finally:
            conn.close()
    except sqlite3.Error:
        return False
    return (row is not None and triggers == 3 * len(_TABLES)
            and row[0] == hashlib.sha256(src.read_bytes()).hexdigest())


_VIEW_PREFIX = "mtjo-archived-"


def _remove_stale_views() -> None:
    """Remove the temporary views left by processes that died (kill -9 during a report): their
    folder names carry the pid of the process that made them."""
    for old in Path(tempfile.gettempdir()).glob(f"{_VIEW_PREFIX}*-*"):
        pid = old.name[len(_VIEW_PREFIX):].split("-", 1)[0]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(old, ignore_errors=True)
        except PermissionError:  # another user's process, alive
            pass


def _run_counts(db: Path) -> tuple[int, int]:
    """(runs, finished runs) in the database ``db``."""
    # closed, not only committed (what sqlite3's own context manager does)
    with contextlib.closing(sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)) as conn:
        n, ok = conn.execute("SELECT COUNT(*), COALESCE(SUM(status = 'ok'), 0) FROM runs").fetchone()
    return int(n), int(ok)


@contextmanager
def archived_view(folder: str | Path,
                  on_stale: Callable[[tuple[int, int], tuple[int, int]], None] | None = None) -> Iterator[Path]:
    """A folder holding the results as ``folder``'s archive has them: ``folder`` itself when
    it has no archive (or only the archive), or when its database is an unchanged rebuild
    of the archive (:func:`is_unchanged_copy`), else a temporary folder with a database
    rebuilt from the archive (removed afterwards).  Reports of an archived folder read
    from it, so they equal what a fresh clone rebuilds from the committed archive.
    ``on_stale((runs, finished), (runs, finished))`` is called when the folder's database
    and its archive hold different numbers of runs (the database first).
    """
    folder = Path(folder)
    if not has_archive(folder) or not (folder / DB_NAME).exists() or is_unchanged_copy(folder):
        yield folder
        return
    _remove_stale_views()
    tmp = Path(tempfile.mkdtemp(prefix=f"{_VIEW_PREFIX}{os.getpid()}-"))
    try:
        src = archive_path(folder)
        assert src is not None
        load_archive(tmp, src)  # read where it is: a damaged archive is named as the user's file
        if on_stale is not None:  # the folder's database moved on (an interrupted run): the caller says so
            try:
                here, archived = _run_counts(folder / DB_NAME), _run_counts(tmp / DB_NAME)
            except sqlite3.Error:  # the folder's own database is read and judged by the store
                here = archived = (0, 0)
            if here != archived:
                on_stale(here, archived)
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
