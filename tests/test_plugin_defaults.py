"""A plugin default outside its own declared range gets one line naming the field, the default,
the legal range and both fixes, for problems and reporters as for optimizers; hints never
offer such a default as an example; check and describe report it."""

from __future__ import annotations

import re

import numpy as np
import pytest
from pydantic import Field

from mtjo_bench import Evaluation, Problem, ProblemParams, Reporter, ReporterOptions, hookimpl
from mtjo_bench.framework import cli
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.registry import build_host
from mtjo_bench.testing import check_plugin

from _inproc import cli_here
from conftest import small_experiment


class _BadDefaultParams(ProblemParams):
    dim: int = Field(3, ge=1, le=50)
    weight: float = Field(-1.0, ge=0.0, le=10.0, description="default outside its own range")


class _BadDefault(Problem):
    name = "bad_default_problem"
    Params = _BadDefaultParams

    def bounds(self, agent=0):
        return np.full(self.params.dim, -1.0), np.full(self.params.dim, 1.0)

    def evaluate(self, X, agent=0, team=None):
        f = self.params.weight * np.sum(np.asarray(X) ** 2, axis=1)
        return Evaluation(f, np.zeros(len(f)))


class _BadOptions(ReporterOptions):
    frac: float = Field(3.0, ge=0, le=1)


class _BadReporter(Reporter):
    name = "bad_default_reporter"
    Options = _BadOptions

    def build(self, store, out_dir):
        return []


class _Plugin:
    @hookimpl
    def mtjo_register_problems(self, registry):
        registry.add(_BadDefault)

    @hookimpl
    def mtjo_register_reporters(self, registry):
        registry.add(_BadReporter)


@pytest.fixture(scope="module")
def host():
    return build_host(plugins=[_Plugin()])


def _err(raw, host) -> str:
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, source="exp.toml", host=host)
    return str(info.value)


def test_a_problem_default_gets_the_one_line_an_optimizer_default_gets(host):
    msg = _err(small_experiment(problem={"name": "bad_default_problem"}), host)
    assert msg == ("exp.toml: problem.params.weight: the plugin's default -1.0 breaks its own declaration (Input "
                   "should be greater than or equal to 0; legal: weight >= 0.0, <= 10.0); give weight a legal value "
                   "here, or fix the default in test_plugin_defaults._BadDefaultParams"), msg
    resolve_experiment(small_experiment(problem={"name": "bad_default_problem", "params": {"weight": 2.0}}),
                       host=host)  # given: the default is not used


def test_a_reporter_default_is_refused_when_the_reporter_is_named(host):
    msg = _err(small_experiment(reporters=["bad_default_reporter"]), host)
    assert msg.startswith("exp.toml: report_options.bad_default_reporter.frac: the plugin's default 3.0 breaks "
                          "its own declaration"), msg
    resolve_experiment(small_experiment(reporters=["bad_default_reporter"],
                                        report_options={"bad_default_reporter": {"frac": 0.5}}), host=host)


def test_a_range_hint_never_offers_an_illegal_default_as_example(host):
    msg = _err(small_experiment(problem={"name": "bad_default_problem", "params": {"weight": 20.0}}), host)
    assert "Legal range: 0.0 <= weight <= 10.0" in msg and "e.g." not in msg, msg
    legal = _err(small_experiment(problem={"name": "bad_default_problem", "params": {"dim": 99}}), host)
    assert "Legal range: 1 <= dim <= 50, e.g. dim = 3" in legal, legal  # a legal default still serves


def test_check_gives_its_table_with_the_defaults_failing(host, monkeypatch):
    verdicts = {r.check: r for r in check_plugin("bad_default_problem", host)}
    assert set(verdicts) == {"defaults", "construction"} and not any(r.passed for r in verdicts.values())
    assert "give weight a legal value with --params" in verdicts["construction"].detail
    monkeypatch.setattr(cli, "_host", lambda: host)
    out = cli_here("check", "bad_default_problem", "--width", "200")
    assert out.returncode == 1 and "bad_default_problem: 0 of 2 checks passed" in out.stdout, out.stdout + out.stderr
    assert re.search(r"│ defaults\s+│ FAIL", out.stdout) and "e.g. weight = -1.0" not in out.stdout + out.stderr


def test_describe_warns_of_the_default(host, monkeypatch):
    monkeypatch.setattr(cli, "_host", lambda: host)
    for name, key in (("bad_default_problem", "weight"), ("bad_default_reporter", "frac")):
        out = cli_here("describe", name, "--width", "200").stdout
        assert re.search(rf"^  warning: {key}: the plugin's default \S+ breaks its own declaration", out, re.M), out
    assert "warning" not in cli_here("describe", "tjo", "--width", "200").stdout


class _WrongTypeParams(ProblemParams):
    dim: int = 0.5  # a default of the wrong type: pydantic warns when it dumps it


class _WrongType(_BadDefault):
    name = "wrong_type_default"
    Params = _WrongTypeParams


def test_a_default_of_the_wrong_type_gets_the_one_line_without_pydantics_warning(tmp_path, monkeypatch):
    import warnings

    class Plugin:
        @hookimpl
        def mtjo_register_problems(self, registry):
            registry.add(_WrongType)

    wrong = build_host(plugins=[Plugin()])
    monkeypatch.setattr(cli, "_host", lambda: wrong)
    exp = tmp_path / "exp.toml"
    exp.write_text('name = "w"\nseed = 1\nruns = 1\npopulation = 4\n[budget]\niterations = 2\n[problem]\n'
                   'name = "wrong_type_default"\n[[algorithms]]\nlabel = "RS"\noptimizer = "random_search"\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = cli_here("validate", exp)
        described = cli_here("describe", "wrong_type_default", "--width", "200")
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "problem.params.dim: the plugin's default 0.5 breaks its own declaration" in out.stderr, out.stderr
    assert "warning: dim: the plugin's default 0.5 breaks its own declaration" in described.stdout, described.stdout
    assert not [w for w in caught if "serializer" in str(w.message)], [str(w.message) for w in caught]
