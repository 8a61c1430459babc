"""Shared fixtures: small problems and helpers for building runs."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from mtjo_bench.framework import registry as registry_mod

ROOT = Path(__file__).resolve().parents[1]

# Byte-code caches.  With PYTHONDONTWRITEBYTECODE set, pytest rewrites the asserts of
# every test module from scratch in each xdist worker, and every CLI subprocess a test
# starts compiles the package again: about 4 s of collection per worker on the 2-core
# machine.  The tree still gets no .pyc file, as asked: the caches go to a folder under
# the temporary directory (PYTHONPYCACHEPREFIX, which pytest's rewriting honours too).
if sys.dont_write_bytecode:
    _prefix = Path(tempfile.gettempdir()) / "mtjo-bench-test-pycache"
    sys.pycache_prefix = str(_prefix)
    sys.dont_write_bytecode = False
    os.environ["PYTHONPYCACHEPREFIX"] = str(_prefix)
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
QUICK = os.environ.get("MTJO_QUICK", "") == "1"


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def host_with():
    """A fresh host: the installed plugins plus the given plugin objects (pass it on explicitly)."""

    def build(*plugins):
        return registry_mod.build_host(plugins=plugins)

    return build


def plugin_of(*, optimizers=(), strategies=(), problems=()):
    """A plugin object registering the given classes, for ``build_host(plugins=[...])``."""
    from mtjo_bench.framework.hookspec import hookimpl

    class Plugin:
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            for cls in optimizers:
                registry.add(cls)

        @hookimpl
        def mtjo_register_strategies(self, registry):
            for cls in strategies:
                registry.add(cls)

        @hookimpl
        def mtjo_register_problems(self, registry):
            for cls in problems:
                registry.add(cls)

    return Plugin()


def small_experiment(**overrides) -> dict:
    raw = {
        "name": "t",
        "runs": 3,
        "seed": 11,
        "population": 10,
        "budget": {"iterations": 5},
        "problem": {"name": "sphere", "params": {"dim": 4}},
        "algorithms": [{"label": "TJO", "optimizer": "tjo"},
                       {"label": "RS", "optimizer": "random_search"}],
    }
    raw.update(overrides)
    return raw


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
