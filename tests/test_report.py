"""The ``full`` reporter on short real experiments, and its HTML in headless Chromium."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mtjo_bench.framework import stats
from mtjo_bench.framework.cli import main
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.report import build_reports
from mtjo_bench.framework.runconfig import AlgorithmConfig
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.plugins.reporters.full import FullReport, ablation_plan

# the module's tests share one folder fixture: one worker builds it (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("report_folder")

HOST = get_host()

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
BASE = {"seed": 11, "population": 10, "budget": {"iterations": 6}}


def _strats(*names: str) -> list[dict]:
    return [{"name": n} for n in names]


EXPERIMENTS = [
    {**BASE, "name": "compare", "runs": 4,
     "problems": [{"name": "sphere", "params": {"dim": 4}}, {"name": "rastrigin", "params": {"dim": 4}}],
     "algorithms": [{"label": "MTJO", "optimizer": "tjo", "strategies": _strats("risk_guidance", "geometric_mutation", "gqi")},
                    {"label": "TJO", "optimizer": "tjo"},
                    {"label": "RS", "optimizer": "random_search"}]},
    {**BASE, "name": "ablation_sphere", "runs": 3, "problems": [{"name": "sphere", "params": {"dim": 4}}],
     "analysis": {"role": "ablation", "reference": "MTJO"},
     "algorithms": [{"label": "TJO", "optimizer": "tjo"},
                    {"label": "TJO+G", "optimizer": "tjo", "strategies": _strats("risk_guidance")},
                    {"label": "TJO+G+M", "optimizer": "tjo", "strategies": _strats("risk_guidance", "geometric_mutation")},
                    {"label": "MTJO", "optimizer": "tjo", "strategies": _strats("risk_guidance", "geometric_mutation", "gqi")}]},
    {**BASE, "name": "sensitivity", "runs": 3, "problems": [{"name": "sphere", "params": {"dim": 4}}],
     "algorithms": [{"label": "TJO", "optimizer": "tjo"}],
     "sweeps": [{"base": "TJO", "parameters": {"params.adjust_threshold": [0.3, 0.5]}}]},
]


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report")
    for raw in EXPERIMENTS:
        run_experiment(resolve_experiment(raw, host=HOST), out, executor=SerialExecutor(host=HOST))
    build_reports(out, ["full", "markdown"], host=HOST)  # PNG only: the HTML page and SVG twins are the slow tests'
    return out


@pytest.fixture(scope="module")
def small_folder(tmp_path_factory) -> Path:
    """Two small experiments with a built full report: for the tests that rebuild a copy of it
    (a rebuild of ``folder`` costs ten seconds)."""
    out = tmp_path_factory.mktemp("small_report")
    for name in ("first", "second"):
        raw = {**BASE, "name": name, "runs": 2, "problems": [{"name": "sphere", "params": {"dim": 2}}],
               "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}]}
        run_experiment(resolve_experiment(raw, host=HOST), out, executor=SerialExecutor(host=HOST))
    build_reports(out, ["full"], host=HOST)
    return out


def test_full_report_files_and_sections(folder):
    root = folder / "report"
    md = (root / "report.md").read_text(encoding="utf-8")
    # the rule every verdict follows, with each experiment's alpha, comes before any number
    assert md.startswith("# Benchmark report\n\n## Decision rules (fixed before the numbers)\n\nCosts are")
    rules = md[:md.index("## Headline findings")]
    alphas = {exp: ResultStore(folder, create=False).experiment_config(exp).get("analysis", {}).get("alpha", 0.05)
              for exp in ("compare", "ablation_sphere", "sensitivity")}
    assert "; ".join(f"{e} {a:g}" for e, a in alphas.items()) in rules and not re.search(r"\| [0-9]", rules)
    for heading in ("## Experiment compare", "### compare: sphere", "### compare: rastrigin",
                    "#### ablation_sphere: sphere: ablation", "#### sensitivity: sphere: parameter sensitivity"):
        assert heading in md
    assert "ablation" not in md.split("## Experiment compare")[1].split("## Experiment ablation_sphere")[0].lower().replace(
        "ablation_sphere", "")  # the comparison experiment is not treated as an ablation
    for link in re.findall(r"\]\((figures/[^)]+)\)", md):
        assert (root / link).is_file(), link
    pngs = sorted(p.stem for p in (root / "figures").glob("*.png"))
    assert not list((root / "figures").glob("*.svg")) and not (root / "report.html").exists()  # on request only
    for kind in ("boxplot", "convergence_iteration", "convergence_evaluations", "ranks"):
        assert f"compare_sphere_{kind}" in pngs
    assert "ablation_sphere_sphere_ablation" in pngs and "sensitivity_sphere_sensitivity" in pngs
    for stem in ("compare_wilcoxon_p", "compare_sphere_agent_stats", "ablation_sphere_sphere_ablation",
                 "sensitivity_sphere_sensitivity", "compare_sphere_friedman"):
        for ext in ("csv", "md", "tex"):
            assert (root / "tables" / f"{stem}.{ext}").is_file()
    assert (folder / "summary.md").is_file()  # the markdown reporter still works


def test_headlines_come_from_the_statistics(folder):
    md = (folder / "report" / "report.md").read_text(encoding="utf-8")
    head = md.split("## Experiment")[0]
    assert "compare: fewest infinite or failed runs, then lowest mean total cost" in head
    assert "MTJO against the others (Wilcoxon, Holm-corrected, 2 problem(s))" in head  # default reference
    # 4 runs: the Friedman p is a permutation p, and the headline says so
    assert re.search(r"compare / sphere: the average ranks (differ|do not differ significantly) \(Friedman p = "
                     r"\S+ over 4 runs \(p by 20,000 within-run permutations: the chi-square approximation is poor "
                     r"with fewer than 10 runs\)", head), head
    with ResultStore(folder, create=False) as s:
        runs = s.runs_frame("compare")
    sphere = runs[(runs["problem"] == "sphere") & (runs["status"] == "ok")]
    means = sphere.groupby("label")["fitness"].mean()
    assert re.search(rf"{re.escape(means.idxmin())} in \d of 2 \([^)]*sphere", head)


def test_friedman_over_several_problems_says_how_many_could_differ_by_chance(folder):
    head = (folder / "report" / "report.md").read_text(encoding="utf-8").split("## Experiment")[0]
    assert ("compare: 2 Friedman tests, one per problem, each at alpha = 0.05: over the 2 problems, up to about 0.1 "
            "of them could show a difference by chance.") in head
    assert "ablation_sphere: 1 Friedman tests" not in head and "ablation_sphere: 2 Friedman" not in head


def test_the_mean_headline_names_no_winner_where_rows_tie_and_counts_failures_as_infinite():
    rep = FullReport(host=HOST)
    rep.headlines = []
    summary = pd.DataFrame({
        "problem": ["flat", "flat", "needle", "needle"], "label": ["A", "B", "A", "B"],
        "mean": [1.0, 1.0, 5.0, 2.0], "infinite": [0, 0, 1, 0], "failed": [0, 0, 0, 9],
        "runs": [9, 9, 8, 0], "feasible": [9, 9, 8, 0]})
    rep._best_mean_headline("e", summary)
    (line,) = rep.headlines
    # flat: every row alike; needle: B's 9 failed runs weigh more than A's one infinite run
    assert line.endswith("A in 1 of 2 (needle); tied in 1 of 2 (flat: A, B).") and "not a test" in line, line
    assert line.startswith("e: fewest infinite or failed runs, then lowest mean total cost")
    # means that differ in the tenth digit print alike (18.0718): a tie, not a leader the tables cannot show
    rep.headlines = []
    close = pd.DataFrame({"problem": ["p", "p", "p"], "label": ["A", "B", "C"],
                          "mean": [18.0718030994991, 18.0718031001196, 18.0718030994991 + 1e-9],
                          "infinite": [0, 0, 0], "failed": [0, 0, 0], "runs": [5, 5, 5], "feasible": [5, 5, 5]})
    rep._best_mean_headline("e", close)
    assert rep.headlines[0].endswith("tied in 1 of 1 (p: A, B, C)."), rep.headlines


def test_settings_whose_means_print_alike_lead_together():
    from mtjo_bench.plugins.reporters.full import _leaders

    g = pd.DataFrame({"bad": [0, 0, 0, 1], "m": [1.313530014, 1.313530054, 1.313530093, 1.0]})
    assert _leaders(g, "bad", "m") == 3  # the fourth prints lower but has an infinite run
    assert _leaders(g.assign(m=[1.3135, 1.3136, 1.3137, 1.0]), "bad", "m") == 1


def test_a_problem_no_run_solved_feasibly_is_said_under_the_mean_headline():
    # every run infeasible under comparison = fitness: the lowest mean was named as if it were a solution
    rep = FullReport(host=HOST)
    rep.headlines = []
    summary = pd.DataFrame({
        "problem": ["sea", "sea", "sphere", "sphere", "lost", "lost"], "label": ["A", "B"] * 3,
        "mean": [40.0, 30.0, 1.0, 2.0, np.nan, np.nan], "infinite": [0, 0, 0, 0, 0, 0],
        "failed": [0, 0, 0, 0, 3, 3], "runs": [3, 3, 3, 3, 0, 0], "feasible": [0, 0, 3, 0, 0, 0]})
    rep._best_mean_headline("e", summary)
    assert rep.headlines[1] == ("e: no run of any algorithm found a feasible solution on 1 of 3 problems (sea): "
                                "the costs compared there include penalties, and the lowest is infeasible.")
    rep.headlines = []  # under feasibility first those totals are infinite: there is no lowest
    rep._best_mean_headline("e", summary.assign(mean=[np.nan, np.nan, 1.0, 2.0, np.nan, np.nan]),
                            feasibility_first=True)
    assert rep.headlines[1].endswith("(sea): every total there is infinite under the experiment's rule, so nothing "
                                     "is ranked by cost.")


def test_a_leader_by_mean_with_fewer_feasible_runs_is_said_so_under_the_fitness_rule():
    # a penalised mean named TJO (1 of 6 feasible) ahead of PSO (2 of 6) without a word on feasibility
    rep = FullReport(host=HOST)
    rep.headlines = []
    summary = pd.DataFrame({"problem": ["sea"] * 3, "label": ["PSO", "TJO", "RS"], "mean": [1158.0, 1120.0, 1515.0],
                            "infinite": [0, 0, 0], "failed": [0, 0, 0], "runs": [6, 6, 6], "feasible": [2, 1, 0]})
    rep._best_mean_headline("e", summary)
    assert rep.headlines[0].endswith("TJO in 1 of 1 (sea).")
    assert rep.headlines[1] == ("e: the comparison rule ranks an infeasible run by its penalised cost, and the leader "
                                "by mean has fewer feasible runs than another algorithm in 1 of 1: sea: TJO has 1 "
                                "feasible run(s) of 6, PSO 2 of 6.")
    rep.headlines = []  # under feasibility first the means are of feasible runs only: nothing to add
    rep._best_mean_headline("e", summary, feasibility_first=True)
    assert len(rep.headlines) == 1
    rep.headlines = []  # every run feasible (an interrupted experiment: 3 of 3 against 5 of 5): nothing to say
    rep._best_mean_headline("e", summary.assign(runs=[5, 3, 6], feasible=[5, 3, 0]))
    assert len(rep.headlines) == 1, rep.headlines


def test_a_problem_whose_every_run_is_unscorable_is_not_said_to_hold_penalties():
    rep = FullReport(host=HOST)
    rep.headlines = []
    summary = pd.DataFrame({"problem": ["void", "void"], "label": ["A", "B"], "mean": [np.nan, np.nan],
                            "infinite": [4, 4], "failed": [0, 0], "runs": [0, 0], "feasible": [0, 0]})
    rep._best_mean_headline("e", summary)
    assert rep.headlines[1] == ("e: no run of any algorithm found a feasible solution on 1 of 1 problem (void): "
                                "every total there is infinite (the problem could not score any run), so nothing "
                                "is ranked by cost."), rep.headlines


def test_one_algorithm_gets_a_headline_saying_there_is_nothing_to_compare():
    rep = FullReport(host=HOST)
    rep.headlines = []
    rep._best_mean_headline("e", pd.DataFrame({"problem": ["p"], "label": ["Solo"], "mean": [1.0], "infinite": [0],
                                               "failed": [0], "runs": [3], "feasible": [3]}))
    assert rep.headlines == ["e: one algorithm (Solo): nothing to compare; its results are in the tables below."]


def test_ablation_table_values(folder):
    t = pd.read_csv(folder / "report" / "tables" / "ablation_sphere_sphere_ablation.csv")
    assert list(t["Variant"]) == ["TJO", "TJO+G", "TJO+G+M", "MTJO"]
    assert list(t["risk_guidance"]) == ["no", "yes", "yes", "yes"] and list(t["gqi"]) == ["no", "no", "no", "yes"]
    with ResultStore(folder, create=False) as s:
        runs = s.runs_frame("ablation_sphere")
    m = runs.groupby("label")["fitness"].mean()
    row = t.set_index("Variant")
    assert row.at["TJO+G", "Mean"] == pytest.approx(m["TJO+G"])
    assert row.at["MTJO", "Improvement over TJO (%)"] == pytest.approx(100 * (m["TJO"] - m["MTJO"]) / m["TJO"])


def test_sensitivity_table_marks_the_base(folder):
    t = pd.read_csv(folder / "report" / "tables" / "sensitivity_sphere_sensitivity.csv")
    assert list(t["setting"].astype(str)) == ["0.3", "0.5"]
    assert list(t["base"]) == [False, True]  # 0.5 is TJO's default adjust_threshold


@pytest.mark.parametrize("mode", ["one_at_a_time", "grid"])
def test_the_base_setting_is_in_the_table_when_no_swept_value_equals_it(tmp_path, mode):
    raw = {**BASE, "name": "sens2", "runs": 2, "problems": [{"name": "sphere", "params": {"dim": 3}}],
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}],
           "sweeps": [{"base": "TJO", "mode": mode,
                       "parameters": {"params.adjust_threshold": [0.2, 0.8], "population": [10, 14]}}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    build_reports(tmp_path, ["full"], host=HOST)
    t = pd.read_csv(tmp_path / "report" / "tables" / "sens2_sphere_sensitivity.csv", dtype={"setting": str})
    rows = list(zip(t["parameter"], t["setting"], t["label"], t["base"]))
    if mode == "one_at_a_time":  # TJO's default 0.5 between the swept 0.2 and 0.8; population 10 swept
        assert rows == [("params.adjust_threshold", "0.2", "TJO[params.adjust_threshold=0.2]", False),
                        ("params.adjust_threshold", "0.5", "TJO", True),
                        ("params.adjust_threshold", "0.8", "TJO[params.adjust_threshold=0.8]", False),
                        ("population", "10", "TJO[population=10]", True),
                        ("population", "14", "TJO[population=14]", False)]
    else:  # no combination is the base: the base itself, after the four
        assert len(rows) == 5 and rows[-1] == ("grid: params.adjust_threshold, population",
                                               "params.adjust_threshold=0.5,population=10", "TJO", True)
        assert not any(r[3] for r in rows[:4])
    base = t[t["base"]]
    with ResultStore(tmp_path, create=False) as store:
        totals = store.runs_frame().query("label == 'TJO'").groupby("run")["fitness"].sum()
    assert base["mean"].iloc[0] == pytest.approx(totals.mean())


def test_a_grid_setting_equal_to_a_base_that_was_not_run_is_marked_base(tmp_path):
    raw = {**BASE, "name": "sens3", "runs": 2, "problems": [{"name": "sphere", "params": {"dim": 3}}],
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}],
           "sweeps": [{"base": "TJO", "mode": "grid", "keep_base": False,
                       "parameters": {"params.adjust_threshold": [0.5, 0.8], "population": [10, 14]}}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    build_reports(tmp_path, ["full"], host=HOST)
    t = pd.read_csv(tmp_path / "report" / "tables" / "sens3_sphere_sensitivity.csv", dtype={"setting": str})
    assert "TJO" not in set(t["label"]) and len(t) == 4  # the base itself was not run
    # TJO's default adjust_threshold is 0.5, and its population the experiment's 10
    assert list(t.loc[t["base"], "label"]) == ["TJO[params.adjust_threshold=0.5,population=10]"]


def test_ablation_plan_takes_the_declared_base_else_the_fewest_strategies():
    def cfg(opt, *names):
        return AlgorithmConfig(optimizer=opt, params={}, strategies=tuple((n, {}) for n in names), population=10)
    nested = {"A": cfg("tjo"), "B": cfg("tjo", "g"), "C": cfg("tjo", "g", "m")}
    assert ablation_plan(nested) == ("A", {"A": (), "B": ("g",), "C": ("g", "m")}, ["g", "m"])
    assert ablation_plan(nested, "B")[0] == "B"


def test_only_a_declared_ablation_gets_the_ablation_section(folder):
    md = (folder / "report" / "report.md").read_text(encoding="utf-8")
    # "compare" has nested strategy sets of one optimizer too, but its role is the default comparison
    assert "compare: sphere: ablation" not in md
    assert "ablation_sphere / sphere: every variant at TJO's evaluations" in md
    eff = pd.read_csv(folder / "report" / "tables" / "ablation_sphere_sphere_strategy_efficiency.csv")
    assert set(eff["strategy"]) == {"geometric_mutation", "gqi"}
    assert (eff["evaluations per run"] > 0).all()


def test_reference_comes_from_the_experiment_file(tmp_path):
    raw = {**EXPERIMENTS[0], "runs": 2, "problems": EXPERIMENTS[0]["problems"][:1], "analysis": {"reference": "RS"}}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    with ResultStore(tmp_path, create=False) as s:
        FullReport(host=HOST).build(s, tmp_path)
    t = pd.read_csv(tmp_path / "report" / "tables" / "compare_sphere_wilcoxon.csv")
    assert set(t["reference"]) == {"RS"} and set(t["other"]) == {"MTJO", "TJO"}
    r = pd.read_csv(tmp_path / "report" / "tables" / "compare_sphere_robust.csv")
    assert list(r["algorithm"]) == ["MTJO", "TJO", "RS"] and r["pairs"].isna().tolist() == [False, False, True]


@pytest.mark.slow  # builds the full report three times, SVG twins included
def test_cli_report_full_writes_html_and_svg_only_when_asked(small_folder, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(small_folder, copy)
    assert main(["report", str(copy), "--reporter", "full"]) == 0
    assert "report.html" not in capsys.readouterr().out
    root = copy / "report"
    assert not (root / "report.html").exists(), "the HTML of an earlier build must not outlive it"
    assert not list((root / "figures").glob("*.svg")) and list((root / "figures").glob("*.png"))
    assert "[SVG]" not in (root / "report.md").read_text(encoding="utf-8")
    assert main(["report", str(copy), "--reporter", "full", "--html"]) == 0
    assert "report.html" in capsys.readouterr().out
    pngs = sorted(p.stem for p in (root / "figures").glob("*.png"))
    assert pngs == sorted(p.stem for p in (root / "figures").glob("*.svg"))
    assert "[SVG](figures/" in (root / "report.md").read_text(encoding="utf-8")


def test_offshore_report_has_path_section(tmp_path):
    raw = {**BASE, "name": "offshore", "runs": 2,
           "problem": {"label": "2UAV-S1", "name": "offshore_uav",
                       "params": {"environment": "env/scenario1.toml", "fleet": "fleet/two_uav.toml"}},
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}]}
    summary = run_experiment(resolve_experiment(raw, base_dir=SCENARIOS, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    assert summary.failed == 0
    build_reports(tmp_path, ["full"], host=HOST)
    figs = {p.stem for p in (tmp_path / "report" / "figures").glob("*.png")}
    for kind in ("environment", "paths_3d", "paths_top", "distance"):
        assert f"offshore_2uav_s1_{kind}" in figs
    t = pd.read_csv(tmp_path / "report" / "tables" / "offshore_2uav_s1_paths.csv")
    assert list(t["Result"]) == ["Path length (km)", "Flight time (h)"] * 2
    with ResultStore(tmp_path, create=False) as s:
        d = s.run_details()
    lengths = {u["length"] for s_ in d["summary"] for u in s_["uavs"]}
    assert set(t.loc[t["Result"] == "Path length (km)", "TJO"]) <= lengths
    # a label without a feasible run is drawn with an infeasible run, and the caption and table say so
    # (with 6 iterations neither finds one; the test reads that from the store, not from this comment)
    with ResultStore(tmp_path, create=False) as s:
        totals = stats.run_totals(s.runs_frame())
    none = [lab for lab in ("TJO", "RS") if not totals.loc[totals["label"] == lab, "feasible"].any()]
    assert none, "the test needs a label without a feasible run"
    md = (tmp_path / "report" / "report.md").read_text()
    caption = f"{', '.join(none)}: no feasible run; a panel marked (infeasible) shows that algorithm's best"
    assert md.count(caption) == 3 * 2  # 3-D, top view, distance: image alt text and caption
    note = md[md.index("path length and synchronized flight time"):]
    assert "stored by an older build" not in note  # runs of this build carry the between-samples check
    assert all(f"{lab}: no feasible run; its best run (lowest total; where every total is infinite, least violation) violates a constraint." in note for lab in none)


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.mark.chromium
@pytest.mark.slow  # the HTML page with its SVG twins, then a browser
def test_html_renders_in_headless_chromium(folder, tmp_path):
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium binary on PATH (install Debian's `chromium` package)")
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    build_reports(copy, ["full", "markdown"], host=HOST, html=True)
    page = copy / "report" / "report.html"
    text = page.read_text(encoding="utf-8")
    assert "http://" not in text and "https://" not in text  # self-contained
    n_img = text.count("<img ")
    assert n_img == len(list((copy / "report" / "figures").glob("*.png")))
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--dump-dom", page.as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, check=True).stdout  # timeout: hang guard only
    m = re.search(r'id="figure-check"[^>]*data-broken="(\d+)"[^>]*data-loaded="(\d+)"', dom)
    assert m, "the page's image check did not run"
    assert (int(m.group(1)), int(m.group(2))) == (0, n_img)
    assert dom.count("<table>") >= 10 and 'id="table-compare_wilcoxon_p"' in dom


def test_an_interrupted_report_leaves_the_previous_one_whole(small_folder, tmp_path, monkeypatch):
    # the figures were deleted before the new ones were drawn: a Ctrl-C left report.md linking
    # figures that were gone (1 PNG of 11 in a user's trial)
    copy = tmp_path / "copy"
    shutil.copytree(small_folder, copy)
    root = copy / "report"
    before = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    calls = []

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # the first experiment's figures are queued by now
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    original = FullReport._experiment
    monkeypatch.setattr(FullReport, "_experiment", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build_reports(copy, ["full"], host=HOST)
    after = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert after == before and len(calls) == 2
    assert not (copy / ".report.partial").exists()
    monkeypatch.setattr(FullReport, "_experiment", original)
    build_reports(copy, ["full"], host=HOST)  # a whole build replaces it, stale files dropped
    md = (root / "report.md").read_text(encoding="utf-8")
    linked = set(re.findall(r"\]\((figures/[^)]+\.png)\)", md))
    assert linked and all((root / f).is_file() for f in linked)
    assert {f"figures/{p.name}" for p in (root / "figures").glob("*.png")} == linked


def test_a_grid_whose_file_lists_its_parameters_out_of_alphabetical_order_keeps_its_rows(tmp_path):
    # the store keeps the configuration with its keys sorted: the grid's labels follow the file
    raw = {**BASE, "name": "grid_order", "runs": 2, "problems": [{"name": "sphere", "params": {"dim": 3}}],
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}],
           "sweeps": [{"base": "TJO", "mode": "grid",
                       "parameters": {"population": [10, 14], "params.adjust_threshold": [0.2, 0.8]}}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    build_reports(tmp_path, ["full"], host=HOST)
    t = pd.read_csv(tmp_path / "report" / "tables" / "grid_order_sphere_sensitivity.csv", dtype={"setting": str})
    assert set(t["parameter"]) == {"grid: population, params.adjust_threshold"}
    assert list(t["label"]) == ["TJO[population=10,params.adjust_threshold=0.2]",
                                "TJO[population=10,params.adjust_threshold=0.8]",
                                "TJO[population=14,params.adjust_threshold=0.2]",
                                "TJO[population=14,params.adjust_threshold=0.8]", "TJO"]
    assert list(t["base"]) == [False] * 4 + [True]  # TJO's default adjust_threshold 0.5 is not swept
    md = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "grid_order: sphere: parameter sensitivity" in md
    assert "grid_order / sphere (sensitivity): grid: population, params.adjust_threshold: " in md


def test_a_grid_and_a_one_at_a_time_sweep_of_one_base_keep_their_own_rows():
    # each sweep's rows are the variants it made: the grid's group held the one-at-a-time
    # variants too, and the one-at-a-time groups read grid labels ("1.0,params.c2=1.0")
    from mtjo_bench.plugins.reporters.full import sensitivity_rows

    raw = {"sweeps": [{"base": "P", "parameters": {"params.c1": [1.0, 2.0], "params.c2": [1.0]}},
                      {"base": "P", "mode": "grid", "parameters": {"params.c1": [1.0, 2.0], "params.c2": [1.0, 2.0]}}]}
    labels = ["P", "P[params.c1=1.0]", "P[params.c1=2.0]", "P[params.c2=1.0]", "P[params.c1=1.0,params.c2=1.0]",
              "P[params.c1=1.0,params.c2=2.0]", "P[params.c1=2.0,params.c2=1.0]", "P[params.c1=2.0,params.c2=2.0]"]
    totals = pd.DataFrame({"label": [lab for lab in labels for _ in range(2)],
                           "total": np.arange(2 * len(labels), dtype=float)})
    rows = sensitivity_rows(raw, totals, {lab: lab for lab in labels})
    groups = {p: list(g["setting"]) for p, g in rows.groupby("parameter", sort=False)}
    assert groups == {"params.c1": ["1.0", "2.0"], "params.c2": ["1.0"],
                      "grid: params.c1, params.c2": ["params.c1=1.0,params.c2=1.0", "params.c1=1.0,params.c2=2.0",
                                                     "params.c1=2.0,params.c2=1.0", "params.c1=2.0,params.c2=2.0"]}
    assert rows.loc[rows["label"] == "P[params.c2=1.0]", "mean"].tolist() == [6.5]


def test_the_distance_figure_says_when_its_time_axis_is_nominal():
    # the path table said n/a for a run whose arrival windows do not intersect, the figure
    # plotted its distances against a time axis with no word
    from types import SimpleNamespace

    rep = FullReport(host=HOST)
    rep._stem = lambda *parts: "_".join(parts)
    captions = []
    rep._fig = lambda doc, stem, caption, *args: captions.append(caption)
    rep._tab = lambda doc, table: None
    pdata = SimpleNamespace(environment=None, fleet=None, paths={}, limits={}, infeasible=[],
                            distances={"A": {}, "B": {}},
                            summaries={lab: {"names": ["u1", "u2"], "lengths": [1.0, 2.0], "arrival_time": 0.5,
                                             "windows_intersect": lab == "A"} for lab in "AB"})
    rep._paths(None, "e", "p", pdata)
    (distance,) = [c for c in captions if "inter-UAV distance" in c]
    assert distance.endswith("; B: no synchronized arrival (the arrival windows do not intersect), so the time "
                             "axis is nominal: sample k at k / (M - 1) of the compromise arrival time")
    pdata.summaries["B"]["windows_intersect"] = True
    captions.clear()
    rep._paths(None, "e", "p", pdata)
    assert [c for c in captions if "inter-UAV distance" in c][0].endswith("with its limits")


def test_a_report_whose_move_into_place_fails_keeps_every_file_the_old_one_links(small_folder, tmp_path, monkeypatch):
    # the old figures were deleted before the new ones were moved in: a move that failed
    # (a figures folder on another file system) left report.md linking nothing
    import mtjo_bench.plugins.reporters.full as full

    copy = tmp_path / "copy"
    shutil.copytree(small_folder, copy)
    root = copy / "report"
    (root / "figures" / "notes.txt").write_text("mine")  # not the reporter's: never touched
    real, calls = shutil.move, []

    def failing(src, dst):
        calls.append(src)
        if len(calls) == 3:
            raise OSError(18, "Invalid cross-device link")
        return real(src, dst)

    monkeypatch.setattr(full.shutil, "move", failing)
    with pytest.raises(OSError, match="cross-device"):
        build_reports(copy, ["full"], host=HOST)
    md = (root / "report.md").read_text(encoding="utf-8")
    linked = set(re.findall(r"\]\((figures/[^)]+\.png)\)", md))
    assert linked and all((root / f).is_file() for f in linked)
    assert (root / "figures" / "notes.txt").read_text() == "mine" and not (copy / ".report.partial").exists()


def test_the_ablation_headline_says_the_same_mean_rather_than_zero_percent_lower():
    from mtjo_bench.plugins.reporters.full import _change

    assert _change(0.0) == "the same mean; " and _change(-0.0) == "the same mean; "
    assert _change(12.34) == "12.3400 % lower mean; " and _change(-2.5) == "2.5000 % higher mean; "


def test_a_reporter_the_experiment_names_but_no_plugin_provides_fails_alone(tmp_path):
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.registry import build_host
    from mtjo_bench.framework.report import Reporter

    class Extra(Reporter):
        name = "extra_reporter"

        def build(self, store, out_dir):
            return []

    class Plugin:
        @hookimpl
        def mtjo_register_reporters(self, registry):
            registry.add(Extra)

    with_extra = build_host(plugins=[Plugin()])
    raw = {**BASE, "name": "gone", "runs": 2, "problem": {"name": "sphere", "params": {"dim": 3}},
           "reporters": ["markdown", "extra_reporter"], "algorithms": [{"label": "RS", "optimizer": "random_search"}]}
    run_experiment(resolve_experiment(raw, host=with_extra), tmp_path, executor=SerialExecutor(host=with_extra))
    failures = []  # the plugin is uninstalled: the experiment's other reporter is still built
    written = build_reports(tmp_path, host=HOST, on_failure=failures.append)
    assert (tmp_path / "summary.md") in written
    (f,) = failures
    assert f.name == "extra_reporter" and f.message.startswith("reporter 'extra_reporter' failed: unknown reporter")
    assert "experiment 'gone' names it and no installed plugin provides it" in f.message, f.message
    assert main(["report", str(tmp_path)]) == 1  # said, not hidden: the command fails
    with pytest.raises(Exception, match="unknown reporter 'extra_reporter'"):
        build_reports(tmp_path, ["extra_reporter"], host=HOST)  # asked for by name: refused before any work


def test_the_file_order_of_a_grid_of_many_parameters_is_recovered_from_its_labels():
    from mtjo_bench.framework.config import sweep_variants
    from mtjo_bench.plugins.reporters.full import _grid_order

    names = [f"params.p{i}" for i in range(9, 0, -1)]  # the file's order: not the alphabet's
    given = {k: [1.0, 2.0] for k in names}
    labels = [lab for lab, _ in sweep_variants("B", given, "grid")] + ["B", "B[params.p3=1.0]"]
    stored = dict(sorted(given.items()))  # as the store gives the sweep back
    assert list(_grid_order("B", stored, labels)) == names
    assert list(_grid_order("B", stored, ["B"])) == sorted(names)  # nothing stored to read it from


def test_a_report_of_an_interrupted_experiment_says_what_is_not_stored(tmp_path):
    # the report named a leader over the runs stored without a word that most were missing
    import sqlite3

    from mtjo_bench.framework.store import DB_NAME

    raw = {**BASE, "name": "cut", "runs": 3,
           "problems": [{"name": "sphere", "params": {"dim": 2}}, {"name": "rastrigin", "params": {"dim": 2}}],
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    build_reports(tmp_path, ["full", "markdown"], host=HOST)
    assert "incomplete" not in (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "incomplete" not in (tmp_path / "summary.md").read_text(encoding="utf-8")
    with sqlite3.connect(tmp_path / DB_NAME) as con:  # what an interrupt leaves: some runs not stored
        hashes = dict(con.execute("SELECT problem || ':' || label, config_hash FROM variants").fetchall())
        con.execute("DELETE FROM runs WHERE config_hash = ? AND run_index = 2", (hashes["sphere:TJO"],))
        con.execute("DELETE FROM runs WHERE config_hash = ?", (hashes["rastrigin:RS"],))
    build_reports(tmp_path, ["full", "markdown"], host=HOST)
    said = ("cut: incomplete: 8 of the 12 runs it asks for are stored (interrupted or still running; rerun the same "
            "`mtjo-bench run` command to finish it), so every finding on it is of the stored runs only; no run "
            "stored yet of RS on rastrigin.")
    head = (tmp_path / "report" / "report.md").read_text(encoding="utf-8").split("## Experiment")[0]
    assert f"- {said}" in head
    assert f"- {said}" in (tmp_path / "summary.md").read_text(encoding="utf-8")


def test_the_ablation_headline_tests_the_full_variant_against_the_base_itself(folder):
    # it pointed at the Wilcoxon tables, which test the experiment's reference: not this pair when that is another
    import re

    from scipy import stats as ss

    md = (folder / "report" / "report.md").read_text(encoding="utf-8")
    line = next(x for x in md.splitlines() if x.startswith("- ablation_sphere / sphere (ablation):"))
    with ResultStore(folder, create=False) as s:
        runs = s.runs_frame("ablation_sphere")
    by = runs.pivot_table(index="run", columns="label", values="fitness")
    p = ss.wilcoxon(by["MTJO"], by["TJO"], method="exact").pvalue
    said = re.search(r"MTJO against TJO: signed-rank p = ([0-9.e-]+) over 3 non-tied pairs, too few pairs "
                     r"\(one test at alpha = 0\.05\); in the Wilcoxon table's family of (\d) tests against MTJO "
                     r"\(Holm\), p = ([0-9.e-]+): too few pairs\.$", line)
    assert said is not None, line
    assert float(said.group(1)) == pytest.approx(p, rel=1e-3)
    # the family's p is that pair's Holm p in the Wilcoxon table of the experiment's reference
    w = stats.wilcoxon_table(runs, "MTJO", 0.05).set_index("other")
    assert int(said.group(2)) == len(w) and float(said.group(3)) == pytest.approx(w.at["TJO", "p_holm"], rel=1e-3)


def test_every_variant_at_the_bases_evaluations_has_an_outcome_under_the_stated_rule(folder):
    # the table gave raw and Holm p-values only; with 3 runs no p can reach alpha, which it did not say
    t = pd.read_csv(folder / "report" / "tables" / "ablation_sphere_sphere_equal_evaluations.csv").set_index("variant")
    assert t.loc["TJO", "outcome vs base"] != t.loc["TJO", "outcome vs base"]  # the base itself: empty (NaN in CSV)
    assert set(t.drop(index="TJO")["outcome vs base"]) == {"too few pairs"}
    md = (folder / "report" / "report.md").read_text(encoding="utf-8")
    assert "Outcome (alpha = 0.05, Holm over the variants): better / worse when the Holm p is below alpha" in md


def test_unequal_evaluations_per_run_are_said_in_the_headlines(folder):
    # under an iteration budget MTJO's strategies spend more evaluations than TJO: the headline
    # "lowest mean" compared unequal searches without a word
    md = (folder / "report" / "report.md").read_text(encoding="utf-8").split("## Experiment")[0]
    with ResultStore(folder, create=False) as s:
        runs = s.runs_frame("compare")
    per_run = runs.groupby(["problem", "label", "run"])["evaluations"].sum().groupby(["problem", "label"]).mean()
    ratio = per_run.groupby("problem").max() / per_run.groupby("problem").min()
    prob = ratio.idxmax()
    lo, hi = per_run[prob].idxmin(), per_run[prob].idxmax()
    assert ratio.max() > 1.05
    tied = per_run[prob][per_run[prob] == per_run[prob].min()].index  # the fewest: any of them may be named
    assert any(f"compare: the algorithms spent unequal evaluations per run (all agents' together; widest on {prob}: {lab} "
               f"{per_run[prob][lo]:,.0f}, {hi} {per_run[prob][hi]:,.0f}, {ratio.max():.2f}x)" in md for lab in tied), md
    assert "ablation_sphere: the algorithms spent unequal" in md  # MTJO's strategies there too
    assert "sensitivity: the algorithms spent unequal" not in md  # adjust_threshold changes no count


def test_an_ablation_of_a_base_and_its_equal_evaluations_control_attributes_nothing(tmp_path):
    # the "full" variant was the base itself: "TJO ... for TJO ...; no test (one variant)"
    raw = {**BASE, "name": "control_only", "runs": 3, "problems": [{"name": "sphere", "params": {"dim": 4}}],
           "analysis": {"role": "ablation", "base": "TJO"},
           "algorithms": [{"label": "TJO", "optimizer": "tjo"},
                          {"label": "TJO (400 evaluations)", "optimizer": "tjo", "budget": {"evaluations": 400}}]}
    run_experiment(resolve_experiment(raw, host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    build_reports(tmp_path, ["full"], host=HOST)
    md = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    said = "no variant adds a strategy to the ablation base TJO: nothing to attribute to a strategy"
    assert f"- control_only / sphere (ablation): {said}." in md and "one variant" not in md


def test_the_path_section_of_an_open_sea_and_one_uav_says_what_is_there(tmp_path):
    # the captions named terrain, zones and wind that the scenario lacked, and the path table spoke of the
    # synchronized arrival of one UAV
    raw = {**BASE, "name": "open", "runs": 2,
           "problem": {"label": "solo", "name": "offshore_uav",
                       "params": {"environment": {"extent": [[0, 60], [0, 60]]},
                                  "fleet": {"uavs": [{"name": "Solo", "start": [5, 5, 2], "goal": [50, 40, 3]}]}}},
           "algorithms": [{"label": "TJO", "optimizer": "tjo"}, {"label": "RS", "optimizer": "random_search"}]}
    summary = run_experiment(resolve_experiment(raw, base_dir=SCENARIOS, host=HOST), tmp_path,
                             executor=SerialExecutor(host=HOST))
    assert summary.failed == 0
    build_reports(tmp_path, ["full"], host=HOST)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "*solo: open sea (no terrain, zones or wind), starts (^) and goals (*)*" in md
    assert "best run's paths of each algorithm over the sea" in md and "restricted spheres" not in md
    assert "*solo: best run's paths, top view" in md and "terrain contours" not in md
    assert "synchronized" not in md and "one UAV: nothing to synchronize with" in md
    assert "solo: path length and flight time of the best run" in md


def test_the_ablation_headline_says_the_familys_outcome_as_who_costs_less():
    # the family's "better" is the reference's side: with the base as reference it means the base costs less
    import math

    def runs(values):
        rows = []
        for pos, (lab, vals) in enumerate(values.items()):
            for r, v in enumerate(vals):
                rows.append({"experiment": "e", "problem": "p", "position": pos, "label": lab, "run": r,
                             "status": "ok", "agent": 0, "agent_name": "U", "fitness": v, "feasible": math.isfinite(v),
                             "total_evaluations": 10, "wall_time": 0.1, "key": f"{lab}-{r}"})
        return pd.DataFrame(rows)

    case = runs({"B": [float(v) for v in range(12)], "M": [v + 100.0 for v in range(12)],
                 "X": [v + 0.5 for v in range(12)]})
    rep = FullReport(host=HOST)
    rep.alpha = 0.05
    text = rep._base_against_full(case, "B", "M", stats.wilcoxon_table(case, "B", 0.05))
    assert "M against B: signed-rank p = " in text and "B costs less (one test at alpha = 0.05)" in text, text
    assert text.endswith("in the Wilcoxon table's family of 2 tests against B (Holm), p = 9.766e-04: B costs less"), text
    # a label with the full variant's runs (same keys) is tested once, as in the table
    twin = pd.concat([case, case[case["label"] == "M"].assign(label="M2", position=3)], ignore_index=True)
    # the family is the report's Wilcoxon table, whose labels of another's configuration are left out (the runs
    # of M2 are M's)
    same = stats.first_alike((lab, frozenset(g["key"])) for lab, g in twin.groupby("label", sort=False))
    uniq = twin[[same[lab] == lab for lab in twin["label"]]]
    assert "family of 2 tests" in rep._base_against_full(twin, "B", "M", stats.wilcoxon_table(uniq, "B", 0.05))
