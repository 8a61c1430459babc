"""The paper reporter: published numbers load, claims are checked against a real store."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.plugins.reporters.paper import PaperReport, claim_checks, load_published

ROOT = Path(__file__).resolve().parents[1]


def test_published_tables_have_consistent_shapes():
    pub = load_published()
    algs = pub["algorithms"]
    assert algs[-1] == "MTJO" and len(algs) == 6
    for case, t in pub["cases"].items():
        uavs = int(case[0])
        assert len(t["mean"]) == len(t["std"]) == len(t["length"]) == uavs
        assert all(len(r) == 6 for r in t["mean"] + t["std"] + t["length"]) and len(t["time"]) == 6
        assert len(t["wilcoxon"]) == 5
        # the paper's flight time is the longest best path / 60 km/h
        longest = np.max(np.asarray(t["length"]), axis=0)
        np.testing.assert_allclose(longest / 60.0, t["time"], atol=6e-4)
    assert pub["cases"]["2UAV-S1"]["mean"][0][-1] == 202.2907  # Table 5, MTJO, UAV-1
    assert pub["ablation"]["mean"] == [686.75, 524.39, 426.92, 418.37]


def _tiny(path: Path, name: str, runs=3, **changes):
    raw = tomllib.loads(path.read_text())
    raw.update(name=name, runs=runs, population=12, budget={"iterations": 4}, **changes)
    return resolve_experiment(raw, base_dir=path.parent)


def test_paper_report_checks_claims_on_a_real_store(tmp_path):
    cmp_raw = tomllib.loads((ROOT / "scenarios/paper/comparison.toml").read_text())
    cmp = _tiny(ROOT / "scenarios/paper/comparison.toml", "paper-comparison",
                problems=cmp_raw["problems"][:1], algorithms=[a for a in cmp_raw["algorithms"] if a["label"] in ("MTJO", "TJO", "WOA")])
    abl = _tiny(ROOT / "scenarios/paper/ablation.toml", "paper_ablation", runs=2)
    for exp in (cmp, abl):
        run_experiment(exp, tmp_path)
    (tmp_path / "discussion.md").write_text("First paragraph of the discussion.\n\nSecond one.")
    with ResultStore(tmp_path) as store:
        claims = claim_checks(store.runs_frame(), store.run_details(), load_published())
        files = PaperReport().build(store, tmp_path)
    kinds = {c.claim for c in claims}
    assert "MTJO has the lowest mean cost for every UAV" in kinds
    assert any(c.claim.startswith("Each added strategy") for c in claims)
    assert all(c.verdict in ("reproduced", "not reproduced", "no data") for c in claims)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "## Comparison with the published results" in md
    assert "2UAV-S1: the paper's Tables 5 and 6 beside this replication" in md
    assert "Ablation: the paper's Table 14 beside this replication" in md
    assert "Second one." in md and "claim checks of the paper reproduced" in md
    assert any(p.name == "report.html" for p in files)


def test_labels_sharing_a_configuration_are_analysed_once(tmp_path):
    from mtjo_bench.plugins.reporters.full import FullReport

    raw = {"name": "sens", "runs": 3, "seed": 4, "population": 10, "budget": {"iterations": 5},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}],
           "sweeps": [{"base": "TJO", "parameters": {"params.schedule": ["table1", "text"]}}]}
    run_experiment(resolve_experiment(raw), tmp_path)
    with ResultStore(tmp_path) as store:
        FullReport().build(store, tmp_path)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "analysed once under the first label: TJO[params.schedule=table1] = TJO." in md
    friedman = md.split("Friedman average ranks**")[1].split("*Friedman")[0]
    assert "| TJO[params.schedule=text] |" in friedman and "table1]" not in friedman


def test_strategy_activity_is_reported(tmp_path):
    from mtjo_bench.plugins.reporters.full import FullReport, strategy_activity

    raw = {"name": "act", "runs": 2, "seed": 4, "population": 10, "budget": {"iterations": 12},
           "problem": {"name": "sphere", "params": {"dim": 4}},
           "algorithms": [{"label": "MTJO", "optimizer": "mtjo"}, {"label": "TJO", "optimizer": "tjo"}]}
    run_experiment(resolve_experiment(raw), tmp_path)
    with ResultStore(tmp_path) as store:
        act = strategy_activity(store.run_details())
        FullReport().build(store, tmp_path)
    assert set(act["label"]) == {"MTJO"} and set(act["strategy"]) == {"risk_guidance", "geometric_mutation", "gqi"}
    evals = act[(act["strategy"] == "geometric_mutation") & (act["counter"] == "evaluations")]["mean"].iloc[0]
    assert evals > 0
    assert "act / sphere: what the strategies did" in (tmp_path / "report" / "report.md").read_text()


def test_the_same_results_give_byte_identical_reports(tmp_path):
    from mtjo_bench.plugins.reporters.full import FullReport

    raw = {"name": "same", "runs": 2, "seed": 9, "population": 8, "budget": {"iterations": 5},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}]}
    run_experiment(resolve_experiment(raw), tmp_path)

    def build() -> dict[str, bytes]:
        with ResultStore(tmp_path) as store:
            files = FullReport().build(store, tmp_path)
        return {p.name: p.read_bytes() for p in files}

    first, second = build(), build()
    assert first.keys() == second.keys() and any(k.endswith(".svg") for k in first)
    assert [k for k in first if first[k] != second[k]] == []
