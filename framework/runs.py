"""Expanding an experiment into independent runs, and executing one run.

Each run has a deterministic key: the SHA-256 of its resolved configuration
(problem, algorithm variant without its label, budget, population, comparison rule,
bound handling, master seed) and its run index.  Its random stream is
``SeedSequence(master_seed, spawn_key=(run_index,))``: run ``r`` of every algorithm
starts from the same stream (common random numbers), which makes the paired
comparisons by run index meaningful.  Within a run, the stream is spawned into one
child per agent.  Nothing depends on which executor or process runs it.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import signal
import threading
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from .config import ResolvedExperiment
from .loop import run_search
from .registry import PluginHost
from .runconfig import RunConfig
from .values import UnstorableValue, plain

__all__ = ["RunSpec", "RunResult", "expand_runs", "execute_run", "config_hash", "package_version", "storable"]


@functools.lru_cache(maxsize=1)
def package_version() -> str:
    """The version stored with every run: the release and a fingerprint of this build's code,
    ``0.1.0+src.1a2b3c4d5e6f`` (PEP 440 local label).  Every commit of a development series
    carries one release number; the fingerprint (SHA-256 of the package's ``.py`` files, their
    paths and bytes) tells runs of different code apart, whether installed as a wheel or
    editable.  Computed once per process (about 60 files)."""
    try:
        release = metadata.version("mtjo-bench")
    except metadata.PackageNotFoundError:  # running from a source tree without install
        release = "0+unknown"
    return f"{release}+src.{code_fingerprint()}"


def code_fingerprint() -> str:
    """12 hex digits of SHA-256 over the sorted (path within the package, bytes) of every
    ``.py`` file of ``mtjo_bench`` and its subpackages, wherever their folders are."""
    import mtjo_bench
    import mtjo_bench.framework
    import mtjo_bench.plugins
    import mtjo_bench.scenarios

    files: dict[str, Path] = {}
    # each package's own folder (its __file__'s: an editable install's __path__ may hold more);
    # the top package's files alone, its subpackages under their own names (their folders differ
    # between a checkout and an installed wheel)
    for mod, deep in ((mtjo_bench, False), (mtjo_bench.framework, True), (mtjo_bench.plugins, True),
                      (mtjo_bench.scenarios, True)):
        base = Path(mod.__file__).parent
        for f in (base.rglob("*.py") if deep else base.glob("*.py")):
            files[f"{mod.__name__}/{f.relative_to(base).as_posix()}"] = f
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].read_bytes() + b"\0")
    return digest.hexdigest()[:12]


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def config_hash(cfg: dict[str, Any]) -> str:
    return hashlib.sha256(_canonical(cfg).encode()).hexdigest()[:20]


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """Everything a worker needs to execute one run (picklable; JSON-able through ``config.as_dict()``).

    Attributes
    ----------
    key : unique key of the run: hash of ``config_hash`` and ``run_index``
    config_hash : hash of ``config.as_dict()``, shared by every run of one configuration
    experiment, problem_label, label : names the experiment file gives the run
    run_index : index of the run within its configuration; picks its random stream
    config : the typed configuration the run is built from
    seed_entropy, spawn_key : the run's stream is ``SeedSequence(seed_entropy, spawn_key=spawn_key)``
    """

    key: str
    config_hash: str
    experiment: str
    problem_label: str
    label: str
    run_index: int
    config: RunConfig
    seed_entropy: int
    spawn_key: tuple[int, ...]
    #: time limit of the run in seconds (``timeout_s``); not part of the key
    timeout_s: float | None = None


#: the longest error text stored with a failed run (a plugin may raise with megabytes of text)
MAX_ERROR_CHARS = 100_000


def storable_text(text: str) -> str:
    """``text`` as the database can hold it: a lone surrogate (an undecodable file name, say) as
    its backslash escape, and at most :data:`MAX_ERROR_CHARS` characters, the cut said."""
    text = text.encode("utf-8", "backslashreplace").decode("utf-8")
    if len(text) > MAX_ERROR_CHARS:  # the cut text, its note included, is at most MAX_ERROR_CHARS: cut once
        half = (MAX_ERROR_CHARS - 80) // 2
        text = f"{text[:half]}\n[... {len(text) - 2 * half:,} characters left out ...]\n{text[-half:]}"
    return text


@dataclass(frozen=True, kw_only=True)
class RunResult:
    """What executing a :class:`RunSpec` gave: ``status`` "ok" with the agents' results, or "failed"."""

    spec: RunSpec
    status: str  # "ok" | "failed"
    error: str = ""
    #: per agent: agent, name, fitness, violation, components, evaluations, best_x, strategy_stats
    agents: list[dict[str, Any]] = field(default_factory=list)
    iterations: int = 0
    evaluations: int = 0
    #: a failed run's ``iterations`` count what it completed (it failed itself: a plugin
    #: raised, or its output could not be stored); False where nothing is known (a
    #: worker died, say).  Not stored
    progress_known: bool = False
    wall_time: float = 0.0
    summary: dict[str, Any] = field(default_factory=dict)
    #: per agent: rows of (iteration, evaluations used, best fitness, best violation)
    histories: list[list[list[float]]] = field(default_factory=list)
    version: str = ""

    def __post_init__(self) -> None:  # every consumer (the store, the terminal) can print and store it
        object.__setattr__(self, "error", storable_text(self.error))


