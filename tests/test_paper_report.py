"""The paper reporter: published numbers load; claims are judged by stated rules on real stores."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mtjo_bench.framework import stats
from mtjo_bench.framework.archive import write_archive
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.report import build_reports
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.framework.verdicts import VERDICTS
from mtjo_bench.plugins.reporters.claims import NOT_A_CLAIM
from mtjo_bench.plugins.reporters import tables as T
from mtjo_bench.plugins.reporters.paper import PaperReport, load_published

HOST = get_host()

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"


def test_published_tables_have_consistent_shapes():
    pub = load_published()
    algs = pub["algorithms"]
    assert algs[-1] == pub["proposed"] == "MTJO" and len(algs) == 6
    assert set(pub["std_rivals"]) < set(algs)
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


def _tiny(file: str, name: str, runs: int = 3, **changes):
    path = PAPER / file
    raw = tomllib.loads(path.read_text())
    raw.update(name=name, runs=runs, population=12, **changes)
    raw["budget"] = {"evaluations": 60} if "evaluations" in raw["budget"] else {"iterations": 4}
    for a in raw["algorithms"]:
        if "budget" in a:
            a["budget"] = {"evaluations": 90}
    return resolve_experiment(raw, base_dir=path.parent, host=HOST)


# the paper_store fixture runs four small experiments and builds the whole paper report
# (about 15 s of CPU): its tests run with the long ones (`pytest -m slow`, in .ci/run);
# test_experiments_are_found_by_their_options_not_their_names builds a paper report in
# the default selection
def SLOW_FIXTURE(test):
    return pytest.mark.slow(pytest.mark.xdist_group("paper_store")(test))  # one worker builds it once


@pytest.fixture(scope="module")
def paper_store(tmp_path_factory):
    """Tiny versions of the paper's experiment files under names of their own."""
    out = tmp_path_factory.mktemp("paper")
    cmp_raw = tomllib.loads((PAPER / "comparison.toml").read_text())
    keep = [a for a in cmp_raw["algorithms"] if a["label"] in ("MTJO", "TJO", "WOA", "CMA-ES")]
    abl_problems = tomllib.loads((PAPER / "ablation.toml").read_text())["problems"]
    sens_sweep = tomllib.loads((PAPER / "sensitivity.toml").read_text())["sweeps"][0]
    sens_sweep["parameters"] = {k: v for k, v in sens_sweep["parameters"].items() if k.endswith("w_dir")}
    exps = [_tiny("comparison.toml", "cmp-iters", problems=cmp_raw["problems"][:1], algorithms=keep),
            _tiny("comparison_fe.toml", "cmp-evals", problems=cmp_raw["problems"][:1], algorithms=keep),
            _tiny("ablation.toml", "abl", runs=3, problems=abl_problems[:1]),
            _tiny("sensitivity.toml", "sens", runs=3, sweeps=[sens_sweep])]
    for exp in exps:
        run_experiment(exp, out, executor=SerialExecutor(host=HOST))
    (out / "discussion.md").write_text("First paragraph of the discussion.\n\nSecond one.")
    with ResultStore(out) as store:
        files = PaperReport(host=HOST).build(store, out)
    return out, files


@SLOW_FIXTURE
def test_rules_come_before_verdicts_and_counts_are_per_protocol(paper_store):
    out, files = paper_store
    md = (out / "report" / "report.md").read_text()
    rules = md.index("### Claims against the published results")
    counts = md.index("### Verdicts per protocol")
    first_claims = md.index("The paper's claims under")
    assert md.index("## Decision rules (fixed before the numbers)") < rules < md.index("## Headline findings")
    assert rules < counts < first_claims
    assert md.index("Under the paper's protocol (equal iterations):") < md.index("Under equal evaluations:")
    head = md.split("## Comparison with the published results")[0]
    assert "Replication, under the paper's protocol" in head and "Replication, under equal evaluations" in head
    assert "Standard-deviation claims, tallied apart (their rule does not keep its level):" in head
    assert "Second one." in md
    assert not any(p.suffix in (".html", ".svg") for p in files)  # built on request only (html=True)
    assert "2UAV-S1: the paper's Tables 5 and 6 beside this replication; the paper's protocol" in md
    assert "Ablation: the paper's Table 14 beside this replication" in md
    assert "Sensitivity: the paper's Table 15 beside this replication" in md


