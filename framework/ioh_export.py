"""Export runs to the IOHprofiler format (the files IOHanalyzer and iohinspector read).

Layout, one folder per algorithm under ``target``: an algorithm is a label, or, for a label
that several experiments use, the label and its experiment ("TJO (exp)").  The folder is
the name cleaned up to letters, digits and ``_.+-``; names that clean up alike get
``_2``, ``_3``, ... in order of appearance, so no algorithm's files overwrite another's::

    <label>/IOHprofiler_f<id>_<name>.json                 one per function
    <label>/data_f<id>_<name>/IOHprofiler_f<id>_DIM<d>.dat  one per function and dimension

The JSON file lists, per dimension (a "scenario"), every run with its instance, its
evaluations and its best point; the ``.dat`` file holds the runs in the same order,
each a header line ``evaluations raw_y`` followed by one line per improvement of the
best value (IOHexperimenter's "improvement" trigger), from the run's stored trace, and a
last line at the run's final evaluation when that was no improvement, so a reader knows
how long the run was.  As in the files ``ioh``'s own ``Analyzer`` writes (ioh 0.4.2, the
version the JSON names), ``raw_y`` and the best ``y`` are ``f - f_opt`` (0 at the
optimum), so IOHanalyzer's precision targets mean the same on every instance.  ioh's
last line holds the last point's own value; the stored trace keeps best-so-far values
only, so this one repeats the best (IOHanalyzer reads best-so-far either way).  Only finished
single-agent runs of problems with a known optimum have a trace; other runs are
left out and counted in the returned summary.  Runs with a BBOB problem keep
BBOB's function ids and names; any other problem gets an id from 1000 to 65535 that a hash
of its name and parameters fixes (the same in every export), suite ``mtjo-bench``.
"""

from __future__ import annotations

import json
import math
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import MtjoError
from .problem import below_optimum
from .report import UniqueNames
from .store import ResultStore

__all__ = ["IOHExport", "export_ioh", "IOH_FORMAT_VERSION"]

#: the ioh release whose Analyzer files the export writes (``tests/test_ioh_export.py`` compares)
IOH_FORMAT_VERSION = "0.4.2"


@dataclass(frozen=True)
class IOHExport:
    folder: Path
    runs: int
    skipped: int
    files: int
    #: per "experiment: problem" whose runs went below its ``optimum()`` (that optimum is wrong): how
    #: many runs did, and the lowest ``f - f_opt`` written; written as it is, and said by the CLI
    below_optimum: dict[str, tuple[int, float]] = field(default_factory=dict)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", text).strip("_") or "x"


#: the function ids of problems outside BBOB
_ID_MIN, _ID_MAX = 1000, 65535


def _function_id(key: str, taken: set[int]) -> int:
    """The IOHprofiler function id of a problem outside BBOB: 1000-65535 (iohinspector reads ids as
    16-bit) from a hash of its name and parameters, so the same problem has the same id in every
    export and never meets BBOB's 1-24."""
    span = _ID_MAX - _ID_MIN + 1
    fid = _ID_MIN + zlib.crc32(key.encode("utf-8")) % span
    while fid in taken:  # two problems of one export on one hash: the later one takes the next id
        fid = _ID_MIN + (fid - _ID_MIN + 1) % span
    return fid


