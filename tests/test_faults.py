"""Fault injection: each test feeds one defect of issue 11 and checks the framework copes.

Every test here failed on the code before the fix it guards (the item number of the
issue is in the test's name): bad numbers in parameters and plugin output, values
that are not JSON, damaged stores, a changed experiment under the same name, two
processes on one folder, a broken plugin package, orphaned workers, CLI details.
"""

from __future__ import annotations

import hashlib
import math
import os
import platform
import re
import shutil
import sqlite3
import subprocess
import sys
import textwrap
import time
import typing
from pathlib import Path

import numpy as np
import pydantic
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError, StoreError
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.optimizer import Optimizer, Strategy
from mtjo_bench.framework.problem import Evaluation
from mtjo_bench.framework.registry import build_host, get_host
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.framework.values import dumps_strict, loads_strict, plain, UnstorableValue

from _inproc import cli_here
from conftest import small_experiment

HOST = get_host()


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
        resolve_experiment(raw, host=HOST)
    raw = small_experiment(problem={"name": "sphere", "params": {"dim": 4, "upper": math.inf}})
    with pytest.raises(ConfigError, match=r"problem\.params\.upper"):
        resolve_experiment(raw, host=HOST)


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
    summary = run_experiment(exp, tmp_path, executor=SerialExecutor(host=host))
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
    summary = run_experiment(_np_experiment(host), tmp_path, executor=SerialExecutor(host=host))
    assert (summary.ok, summary.failed) == (6, 0)
    det = ResultStore(tmp_path, create=False).run_details()
    row = det[det["label"] == "TJO+N"].iloc[0]
    assert row["agents"][0]["strategy_stats"]["npcounter"]["calls"] == 5  # one per iteration
    assert np.asarray(row["summary"]["best"]).shape == (1, 3) and row["summary"]["n"] == 1


def test_2_an_unstorable_value_fails_that_run_naming_plugin_and_key(tmp_path, host_with):
    host = host_with(NumpyStatsPlugin(lambda team: {"solver": object()}))
    summary = run_experiment(_np_experiment(host), tmp_path, executor=SerialExecutor(host=host))
    # every run of this problem describes with an object: each is failed, the experiment completes
    assert (summary.ok, summary.failed) == (0, 6)
    runs = ResultStore(tmp_path, create=False).runs_frame()
    assert all("problem 'described' describe()['solver']" in e for e in runs["error"])
    # and a rerun retries them without aborting either
    again = run_experiment(_np_experiment(host), tmp_path, executor=SerialExecutor(host=host))
    assert (again.ok, again.failed) == (0, 6)


def test_2_plain_converts_and_refuses():
    assert plain({"a": np.int64(3), "b": (np.float64(0.5), np.bool_(True))}, "x") == {"a": 3, "b": [0.5, True]}
    with pytest.raises(UnstorableValue, match=r"strategy 'g' stats\['k'\]: value of type builtins.object"):
        plain({"k": object()}, "strategy 'g' stats")
    with pytest.raises(UnstorableValue, match="too large"):
        plain(np.zeros(200_001), "problem 'p' describe()")
    deep: dict = {}
    node = deep
    for _ in range(5000):  # as deep as Python's recursion limit and more
        node["a"] = {}
        node = node["a"]
    with pytest.raises(UnstorableValue, match=r"^problem 'p' describe\(\)\['a'\]\['a'\].*: nested more than 32 levels "
                                              r"deep; store a flatter summary of it$"):
        plain(deep, "problem 'p' describe()")


def test_2_a_describe_nested_past_any_depth_fails_its_runs_only(tmp_path, host_with):
    def deep(team):
        out: dict = {}
        node = out
        for _ in range(5000):
            node["a"] = {}
            node = node["a"]
        return out

    host = host_with(NumpyStatsPlugin(deep))
    summary = run_experiment(_np_experiment(host), tmp_path, executor=SerialExecutor(host=host))
    assert (summary.ok, summary.failed) == (0, 6)  # a RecursionError stopped the experiment, storing nothing
    runs = ResultStore(tmp_path, create=False).runs_frame()
    assert all("nested more than 32 levels deep" in e for e in runs["error"])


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


def _bad_runs(tmp_path, host_with, step):
    """The stored runs of label Bad (optimizer ``badstep`` stepping with ``step``) beside small_experiment's
    others, once every Bad run is checked failed and every other run ok."""
    host = host_with(BadStepPlugin(step))
    raw = small_experiment()
    raw["algorithms"].append({"label": "Bad", "optimizer": "badstep"})
    summary = run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    runs = ResultStore(tmp_path, create=False).runs_frame()
    bad = runs[runs["label"] == "Bad"]
    assert summary.failed == 3 and (bad["status"] == "failed").all()
    assert (runs[runs["label"] != "Bad"]["status"] == "ok").all()  # the others were stored
    return bad


@pytest.mark.parametrize("step,expect", [
    (lambda st: np.full_like(st.X, np.nan) if st.t == 3 else st.X.copy(), r"iteration 3\).*NaN positions"),
    (lambda st: None, r"iteration 1\): step\(\) returned None"),
    (lambda st: np.hstack([st.X, st.X[:, :1]]), r"iteration 1\): step\(\) returned shape \(10, 5\), expected \(10, 4\)"),
], ids=["nan", "none", "extra-column"])
def test_8_bad_optimizer_output_fails_the_run_naming_optimizer_and_iteration(tmp_path, host_with, step, expect):
    bad = _bad_runs(tmp_path, host_with, step)
    last_lines = [e.strip().splitlines()[-1] for e in bad["error"]]
    assert all("optimizer 'badstep'" in ln for ln in last_lines)
    assert all(re.search(expect, ln) for ln in last_lines), last_lines


def _raise_odd_text(state):
    if state.t == 2:
        raise ValueError("cannot open b'\\xff.toml' as \udc80.toml " + "x" * 300_000)
    return state.X.copy()


def test_8_an_error_text_with_a_lone_surrogate_or_megabytes_fails_its_run_only(tmp_path, host_with):
    from mtjo_bench.framework.runs import MAX_ERROR_CHARS

    for err in _bad_runs(tmp_path, host_with, _raise_odd_text)["error"]:
        assert "as \\udc80.toml" in err and len(err) <= MAX_ERROR_CHARS
        left = int(re.search(r"\[\.\.\. ([\d,]+) characters left out \.\.\.\]", err).group(1).replace(",", ""))
        assert left > 200_000 and err.rstrip().endswith("x")  # the count of the first cut, not of a second


# ---------------------------------------------------------------- CLI helpers
# cli() is a real process (plugin environments); cli_here() the same command in this one (_inproc.py)
PY = sys.executable


def cli(*args: str, env: dict[str, str] | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "mtjo_bench.framework.cli", *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def one_line_error(res: subprocess.CompletedProcess, code: int = 2) -> str:
    """The CLI refused with ``code`` and one line, no traceback; returns that line."""
    assert res.returncode == code, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr + res.stdout
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    return lines[0]


def write_toml(path: Path, *, name: str = "f", runs: int = 3, seed: int = 1, optimizer: str = "tjo",
               extra: str = "") -> Path:
    path.write_text(textwrap.dedent(f"""\
        name = "{name}"
        runs = {runs}
        seed = {seed}
        population = 10
        {extra}
        [budget]
        iterations = 5

        [problem]
        name = "sphere"
        params = {{ dim = 4 }}

        [[algorithms]]
        label = "A"
        optimizer = "{optimizer}"

        [[algorithms]]
        label = "RS"
        optimizer = "random_search"
        """))
    return path


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def fake_plugin_env(tmp_path: Path, module: str, code: str, dist: str = "mtjo-faulttest") -> dict[str, str]:
    """Environment where an installed-looking distribution ``dist`` provides entry point
    ``module`` (a module in a throwaway site folder on PYTHONPATH): the CLI and its
    workers discover it through importlib.metadata; nothing is installed."""
    site = tmp_path / f"site-{module}"
    info = site / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (site / f"{module}.py").write_text(code)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[mtjo_bench]\n{module} = {module}\n")
    (info / "RECORD").write_text("")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), *filter(None, [env.get("PYTHONPATH")])])
    return env


