"""The command line, end to end: the console script in real subprocesses, and commands that only
read a folder through ``cli_here`` (the same ``main``, in this process)."""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from _inproc import cli_here
from _venv import TempVenv

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, cwd=None, check=True):
    exe = shutil.which("mtjo-bench", path=os.path.dirname(sys.executable)) or "mtjo-bench"
    proc = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "COLUMNS": "200"}, timeout=1800)  # hang guard only
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def test_list_shows_builtins_with_their_package():
    out = cli("list", "--width", "220").stdout
    for name in ("tjo", "random_search", "sphere", "rastrigin", "rosenbrock", "ackley", "griewank",
                 "schwefel", "markdown"):
        assert re.search(rf"\b{name}\b", out), name
    assert "mtjo-bench 0.1.0" in out and "builtin-optimizers" in out


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_run_quick_writes_store_and_report_then_resumes(tmp_path, monkeypatch):
    out = tmp_path / "q"
    # the main job in a real process, with its worker pool; the commands after it read the
    # folder and run in this process (_inproc.py), at the width the first one printed at
    first = cli("run", ROOT / "scenarios" / "quick.toml", "--out", out, "--jobs", "2", "--quiet")
    assert "45 run(s) done, 0 failed" in first.stdout
    steps = [line for line in first.stdout.splitlines() if line.startswith("step ")]
    assert [s[:8] for s in steps] == ["step 1/3", "step 2/3", "step 3/3"], first.stdout
    assert "building the report (markdown)" in steps[2]
    assert (out / "results.sqlite").exists() and (out / "summary.md").exists()
    summary = (out / "summary.md").read_text()
    assert "## quick: sphere" in summary and "| TJO |" in summary
    monkeypatch.setenv("COLUMNS", "200")
    second = cli_here("run", ROOT / "scenarios" / "quick.toml", "--out", out, "--quiet")
    assert second.returncode == 0, second.stderr
    assert "0 run(s) done, 0 failed, 45 already stored" in second.stdout
    with sqlite3.connect(out / "results.sqlite") as c:
        assert c.execute("SELECT COUNT(*), COUNT(DISTINCT key) FROM runs").fetchone() == (45, 45)
    csv = cli_here("export", out).stdout
    assert "wrote 45 rows" in csv and (out / "runs.csv").exists()
    rep = cli_here("report", out).stdout
    assert "summary.md" in rep
    # who won, in the terminal: the same table `run` printed at its end
    shown = cli_here("show", out).stdout
    assert shown.strip() in first.stdout
    for prob in ("sphere", "rastrigin", "rosenbrock"):
        assert f"quick: {prob}" in shown
    header = next(line for line in shown.splitlines() if "algorithm" in line)
    # the test functions know their optimum: the best run is shown as its distance to it
    assert re.findall(r"\w+", header) == ["algorithm", "runs", "mean", "median", "best", "f_opt", "feasible", "rank"]
    row = next(line for line in shown.splitlines() if "│ TJO" in line)
    cells = [c.strip() for c in row.strip("│ ").split("│")]
    assert cells[1] == "5" and cells[5] == "100 %" and 1.0 <= float(cells[6]) <= 3.0, row


