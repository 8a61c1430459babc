"""One process at a time creates or rebuilds a results folder's database.

Two commands started together on a new folder (two ``run``), or two reading commands on
a fresh clone's archived folder (each would rebuild ``results.sqlite`` from
``results.jsonl.xz``), must not both create the file: the second would find it empty or
half built.  :func:`folder_lock` holds an exclusive ``flock`` on the folder itself (a
directory can be locked on Linux and macOS, so no lock file is left in the folder) while
the database is created or rebuilt; the other process waits and then finds it complete.
The lock is released when the process ends, however it ends.  Nested use in one process
is allowed (the second ``with`` does not wait for the first).  Where ``fcntl`` is missing
(Windows) it does nothing.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["folder_lock"]

#: folders this process holds the lock of, with how many ``with`` blocks hold it
_held: dict[Path, int] = {}


@contextlib.contextmanager
def folder_lock(folder: str | Path) -> Iterator[None]:
    """Hold the exclusive lock of ``folder`` (which must exist) for the ``with`` block."""
    key = Path(folder).resolve()
    if fcntl is None or key in _held:
        _held[key] = _held.get(key, 0) + 1
        try:
            yield
        finally:
            _held[key] -= 1
            if not _held[key]:
                del _held[key]
        return
    fd = os.open(key, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        _held[key] = 1
        try:
            yield
        finally:
            del _held[key]
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
