"""Fault injection: each test feeds one defect of issue 11 and checks the framework copes.

Every test here failed on the code before the fix it guards (the item number of the
issue is in the test's name): bad numbers in parameters and plugin output, values
that are not JSON, damaged stores, a changed experiment under the same name, two
processes on one folder, a broken plugin package, orphaned workers, CLI details.
"""

from __future__ import annotations

import math
import sqlite3
import typing

import numpy as np
import pydantic
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.optimizer import Optimizer, Strategy
from mtjo_bench.framework.problem import Evaluation
from mtjo_bench.framework.registry import build_host
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.framework.values import dumps_strict, loads_strict, plain, UnstorableValue

from conftest import small_experiment


# ---------------------------------------------------------------- helpers
def _param_models():
    host = build_host()
    for kind in ("optimizer", "strategy", "problem"):
        for e in host.registry(kind).entries():
            params = getattr(e.obj, "Params", None)
            if isinstance(params, type) and issubclass(params, pydantic.BaseModel):
                yield f"{kind}:{e.name}", params


def _float_paths(model, prefix=()):
    """Paths of every float field (nested models included) and a bad value for each."""
    for name, f in model.model_fields.items():
        ann = f.annotation
        args = typing.get_args(ann)
        if ann is float or (float in args and type(None) in args):
            yield (*prefix, name), "scalar"
        elif typing.get_origin(ann) is tuple and args and all(a is float for a in args):
            yield (*prefix, name), len(args)
        elif isinstance(ann, type) and issubclass(ann, pydantic.BaseModel):
            yield from _float_paths(ann, (*prefix, name))


def _nest(path, value):
    out = value
    for p in reversed(path):
        out = {p: out}
    return out


FLOAT_FIELDS = [(label, model, path, shape)
                for label, model in _param_models() for path, shape in _float_paths(model)]


# ---------------------------------------------------------------- 1: NaN / inf parameters
def test_1_there_are_float_parameters_to_check():
    kinds = {label.split(":")[0] for label, *_ in FLOAT_FIELDS}
    assert {"optimizer", "strategy", "problem"} <= kinds, kinds


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("label,model,path,shape", FLOAT_FIELDS,
                         ids=[f"{lab}.{'.'.join(p)}" for lab, _, p, _ in FLOAT_FIELDS])
def test_1_every_float_parameter_rejects_non_finite(label, model, path, shape, bad):
    value = bad if shape == "scalar" else tuple([bad] + [1.0] * (shape - 1))
    with pytest.raises(pydantic.ValidationError) as err:
        model.model_validate(_nest(path, value))
    hits = [e for e in err.value.errors() if tuple(e["loc"][:len(path)]) == path]
    assert hits and all(e["type"] in ("finite_number", "value_error") for e in hits), err.value.errors()


def test_1_nan_in_an_experiment_file_is_refused_naming_the_field():
    raw = small_experiment()
    raw["algorithms"][0]["params"] = {"adjust_threshold": math.nan}
    with pytest.raises(ConfigError, match=r"algorithms\[0\]\.params\.adjust_threshold: .*finite"):
        resolve_experiment(raw)
    raw = small_experiment(problem={"name": "sphere", "params": {"dim": 4, "upper": math.inf}})
    with pytest.raises(ConfigError, match=r"problem\.params\.upper"):
        resolve_experiment(raw)


class InfProblemPlugin:
    """A problem whose every row is +inf (legal: 'could not be scored'), with NaN components."""

    @hookimpl
    def mtjo_register_problems(self, registry):
        from mtjo_bench.framework.problem import Problem

        class Hopeless(Problem):
            name = "hopeless"

            def bounds(self, agent=0):
                return np.zeros(3), np.ones(3)

            def evaluate(self, X, agent=0, team=None):
                n = X.shape[0]
                return Evaluation(np.full(n, np.inf), np.full(n, np.inf), {"c": np.full(n, np.nan)})

        registry.add(Hopeless)


def test_1_stored_json_is_strict_and_readable_by_sqlite(tmp_path, host_with):
    host = host_with(InfProblemPlugin())
    exp = resolve_experiment(small_experiment(problem={"name": "hopeless"}), host=host)
    summary = run_experiment(exp, tmp_path, SerialExecutor())
    assert summary.failed == 0 and summary.ok == 6
    with sqlite3.connect(tmp_path / "results.sqlite") as con:
        for table, cols in {"runs": ("params_json", "agents_json", "summary_json", "spawn_key"),
                            "histories": ("history_json",), "experiments": ("config_json",),
                            "variants": ("config_json",)}.items():
            for col in cols:
                bad = con.execute(f"SELECT COUNT(*) FROM {table} WHERE json_valid({col}) = 0").fetchone()[0]
                assert bad == 0, (table, col)
        text = " ".join(r[0] for r in con.execute("SELECT agents_json FROM runs"))
    con.close()
    assert "Infinity" not in text and "NaN" not in text
    frame = ResultStore(tmp_path, create=False).runs_frame()
    assert (frame["fitness"] == math.inf).all() and frame["c_c"].isna().all()


def test_1_strict_json_round_trip():
    obj = {"a": [1.0, math.inf, -math.inf], "b": {"c": math.nan}, "s": "NaN"}
    text = dumps_strict(obj)
    assert "Infinity" not in text and "NaN\"" not in text.replace('"NaN"', "")
    back = loads_strict(text)
    assert back["a"] == [1.0, math.inf, -math.inf] and math.isnan(back["b"]["c"]) and back["s"] == "NaN"


