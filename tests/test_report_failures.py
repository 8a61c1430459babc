"""The full report of experiments with labels whose runs fail, and with a reference that is
another label's configuration: nothing is dropped or replaced without the report saying so."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.optimizer import Optimizer
from mtjo_bench.framework.registry import build_host
from mtjo_bench.framework.report import build_reports

from test_experiment_store import Boom  # fails the runs whose first sampled coordinate is positive

pytestmark = pytest.mark.xdist_group("report_failures")


class Dead(Optimizer):
    """Fails every run at its first step."""

    name = "dead"

    def step(self, state, ctx):
        raise RuntimeError("fails on purpose")


class Plugin:
    @hookimpl
    def mtjo_register_optimizers(self, registry):
        registry.add(Dead)
        registry.add(Boom)


BASE = {"seed": 11, "population": 10, "budget": {"iterations": 5}, "runs": 8,
        "problems": [{"name": "sphere", "params": {"dim": 4}}]}
TJO = {"label": "TJO", "optimizer": "tjo"}
RS = {"label": "RS", "optimizer": "random_search"}
DEAD = {"label": "Dead", "optimizer": "dead"}
EXPERIMENTS = [
    {**BASE, "name": "fail", "algorithms": [RS, DEAD, {"label": "Flaky", "optimizer": "boom"}, TJO]},
    {**BASE, "name": "failref", "analysis": {"reference": "Dead"}, "algorithms": [RS, DEAD, TJO]},
    {**BASE, "name": "ablation_fail", "runs": 3, "analysis": {"role": "ablation", "base": "Dead"},
     "algorithms": [DEAD, {"label": "Dead+Q", "optimizer": "dead", "strategies": [{"name": "gqi"}]}]},
    {**BASE, "name": "sens_fail", "algorithms": [{"label": "Flaky", "optimizer": "boom"}],
     "sweeps": [{"base": "Flaky", "parameters": {"population": [8, 12]}}]},
    {**BASE, "name": "sens_dead", "runs": 2, "algorithms": [DEAD], "sweeps": [{"base": "Dead", "parameters": {"population": [8]}}]},
    {**BASE, "name": "sameref", "analysis": {"reference": "Alias"},
     "algorithms": [RS, {"label": "G", "optimizer": "tjo", "strategies": [{"name": "risk_guidance"}]},
                    {"label": "Alias", "optimizer": "tjo", "strategies": [{"name": "risk_guidance"}]}, TJO]},
]


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> tuple[Path, str]:
    host = build_host(plugins=(Plugin(),))
    out = tmp_path_factory.mktemp("failures")
    for raw in EXPERIMENTS:
        run_experiment(resolve_experiment(raw, host=host), out, executor=SerialExecutor(host=host))
    build_reports(out, ["full"], host=host)
    return out, (out / "report" / "report.md").read_text(encoding="utf-8")


def _table(folder: Path, stem: str) -> pd.DataFrame:
    return pd.read_csv(folder / "report" / "tables" / f"{stem}.csv")


def test_a_reference_with_no_finished_run_is_replaced_and_the_report_says_so(folder):
    out, md = folder
    w = _table(out, "failref_sphere_wilcoxon")
    assert set(w["reference"]) == {"RS"}
    said = "reference Dead has no finished run: compared against RS instead"
    head = md.split("## Experiment")[0]
    assert said in head.split("failref: RS against the others")[1].split("\n")[0]
    section = md.split("### failref: sphere")[1].split("### failref: Wilcoxon")[0]
    assert section.count(said) == 2  # the robust table's note and the Wilcoxon table's


def test_a_reference_that_is_another_labels_configuration_is_compared_under_that_label(folder):
    out, md = folder
    w = _table(out, "sameref_sphere_wilcoxon")
    assert set(w["reference"]) == {"G"} and set(w["other"]) == {"RS", "TJO"}
    assert "The reference Alias has the configuration of G: it is compared as G." in md
    assert "sameref: G against the others" in md.split("## Experiment")[0]


def test_an_ablation_whose_base_has_no_finished_run_builds_and_says_so(folder):
    out, md = folder
    said = "the ablation base Dead has no finished run: no improvement over it and no comparison at its evaluations"
    assert f"ablation_fail / sphere (ablation): {said}." in md.split("## Experiment")[0]
    assert "The" + said[3:] + "." in md.split("#### ablation_fail: sphere: ablation")[1]
    t = _table(out, "ablation_fail_sphere_ablation")
    assert t["Improvement over Dead (%)"].isna().all()


def test_a_label_whose_every_run_failed_stays_in_the_tables_with_its_failures(folder):
    out, md = folder
    stats_table = _table(out, "fail_sphere_agent_stats").set_index("Result")
    assert list(stats_table.columns[1:]) == ["RS", "Dead", "Flaky", "TJO"]
    failed = stats_table.loc["Failed runs"]
    assert int(failed["Dead"]) == 8 and int(failed["RS"]) == 0 and 0 < int(failed["Flaky"]) < 8
    section = md.split("### fail: sphere")[1].split("### fail: Wilcoxon")[0]
    assert "Dead: no finished run: not tested." in section
    w = _table(out, "fail_sphere_wilcoxon").set_index("other")
    assert w.at["Dead", "outcome"] == "no finished run: not tested"
    head = md.split("## Experiment")[0]
    assert "Dead: no finished run: not tested" in head.split("fail: RS against the others")[1].split("\n")[0]
    assert f"(Dead 8 of 8, Flaky {int(failed['Flaky'])} of 8)" in head
    assert "Left out: Dead (no finished run)." in section  # the Friedman table's note
    friedman = head.split("fail / sphere: the average ranks")[1].split("\n")[0]
    assert "left out: Dead (no finished run)" in friedman
    # Flaky's rank is over the runs it finished: the headline says the others were left out for everyone
    assert (f"the runs an algorithm failed are left out for every algorithm (failed: Flaky {int(failed['Flaky'])})"
            in friedman), friedman
    # failref: RS, Dead and TJO; two labels with a finished run are too few for Friedman, and it says why
    assert ("Friedman test not computed: 2 label(s) with a finished run, 3 needed; left out: Dead (no finished "
            "run).") in md.split("### failref: sphere")[1]


def test_the_sensitivity_table_counts_failed_runs_and_the_headline_ranks_them_with_the_infinite(folder):
    out, md = folder
    t = _table(out, "sens_fail_sphere_sensitivity").set_index("label")
    from mtjo_bench.framework.store import ResultStore

    with ResultStore(out, create=False) as store:
        runs = store.runs_frame("sens_fail")
    failed = runs[runs["status"] != "ok"].groupby("label")["run"].nunique()
    assert list(t.columns) == ["parameter", "setting", "mean", "std", "infinite", "failed", "base"]
    assert int(t["failed"].sum()) > 0  # boom fails the runs whose first sampled coordinate is positive
    assert {lab: int(n) for lab, n in t["failed"].items()} == {lab: int(failed.get(lab, 0)) for lab in t.index}
    head = md.split("## Experiment")[0]
    line = head.split("sens_fail / sphere (sensitivity): population: ")[1].split("\n")[0]
    assert line.startswith("fewest infinite or failed runs, then lowest mean total cost "), line
    best = t.assign(bad=t["infinite"] + t["failed"]).sort_values(["bad", "mean"], kind="stable").iloc[0]
    assert f" {best['setting']}" in line.split(";")[0], line
    # a leader whose mean leaves runs out says how many (it read as the mean of every run)
    said = f", where {int(best['bad'])} run(s) are infinite or failed and the mean is of the others"
    assert (said in line) == (best["bad"] > 0), line
    dead = head.split("sens_dead / sphere (sensitivity): population: ")[1].split("\n")[0]
    assert dead.startswith("no setting has a finite mean total cost (every run infinite or failed)"), dead
