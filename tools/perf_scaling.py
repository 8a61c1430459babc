"""Measure the offshore problem's speed: the figures of ``docs/performance.md``.

Usage (from the repository root, one core)::

    OPENBLAS_NUM_THREADS=1 python tools/perf_scaling.py            # everything
    OPENBLAS_NUM_THREADS=1 python tools/perf_scaling.py --only runs --repeat 5

Sections (``--only``): ``throughput`` (path evaluations per second of the compiled
kernel at population 100 and one path at a time, and of the loop-based reference),
``startup`` (``mtjo-bench list``, a fresh worker's time to its first evaluation with
a warm JIT cache, and the JIT compile with an empty cache), ``runs`` (wall time of one 100 x 100 two-UAV MTJO and TJO run of
``scenarios/demo.toml``, and the share of it spent outside ``problem.evaluate``),
``scaling`` (time of one population evaluation against population size, key points
and fleet size, as ratios to the N = 100, K = 10, two-UAV case measured in the same
process).  Every figure is the median of ``--repeat`` repetitions.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from mtjo_bench.framework.config import load_experiment  # noqa: E402
from mtjo_bench.framework.runs import build_run, expand_runs  # noqa: E402
from mtjo_bench.framework.loop import run_search  # noqa: E402
from mtjo_bench.plugins.problems.offshore import OffshoreUAV  # noqa: E402
from mtjo_bench.framework.registry import get_host  # noqa: E402

HOST = get_host()

SCEN = ROOT / "scenarios"


CLOCK = time.process_time


def median_time(fn: Callable[[], object], repeat: int, number: int = 1) -> float:
    """Median over ``repeat`` rounds of the mean time (s) of ``number`` calls."""
    out = []
    for _ in range(repeat):
        t0 = CLOCK()
        for _ in range(number):
            fn()
        out.append((CLOCK() - t0) / number)
    return statistics.median(out)


def fleet(n_uav: int) -> dict:
    """``n_uav`` UAVs, starts on x = 5 and goals on x = 92, spread over y in [10, 90].

    The points avoid Scenario 1's zones and islands and are >= 3 km apart; the communication
    distance is 100 km, since the spread ends lie up to 80 km apart (the default 40 km is refused
    at validation, as no path could keep it).
    """
    ys = np.linspace(10.0, 90.0, n_uav)
    return {"uavs": [{"name": f"U{i + 1}", "start": [5.0, float(y), 2.0], "goal": [92.0, float(y), 5.0],
                      "distance": [3.0, 100.0]} for i, y in enumerate(ys)]}


def problem(n_uav: int = 2, key_points: int = 10) -> OffshoreUAV:
    raw = {"environment": "env/scenario1.toml", "fleet": fleet(n_uav), "key_points": key_points}
    return OffshoreUAV.from_params(OffshoreUAV.resolve_params(raw, SCEN))


def population(prob: OffshoreUAV, n: int, seed: int = 2026):
    rng = np.random.default_rng(seed)
    lo, hi = prob.bounds(0)
    X = lo + rng.random((n, lo.size)) * (hi - lo)
    team = [l + rng.random(l.size) * (h - l) for l, h in (prob.bounds(j) for j in range(prob.n_agents))]
    return X, team


def throughput(repeat: int) -> None:
    import offshore_reference as ref

    print("## throughput (Scenario 1, agent 0 against the team, population 100)")
    print("| fleet | kernel evals/s | one path per call (us) | reference evals/s | ratio kernel / reference |")
    print("|---|---|---|---|---|")
    for name in ("two_uav", "three_uav"):
        prob = OffshoreUAV.from_params(OffshoreUAV.resolve_params(
            {"environment": "env/scenario1.toml", "fleet": f"fleet/{name}.toml"}, SCEN))
        X, team = population(prob, 100)
        prob.evaluate(X, 0, team)  # compile or load the kernel
        tv = median_time(lambda: prob.evaluate(X, 0, team), repeat, number=20)
        t1 = median_time(lambda: prob.evaluate(X[:1], 0, team), repeat, number=200)
        tr = median_time(lambda: [ref.cost(prob, x, 0, team) for x in X[:10]], max(3, repeat // 2)) * 10
        print(f"| {name} | {100 / tv:,.0f} | {t1 * 1e6:.1f} | {100 / tr:,.0f} | {tr / tv:,.0f}x |")


_WORKER = """
import time
clock = time.{clock}
t0 = clock()
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.config import load_experiment
from mtjo_bench.framework.runs import build_run, expand_runs
host = get_host()
t1 = clock()
spec = next(s for s in expand_runs(load_experiment({demo!r}, host=host)) if s.label == "TJO")
prob, opts, strats, rngs = build_run(spec, host)
t2 = clock()
lo, hi = prob.bounds(0)
prob.evaluate(((lo + hi) / 2)[None, :], 0, [(l + h) / 2 for l, h in (prob.bounds(j) for j in range(prob.n_agents))])
t3 = clock()
print(t1 - t0, t2 - t1, t3 - t2)
"""


_FORKED = """
import time
from mtjo_bench.framework.executors import worker_context


