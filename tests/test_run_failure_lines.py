"""The lines `mtjo-bench run` prints for failed runs name the experiment, the variant, the
problem and the run, and point at the plugin's own code."""

from __future__ import annotations

import inspect
import time

import numpy as np
import pytest

from mtjo_bench import Evaluation, Problem, ProblemParams, hookimpl
from mtjo_bench.framework import cli
from mtjo_bench.framework.registry import build_host

from _inproc import cli_here


class _Raising(Problem):
    name = "raising"
    Params = ProblemParams

    def bounds(self, agent=0):
        return np.full(2, -1.0), np.full(2, 1.0)

    def evaluate(self, X, agent=0, team=None):
        raise ValueError("the model is undefined here")


class _Slow(_Raising):
    name = "slow"

    def evaluate(self, X, agent=0, team=None):
        time.sleep(0.3)
        return Evaluation(np.sum(np.asarray(X) ** 2, axis=1), np.zeros(len(X)))


class _Singular(_Raising):
    name = "singular"

    def evaluate(self, X, agent=0, team=None):
        np.linalg.inv(np.zeros((2, 2)))  # raises inside numpy


class _Plugin:
    @hookimpl
    def mtjo_register_problems(self, registry):
        registry.add(_Raising)
        registry.add(_Slow)
        registry.add(_Singular)


@pytest.fixture
def run_cli(tmp_path, monkeypatch):
    host = build_host(plugins=[_Plugin()])
    monkeypatch.setattr(cli, "_host", lambda: host)

    def run(problems: str, extra: str = ""):
        toml = tmp_path / "e.toml"
        toml.write_text(f'name = "e"\nruns = 1\nseed = 1\npopulation = 4\n{extra}\n[budget]\niterations = 2\n'
                        f'{problems}\n[[algorithms]]\nlabel = "RS"\noptimizer = "random_search"\n')
        return cli_here("run", toml, "--out", tmp_path / "out", "--executor", "serial", "--no-report", "--quiet")
    return run


def test_a_failed_run_line_names_the_problem(run_cli):
    res = run_cli('[[problems]]\nname = "sphere"\nparams = {dim = 2}\n[[problems]]\nname = "raising"\n'
                  'label = "bad model"\n')
    assert res.returncode == 1
    lines = [line for line in res.stderr.splitlines() if line.startswith("  failed: ")]
    assert len(lines) == 1, res.stderr
    line = inspect.getsourcelines(_Raising.evaluate)[1] + 1
    assert lines[0].startswith("  failed: e: RS on bad model run 0: ValueError: the model is undefined here "
                               f"(in evaluate, test_run_failure_lines.py:{line})"), lines


def test_a_failed_run_line_names_the_plugins_line_not_the_librarys(run_cli):
    res = run_cli('[[problems]]\nname = "singular"\n')
    line = inspect.getsourcelines(_Singular.evaluate)[1] + 1
    failed = next(x for x in res.stderr.splitlines() if x.startswith("  failed: "))
    assert failed.startswith("  failed: e: RS on singular run 0: numpy.linalg.LinAlgError: Singular matrix "
                             f"(in evaluate, test_run_failure_lines.py:{line})"), failed


def test_the_frames_of_a_stored_traceback_are_read_back():
    import traceback

    from mtjo_bench.framework import blame

    def inner():
        raise KeyError("k")

    try:
        try:
            inner()
        except KeyError as e:
            raise ValueError("outer") from e  # the last traceback is the outer one
    except ValueError:
        text = traceback.format_exc()
    frames = blame.frames_of_text(text)
    assert [f.name for f in frames] == ["test_the_frames_of_a_stored_traceback_are_read_back"]
    assert blame.frames_of_text("the run timed out") == []
    try:
        raise ExceptionGroup("g", [ValueError("v")])
    except ExceptionGroup:
        assert blame.frames_of_text(traceback.format_exc())[-1].filename == __file__


def test_a_timeout_line_names_the_problem(run_cli):
    res = run_cli('[[problems]]\nname = "slow"\n', extra="timeout_s = 0.2")
    line = next(line for line in res.stderr.splitlines() if line.startswith("  failed: "))
    assert line.startswith("  failed: e: RS on slow run 0: ") and "time limit timeout_s = 0.2 s" in line, line