def expand_runs(exp: ResolvedExperiment) -> list[RunSpec]:
    """All runs of an experiment, in a stable order (problem, variant, run index)."""
    specs: list[RunSpec] = []
    for prob in exp.problems:
        for v in exp.variants:
            cfg = exp.run_config(prob, v)
            h = config_hash(cfg.as_dict())
            for r in range(exp.runs):
                key = hashlib.sha256(f"{h}:{r}".encode()).hexdigest()[:24]
                specs.append(RunSpec(key=key, config_hash=h, experiment=exp.name, problem_label=prob.label,
                                     label=v.label, run_index=r, config=cfg, seed_entropy=exp.seed, spawn_key=(r,),
                                     timeout_s=exp.timeout_s))
    return specs


def build_run(spec: RunSpec, host: PluginHost):
    """Instantiate problem, optimizers and strategies of a run (one set per agent) from ``host``'s plugins."""
    cfg = spec.config
    pcls = host.problems.get(cfg.problem.name).obj
    problem = pcls.from_params(cfg.problem.params)
    alg = cfg.algorithm
    ocls = host.optimizers.get(alg.optimizer).obj
    m = problem.n_agents
    optimizers = [ocls(ocls.Params.model_validate(alg.params)) for _ in range(m)]
    strategies = []
    for _ in range(m):
        row = []
        for sname, sparams in alg.strategies:
            scls = host.strategies.get(sname).obj
            row.append(scls(scls.Params.model_validate(sparams)))
        strategies.append(row)
    ss = np.random.SeedSequence(spec.seed_entropy, spawn_key=spec.spawn_key)
    rngs = [np.random.default_rng(c) for c in ss.spawn(m)]
    return problem, optimizers, strategies, rngs


class RunTimeout(Exception):
    """A run went past its ``timeout_s``."""


#: how long past its time limit a run may still finish an import it is in (then it is stopped anyway)
IMPORT_GRACE_S = 60.0