def test_results_table_statistics_match_the_summary():
    import pandas as pd

    from mtjo_bench.framework.show import results_table

    runs = pd.DataFrame({
        "experiment": "e", "problem": "p", "position": [0] * 6 + [1] * 6,
        "label": ["A"] * 6 + ["B"] * 6, "run": [0, 0, 1, 1, 2, 2] * 2, "status": "ok",
        "agent": [0, 1] * 6, "fitness": [1, 1, 2, 2, float("inf"), 1, 3, 3, 1, 1, 5, 5],
        "feasible": [True, True, True, True, False, True, True, True, True, True, True, True],
        "total_evaluations": 10, "wall_time": 0.1})
    t = results_table(runs).set_index("label")
    # A: totals 2, 4, inf -> mean/median of the finite ones, 1 of 3 infinite; B: 6, 2, 10
    assert t.loc["A", "mean"] == 3.0 and t.loc["A", "median"] == 3.0 and t.loc["A", "best"] == 2.0
    assert t.loc["A", "infinite"] == 1 and t.loc["A", "feasible_rate"] == pytest.approx(2 / 3)
    assert t.loc["B", "mean"] == 6.0 and t.loc["B", "feasible_rate"] == 1.0
    # ranks per run: run 0 A wins, run 1 B wins, run 2 B wins (inf is worst)
    assert t.loc["A", "rank"] == pytest.approx(5 / 3) and t.loc["B", "rank"] == pytest.approx(4 / 3)
    assert t["best_error"].isna().all()  # no optimum known
    runs["optimum"] = 0.5  # per agent: f_opt of a run is 1.0
    t = results_table(runs).set_index("label")
    assert t.loc["A", "best_error"] == 1.0 and t.loc["B", "best_error"] == 1.0
    runs.loc[runs["label"] == "B", "optimum"] = float("nan")  # one agent without: no error for that label
    t = results_table(runs).set_index("label")
    assert t.loc["A", "best_error"] == 1.0 and pd.isna(t.loc["B", "best_error"])
    # an infeasible run's penalised fitness may lie below the optimum: the error is of feasible runs only
    runs["optimum"] = 1.5  # f_opt of a run is 3.0: A's best total 2.0 is from a feasible run in this copy...
    runs.loc[(runs["label"] == "A") & (runs["run"] == 0), "feasible"] = False  # ...made infeasible here
    t = results_table(runs).set_index("label")
    assert t.loc["A", "best_error"] == 1.0 and t.loc["B", "best_error"] == -1.0  # A: run 1 (4 - 3); B: run 1
    text = _printed(t.reset_index())  # B below its optimum: said, not printed as a gap
    assert "-1 !" in text and "! = a feasible run scored below the problem's optimum()" in text, text
    # best is the reports' best run: feasible first (A's lower total 2.0 is now infeasible)
    assert t.loc["A", "best"] == 4.0 and t.loc["A", "best_feasible"] and t.loc["B", "best"] == 2.0
    runs["feasible"] = False
    t = results_table(runs)
    assert t["best_error"].isna().all()  # no feasible run: no distance to the optimum
    assert t["best"].tolist() == [2.0, 2.0] and not t["best_feasible"].any()  # the lowest of all, marked
    rows = [line for line in _printed(t.assign(best_error=float("nan"))).splitlines() if line.startswith("│ ")]
    assert len(rows) == 2 and all("│ 2 * │" in " ".join(r.split()) for r in rows), rows
    infinite = _printed(t.assign(best_error=float("nan"), best=float("inf")))  # feasibility first: inf, marked too
    assert all("│ inf * │" in " ".join(r.split()) for r in infinite.splitlines() if r.startswith("│ "))


def _printed(table, width: int = 150) -> str:
    """What ``show`` prints of a results table, as plain text."""
    from rich.console import Console

    from mtjo_bench.framework.show import print_results

    console = Console(width=width, record=True, color_system=None)
    print_results(table, console)
    return console.export_text()


def test_labels_with_brackets_are_printed_whole_not_read_as_markup():
    import pandas as pd
    from rich.console import Console

    from mtjo_bench.framework.show import print_results, results_table

    labels = ["TJO[params.adjust_threshold=0.2]", "[bold]B[/bold]"]
    runs = pd.DataFrame({
        "experiment": "sweep", "problem": "bbob[function=3]", "position": [0, 0, 1, 1],
        "label": [labels[0]] * 2 + [labels[1]] * 2, "run": [0, 1] * 2, "status": "ok", "agent": 0,
        "fitness": [1.0, 2.0, 3.0, 4.0], "feasible": True, "total_evaluations": 10, "wall_time": 0.1})
    console = Console(width=120, record=True, color_system=None)
    print_results(results_table(runs), console)
    text = console.export_text()
    for shown in ("sweep: bbob[function=3]", *labels):
        assert shown in text, text
    narrow = Console(width=60, record=True, color_system=None)  # a long label is folded, never cut
    print_results(results_table(runs), narrow)
    folded = narrow.export_text()
    assert "…" not in folded and "old=0.2]" in folded, folded


