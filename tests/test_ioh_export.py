"""`mtjo-bench export DIR --format ioh`: iohinspector reads the same runs back."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest
from iohinspector import DataManager

from mtjo_bench.framework.cli import main
from mtjo_bench.framework.ioh_export import _function_id
from mtjo_bench.framework.store import ResultStore

EXPERIMENT = """
name = "ioh_export"
runs = 2
seed = 4
population = 8
budget = { evaluations = 200 }
[[problems]]
name = "bbob"
params = { function = [1, 21], instance = [1, 3], dim = [2, 4] }
[[problems]]
name = "rastrigin"
params = { dim = 3 }
[[algorithms]]
label = "CMA-ES"
optimizer = "cmaes"
[[algorithms]]
label = "random search"
optimizer = "random_search"
"""


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ioh")
    cfg = tmp / "e.toml"
    cfg.write_text(EXPERIMENT)
    out = tmp / "out"
    assert main(["run", str(cfg), "--out", str(out), "--jobs", "1", "--quiet", "--no-report"]) == 0
    assert main(["export", str(out), "--format", "ioh", "--to", str(tmp / "ioh")]) == 0
    with ResultStore(out, create=False) as store:
        details = store.run_details()
    dm = DataManager()
    dm.add_folder(str(tmp / "ioh"))
    return details, dm, tmp / "ioh"


def test_iohinspector_finds_the_same_runs_evaluations_and_final_values(exported):
    details, dm, _ = exported
    ov = dm.overview
    assert len(ov) == len(details) == 2 * (8 + 1) * 2
    ours = sorted(
        (r.label, len(r.agents[0]["best_x"]), (r.config["problem"]["params"] if isinstance(r.config, dict) else r.config.problem.params).get("instance", 1),
         r.agents[0]["evaluations"], r.agents[0]["fitness"] - r.agents[0]["optimum"])
        for r in details.itertuples())
    theirs = sorted(zip(ov["algorithm_name"], ov["dimension"], ov["instance"], ov["evals"], ov["best_y"]))
    assert [t[:4] for t in theirs] == [o[:4] for o in ours]
    np.testing.assert_allclose([t[4] for t in theirs], [o[4] for o in ours], rtol=0, atol=0)  # f - f_opt
    assert set(ov.filter(pl.col("suite") == "BBOB")["function_id"]) == {1, 21}
    # a test function's id comes from its name and parameters, not from its place among the problems
    # (rastrigin was f1 in one export and f2 in another, and f1_sphere met BBOB's f1_Sphere)
    (fid,) = set(ov.filter(pl.col("suite") == "mtjo-bench")["function_id"])
    assert fid == _function_id('rastrigin:{"lower": null, "rotate": false, "shift": true, "upper": null}', set())
    assert 1000 <= fid <= 65535


def test_the_files_are_those_ioh_itself_writes_for_the_same_points(exported, tmp_path):
    """ioh's own Analyzer logs f - f_opt (the export wrote f, so targets differed per instance),
    names its version, and ends a run with a line at its last evaluation."""
    import json

    import ioh

    from mtjo_bench.framework.ioh_export import IOH_FORMAT_VERSION

    details, dm, folder = exported
    rec = next(r for r in details.itertuples() if r.label == "CMA-ES" and r.summary.get("function") == 21 and len(r.agents[0]["best_x"]) == 4)
    a = rec.agents[0]
    inst = (rec.config["problem"]["params"] if isinstance(rec.config, dict) else rec.config.problem.params)["instance"]
    problem = ioh.get_problem(21, inst, 4)
    logger = ioh.logger.Analyzer(root=str(tmp_path), folder_name="theirs", algorithm_name="x")
    problem.attach_logger(logger)
    problem(np.asarray(a["best_x"], float))
    problem.reset()
    logger.close()
    theirs = json.loads(next((tmp_path / "theirs").glob("*.json")).read_text())
    run = theirs["scenarios"][0]["runs"][0]
    # ioh subtracts in its own arithmetic: the last bit may differ
    assert run["best"]["y"] == pytest.approx(a["fitness"] - a["optimum"], rel=1e-12, abs=1e-12)
    assert IOH_FORMAT_VERSION == theirs["version"]
    ours = json.loads(next(folder.glob("CMA-ES/IOHprofiler_f21_*.json")).read_text())
    assert set(ours) == set(theirs) and ours["attributes"] == theirs["attributes"]
    assert set(ours["scenarios"][0]["runs"][0]) == set(run) and set(ours["scenarios"][0]["runs"][0]["best"]) == set(run["best"])
    ys = [r["best"]["y"] for sc in ours["scenarios"] for r in sc["runs"]]
    assert ys and all(y >= 0 for y in ys)  # f - f_opt of a minimisation never goes below 0


def test_a_run_that_ends_without_improving_ends_with_a_line_at_its_last_evaluation(exported):
    details, dm, _ = exported
    data = dm.load(monotonic=False)
    last = data.group_by("data_id").agg(pl.col("evaluations").max())
    ov = dm.overview.join(last, on="data_id")
    np.testing.assert_array_equal(ov["evaluations"].to_numpy(), ov["evals"].to_numpy())


def test_a_test_functions_id_is_its_hash_unless_another_problem_of_the_export_has_it():
    key = 'sphere:{"lower": null}'
    alone = _function_id(key, set())
    assert _function_id(key, {1, 2, 3}) == alone and _function_id(key, {alone}) == alone + 1


def test_loaded_curves_end_at_the_stored_best_and_never_pass_the_budget(exported):
    details, dm, _ = exported
    data = dm.load(monotonic=False)
    last = data.group_by("data_id").agg(pl.col("raw_y").min(), pl.col("evaluations").max(),
                                        pl.col("evaluations").min().alias("first"))
    ov = dm.overview.join(last, on="data_id")
    np.testing.assert_array_equal(ov["raw_y"].to_numpy(), ov["best_y"].to_numpy())
    assert (ov["evaluations"] <= 200).all() and (ov["first"] == 1).all()


NO_OPTIMUM = """
name = "no_optimum"
runs = 1
seed = 4
population = 8
budget = { evaluations = 40 }
[problem]
name = "sphere"
params = { dim = 2, lower = 1.0, upper = 2.0, shift = false }
[[algorithms]]
label = "random search"
optimizer = "random_search"
"""


def test_export_without_a_known_optimum_is_a_one_line_error(tmp_path, capsys):
    # the textbook sphere on [1, 2]^2 does not contain its optimum: no f_opt, no trace
    cfg = tmp_path / "e.toml"
    cfg.write_text(NO_OPTIMUM)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--jobs", "1", "--quiet", "--no-report"]) == 0
    assert main(["export", str(out), "--format", "ioh"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "known optimum" in err
    assert not (out / "ioh").exists()


def test_labels_that_clean_up_alike_and_labels_of_two_experiments_keep_their_own_folders(tmp_path):
    import json

    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment
    from mtjo_bench.framework.ioh_export import export_ioh
    from mtjo_bench.framework.registry import get_host

    host = get_host()
    base = {"runs": 2, "seed": 3, "population": 6, "budget": {"iterations": 3},
            "problem": {"name": "sphere", "params": {"dim": 2}}}
    first = {**base, "name": "one", "algorithms": [{"label": "a/b", "optimizer": "tjo"},
                                                   {"label": "a_b", "optimizer": "random_search"}]}
    second = {**base, "name": "two", "seed": 5, "algorithms": [{"label": "a_b", "optimizer": "random_search"},
                                                                {"label": "a b", "optimizer": "tjo"}]}
    for raw in (first, second):
        run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    with ResultStore(tmp_path, create=False) as store:
        done = export_ioh(store, tmp_path / "ioh")
    assert done.runs == 8
    found = {}
    for meta in (tmp_path / "ioh").glob("*/IOHprofiler_*.json"):
        info = json.loads(meta.read_text())
        found[meta.parent.name] = (info["algorithm"]["name"], sum(len(s["runs"]) for s in info["scenarios"]))
    assert found == {"a_b": ("a/b", 2), "a_b_one": ("a_b (one)", 2), "a_b_two": ("a_b (two)", 2),
                     "a_b_2": ("a b", 2)}  # "a b" cleans up to a_b too


def test_the_exported_best_point_is_the_point_of_the_traced_value(tmp_path, host_with):
    """Under the fitness rule the final best of a problem whose fitness leaves its constraint
    out can be infeasible, while the trace holds the best feasible value: the exported point
    must be that value's own point, not the final best."""
    import json

    from conftest import small_experiment

    from mtjo_bench import Evaluation, Problem, ProblemParams, hookimpl
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment
    from mtjo_bench.framework.ioh_export import export_ioh

    class HalfPlaneSphere(Problem):
        """Sphere on [-1, 1]^2, feasible where x0 >= 0.5 (the penalty is not in the fitness)."""

        name = "half_plane_sphere"
        Params = ProblemParams

        def bounds(self, agent=0):
            return np.full(2, -1.0), np.full(2, 1.0)

        def evaluate(self, X, agent=0, team=None):
            return Evaluation((X**2).sum(axis=1), np.maximum(0.0, 0.5 - X[:, 0]), {})

        def optimum(self, agent=0):
            return 0.25

    class Plugin:
        @hookimpl
        def mtjo_register_problems(self, registry):
            registry.add(HalfPlaneSphere)

    host = host_with(Plugin())
    raw = small_experiment(runs=2, problem={"name": "half_plane_sphere"})
    run_experiment(resolve_experiment(raw, host=host), tmp_path / "out", executor=SerialExecutor(host=host))
    with ResultStore(tmp_path / "out", create=False) as store:
        export_ioh(store, tmp_path / "ioh")
        agents = [r.agents[0] for r in store.run_details().itertuples()]
    assert all(a["violation"] > 0 for a in agents)  # the final bests are infeasible: the case at issue
    runs = [r for meta in sorted((tmp_path / "ioh").rglob("*.json"))
            for r in json.loads(meta.read_text())["scenarios"][0]["runs"]]
    assert len(runs) == len(agents) > 0
    assert sorted(r["best"]["y"] for r in runs) == sorted(a["trace"][-1][1] - 0.25 for a in agents)  # f - f_opt
    for r in runs:
        x = np.asarray(r["best"]["x"])
        assert x[0] >= 0.5 and (x**2).sum() - 0.25 == r["best"]["y"]  # a feasible point, whose f - f_opt is the y
        assert not any(np.array_equal(x, a["best_x"]) for a in agents)


def test_an_unwritable_target_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    from pathlib import Path

    cfg = tmp_path / "e.toml"
    cfg.write_text(EXPERIMENT.replace("runs = 2", "runs = 1"))
    folder = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(folder), "--jobs", "1", "--quiet", "--no-report"]) == 0
    capsys.readouterr()

    def refuse(self, *a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "mkdir", refuse)  # what a read-only folder does (root ignores chmod)
    assert main(["export", str(folder), "--format", "ioh", "--to", str(tmp_path / "ioh")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the IOHprofiler files there (Permission denied)" in err, err
