"""Docs are kept honest by tests: hooks, parameters, CHOOSE sections, README commands."""

from __future__ import annotations

import re

import pytest
from pathlib import Path

from mtjo_bench.framework import hookspec
from mtjo_bench.framework.docgen import parameters_markdown
from mtjo_bench.framework.registry import Preset, get_host

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def test_every_pluggy_hook_is_documented():
    text = (DOCS / "hooks.md").read_text()
    hooks = [n for n in hookspec.__all__ if n.startswith("mtjo_")]
    assert len(hooks) <= 10
    for name in hooks:
        args = ",".join(p for p in getattr(hookspec, name).__code__.co_varnames[:getattr(hookspec, name).__code__.co_argcount])
        assert f"`{name}({args})`" in text, f"{name} missing from docs/hooks.md"


def test_parameter_reference_is_current():
    committed = (DOCS / "parameters.md").read_text()
    assert committed == parameters_markdown(get_host()), (
        "docs/parameters.md is stale: regenerate with `python -m mtjo_bench.framework.docgen > docs/parameters.md`")


#: the page(s) on which each kind of built-in plugin has its section
PAGES = {"optimizer": ("optimizers.md",), "strategy": ("strategies.md",),
         "problem": ("problems.md", "offshore.md"), "reporter": ("reports.md",)}


def _builtins(kind: str) -> list[str]:
    """Every plugin of ``kind`` this project registers (presets included), asked of the registry."""
    return [e.name for e in get_host().registry(kind).entries() if e.package.startswith("mtjo-bench")]


def _headings(page: str) -> list[str]:
    text = re.sub(r"^```.*?^```", "", (DOCS / page).read_text(), flags=re.S | re.M)  # no code blocks
    return re.findall(r"^#{1,4} +(.+?) *$", text, re.M)


def _names_the_plugin(heading: str, name: str) -> bool:
    """A heading is a plugin's section when it names it in backticks or starts with ``name:``."""
    return f"`{name}`" in heading or heading.startswith(f"{name}:")


@pytest.mark.parametrize("kind", sorted(PAGES))
def test_every_builtin_plugin_has_its_doc_section(kind):
    names = _builtins(kind)
    assert names, f"no built-in {kind} registered"
    headings = [h for page in PAGES[kind] for h in _headings(page)]
    missing = [n for n in names if not any(_names_the_plugin(h, n) for h in headings)]
    assert not missing, f"{kind}s without a section heading in docs/{' or docs/'.join(PAGES[kind])}: {missing}"


def test_a_mention_in_running_text_is_not_a_section():
    assert _names_the_plugin("hho: Harris hawks optimization", "hho")
    assert _names_the_plugin("G: `risk_guidance` (Eqs. 17-21)", "risk_guidance")
    assert not _names_the_plugin("Comparison experiment", "hho")
    assert not _names_the_plugin("ssa: canonical salp swarm", "issa")
    headings = _headings("optimizers.md")
    assert "Tests" in headings and not any("`tjo` | TJO" in h for h in headings)  # table rows are no headings


def _tests() -> tuple[set[str], set[str]]:
    """Test module names and test function names of the suite."""
    files = list((ROOT / "tests").rglob("test_*.py"))
    functions = {t for f in files for t in re.findall(r"^\s*def (test_\w+)", f.read_text(), re.M)}
    return {f.stem for f in files}, functions


@pytest.mark.parametrize("kind", sorted(PAGES))
def test_every_builtin_plugin_has_a_test_of_its_own(kind):
    """Beyond the registry-wide contract: a test function ``test_<name>[_...]`` or a test
    module ``test_[..._]<name>.py`` (datasette's ``test_hook_<name>`` rule)."""
    modules, functions = _tests()

    def own(name: str) -> bool:
        named = any(t == f"test_{name}" or t.startswith(f"test_{name}_") for t in modules | functions)
        return named or any(re.fullmatch(rf"test_[a-z]+_{name}", m) for m in modules)

    missing = [n for n in _builtins(kind) if not own(n)]
    assert not missing, f"{kind}s without a test of their own (test_<name>_...): {missing}"


def test_choose_pages_exist_and_have_a_choose_section():
    index = (DOCS / "choices.md").read_text()
    pages = re.findall(r"\(([a-z_]+\.md)#choose-decisions\)", index)
    assert sorted(pages) == ["offshore.md", "optimizers.md", "performance.md", "reports.md", "strategies.md"]
    for page in pages:
        text = (DOCS / page).read_text()
        assert re.search(r"^#+ CHOOSE decisions", text, re.M), f"{page} lacks a 'CHOOSE decisions' heading"


def test_readme_quick_start_is_two_commands_that_exist():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start\s+```bash\n(.*?)```", readme, re.S).group(1).strip().splitlines()
    assert len(block) == 2
    assert block[0].startswith("pip install . && mtjo-bench run ")
    scenario = block[0].split("mtjo-bench run ")[1].split()[0]
    from mtjo_bench.framework.library import experiment_path

    assert experiment_path(scenario).is_file()  # a built-in name (package data) or a path
    assert block[1] == 'pip install -e ".[test]" && pytest'
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install --quiet -e ".[test]"' in ci and "pytest_must_collect -q\n" in ci
    assert "pytest_must_collect -q -m slow" in ci and "mtjo_bench-*.whl" in ci


def test_the_benchmark_example_of_performance_md_runs():
    # the public-API recipe for benchmarking one's own optimizer; untimed here, so it cannot rot
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    assert "examples/benchmark/test_bench_offshore.py" in (root / "docs" / "performance.md").read_text()
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_ADDOPTS"}
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xdist", "-p", "no:cacheprovider",
                          "-o", "addopts=", "--benchmark-disable", str(root / "examples" / "benchmark")],
                         capture_output=True, text=True, timeout=600, env=env, cwd=root)
    assert res.returncode == 0 and "2 passed" in res.stdout, res.stdout + res.stderr
