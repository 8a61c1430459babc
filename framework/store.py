"""The results store: one embedded SQLite database per output folder.

Every finished run is written the moment it finishes, in one transaction (run row
and its convergence history together), by the single parent process.  The key of
a run is unique: a rerun skips runs already stored as ``ok`` and retries failed
ones in place, so no run is ever duplicated.  WAL journaling keeps the database
intact when the process is killed mid-experiment.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import secrets
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import pandas as pd

from .errors import StoreError
from .locks import folder_lock
from .runconfig import RunConfig
from .runs import RunResult, RunSpec
from .values import dumps_strict, loads_strict

__all__ = ["ResultStore", "RunRecord", "VariantRecord", "SCHEMA_VERSION", "DB_NAME"]

SCHEMA_VERSION = 1
DB_NAME = "results.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS experiments (
    name TEXT PRIMARY KEY, source TEXT, config_json TEXT NOT NULL, updated REAL NOT NULL);
CREATE TABLE IF NOT EXISTS variants (
    experiment TEXT NOT NULL, problem TEXT NOT NULL, label TEXT NOT NULL, position INTEGER NOT NULL,
    config_hash TEXT NOT NULL, config_json TEXT NOT NULL,
    PRIMARY KEY (experiment, problem, label));
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY, config_hash TEXT NOT NULL, run_index INTEGER NOT NULL,
    experiment TEXT NOT NULL, problem TEXT NOT NULL, label TEXT NOT NULL,
    params_json TEXT NOT NULL, seed_entropy TEXT NOT NULL, spawn_key TEXT NOT NULL,
    status TEXT NOT NULL, error TEXT NOT NULL DEFAULT '',
    total_fitness REAL, agents_json TEXT NOT NULL DEFAULT '[]', summary_json TEXT NOT NULL DEFAULT '{}',
    iterations INTEGER, evaluations INTEGER, wall_time REAL,
    version TEXT NOT NULL, host TEXT NOT NULL, finished REAL NOT NULL);
CREATE INDEX IF NOT EXISTS runs_by_hash ON runs (config_hash, run_index);
CREATE TABLE IF NOT EXISTS histories (
    key TEXT NOT NULL, agent INTEGER NOT NULL, history_json TEXT NOT NULL,
    PRIMARY KEY (key, agent));
"""


_dumps = dumps_strict


@dataclass(frozen=True, kw_only=True)
class VariantRecord:
    """One row of ``variants``: which configuration a (problem, label) of an experiment runs."""

    problem: str
    label: str
    position: int  # order of the pair in the experiment file
    config_hash: str
    config: RunConfig


@dataclass(frozen=True, kw_only=True)
class RunRecord:
    """One row of ``runs``, field for column (JSON columns already encoded)."""

    key: str
    config_hash: str
    run_index: int
    experiment: str
    problem: str
    label: str
    params_json: str  # the run's RunConfig.as_dict()
    seed_entropy: str
    spawn_key: str  # JSON list
    status: str  # "ok" | "failed"
    error: str
    total_fitness: float | None  # sum over agents; inf if any is not finite; None if failed
    agents_json: str
    summary_json: str
    iterations: int | None
    evaluations: int | None
    wall_time: float
    version: str
    host: str  # machine name
    finished: float  # Unix time

    @classmethod
    def from_result(cls, res: RunResult) -> "RunRecord":
        s: RunSpec = res.spec
        total = None
        known = res.status == "ok" or res.progress_known
        if res.status == "ok":
            fits = [float(a["fitness"]) for a in res.agents]
            total = math.fsum(fits) if all(math.isfinite(f) for f in fits) else math.inf
        return cls(
            key=s.key, config_hash=s.config_hash, run_index=s.run_index, experiment=s.experiment,
            problem=s.problem_label, label=s.label, params_json=_dumps(s.config.as_dict()),
            seed_entropy=str(s.seed_entropy), spawn_key=_dumps(list(s.spawn_key)), status=res.status,
            error=res.error, total_fitness=total, agents_json=_dumps(res.agents), summary_json=_dumps(res.summary),
            # a failed run whose progress is unknown (its worker died) has no counts: NULL, not 0
            iterations=res.iterations if known else None, evaluations=res.evaluations if known else None,
            wall_time=res.wall_time, version=res.version, host=platform.node(), finished=time.time(),
        )


def _insert(table: str, fields: Iterable[str]) -> str:
    names = list(fields)
    return f"INSERT INTO {table} ({', '.join(names)}) VALUES ({', '.join(':' + n for n in names)})"


_INSERT_RUN = _insert("runs", [f.name for f in dataclasses.fields(RunRecord)])
_INSERT_VARIANT = _insert("variants", ["experiment", "problem", "label", "position", "config_hash", "config_json"])


_TABLES = ("meta", "experiments", "variants", "runs", "histories")

# which process computes which run: a row per claimed run, deleted when the run is stored
# or the process ends; a claim of a dead process on this host is stale and taken over
_CLAIMS = """
CREATE TABLE IF NOT EXISTS claims (
    key TEXT PRIMARY KEY, config_hash TEXT NOT NULL, run_index INTEGER NOT NULL,
    owner TEXT NOT NULL, host TEXT NOT NULL, pid INTEGER NOT NULL, claimed REAL NOT NULL);
"""

# (table, key column, JSON columns) checked for damage
_JSON_COLUMNS = (
    ("runs", "key", ("params_json", "spawn_key", "agents_json", "summary_json")),
    ("histories", "key", ("history_json",)),
    ("experiments", "name", ("config_json",)),
    ("variants", "experiment", ("config_json",)),
)