def export_ioh(store: ResultStore, target: str | Path, experiment: str | None = None) -> IOHExport:
    """Write the IOHprofiler files of ``store``'s runs (of ``experiment``) into ``target``."""
    details = store.run_details(experiment)
    target = Path(target)
    # an algorithm is a label; a label used by several experiments is one algorithm per experiment
    shared = {lab for lab, n in details.groupby("label")["experiment"].nunique().items() if n > 1}
    # (label, function id, function name) -> dim -> list of runs
    table: dict[tuple[str, int, str], dict[int, list[dict]]] = {}
    other_ids: dict[str, int] = {}
    skipped = 0
    below: dict[str, tuple[int, float]] = {}
    for rec in details.itertuples(index=False):
        agents = rec.agents
        if rec.status != "ok" or len(agents) != 1 or "trace" not in agents[0] or not agents[0]["trace"]:
            skipped += 1
            continue
        a = agents[0]
        cfg = rec.config
        problem = cfg["problem"] if isinstance(cfg, dict) else {"name": cfg.problem.name, "params": dict(cfg.problem.params)}
        if "function_name" in rec.summary:
            fid, fname = int(rec.summary["function"]), str(rec.summary["function_name"])
            suite = "BBOB"
        else:
            key = f"{problem['name']}:{json.dumps({k: v for k, v in problem['params'].items() if k not in ('instance', 'dim')}, sort_keys=True)}"
            if key not in other_ids:  # once per problem, not per run
                other_ids[key] = _function_id(key, set(other_ids.values()))
            fid = other_ids[key]
            fname, suite = _slug(problem["name"]), "mtjo-bench"
        dim = len(a["best_x"])
        trace = a["trace"]
        name = f"{rec.label} ({rec.experiment})" if rec.label in shared else rec.label
        f_opt = float(a["optimum"])
        reached = min(float(y) for _, y in trace)
        if below_optimum(reached, f_opt):
            where = f"{rec.experiment}: {rec.problem}"
            runs, lowest = below.get(where, (0, math.inf))
            below[where] = (runs + 1, min(lowest, reached - f_opt))
        trace = [(int(e), float(y) - f_opt) for e, y in trace]  # precision: f - f_opt, as ioh logs it
        best = {"evals": trace[-1][0], "y": trace[-1][1]}
        # the trace holds the best feasible value: its own point, or the final best when that is
        # feasible (then it is that point); a run stored before trace_x with an infeasible final
        # best has no known point for it, and none is written
        x = a.get("trace_x", a["best_x"] if float(a["violation"]) == 0.0 else None)
        if x is not None:
            best["x"] = [float(v) for v in x]
        table.setdefault((name, fid, fname), {}).setdefault(dim, []).append({
            "suite": suite, "experiment": rec.experiment, "problem": rec.problem, "run": int(rec.run),
            "instance": int(problem["params"].get("instance", 1)), "evals": int(a["evaluations"]),
            "best": best, "trace": trace,
        })
    if not table:
        multi = int(sum(rec.status == "ok" and len(rec.agents) != 1 for rec in details.itertuples(index=False)))
        why = (f" ({multi} finished run(s) are of multi-agent problems, which it leaves out: the format holds one "
               "objective per run)" if multi else "")
        raise MtjoError(f"{store.path}: no finished single-agent run of a problem with a known optimum to export "
                        f"(the IOHprofiler format needs f over evaluations){why}; run a bbob or test-function "
                        "experiment first")
    files = 0
    n_runs = 0
    folders = UniqueNames(_slug)  # one folder per algorithm: names that clean up alike get _2, _3, ...
    for (label, fid, fname), by_dim in table.items():
        alg_dir = target / folders(label)
        data_dir = alg_dir / f"data_f{fid}_{fname}"
        data_dir.mkdir(parents=True, exist_ok=True)
        scenarios = []
        suite = "BBOB"
        for dim, runs in sorted(by_dim.items()):
            dat = data_dir / f"IOHprofiler_f{fid}_DIM{dim}.dat"
            lines = []
            for r in runs:
                lines.append("evaluations raw_y")
                lines.extend(f"{e} {y!r}" for e, y in r["trace"])
                if r["evals"] > r["trace"][-1][0]:  # the run went on without improving: its length
                    lines.append(f"{r['evals']} {r['trace'][-1][1]!r}")
            dat.write_text("\n".join(lines) + "\n", encoding="utf-8")
            files += 1
            n_runs += len(runs)
            suite = runs[0]["suite"]
            scenarios.append({
                "dimension": dim, "path": f"{data_dir.name}/{dat.name}",
                "runs": [{"instance": r["instance"], "evals": r["evals"], "best": r["best"]} for r in runs],
            })
        meta = {
            "version": IOH_FORMAT_VERSION, "suite": suite, "function_id": fid, "function_name": fname,
            "maximization": False, "algorithm": {"name": label, "info": "exported by mtjo-bench"},
            "attributes": ["evaluations", "raw_y"], "scenarios": scenarios,
        }
        (alg_dir / f"IOHprofiler_f{fid}_{fname}.json").write_text(json.dumps(meta, indent=1), encoding="utf-8")
        files += 1
    return IOHExport(target, n_runs, skipped, files, below)
