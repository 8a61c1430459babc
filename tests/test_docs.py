"""Docs are kept honest by tests: hooks, parameters, CHOOSE sections, README commands."""

from __future__ import annotations

import re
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
        assert f"`{name}(registry)`" in text, f"{name} missing from docs/hooks.md"


def test_parameter_reference_is_current():
    committed = (DOCS / "parameters.md").read_text()
    assert committed == parameters_markdown(), (
        "docs/parameters.md is stale: regenerate with `python -m mtjo_bench.framework.docgen > docs/parameters.md`")


def test_every_builtin_plugin_has_its_doc_section():
    host = get_host()
    pages = {"optimizer": (DOCS / "optimizers.md").read_text(), "strategy": (DOCS / "strategies.md").read_text()}
    for kind, page in pages.items():
        for e in host.registry(kind).entries():
            if e.package.startswith("mtjo-bench") and not isinstance(e.obj, Preset):
                assert re.search(rf"`{e.name}`", page), f"{kind} {e.name} has no section in its doc page"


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