def _importing(frame) -> bool:
    """Whether ``frame`` or a caller of it is executing inside Python's import machinery."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib._bootstrap"):
            return True
        frame = frame.f_back
    return False


@contextmanager
def _time_limit(seconds: float | None) -> Iterator[Callable[[int], None] | None]:
    """Yield an ``on_iteration`` check that raises :class:`RunTimeout` past ``seconds``.

    The check runs between iterations; in a main thread (serial CLI, pool workers) an
    interval timer also interrupts a step that hangs in Python code.  Dask runs tasks
    in worker threads, where only the check between iterations applies.
    """
    if seconds is None:
        yield None
        return
    deadline = time.monotonic() + seconds
    last = [0]

    def check(t: int) -> None:
        last[0] = t
        if time.monotonic() > deadline:
            raise RunTimeout(f"run exceeded its time limit timeout_s = {seconds:g} s (stopped after iteration {t})")

    def alarm(signum, frame) -> None:
        # an exception inside an import leaves the modules it finished bound to a half-made
        # parent (a later ``import matplotlib`` then lacks attributes in every run of this
        # process): wait for the import to end, up to IMPORT_GRACE_S, then stop the run
        if _importing(frame) and time.monotonic() < deadline + IMPORT_GRACE_S:
            signal.setitimer(signal.ITIMER_REAL, 0.01)
            return
        raise RunTimeout(f"run exceeded its time limit timeout_s = {seconds:g} s "
                         f"(interrupted during iteration {last[0] + 1})")

    timer = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if timer:
        previous = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield check
    finally:
        if timer:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)


def execute_run(spec: RunSpec, host: PluginHost) -> RunResult:
    """Execute one run with ``host``'s plugins; a plugin that raises gives a ``failed`` result, never an exception.

    That holds for ``SystemExit`` (a plugin calling ``sys.exit()``) and any other
    ``BaseException`` too; only ``KeyboardInterrupt`` (Ctrl-C, and SIGTERM through the
    CLI's handler) passes through, to stop the experiment as an interruption.  A plugin
    that changes the working folder has it changed back after its run (the results
    folder may be a relative path), and numpy's and Python's global generators are seeded
    for the run (:func:`_seeded_globals`).
    """
    cwd = os.getcwd()
    try:
        with _seeded_globals(spec):
            return _execute_run(spec, host)
    finally:
        if os.getcwd() != cwd:
            os.chdir(cwd)


#: the spawn-key entry of the stream that seeds numpy's and Python's global generators for a run
GLOBAL_STREAM = 2**32 - 1
#: held by a run while the global generators are seeded for it
_GLOBALS_LOCK = threading.RLock()


@contextmanager
def _seeded_globals(spec: RunSpec) -> Iterator[None]:
    """numpy's legacy global generator and Python's ``random`` seeded from the run's own
    ``SeedSequence`` (a child no agent's stream uses) for the run, the caller's states put back
    after.  A plugin should draw from ``state.rng``; one that calls ``np.random.rand`` or
    ``random.random`` still gets the same numbers in every executor and every rerun."""
    import random

    child = np.random.SeedSequence(spec.seed_entropy, spawn_key=(*spec.spawn_key, GLOBAL_STREAM))
    words = child.generate_state(4)
    # the generators are the process's: runs on several threads of one process (a Dask worker
    # with --nthreads above 1) take turns, or one would reseed the other's stream mid-run
    with _GLOBALS_LOCK:
        saved_np, saved_py = np.random.get_state(), random.getstate()
        np.random.seed(words)
        random.seed(int.from_bytes(words.tobytes(), "little"))
        try:
            yield
        finally:
            np.random.set_state(saved_np)
            random.setstate(saved_py)


def _execute_run(spec: RunSpec, host: PluginHost) -> RunResult:
    """:func:`execute_run` in the working folder it was called in, with the global generators seeded."""
    version = package_version()
    reached = [0]  # iterations completed, stored with a failed run
    searches: list = []  # the run's Search, whose evaluations a failed run is stored with
    try:
        problem, optimizers, strategies, rngs = build_run(spec, host)
        cfg = spec.config
        with _time_limit(spec.timeout_s) as limit:

            def on_iteration(t: int) -> None:
                reached[0] = t
                if limit is not None:
                    limit(t)

            outcome = run_search(
                problem, optimizers, strategies, cfg.budget, cfg.algorithm.population, rngs,
                comparison=cfg.comparison, bound_handling=cfg.bound_handling, on_iteration=on_iteration,
                on_start=searches.append,
            )
    except (KeyboardInterrupt, GeneratorExit):  # Ctrl-C and SIGTERM (cli._Terminated) stop the experiment
        raise
    except BaseException:  # noqa: BLE001 - a plugin's failure is data, sys.exit() included: stored with its traceback
        spent = searches[0].evaluations_so_far() if searches else 0
        return RunResult(spec=spec, status="failed", error=traceback.format_exc(), iterations=reached[0],
                         evaluations=spent, progress_known=True, version=version)
    try:
        agents, summary = storable(spec.config.problem.name, problem, outcome)
    except UnstorableValue as e:
        return RunResult(spec=spec, status="failed", error=f"{e} (run not stored as ok)",
                         iterations=outcome.iterations, evaluations=outcome.evaluations, progress_known=True,
                         version=version)
    except (KeyboardInterrupt, GeneratorExit):
        raise
    except BaseException:  # noqa: BLE001 - agent_names(), optimum() or describe() raised: this run's fault
        return RunResult(spec=spec, status="failed", error=traceback.format_exc(), iterations=outcome.iterations,
                         evaluations=outcome.evaluations, progress_known=True, version=version)
    return RunResult(
        spec=spec, status="ok", agents=agents, iterations=outcome.iterations, evaluations=outcome.evaluations,
        wall_time=outcome.wall_time, summary=summary,
        histories=[a.history.tolist() for a in outcome.agents], version=version,
    )


def storable(pname: str, problem, outcome) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The per-agent records and the summary of ``outcome`` (a run of problem ``pname``) as plain
    JSON-able values, or :class:`UnstorableValue` naming plugin and key (``mtjo-bench check`` asks too)."""
    names = problem.agent_names()
    agents = []
    for i, a in enumerate(outcome.agents):
        stats = {s: plain(st, f"strategy {s!r} stats") for s, st in a.strategy_stats.items()}
        agents.append({
            "agent": i,
            "name": plain(names[i], f"problem {pname!r} agent_names()[{i}]"),
            "fitness": float(a.fitness),
            "violation": float(a.violation),
            "components": plain(a.components, f"problem {pname!r} components"),
            "evaluations": int(a.evaluations),
            "best_x": a.best_x.tolist(),
            "strategy_stats": stats,
        })
        f_opt = problem.optimum(i)
        if f_opt is not None:  # the trace's values minus this are f - f_opt over evaluations
            agents[-1]["optimum"] = float(f_opt)
            agents[-1]["trace"] = a.trace.tolist()  # recorded by the framework: finite floats
            if a.trace_x is not None:  # the trace's last point: the final best may be another (infeasible) one
                agents[-1]["trace_x"] = a.trace_x.tolist()
    summary = plain(outcome.summary, f"problem {pname!r} describe()")
    if not isinstance(summary, dict):
        raise UnstorableValue(f"problem {pname!r} describe(): returned {type(summary).__name__}, expected a dict")
    return agents, summary
