"""Functions run inside worker processes by the tests (importable by name in a child)."""

from __future__ import annotations

import sys


def loaded(modules: list[str]) -> dict[str, bool]:
    """Which of ``modules`` this process has imported, and whether its plugin host exists."""
    from mtjo_bench.framework import registry

    out = {m: m in sys.modules for m in modules}
    out["host"] = registry._HOST is not None
    return out


def parallel_rows(rows: int) -> float:
    """Score ``rows`` random two-UAV paths through the kernel's parallel loop (threads=2)."""
    import numpy as np

    from mtjo_bench.plugins.problems.offshore.problem import OffshoreUAV

    p = OffshoreUAV.from_params(OffshoreUAV.resolve_params({"environment": "scenario1", "fleet": "two_uav"}))
    lo, hi = p.bounds(0)
    team = [(a + b) / 2 for a, b in (p.bounds(j) for j in range(p.n_agents))]
    X = lo + np.random.default_rng(0).random((rows, len(lo))) * (hi - lo)
    out = p.kernels[0].run(X, *p._partners(0, team), threads=2)
    return float(np.nansum(np.where(np.isfinite(out[:, 0]), out[:, 0], 0.0)))


def child_on_sigint() -> tuple[bool, int | None]:
    """Whether this process takes SIGINT itself (a KeyboardInterrupt), and the exit code of a
    program it starts when that program gets SIGINT (None: it is still running after 10 s)."""
    import os
    import signal
    import subprocess
    import time

    took = False
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)
    except KeyboardInterrupt:
        took = True
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    time.sleep(0.5)
    child.send_signal(signal.SIGINT)
    try:
        return took, child.wait(timeout=10)
    except subprocess.TimeoutExpired:
        child.kill()
        return took, None
