"""Warm start of local pool workers.

The process pool uses the ``forkserver`` start method where the platform offers it,
with this module preloaded: the fork server imports it once, which discovers the
plugins and calls their :func:`~mtjo_bench.framework.hookspec.mtjo_warm_up` hooks
(the offshore problem loads its compiled kernel there).  Each worker is then forked
from that warm process and starts with the host discovered and the kernel loaded,
instead of importing and loading them itself.
"""

from __future__ import annotations

import sys

from .registry import get_host

__all__ = ["warm"]


def warm() -> None:
    """Discover the plugins and run their warm-up hooks; a failure is a warning (workers then start cold)."""
    try:
        get_host().pm.hook.mtjo_warm_up()
    except Exception as e:  # noqa: BLE001 - a plugin's warm-up must not stop the runs
        print(f"mtjo-bench: warning: warming the worker processes failed ({type(e).__name__}: {e}); "
              "each worker starts cold", file=sys.stderr)


if __name__ != "__main__":  # imported by the fork server (multiprocessing preload)
    warm()