@SLOW_FIXTURE
def test_claims_are_one_comparison_each_with_a_verdict_of_the_rule(paper_store):
    out, _ = paper_store
    paper = pd.read_csv(out / "report" / "tables" / "paper_claims.csv")
    fe = pd.read_csv(out / "report" / "tables" / "paper_claims_equal_evaluations.csv")
    assert set(paper["verdict"]) <= set(VERDICTS) | {NOT_A_CLAIM}
    assert set(paper["counted"]) <= {"yes", "no", "apart"}
    assert (paper.loc[paper["counted"] == "no", "verdict"] == NOT_A_CLAIM).all()
    # the standard-deviation claims are judged but tallied apart; the mean claims by the permutation test
    spread = paper["claim"].str.contains("standard deviation")
    assert spread.any() and (paper.loc[spread, "counted"] == "apart").all()
    assert (paper.loc[~spread, "counted"] != "apart").all()
    means = paper[paper["claim"].str.contains("mean cost is lower")]
    assert len(means) and means["evidence"].str.contains("permutation p = ").all()
    wil = paper[paper["source"] == "Table 13"]
    assert sorted(wil["claim"]) == ["MTJO costs less than TJO (Wilcoxon)", "MTJO costs less than WOA (Wilcoxon)"]
    assert {"TJO+G costs less than TJO", "TJO+G+M costs less than TJO+G", "MTJO costs less than TJO+G+M",
            "MTJO costs less than TJO"} <= set(paper["claim"])
    assert set(paper.loc[paper["source"] == "Table 14", "case"]) == {"2UAV-S2"}
    assert sorted(paper.loc[paper["source"] == "Table 15", "claim"]) == [
        "w_dir: the default 0.18 costs less than 0.09", "w_dir: the default 0.18 costs less than 0.27"]
    assert set(fe["source"]) == {"Table 13", "Tables 5 and 6", "Tables 5 and 6 (flight time)"}
    # Holm over the family: the Wilcoxon claims of one case share m
    assert wil["evidence"].str.contains(r"\(m = 2\)").all()


@SLOW_FIXTURE
def test_the_ablation_gain_is_set_against_the_same_evaluations(paper_store):
    out, _ = paper_store
    md = (out / "report" / "report.md").read_text()
    assert "abl: where the gain comes from; the paper's protocol (equal iterations), individual_fraction = 0.1" in md
    gain = pd.read_csv(out / "report" / "tables" / "abl_gain_at_equal_evaluations.csv")
    assert set(gain["against"]) == {"TJO", "TJO (13,100 evaluations)"}
    row = gain[gain["against"] == "TJO (13,100 evaluations)"].iloc[0]
    assert row["evaluations per run (against)"] == 2 * 90  # the variant's own budget, per agent
    assert "after 60 evaluations per agent (TJO's whole budget)" in md  # 12 + 4 iterations x 12
    assert "MTJO spends" in md and "'MTJO costs less than TJO (13,100 evaluations)' is" in md
    # both sides at that count come from the histories (TJO's final total was used, scored otherwise)
    with ResultStore(out, create=False) as store:
        at = stats.best_at_evaluations(store.history_frame("abl"), 60)
    tjo = at[(at["label"] == "TJO") & (at["problem"] == "2UAV-S2")]["total"].median()
    sentence = re.search(r"2UAV-S2: [^\n]*after 60 evaluations per agent \(TJO's whole budget\) MTJO has median "
                         r"\S+ against (\S+) for TJO at the same count", md)
    assert sentence and sentence.group(1) == T.fmt(tjo)


@pytest.mark.parametrize("file", ["ablation.toml", "ablation_fe.toml", "ablation_if1.toml", "ablation_if1_fe.toml"])
def test_the_ablation_files_cross_two_terrains_and_both_settings(file):
    exp = resolve_experiment(tomllib.loads((PAPER / file).read_text()), base_dir=PAPER, host=HOST)
    assert [p.label for p in exp.problems] == ["2UAV-S2", "2UAV-B"] and exp.runs == 100
    assert exp.analysis["role"] == "ablation" and exp.analysis["base"] == "TJO"
    fraction = 1.0 if "if1" in file else 0.1
    mut = {v.label: dict(v.strategies).get("geometric_mutation") for v in exp.variants}
    assert mut["TJO+G+M"]["individual_fraction"] == mut["MTJO"]["individual_fraction"] == fraction
    opts = exp.report_options["paper"]
    assert opts["protocol"] == ("equal-evaluations" if "_fe" in file else "paper")
    assert opts["setting"] == f"individual_fraction = {fraction}"


