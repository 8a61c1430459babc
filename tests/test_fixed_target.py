"""Fixed-target analysis: runtimes, ECDF, ERT and verdicts on hand-made traces; the reporter end to end."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mtjo_bench.framework.cli import main
from mtjo_bench.plugins.reporters.fixed_target import _fmt  # the tables' own number format
from mtjo_bench.plugins.reporters.fixed_target import (
    TARGETS, ecdf, ert_table, fixed_budget_table, pairwise_verdicts, run_auc, runtimes,
)


def _traces(rows):
    """rows: (label, problem, run, budget, evals, errors) -> an error_traces-shaped frame."""
    return pd.DataFrame([{
        "experiment": "e", "problem": p, "group": p.split("#")[0], "label": lab, "position": i, "run": r,
        "dim": 2, "budget": b, "evals": np.asarray(ev, float), "error": np.asarray(er, float)}
        for i, (lab, p, r, b, ev, er) in enumerate(rows)])


def test_targets_are_51_log_spaced_from_1e2_to_1e_minus_8():
    assert TARGETS.size == 51 and TARGETS[0] == pytest.approx(1e2) and TARGETS[-1] == pytest.approx(1e-8)
    np.testing.assert_allclose(np.diff(np.log10(TARGETS)), -0.2)


def test_runtime_is_the_first_evaluation_reaching_each_target():
    t = _traces([("A", "f#1", 0, 100, [1, 5, 40], [50.0, 0.5, 1e-9])])
    rt = runtimes(t, np.array([100.0, 1.0, 0.5, 1e-3, 1e-9, 1e-10]))
    assert rt["runtime"].tolist() == [1, 5, 5, 40, 40, np.inf]


def test_ert_counts_the_budget_of_unsuccessful_runs():
    # target 1: run 0 reaches it at 10, run 1 at 30, run 2 never (budget 100): ERT = (10 + 30 + 100) / 2
    t = _traces([("A", "f#1", 0, 100, [1, 10], [5.0, 0.5]), ("A", "f#1", 1, 100, [1, 30], [5.0, 0.5]),
                 ("A", "f#1", 2, 100, [1], [5.0])])
    t["position"] = 0
    e = ert_table(runtimes(t, np.array([1.0, 1e-3])))
    one = e[e["target"] == 1.0].iloc[0]
    assert one["ert"] == 70.0 and one["successes"] == 2 and one["trials"] == 3
    assert np.isinf(e[e["target"] == 1e-3].iloc[0]["ert"])


def test_ecdf_is_the_fraction_of_run_target_pairs_solved():
    t = _traces([("A", "f#1", 0, 100, [1, 10], [5.0, 0.5])])
    rt = runtimes(t, np.array([10.0, 1.0, 0.1]))
    # x is evaluations / dim (dim 2): pair 1 at 1/2, pair 2 at 10/2, pair 3 never
    c = ecdf(rt, ["label"], grid=np.array([0.5, 4.9, 5.0, 50.0]))
    np.testing.assert_allclose(c["fraction"], [1 / 3, 1 / 3, 2 / 3, 2 / 3])


def test_fixed_budget_reads_the_error_at_each_budget_fraction():
    t = _traces([("A", "f#1", 0, 100, [1, 10, 60], [5.0, 0.5, 0.01])])
    fb = fixed_budget_table(t)
    assert fb[["0.1", "0.5", "1"]].iloc[0].tolist() == [0.5, 0.5, 0.01]


def test_verdicts_follow_the_stated_rule():
    rng = np.random.default_rng(0)
    rows = []
    for k in range(30):  # 30 problems: B always slower than A, C identical to A
        ev = np.sort(rng.integers(2, 50, 4))
        er = [10.0, 1.0, 1e-2, 1e-4]
        rows += [("A", f"f#{k}", 0, 200, [1, *ev], [1e3, *er]), ("B", f"f#{k}", 0, 200, [1, *(ev * 3)], [1e3, *er]),
                 ("C", f"f#{k}", 0, 200, [1, *ev], [1e3, *er])]
    t = _traces(rows)
    t["position"] = t["label"].map({"A": 0, "B": 1, "C": 2})
    v = pairwise_verdicts(run_auc(runtimes(t))).set_index(["a", "b"])["verdict"]
    assert v[("A", "B")] == "better" and v[("B", "C")] == "worse"
    assert v[("A", "C")] == "all pairs tied"  # C's runs are A's: every difference 0
    few = pairwise_verdicts(run_auc(runtimes(t[t["problem"].isin(["f#0", "f#1", "f#2"])])))
    assert set(few.set_index(["a", "b"])["verdict"]) == {"too few pairs", "all pairs tied"}  # 3 pairs: p >= 0.25
    mixed = []  # 30 problems, B three times slower than A on half of them and faster on the other half
    for k in range(30):
        ev = np.sort(rng.integers(2, 50, 4))
        er = [10.0, 1.0, 1e-2, 1e-4]
        slow, fast = ("A", "B") if k % 2 else ("B", "A")
        mixed += [(fast, f"f#{k}", 0, 200, [1, *ev], [1e3, *er]), (slow, f"f#{k}", 0, 200, [1, *(ev * 3)], [1e3, *er])]
    m = _traces(mixed)
    m["position"] = m["label"].map({"A": 0, "B": 1})
    assert pairwise_verdicts(run_auc(runtimes(m))).iloc[0]["verdict"] == "no significant difference"


CMAES_AND_RS = ('[[algorithms]]\nlabel = "CMA-ES"\noptimizer = "cmaes"\n'
                '[[algorithms]]\nlabel = "RS"\noptimizer = "random_search"\n')


def _run_fixed_target(tmp_path, head: str, body: str):
    """Run the experiment ``head`` (name, runs, seed, budget) + ``body`` (problems, algorithms)
    with the fixed_target reporter; its report folder."""
    cfg = tmp_path / "e.toml"
    cfg.write_text(head + 'population = 8\nreporters = ["fixed_target"]\n' + body)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    return out / "fixed_target"


def test_reporter_writes_markdown_and_png_only(tmp_path):
    folder = _run_fixed_target(
        tmp_path, 'name = "ft"\nruns = 2\nseed = 2\nbudget = { evaluations = 160 }\n',
        '[[problems]]\nname = "bbob"\nparams = { function = [1, 2], instance = [1, 2], dim = 2 }\n'
        '[[problems]]\nname = "sphere"\nparams = { dim = 2 }\n' + CMAES_AND_RS)
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["ert.csv", "fixed_target.md", "ft_ecdf.png", "ft_ecdf_per_function.png"]
    md = (folder / "fixed_target.md").read_text()
    for heading in ("### Aggregated ECDF, per algorithm", "### Pairwise verdicts", "### ECDF per function",
                    "### ERT / dim to reach f - f_opt <= 0.1", "### Fixed budget"):
        assert heading in md
    assert "f01 Sphere 2-D" in md and "sphere 2-D" in md
    assert "5 problems (3 functions), dimension 2," in md
    ert = pd.read_csv(folder / "ert.csv")
    assert len(ert) == 3 * 2 * 51  # 3 functions x 2 algorithms x 51 targets


def test_a_function_in_two_dimensions_is_counted_once():
    # "rastrigin 2-D" and "rastrigin 5-D" were counted as two functions
    from mtjo_bench.plugins.reporters.fixed_target import _functions

    groups = pd.Series(["rastrigin 2-D", "rastrigin 5-D", "sph 5-D", "f01 Sphere 2-D", "f01 Sphere 5-D"])
    assert _functions(groups) == 3


def _ert_cells(md: str, target: str) -> dict[tuple[str, str], str]:
    """The cells of one "ERT / dim" table of fixed_target.md: (function, label) -> text."""
    block = md.split(f"### ERT / dim to reach f - f_opt <= {target} (successes/trials)")[1].split("###")[0]
    lines = [line for line in block.splitlines() if line.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    out = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        out.update({(cells[0], lab): cell for lab, cell in zip(head[1:], cells[1:])})
    return out


def test_each_ert_table_shows_its_own_target_and_each_functions_own_trials(tmp_path):
    folder = _run_fixed_target(
        tmp_path, 'name = "ft2"\nruns = 2\nseed = 3\nbudget = { evaluations = 1200 }\n',
        '[[problems]]\nname = "sphere"\nparams = { dim = [2, 3], instance = [1, 2] }\n'
        '[[problems]]\nname = "rastrigin"\nparams = { dim = 2 }\n' + CMAES_AND_RS)
    md = (folder / "fixed_target.md").read_text()
    ert = pd.read_csv(folder / "ert.csv")
    for target, shown in ((1e-8, "1e-08"), (0.1, "0.1")):
        cells = _ert_cells(md, shown)
        rows = ert[np.isclose(ert["target"], target, rtol=1e-9, atol=0.0)]
        assert len(rows) == len(cells) > 0
        for r in rows.itertuples():
            text = cells[(r.group, r.label)]
            assert text.endswith(f"({r.successes}/{r.trials})"), (r, text)  # this function's trials
            # the value of this target, not an average with 1.6e-8's
            assert text.split(" (")[0] == _fmt(r.ert / r.dim), (r, text)
    assert {int(t) for t in ert["trials"]} == {2, 4}  # 2 runs x 2 instances for sphere, 2 runs for rastrigin


def test_one_algorithm_gets_the_report_without_verdicts(tmp_path):
    folder = _run_fixed_target(
        tmp_path, 'name = "solo"\nruns = 2\nseed = 2\nbudget = { evaluations = 200 }\n',
        '[[problems]]\nname = "sphere"\nparams = { dim = 2 }\n[[algorithms]]\nlabel = "TJO"\noptimizer = "tjo"\n')
    md = (folder / "fixed_target.md").read_text()
    assert "One algorithm: nothing to compare." in md and "### ERT / dim" in md


def test_labels_with_one_configuration_are_tested_once(tmp_path):
    folder = _run_fixed_target(
        tmp_path, 'name = "twins"\nruns = 3\nseed = 2\nbudget = { evaluations = 160 }\n',
        '[[problems]]\nname = "sphere"\nparams = { dim = 2 }\n' + CMAES_AND_RS
        + '[[algorithms]]\nlabel = "RS-copy"\noptimizer = "random_search"\n')
    md = (folder / "fixed_target.md").read_text()
    assert "analysed once under the first label: RS-copy = RS (twins)." in md
    verdicts = md.split("### Pairwise verdicts")[1].split("###")[0]
    assert "RS-copy" not in verdicts and "| CMA-ES | RS | 3 |" in verdicts and "too few pairs" in verdicts


def test_a_significant_pair_whose_mean_and_ranks_disagree_is_mixed():
    from mtjo_bench.plugins.reporters.fixed_target import pairwise_verdicts

    # b's area is larger in 19 of 20 runs, by a little; a's is far larger in one: the mean favours a
    b = np.full(20, 0.5)
    a = b - 0.01
    a[0] = 0.5 + 0.4
    auc = pd.DataFrame([{"experiment": "e", "problem": "f", "run": r, "label": lab, "position": i, "auc": v}
                        for i, (lab, vals) in enumerate((("A", a), ("B", b))) for r, v in enumerate(vals)])
    (row,) = pairwise_verdicts(auc).itertuples()
    assert row.mean_a > row.mean_b and row.p_holm < 0.01 and row.nonzero == 20
    assert row.verdict == "mixed"
    clear = auc.assign(auc=np.where(auc["label"] == "A", auc["auc"] + 0.2, auc["auc"]))
    assert pairwise_verdicts(clear)["verdict"].tolist() == ["better"]


def test_the_report_names_the_runs_it_leaves_out():
    # an algorithm whose every run failed vanished from the report without a word
    from mtjo_bench.plugins.reporters.fixed_target import _left_out

    details = pd.DataFrame({
        "label": ["A", "A", "NG", "NG", "M"], "status": ["ok", "ok", "failed", "failed", "ok"],
        "agents": [[{"optimum": 0.0, "trace": [[1, 2.0]]}], [{"optimum": 0.0, "trace": [[1, 1.0]]}], [], [],
                   [{"optimum": 0.0, "trace": [[1, 1.0]]}, {"optimum": 0.0, "trace": [[1, 1.0]]}]]})
    said = _left_out(details)
    assert said.startswith("Left out of every table and figure below: 2 failed run(s) (NG 2 of 2; their errors")
    assert "1 run(s) of multi-agent problems" in said and "without a known optimum" not in said
    assert _left_out(details.iloc[:2]) == ""


def test_a_problem_whose_runs_went_below_its_optimum_is_left_out_and_the_export_says_so(tmp_path, capsys):
    """A wrong optimum() (above values the runs reached) made every run "solved" to 1e-8 in the
    fixed-target tables (the error was clamped at 0) and wrote negative y to the IOHprofiler
    files without a word.  The stored optimum of sphere is moved to 0.5 here, as a wrong
    optimum() would have stored it; rastrigin's stays right."""
    import json
    import sqlite3

    from mtjo_bench.framework.cli import main

    folder = _run_fixed_target(
        tmp_path, 'name = "wrong"\nruns = 2\nseed = 2\nbudget = { evaluations = 400 }\n',
        '[[problems]]\nname = "sphere"\nparams = { dim = 2 }\n'
        '[[problems]]\nname = "rastrigin"\nparams = { dim = 2 }\n' + CMAES_AND_RS)
    out = folder.parent
    assert "Left out, every run of" not in (folder / "fixed_target.md").read_text()
    below = 0
    with sqlite3.connect(out / "results.sqlite") as db:
        for key, agents in db.execute("SELECT key, agents_json FROM runs WHERE problem = 'sphere'").fetchall():
            moved = [dict(a, optimum=0.5) for a in json.loads(agents)]
            below += min(y for _, y in moved[0]["trace"]) < 0.5
            db.execute("UPDATE runs SET agents_json = ? WHERE key = ?", (json.dumps(moved), key))
    assert below > 0
    assert main(["report", str(out), "--reporter", "fixed_target"]) == 0
    md = (folder / "fixed_target.md").read_text()
    assert f"Left out, every run of: sphere (wrong): {below} run(s) reached a feasible value below its optimum()" in md, md
    assert "That optimum is wrong" in md
    assert "rastrigin" in md.split("## wrong")[1] and "sphere 2-D" not in md.split("## wrong")[1]
    capsys.readouterr()
    assert main(["export", str(out), "--format", "ioh", "--to", str(tmp_path / "ioh")]) == 0
    err = capsys.readouterr().err
    assert (f"mtjo-bench: warning: wrong: sphere: {below} run(s) reached a feasible value below the problem's optimum() "
            "(lowest f - f_opt -0.") in err, err
    assert "rastrigin" not in err