class _EveryRun(dict):
    """:meth:`ResultStore.run_limits` when the experiments table cannot be read while salvaging:
    no limit is known, every readable run is kept."""


_EVERY_RUN = _EveryRun()


def _agents_fit(v: Any) -> bool:
    return isinstance(v, list) and all(isinstance(a, dict) and {"agent", "fitness", "violation"} <= a.keys()
                                       for a in v)


def _variant_fits(v: Any) -> bool:
    return isinstance(v, dict) and all(isinstance(v.get(k), dict) for k in ("problem", "algorithm", "budget"))


#: (table, column) -> (SQL that is true for a well-formed JSON value of the wrong shape, the same
#: test in Python on the decoded value: True when it fits).  The shapes the readers index into
_SHAPES: dict[tuple[str, str], tuple[str, Callable[[Any], bool]]] = {
    # the big columns by their first character only (this project writes compact JSON), which costs
    # next to nothing over thousands of rows; the readers check the elements of each value they decode
    ("runs", "agents_json"): ("substr(agents_json, 1, 1) != '[' OR (agents_json != '[]' AND "
                              "instr(agents_json, '\"fitness\"') = 0)", _agents_fit),
    ("runs", "summary_json"): ("substr(summary_json, 1, 1) != '{' AND summary_json != 'null'",
                               lambda v: v is None or isinstance(v, dict)),
    ("histories", "history_json"): ("substr(history_json, 1, 1) != '['", lambda v: isinstance(v, list)),
    ("experiments", "config_json"): ("json_type(config_json) != 'object' OR json_type(config_json, '$.runs') "
                                     "IS NOT 'integer'",
                                     lambda v: isinstance(v, dict) and type(v.get("runs")) is int),
    ("variants", "config_json"): ("json_type(config_json) != 'object' OR json_type(config_json, '$.problem') IS NOT "
                                  "'object' OR json_type(config_json, '$.algorithm') IS NOT 'object' OR "
                                  "json_type(config_json, '$.budget') IS NOT 'object'", _variant_fits),
}


def damaged_json_rows(conn: sqlite3.Connection) -> dict[str, set[str]]:
    """Keys of the rows whose JSON cannot be decoded, by table: SQLite's ``json_valid``
    first (in C, over every row), Python's decoder for the rows it rejects (stores written
    before strict JSON hold ``NaN`` / ``Infinity`` tokens, which Python reads).  Raises
    :class:`sqlite3.DatabaseError` (naming the table) when a table cannot be read."""
    out: dict[str, set[str]] = {}
    for table, keycol, cols in _JSON_COLUMNS:
        cond = " OR ".join(f"NOT json_valid({c})" for c in cols)
        # well-formed JSON of a shape no reader can use (an object where a list of agents belongs ...),
        # in the same pass over the table (json_type needs valid JSON: CASE keeps it from the others)
        shaped = " OR ".join(f"CASE WHEN json_valid({c}) THEN ({_SHAPES[(table, c)][0]}) ELSE 0 END"
                             for c in cols if (table, c) in _SHAPES) or "0"
        try:
            rows = conn.execute(f"SELECT {keycol}, ({shaped}), {', '.join(cols)} FROM {table} "
                                f"WHERE ({cond}) OR ({shaped})").fetchall()
        except sqlite3.DatabaseError as e:
            raise type(e)(f"reading {table}: {e}") from None
        for key, wrong, *texts in rows:
            try:
                if wrong:
                    raise ValueError("wrong shape")
                for c, t in zip(cols, texts):
                    v = loads_strict(t)
                    if (table, c) in _SHAPES and not _SHAPES[(table, c)][1](v):
                        raise ValueError("wrong shape")
            except (TypeError, ValueError):
                out.setdefault(table, set()).add(str(key))
    return out


#: what a path present on one side only shows as its value on the other
_ABSENT = object()