# ---------------------------------------------------------------- 2: values that are not JSON
class NumpyStatsPlugin:
    """A strategy counting with numpy integers, and a problem describing with arrays / objects."""

    def __init__(self, describe):
        self.describe = describe

    @hookimpl
    def mtjo_register_strategies(self, registry):
        class NpCounter(Strategy):
            name = "npcounter"

            def after_update(self, state, ctx):
                self.stats["calls"] = self.stats.get("calls", np.int64(0)) + np.int64(1)
                self.stats["best"] = np.float32(state.best_f)

        registry.add(NpCounter)

    @hookimpl
    def mtjo_register_problems(self, registry):
        from mtjo_bench.framework.problem import Problem

        describe = self.describe

        class Described(Problem):
            name = "described"

            def bounds(self, agent=0):
                return -np.ones(3), np.ones(3)

            def evaluate(self, X, agent=0, team=None):
                f = (X ** 2).sum(axis=1)
                return Evaluation(f, np.zeros(len(f)))

            def describe(self, team):
                return describe(team)

        registry.add(Described)


def _np_experiment(host):
    raw = small_experiment(problem={"name": "described"})
    raw["algorithms"] = [{"label": "TJO+N", "optimizer": "tjo", "strategies": [{"name": "npcounter"}]},
                         {"label": "RS", "optimizer": "random_search"}]
    return resolve_experiment(raw, host=host)


def test_2_numpy_scalars_and_small_arrays_are_stored(tmp_path, host_with):
    host = host_with(NumpyStatsPlugin(lambda team: {"best": np.stack(team), "n": np.int32(len(team))}))
    summary = run_experiment(_np_experiment(host), tmp_path, SerialExecutor())
    assert (summary.ok, summary.failed) == (6, 0)
    det = ResultStore(tmp_path, create=False).run_details()
    row = det[det["label"] == "TJO+N"].iloc[0]
    assert row["agents"][0]["strategy_stats"]["npcounter"]["calls"] == 5  # one per iteration
    assert np.asarray(row["summary"]["best"]).shape == (1, 3) and row["summary"]["n"] == 1


def test_2_an_unstorable_value_fails_that_run_naming_plugin_and_key(tmp_path, host_with):
    host = host_with(NumpyStatsPlugin(lambda team: {"solver": object()}))
    summary = run_experiment(_np_experiment(host), tmp_path, SerialExecutor())
    # every run of this problem describes with an object: each is failed, the experiment completes
    assert (summary.ok, summary.failed) == (0, 6)
    runs = ResultStore(tmp_path, create=False).runs_frame()
    assert all("problem 'described' describe()['solver']" in e for e in runs["error"])
    # and a rerun retries them without aborting either
    again = run_experiment(_np_experiment(host), tmp_path, SerialExecutor())
    assert (again.ok, again.failed) == (0, 6)


def test_2_plain_converts_and_refuses():
    assert plain({"a": np.int64(3), "b": (np.float64(0.5), np.bool_(True))}, "x") == {"a": 3, "b": [0.5, True]}
    with pytest.raises(UnstorableValue, match=r"strategy 'g' stats\['k'\]: value of type builtins.object"):
        plain({"k": object()}, "strategy 'g' stats")
    with pytest.raises(UnstorableValue, match="too large"):
        plain(np.zeros(200_001), "problem 'p' describe()")


# ---------------------------------------------------------------- 8: bad numbers from optimizers
class BadStepPlugin:
    def __init__(self, step):
        self.step = step

    @hookimpl
    def mtjo_register_optimizers(self, registry):
        bad = self.step

        class Bad(Optimizer):
            name = "badstep"
            selection = "replace"

            def step(self, state, ctx):
                return bad(state)

        registry.add(Bad)


@pytest.mark.parametrize("step,expect", [
    (lambda st: np.full_like(st.X, np.nan) if st.t == 3 else st.X.copy(), r"iteration 3\).*NaN positions"),
    (lambda st: None, r"iteration 1\): step\(\) returned None"),
    (lambda st: np.hstack([st.X, st.X[:, :1]]), r"iteration 1\): step\(\) returned shape \(10, 5\), expected \(10, 4\)"),
], ids=["nan", "none", "extra-column"])
def test_8_bad_optimizer_output_fails_the_run_naming_optimizer_and_iteration(tmp_path, host_with, step, expect):
    host = host_with(BadStepPlugin(step))
    raw = small_experiment()
    raw["algorithms"].append({"label": "Bad", "optimizer": "badstep"})
    summary = run_experiment(resolve_experiment(raw, host=host), tmp_path, SerialExecutor())
    runs = ResultStore(tmp_path, create=False).runs_frame()
    bad = runs[runs["label"] == "Bad"]
    assert summary.failed == 3 and (bad["status"] == "failed").all()
    assert (runs[runs["label"] != "Bad"]["status"] == "ok").all()
    last_lines = [e.strip().splitlines()[-1] for e in bad["error"]]
    assert all("optimizer 'badstep'" in ln for ln in last_lines)
    import re
    assert all(re.search(expect, ln) for ln in last_lines), last_lines
