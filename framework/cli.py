"""The ``mtjo-bench`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import ConfigError, MtjoError

__all__ = ["main"]


def _cmd_list(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from .registry import Preset, get_host

    host = get_host()
    console = Console(width=args.width)
    for kind in ("optimizer", "strategy", "problem", "reporter"):
        reg = host.registry(kind)
        table = Table(title=f"{kind}s", title_justify="left", show_lines=False)
        table.add_column("name", no_wrap=True)
        table.add_column("package")
        table.add_column("plugin")
        table.add_column("description")
        for e in reg.entries():
            desc = e.summary
            if isinstance(e.obj, Preset):
                desc = f"preset of {e.obj.optimizer} + {', '.join(s for s, _ in e.obj.strategies)}. {desc}"
            table.add_row(e.name, e.package, e.plugin, desc)
        console.print(table)
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from .config import load_experiment
    from .runs import expand_runs

    exp = load_experiment(args.config)
    specs = expand_runs(exp)
    print(f"{args.config}: valid. experiment {exp.name!r}: {len(exp.problems)} problem(s) x "
          f"{len(exp.variants)} variant(s) x {exp.runs} runs = {len(specs)} runs "
          f"({len({s.key for s in specs})} distinct)")
    for v in exp.variants:
        strat = "+".join(n for n, _ in v.strategies) or "-"
        print(f"  {v.label:<40} optimizer={v.optimizer} strategies={strat} population={v.population}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from .config import load_experiment
    from .executors import make_executor
    from .experiment import run_experiment
    from .report import build_reports

    # validate every file before any run starts
    exps = [load_experiment(c) for c in args.config]
    if len(exps) > 1 and not args.out:
        raise ConfigError("--out: several experiment files go into one results folder; give --out DIR")
    names = [e.name for e in exps]
    if len(set(names)) != len(names):
        raise ConfigError(f"experiment names must differ within one results folder; got {names}")
    out = Path(args.out) if args.out else Path("results") / exps[0].name
    failures: list[str] = []
    progress = Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("runs"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
        disable=args.quiet,
    )
    failed_total = 0
    with progress:
        for exp in exps:
            task = None

            def on_start(n: int, skipped: int, exp=exp) -> None:
                nonlocal task
                if skipped and not args.quiet:
                    progress.console.print(f"{exp.name}: resuming, {skipped} run(s) already stored in {out}, {n} to go")
                task = progress.add_task(exp.name, total=n)

            def on_result(res, i: int, n: int) -> None:
                if res.status != "ok":
                    last = res.error.strip().splitlines()[-1] if res.error.strip() else "failed"
                    failures.append(f"{res.spec.experiment}: {res.spec.label} run {res.spec.run_index}: {last}")
                progress.update(task, completed=i)

            executor = make_executor(args.executor, jobs=args.jobs, scheduler=args.scheduler)
            summary = run_experiment(exp, out, executor, on_result=on_result, on_start=on_start)
            failed_total += summary.failed
            progress.console.print(
                f"{exp.name}: {summary.ok} run(s) done, {summary.failed} failed, {summary.skipped} already stored; "
                f"results in {out / 'results.sqlite'}")
    for f in failures:
        print(f"  failed: {f}", file=sys.stderr)
    if not args.no_report:
        reporters: list[str] = list(args.reporter or [])
        if not reporters:
            for exp in exps:
                reporters += [r for r in exp.reporters if r not in reporters]
        _print_reports(build_reports(out, reporters))
    return 1 if failed_total else 0


def _print_reports(paths: list[Path]) -> None:
    """The documents themselves, and a count of the figure and table files beside them."""
    docs = [p for p in paths if p.suffix in (".md", ".html") and p.parent.name not in ("tables", "figures")]
    for p in docs:
        print(f"report: {p}")
    if len(paths) > len(docs):
        print(f"        (+{len(paths) - len(docs)} figure and table files beside them)")


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import build_reports

    _print_reports(build_reports(args.dir, args.reporter or None))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .store import ResultStore

    with ResultStore(args.dir, create=False) as store:
        frame = {"runs": store.runs_frame, "history": store.history_frame}[args.table](args.experiment)
    target = Path(args.csv) if args.csv else Path(args.dir) / f"{args.table}.csv"
    frame.to_csv(target, index=False)
    print(f"wrote {len(frame)} rows to {target}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mtjo-bench", description="Reproducible metaheuristic benchmarking.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("list", help="list registered optimizers, strategies, problems and reporters")
    s.add_argument("--width", type=int, default=None, help="table width (default: terminal)")
    s.set_defaults(func=_cmd_list)
    s = sub.add_parser("validate", help="validate an experiment file without running it")
    s.add_argument("config")
    s.set_defaults(func=_cmd_validate)
    s = sub.add_parser("run", help="run (or resume) one or more experiments into one results folder")
    s.add_argument("config", nargs="+", help="experiment file(s); all are validated before any run starts")
    s.add_argument("--out", help="output folder (default: results/<experiment name>)")
    s.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    s.add_argument("--executor", default=None, choices=["serial", "process", "dask"],
                   help="where runs execute (default: process pool; serial in this process with --jobs 1)")
    s.add_argument("--scheduler", default=None, help="Dask scheduler address (with --executor dask)")
    s.add_argument("--reporter", action="append", help="reporter to build afterwards (repeatable)")
    s.add_argument("--no-report", action="store_true", help="do not build the report afterwards")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_run)
    s = sub.add_parser("report", help="build the report of a results folder")
    s.add_argument("dir")
    s.add_argument("--reporter", action="append", help="reporter to use (repeatable)")
    s.set_defaults(func=_cmd_report)
    s = sub.add_parser("export", help="export a results folder to CSV")
    s.add_argument("dir")
    s.add_argument("--table", choices=["runs", "history"], default="runs")
    s.add_argument("--experiment", default=None)
    s.add_argument("--csv", default=None, help="target file (default: DIR/<table>.csv)")
    s.set_defaults(func=_cmd_export)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "jobs", None) is not None and args.jobs < 1:
        print(f"mtjo-bench: error: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except MtjoError as e:
        print(f"mtjo-bench: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("mtjo-bench: interrupted; finished runs are stored, rerun the same command to resume",
              file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