def _changes(old: Any, new: Any, prefix: str = "", *, top: frozenset[str] = frozenset()) -> list[tuple[str, Any, Any]]:
    """``(dotted path, old value, new value)`` where two plain JSON values differ; a key on one
    side only has :data:`_ABSENT` on the other; top-level keys in ``top`` are ignored."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new), key=str):
            if not prefix and k in top:
                continue
            path = f"{prefix}.{k}" if prefix else str(k)
            if k not in old or k not in new:
                out.append((path, old.get(k, _ABSENT), new.get(k, _ABSENT)))
            else:
                out += _changes(old[k], new[k], path)
        return out
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [c for i, (a, b) in enumerate(zip(old, new)) for c in _changes(a, b, f"{prefix}[{i}]")]
    same = old == new or (isinstance(old, float) and isinstance(new, float) and math.isnan(old) and math.isnan(new))
    return [] if same else [(prefix or "<top level>", old, new)]


def _changed_keys(old: Any, new: Any) -> list[str]:
    """Dotted paths at which two experiment tables differ (``description`` and ``reporters`` ignored)."""
    return [p for p, _, _ in _changes(old, new, top=frozenset({"description", "reporters"}))]


def _shown_value(v: Any, width: int = 24) -> str:
    if v is _ABSENT:
        return "absent"
    text = v if isinstance(v, str) else dumps_strict(v)
    return text if len(text) <= width else text[:width - 3] + "..."


def describe_changes(old: Any, new: Any, most: int = 3) -> str:
    """The first ``most`` differences of two run configurations, ``"path: old -> new"`` each, shortened."""
    found = _changes(old, new)
    text = ", ".join(f"{p}: {_shown_value(a)} -> {_shown_value(b)}" for p, a, b in found[:most])
    return text + (f", and {len(found) - most} more" if len(found) > most else "")


def _alive(host: str, pid: int, claimed: float | None = None) -> bool:
    """Whether the process that made a claim at time ``claimed`` may still run.

    A process on another host is assumed alive.  On this host a claim's process is dead
    when no process has its pid, when it is a zombie (killed, not yet reaped), or when the
    process with that pid started after the claim was made (the pid was reused: a
    container whose CLI is PID 1 every time, say; this process itself then).
    """
    if host != platform.node():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    started, state = _process_start(pid)
    if state == "Z":
        return False
    return not (claimed is not None and started is not None and started > claimed + 2.0)  # /proc: 1 s steps


def _writable(folder: Path) -> bool:
    """Whether files can be made in ``folder`` (``os.access`` says yes to root even where an
    immutable attribute or a read-only mount says no: this tries)."""
    if not os.access(folder, os.W_OK):
        return False
    if not hasattr(os, "geteuid") or os.geteuid() != 0:  # for other users os.access tells the truth
        return True
    probe = folder / f".mtjo-write-probe-{os.getpid()}"
    try:
        probe.touch()
    except OSError:
        return False
    probe.unlink(missing_ok=True)
    return True


def _process_start(pid: int) -> tuple[float | None, str | None]:
    """When process ``pid`` started (epoch seconds) and its state letter, from /proc (Linux);
    (None, None) where /proc does not say."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        boot = next(float(line.split()[1]) for line in Path("/proc/stat").read_text().splitlines()
                    if line.startswith("btime "))
    except (OSError, StopIteration, ValueError, IndexError):
        return None, None
    fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) ": state is field 3, starttime field 22
    try:
        return boot + int(fields[19]) / os.sysconf("SC_CLK_TCK"), fields[0]
    except (IndexError, ValueError, OSError):
        return None, fields[0] if fields else None


def _copy_on_write() -> bool:
    """Whether pandas copies a frame's data on write (always from pandas 3)."""
    if int(pd.__version__.split(".")[0]) >= 3:
        return True
    try:
        return pd.get_option("mode.copy_on_write") is True
    except (KeyError, pd.errors.OptionError):
        return False


