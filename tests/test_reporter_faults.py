"""A faulty reporter fails alone: the others build, the command names it in one line and exits 1."""

from __future__ import annotations

from pathlib import Path

import pytest

from mtjo_bench.framework import cli as cli_mod
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import StoreError
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.report import FAILED_REPORTERS_DIR, Reporter, build_reports

from _inproc import cli_here
from conftest import small_experiment


def _reporter(name: str, returns=None, raises: Exception | None = None) -> type[Reporter]:
    def build(self, store, out_dir: Path):
        if raises is not None:
            raise raises
        return returns(out_dir) if callable(returns) else returns

    return type(f"R_{name}", (Reporter,), {"name": name, "build": build, "__doc__": f"test reporter {name}"})


def _good(out_dir: Path) -> list[Path]:
    path = out_dir / "good.md"
    path.write_text("# good\n", encoding="utf-8")
    return [path]


FAULTY = {
    "rep_raise": _reporter("rep_raise", raises=RuntimeError("the plugin's own fault\nsecond line")),
    "rep_none": _reporter("rep_none", returns=None),
    "rep_str": _reporter("rep_str", returns=lambda d: str(_good(d)[0])),
    "rep_item": _reporter("rep_item", returns=lambda d: [_good(d)[0], 42]),
}
GOOD = _reporter("rep_good", returns=_good)


class PandasFault(Reporter):
    """A reporter with a wrong column name: pandas raises, deep in its own code."""

    name = "rep_pandas"

    def build(self, store, out_dir: Path):
        return store.runs_frame().groupby("algorithm").size()  # the column is "label"
FAULTY["rep_exit"] = _reporter("rep_exit", raises=SystemExit(0))
FAULTY["rep_ghost"] = _reporter("rep_ghost", returns=lambda d: [*_good(d), "/nonexistent/ghost.md"])
FAULTY["rep_gen"] = _reporter("rep_gen", returns=lambda d: (p for p in _good(d)))  # any iterable of paths
FAULTY["rep_store"] = _reporter("rep_store", raises=StoreError("results.sqlite: the database is damaged"))


class Plugin:
    @hookimpl
    def mtjo_register_reporters(self, registry):
        for cls in (*FAULTY.values(), GOOD, PandasFault):
            registry.add(cls)


@pytest.fixture
def folder_and_host(tmp_path, host_with, monkeypatch):
    host = host_with(Plugin())
    run_experiment(resolve_experiment(small_experiment(runs=1), host=host), tmp_path,
                   executor=SerialExecutor(host=host))
    monkeypatch.setattr(cli_mod, "_host", lambda: host)
    return tmp_path, host


@pytest.mark.parametrize("name, says", [
    ("rep_raise", "RuntimeError: the plugin's own fault (in build, test_reporter_faults.py:"),
    ("rep_none", "TypeError: build() returned NoneType None; it must return a list of the paths"),
    # a str is a path, not a list of them (iterating it would give characters)
    ("rep_str", "TypeError: build() returned str '"),
    ("rep_item", "TypeError: build() returned a list holding int 42; every item must be the path"),
    ("rep_exit", "SystemExit: "),  # a plugin calling sys.exit must not end the command silently
    # a report line for a file that is not there would send the reader nowhere
    ("rep_ghost", "FileNotFoundError: build() returned 1 path(s) of no file, e.g. '/nonexistent/ghost.md'"),
])
def test_a_faulty_reporter_fails_alone_with_one_line(folder_and_host, name, says):
    folder, _ = folder_and_host
    res = cli_here("report", folder, "--reporter", name, "--reporter", "rep_good")
    assert res.returncode == 1, (res.stdout, res.stderr)
    assert (folder / "good.md").exists() and f"report: {folder / 'good.md'}" in res.stdout  # the next one built
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 2 and "Traceback" not in res.stderr, res.stderr
    assert lines[0].startswith(f"  failed: reporter '{name}' failed: ") and says in lines[0], lines[0]
    log = folder / FAILED_REPORTERS_DIR / f"{name}.txt"
    assert f"traceback in {log}" in lines[0] and "Traceback (most recent call last)" in log.read_text()
    assert "the other reporters were built; the exit code is 1" in lines[1]


def test_a_fault_inside_a_library_call_names_the_reporters_own_line(folder_and_host):
    import inspect

    folder, _ = folder_and_host
    res = cli_here("report", folder, "--reporter", "rep_pandas")
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    line = inspect.getsourcelines(PandasFault.build)[1] + 1
    assert f"KeyError: 'algorithm' (in build, test_reporter_faults.py:{line}); traceback in" in res.stderr, res.stderr
    assert "pandas" in (folder / FAILED_REPORTERS_DIR / "rep_pandas.txt").read_text()  # it did raise in pandas


def test_only_plugin_code_is_blamed_and_without_any_the_last_frame_is_named(folder_and_host):
    import json
    import traceback

    import pandas

    from mtjo_bench.framework import blame, report
    from mtjo_bench.plugins.reporters import markdown

    assert blame.is_plugin_code(__file__) and blame.is_plugin_code(markdown.__file__)  # built-ins are plugins
    assert not any(blame.is_plugin_code(f) for f in (report.__file__, pandas.__file__, json.__file__, "<string>"))
    try:
        json.loads("{")  # raises in the standard library, called from here
    except ValueError as e:
        frames = traceback.extract_tb(e.__traceback__)
        assert blame.plugin_frame(frames).filename == __file__
        assert blame.plugin_frame(frames[1:]) is None
        failure = report._failure("r", e.with_traceback(e.__traceback__.tb_next), folder_and_host[0])
    assert f"(in {frames[-1].name}, {Path(frames[-1].filename).name}:{frames[-1].lineno})" in failure.message


