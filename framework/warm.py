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

__all__ = ["warm", "warm_host"]


def warm_host(host) -> None:
    """Run the warm-up hooks of ``host``'s plugins in this process; a failure is a warning (the
    runs then start cold: the first pays the loading in its wall time)."""
    try:
        host.pm.hook.mtjo_warm_up()
    except Exception as e:  # noqa: BLE001 - a plugin's warm-up must not stop the runs
        print(f"mtjo-bench: warning: warming up the plugins failed ({type(e).__name__}: {e}); "
              "the first run starts cold", file=sys.stderr)


def warm() -> None:
    """Discover the plugins and run their warm-up hooks (the fork server's, for its workers)."""
    warm_host(get_host())


if __name__ != "__main__":  # imported by the fork server (multiprocessing preload)
    warm()
