"""The command line, end to end, in real subprocesses."""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from _venv import TempVenv

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, cwd=None, check=True):
    exe = shutil.which("mtjo-bench", path=os.path.dirname(sys.executable)) or "mtjo-bench"
    proc = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "COLUMNS": "200"}, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def test_list_shows_builtins_with_their_package():
    out = cli("list", "--width", "220").stdout
    for name in ("tjo", "random_search", "sphere", "rastrigin", "rosenbrock", "ackley", "griewank",
                 "schwefel", "markdown"):
        assert re.search(rf"\b{name}\b", out), name
    assert "mtjo-bench 0.1.0" in out and "builtin-optimizers" in out


def test_run_quick_writes_store_and_report_then_resumes(tmp_path):
    out = tmp_path / "q"
    first = cli("run", ROOT / "scenarios" / "quick.toml", "--out", out, "--jobs", "2", "--quiet")
    assert "45 run(s) done, 0 failed" in first.stdout
    assert (out / "results.sqlite").exists() and (out / "summary.md").exists()
    summary = (out / "summary.md").read_text()
    assert "## quick: sphere" in summary and "| TJO |" in summary
    second = cli("run", ROOT / "scenarios" / "quick.toml", "--out", out, "--quiet")
    assert "0 run(s) done, 0 failed, 45 already stored" in second.stdout
    with sqlite3.connect(out / "results.sqlite") as c:
        assert c.execute("SELECT COUNT(*), COUNT(DISTINCT key) FROM runs").fetchone() == (45, 45)
    csv = cli("export", out).stdout
    assert "wrote 45 rows" in csv and (out / "runs.csv").exists()
    rep = cli("report", out).stdout
    assert "summary.md" in rep


def test_validate_prints_plan():
    out = cli("validate", ROOT / "scenarios" / "quick.toml").stdout
    assert "valid" in out and "3 problem(s) x 3 variant(s) x 5 runs = 45 runs" in out


def test_user_errors_are_one_message_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "scenarios" / "quick.toml").read_text().replace('optimizer = "tjo"', 'optimizer = "tj0"', 1))
    for args in (("validate", bad), ("run", bad, "--out", tmp_path / "o"), ("report", tmp_path / "none"),
                 ("run", tmp_path / "missing.toml"), ("run", ROOT / "scenarios" / "quick.toml", "--jobs", "0")):
        proc = cli(*args, check=False)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and proc.stderr.startswith("mtjo-bench: error:"), proc.stderr
    assert not (tmp_path / "o").exists(), "a bad config must fail before anything is written"


@pytest.fixture
def example_plugin(tmp_path):
    """The README's plugin example in its own folder, beside a results/ folder (the default
    output folder when you run from there), installed into a throw-away venv."""
    dst = tmp_path / "plugin-example"
    shutil.copytree(ROOT / "examples" / "plugin-example", dst)
    (dst / "results" / "example-plugin").mkdir(parents=True)
    (dst / "results" / "example-plugin" / "summary.md").write_text("# an earlier run\n")
    env = TempVenv(tmp_path / "venv")
    env.pip_install("--no-deps", "--no-build-isolation", dst)
    return dst, env


def test_readme_plugin_example_installs_lists_and_runs(example_plugin, tmp_path):
    folder, env = example_plugin
    listed = env.run("list", "--width", "220").stdout
    assert re.search(r"gaussian_es\s+│\s+mtjo-example-plugin 0\.1\.0", listed), listed
    out = env.run("run", folder / "experiment.toml", "--out", tmp_path / "r", "--jobs", "2", "--quiet")
    assert "6 run(s) done, 0 failed" in out.stdout  # worker processes discovered the plugin too
    # the running environment was not touched
    assert "gaussian_es" not in cli("list", "--width", "220").stdout


def test_readme_shows_the_example_plugin_verbatim():
    readme = (ROOT / "README.md").read_text()
    for name in ("mtjo_example_plugin.py", "pyproject.toml"):
        body = (ROOT / "examples" / "plugin-example" / name).read_text().strip()
        assert body in readme, f"README's plugin example differs from examples/plugin-example/{name}"