def test_a_lone_failing_reporter_does_not_claim_that_others_were_built(folder_and_host):
    folder, _ = folder_and_host
    res = cli_here("report", folder, "--reporter", "rep_raise")
    assert res.returncode == 1
    assert res.stderr.splitlines()[-1] == "  the exit code is 1", res.stderr
    both = cli_here("report", folder, "--reporter", "rep_raise", "--reporter", "rep_none")  # two, both failing
    assert both.stderr.splitlines()[-1] == "  the exit code is 1" and "other reporters" not in both.stderr


def test_the_traceback_file_goes_when_the_reporter_builds_again(folder_and_host, monkeypatch):
    folder, host = folder_and_host
    assert cli_here("report", folder, "--reporter", "rep_raise").returncode == 1
    assert (folder / FAILED_REPORTERS_DIR / "rep_raise.txt").exists()
    monkeypatch.setattr(FAULTY["rep_raise"], "build", lambda self, store, out_dir: _good(out_dir))
    assert cli_here("report", folder, "--reporter", "rep_raise").returncode == 0
    assert not (folder / FAILED_REPORTERS_DIR).exists()


def test_run_builds_the_other_reporters_and_exits_1(tmp_path, host_with, monkeypatch):
    host = host_with(Plugin())
    monkeypatch.setattr(cli_mod, "_host", lambda: host)
    exp = tmp_path / "e.toml"
    exp.write_text('name = "e"\nruns = 1\nseed = 1\npopulation = 6\nbudget = { iterations = 2 }\n'
                   'reporters = ["rep_none", "markdown", "rep_good"]\n'
                   '[problem]\nname = "sphere"\nparams = { dim = 2 }\n'
                   '[[algorithms]]\nlabel = "RS"\noptimizer = "random_search"\n', encoding="utf-8")
    res = cli_here("run", exp, "--out", tmp_path / "out", "--jobs", "1", "--quiet")
    assert res.returncode == 1, (res.stdout, res.stderr)
    assert "1 run(s) done, 0 failed" in res.stdout
    assert (tmp_path / "out" / "summary.md").exists() and (tmp_path / "out" / "good.md").exists()
    assert "reporter 'rep_none' failed: TypeError" in res.stderr and "Traceback" not in res.stderr


def test_without_on_failure_the_first_fault_is_raised_after_the_others(folder_and_host):
    folder, host = folder_and_host
    with pytest.raises(RuntimeError, match="the plugin's own fault"):
        build_reports(folder, ["rep_raise", "rep_good"], host=host)
    assert (folder / "good.md").exists()


def test_a_return_value_error_names_no_framework_line_and_an_iterable_is_fine(folder_and_host):
    folder, _ = folder_and_host
    res = cli_here("report", folder, "--reporter", "rep_none")
    assert "(in _written" not in res.stderr and "report.py" not in res.stderr
    assert cli_here("report", folder, "--reporter", "rep_gen").returncode == 0


def test_a_damaged_store_is_the_folders_fault_not_the_reporters(folder_and_host):
    folder, _ = folder_and_host
    res = cli_here("report", folder, "--reporter", "rep_store", "--reporter", "rep_good")
    assert res.returncode == 2 and res.stderr.strip() == "mtjo-bench: error: results.sqlite: the database is damaged"


def test_html_asked_of_reporters_that_write_none_is_refused_before_any_work(folder_and_host, tmp_path):
    folder, _ = folder_and_host
    res = cli_here("report", folder, "--reporter", "rep_good", "--html")
    assert res.returncode == 2 and not (folder / "good.md").exists()
    assert res.stderr.strip().startswith("mtjo-bench: error: --html: none of the reporters ['rep_good'] writes HTML")
    assert "add --reporter full" in res.stderr
    exp = tmp_path / "e.toml"
    exp.write_text('name = "h"\nruns = 1\nseed = 1\npopulation = 6\nbudget = { iterations = 2 }\n'
                   '[problem]\nname = "sphere"\nparams = { dim = 2 }\n'
                   '[[algorithms]]\nlabel = "RS"\noptimizer = "random_search"\n', encoding="utf-8")
    res = cli_here("run", exp, "--out", tmp_path / "h", "--html", "--quiet")
    assert res.returncode == 2 and not (tmp_path / "h").exists()  # before any run


def test_a_plugin_installed_into_site_packages_is_plugin_code(tmp_path, monkeypatch):
    import importlib

    from mtjo_bench.framework import blame

    site = tmp_path / "site-packages"
    (site / "third_party_plugin").mkdir(parents=True)
    (site / "third_party_plugin" / "__init__.py").write_text("", encoding="utf-8")
    (site / "some_library.py").write_text("", encoding="utf-8")
    info = site / "third_party_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: third-party-plugin\nVersion: 1.0\n", encoding="utf-8")
    (info / "entry_points.txt").write_text("[mtjo_bench]\nthird = third_party_plugin.plugin\n", encoding="utf-8")
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    blame._installed_plugin_roots.cache_clear()
    try:
        # the entry point's package is the plugin's own code; another module beside it is a library
        assert blame.is_plugin_code(str(site / "third_party_plugin" / "plugin.py"))
        assert not blame.is_plugin_code(str(site / "some_library.py"))
    finally:
        blame._installed_plugin_roots.cache_clear()