# ---------------------------------------------------------------- 5: same name, changed configuration
def test_5_changed_configuration_under_the_same_name_is_refused_store_untouched(tmp_path):
    out = tmp_path / "out"
    assert cli_here("run", str(write_toml(tmp_path / "a.toml")), "--out", str(out), "--executor", "serial",
               "--quiet", "--no-report").returncode == 0
    db = out / "results.sqlite"
    before = sha(db)
    line = one_line_error(cli_here("run", str(write_toml(tmp_path / "b.toml", seed=2)), "--out", str(out),
                              "--executor", "serial", "--quiet", "--no-report"))
    assert "experiment 'f' is already stored" in line and "fields seed" in line
    assert "would hide 6 stored run(s)" in line and "--new-version" in line and "new `name`" in line
    assert sha(db) == before
    # the report still shows the stored runs
    with ResultStore(out, create=False) as store:
        assert len(store.runs_frame()) == 6


def _walker(default: float):
    """A directly registered optimizer ``walker`` whose parameter ``w`` defaults to ``default``."""
    from mtjo_bench.framework.optimizer import OptimizerParams

    class WalkerParams(OptimizerParams):
        w: float = pydantic.Field(default, gt=0, description="step, as a fraction of the span")

    class Walker(Optimizer):
        name = "walker"
        Params = WalkerParams
        selection = "greedy"

        def step(self, state, ctx):
            return state.best_x + self.params.w * state.span * state.rng.normal(size=state.X.shape)

    class Plugin:
        @staticmethod
        @hookimpl
        def mtjo_register_optimizers(registry):
            registry.add(Walker)

    return build_host(plugins=[Plugin()])


def test_5_a_changed_plugin_default_is_named_with_its_values_though_the_file_is_the_same(tmp_path):
    raw = small_experiment(algorithms=[{"label": "W", "optimizer": "walker"}, {"label": "TJO", "optimizer": "tjo"}])
    old = _walker(0.5)
    run_experiment(resolve_experiment(raw, host=old), tmp_path, executor=SerialExecutor(host=old))
    new = _walker(0.6)
    with pytest.raises(StoreError) as err:
        run_experiment(resolve_experiment(raw, host=new), tmp_path, executor=SerialExecutor(host=new))
    line = str(err.value)
    assert "another configuration ('W' on 'sphere' changed (algorithm.params.w: 0.5 -> 0.6));" in line, line
    assert "fields" not in line and "would hide 3 stored run(s)" in line


def test_5_the_changes_of_a_variant_are_shortened_and_counted():
    from mtjo_bench.framework.store import describe_changes

    old = {"seed": 1, "problem": {"params": {"path": "a" * 40}}, "algorithm": {"params": {"a": 1, "b": 2, "c": 3}}}
    new = {"seed": 2, "problem": {"params": {"path": "b" * 40}}, "algorithm": {"params": {"a": 9, "b": 8}},
           "plugins": {"p.q": "1.0"}}
    assert describe_changes(old, new) == (f"algorithm.params.a: 1 -> 9, algorithm.params.b: 2 -> 8, "
                                          f"algorithm.params.c: 3 -> absent, and 3 more")
    assert describe_changes(old["problem"], new["problem"]) == f"params.path: {'a' * 21}... -> {'b' * 21}..."
    assert describe_changes({}, {"plugins": {"p.q": "1.0"}}) == 'plugins: absent -> {"p.q":"1.0"}'
    assert describe_changes(old, old) == ""