def test_version_scenarios_describe_and_check():
    import mtjo_bench

    assert cli("--version").stdout.strip() == f"mtjo-bench {mtjo_bench.__version__}"  # the console script
    sc = cli_here("scenarios", "--width", "120").stdout  # the rest through main(), in this process
    for name in ("demo", "quick", "paper/comparison", "scenario1", "scenario2", "two_uav", "three_uav"):
        assert re.search(rf"^{re.escape(name)}\s", sc, re.M), name
    desc = cli_here("describe", "tjo", "--width", "160").stdout
    assert "tjo (optimizer) from mtjo-bench" in desc
    row = next(line for line in desc.splitlines() if "adjust_threshold" in line)
    assert re.search(r"│ float\s+│ >= 0, <= 1\s+│ 0\.5\s+│ R above", row), row
    assert "references:" in desc and "Section 3.1" in desc
    full = cli_here("describe", "full", "--width", "160").stdout  # a reporter's settings are its options
    assert re.search(r"^options", full, re.M) and "bootstrap_resamples" in full
    chk = cli_here("check", "tjo", "--width", "160")
    assert "tjo: 8 of 8 checks passed" in chk.stdout
    for check in ("shape", "bounds", "counting", "determinism", "comparison"):
        assert re.search(rf"│ {check}\s+│ pass", chk.stdout), check


def test_describe_shows_declared_references_only_and_list_a_wrapped_sentence_whole(monkeypatch):
    from mtjo_bench.framework import cli as cli_mod
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.registry import build_host
    from mtjo_bench.plugins.optimizers import RandomSearch

    class Wrapped(RandomSearch):
        """Samples uniformly inside the bounds like random search,
        but must stay within a tenth of the span of the best.

        A second paragraph that is no part of the summary."""

        name = "wrapped_doc"

    class Cited(RandomSearch):
        """A plugin that cites its source."""

        name = "cited"
        references = ("A. Author, A method, J. Examples 1 (2000) 1-2",)

    class Plugin:
        @staticmethod
        @hookimpl
        def mtjo_register_optimizers(registry):
            registry.add(Wrapped)
            registry.add(Cited)

    host = build_host(plugins=[Plugin()])
    monkeypatch.setattr(cli_mod, "_host", lambda: host)
    summary = "Samples uniformly inside the bounds like random search, but must stay within a tenth of the span of the best."
    assert host.optimizers.get("wrapped_doc").summary == summary
    listed = cli_here("list", "--width", "400").stdout
    assert summary in listed and "second paragraph" not in listed, listed
    # a module docstring is no reference: this test module's, or the built-in reporters' "Built-in reporters."
    for name in ("wrapped_doc", "markdown", "pso"):
        out = cli_here("describe", name, "--width", "160").stdout
        assert "references:" not in out and "Built-in" not in out, out
    cited = cli_here("describe", "cited", "--width", "160").stdout
    assert re.search(r"references:\n +A\. Author, A method, J\. Examples 1 \(2000\) 1-2\n", cited), cited
    hho = cli_here("describe", "hho", "--width", "160").stdout  # a built-in declares what its module cited
    assert "references:" in hho and "Future Gener. Comput. Syst. 97 (2019) 849-872" in hho


def test_the_search_state_documents_each_field_once():
    from mtjo_bench.framework.optimizer import SearchState

    fields = re.findall(r"^    (\w+(?:, \w+)*) : ", SearchState.__doc__, re.M)
    names = [n for group in fields for n in group.split(", ")]
    assert len(names) == len(set(names)), names
    assert "comparison" in names and "rng" in names


def test_list_reads_well_at_80_columns_when_piped():
    out = cli("list", "--width", "80").stdout
    assert "strategys" not in out and re.search(r"^strategies", out, re.M)
    lines = out.splitlines()
    assert all(len(line.rstrip()) <= 80 for line in lines)
    # a description gets the width of the line, not a sliver: the mtjo preset's 200-character
    # description takes at most four lines
    start = next(i for i, line in enumerate(lines) if line.startswith("mtjo "))
    end = next(i for i, line in enumerate(lines) if "builtin-strategies" in line and i > start)
    assert end - start <= 4, "\n".join(lines[start:end + 1])


def test_validate_prints_plan():
    out = cli("validate", ROOT / "scenarios" / "quick.toml").stdout
    assert "valid" in out and "3 problem(s) x 3 variant(s) x 5 runs = 45 runs" in out


