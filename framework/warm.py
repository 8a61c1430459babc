"""Warm start of local pool workers.

The process pool uses the ``forkserver`` start method where the platform offers it,
with this module preloaded: the fork server imports it once, which discovers the
plugins and calls their :func:`~mtjo_bench.framework.hookspec.mtjo_warm_up` hooks
(the offshore problem loads its compiled kernel there).  Each worker is then forked
from that warm process and starts with the host discovered and the kernel loaded,
instead of importing and loading them itself.
"""

from __future__ import annotations

from .registry import get_host

__all__ = ["warm"]


def warm() -> None:
    """Discover the plugins and run their warm-up hooks (the fork server's, for its workers), and
    fingerprint the code once for every worker (the version stored with each run)."""
    from .runs import package_version

    get_host().warm_up()
    package_version()


if __name__ != "__main__":  # imported by the fork server (multiprocessing preload); nothing else imports it
    warm()
