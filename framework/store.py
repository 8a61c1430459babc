"""The results store: one embedded SQLite database per output folder.

Every finished run is written the moment it finishes, in one transaction (run row
and its convergence history together), by the single parent process.  The key of
a run is unique: a rerun skips runs already stored as ``ok`` and retries failed
ones in place, so no run is ever duplicated.  WAL journaling keeps the database
intact when the process is killed mid-experiment.
"""

from __future__ import annotations

import math
import os
import platform
import sqlite3
import time
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

from .errors import StoreError
from .runs import RunResult, RunSpec
from .values import dumps_strict, loads_strict

__all__ = ["ResultStore", "SCHEMA_VERSION", "DB_NAME"]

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


# a variant's runs are those its experiment asks for now: the same configuration may
# have more runs stored (an earlier, larger `runs`, or another experiment sharing them)
_WANTED = ("JOIN experiments e ON e.name = v.experiment "
           "AND r.run_index < CAST(json_extract(e.config_json, '$.runs') AS INTEGER)")


_dumps = dumps_strict


class ResultStore:
    """SQLite store in ``folder/results.sqlite``."""

    def __init__(self, folder: str | Path, *, create: bool = True) -> None:
        self.folder = Path(folder)
        self.path = self.folder / DB_NAME
        if not create and not self.path.exists():
            raise StoreError(f"{self.path}: no results database here (run `mtjo-bench run CONFIG --out {self.folder}` first)")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StoreError(f"cannot create output folder {self.folder}: {e.strerror}. Choose a writable --out folder.") from None
        if create and not os.access(self.folder, os.W_OK):
            raise StoreError(f"output folder {self.folder} is not writable. Choose a writable --out folder or fix its permissions.")
        if create and self.path.exists() and not os.access(self.path, os.W_OK):
            raise StoreError(f"results database {self.path} is not writable. Fix its permissions or choose another --out folder.")
        try:
            self.conn = sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as e:
            raise StoreError(f"{self.path}: cannot open the results database ({e}). "
                             "Choose a writable --out folder.") from None
        try:
            # identify the file before changing anything in it (WAL mode rewrites the header)
            self._check_version(create)
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.DatabaseError as e:
            self.conn.close()
            raise StoreError(f"{self.path}: cannot open the results database ({e}). "
                             "Point --out at an empty folder or at a folder written by mtjo-bench.") from None
        except StoreError:
            self.conn.close()
            raise

    def _check_version(self, create: bool) -> None:
        tables = {r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if "meta" in tables:
            row = self.conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
            found = row[0] if row else None
            if found != str(SCHEMA_VERSION):
                raise StoreError(
                    f"{self.path}: results database has schema version {found!r}, this mtjo-bench "
                    f"writes version {SCHEMA_VERSION}. Use a new --out folder (or the mtjo-bench "
                    "version that wrote it); the existing file was not modified."
                )
        elif tables:
            raise StoreError(f"{self.path}: this SQLite file was not written by mtjo-bench "
                             f"(tables: {sorted(tables)}); it was not modified. Use a new --out folder.")
        elif create:
            with self.conn:
                self.conn.executescript(_SCHEMA)
                self.conn.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        else:
            raise StoreError(f"{self.path}: empty database")

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ writing
    def register_experiment(self, name: str, source: str, config: dict[str, Any],
                            variants: Iterable[tuple[str, str, int, str, dict[str, Any]]]) -> None:
        """Record the experiment and its (problem, label) -> config-hash table."""
        try:
            with self.conn:
                self.conn.execute(
                    "INSERT INTO experiments VALUES (?,?,?,?) ON CONFLICT(name) DO UPDATE SET "
                    "source=excluded.source, config_json=excluded.config_json, updated=excluded.updated",
                    (name, source, _dumps(config), time.time()),
                )
                self.conn.execute("DELETE FROM variants WHERE experiment=?", (name,))
                self.conn.executemany(
                    "INSERT INTO variants VALUES (?,?,?,?,?,?)",
                    [(name, prob, label, pos, h, _dumps(cfg)) for prob, label, pos, h, cfg in variants],
                )
        except sqlite3.DatabaseError as e:
            raise StoreError(f"{self.path}: cannot record experiment {name!r} ({e}); nothing was changed. "
                             "Free space or fix the folder, then rerun the same command.") from None

    def finished_keys(self) -> set[str]:
        return {r[0] for r in self.conn.execute("SELECT key FROM runs WHERE status='ok'")}

    def write(self, res: RunResult) -> None:
        """Store one finished run (and its history) in one transaction."""
        s: RunSpec = res.spec
        try:
            row = self._row(res)
            histories = [(s.key, i, _dumps(h)) for i, h in enumerate(res.histories)]
        except (TypeError, ValueError) as e:
            # execute_run makes plugin output plain; what still cannot be encoded fails
            # this run only (stored with the reason), never the experiment
            res = RunResult(s, "failed", error=f"result cannot be stored: {e}", version=res.version)
            row, histories = self._row(res), []
        try:
            with self.conn:
                cur = self.conn.execute("SELECT status FROM runs WHERE key=?", (s.key,)).fetchone()
                if cur is not None and cur[0] == "ok":
                    return  # never overwrite or duplicate a finished run
                self.conn.execute("DELETE FROM runs WHERE key=?", (s.key,))
                self.conn.execute("DELETE FROM histories WHERE key=?", (s.key,))
                self.conn.execute(f"INSERT INTO runs VALUES ({','.join('?' * len(row))})", row)
                self.conn.executemany("INSERT INTO histories VALUES (?,?,?)", histories)
        except sqlite3.DatabaseError as e:  # disk full, file made read-only, I/O error
            # the transaction was rolled back: runs stored before are intact
            raise StoreError(
                f"{self.path}: cannot store run {s.run_index} of {s.label!r} on {s.problem_label!r} ({e}). "
                "Runs stored before it are kept; free space or fix the folder, then rerun the same "
                "command to resume."
            ) from None

    @staticmethod
    def _row(res: RunResult) -> tuple:
        s = res.spec
        total = None
        if res.status == "ok":
            fits = [float(a["fitness"]) for a in res.agents]
            total = math.fsum(fits) if all(math.isfinite(f) for f in fits) else math.inf
        return (
            s.key, s.config_hash, s.run_index, s.experiment, s.problem_label, s.label,
            _dumps(s.config), str(s.seed_entropy), _dumps(list(s.spawn_key)), res.status, res.error,
            total, _dumps(res.agents), _dumps(res.summary), res.iterations, res.evaluations,
            res.wall_time, res.version, platform.node(), time.time(),
        )

    # ------------------------------------------------------------ reading
    def experiments(self) -> list[str]:
        return [r[0] for r in self.conn.execute("SELECT name FROM experiments ORDER BY updated")]

    def experiment_config(self, name: str) -> dict[str, Any]:
        row = self.conn.execute("SELECT config_json FROM experiments WHERE name=?", (name,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no experiment {name!r}; stored: {', '.join(self.experiments())}")
        return loads_strict(row[0])

    def variants_frame(self) -> pd.DataFrame:
        return pd.read_sql_query(
            "SELECT experiment, problem, label, position, config_hash, config_json FROM variants "
            "ORDER BY experiment, position", self.conn)

    def _joined(self, experiment: str | None) -> pd.DataFrame:
        q = ("SELECT v.experiment, v.problem, v.label, v.position, r.run_index, r.key, r.status, r.error, "
             "r.total_fitness, r.agents_json, r.summary_json, r.iterations, r.evaluations, r.wall_time, "
             "r.seed_entropy, r.spawn_key, r.version, v.config_json "
             "FROM variants v JOIN runs r ON r.config_hash = v.config_hash " + _WANTED)
        args: tuple = ()
        if experiment is not None:
            q += " WHERE v.experiment = ?"
            args = (experiment,)
        q += " ORDER BY v.experiment, v.position, r.run_index"
        return pd.read_sql_query(q, self.conn, params=args)

    def runs_frame(self, experiment: str | None = None) -> pd.DataFrame:
        """Tidy frame: one row per (experiment, problem, label, run, agent).

        Columns: experiment, problem, label, run, key, status, error, agent,
        agent_name, fitness, violation, feasible, evaluations, total_evaluations,
        iterations, wall_time, seed, version, and one ``c_<component>`` column per
        cost component.  Failed runs appear once with ``agent = -1`` and NaN values.
        """
        base = self._joined(experiment)
        rows: list[dict[str, Any]] = []
        for rec in base.itertuples(index=False):
            common = {
                "experiment": rec.experiment, "problem": rec.problem, "label": rec.label,
                "position": rec.position, "run": int(rec.run_index), "key": rec.key,
                "status": rec.status, "error": rec.error, "iterations": rec.iterations,
                "total_evaluations": rec.evaluations, "wall_time": rec.wall_time,
                "seed": f"{rec.seed_entropy}/{rec.spawn_key}", "version": rec.version,
            }
            agents = loads_strict(rec.agents_json)
            if rec.status != "ok" or not agents:
                rows.append({**common, "agent": -1, "agent_name": "", "fitness": float("nan"),
                             "violation": float("nan"), "feasible": False, "evaluations": float("nan")})
                continue
            for a in agents:
                fit = float(a["fitness"])
                viol = float(a["violation"])
                row = {**common, "agent": a["agent"], "agent_name": a["name"], "fitness": fit,
                       "violation": viol, "feasible": bool(math.isfinite(fit) and viol == 0.0),
                       "evaluations": a["evaluations"]}
                for k, c in a["components"].items():
                    row[f"c_{k}"] = float(c)
                rows.append(row)
        return pd.DataFrame(rows)

    def run_details(self, experiment: str | None = None) -> pd.DataFrame:
        """One row per run with decoded ``agents`` (best_x, strategy stats) and ``summary``."""
        base = self._joined(experiment)
        base["agents"] = base.pop("agents_json").map(loads_strict)
        base["summary"] = base.pop("summary_json").map(loads_strict)
        base["config"] = base.pop("config_json").map(loads_strict)
        return base.rename(columns={"run_index": "run"})

    def history_frame(self, experiment: str | None = None) -> pd.DataFrame:
        """One row per (run, agent, iteration): iteration, evaluations, best_fitness, best_violation."""
        q = ("SELECT v.experiment, v.problem, v.label, v.position, r.run_index, h.key, h.agent, h.history_json "
             "FROM variants v JOIN runs r ON r.config_hash = v.config_hash " + _WANTED +
             " JOIN histories h ON h.key = r.key")
        args: tuple = ()
        if experiment is not None:
            q += " WHERE v.experiment = ?"
            args = (experiment,)
        raw = pd.read_sql_query(q, self.conn, params=args)
        parts = []
        for rec in raw.itertuples(index=False):
            h = pd.DataFrame(loads_strict(rec.history_json),
                             columns=["iteration", "evaluations", "best_fitness", "best_violation"])
            h.insert(0, "agent", rec.agent)
            h.insert(0, "run", rec.run_index)
            h.insert(0, "label", rec.label)
            h.insert(0, "position", rec.position)
            h.insert(0, "problem", rec.problem)
            h.insert(0, "experiment", rec.experiment)
            parts.append(h)
        if not parts:
            return pd.DataFrame(columns=["experiment", "problem", "position", "label", "run", "agent",
                                         "iteration", "evaluations", "best_fitness", "best_violation"])
        out = pd.concat(parts, ignore_index=True)
        out[["iteration", "evaluations"]] = out[["iteration", "evaluations"]].astype(int)
        return out

    def count_runs(self) -> dict[str, int]:
        return dict(self.conn.execute("SELECT status, COUNT(*) FROM runs GROUP BY status").fetchall())