def test_validate_prints_the_plan_of_a_strategy_with_a_required_parameter(tmp_path, monkeypatch):
    # building the strategy's Params() for its defaults raised after "valid." was printed
    from pydantic import Field

    import mtjo_bench.framework.cli as cli_module
    from conftest import plugin_of
    from mtjo_bench.framework.registry import build_host
    from mtjo_bench.plugins.strategies.gqi import GQI, GQIParams

    class NeedsParams(GQIParams):
        weight: float = Field(gt=0)

    class Needs(GQI):
        name = "needs_weight"
        Params = NeedsParams

    host = build_host(plugins=[plugin_of(strategies=[Needs])])
    monkeypatch.setattr(cli_module, "_host", lambda: host)
    cfg = tmp_path / "r.toml"
    cfg.write_text('name = "r"\nruns = 2\nseed = 1\npopulation = 10\n[budget]\niterations = 3\n'
                   '[problem]\nname = "sphere"\n[[algorithms]]\nlabel = "T"\noptimizer = "tjo"\n'
                   'strategies = [{ name = "needs_weight", params = { weight = 2.0 } }]\n', encoding="utf-8")
    res = cli_here("validate", cfg)
    assert res.returncode == 0 and "strategies=needs_weight{weight=2.0} population=10" in res.stdout, res.stderr


def test_every_line_of_several_errors_is_a_whole_error_line(tmp_path):
    # the lines after the first came without the "mtjo-bench: error:" prefix
    cfg = tmp_path / "two.toml"
    cfg.write_text('name = "t"\nruns = 0\nseed = 1\npopulation = 1\n[budget]\niterations = 3\n'
                   '[problem]\nname = "sphere"\n[[algorithms]]\nlabel = "T"\noptimizer = "tjo"\n', encoding="utf-8")
    res = cli_here("validate", cfg)
    lines = res.stderr.splitlines()
    assert res.returncode == 2 and len(lines) == 2, res.stderr
    assert all(ln.startswith(f"mtjo-bench: error: {cfg}: ") for ln in lines), lines
    assert "runs:" in lines[0] and "population:" in lines[1]


def test_a_resume_with_nothing_to_run_draws_no_empty_progress_bar(tmp_path):
    cfg = ROOT / "scenarios" / "quick.toml"
    args = ("run", cfg, "--out", tmp_path / "q", "--executor", "serial", "--no-report")
    assert cli_here(*args).returncode == 0
    again = cli_here(*args)
    assert again.returncode == 0 and "45 already stored" in again.stdout
    assert "0/0" not in again.stdout + again.stderr, again.stdout  # it drew "quick 0/0 runs ETA -:--:--"


def test_validate_shows_the_strategy_parameters_a_variant_changes(tmp_path):
    # two sweep variants of a strategy parameter printed the same line
    cfg = tmp_path / "s.toml"
    cfg.write_text('name = "s"\nruns = 2\nseed = 1\npopulation = 10\n[budget]\niterations = 3\n'
                   '[problem]\nname = "sphere"\n[[algorithms]]\nlabel = "T"\noptimizer = "tjo"\n'
                   'strategies = [{ name = "gqi" }]\n[[sweeps]]\nbase = "T"\n'
                   '[sweeps.parameters]\n"strategies.gqi.candidates" = [1, 3]\n', encoding="utf-8")
    out = cli_here("validate", cfg).stdout
    lines = {ln.split()[0]: ln for ln in out.splitlines()[1:]}
    assert "strategies=gqi population" in lines["T[strategies.gqi.candidates=1]"]  # the default: nothing shown
    assert "strategies=gqi{candidates=3} population" in lines["T[strategies.gqi.candidates=3]"]


def test_user_errors_are_one_message_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "scenarios" / "quick.toml").read_text().replace('optimizer = "tjo"', 'optimizer = "tj0"', 1))
    real = (("validate", bad), ("run", bad, "--out", tmp_path / "o"))  # through the installed console script
    here = (("report", tmp_path / "none"), ("run", tmp_path / "missing.toml"),
            ("run", ROOT / "scenarios" / "quick.toml", "--jobs", "0"))  # the same main(), in this process
    for args, proc in [(a, cli(*a, check=False)) for a in real] + [(a, cli_here(*a)) for a in here]:
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and proc.stderr.startswith("mtjo-bench: error:"), proc.stderr
    assert not (tmp_path / "o").exists(), "a bad config must fail before anything is written"