def test_5_extending_an_experiment_is_not_a_change(tmp_path):
    run_experiment(resolve_experiment(small_experiment(runs=2), host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    raw = small_experiment(runs=4)
    raw["algorithms"].append({"label": "PSO", "optimizer": "pso"})
    summary = run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    assert (summary.skipped, summary.ok) == (4, 8)


def test_5_new_version_keeps_both_and_reports_each(tmp_path):
    run_experiment(resolve_experiment(small_experiment(), host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    changed = resolve_experiment(small_experiment(seed=99), host=HOST)
    with pytest.raises(StoreError, match="already stored"):
        run_experiment(changed, tmp_path, executor=SerialExecutor(host=HOST))
    summary = run_experiment(changed, tmp_path, executor=SerialExecutor(host=HOST), new_version=True)
    assert summary.name == "t.v2" and summary.ok == 6
    with ResultStore(tmp_path, create=False) as store:
        frame = store.runs_frame()
    assert frame.groupby("experiment").size().to_dict() == {"t": 6, "t.v2": 6}
    again = run_experiment(changed, tmp_path, executor=SerialExecutor(host=HOST), new_version=True)  # the same new version: resumed
    assert again.name == "t.v2" and again.skipped == 6 and again.ok == 0


# ---------------------------------------------------------------- 6: damaged stores
def _damage(db: Path, kind: str) -> None:
    if kind == "zero-bytes":
        db.write_bytes(b"")
    elif kind == "garbage-page":
        data = bytearray(db.read_bytes())
        page = 4096
        mid = len(data) // page // 2
        data[mid * page:(mid + 1) * page] = b"\x5a" * page
        db.write_bytes(bytes(data))
    else:
        con = sqlite3.connect(db)
        first_run = "WHERE rowid = (SELECT MIN(rowid) FROM runs)"
        if kind == "garbled-json":
            con.execute(f"UPDATE runs SET agents_json='{{\"agent\": [1, ' {first_run}")
        elif kind == "agents-object":  # well-formed JSON of the wrong shape: readers indexed into it
            con.execute(f"UPDATE runs SET agents_json='{{\"a\": 1}}' {first_run}")
        elif kind == "agents-elements":
            con.execute(f"UPDATE runs SET agents_json='[{{\"a\": 1}}]' {first_run}")
        elif kind == "experiment-list":
            con.execute("UPDATE experiments SET config_json='[]'")
        elif kind == "variant-empty":
            con.execute("UPDATE variants SET config_json='{}' WHERE rowid = (SELECT MIN(rowid) FROM variants)")
        elif kind == "dropped-table":
            con.execute("DROP TABLE histories")
        con.commit()
        con.close()


@pytest.fixture(scope="module")
def stored_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("stored") / "out"
    raw = small_experiment(runs=20)
    raw["problem"]["params"]["dim"] = 30  # enough pages for a garbage page in the middle
    raw["budget"] = {"iterations": 30}
    run_experiment(resolve_experiment(raw, host=HOST), out, executor=SerialExecutor(host=HOST))
    return out


@pytest.mark.parametrize("kind,expect", [
    ("zero-bytes", "the file is empty (0 bytes)"),
    ("garbage-page", "the results database is damaged (integrity check:"),
    ("garbled-json", "unreadable JSON in runs: 1 row(s)"),
    ("agents-object", "unreadable JSON in runs: 1 row(s)"),
    ("agents-elements", "unreadable JSON in runs: 1 row(s)"),
    ("experiment-list", "unreadable JSON in experiments: 1 row(s)"),
    ("variant-empty", "unreadable JSON in variants: 1 row(s)"),
    ("dropped-table", "table(s) histories missing"),
])
@pytest.mark.xdist_group("stored_folder")  # one worker builds the fixture once
def test_6_a_damaged_store_is_refused_in_one_line_and_left_unchanged(tmp_path, stored_folder, kind, expect):
    out = tmp_path / "out"
    shutil.copytree(stored_folder, out)
    db = out / "results.sqlite"
    _damage(db, kind)
    before = sha(db)
    cfg = write_toml(tmp_path / "t.toml", name="t")
    for args in (("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report"),
                 ("report", str(out))):
        line = one_line_error(cli_here(*args))
        assert expect in line, line
        if kind != "zero-bytes":
            assert f"mtjo-bench export {out}" in line  # how to save the intact runs
        assert sha(db) == before


@pytest.mark.parametrize("kind,rows", [("garbled-json", 39), ("agents-object", 39), ("agents-elements", 39),
                                       ("dropped-table", 40)])
@pytest.mark.xdist_group("stored_folder")  # one worker builds the fixture once
def test_6_export_saves_the_intact_runs_and_counts_what_it_skipped(tmp_path, stored_folder, kind, rows):
    out = tmp_path / "out"
    shutil.copytree(stored_folder, out)
    _damage(out / "results.sqlite", kind)
    before = sha(out / "results.sqlite")
    res = cli_here("export", str(out), "--csv", str(tmp_path / "runs.csv"))
    line = one_line_error(res, code=1)
    assert "is damaged" in line and ("histories missing" in line if kind == "dropped-table"
                                     else "skipped 1 damaged runs row(s)" in line)
    assert f"wrote {rows} rows" in res.stdout
    assert sha(out / "results.sqlite") == before


@pytest.mark.parametrize("table", ["experiments", "runs"])
@pytest.mark.xdist_group("stored_folder")  # one worker builds the fixture once
def test_6_export_of_a_page_sqlite_cannot_read_is_one_line_not_a_traceback(tmp_path, stored_folder, table):
    # show sends the user to export; a broken page of the experiments table made export print a traceback
    out = tmp_path / "out"
    shutil.copytree(stored_folder, out)
    db = out / "results.sqlite"
    con = sqlite3.connect(db)
    root = con.execute("SELECT rootpage FROM sqlite_master WHERE name = ?", (table,)).fetchone()[0]
    size = con.execute("PRAGMA page_size").fetchone()[0]
    con.close()
    data = bytearray(db.read_bytes())
    data[(root - 1) * size:root * size] = b"\xff" * size  # the table's root page, header included
    db.write_bytes(bytes(data))
    before = sha(db)
    res = cli_here("export", str(out), "--csv", str(tmp_path / "runs.csv"))
    if table == "runs":  # the runs themselves: nothing can be written
        line = one_line_error(res)
        assert "cannot be read (database disk image is malformed)" in line and ".recover" in line, line
        assert "results.jsonl.xz" in line and not (tmp_path / "runs.csv").exists()
    else:  # only the experiments: every readable run is written, with the damage said (it refused them all)
        line = one_line_error(res, code=1)
        assert "the experiments table cannot be read" in line and "every readable run is written" in line, line
        assert "wrote 40 rows" in res.stdout
    assert sha(db) == before


@pytest.mark.xdist_group("stored_folder")  # one worker builds the fixture once
def test_6_export_into_a_fifo_or_a_device_writes_into_it_and_never_replaces_it(tmp_path, stored_folder):
    # the CSV was written beside the target and moved onto it: a FIFO (and /dev/full) became a regular file
    import stat
    import threading

    fifo = tmp_path / "runs.csv"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    res = cli_here("export", str(stored_folder), "--csv", str(fifo))
    reader.join(timeout=60)
    assert res.returncode == 0, res.stderr
    assert stat.S_ISFIFO(fifo.stat().st_mode) and got and got[0].startswith(b"experiment,problem,label")
    assert got[0].count(b"\n") == 41  # the header and the 40 rows
    if os.path.exists("/dev/full") and stat.S_ISCHR(os.stat("/dev/full").st_mode):
        line = one_line_error(cli_here("export", str(stored_folder), "--csv", "/dev/full"))
        assert "--csv /dev/full: cannot write (No space left on device)" in line, line
        assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_6_a_path_the_system_refuses_is_one_line_naming_it_and_the_fix(tmp_path):
    # a name too long, or a file that cannot be read, ended in an OSError traceback
    long = tmp_path / ("b" * 5000)
    for args in (("validate", f"{long}.toml"), ("run", "demo", "--out", str(long), "--quiet"), ("show", str(long)),
                 ("export", str(tmp_path), "--csv", f"{long}.csv")):
        line = one_line_error(cli_here(*args))
        assert "(50" in line and "characters): File name too long; give a shorter path" in line, (args, line)
        assert len(line) < 400
    assert not any(tmp_path.iterdir())  # nothing was written
    cfg = small_experiment(problem={"name": "offshore_uav", "params": {"environment": "a" * 5000, "fleet": "two_uav"}})
    with pytest.raises(ConfigError) as e:
        resolve_experiment(cfg, host=HOST, base_dir=tmp_path)
    assert "environment = 'aaaa" in str(e.value) and "'... (5000 characters): cannot use that path (File name too long)" \
        in str(e.value)
    if os.path.exists("/proc/self/mem"):  # reading it fails with EIO
        line = one_line_error(cli_here("validate", "/proc/self/mem"))
        assert line.endswith("/proc/self/mem: cannot read the file (Input/output error); make it readable or give "
                             "another file"), line


def test_5_runs_reused_from_another_build_are_said_on_resume(tmp_path):
    # every commit called itself 0.1.0: runs of older code were reused without a word
    from mtjo_bench.framework.runs import code_fingerprint, package_version

    assert re.fullmatch(r"\d+\.\d+\.\d+\+src\.[0-9a-f]{12}", package_version()), package_version()
    assert package_version().endswith(code_fingerprint())
    cfg = write_toml(tmp_path / "a.toml")
    out = tmp_path / "out"
    args = ("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report")
    assert cli_here(*args).returncode == 0
    runs = ResultStore(out, create=False).runs_frame()
    assert set(runs["version"]) == {package_version()}
    again = cli_here(*args)
    assert again.returncode == 0 and "another build" not in again.stderr  # the same build: nothing to say
    con = sqlite3.connect(out / "results.sqlite")
    con.execute("UPDATE runs SET version = '0.1.0' WHERE rowid IN (SELECT rowid FROM runs LIMIT 2)")
    con.commit()
    con.close()
    res = cli_here(*args)
    assert res.returncode == 0
    assert (f"mtjo-bench: warning: f: 2 of the stored runs were made by another build of mtjo-bench (2 by 0.1.0; "
            f"this is {package_version()}) and are reused as they are") in res.stderr, res.stderr
    # another experiment sharing the configurations with fewer runs reuses (and counts) only its own
    con = sqlite3.connect(out / "results.sqlite")
    con.execute("UPDATE runs SET version = '0.1.0'")
    con.commit()
    con.close()
    res = cli_here("run", str(write_toml(tmp_path / "g.toml", name="g", runs=1)), *args[2:])
    assert res.returncode == 0 and "g: 0 run(s) done, 0 failed, 2 already stored" in res.stdout, res.stdout
    assert "g: 2 of the stored runs were made by another build of mtjo-bench (2 by 0.1.0;" in res.stderr, res.stderr


def test_6_a_store_with_old_nan_tokens_stays_readable(tmp_path):
    """Stores written before strict JSON hold NaN tokens that SQLite 3.40 calls malformed."""
    run_experiment(resolve_experiment(small_experiment(), host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    con = sqlite3.connect(tmp_path / "results.sqlite")
    con.execute("""UPDATE experiments SET config_json = replace(config_json, '"description"', '"x":NaN,"description"')""")
    con.execute("UPDATE runs SET summary_json = '{\"v\":Infinity}'")
    con.commit()
    con.close()
    with ResultStore(tmp_path, create=False) as store:
        assert len(store.runs_frame()) == 6
        assert store.run_details()["summary"].iloc[0] == {"v": math.inf}


# ---------------------------------------------------------------- 7: two processes on one folder
GATE_MODULE = '''
"""Test plugin: random sampling that waits for a file before its first step."""
import os
import time

from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.optimizer import Optimizer


class Gate(Optimizer):
    """Uniform random sampling; waits for $MTJO_GATE/go (after touching started-PID)."""

    name = "gate"

    def step(self, state, ctx):
        gate = os.environ.get("MTJO_GATE")
        if gate:
            open(os.path.join(gate, f"started-{os.getpid()}"), "w").close()
            deadline = time.monotonic() + 600
            while not os.path.exists(os.path.join(gate, "go")) and time.monotonic() < deadline:
                time.sleep(0.02)
        return state.lower + state.rng.random(state.X.shape) * state.span


@hookimpl
def mtjo_register_optimizers(registry):
    registry.add(Gate)
'''


def _wait_for(pred, what: str, limit: float = 240.0) -> None:
    deadline = time.monotonic() + limit
    while not pred():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.mark.slow  # real processes killed or racing on one folder: with the long tests, in .ci/run
def test_7_two_processes_on_one_folder_compute_each_run_once(tmp_path):
    gate = tmp_path / "gate"
    gate.mkdir()
    env = fake_plugin_env(tmp_path, "mtjo_gate", GATE_MODULE)
    env["MTJO_GATE"] = str(gate)
    cfg = write_toml(tmp_path / "g.toml", name="g", runs=4, optimizer="gate")
    out = tmp_path / "out"
    cmd = [PY, "-m", "mtjo_bench.framework.cli", "run", str(cfg), "--out", str(out), "--executor", "serial",
           "--no-report", "--quiet"]
    first = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: any(gate.glob("started-*")), "the first process to start a run")
        second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        (gate / "go").touch()
        out1, err1 = first.communicate(timeout=300)
    finally:
        (gate / "go").touch()
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0 and second.returncode == 0, (err1, second.stderr)
    done = [int(re.search(r"(\d+) run\(s\) done", o).group(1)) for o in (out1, second.stdout)]
    assert sum(done) == 8 and done == [8, 0], (out1, second.stdout)
    assert "8 being computed by another mtjo-bench process" in " ".join(second.stdout.split())
    with sqlite3.connect(out / "results.sqlite") as con:
        per_key = con.execute("SELECT COUNT(*), COUNT(DISTINCT key) FROM runs").fetchone()
        claims = con.execute("SELECT COUNT(*) FROM claims").fetchone()[0]
    con.close()
    assert per_key == (8, 8) and claims == 0


def test_7_a_changed_configuration_from_a_second_process_is_refused(tmp_path):
    out = tmp_path / "out"
    first = ResultStore(out)
    exp = resolve_experiment(small_experiment(), host=HOST)
    from mtjo_bench.framework.experiment import register_experiment
    from mtjo_bench.framework.runs import expand_runs
    specs = expand_runs(exp)
    register_experiment(first, exp, specs)
    mine, done, busy = first.claim(specs)  # in flight, nothing stored yet
    assert (len(mine), done, busy) == (6, 0, {})
    with pytest.raises(StoreError, match="would hide 6 stored run"):
        run_experiment(resolve_experiment(small_experiment(seed=5), host=HOST), out, executor=SerialExecutor(host=HOST))
    # the same configuration from a second process computes nothing twice
    summary = run_experiment(exp, out, executor=SerialExecutor(host=HOST))
    assert summary.ok == 0 and sum(summary.busy.values()) == 6
    first.release()
    first.close()
    assert run_experiment(exp, out, executor=SerialExecutor(host=HOST)).ok == 6


def test_7_claims_of_a_dead_process_are_taken_over(tmp_path):
    exp = resolve_experiment(small_experiment(), host=HOST)
    run_experiment(exp, tmp_path, executor=SerialExecutor(host=HOST))  # creates the store
    dead = subprocess.run([PY, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    con = sqlite3.connect(tmp_path / "results.sqlite")
    con.execute("DELETE FROM runs")
    con.execute("DELETE FROM histories")
    con.execute("INSERT INTO claims SELECT key, config_hash, run_index, 'gone', ?, ?, 0 FROM "
                "(SELECT DISTINCT v.config_hash AS config_hash, 'k' || v.position AS key, 0 AS run_index FROM variants v)",
                (platform.node(), pid))
    con.commit()
    con.close()
    summary = run_experiment(exp, tmp_path, executor=SerialExecutor(host=HOST))
    assert summary.ok == 6 and summary.busy == {}


# ---------------------------------------------------------------- 4: a broken plugin package
BROKEN_MODULE = '''
import mtjo_no_such_module_xyz  # the package forgot a dependency
'''


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_4_a_broken_plugin_is_named_once_and_the_others_keep_working(tmp_path):
    env = fake_plugin_env(tmp_path, "mtjo_broken", BROKEN_MODULE, dist="mtjo-brokenpkg")
    res = cli("list", "--width", "250", env=env)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    warning = one_line_error(res, code=0)
    assert all(s in warning for s in ("plugin 'mtjo_broken'", "entry point 'mtjo_broken = mtjo_broken'",
                                      "package mtjo-brokenpkg 0.1", "ModuleNotFoundError",
                                      "mtjo_no_such_module_xyz"))
    assert "broken plugins" in res.stdout and "tjo" in res.stdout
    cfg = write_toml(tmp_path / "ok.toml")
    # a worker process discovers the plugins on its own: one is enough to show it keeps working
    res = cli("run", str(cfg), "--out", str(tmp_path / "out"), "--executor", "process", "--jobs", "1",
              "--quiet", "--no-report", env=env)
    assert res.returncode == 0 and "6 run(s) done" in res.stdout
    assert "mtjo_broken" in one_line_error(res, code=0)
    bad = write_toml(tmp_path / "bad.toml", optimizer="from_the_broken_package")
    res = cli("validate", str(bad), env=env)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    err = [ln for ln in res.stderr.splitlines() if "error:" in ln]
    assert len(err) == 1 and "unknown optimizer 'from_the_broken_package'" in err[0]
    assert "Broken plugin(s) that may provide it: 'mtjo_broken'" in err[0]


def _optimizer_module(*optimizers: tuple[str, str]) -> str:
    """A plugin module registering one do-nothing optimizer per (name, docstring)."""
    classes = "".join(f'''

class Opt{k}(Optimizer):
    """{doc}"""

    name = "{name}"

    def step(self, state, ctx):
        return state.X
''' for k, (name, doc) in enumerate(optimizers))
    adds = "".join(f"\n    registry.add(Opt{k})" for k in range(len(optimizers)))
    return (f"from mtjo_bench import Optimizer, hookimpl\n{classes}\n\n@hookimpl\n"
            f"def mtjo_register_optimizers(registry):{adds}\n")


CLASHING_MODULE = _optimizer_module(("clash_own", "a name of its own"), ("pso", "the built-in's name"))


@pytest.mark.parametrize("module, code, said", [
    # sys.exit() at import was a BaseException the loader let through: every command exited 4, silently
    ("mtjo_exits", "raise SystemExit(4)\n", "SystemExit: 4"),
    # a name another plugin has: every command was refused, also those that never use the name
    ("mtjo_clashing", CLASHING_MODULE, "optimizer name 'pso' is claimed twice: by plugin 'builtin-optimizers'"),
    # a hook name misspelled or @hookimpl forgotten: pluggy took the module and never called it, without a word
    ("mtjo_typo", CLASHING_MODULE.replace("def mtjo_register_optimizers", "def mtjo_register_optimiser"),
     "its @hookimpl function(s) 'mtjo_register_optimiser' (did you mean 'mtjo_register_optimizers'?) name no hook"),
    ("mtjo_undecorated", CLASHING_MODULE.replace("@hookimpl\n", ""),
     "mtjo_register_optimizers is not marked @hookimpl, so it registers nothing"),
    ("mtjo_empty", "X = 1\n", "it implements no hook, so it registers nothing"),
    # an optional hook of pluggy's (optionalhook=True) beside a real one is no typo: the plugin works
    ("mtjo_optional", CLASHING_MODULE.replace("@hookimpl\ndef mtjo_register_optimizers",
                                              "@hookimpl(optionalhook=True)\ndef mtjo_future_hook(registry):\n"
                                              "    pass\n\n\n@hookimpl\ndef mtjo_register_optimizers"),
     "optimizer name 'pso' is claimed twice"),
])
def test_4_a_plugin_that_exits_at_import_or_claims_a_taken_name_is_skipped_alone(tmp_path, module, code, said):
    env = fake_plugin_env(tmp_path, module, code, dist="mtjo-misfit")
    res = cli("list", "--width", "250", env=env)
    assert res.returncode == 0 and "Traceback" not in res.stderr, (res.returncode, res.stderr)
    assert said in one_line_error(res, code=0)
    assert "broken plugins" in res.stdout and "random_search" in res.stdout and "clash_own" not in res.stdout
    # the name stays the built-in's, whichever order the plugins load in
    assert cli("describe", "pso", env=env).stdout.startswith("pso (optimizer) from mtjo-bench ")


def _claiming(doc: str) -> str:
    return _optimizer_module(("claimed_by_two", doc))


def test_4_a_name_two_other_plugins_claim_goes_to_the_first_package_by_name(tmp_path):
    # the winner followed the file system's order of entry points: another host could resolve the name to
    # the other class
    zeta = fake_plugin_env(tmp_path, "mtjo_zeta", _claiming("from zeta"), dist="mtjo-zeta")
    alpha = fake_plugin_env(tmp_path, "mtjo_alpha", _claiming("from alpha"), dist="mtjo-alpha")
    for first, second in ((zeta, alpha), (alpha, zeta)):  # either order on the path
        env = {**first, "PYTHONPATH": os.pathsep.join([first["PYTHONPATH"].split(os.pathsep)[0],
                                                       second["PYTHONPATH"].split(os.pathsep)[0]])}
        res = cli("describe", "claimed_by_two", env=env)
        assert res.returncode == 0 and "from mtjo-alpha 0.1" in res.stdout and "from alpha" in res.stdout, res.stdout
        assert "claimed twice: by plugin 'mtjo_alpha'" in res.stderr and "'mtjo_zeta'" in res.stderr, res.stderr


INTERRUPTING_MODULE = '''
from mtjo_bench import Optimizer, hookimpl


class Interrupting(Optimizer):
    """Raises KeyboardInterrupt from its step, as a plugin's own signal handling might."""

    name = "interrupting"

    def step(self, state, ctx):
        raise KeyboardInterrupt


@hookimpl
def mtjo_register_optimizers(registry):
    registry.add(Interrupting)
'''


@pytest.mark.slow  # a CLI process with a pool (and a Dask cluster): with the long tests, in .ci/run
@pytest.mark.parametrize("executor", ["process", "dask"])
def test_4_a_keyboard_interrupt_raised_by_a_plugin_in_a_worker_fails_its_runs_only(tmp_path, executor):
    if executor == "dask":
        pytest.importorskip("distributed")
    env = fake_plugin_env(tmp_path, "mtjo_interrupting", INTERRUPTING_MODULE, dist="mtjo-interrupting")
    cfg = write_toml(tmp_path / "ki.toml", optimizer="interrupting")
    out = tmp_path / "out"
    res = cli("run", str(cfg), "--out", str(out), "--executor", executor, "--jobs", "2", "--quiet", "--no-report",
              env=env)
    # it stopped the whole experiment as if Ctrl-C had been pressed (exit 130), storing nothing
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    runs = ResultStore(out, create=False).runs_frame()
    assert (runs.loc[runs["label"] == "A", "status"] == "failed").all() and len(runs[runs["label"] == "A"]) == 3
    assert (runs.loc[runs["label"] == "RS", "status"] == "ok").all()
    # the process pool's workers and Dask's task threads alike: the plugin's fault, said as such
    assert all("a plugin raised KeyboardInterrupt in a worker process" in e for e in runs.loc[runs["label"] == "A",
                                                                                               "error"])


class _RaisesInterrupt(Optimizer):
    """Raises KeyboardInterrupt from its step, with no Ctrl-C pressed."""

    name = "raises_interrupt"

    def step(self, state, ctx):
        raise KeyboardInterrupt


class _PressesCtrlC(Optimizer):
    """Sends this process SIGINT from its step: a real Ctrl-C, as the terminal would."""

    name = "presses_ctrl_c"

    def step(self, state, ctx):
        import signal

        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)  # the signal arrives first
        return state.X


class _OwnInterrupt(KeyboardInterrupt):
    """A plugin's own subclass of KeyboardInterrupt."""


class _RaisesOwnInterrupt(_RaisesInterrupt):
    name = "raises_own_interrupt"

    def step(self, state, ctx):
        raise _OwnInterrupt


class _InterruptPlugin:
    @hookimpl
    def mtjo_register_optimizers(self, registry):
        registry.add(_RaisesInterrupt)
        registry.add(_RaisesOwnInterrupt)
        registry.add(_PressesCtrlC)


def test_4_a_keyboard_interrupt_a_plugin_raises_under_the_serial_executor_fails_its_runs_only(tmp_path):
    # it stopped the experiment as a Ctrl-C would, every time: the runs after it never ran
    host = build_host(plugins=[_InterruptPlugin()])
    raw = small_experiment(runs=2)
    raw["algorithms"] = [{"label": "KI", "optimizer": "raises_interrupt"}, {"label": "RS", "optimizer": "random_search"},
                         {"label": "Own", "optimizer": "raises_own_interrupt"}]
    import signal

    before = signal.getsignal(signal.SIGINT)
    summary = run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    assert summary.failed == 4 and summary.ok == 2
    assert signal.getsignal(signal.SIGINT) is before  # the executor's Ctrl-C marker is gone again
    runs = ResultStore(tmp_path, create=False).runs_frame()
    errors = runs.loc[runs["label"].isin(["KI", "Own"]), "error"]
    assert len(errors) == 4 and all("a plugin raised KeyboardInterrupt with no Ctrl-C pressed" in e for e in errors)
    # a real Ctrl-C still stops the experiment, with the finished runs kept
    raw["name"] = "pressed"
    raw["algorithms"] = [{"label": "RS", "optimizer": "random_search"}, {"label": "C", "optimizer": "presses_ctrl_c"}]
    with pytest.raises(KeyboardInterrupt):
        run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    stored = ResultStore(tmp_path, create=False).runs_frame("pressed")
    assert set(stored["label"]) == {"RS"} and (stored["status"] == "ok").all()


GLOBAL_RANDOM_MODULE = '''
import random

import numpy as np

from mtjo_bench import Optimizer, hookimpl


class GlobalRandom(Optimizer):
    """Moves with numpy's global generator and Python's random, not state.rng."""

    name = "global_random"

    def step(self, state, ctx):
        return state.X + np.random.standard_normal(state.X.shape) * random.random()


@hookimpl
def mtjo_register_optimizers(registry):
    registry.add(GlobalRandom)
'''


@pytest.mark.slow  # two CLI processes and a pool: with the long tests, in .ci/run
def test_4_a_plugin_drawing_from_the_global_generators_is_reproducible_in_every_executor(tmp_path):
    env = fake_plugin_env(tmp_path, "mtjo_global_random", GLOBAL_RANDOM_MODULE, dist="mtjo-global-random")
    cfg = write_toml(tmp_path / "g.toml", optimizer="global_random")
    fits = []
    # two processes, each starting its global generators from the OS's entropy: a serial run and a pool's
    for i, how in enumerate((["--executor", "serial"], ["--executor", "process", "--jobs", "2"])):
        out = tmp_path / f"out{i}"
        res = cli("run", str(cfg), "--out", str(out), *how, "--quiet", "--no-report", env=env)
        assert res.returncode == 0, res.stderr
        runs = ResultStore(out, create=False).runs_frame().sort_values(["label", "run"])
        fits.append(runs["fitness"].tolist())
    # the same seed and run index gave other numbers in every rerun (5207.5 against 3980.1, say)
    assert fits[0] == fits[1]
    assert len(set(fits[0][:3])) == 3  # the runs differ from each other: each run has its own stream


def test_4_a_plugin_whose_hook_raises_is_skipped(host_with):
    class Faulty:
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            raise RuntimeError("cannot register")

    host = build_host(plugins=[Faulty()])
    assert "tjo" in host.optimizers
    assert [b.error for b in host.broken] == ["mtjo_register_optimizers raised RuntimeError: cannot register"]


# ---------------------------------------------------------------- 3: orphaned workers
def _trials_tool():
    """tools/crash_trials.py, whose /proc helpers (children, running) this test shares."""
    from _tools import load_tool

    return load_tool("crash_trials")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
@pytest.mark.slow  # real processes killed or racing on one folder: with the long tests, in .ci/run
def test_3_workers_and_resource_tracker_exit_when_the_cli_is_killed(tmp_path):
    gate = tmp_path / "gate"
    gate.mkdir()
    env = fake_plugin_env(tmp_path, "mtjo_gate", GATE_MODULE)
    env["MTJO_GATE"] = str(gate)  # never opened: the workers wait until their parent dies
    cfg = write_toml(tmp_path / "g.toml", name="g", runs=4, optimizer="gate")
    cmd = [PY, "-m", "mtjo_bench.framework.cli", "run", str(cfg), "--out", str(tmp_path / "out"),
           "--executor", "process", "--jobs", "2", "--no-report", "--quiet"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(lambda: len(list(gate.glob("started-*"))) >= 2, "two workers to start runs")
        tool = _trials_tool()
        # the workers, the fork server they were forked from and the resource tracker
        children = tool.descendants(proc.pid)
        workers = [int(p.name.split("-")[1]) for p in gate.glob("started-*")]
        assert set(workers) <= set(children) and len(children) >= 3, (workers, children)
        proc.kill()
        proc.wait(timeout=60)
        # a zombie counts as exited: the container's init may not reap it
        _wait_for(lambda: not any(tool.running(p) for p in children), "the orphans to exit", limit=120)
    finally:
        (gate / "go").touch()
        if proc.poll() is None:
            proc.kill()


# ---------------------------------------------------------------- 10: report and CLI details
@pytest.mark.parametrize("name, fix", [("..", '; rename it, e.g. name = "my_name"'), (".", '; rename it, e.g. name = "my_name"'),
                                       (".hidden", '; rename it, e.g. name = "hidden"'),
                                       ("-x", '; rename it, e.g. name = "x"'),
                                       ("../evil", '; rename it, e.g. name = "evil"')])
def test_10_a_name_that_is_not_a_plain_folder_name_is_refused(name, fix):
    # the rule in words, not the regular expression, and a name that passes it where there is one
    with pytest.raises(ConfigError) as err:
        resolve_experiment(small_experiment(name=name), host=HOST)
    assert str(err.value) == (f"<config>: name: {name!r} is not allowed: a plain folder name: letters, digits, "
                              f"_ . - (not starting with . or -){fix}")


def test_10_cli_options_are_checked_before_any_run_and_store_untouched(tmp_path):
    out = tmp_path / "out"
    cfg = write_toml(tmp_path / "a.toml")
    assert cli_here("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report").returncode == 0
    db = out / "results.sqlite"
    before = sha(db)
    more = write_toml(tmp_path / "b.toml", runs=5)  # would compute 4 new runs if not refused first
    line = one_line_error(cli_here("run", str(more), "--out", str(out), "--executor", "serial", "--quiet",
                              "--reporter", "nope"))
    assert "--reporter: unknown reporter 'nope'" in line and "markdown" in line
    line = one_line_error(cli_here("run", str(more), "--out", str(out), "--quiet", "--scheduler", "tcp://127.0.0.1:1"))
    assert "--scheduler" in line and "--executor dask" in line
    line = one_line_error(cli_here("run", str(more), "--out", "", "--executor", "serial", "--quiet"))
    assert line.endswith("--out '': an empty folder name; give a folder, or drop --out to write to "
                         "results/<experiment name>"), line
    line = one_line_error(cli_here("export", str(out), "--experiment", "nope"))
    assert "no experiment 'nope'" in line and "stored: f" in line
    line = one_line_error(cli_here("export", str(out), "--csv", str(tmp_path / "missing" / "x.csv")))
    assert "does not exist" in line
    for name in ("results.sqlite", "results.jsonl.xz", "results.sqlite-wal"):  # the store's own files
        line = one_line_error(cli_here("export", str(out), "--csv", str(out / name)))
        assert "holds stored results (a results database or archive), which the CSV would overwrite" in line, line
    import shutil

    shutil.copy(db, tmp_path / "backup.db")  # a results database under another name
    line = one_line_error(cli_here("export", str(out), "--csv", str(tmp_path / "backup.db")))
    assert "which the CSV would overwrite" in line
    assert sha(db) == before and sha(tmp_path / "backup.db") == before
    assert not list(tmp_path.glob(".*.partial")) and not list(out.glob(".*.partial"))


def test_10_export_through_a_symlink_writes_its_target(tmp_path):
    out = tmp_path / "out"
    assert cli_here("run", str(write_toml(tmp_path / "a.toml")), "--out", str(out), "--executor", "serial",
                    "--quiet", "--no-report").returncode == 0
    (tmp_path / "keep.csv").write_text("old\n")
    (tmp_path / "link.csv").symlink_to(tmp_path / "keep.csv")
    assert cli_here("export", str(out), "--csv", str(tmp_path / "link.csv")).returncode == 0
    assert (tmp_path / "link.csv").is_symlink() and (tmp_path / "keep.csv").read_text().startswith("experiment,")


def test_10_export_into_a_read_only_folder_is_one_line(tmp_path, monkeypatch):
    import pandas as pd

    out = tmp_path / "out"
    assert cli_here("run", str(write_toml(tmp_path / "a.toml")), "--out", str(out), "--executor", "serial",
                    "--quiet", "--no-report").returncode == 0

    def read_only(*a, **k):  # a read-only mount refuses the write and the clean-up alike (root ignores chmod)
        raise OSError(30, "Read-only file system")

    unlink = Path.unlink

    def partial_unlink(self, *a, **k):
        if self.name.endswith(".partial"):
            read_only()
        return unlink(self, *a, **k)

    monkeypatch.setattr(pd.DataFrame, "to_csv", read_only)
    monkeypatch.setattr(Path, "unlink", partial_unlink)
    line = one_line_error(cli_here("export", str(out), "--csv", str(tmp_path / "r.csv")))
    assert "cannot write (Read-only file system); choose a writable path" in line, line


def test_10_labels_that_slug_alike_get_their_own_figure_and_table_files(tmp_path):
    from mtjo_bench.plugins.reporters.full import FullReport
    raw = small_experiment(runs=2, problem=None, problems=[
        {"label": "Sphere A", "name": "sphere", "params": {"dim": 3}},
        {"label": "sphere-a", "name": "sphere", "params": {"dim": 5}}])
    del raw["problem"]
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    with ResultStore(tmp_path) as store:
        FullReport(host=HOST).build(store, tmp_path)
    figures = tmp_path / "report" / "figures"
    assert (figures / "t_sphere_a_boxplot.png").is_file() and (figures / "t_sphere_a_boxplot_2.png").is_file()
    md = (tmp_path / "report" / "report.md").read_text()
    image = {ln.split("](")[0]: ln for ln in md.splitlines() if ln.startswith("![") and "_boxplot" in ln}
    assert len(image) == 2  # one boxplot per problem, each pointing at its own file
    [a_line] = [ln for cap, ln in image.items() if cap.startswith("![Sphere A:")]
    [b_line] = [ln for cap, ln in image.items() if cap.startswith("![sphere-a:")]
    assert "t_sphere_a_boxplot.png" in a_line and "t_sphere_a_boxplot_2.png" in b_line


def test_10_a_pipe_in_a_label_stays_inside_its_markdown_table_cell():
    import pandas as pd
    from mtjo_bench.framework.report import markdown_table
    table = markdown_table(pd.DataFrame({"algorithm": ["A | B", "two\nlines"], "mean": [1.0, 2.0]}))
    rows = table.splitlines()
    assert len(rows) == 4  # header, rule, two rows: no line break leaked from a label
    for row in rows:  # every row has exactly the two columns: unescaped pipes are the separators only
        assert len(re.findall(r"(?<!\\)\|", row)) == 3, row
    assert r"A \| B" in rows[2]


# ---------------------------------------------------------------- 11: sizes found by validation
def test_11_a_population_too_small_for_the_optimizer_is_refused():
    raw = small_experiment(population=3)
    raw["algorithms"] = [{"label": "DE", "optimizer": "scipy_de"}]
    with pytest.raises(ConfigError, match=r"population: optimizer 'scipy_de' needs a population of at least 5, got 3"):
        resolve_experiment(raw, host=HOST)


def test_11_an_impossible_size_is_refused_before_any_run():
    raw = small_experiment(population=1_000_000, problem={"name": "sphere", "params": {"dim": 100_000}})
    with pytest.raises(ConfigError, match=r"population 1000000 x dimension 100000 needs at least .* GiB"):
        resolve_experiment(raw, host=HOST)


def _optimizer_names() -> list[str]:
    from mtjo_bench.framework.registry import Preset

    return [e.name for e in build_host().optimizers.entries() if not isinstance(e.obj, Preset)]


@pytest.mark.parametrize("name", _optimizer_names())
def test_11_every_optimizer_runs_at_its_declared_minimum_population(name):
    from mtjo_bench.framework.loop import Budget, run_search

    host = build_host()
    obj = host.optimizers.get(name).obj
    problem = host.problems.get("sphere").obj.from_params({"dim": 3})
    rng = np.random.default_rng(1)
    out = run_search(problem, [obj(obj.Params())], [[]], Budget(iterations=4), obj.min_population, [rng])
    assert out.iterations == 4 and math.isfinite(out.agents[0].fitness)


# ---------------------------------------------------------------- 9: a hung plugin
class SlowPlugin:
    def __init__(self, seconds):
        self.seconds = seconds

    @hookimpl
    def mtjo_register_optimizers(self, registry):
        seconds = self.seconds

        class Slow(Optimizer):
            name = "slow"

            def step(self, state, ctx):
                time.sleep(seconds)  # a hang when seconds is large
                return state.X.copy()

        registry.add(Slow)


@pytest.mark.parametrize("seconds,where", [(0.05, " iteration "), (600.0, "interrupted during iteration 1")],
                         ids=["slow-iterations", "hung-step"])
def test_9_a_run_past_timeout_s_is_failed_and_the_others_go_on(tmp_path, host_with, seconds, where):
    host = host_with(SlowPlugin(seconds))
    raw = small_experiment(timeout_s=0.5)
    raw["algorithms"] = [{"label": "Slow", "optimizer": "slow"}, {"label": "RS", "optimizer": "random_search"}]
    raw["budget"] = {"iterations": 200}
    start = time.monotonic()
    summary = run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    assert time.monotonic() - start < 120  # three 0.5 s limits, not three hangs
    runs = ResultStore(tmp_path, create=False).runs_frame()
    slow = runs[runs["label"] == "Slow"]
    assert summary.failed == 3 and (slow["status"] == "failed").all()
    assert (runs[runs["label"] == "RS"]["status"] == "ok").all()
    assert all("time limit timeout_s = 0.5 s" in e and where in e for e in slow["error"])
    # a failed run keeps what it spent: its iterations and evaluations agree (evaluations read 0)
    pop = raw["population"]
    assert (slow["total_evaluations"] >= pop * (slow["iterations"] + 1)).all(), slow[["iterations", "total_evaluations"]]


class ImportingPlugin:
    """An optimizer whose first step imports a package that takes a while to import."""

    @hookimpl
    def mtjo_register_optimizers(self, registry):
        class Importing(Optimizer):
            name = "importing"

            def step(self, state, ctx):
                import slow_pkg  # noqa: F401 - the import is the point

                return state.X.copy()

        registry.add(Importing)


def test_9_a_time_limit_lets_an_import_finish_before_it_stops_the_run(tmp_path, host_with, monkeypatch):
    # the alarm used to fire inside the import: the package's finished submodule kept a half-made
    # parent (here: one without `ready`), and every later run of the process got an AttributeError
    pkg = tmp_path / "lib" / "slow_pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("import time\nfrom . import child\nend = time.monotonic() + 1.0\n"
                                     "while time.monotonic() < end:\n    pass\nready = True\n")
    (pkg / "child.py").write_text("import slow_pkg as parent\n\ndef ask():\n    return parent.ready\n")
    monkeypatch.syspath_prepend(str(tmp_path / "lib"))
    for name in ("slow_pkg", "slow_pkg.child"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    host = host_with(ImportingPlugin())
    raw = small_experiment(timeout_s=0.2)
    raw["runs"] = 1
    raw["algorithms"] = [{"label": "Imp", "optimizer": "importing"}]
    run_experiment(resolve_experiment(raw, host=host), tmp_path / "out", executor=SerialExecutor(host=host))
    runs = ResultStore(tmp_path / "out", create=False).runs_frame()
    assert (runs["status"] == "failed").all() and "time limit timeout_s = 0.2 s" in runs["error"].iloc[0]
    import slow_pkg.child

    assert slow_pkg.child.ask() is True  # the package is whole: the run stopped after its import


def test_9_timeout_s_does_not_change_run_keys():
    from mtjo_bench.framework.runs import expand_runs

    plain_keys = [s.key for s in expand_runs(resolve_experiment(small_experiment(), host=HOST))]
    limited = expand_runs(resolve_experiment(small_experiment(timeout_s=30), host=HOST))
    assert [s.key for s in limited] == plain_keys and {s.timeout_s for s in limited} == {30.0}


def test_7_a_claim_of_a_reused_zombie_or_later_started_pid_is_dead():
    import time

    from mtjo_bench.framework.store import _alive

    here = platform.node()
    # our own pid in a claim made before this process started: the pid was reused (a container's PID 1)
    assert not _alive(here, os.getpid(), time.time() - 24 * 3600 * 365)
    assert _alive(here, os.getpid(), time.time())  # made by this process (another store of it): alive
    assert _alive("another-host", 1, time.time())  # another host cannot be checked: assumed alive
    child = subprocess.Popen(["sleep", "30"])
    try:
        assert _alive(here, child.pid, time.time())  # started before its claim, running
        assert not _alive(here, child.pid, time.time() - 3600)  # started after the claim: another process
    finally:
        child.kill()
    for _ in range(200):  # killed, not reaped: a zombie until wait()
        if Path(f"/proc/{child.pid}/stat").read_text().split(") ")[1].startswith("Z"):
            break
        time.sleep(0.01)
    try:
        assert not _alive(here, child.pid, time.time())
    finally:
        child.wait()


@pytest.mark.parametrize("content, expect", [
    ("a = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply to read"),
    ("\ufeffname = 'x'\n", "starts with a byte-order mark (U+FEFF)"),
], ids=["deep-nesting", "bom"])
def test_12_an_unreadable_toml_file_is_one_line(tmp_path, content, expect):
    cfg = tmp_path / "e.toml"
    cfg.write_text(content, encoding="utf-8")
    assert expect in one_line_error(cli_here("validate", str(cfg)))


def test_12_export_to_a_file_and_a_stray_scheduler_are_one_line(tmp_path):
    cfg = write_toml(tmp_path / "t.toml", name="t")
    out = tmp_path / "out"
    assert cli_here("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report").returncode == 0
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    for to in (a_file, a_file / "below"):
        line = one_line_error(cli_here("export", str(out), "--format", "ioh", "--to", str(to)))
        assert f"--to {to}: not a folder" in line
    line = one_line_error(cli_here("run", str(cfg), "--out", str(out), "--scheduler", "x:1"))
    assert "(no --executor given)" in line


def test_12_an_export_option_of_the_other_format_is_one_line_and_writes_nothing(tmp_path):
    # --to used to be ignored by the CSV export, which wrote DIR/runs.csv instead
    cfg = write_toml(tmp_path / "t.toml", name="t")
    out = tmp_path / "out"
    assert cli_here("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report").returncode == 0
    before = sorted(p.name for p in out.iterdir())
    line = one_line_error(cli_here("export", str(out), "--to", str(tmp_path / "x")))
    assert line.startswith(f"mtjo-bench: error: --to {tmp_path / 'x'}: only with --format ioh")
    assert f"--csv {tmp_path / 'x' / 'runs.csv'}" in line
    for extra, flag in ((["--csv", str(tmp_path / "r.csv")], "--csv"), (["--table", "history"], "--table")):
        line = one_line_error(cli_here("export", str(out), "--format", "ioh", *extra))
        assert line.startswith(f"mtjo-bench: error: {flag}: only with --format csv")
    assert sorted(p.name for p in out.iterdir()) == before
    assert not (tmp_path / "x").exists() and not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("width", ["0", "-3", "12"])
def test_12_a_width_too_narrow_for_a_table_is_one_line(width):
    # --width 0 used to print nothing and exit 0 (check: exit 1 with no verdict printed)
    for cmd in (["list"], ["describe", "tjo"], ["check", "random_search"]):
        line = one_line_error(cli_here(*cmd, "--width", width))
        assert line.startswith(f"mtjo-bench: error: --width {width}: tables need at least 40 columns")


def test_12_a_table_written_to_a_file_keeps_its_last_column(tmp_path, monkeypatch):
    # to a file or pipe rich draws 80 columns unless told: show's last column came out as "r"
    cfg = tmp_path / "t.toml"
    cfg.write_text('name = "t"\nruns = 2\nseed = 1\npopulation = 10\n[budget]\niterations = 3\n'
                   '[problem]\nname = "rastrigin"\nparams = { dim = 3 }\n' + "".join(
                       f'[[algorithms]]\nlabel = "{lab}"\noptimizer = "random_search"\n'
                       for lab in ("a label of some forty characters, not 80", "b")))
    out = tmp_path / "out"
    assert cli_here("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report").returncode == 0
    monkeypatch.delenv("COLUMNS", raising=False)
    shown = cli_here("show", str(out)).stdout
    header = next(ln for ln in shown.splitlines() if "algorithm" in ln)
    assert header.rstrip().endswith("rank ┃"), header
    assert "│ a label of some forty characters, not 80 │" in shown, shown  # not folded over four lines
    monkeypatch.setenv("COLUMNS", "60")  # a width the user set is kept
    assert max(len(ln) for ln in cli_here("show", str(out)).stdout.splitlines()) <= 60


def test_12_report_options_with_no_report_and_an_unknown_ioh_experiment_are_one_line(tmp_path):
    cfg = write_toml(tmp_path / "t.toml", name="t")
    out = tmp_path / "out"
    for extra in (["--html"], ["--reporter", "full"]):  # were accepted, and did nothing
        line = one_line_error(cli_here("run", str(cfg), "--out", str(out), "--no-report", *extra))
        assert line.startswith(f"mtjo-bench: error: {extra[0]}: says how to build the report, and --no-report")
    assert not out.exists()
    assert cli_here("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report").returncode == 0
    # said "no finished run of a problem with a known optimum" of a folder full of sphere runs
    line = one_line_error(cli_here("export", str(out), "--format", "ioh", "--experiment", "nope"))
    assert line.endswith("--experiment: no experiment 'nope' in " + str(out / "results.sqlite") + "; stored: t")
    assert not (out / "ioh").exists()


def test_8_a_read_only_results_folder_can_be_read(tmp_path):
    cfg = write_toml(tmp_path / "t.toml", name="t")
    out = tmp_path / "out"
    assert cli_here("run", str(cfg), "--out", str(out), "--executor", "serial", "--quiet", "--no-report").returncode == 0
    made_read_only = subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode == 0
    if not made_read_only:  # chattr needs root and a file system that has the attribute
        os.chmod(out, 0o555)
        if os.access(out, os.W_OK):
            pytest.skip("cannot make a folder read-only here (root without chattr)")
    try:
        shown = cli_here("show", str(out))
        assert shown.returncode == 0 and "t: sphere" in shown.stdout, shown.stderr
        csv = tmp_path / "runs.csv"
        assert cli_here("export", str(out), "--csv", str(csv)).returncode == 0 and csv.is_file()
    finally:
        if made_read_only:
            subprocess.run(["chattr", "-i", str(out)], check=True)
        else:
            os.chmod(out, 0o755)
    assert sorted(p.name for p in out.iterdir()) == ["results.sqlite"]  # nothing left in it


def test_13_a_scheduler_that_cannot_be_reached_changes_nothing_stored(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    assert cli_here("run", str(write_toml(tmp_path / "a.toml")), "--out", str(out), "--executor", "serial",
                    "--quiet", "--no-report").returncode == 0
    before = sha(out / "results.sqlite")
    edited = write_toml(tmp_path / "b.toml", runs=5)  # more runs: it would be registered anew
    line = one_line_error(cli_here("run", str(edited), "--out", str(out), "--executor", "dask",
                                   "--scheduler", "garbage://x:1"))
    assert "--scheduler garbage://x:1: cannot connect to the Dask scheduler (unknown address scheme" in line
    for address in ("tcp://localhost", "not an address"):  # no port: the Client failed, then spent 60 s closing
        start = time.monotonic()
        line = one_line_error(cli_here("run", str(edited), "--out", str(out), "--executor", "dask",
                                       "--scheduler", address))
        assert f"--scheduler {address}: cannot connect to the Dask scheduler (missing port number" in line, line
        assert time.monotonic() - start < 30
    assert sha(out / "results.sqlite") == before  # the experiment was not registered before connecting


def test_17_a_dangling_symlink_out_says_where_it_points(tmp_path):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "missing")
    line = one_line_error(cli_here("run", str(write_toml(tmp_path / "a.toml")), "--out", str(link),
                                   "--executor", "serial", "--quiet", "--no-report"))
    assert f"is a symbolic link to {tmp_path / 'missing'}, which does not exist" in line
    assert not (tmp_path / "missing").exists()


@pytest.mark.parametrize("argv, tail", [
    (["export", "d", "--table", "hist"], "invalid choice: 'hist' (choose from 'runs', 'history'); did you mean 'history'?"),
    (["expor", "d"], "did you mean 'export'?"),
    (["export", "d", "--table", "history's"], "did you mean 'history'?"),
    (["run", "x", "--jobs", "two"], "argument --jobs: invalid int value: 'two'; give a whole number"),
    (["run"], "the following arguments are required: config"),
    (["show", "d", "--wdth", "3"], "mtjo-bench show: error: unrecognized arguments: --wdth 3; did you mean --width? "
                                   "(`mtjo-bench show --help`"),
])
def test_12_a_command_line_usage_error_is_one_line(argv, tail):
    # argparse printed its usage block (4-6 lines) above the error
    line = one_line_error(cli_here(*argv))
    assert tail.replace("'runs', 'history'", "") in line.replace("'runs', 'history'", "").replace("runs, history", "")
    assert line.endswith("--help` lists the options)")


@pytest.mark.parametrize("argv, option", [
    (["generate", "--out", "g1", "--out", "g2", "--uavs", "3"], "--out"),
    (["run", "demo", "--jobs", "1", "--jobs=2"], "--jobs"),
    (["show", "d", "--width", "80", "--width", "90"], "--width"),
])
def test_12_a_command_line_option_given_twice_is_one_line(tmp_path, argv, option):
    # argparse kept the last value without a word (generate wrote into the second folder)
    line = one_line_error(cli_here(*argv))
    assert line == f"mtjo-bench {argv[0]}: error: option {option} is given twice; give it once"
    # options meant to repeat (append) and flags still may
    from mtjo_bench.framework.cli import _repeated_option, build_parser

    assert _repeated_option(build_parser(), "run", ["demo", "--reporter", "a", "--reporter", "b", "--quiet",
                                                    "--quiet"]) is None


def test_a_directly_registered_plugin_that_does_nothing_is_listed_as_broken():
    # build_host(plugins=[module]) took a misnamed hook in silence (the entry-point path said so)
    import types

    from mtjo_bench.framework.registry import build_host as fresh_host

    mod = types.ModuleType("mtjo_direct_typo")
    exec(CLASHING_MODULE.replace("def mtjo_register_optimizers", "def mtjo_register_optimiser"), mod.__dict__)
    host = fresh_host(entry_points=False, plugins=[mod])
    (b,) = host.broken
    assert b.package == "<direct>" and "'mtjo_register_optimiser' (did you mean 'mtjo_register_optimizers'?)" in b.error
    assert "clash_own" not in host.optimizers