class ResultStore:
    """SQLite store in ``folder/results.sqlite``.

    Opening checks the file before anything is written to it: a 0-byte file, a
    foreign or newer schema, a missing table, a page that fails ``PRAGMA quick_check``
    or a row of unreadable JSON is refused with one line saying what is wrong and how
    to save the intact runs.  ``create=False`` only reads (report, export);
    ``salvage=True`` (export) reads past damaged rows, skipping and counting them in
    :attr:`damaged`.
    """

    def __init__(self, folder: str | Path, *, create: bool = True, salvage: bool = False) -> None:
        self.folder = Path(folder)
        self.path = self.folder / DB_NAME
        self.create = create  # run's store (True) or a reader's (show, report, export)
        self.salvage = salvage
        #: rows skipped as unreadable while reading (``salvage`` only), by table
        self.damaged: dict[str, set[str]] = {}
        #: frames already read, by (reader's name, experiment), with the database state they were read at
        self._frames: dict[tuple[str, str | None], tuple[tuple[int, int], pd.DataFrame]] = {}
        #: damage found when opening (``salvage`` only): missing tables, integrity-check failures
        self.problems: list[str] = []
        #: salvaging with the experiments table unreadable: no run limit is known, every run is read
        self._no_run_limits = False
        self._owner = f"{platform.node()}:{os.getpid()}:{secrets.token_hex(4)}"
        if create:
            if self.folder.is_symlink() and not self.folder.exists():
                raise StoreError(f"output folder {self.folder} is a symbolic link to {os.readlink(self.folder)}, which "
                                 "does not exist; create that folder or point --out elsewhere")
            try:
                self.folder.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise StoreError(f"cannot create output folder {self.folder}: {e.strerror}. Choose a writable --out folder.") from None
        if not self.folder.is_dir():
            raise StoreError(f"{self.path}: no results database here (run `mtjo-bench run CONFIG --out {self.folder}` first)")
        # one process at a time creates a database: another one started with it waits, then opens it complete
        with folder_lock(self.folder):
            self._open(create)

    def _open(self, create: bool) -> None:
        exists = self.path.exists()
        if not create and not exists:
            raise StoreError(f"{self.path}: no results database here (run `mtjo-bench run CONFIG --out {self.folder}` first)")
        if exists and self.path.is_file() and self.path.stat().st_size == 0:
            raise StoreError(f"{self.path}: the file is empty (0 bytes): it holds no runs, perhaps a truncated copy. "
                             "Restore it from a backup, or delete it to start afresh; it was not modified.")
        if create:
            if not os.access(self.folder, os.W_OK):
                raise StoreError(f"output folder {self.folder} is not writable. Choose a writable --out folder or fix its permissions.")
            if exists and not os.access(self.path, os.W_OK):
                raise StoreError(f"results database {self.path} is not writable. Fix its permissions or choose another --out folder.")
        # nothing below writes to an existing file before _inspect has passed: a refused file
        # is left byte-identical (a read-write connection, unlike a read-only one, removes the
        # -wal / -shm files it opened when it closes)
        self.conn = self._connect(create)
        if exists:
            try:
                self._inspect()
            except BaseException:
                self.conn.close()
                raise
            if not create:
                return
        try:
            if not exists:
                with self.conn:
                    self.conn.executescript(_SCHEMA)
                    self.conn.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            self.conn.executescript(_CLAIMS)
        except sqlite3.DatabaseError as e:
            self.conn.close()
            if not exists:  # a database this call began (a full disk): not left behind half made, or empty
                for leftover in (self.path, *(self.path.with_name(self.path.name + x) for x in ("-journal", "-wal", "-shm"))):
                    leftover.unlink(missing_ok=True)
                raise StoreError(f"{self.path}: cannot create the results database ({e}); nothing was stored. "
                                 "Free space or fix the folder, then rerun the same command.") from None
            raise StoreError(f"{self.path}: cannot open the results database ({e}). {self._where_hint()}") from None

    def _connect(self, create: bool = True) -> sqlite3.Connection:
        wal = self.path.with_name(self.path.name + "-wal")
        try:
            if not create and not _writable(self.folder) and not (wal.exists() and wal.stat().st_size):
                # a read-only folder (a shared mount, an archive of results): SQLite cannot make the -shm file
                # a WAL database is read with, so the file is opened as immutable; with no pending -wal
                # content nothing is hidden by that
                return sqlite3.connect(f"{self.path.resolve().as_uri()}?immutable=1", uri=True, timeout=30.0)
            return sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as e:
            raise StoreError(f"{self.path}: cannot open the results database ({e}). "
                             "Choose a readable, writable --out folder.") from None

    def _where_hint(self) -> str:
        """What to give instead of a folder whose database is not one: a new one for ``run``, a
        results folder for the readers (which have no --out)."""
        if self.create:
            return "Point --out at an empty folder or at a folder written by mtjo-bench"
        return "Give a results folder written by mtjo-bench (or rerun the experiment into a new --out folder)"

    def _recover_hint(self) -> str:
        if self.salvage:
            from .archive import ARCHIVE_NAME  # archive.py imports this module

            return (f"The damaged part cannot be read. The folder's archive ({ARCHIVE_NAME}), if it has one, "
                    "rebuilds the database: move the damaged file aside and run `mtjo-bench report` on the folder. "
                    f"SQLite's own `sqlite3 {self.path} .recover` may save more where the shell supports it. "
                    "The file was not modified.")
        return (f"`mtjo-bench export {self.folder}` writes the runs that can still be read to CSV (it skips "
                "the damaged rows and says how many); rerun the experiment into a new --out folder. "
                "The file was not modified.")

    def _inspect(self) -> None:
        """Refuse a file that is not an intact store of this schema (raises :class:`StoreError`)."""
        try:
            tables = {r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        except sqlite3.DatabaseError as e:
            if isinstance(e, sqlite3.OperationalError) and ("disk I/O" in str(e) or "full" in str(e)):
                # a full or failing disk, not a foreign file: the folder is not to be given up
                raise StoreError(f"{self.path}: cannot read the results database ({e}): the disk may be full or "
                                 "failing. Free space or fix the disk, then rerun the same command; the file was "
                                 "not modified.") from None
            raise StoreError(f"{self.path}: not a readable SQLite database ({e}). {self._where_hint()}; the file "
                             "was not modified.") from None
        if "meta" not in tables:
            what = f"tables: {sorted(tables)}" if tables else "no tables"
            raise StoreError(f"{self.path}: this SQLite file was not written by mtjo-bench ({what}); "
                             "it was not modified. Use a new --out folder.")
        try:
            row = self.conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        except sqlite3.DatabaseError as e:
            raise StoreError(f"{self.path}: the results database is damaged ({e}). {self._recover_hint()}") from None
        found = row[0] if row else None
        if found != str(SCHEMA_VERSION):
            raise StoreError(
                f"{self.path}: results database has schema version {found!r}, this mtjo-bench "
                f"writes version {SCHEMA_VERSION}. Use a new --out folder (or the mtjo-bench "
                "version that wrote it); the existing file was not modified."
            )
        missing = [t for t in _TABLES if t not in tables]
        if missing:
            self._damage(f"table(s) {', '.join(missing)} missing")
        try:
            check = [r[0] for r in self.conn.execute("PRAGMA quick_check(3)")]
        except sqlite3.DatabaseError as e:
            check = [str(e)]
        if check != ["ok"]:
            first = " ".join(" ".join(check).replace("*** in database main ***", "").split())
            self._damage(f"integrity check: {first}")
        if not self.salvage:
            bad = self._damaged_json()
            if bad:
                where = "; ".join(f"{t}: {len(k)} row(s), e.g. {sorted(k)[0]!r}" for t, k in bad.items())
                raise StoreError(f"{self.path}: the results database is damaged: unreadable JSON in {where}. "
                                 f"{self._recover_hint()}")

    def _damage(self, what: str) -> None:
        """Refuse a damaged store, or (salvaging) note the damage and read on."""
        if not self.salvage:
            raise StoreError(f"{self.path}: the results database is damaged ({what}). {self._recover_hint()}")
        self.problems.append(what)

    def _damaged_json(self) -> dict[str, set[str]]:
        """Rows whose JSON cannot be decoded, by table (:func:`damaged_json_rows`)."""
        try:
            return damaged_json_rows(self.conn)
        except sqlite3.DatabaseError as e:
            raise StoreError(f"{self.path}: the results database is damaged ({e}). {self._recover_hint()}") from None

    def _decode(self, table: str, key: str, text: Any, column: str = "config_json") -> Any:
        """Decoded JSON, or ``None`` for a damaged value (counted; only when salvaging): one that
        does not decode, or that has a shape its readers cannot use (:data:`_SHAPES`)."""
        try:
            value = loads_strict(text)
            fits = _SHAPES.get((table, column), (None, None))[1]
            if fits is not None and not fits(value):
                raise ValueError(f"{table}.{column}: wrong shape")
            return value
        except (TypeError, ValueError):
            if not self.salvage:
                raise StoreError(f"{self.path}: the results database is damaged: unreadable JSON in "
                                 f"{table} row {key!r}. {self._recover_hint()}") from None
            self.damaged.setdefault(table, set()).add(str(key))
            return None

    def close(self) -> None:
        self._frames.clear()
        self.conn.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ writing
    def conflicts(self, name: str, runs: int, variants: Iterable[VariantRecord],
                  config: dict[str, Any] | None = None) -> str:
        """What registering this definition of ``name`` would hide ("" when nothing).

        A stored definition may be extended (more variants or problems) and its ``runs``
        raised or lowered (a lower ``runs`` reports the first runs only; the others are
        kept and come back when it is raised again); it may not drop or change a variant
        that has stored (or in-flight) runs: those would vanish from reports for good.
        """
        row = self.conn.execute("SELECT config_json FROM experiments WHERE name=?", (name,)).fetchone()
        if row is None:
            return ""
        old_cfg = loads_strict(row[0])
        old_runs = int(old_cfg.get("runs", 0))
        stored_cfg: dict[tuple[str, str], str] = {}
        old: dict[tuple[str, str], str] = {}
        for p, lab, h, cfg_json in self.conn.execute(
                "SELECT problem, label, config_hash, config_json FROM variants WHERE experiment=?", (name,)):
            old[(p, lab)], stored_cfg[(p, lab)] = h, cfg_json
        variants = list(variants)
        new = {(v.problem, v.label): v.config_hash for v in variants}
        new_cfg = {(v.problem, v.label): v.config for v in variants}
        claimed = self._live_claims()

        def stored(h: str, lo: int, hi: int) -> int:
            n = self.conn.execute("SELECT COUNT(*) FROM runs WHERE config_hash=? AND run_index>=? AND run_index<?",
                                  (h, lo, hi)).fetchone()[0]
            return int(n) + sum(1 for c in claimed.values() if c[0] == h and lo <= c[1] < hi)

        hidden, what = 0, []
        for (p, lab), h in old.items():
            n = stored(h, 0, old_runs)
            if (p, lab) not in new:
                if n:
                    hidden += n
                    what.append(f"{lab!r} on {p!r} removed")
            elif new[(p, lab)] != h:
                if n:
                    hidden += n
                    detail = describe_changes(loads_strict(stored_cfg[(p, lab)]), new_cfg[(p, lab)].as_dict())
                    what.append(f"{lab!r} on {p!r} changed" + (f" ({detail})" if detail else ""))
        if not hidden:
            return ""
        if config is not None:
            keys = _changed_keys(old_cfg.get("raw", {}), config.get("raw", {}))
            if keys:
                what.insert(0, "fields " + ", ".join(keys[:6]) + (" ..." if len(keys) > 6 else ""))
        shown = "; ".join(what[:4]) + (f"; and {len(what) - 4} more" if len(what) > 4 else "")
        return (f"experiment {name!r} is already stored in {self.folder} with another configuration ({shown}); "
                f"this one would hide {hidden} stored run(s) from report and export. Give the experiment a new "
                f"`name`, use a new --out folder, or pass --new-version to keep both (each is reported)")

    def register_experiment(self, name: str, source: str, config: dict[str, Any],
                            variants: Iterable[VariantRecord]) -> None:
        """Record the experiment and its (problem, label) -> configuration table.

        Refused with :class:`StoreError` (nothing written) when a stored definition of the
        same name would lose runs (:meth:`conflicts`); checked and written in one
        transaction, so two processes cannot register two definitions.
        """
        variants = list(variants)
        try:
            with self.conn:
                self.conn.execute("BEGIN IMMEDIATE")
                clash = self.conflicts(name, int(config["runs"]), variants, config)
                if clash:
                    raise StoreError(clash + "; the results folder was not modified.")
                self.conn.execute(
                    "INSERT INTO experiments VALUES (?,?,?,?) ON CONFLICT(name) DO UPDATE SET "
                    "source=excluded.source, config_json=excluded.config_json, updated=excluded.updated",
                    (name, source, _dumps(config), time.time()),
                )
                self.conn.execute("DELETE FROM variants WHERE experiment=?", (name,))
                self.conn.executemany(_INSERT_VARIANT, [
                    {"experiment": name, "problem": v.problem, "label": v.label, "position": v.position,
                     "config_hash": v.config_hash, "config_json": _dumps(v.config.as_dict())} for v in variants])
        except sqlite3.DatabaseError as e:
            raise StoreError(f"{self.path}: cannot record experiment {name!r} ({e}); nothing was changed. "
                             "Free space or fix the folder, then rerun the same command.") from None

    def finished_keys(self) -> set[str]:
        return {r[0] for r in self.conn.execute("SELECT key FROM runs WHERE status='ok'")}

    def _live_claims(self) -> dict[str, tuple[str, int, str]]:
        """key -> (config hash, run index, owner) of runs another live process is computing."""
        out = {}
        try:
            rows = self.conn.execute("SELECT key, config_hash, run_index, owner, host, pid, claimed FROM claims").fetchall()
        except sqlite3.OperationalError:  # read-only store written before claims existed
            return out
        for key, h, idx, owner, host, pid, claimed in rows:
            if owner != self._owner and _alive(host, pid, claimed):
                out[key] = (h, int(idx), f"pid {pid} on {host}")
        return out

    def claim(self, specs: Iterable[RunSpec]) -> tuple[list[RunSpec], int, dict[str, int]]:
        """Claim the runs of ``specs`` this process should compute.

        Returns ``(mine, done, busy)``: the specs claimed now (neither stored as ``ok``
        nor claimed by another live process), how many are already stored as ``ok``,
        and how many another process is computing, by process.  Claims of processes
        that died on this host are taken over.  One transaction, so two processes
        never claim the same run.
        """
        specs = list(specs)
        mine: list[RunSpec] = []
        busy: dict[str, int] = {}
        done = 0
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            ok = self.finished_keys()
            live = self._live_claims()
            stale = [k for (k,) in self.conn.execute("SELECT key FROM claims") if k not in live]
            self.conn.executemany("DELETE FROM claims WHERE key=?", [(k,) for k in stale])
            now = time.time()
            for s in specs:
                if s.key in ok:
                    done += 1
                elif s.key in live:
                    busy[live[s.key][2]] = busy.get(live[s.key][2], 0) + 1
                else:
                    mine.append(s)
            host = platform.node()
            self.conn.executemany("INSERT OR REPLACE INTO claims VALUES (?,?,?,?,?,?,?)",
                                  [(s.key, s.config_hash, s.run_index, self._owner, host, os.getpid(), now)
                                   for s in mine])
        return mine, done, busy

    def release(self) -> None:
        """Drop this process's remaining claims (runs it did not finish)."""
        try:
            with self.conn:
                self.conn.execute("DELETE FROM claims WHERE owner=?", (self._owner,))
        except sqlite3.DatabaseError:  # noqa: S110 - a stale claim is taken over by the next run anyway
            pass

    def write(self, res: RunResult) -> RunResult:
        """Store one finished run (and its history) in one transaction; return what was stored.

        That is ``res`` itself, or a failed result keeping its progress when ``res`` holds a
        value JSON cannot encode.
        """
        s: RunSpec = res.spec
        try:
            row = RunRecord.from_result(res)
            histories = [(s.key, i, _dumps(h)) for i, h in enumerate(res.histories)]
        except (TypeError, ValueError) as e:
            # execute_run makes plugin output plain; what still cannot be encoded fails
            # this run only (stored with the reason), never the experiment
            res = RunResult(spec=s, status="failed", error=f"result cannot be stored: {e}", iterations=res.iterations,
                            evaluations=res.evaluations, wall_time=res.wall_time, progress_known=True,
                            version=res.version)
            row, histories = RunRecord.from_result(res), []
        try:
            with self.conn:
                cur = self.conn.execute("SELECT status FROM runs WHERE key=?", (s.key,)).fetchone()
                if cur is not None and cur[0] == "ok":
                    self.conn.execute("DELETE FROM claims WHERE key=? AND owner=?", (s.key, self._owner))
                    return res  # never overwrite or duplicate a finished run
                self.conn.execute("DELETE FROM runs WHERE key=?", (s.key,))
                self.conn.execute("DELETE FROM histories WHERE key=?", (s.key,))
                self.conn.execute(_INSERT_RUN, dataclasses.asdict(row))
                self.conn.executemany("INSERT INTO histories VALUES (?,?,?)", histories)
                self.conn.execute("DELETE FROM claims WHERE key=? AND owner=?", (s.key, self._owner))
        except sqlite3.DatabaseError as e:  # disk full, file made read-only, I/O error
            # the transaction was rolled back: runs stored before are intact
            raise StoreError(
                f"{self.path}: cannot store run {s.run_index} of {s.label!r} on {s.problem_label!r} ({e}). "
                "Runs stored before it are kept; free space or fix the folder, then rerun the same "
                "command to resume."
            ) from None
        return res

    # ------------------------------------------------------------ reading
    def experiments(self) -> list[str]:
        return [r[0] for r in self.conn.execute("SELECT name FROM experiments ORDER BY updated")]

    def experiment_config(self, name: str) -> dict[str, Any]:
        row = self.conn.execute("SELECT config_json FROM experiments WHERE name=?", (name,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no experiment {name!r}; stored: {', '.join(self.experiments())}")
        return self._decode("experiments", name, row[0])

    def variants_frame(self) -> pd.DataFrame:
        """One row per (experiment, problem, label): position, config_hash, ``config`` (a :class:`RunConfig`)."""
        frame = pd.read_sql_query(
            "SELECT experiment, problem, label, position, config_hash, config_json FROM variants "
            "ORDER BY experiment, position", self.conn)
        decoded = [self._decode("variants", e, c) for e, c in zip(frame["experiment"], frame.pop("config_json"))]
        frame["config"] = [None if c is None else RunConfig.from_dict(c) for c in decoded]
        return frame

    def run_limits(self) -> dict[str, int]:
        """experiment -> its number of runs.  A variant's runs are those its experiment asks
        for now: the same configuration may have more runs stored (an earlier, larger
        ``runs``, or another experiment sharing them).  Read in Python, not with SQLite's
        JSON functions, so a store written before strict JSON stays readable."""
        out = {}
        try:
            stored = self.conn.execute("SELECT name, config_json FROM experiments").fetchall()
        except sqlite3.DatabaseError as e:  # a damaged page: one line with the way out, not a traceback
            if self.salvage:  # export: the runs may still be readable; each experiment's run count is not
                if not self._no_run_limits:
                    self._no_run_limits = True
                    self.problems.append(f"the experiments table cannot be read ({e}): every readable run is "
                                         "written, also runs beyond an experiment's current `runs`")
                return _EVERY_RUN
            raise self._unreadable(e) from None
        for name, text in stored:
            cfg = self._decode("experiments", name, text)
            if cfg is not None:
                out[name] = int(cfg["runs"])
        return out

    def run_versions(self, experiment: str, keys: Iterable[str]) -> dict[str, int]:
        """version (release and code fingerprint) -> how many of the finished runs ``keys`` of
        ``experiment`` it made (a run of another experiment that shares a configuration but lies
        beyond this one's ``runs`` is not among ``keys``)."""
        wanted = set(keys)
        try:
            rows = self.conn.execute(
                "SELECT DISTINCT r.key, r.version FROM runs r JOIN variants v ON r.config_hash = v.config_hash "
                "WHERE v.experiment = ? AND r.status = 'ok'", (experiment,)).fetchall()
        except sqlite3.DatabaseError as e:
            raise self._unreadable(e) from None
        out: dict[str, int] = {}
        for key, version in rows:
            if key in wanted:
                out[str(version)] = out.get(str(version), 0) + 1
        return out

    def expected_runs(self, experiment: str | None = None) -> dict[tuple[str, str, str], int]:
        """(experiment, problem, label) -> the runs its experiment asks for, for every variant
        (of ``experiment``), stored runs or not: what an interrupted experiment lacks is the
        difference to the runs stored."""
        limits = self.run_limits()
        return {(v.experiment, v.problem, v.label): limits.get(v.experiment, 0)
                for v in self.variants_frame().itertuples(index=False)
                if experiment is None or v.experiment == experiment}

    def _frame(self, read: Callable[[str | None], pd.DataFrame], experiment: str | None) -> pd.DataFrame:
        """The frame ``read`` builds, read once per database state: a report's reporters share the reads.

        The state is this connection's change count and SQLite's ``data_version`` (which
        moves when another connection commits), so a write by anyone reads afresh.  A copy
        is returned: callers may add, drop or change columns.  Under pandas' copy-on-write
        (pandas 3; an option of pandas 2) that copy is shallow, and its data is copied only
        where the caller writes; a deep copy of the history frame cost 0.3 s per call.
        """
        state = (self.conn.total_changes, self.conn.execute("PRAGMA data_version").fetchone()[0])
        hit = self._frames.get((read.__name__, experiment))
        if hit is None or hit[0] != state:
            hit = (state, read(experiment))
            self._frames[(read.__name__, experiment)] = hit
        return hit[1].copy(deep=not _copy_on_write())

    def _wanted(self, frame: pd.DataFrame) -> pd.DataFrame:
        limits = self.run_limits()
        if limits is _EVERY_RUN:
            return frame.reset_index(drop=True)
        keep = frame["run_index"] < frame["experiment"].map(limits)
        return frame[keep.fillna(False).astype(bool)].reset_index(drop=True)

    def _unreadable(self, e: sqlite3.DatabaseError) -> StoreError:
        return StoreError(f"{self.path}: the results database cannot be read ({e}). {self._recover_hint()}")

    def _query(self, q: str, args: tuple) -> pd.DataFrame:
        try:
            return pd.read_sql_query(q, self.conn, params=args)
        except sqlite3.DatabaseError as e:
            raise self._unreadable(e) from None
        except pd.errors.DatabaseError as e:  # pandas wraps the sqlite3 error in its own (not a subclass)
            cause = e.__cause__ if isinstance(e.__cause__, sqlite3.DatabaseError) else e
            raise self._unreadable(cause) from None

    def _joined(self, experiment: str | None) -> pd.DataFrame:
        """Runs joined to their variants, ``agents`` decoded (``None`` where damaged): read
        once per database state for both :meth:`runs_frame` and :meth:`run_details`."""
        return self._frame(self._read_joined, experiment)

    def _read_joined(self, experiment: str | None) -> pd.DataFrame:
        q = ("SELECT v.experiment, v.problem, v.label, v.position, r.run_index, r.key, r.status, r.error, "
             "r.total_fitness, r.agents_json, r.summary_json, r.iterations, r.evaluations, r.wall_time, "
             "r.seed_entropy, r.spawn_key, r.version, v.config_json "
             "FROM variants v JOIN runs r ON r.config_hash = v.config_hash")
        args: tuple = ()
        if experiment is not None:
            q += " WHERE v.experiment = ?"
            args = (experiment,)
        q += " ORDER BY v.experiment, v.position, r.run_index"
        base = self._wanted(self._query(q, args))
        base["agents"] = [self._decode("runs", k, t, "agents_json") for k, t in zip(base["key"], base.pop("agents_json"))]
        return base

    def _comparison_rule(self, rules: dict[Any, str], key: str, config_json: Any) -> str:
        """The comparison rule of a variant's configuration text, decoded once per text into
        ``rules`` ("" where the text is damaged: :meth:`_decode` counts it)."""
        if config_json not in rules:
            cfg = self._decode("variants", key, config_json)
            rules[config_json] = str(cfg.get("comparison", "")) if isinstance(cfg, dict) else ""
        return rules[config_json]

    def runs_frame(self, experiment: str | None = None) -> pd.DataFrame:
        """Tidy frame: one row per (experiment, problem, label, run, agent).

        Columns: experiment, problem, label, run, key, status, error, agent,
        agent_name, fitness, violation, feasible, evaluations, total_evaluations,
        iterations, wall_time, seed, version, comparison (the run's comparison rule),
        optimum (the agent's known optimal value, NaN where the problem knows none), and
        one ``c_<component>`` column per cost component.  Failed runs appear once with
        ``agent = -1`` and NaN values.
        """
        return self._frame(self._read_runs_frame, experiment)

    def _read_runs_frame(self, experiment: str | None) -> pd.DataFrame:
        base = self._joined(experiment)
        rows: list[dict[str, Any]] = []
        rules: dict[Any, str] = {}
        for rec in base.itertuples(index=False):
            common = {
                "experiment": rec.experiment, "problem": rec.problem, "label": rec.label,
                "position": rec.position, "run": int(rec.run_index), "key": rec.key,
                "status": rec.status, "error": rec.error, "iterations": rec.iterations,
                "total_evaluations": rec.evaluations, "wall_time": rec.wall_time,
                "seed": f"{rec.seed_entropy}/{rec.spawn_key}", "version": rec.version,
                "comparison": self._comparison_rule(rules, rec.key, rec.config_json),
            }
            agents = rec.agents
            if agents is None:
                continue
            if rec.status != "ok" or not agents:
                rows.append({**common, "agent": -1, "agent_name": "", "fitness": float("nan"),
                             "violation": float("nan"), "feasible": False, "evaluations": float("nan"),
                             "optimum": float("nan")})
                continue
            for a in agents:
                fit = float(a["fitness"])
                viol = float(a["violation"])
                row = {**common, "agent": a["agent"], "agent_name": a["name"], "fitness": fit,
                       "violation": viol, "feasible": bool(math.isfinite(fit) and viol == 0.0),
                       "evaluations": a["evaluations"], "optimum": float(a.get("optimum", math.nan))}
                for k, c in a["components"].items():
                    row[f"c_{k}"] = float(c)
                rows.append(row)
        return pd.DataFrame(rows)

    def run_details(self, experiment: str | None = None) -> pd.DataFrame:
        """One row per run with decoded ``agents`` (best_x, strategy stats), ``summary`` and
        ``config`` (the run's :class:`RunConfig`)."""
        return self._frame(self._read_run_details, experiment)

    def _read_run_details(self, experiment: str | None) -> pd.DataFrame:
        base = self._joined(experiment)
        keys = base["key"]
        base["summary"] = [self._decode("runs", k, t, "summary_json") for k, t in zip(keys, base.pop("summary_json"))]
        # a variant's configuration is the same text for each of its runs: decoded and built once
        # (RunConfig is frozen, so its runs share one); a damaged text fails each of its rows
        built: dict[str, RunConfig] = {}

        def config(key: str, text: Any) -> RunConfig | None:
            if isinstance(text, str) and text in built:
                return built[text]
            raw = self._decode("variants", key, text)
            if raw is None:
                return None
            built[text] = cfg = RunConfig.from_dict(raw)
            return cfg

        base["config"] = [config(k, t) for k, t in zip(keys, base.pop("config_json"))]
        intact = base["agents"].notna() & base["summary"].notna() & base["config"].notna()
        return base[intact].reset_index(drop=True).rename(columns={"run_index": "run"})

    def history_frame(self, experiment: str | None = None) -> pd.DataFrame:
        """One row per (run, agent, iteration): iteration, evaluations, best_fitness, best_violation,
        and comparison (the run's comparison rule, as in :meth:`runs_frame`)."""
        return self._frame(self._read_history_frame, experiment)

    def _read_history_frame(self, experiment: str | None) -> pd.DataFrame:
        q = ("SELECT v.experiment, v.problem, v.label, v.position, r.run_index, h.key, h.agent, h.history_json, "
             "v.config_json FROM variants v JOIN runs r ON r.config_hash = v.config_hash "
             "JOIN histories h ON h.key = r.key")
        args: tuple = ()
        if experiment is not None:
            q += " WHERE v.experiment = ?"
            args = (experiment,)
        # the runs frame's order: the same stored runs give the same frame (and export) whichever
        # executor stored them, in whatever order they finished
        q += " ORDER BY v.experiment, v.position, r.run_index, h.agent"
        cols = ["experiment", "problem", "position", "label", "run", "agent",
                "iteration", "evaluations", "best_fitness", "best_violation", "comparison"]
        # plain rows, not a frame of the JSON texts: a string column of every history
        # cost more than decoding them; the run limits as in _wanted
        limits = self.run_limits()
        try:
            rows = self.conn.execute(q, args).fetchall()
        except sqlite3.DatabaseError as e:
            raise self._unreadable(e) from None
        blocks, owners = [], []
        rules: dict[Any, str] = {}
        for exp, prob, label, position, run, key, agent, text, config_json in rows:
            if limits is not _EVERY_RUN and (exp not in limits or not run < limits[exp]):
                continue
            hist = self._decode("histories", key, text, "history_json")
            if hist is None or not len(hist):
                continue
            blocks.append(np.asarray(hist, dtype=float).reshape(-1, 4))
            owners.append((exp, prob, position, label, run, agent, self._comparison_rule(rules, key, config_json)))
        if not blocks:
            return pd.DataFrame(columns=cols)
        # one array for every (run, agent) history, the run's columns repeated alongside:
        # a DataFrame per history would cost most of a big report's loading time
        values = np.concatenate(blocks)
        rep = np.repeat(np.arange(len(blocks)), [len(b) for b in blocks])
        meta = pd.DataFrame(owners, columns=cols[:6] + ["comparison"])
        out = {c: (meta[c].array.take(rep) if c in ("experiment", "problem", "label", "comparison")
                   else meta[c].to_numpy()[rep])
               for c in cols[:6] + ["comparison"]}
        out["iteration"] = values[:, 0].astype(int)
        out["evaluations"] = values[:, 1].astype(int)
        out["best_fitness"] = values[:, 2]
        out["best_violation"] = values[:, 3]
        return pd.DataFrame(out, columns=cols, copy=False)

    def count_runs(self) -> dict[str, int]:
        return dict(self.conn.execute("SELECT status, COUNT(*) FROM runs GROUP BY status").fetchall())