def test_a_refused_run_loads_no_store_statistics_or_report_module(tmp_path):
    """Bad input is refused before the heavy imports (pandas, scipy.stats, matplotlib), so the
    one-line message comes at once; checked in a fresh interpreter, whose modules are its own."""
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "scenarios" / "quick.toml").read_text().replace('optimizer = "tjo"', 'optimizer = "tj0"', 1))
    heavy = ["pandas", "scipy.stats", "matplotlib", "mtjo_bench.framework.store", "mtjo_bench.framework.stats"]
    code = ("import contextlib, io, sys\n"
            "from mtjo_bench.framework.cli import main\n"
            "err = io.StringIO()\n"
            "with contextlib.redirect_stderr(err):\n"
            f"    code = main(['run', {str(bad)!r}, '--out', {str(tmp_path / 'o')!r}, '--quiet'])\n"
            f"print(code, [m for m in {heavy!r} if m in sys.modules], err.getvalue().strip())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]  # after "step 1/3: validating ..."
    assert last.startswith("2 [] mtjo-bench: error:") and "unknown optimizer 'tj0'" in last, proc.stdout
    assert not (tmp_path / "o").exists()


@pytest.fixture
def example_plugin(tmp_path):
    """The README's plugin example in its own folder, beside a results/ folder (the default
    output folder when you run from there), installed into a throw-away venv."""
    dst = tmp_path / "plugin-example"
    shutil.copytree(ROOT / "examples" / "plugin-example", dst)
    (dst / "results" / "example-plugin").mkdir(parents=True)
    (dst / "results" / "example-plugin" / "summary.md").write_text("# an earlier run\n")
    env = TempVenv(tmp_path / "venv")
    env.pip_install("--no-deps", "--no-build-isolation", dst)
    return dst, env


@pytest.mark.slow  # a venv, pip, and five processes in it (about 15 s of CPU): with the long tests, in .ci/run
def test_readme_plugin_example_installs_lists_and_runs(example_plugin, tmp_path):
    folder, env = example_plugin
    listed = env.run("list", "--width", "220").stdout
    assert re.search(r"gaussian_es\s+│\s+mtjo-example-plugin 0\.1\.0", listed), listed
    assert re.search(r"spring_design\s+│\s+mtjo-example-plugin 0\.1\.0", listed), listed
    out = env.run("run", folder / "experiment.toml", "--out", tmp_path / "r", "--jobs", "2", "--quiet")
    assert "6 run(s) done, 0 failed" in out.stdout  # worker processes discovered the plugin too
    # the README's last step: the contract checks, from the CLI and from the plugin's own test
    checked = env.run("check", "gaussian_es", "--width", "160")
    assert "gaussian_es: 8 of 8 checks passed" in checked.stdout, checked.stdout
    checked = env.run("check", "spring_design", "--width", "160")  # the package's problem
    assert "spring_design: 8 of 8 checks passed" in checked.stdout, checked.stdout
    spring = env.run("run", folder / "spring.toml", "--out", tmp_path / "s", "--jobs", "2", "--quiet")
    assert "30 run(s) done, 0 failed" in spring.stdout
    own = subprocess.run([env.python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist",
                          "test_mtjo_example_plugin.py"], cwd=folder, capture_output=True, text=True,
                         timeout=1800)
    assert own.returncode == 0 and "2 passed" in own.stdout, own.stdout + own.stderr
    # the running environment was not touched
    assert "gaussian_es" not in (listed_here := cli("list", "--width", "220").stdout)
    assert "spring_design" not in listed_here


def test_readme_shows_the_example_plugin_verbatim():
    readme = (ROOT / "README.md").read_text()
    for name in ("mtjo_example_plugin.py", "pyproject.toml", "test_mtjo_example_plugin.py"):
        body = (ROOT / "examples" / "plugin-example" / name).read_text().strip()
        assert body in readme, f"README's plugin example differs from examples/plugin-example/{name}"


@pytest.mark.parametrize("command, argv, says", [
    ("_cmd_run", ["run", "demo"], "interrupted; finished runs are stored, rerun the same command to resume"),
    ("_cmd_report", ["report", "somewhere"], "interrupted; rerun the same command"),
    ("_cmd_show", ["show", "somewhere"], "interrupted; rerun the same command"),
])
def test_ctrl_c_is_one_line_that_fits_the_command(monkeypatch, capsys, command, argv, says):
    from mtjo_bench.framework import cli

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, command, interrupted)
    assert cli.main(argv) == 130
    err = capsys.readouterr().err
    assert err == f"mtjo-bench: {says}\n"


def test_sigterm_is_one_line_and_exit_143(monkeypatch, capsys):
    import os
    import signal

    from mtjo_bench.framework import cli

    def terminated(*args):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler main installs turns it into a clean stop
        raise AssertionError("SIGTERM did not stop the command")

    monkeypatch.setattr(cli, "_cmd_run", terminated)
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["run", "demo"]) == 143
    assert capsys.readouterr().err == ("mtjo-bench: terminated (SIGTERM); finished runs are stored, "
                                       "rerun the same command to resume\n")
    assert signal.getsignal(signal.SIGTERM) is before  # restored for whoever called main


