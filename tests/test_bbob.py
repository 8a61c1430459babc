"""The BBOB problem plugin (through ioh) and the nevergrad adapter: values, expansion, bad input."""

from __future__ import annotations

import sys

import ioh
import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.runs import execute_run, expand_runs

from conftest import small_experiment


def _bbob(**params):
    return get_host().problems.get("bbob").obj.from_params(params)


@pytest.mark.parametrize("function", [1, 8, 15, 24])
def test_values_and_optimum_are_iohs(function):
    p = _bbob(function=function, instance=2, dim=5)
    ref = ioh.get_problem(function, 2, 5, ioh.ProblemClass.BBOB)
    X = np.random.default_rng(function).uniform(-5, 5, (7, 5))
    np.testing.assert_array_equal(p.evaluate(X).fitness, [ref(x) for x in X])
    assert p.optimum() == ref.optimum.y
    assert p.evaluate(p.optimum_x()[None, :]).fitness[0] == pytest.approx(ref.optimum.y, abs=1e-12)
    lo, hi = p.bounds()
    assert lo.tolist() == [-5.0] * 5 and hi.tolist() == [5.0] * 5


def _with_problems(problems, **kw):
    raw = small_experiment(problems=problems, **kw)
    del raw["problem"]
    return raw


def test_lists_of_functions_instances_and_dims_expand_and_runs_store_the_optimum():
    raw = _with_problems([{"name": "bbob", "params": {"function": [1, 3], "instance": [1, 2], "dim": [2, 3]}}],
                         runs=1, budget={"evaluations": 60})
    exp = resolve_experiment(raw, host=get_host())
    assert len(exp.problems) == 8
    assert exp.problems[0].label == "bbob[function=1,instance=1,dim=2]"
    res = execute_run(expand_runs(exp)[-1], get_host())
    assert res.status == "ok"
    f_opt = ioh.get_problem(3, 2, 3, ioh.ProblemClass.BBOB).optimum.y
    assert res.agents[0]["optimum"] == f_opt
    assert res.summary["function_name"] == "Rastrigin"
    assert res.agents[0]["fitness"] >= f_opt


@pytest.mark.parametrize(("params", "field", "words"), [
    ({"function": 25}, "function", ["25", "1-24"]),
    ({"function": "spehre"}, "function", ["nearest: Sphere"]),
    ({"instance": 0}, "instance", ["got 0", "Legal range: 1 <= instance <= 2147483647"]),
    ({"dim": 1}, "dim", ["got 1", "Legal range: 2 <= dim <= 10000"]),
])
def test_bad_input_is_one_line_naming_field_value_and_fix(params, field, words):
    with pytest.raises(ConfigError) as e:
        resolve_experiment(small_experiment(problem={"name": "bbob", "params": params}), host=get_host())
    msg = str(e.value)
    assert "\n" not in msg and f"problem.params.{field}" in msg
    for w in words:
        assert w in msg, msg


def test_cli_bad_function_id_exits_2_with_one_line(tmp_path, capsys):
    from mtjo_bench.framework.cli import main

    cfg = tmp_path / "e.toml"
    cfg.write_text('name = "e"\nruns = 1\nseed = 1\npopulation = 5\nbudget = { evaluations = 20 }\n'
                   '[problem]\nname = "bbob"\nparams = { function = 0 }\n'
                   '[[algorithms]]\nlabel = "CMA"\noptimizer = "cmaes"\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "problem.params.function" in err and "1-24" in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ nevergrad
def _ng_experiment(name: str, **kw):
    return small_experiment(
        problem={"name": "bbob", "params": {"function": 1, "instance": 1, "dim": 3}}, runs=2,
        budget={"evaluations": 103}, algorithms=[{"label": "NG", "optimizer": "nevergrad", "params": {"name": name}}],
        **kw)


@pytest.mark.parametrize("name", ["DE", "PSO", "CMA"])
def test_nevergrad_optimizer_by_name_is_counted_exactly(name):
    exp = resolve_experiment(_ng_experiment(name), host=get_host())
    results = [execute_run(s, get_host()) for s in expand_runs(exp)]
    for r in results:
        assert r.status == "ok", r.error
        assert r.evaluations == 103
        assert r.histories[0][-1][1] == 103
    again = execute_run(expand_runs(exp)[0], get_host())
    assert again.agents[0]["fitness"] == results[0].agents[0]["fitness"]  # seeded from the run's stream
    assert results[0].agents[0]["fitness"] != results[1].agents[0]["fitness"]


def test_unknown_nevergrad_name_lists_the_nearest():
    with pytest.raises(ConfigError) as e:
        resolve_experiment(_ng_experiment("NGOtp"), host=get_host())
    msg = str(e.value)
    assert "\n" not in msg and "algorithms[0].params.name" in msg and "'NGOtp'" in msg
    assert "nearest names:" in msg and "NGOpt" in msg


def test_missing_nevergrad_extra_is_a_one_line_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "nevergrad", None)  # import nevergrad now raises ImportError
    with pytest.raises(ConfigError) as e:
        resolve_experiment(_ng_experiment("DE"), host=get_host())
    msg = str(e.value)
    assert "\n" not in msg and 'pip install -e ".[nevergrad]"' in msg
    assert msg.startswith("<config>: algorithms[0].optimizer = 'nevergrad': needs the Python package 'nevergrad'"), msg


def test_nevergrad_losses_keep_the_comparison_rule():
    from mtjo_bench.framework.loop import EpsilonLevel
    from mtjo_bench.plugins.optimizers.nevergrad_adapter import LOSS_CAP, losses

    f = np.array([3.0, np.inf, -1e30, 5.0, 7.0, 1.0])
    v = np.array([0.0, 0.0, 0.0, 0.5, 2.0, np.inf])
    assert losses(f, v, "fitness").tolist() == [3.0, LOSS_CAP, -1e30, 5.0, 7.0, 1.0]
    ff = losses(f, v, "feasibility_first")
    assert ff[:3].tolist() == [3.0, LOSS_CAP, -1e30]
    assert LOSS_CAP < ff[3] < ff[4] < ff[5] == 2 * LOSS_CAP  # by violation, not by fitness
    eps = losses(f, v, EpsilonLevel(1.0))
    assert eps[3] == 5.0 and eps[4] > LOSS_CAP  # 0.5 <= epsilon counts as feasible


def test_an_instance_id_beyond_32_bits_is_refused_in_one_line():
    raw = small_experiment(problem={"name": "bbob", "params": {"function": 1, "instance": 10**30, "dim": 2}})
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, source="e.toml", host=get_host())
    msg = str(info.value)
    assert "\n" not in msg and "instance" in msg and "Legal range: 1 <= instance <= 2147483647" in msg