def ready():
    # everything a worker needs before its first offshore evaluation, timed inside it
    t = time.perf_counter()
    from mtjo_bench.framework.registry import get_host
    from mtjo_bench.plugins.problems.offshore.problem import OffshoreUAV
    get_host()
    p = OffshoreUAV.from_params(OffshoreUAV.resolve_params({"environment": "scenario1", "fleet": "two_uav"}))
    team = [(lo + hi) / 2 for lo, hi in (p.bounds(j) for j in range(p.n_agents))]
    p.evaluate(team[0][None, :], 0, team)
    return time.perf_counter() - t


if __name__ == "__main__":
    ctx = worker_context()
    spent = []
    for _ in range(2):
        t = time.perf_counter()
        with ctx.Pool(1) as pool:
            inside = pool.apply(ready)
        spent.append(time.perf_counter() - t)
    print(spent[0], inside, spent[1])
"""


def startup(repeat: int) -> None:
    """Process start-up costs, each in a fresh interpreter (the way a worker starts)."""
    import os
    import subprocess
    import tempfile

    py = sys.executable
    import resource

    code = _WORKER.format(demo=str(SCEN / "demo.toml"), clock=CLOCK.__name__)

    def fresh(env=None) -> list[float]:
        out = subprocess.run([py, "-c", code], capture_output=True, text=True, check=True, env=env)
        return [float(v) for v in out.stdout.split()]

    fresh()  # the JIT cache is warm from here on
    warm = [fresh() for _ in range(repeat)]
    lists = []
    for _ in range(repeat):
        if CLOCK is time.process_time:
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([py, "-m", "mtjo_bench", "list"], capture_output=True, check=True)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            lists.append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
        else:
            t0 = time.perf_counter()
            subprocess.run([py, "-m", "mtjo_bench", "list"], capture_output=True, check=True)
            lists.append(time.perf_counter() - t0)
    empty = tempfile.mkdtemp(prefix="numba-cold-")
    cold = fresh({**os.environ, "NUMBA_CACHE_DIR": empty})  # an empty cache: full compile
    med = [statistics.median(w[i] for w in warm) for i in range(3)]
    print("## start-up (fresh interpreters, medians)")
    print("| what | seconds |")
    print("|---|---|")
    print(f"| `python -m mtjo_bench list` (whole process) | {statistics.median(lists):.3f} |")
    print(f"| worker: import + plugin discovery | {med[0]:.3f} |")
    print(f"| worker: build the first offshore run (numba import included) | {med[1]:.3f} |")
    print(f"| worker: first evaluation, warm JIT cache | {med[2]:.3f} |")
    print(f"| worker ready after discovery (build + first evaluation, warm cache) | {med[1] + med[2]:.3f} |")
    print(f"| first evaluation with an empty JIT cache (compile, once per machine) | {cold[2]:.3f} |")
    script = Path(tempfile.mkdtemp(prefix="mtjo-forked-")) / "forked.py"
    script.write_text(_FORKED, encoding="utf-8")  # a file: forked workers import their function from it
    forked = subprocess.run([py, str(script)], capture_output=True, text=True, check=True).stdout.split()
    print(f"| pool worker forked from the warm fork server: fork to first evaluation | {float(forked[1]):.3f} |")
    print(f"| the fork server's own start (once per CLI run; first pool start to first result) | {float(forked[0]):.3f} |")
    print(f"| a second pool from the same server: start to first result | {float(forked[2]):.3f} |")


def _timed(fn: Callable, spent: dict[str, float], key: str) -> Callable:
    """``fn`` wrapped so that its wall time accumulates in ``spent[key]``."""

    def wrapper(*a, **k):
        t0 = CLOCK()
        try:
            return fn(*a, **k)
        finally:
            spent[key] += CLOCK() - t0

    return wrapper


def runs(repeat: int) -> None:
    exp = load_experiment(SCEN / "demo.toml", host=HOST)
    specs = {s.label: s for s in expand_runs(exp) if s.run_index == 0}
    print("## one run (demo.toml, Scenario 1, 2 UAVs, N = 100, T = 100, run index 0)")
    print("| algorithm | time (s) | in problem.evaluate | in problem.block_risks | rest | total fitness |")
    print("|---|---|---|---|---|---|")
    for label in ("MTJO", "TJO"):
        walls, evals, risks = [], [], []
        fitness = None
        for _ in range(repeat):
            prob, opts, strats, rngs = build_run(specs[label], HOST)
            lo, hi = prob.bounds(0)
            prob.evaluate(lo[None, :], 0, [l for l, _ in (prob.bounds(j) for j in range(prob.n_agents))])  # JIT load
            spent = {"evaluate": 0.0, "block_risks": 0.0}
            for name in spent:
                setattr(prob, name, _timed(getattr(prob, name), spent, name))
            cfg = specs[label].config
            t0 = CLOCK()
            out = run_search(prob, opts, strats, cfg.budget, cfg.algorithm.population, rngs,
                             comparison=cfg.comparison, bound_handling=cfg.bound_handling)
            walls.append(CLOCK() - t0)
            evals.append(spent["evaluate"])
            risks.append(spent["block_risks"])
            fitness = out.total_fitness
        w, e, r = statistics.median(walls), statistics.median(evals), statistics.median(risks)
        rest = w - e - r
        print(f"| {label} | {w:.3f} | {e:.3f} s ({e / w:.0%}) | {r:.3f} s ({r / w:.0%}) | "
              f"{rest:.3f} s ({rest / w:.0%}) | {fitness!r} |")


def scaling(repeat: int) -> None:
    def t_eval(prob: OffshoreUAV, n: int) -> float:
        X, team = population(prob, n)
        return median_time(lambda: prob.evaluate(X, 0, team), repeat, number=10)

    base_prob = problem()
    t_eval(base_prob, 100)  # warm-up
    base = t_eval(base_prob, 100)
    print(f"## scaling of one evaluate() call (spread fleet; baseline N = 100, K = 10, 2 UAVs: {base * 1e3:.2f} ms)")
    print("| varied | value | time (ms) | ratio to baseline | time per path (us) |")
    print("|---|---|---|---|---|")
    for n in (25, 50, 100, 200, 400):
        t = t_eval(base_prob, n)
        print(f"| population | {n} | {t * 1e3:.2f} | {t / base:.2f} | {t / n * 1e6:.1f} |")
    for k in (5, 10, 20):
        t = t_eval(problem(key_points=k), 100)
        print(f"| key points | {k} | {t * 1e3:.2f} | {t / base:.2f} | {t / 100 * 1e6:.1f} |")
    for m in (2, 3, 5, 8):
        t = t_eval(problem(n_uav=m), 100)
        print(f"| UAVs | {m} | {t * 1e3:.2f} | {t / base:.2f} | {t / 100 * 1e6:.1f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("throughput", "startup", "runs", "scaling"), action="append",
                    help="run only these sections (repeatable); default: all")
    ap.add_argument("--repeat", type=int, default=5, help="repetitions per figure (median reported)")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="cpu: this process's CPU time (default; robust to a shared machine); wall: wall time")
    a = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if a.clock == "cpu" else time.perf_counter
    for name in a.only or ("throughput", "startup", "runs", "scaling"):
        {"throughput": throughput, "startup": startup, "runs": runs, "scaling": scaling}[name](a.repeat)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
