"""Strategies through experiment configs: hook checks, the mtjo preset, budgets, paper files."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from mtjo_bench.framework.config import load_experiment, resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.runconfig import Budget
from mtjo_bench.framework.runs import execute_run, expand_runs

HOST = get_host()

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"


def _raw(algorithms, budget=None, population=12, dim=6):
    return {
        "name": "strategies", "runs": 1, "seed": 7, "population": population,
        "budget": budget or {"iterations": 8},
        "problem": {"name": "rastrigin", "params": {"dim": dim}},
        "algorithms": algorithms,
    }


def _run_all(exp):
    out = [execute_run(s, HOST) for s in expand_runs(exp)]
    for r in out:
        assert r.status == "ok", r.error
    return out


@pytest.mark.parametrize("strategy", ["gqi", "geometric_mutation"])
def test_woa_with_framework_hook_strategies_runs(strategy):
    exp = resolve_experiment(_raw([{"label": f"WOA+{strategy}", "optimizer": "woa",
                                    "strategies": [{"name": strategy, "params": {}}]}]), host=HOST)
    assert exp.variants[0].strategies[0][0] == strategy
    (res,) = _run_all(exp)
    assert strategy in res.agents[0]["strategy_stats"]


def test_woa_with_risk_guidance_names_the_missing_hook_point():
    raw = _raw([{"label": "WOA+G", "optimizer": "woa", "strategies": [{"name": "risk_guidance"}]}])
    with pytest.raises(ConfigError) as e:
        resolve_experiment(raw, source="x.toml", host=HOST)
    msg = str(e.value)
    assert "'guidance'" in msg and "risk_guidance" in msg and "woa" in msg
    assert "algorithms[0].strategies[0]" in msg


def test_mtjo_preset_expands_and_runs():
    exp = resolve_experiment(_raw([{"label": "MTJO", "optimizer": "mtjo"}]), host=HOST)
    v = exp.variants[0]
    assert v.optimizer == "tjo" and v.preset == "mtjo"
    assert [n for n, _ in v.strategies] == ["risk_guidance", "geometric_mutation", "gqi"]
    assert v.strategies[0][1]["w_dir"] == 0.18 and v.strategies[1][1]["max_blocks"] == 2
    (res,) = _run_all(exp)
    assert set(res.agents[0]["strategy_stats"]) == {"risk_guidance", "geometric_mutation", "gqi"}


def test_user_parameters_merge_into_the_preset_by_name():
    exp = resolve_experiment(_raw([{"label": "MTJO", "optimizer": "mtjo",
                                    "strategies": [{"name": "gqi", "params": {"stall_trigger": 2}}]}]), host=HOST)
    s = dict(exp.variants[0].strategies)
    assert s["gqi"]["stall_trigger"] == 2 and s["gqi"]["late_fraction"] == 0.7
    assert list(s) == ["risk_guidance", "geometric_mutation", "gqi"]


def test_bad_strategy_parameter_is_a_config_error_naming_the_field():
    raw = _raw([{"label": "MTJO", "optimizer": "mtjo",
                 "strategies": [{"name": "risk_guidance", "params": {"fusion_max": 2.0}}]}])
    with pytest.raises(ConfigError, match=r"fusion_max.*2\.0"):
        resolve_experiment(raw, host=HOST)


@pytest.mark.parametrize("algo", [
    {"label": "MTJO", "optimizer": "mtjo"},
    {"label": "WOA+M+Q", "optimizer": "woa",
     "strategies": [{"name": "geometric_mutation", "params": {"individual_fraction": 1.0, "threshold": 0.0}},
                    {"name": "gqi", "params": {"late_fraction": 0.0, "candidates": 4}}]},
])
@pytest.mark.parametrize("budget", [137, 250])
def test_every_strategy_evaluation_is_counted_against_the_budget(algo, budget):
    exp = resolve_experiment(_raw([algo], budget={"evaluations": budget}), host=HOST)
    (res,) = _run_all(exp)
    assert res.evaluations == budget
    stats = res.agents[0]["strategy_stats"]
    assert sum(s.get("evaluations", 0) for s in stats.values()) > 0


def _small(name: str, **over):
    path = PAPER / name
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    raw = copy.deepcopy(raw)
    raw.update(runs=1, population=8, budget={"iterations": 3}, **over)
    return resolve_experiment(raw, source=str(path), base_dir=path.parent, host=HOST)


def test_ablation_file_validates_and_runs_small():
    full = load_experiment(PAPER / "ablation.toml", host=HOST)
    assert full.runs == 100 and full.budget.iterations == 100
    assert [v.label for v in full.variants] == ["TJO", "TJO+G", "TJO+G+M", "MTJO", "TJO (13,100 evaluations)"]
    assert [len(v.strategies) for v in full.variants] == [0, 1, 2, 3, 0]
    assert all(v.population == 100 for v in full.variants)
    assert [p.label for p in full.problems] == ["2UAV-S2", "2UAV-B"] and full.problems[0].name == "offshore_uav"
    assert full.variants[-1].budget == Budget(evaluations=13100)  # TJO given MTJO's evaluations
    raw = tomllib.loads((PAPER / "ablation.toml").read_text(encoding="utf-8"))
    res = _run_all(_small("ablation.toml", problems=raw["problems"][:1], algorithms=raw["algorithms"][:4]))
    assert len(res) == 4 and all(len(r.agents) == 2 for r in res)


def test_sensitivity_file_sweeps_table_15():
    full = load_experiment(PAPER / "sensitivity.toml", host=HOST)
    labels = [v.label for v in full.variants]
    assert len(labels) == 13 and labels[0] == "MTJO"
    by = {v.label: dict(v.strategies) for v in full.variants}
    assert by["MTJO[strategies.risk_guidance.w_dir=0.27]"]["risk_guidance"]["w_dir"] == 0.27
    assert by["MTJO[strategies.risk_guidance.high_risk_ratio=0.1]"]["risk_guidance"]["high_risk_ratio"] == 0.1
    assert by["MTJO[strategies.risk_guidance.fusion_max=0.05]"]["risk_guidance"]["fusion_max"] == 0.05
    scales = by["MTJO[strategies.geometric_mutation.scales=[0.04,0.08,0.18]]"]["geometric_mutation"]["scales"]
    assert scales == [0.04, 0.08, 0.18]
    # the one-at-a-time rule: everything else keeps its default
    assert by["MTJO[strategies.risk_guidance.w_dir=0.27]"]["geometric_mutation"]["scales"] == [0.02, 0.06, 0.14]
    small = _small("sensitivity.toml")
    specs = expand_runs(small)
    assert len({s.key for s in specs}) == 9  # the three default settings equal the base
    chosen = [s for s in specs if s.label in ("MTJO", "MTJO[strategies.geometric_mutation.scales=[0.01,0.03,0.08]]")]
    for s in chosen:
        r = execute_run(s, HOST)
        assert r.status == "ok", r.error


def test_mtjo_is_deterministic_per_seed():
    exp = resolve_experiment(_raw([{"label": "MTJO", "optimizer": "mtjo",
                                    "strategies": [{"name": "gqi", "params": {"late_fraction": 0.0}}]}],
                                  budget={"iterations": 12}), host=HOST)
    (spec,) = expand_runs(exp)
    a, b = execute_run(spec, HOST), execute_run(spec, HOST)
    assert a.agents[0]["best_x"] == b.agents[0]["best_x"]
    assert a.agents[0]["strategy_stats"] == b.agents[0]["strategy_stats"]
