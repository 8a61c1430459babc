"""The install layout: one import namespace, every package folder listed in pyproject."""

from __future__ import annotations

import tomllib
from pathlib import Path

import mtjo_bench

ROOT = Path(__file__).resolve().parents[1]


def _listed_packages() -> set[str]:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return set(cfg["tool"]["setuptools"]["packages"])


def test_every_package_folder_is_listed_in_pyproject():
    found = {"mtjo_bench"}
    for top in ("framework", "plugins", "scenarios"):
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT).parts
            found.add(".".join(("mtjo_bench", *rel)))
    listed = _listed_packages()
    assert found - listed == set(), f"package folders missing from pyproject.toml: {sorted(found - listed)}"
    assert listed - found == set(), f"pyproject.toml lists packages with no folder: {sorted(listed - found)}"


def test_public_api_is_reexported_from_the_top_package():
    from mtjo_bench import framework
    for name in framework.__all__:
        assert getattr(mtjo_bench, name) is getattr(framework, name), name


def test_the_installed_namespace_is_mtjo_bench():
    assert mtjo_bench.framework.__name__ == "mtjo_bench.framework"
    from mtjo_bench.plugins import optimizers
    assert optimizers.__name__ == "mtjo_bench.plugins.optimizers"