def test_the_console_script_ignores_signals_once_its_exit_code_is_chosen(monkeypatch):
    """A SIGTERM or Ctrl-C in the interpreter's last moments, after the command finished, must
    not turn its exit code into a death by signal: main() called as the console script (no
    argv) leaves both ignored; called with argv (by a program or a test), it leaves them alone."""
    import signal
    import sys

    from mtjo_bench.framework import cli

    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        monkeypatch.setattr(sys, "argv", ["mtjo-bench", "scenarios", "--width", "100"])
        assert cli.main(["scenarios", "--width", "100"]) == 0
        assert {s: signal.getsignal(s) for s in before} == before
        assert cli.main() == 0
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        for s, h in before.items():
            signal.signal(s, h)


def test_show_bolds_a_leader_whose_configuration_another_label_repeats():
    import pandas as pd
    from rich.console import Console

    from mtjo_bench.framework.show import print_results, results_table

    rows = []
    for pos, (lab, vals, keys) in enumerate([("base", [1.0, 2.0, 3.0], "k"), ("x=1 (default)", [1.0, 2.0, 3.0], "k"),
                                             ("x=2", [5.0, 6.0, 7.0], "j")]):
        for r, v in enumerate(vals):
            rows.append({"experiment": "e", "problem": "p", "position": pos, "label": lab, "run": r, "key": f"{keys}{r}",
                         "status": "ok", "agent": 0, "fitness": v, "feasible": True, "total_evaluations": 10,
                         "wall_time": 0.1})
    table = results_table(pd.DataFrame(rows))
    assert list(table["same_as"]) == ["", "base", ""] and list(table["rank"]) == [1.0, 1.0, 2.0]
    console = Console(width=120, record=True, force_terminal=True, color_system="standard")
    print_results(table, console)
    lines = console.export_text(styles=True).splitlines()
    bold = "\x1b[1m"
    assert bold in next(line for line in lines if "base" in line and "default" not in line)
    assert bold not in next(line for line in lines if "x=2" in line)


def _show_mean_cells(values: dict[str, list[float]], failed: dict[str, int] | None = None,
                     column: int = 3) -> dict[str, str]:
    """Per label, the mean cell (``column`` 7: the rank cell) ``show`` prints (with its styles) for one
    problem of the given per-run costs."""
    import pandas as pd
    from rich.console import Console

    from mtjo_bench.framework.show import print_results, results_table

    rows = []
    for pos, (lab, vals) in enumerate(values.items()):
        for r, v in enumerate(vals):
            rows.append({"experiment": "e", "problem": "p", "position": pos, "label": lab, "run": r, "key": f"{lab}{r}",
                         "status": "ok", "agent": 0, "fitness": v, "feasible": True, "total_evaluations": 10,
                         "wall_time": 0.1})
        for r in range(len(vals), len(vals) + (failed or {}).get(lab, 0)):
            rows.append({"experiment": "e", "problem": "p", "position": pos, "label": lab, "run": r, "key": f"{lab}{r}",
                         "status": "failed", "agent": -1, "fitness": float("nan"), "feasible": False,
                         "total_evaluations": 0, "wall_time": 0.1})
    console = Console(width=140, record=True, force_terminal=True, color_system="standard")
    print_results(results_table(pd.DataFrame(rows)), console)
    cells = [line.split("\u2502") for line in console.export_text(styles=True).splitlines() if "\u2502" in line]
    return {lab: cell[column] for lab in values for cell in cells if lab in cell[1]}  # algorithm, runs, mean, ...


def test_show_counts_failed_runs_like_infinite_ones_when_it_picks_the_leader():
    mean = _show_mean_cells({"mostly_failed": [0.0] * 3, "steady": [5.0, 6.0, 7.0] * 4, "worse": [8.0, 9.0, 10.0] * 4},
                            failed={"mostly_failed": 9})
    bold = "\x1b[1m"
    assert bold not in mean["mostly_failed"] and bold in mean["steady"] and bold not in mean["worse"]


