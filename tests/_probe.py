"""Functions run inside worker processes by the tests (importable by name in a child)."""

from __future__ import annotations

import sys


def loaded(modules: list[str]) -> dict[str, bool]:
    """Which of ``modules`` this process has imported, and whether its plugin host exists."""
    from mtjo_bench.framework import registry

    out = {m: m in sys.modules for m in modules}
    out["host"] = registry._HOST is not None
    return out