def test_experiments_are_found_by_their_options_not_their_names(tmp_path):
    raw = tomllib.loads((PAPER / "ablation.toml").read_text())
    raw.update(name="whatever-name", runs=2, population=8, budget={"iterations": 3},
               problems=[{"label": "sea", "name": "offshore_uav",
                          "params": {"environment": "scenario1", "fleet": "two_uav"}},
                         {"label": "sphere", "name": "sphere", "params": {"dim": 3}}])
    raw["algorithms"] = raw["algorithms"][:4]
    run_experiment(resolve_experiment(raw, base_dir=PAPER, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    plain = {**raw, "name": "not-for-the-paper", "reporters": ["markdown"], "report_options": {}, "seed": 5}
    run_experiment(resolve_experiment(plain, base_dir=PAPER, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    # as in a committed replication: an archive beside the database (the report reads a rebuild
    # of the archive) and a hand-written discussion beside both, which the report includes
    write_archive(tmp_path)
    (tmp_path / "discussion.md").write_text("What the numbers say.\n\nAnd what they do not.\n")
    build_reports(tmp_path, ["paper"], host=HOST)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "### Discussion\n\nWhat the numbers say.\n\nAnd what they do not." in md
    claims = pd.read_csv(tmp_path / "report" / "tables" / "paper_claims.csv")
    assert set(claims["source"]) == {"Table 14"} and set(claims["case"]) == {"sea"} and len(claims) >= 4
    # Table 14 is of two UAVs: a problem of another fleet gets no claim, and the report says why (a six-UAV
    # instance was judged against the paper's two-UAV means, and a mapped case of another fleet crashed)
    assert ("whatever-name: sphere is a problem of 1 agent(s), the paper's Table 14 one of 2 UAVs: not set beside it, "
            "no claim judged") in md
    assert not (tmp_path / "report" / "tables" / "paper_claims_equal_evaluations.csv").exists()


def test_bad_paper_options_are_refused_before_any_run(tmp_path):
    raw = tomllib.loads((PAPER / "ablation.toml").read_text())
    raw["report_options"]["paper"]["protocol"] = "equal-iterations"
    with pytest.raises(ConfigError, match=r"report_options\.paper\.protocol"):
        resolve_experiment(raw, base_dir=PAPER, host=HOST)
    raw["report_options"]["paper"] = {"published": "no-such-paper"}
    with pytest.raises(ConfigError, match="no published file 'no-such-paper'"):
        resolve_experiment(raw, base_dir=PAPER, host=HOST)
    raw["report_options"] = {"full": {}}
    with pytest.raises(ConfigError, match="reporter 'full' is not in reporters"):
        resolve_experiment(raw, base_dir=PAPER, host=HOST)


def test_labels_sharing_a_configuration_are_analysed_once(tmp_path):
    from mtjo_bench.plugins.reporters.full import FullReport

    raw = {"name": "sens", "runs": 3, "seed": 4, "population": 10, "budget": {"iterations": 5},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}],
           "sweeps": [{"base": "TJO", "parameters": {"params.schedule": ["table1", "text"]}}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    with ResultStore(tmp_path) as store:
        FullReport(host=HOST).build(store, tmp_path)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "analysed once under the first label: TJO[params.schedule=table1] = TJO." in md
    friedman = md.split("Friedman average ranks**")[1].split("*Friedman")[0]
    assert "| TJO[params.schedule=text] |" in friedman and "table1]" not in friedman


def test_strategy_activity_is_reported(tmp_path):
    from mtjo_bench.plugins.reporters.full import FullReport, strategy_activity

    raw = {"name": "act", "runs": 2, "seed": 4, "population": 10, "budget": {"iterations": 12},
           "problem": {"name": "sphere", "params": {"dim": 4}},
           "algorithms": [{"label": "MTJO", "optimizer": "mtjo"}, {"label": "TJO", "optimizer": "tjo"}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    with ResultStore(tmp_path) as store:
        act = strategy_activity(store.run_details())
        FullReport(host=HOST).build(store, tmp_path)
    assert set(act["label"]) == {"MTJO"} and set(act["strategy"]) == {"risk_guidance", "geometric_mutation", "gqi"}
    evals = act[(act["strategy"] == "geometric_mutation") & (act["counter"] == "evaluations")]["mean"].iloc[0]
    assert evals > 0
    assert "act / sphere: what the strategies did" in (tmp_path / "report" / "report.md").read_text()


def test_stats_that_are_not_numbers_are_stored_but_not_tabulated():
    import pandas as pd

    from mtjo_bench.plugins.reporters.full import strategy_activity, strategy_efficiency

    stats = {"obl": {"evaluations": 4, "accepted": 2, "best_improved": True, "history": [1.0, 0.5],
                     "note": "hello", "nested": {"a": 1}},
             "text_only": {"evaluations": "many", "mode": "fast"}}
    details = pd.DataFrame({"status": ["ok", "ok"], "position": [0, 0], "label": ["A", "A"],
                            "agents": [[{"strategy_stats": stats}], [{"strategy_stats": stats}]]})
    act = strategy_activity(details)
    assert sorted(act["counter"]) == ["accepted", "best_improved", "evaluations"]
    assert act.set_index("counter").loc["best_improved", "mean"] == 1.0
    eff = strategy_efficiency(details)
    assert list(eff["strategy"]) == ["obl"] and eff["evaluations per run"].iloc[0] == 4.0
    assert eff["improvements per 1,000 evaluations"].iloc[0] == 250.0


def test_the_same_results_give_byte_identical_reports(tmp_path):
    from mtjo_bench.plugins.reporters.full import FullReport

    raw = {"name": "same", "runs": 2, "seed": 9, "population": 8, "budget": {"iterations": 5},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))

    def build() -> dict[str, bytes]:
        with ResultStore(tmp_path) as store:
            files = FullReport(host=HOST, html=True).build(store, tmp_path)
        return {p.name: p.read_bytes() for p in files}

    first, second = build(), build()
    assert first.keys() == second.keys() and any(k.endswith(".svg") for k in first)
    assert [k for k in first if first[k] != second[k]] == []


def test_reporters_hold_no_name_of_the_paper():
    """Algorithm, variant, case and experiment names of the paper live in the published file and
    the experiment files only, never in a reporter or in the statistics."""
    import re

    pub = load_published()
    names = set(pub["algorithms"]) | set(pub["ablation"]["variants"]) | set(pub["cases"])
    names |= {tomllib.loads(f.read_text())["name"] for f in PAPER.glob("*.toml") if "name" in tomllib.loads(f.read_text())}
    sources = sorted((ROOT / "plugins" / "reporters").glob("*.py")) + [
        ROOT / "framework" / n for n in ("stats.py", "verdicts.py", "report.py")]
    found = [f"{src.name}: {n}" for src in sources for n in sorted(names)
             if re.search(rf"(?<![\w+-]){re.escape(n)}(?![\w+-])", src.read_text(encoding="utf-8"))]
    assert found == []


def test_a_claim_on_runs_two_experiments_share_is_counted_once():
    from mtjo_bench.plugins.reporters.claims import Claim
    from mtjo_bench.plugins.reporters.paper import _once

    ev = "median 0 vs 0; signed-rank p = 1, Holm p = 1 (m = 4), A12 = 0.5 [0.5, 0.5], 10 pairs"
    same = (("g0", "g1"), ("t0", "t1"))
    claims = [Claim("paper", "f = 0.1", "S2", "G costs less than T", "Table 14", "inconclusive", ev, True, same),
              Claim("paper", "f = 1.0", "S2", "G costs less than T", "Table 14", "inconclusive", ev, True, same),
              Claim("equal", "f = 1.0", "S2", "G costs less than T", "Table 14", "inconclusive", ev, True, same),
              Claim("paper", "f = 1.0", "B", "G costs less than T", "Table 14", "inconclusive", ev, True, same),
              # the same words on other runs (every run at the optimum, say): its own evidence
              Claim("paper", "f = 2.0", "S2", "G costs less than T", "Table 14", "inconclusive", ev, True,
                    (("g9",), ("t9",))),
              Claim("paper", "f = 3.0", "S2", "G costs less than T", "Table 14", "inconclusive", ev)]  # runs unknown
    out = _once(claims)
    assert [c.counted for c in out] == [True, False, True, True, True, True]  # other protocol, case, runs: own
    assert out[1].evidence.endswith("(the same runs and numbers as under f = 0.1: counted there)")


def test_a_claim_says_how_many_runs_lost_their_partner():
    import pandas as pd

    from mtjo_bench.framework.verdicts import DecisionRule
    from mtjo_bench.plugins.reporters.claims import ExperimentPlan, _family_claims

    plan = ExperimentPlan("e", "comparison", "paper", "", {}, {}, DecisionRule(resamples=200))
    runs = list(range(12))
    totals = pd.DataFrame({"label": ["A"] * 12 + ["B"] * 9, "run": runs + runs[:9],
                           "total": [float(r) for r in runs] + [float(r) + 1 for r in runs[:9]]})
    (claim,) = _family_claims(plan, "S", [("A", "B")], totals, lambda a, b: f"{a} costs less than {b}", "T")
    assert "9 pairs (3 run(s) without a partner, e.g. a failed run, left out)" in claim.evidence
    full = totals[totals["run"] < 9]
    (claim,) = _family_claims(plan, "S", [("A", "B")], full, lambda a, b: f"{a} costs less than {b}", "T")
    assert "without a partner" not in claim.evidence


def test_mean_claims_use_the_permutation_test_and_std_claims_are_apart():
    import numpy as np

    from mtjo_bench.framework.verdicts import DecisionRule
    from mtjo_bench.plugins.reporters.claims import _mean_claim

    rule = DecisionRule(resamples=200)
    x = np.arange(1.0, 13.0)
    verdict, d, p, n = _mean_claim(x, x + 2.0, 4, rule)  # every pair 2 higher: exact p = 2 / 4096
    assert (verdict, d, n) == ("reproduced", 2.0, 12) and p == 2 / 4096
    assert _mean_claim(x + 2.0, x, 4, rule)[0] == "contradicted"
    assert _mean_claim(x, x + 2.0, 1000, rule)[0] == "inconclusive"  # p above 0.05 / 1000
    assert _mean_claim(x[:9], x[:9] + 2.0, 4, rule)[0] == "inconclusive"  # fewer than 10 pairs
    y = x + 2.0
    y[0] = np.inf  # an infinite run leaves its pair out
    assert _mean_claim(x, y, 4, rule)[3] == 11


def test_the_paper_reporter_asked_for_by_name_on_a_folder_that_does_not_name_it_says_so(tmp_path, capsys):
    from conftest import small_experiment

    run_experiment(resolve_experiment(small_experiment(runs=2), host=HOST), tmp_path,
                   executor=SerialExecutor(host=HOST))
    build_reports(tmp_path, ["paper"], host=HOST)
    report = (tmp_path / "report" / "report.md").read_text()
    assert "Comparison with the published results" in report and "Not built: no stored experiment names the " \
        "paper reporter" in report
    err = capsys.readouterr().err
    assert err.count("warning: reporter paper: no stored experiment names the paper reporter") == 1


def test_a_counter_a_strategy_never_created_in_a_run_counts_zero_there():
    import pandas as pd

    from mtjo_bench.plugins.reporters.full import strategy_activity, strategy_efficiency

    # a strategy creates a counter the first time it counts: four runs, it evaluated
    # (and accepted) only in the first, and the second agent of each run has no strategy
    def run(stats):
        return [{"strategy_stats": {"gqi": stats}}, {"strategy_stats": {}}]

    agents = [run({"triggers": 1, "evaluations": 2, "accepted": 1}), run({"triggers": 1, "identical_points": 1}),
              run({"triggers": 1, "identical_points": 1}), run({"triggers": 1, "identical_points": 1})]
    details = pd.DataFrame({"status": ["ok"] * 4, "position": [0] * 4, "label": ["Full"] * 4, "agents": agents})
    act = strategy_activity(details).set_index("counter")["mean"]
    assert act.to_dict() == {"accepted": 0.25, "evaluations": 0.5, "identical_points": 0.75, "triggers": 1.0}
    eff = strategy_efficiency(details).iloc[0]
    assert eff["runs"] == 4 and eff["evaluations per run"] == 0.5 and eff["accepted per run"] == 0.25
    assert eff["best improved per run"] == 0.0


@pytest.mark.parametrize("options, fault", [
    ({"cases": {"2UAV-S9": "sea"}}, "report_options.paper.cases: '2UAV-S9' is not a name of the published results; "
                                    "published: 2UAV-S1, 2UAV-S2, 3UAV-S1, 3UAV-S2 (did you mean '2UAV-S2'?)"),
    ({"cases": {"2UAV-S1": "see"}}, "report_options.paper.cases.2UAV-S1 = 'see': no problem labelled 'see' in this "
                                    "experiment; labels: sea (did you mean 'sea'?); map '2UAV-S1' to one of them"),
    ({"labels": {"MTJO": "NOPE"}}, "report_options.paper.labels.MTJO = 'NOPE': no algorithm labelled 'NOPE'"),
    ({"labels": {"TJO+Q": "MTJO"}}, "report_options.paper.labels: 'TJO+Q' is not a name of the published results"),
])
def test_paper_options_that_name_nothing_are_refused_before_any_run(options, fault):
    from mtjo_bench.framework.errors import ConfigError

    raw = {"name": "pl", "seed": 1, "runs": 2, "population": 10, "budget": {"iterations": 2}, "reporters": ["paper"],
           "analysis": {"role": "comparison"}, "report_options": {"paper": options},
           "problem": {"label": "sea", "name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "MTJO", "optimizer": "mtjo"}, {"label": "TJO", "optimizer": "tjo"}]}
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, source="pl.toml", host=HOST)
    assert str(info.value).startswith(f"pl.toml: {fault}"), str(info.value)
    raw["report_options"]["paper"] = {"labels": {"MTJO": "MTJO", "TJO": "TJO"}, "cases": {"2UAV-S1": "sea"}}
    resolve_experiment(raw, source="pl.toml", host=HOST)  # names that exist pass


def test_the_replication_tables_give_no_interval_of_a_mean_from_too_few_finite_runs():
    # the paper's ablation and sensitivity tables printed a "95 %" bootstrap interval from 2 runs
    from types import SimpleNamespace

    from mtjo_bench.plugins.reporters.paper import _robust_columns

    plan = SimpleNamespace(rule=SimpleNamespace(resamples=500, seed=3))
    few = np.r_[np.arange(1.0, stats.MIN_INTERVAL_N), np.inf, np.inf]  # MIN_INTERVAL_N - 1 finite runs
    cols = _robust_columns(few, plan)
    assert cols["mean 95% CI"] == "n/a" and cols["runs"] == few.size and cols["infinite runs"] == 2
    enough = np.arange(1.0, stats.MIN_INTERVAL_N + 1)
    lo, hi = (float(v) for v in re.findall(r"[-\d.]+", _robust_columns(enough, plan)["mean 95% CI"]))
    assert lo < enough.mean() < hi


def test_a_published_case_mapped_to_a_problem_of_another_fleet_is_said_not_compared(tmp_path):
    # cases = {"2UAV-S1" = "<a 4-UAV instance>"} crashed the reporter (IndexError in side_by_side);
    # a comparison whose problems match no published case judged nothing without a word
    raw = tomllib.loads((PAPER / "comparison.toml").read_text())
    raw.update(name="mapped", runs=2, population=8, budget={"iterations": 2},
               problems=[{"label": "three", "name": "offshore_uav",
                          "params": {"environment": "scenario1", "fleet": "three_uav"}}])
    raw["algorithms"] = [a for a in raw["algorithms"] if a["label"] in ("MTJO", "TJO")]
    raw["report_options"]["paper"]["cases"] = {"2UAV-S1": "three"}
    run_experiment(resolve_experiment(raw, base_dir=PAPER, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    assert build_reports(tmp_path, ["paper"], host=HOST)
    md = (tmp_path / "report" / "report.md").read_text()
    assert ("mapped: three is a problem of 3 agent(s), the paper's case 2UAV-S1 (Tables 5 and 6) one of 2 UAVs: "
            "not set beside it, no claim judged") in md
    assert not (tmp_path / "failed_reporters").exists()
    raw["report_options"]["paper"].pop("cases")
    raw.update(name="unmapped", seed=3)
    run_experiment(resolve_experiment(raw, base_dir=PAPER, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    build_reports(tmp_path, ["paper"], host=HOST)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "unmapped: no problem is one of the paper's cases (2UAV-S1, 2UAV-S2, 3UAV-S1, 3UAV-S2) or mapped to one" in md