def test_show_bolds_no_rank_of_a_label_with_more_failed_runs_than_another():
    # the rank of "flaky" is over the three runs it finished (where it is best): it cannot lead "steady"
    values = {"flaky": [0.0] * 3, "steady": [5.0, 6.0, 7.0] * 4, "worse": [8.0, 9.0, 10.0] * 4}
    rank = _show_mean_cells(values, failed={"flaky": 9}, column=7)
    bold = "\x1b[1m"
    assert "1.00" in rank["flaky"] and bold not in rank["flaky"], rank
    assert bold in rank["steady"] and bold not in rank["worse"], rank


def test_show_bolds_no_mean_when_the_leader_and_the_runner_up_print_the_same():
    mean = _show_mean_cells({"a": [1.0000001, 1.0000001], "b": [1.0000002, 1.0000002], "c": [3.0, 3.0]})
    assert not any("\x1b[1m" in cell for cell in mean.values()), mean


def test_show_marks_what_an_interrupted_experiment_has_not_stored_yet(tmp_path):
    """After an interrupt, a label with some of its runs shows k/N, a label with none a row of
    its own, a problem with none a line: the ranking over the complete blocks is not all there is."""
    import sqlite3

    from rich.console import Console

    from conftest import small_experiment
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment
    from mtjo_bench.framework.registry import get_host
    from mtjo_bench.framework.show import show_folder
    from mtjo_bench.framework.store import DB_NAME

    host = get_host()
    raw = small_experiment(runs=3, problem=None, problems=[{"name": "sphere", "params": {"dim": 3}},
                                                           {"name": "rastrigin", "params": {"dim": 3}}])
    del raw["problem"]
    run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))

    def shown() -> str:
        console = Console(width=160, record=True, color_system=None)
        show_folder(tmp_path, console)
        return console.export_text()

    complete = shown()
    assert "/3" not in complete and "k/N" not in complete and "no run stored yet" not in complete
    with sqlite3.connect(tmp_path / DB_NAME) as con:  # what an interrupt leaves: some runs not stored
        hashes = dict(con.execute("SELECT problem || ':' || label, config_hash FROM variants").fetchall())
        con.execute("DELETE FROM runs WHERE config_hash = ? AND run_index = 2", (hashes["sphere:TJO"],))
        con.execute("DELETE FROM runs WHERE config_hash = ?", (hashes["sphere:RS"],))
        con.execute("DELETE FROM runs WHERE config_hash IN (?, ?)", (hashes["rastrigin:TJO"], hashes["rastrigin:RS"]))
    text = shown()
    assert re.search(r"TJO\s+│\s+2/3 ", text) and re.search(r"RS\s+│\s+0/3 ", text), text
    assert "t: rastrigin: no run stored yet (2 label(s), 3 run(s) each)" in text
    assert "k/N = k of the N runs the experiment asks for are stored" in text


def test_show_lists_experiments_in_the_stores_order_as_the_report_does(tmp_path):
    from rich.console import Console

    from conftest import small_experiment
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment
    from mtjo_bench.framework.registry import get_host
    from mtjo_bench.framework.show import show_folder
    from mtjo_bench.framework.store import ResultStore

    host = get_host()
    for name in ("zeta", "alpha"):  # run in this order: not the alphabet's
        raw = small_experiment(runs=2)
        raw["name"] = name
        run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    console = Console(width=160, record=True, color_system=None)
    show_folder(tmp_path, console)
    text = console.export_text()
    with ResultStore(tmp_path, create=False) as store:
        assert store.experiments() == ["zeta", "alpha"]
    assert text.index("zeta: ") < text.index("alpha: "), text


def test_describe_shows_an_enum_parameter_by_its_values_and_list_a_preset_without_strategies():
    # the type read 'Init', the range '-', the default "<Init.population: 'population'>"; a preset with
    # no strategies read "preset of nm + . ..."
    import enum

    from pydantic import Field

    from mtjo_bench.framework.cli import preset_summary
    from mtjo_bench.framework.describe import parameter_rows
    from mtjo_bench.framework.optimizer import OptimizerParams
    from mtjo_bench.framework.registry import Preset

    class Init(str, enum.Enum):
        population = "population"
        axis = "axis"

    class P(OptimizerParams):
        init: Init = Field(Init.population, description="where to start")

    assert parameter_rows(P) == [("init", "str", "one of 'population', 'axis'", "'population'", "where to start")]
    bare = Preset(name="nm_plain", optimizer="nm")
    assert preset_summary(bare, "Nelder-Mead.") == "preset of nm (no strategies). Nelder-Mead."
