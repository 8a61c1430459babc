"""The ``mtjo-bench`` command line."""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import re
import stat
import sys
import threading
import warnings
from pathlib import Path
from typing import Any, Callable, NoReturn

from pydantic import ValidationError

from . import blame
from .config import format_validation_error, toml_value
from .errors import ConfigError, MtjoError, StoreError

__all__ = ["main"]


def escape(text: object) -> str:
    """``text`` shown as it is by rich (labels such as ``bbob[function=1]`` are not markup)."""
    from rich.markup import escape as rich_escape

    return rich_escape(str(text))


_PLURAL = {"optimizer": "optimizers", "strategy": "strategies", "problem": "problems", "reporter": "reporters"}


def _host():
    """The plugin host of this command: every installed plugin, found through entry points."""
    from .registry import get_host

    return get_host()


def preset_summary(preset: Preset, desc: str) -> str:
    """``list``'s description of a preset: what it is made of, then its own words."""
    strategies = ", ".join(s for s, _ in preset.strategies)
    made = f"preset of {preset.optimizer}" + (f" + {strategies}" if strategies else " (no strategies)")
    return f"{made}. {desc}" if desc else f"{made}."


def _cmd_list(args: argparse.Namespace) -> int:
    from rich.table import Table

    from .registry import Preset

    host = _host()
    console = _console(args.width)
    narrow = console.width < 120  # a four-column table squeezes the descriptions into slivers
    for kind in ("optimizer", "strategy", "problem", "reporter"):
        reg = host.registry(kind)
        rows = []
        for e in reg.entries():
            desc = e.summary
            if isinstance(e.obj, Preset):
                desc = preset_summary(e.obj, desc)
            rows.append((e.name, e.package, e.plugin, desc))
        if narrow:
            table = Table(title=_PLURAL[kind], title_justify="left", show_header=False, box=None,
                          padding=(0, 2, 0, 0))
            table.add_column("name", no_wrap=True, style="bold")
            table.add_column("description", overflow="fold")
            for name, package, plugin, desc in rows:
                table.add_row(escape(name), f"{escape(desc)}\n[dim]{escape(package)} · {escape(plugin)}[/dim]")
        else:
            table = Table(title=_PLURAL[kind], title_justify="left", show_lines=False)
            table.add_column("name", no_wrap=True)
            table.add_column("package", no_wrap=True)
            table.add_column("plugin", no_wrap=True)
            table.add_column("description")
            for row in rows:
                table.add_row(*map(escape, row))
        console.print(table)
        console.print()
    if host.broken:
        table = Table(title="broken plugins (skipped)", title_justify="left")
        for col in ("plugin", "entry point", "package", "error"):
            table.add_column(col)
        for b in host.broken:
            table.add_row(*map(escape, (b.name, b.entry_point, b.package, b.error)))
        console.print(table)
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from rich.table import Table

    from .library import builtin_root, builtins

    console = _console(args.width)
    titles = {"experiment": "experiments (mtjo-bench run NAME)",
              "environment": 'environments (environment = "NAME")', "fleet": 'fleets (fleet = "NAME")'}
    for kind, title in titles.items():
        table = Table(title=title, title_justify="left", show_header=False, box=None, padding=(0, 2, 0, 0))
        table.add_column("name", no_wrap=True, style="bold")
        table.add_column("description", overflow="fold")
        for b in builtins(kind):
            table.add_row(escape(b.name), escape(b.description))
        console.print(table)
        console.print()
    console.print(f"built-in files in {escape(str(builtin_root()))}; a path to your own file works everywhere a name does",
                  style="dim")
    return 0


def _changed_params(model: Any, given: dict[str, Any], start: str, end: str) -> str:
    """``given``'s entries that differ from ``model``'s defaults, as ``START k=v, ... END`` (empty
    when none). A parameter without a default always counts as given; the defaults are read
    without building the model, which a required parameter would refuse."""
    defaults = model.model_construct().model_dump(mode="json")
    changed = {k: val for k, val in given.items() if defaults.get(k, object()) != val}
    return (start + ", ".join(f"{k}={val!r}" for k, val in changed.items()) + end) if changed else ""


def _cmd_validate(args: argparse.Namespace) -> int:
    from .config import load_experiment
    from .runs import expand_runs

    host = _host()
    exp = load_experiment(args.config, host=host)
    _print_notes([exp])
    specs = expand_runs(exp)
    print(f"{args.config}: valid. experiment {exp.name!r}: {len(exp.problems)} problem(s) x "
          f"{len(exp.variants)} variant(s) x {exp.runs} runs = {len(specs)} runs "
          f"({len({s.key for s in specs})} distinct); comparison = {exp.comparison.name}, "
          f"bound_handling = {exp.bound_handling}")
    for v in exp.variants:
        # each strategy and the optimizer with the parameters that differ from their defaults
        strat = "+".join(n + _changed_params(host.strategies.get(n).obj.Params, sp, "{", "}")
                         for n, sp in v.strategies) or "-"
        b = v.budget or exp.budget
        budget = ", ".join(f"{k}={n}" for k, n in (("iterations", b.iterations), ("evaluations", b.evaluations))
                           if n is not None)
        shown = _changed_params(host.optimizers.get(v.optimizer).obj.Params, v.params, " params={", "}")
        print(f"  {v.label:<40} optimizer={v.optimizer}{shown} strategies={strat} population={v.population} "
              f"{budget}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from .config import load_experiment

    console = _console()
    steps = 2 if args.no_report else 3

    def step(i: int, text: str) -> None:
        console.print(f"[bold]step {i}/{steps}[/bold]: {escape(text)}", highlight=False)

    # validate every file and option before any run starts (and before the store is opened)
    if args.scheduler is not None and args.executor != "dask":
        raise ConfigError(f"--scheduler {args.scheduler}: a scheduler address is used only with --executor dask "
                          + (f"(got --executor {args.executor})" if args.executor else "(no --executor given)")
                          + "; add --executor dask or drop --scheduler")
    step(1, f"validating {len(args.config)} experiment file(s)")
    host = _host()
    exps = [load_experiment(c, host=host) for c in args.config]
    _print_notes(exps)
    if args.reporter:
        reporters = host.reporters
        for r in args.reporter:
            if r not in reporters:
                raise ConfigError(f"--reporter: {reporters.unknown_message(r)}")
    if args.no_report and (args.html or args.reporter):
        flag = "--html" if args.html else "--reporter"
        raise ConfigError(f"{flag}: says how to build the report, and --no-report builds none; drop one of them "
                          "(`mtjo-bench report DIR` builds it later)")
    if args.html and not args.no_report:  # checked now, not after the runs
        from .report import DEFAULT_REPORTERS, _check_html

        wanted = list(args.reporter or dict.fromkeys(r for e in exps for r in e.reporters)) or list(DEFAULT_REPORTERS)
        _check_html([(n, host.reporters.get(n).obj) for n in wanted], host)
    if args.out is not None and not args.out.strip():
        raise ConfigError(f"--out {args.out!r}: an empty folder name; give a folder, or drop --out to write to "
                          "results/<experiment name>")
    if len(exps) > 1 and not args.out:
        raise ConfigError("--out: several experiment files go into one results folder; give --out DIR")
    names = [e.name for e in exps]
    if len(set(names)) != len(names):
        raise ConfigError(f"experiment names must differ within one results folder; got {names}")
    out = Path(args.out) if args.out else Path("results") / exps[0].name
    # the store, statistics and report modules (pandas, scipy.stats: about 2 s of imports on
    # a 2-core machine) only once every input is valid, so a bad one is refused at once
    from .archive import has_archive, write_archive
    from .executors import make_executor
    from .experiment import run_experiment
    from .report import build_reports
    from .runs import package_version
    from .show import show_folder

    _restore(out, console)
    failures: list[str] = []
    report_failures: list = []
    started: list[str] = []  # the reporters that began to build
    progress = Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("runs"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
        console=console, disable=args.quiet,
    )
    failed_total = 0
    step(2, f"running {', '.join(names)} into {out}")
    with progress:
        for exp in exps:
            task = None

            def on_start(n: int, skipped: int, exp=exp) -> None:
                nonlocal task
                if skipped and not args.quiet:
                    progress.console.print(f"{exp.name}: resuming, {skipped} run(s) already stored in {out}, {n} to go",
                                           markup=False, highlight=False)
                # nothing to run: no bar of "0/0 runs, ETA -:--:--" (the result line says it)
                task = progress.add_task(escape(exp.name), total=n) if n else None

            def on_result(res, i: int, n: int) -> None:
                if res.status != "ok":
                    failures.append(_failure_line(res))
                if task is not None:
                    progress.update(task, completed=i)

            executor = make_executor(args.executor, host=host, jobs=args.jobs, scheduler=args.scheduler)
            if args.scheduler is not None:  # an unreachable scheduler is refused before the store is touched
                executor.connect()
            summary = run_experiment(exp, out, executor=executor, on_result=on_result, on_start=on_start,
                                     new_version=args.new_version)
            failed_total += summary.failed
            stored_as = f" (stored as {summary.name!r})" if summary.name and summary.name != exp.name else ""
            busy = ""
            if summary.busy:
                who = ", ".join(f"{n} by {p}" for p, n in summary.busy.items())
                busy = (f", {sum(summary.busy.values())} being computed by another mtjo-bench process ({who}); "
                        "rerun when it has finished to check")
            progress.console.print(
                f"{exp.name}{stored_as}: {summary.ok} run(s) done, {summary.failed} failed, "
                f"{summary.skipped} already stored{busy}; results in {out / 'results.sqlite'}", highlight=False, markup=False,
                soft_wrap=True)  # a path is not broken across lines
            if summary.other_builds:  # reused, not recomputed: the numbers of another code may differ
                made = ", ".join(f"{n} by {v}" for v, n in sorted(summary.other_builds.items()))
                print(f"mtjo-bench: warning: {exp.name}: {sum(summary.other_builds.values())} of the stored runs were "
                      f"made by another build of mtjo-bench ({made}; this is {package_version()}) and are reused as "
                      "they are; run into a new --out folder to recompute every run with this build",
                      file=sys.stderr)
    for f in failures:
        print(f"  failed: {f}", file=sys.stderr)
    if failures:
        print(f"  each failed run is stored with its traceback: mtjo-bench export {out} --table runs "
              "(column error); the exit code is 1", file=sys.stderr)
    if args.archive or has_archive(out) or args.archive_digits is not None:
        # before the report, which reads an archived folder's archive
        digits = {} if args.archive_digits is None else {"history_digits": args.archive_digits}
        console.print(f"archive: {write_archive(out, **digits)} (the compact, committable form of the results)",
                      highlight=False, markup=False)
    if not args.no_report:
        reporters: list[str] = list(args.reporter or [])
        if not reporters:
            for exp in exps:
                reporters += [r for r in exp.reporters if r not in reporters]
        step(3, f"building the report ({', '.join(reporters) or 'default reporters'})")
        def starting(name: str) -> None:
            started.append(name)
            console.print(f"  reporter {name} ...", highlight=False, markup=False)

        _print_reports(build_reports(out, reporters, host=host, on_reporter=starting, html=args.html,
                                     jobs=args.jobs, on_failure=report_failures.append))
    console.print()
    show_folder(out, console)
    _print_report_failures(report_failures, started)
    return 1 if failed_total or report_failures else 0


def _failure_line(res) -> str:
    """One failed run (a plugin's fault or its time limit) as one line: experiment, variant,
    problem and run index, then the error and the plugin's line that raised it."""
    after = f" (after {res.iterations} complete iteration(s))" if res.progress_known else ""
    own = blame.plugin_frame(blame.frames_of_text(res.error))  # the plugin's own deepest line, if any
    at = f" ({blame.where(own)})" if own is not None else ""
    spec = res.spec
    return (f"{spec.experiment}: {spec.label} on {spec.problem_label} run {spec.run_index}: "
            f"{_error_line(res.error)}{at}{after}")


def _error_line(text: str, limit: int = 300) -> str:
    """A stored traceback as one line: its last exception, the message folded onto the line.

    The exception is the first line that is not indented after the last
    "Traceback (most recent call last):" header (the frames and their source lines are
    indented, and a message line that looks like a frame comes after it).  The
    ``|`` and ``+`` margins of an exception group's sub-tracebacks are removed first,
    as are their separator lines and pydantic's "For further information visit" lines.
    A text that is no traceback (a timeout's message) is folded the same way.
    """
    import re

    group = "Exception Group Traceback" in (text or "")  # margins only an exception group's text has
    lines = []
    for line in (text or "").strip().splitlines():
        if group:
            line = re.sub(r"^ *[|+] ?", "", line) if re.match(r"^ *[|+]( |-|$)", line) else line
            if re.fullmatch(r"[-+]+[- \d+.]*", line.strip()):
                continue  # a separator between sub-exceptions
        if line.strip():
            lines.append(line)
    if not lines:
        return "failed"
    headers = [i for i, line in enumerate(lines) if "Traceback (most recent call last)" in line]
    start = 0
    if headers:
        start = next((i for i in range(headers[-1] + 1, len(lines)) if not lines[i][0].isspace()), headers[-1])
    words = " ".join(line.strip() for line in lines[start:] if not line.strip().startswith("For further information"))
    return words if len(words) <= limit else words[:limit - 3] + "..."


def _print_report_failures(failures: list, started: list[str]) -> None:
    """One line per failed reporter, after everything else; that the others (of the reporters
    ``started``) were built only when there were others."""
    for f in failures:
        print(f"  failed: {f.message}", file=sys.stderr)
    if failures:
        others = "the other reporters were built; " if len(set(started)) > len(failures) else ""
        print(f"  {others}the exit code is 1", file=sys.stderr)


def _print_notes(exps) -> None:
    for exp in exps:
        for note in exp.notes:
            print(f"warning: {note}", file=sys.stderr)


def _cmd_generate(args: argparse.Namespace, extra: list[str]) -> int:
    host = _host()
    able = [e.name for e in host.problems.entries() if e.obj.has_generator()]
    name = args.problem
    if name is None:
        if len(able) != 1:
            raise ConfigError(f"--problem: give the problem to generate for; problems with a generator: "
                              f"{', '.join(able) or 'none'}")
        name = able[0]
    if name not in host.problems:
        raise ConfigError(f"--problem: {host.problems.unknown_message(name)}")
    cls = host.problems.get(name).obj
    if not cls.has_generator():
        raise ConfigError(f"--problem {name!r} has no instance generator; problems with one: {', '.join(able) or 'none'}")
    options: dict[str, object] = {}
    given: dict[str, str] = {}  # the text of each option, as typed
    it = iter(extra)
    for tok in it:
        if not tok.startswith("--") or tok == "--":
            raise ConfigError(f"generate: expected an option --NAME VALUE, got {tok!r}")
        key, _, value = tok[2:].partition("=")
        if not _:
            value = next(it, None)
            if value is None:
                raise ConfigError(f"generate: option --{key} needs a value")
        whole = toml_value(value)  # a command-line value reads as the same text in TOML
        option = key.replace("-", "_")
        if option in given:
            raise ConfigError(f"generate: option --{key} is given twice ({given[option]} and {value}); give it once")
        given[option] = value
        options[option] = ([toml_value(v) for v in value.split(",")]
                           if "," in value and isinstance(whole, str) else whole)
    if not args.out.strip():  # checked before the instance is generated
        raise ConfigError(f"--out {args.out!r}: an empty folder name; give the folder for the three files")
    out = Path(args.out)
    if any(p.exists() and not p.is_dir() for p in (out, *out.parents)):
        raise ConfigError(f"--out {out}: not a folder (a file has that name or holds it); give a folder for the "
                          "three files (it is created if missing)")
    try:
        files = cls.generate(options)
    except ValidationError as e:
        raise ConfigError(" ".join(format_validation_error("generate", "", e, None).split("\n"))) from None
    existing = [n for n in files if (out / n).exists()]
    if existing and not args.force:
        raise ConfigError(f"--out {out}: {', '.join(existing)} already exist; choose another folder or add --force")
    done: list[str] = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for fname, text in files.items():
            _write_in_place(out / fname, lambda path, text=text: path.write_text(text, encoding="utf-8"))
            done.append(fname)
            print(f"wrote {out / fname}")
    except OSError as e:
        kept = f" ({', '.join(done)} written before it)" if done else ""
        raise ConfigError(f"--out {out}: cannot write there ({e.strerror or e}){kept}; choose a writable "
                          "folder") from None
    return 0


def _print_reports(paths: list[Path]) -> None:
    """The documents themselves, and a count of the figure and table files beside them."""
    docs = [p for p in paths if p.suffix in (".md", ".html") and p.parent.name not in ("tables", "figures")]
    for p in docs:
        print(f"report: {p}")
    if docs and len(paths) > len(docs):
        print(f"        (+{len(paths) - len(docs)} figure and table files beside them)")
    elif paths and not docs:  # a reporter writing only data files (CSV, ...): say where they are
        where = Path(os.path.commonpath([p.resolve().parent for p in paths]))
        print(f"report: {len(paths)} file(s) in {where}" if len(paths) > 1 else f"report: {paths[0]}")


def _restore(folder: str | Path, console=None, while_restoring: Callable[[], None] | None = None) -> None:
    """Rebuild a folder's results database from its committed archive when only the archive is there.

    ``while_restoring`` runs in this process meanwhile, and only when there is a
    rebuild to overlap (a folder with its database skips it).  The rebuild runs in a forked
    process where the platform can fork (a thread elsewhere, where only the
    decompression and SQLite's work leave the interpreter to the imports), so the
    imports and the rebuild take one core each.  Its error, if it fails, is raised
    after the rebuild has finished (a failed rebuild's error then only if
    ``while_restoring`` succeeded).
    """
    import multiprocessing

    from .archive import archive_path, restore_if_needed
    from .store import DB_NAME

    src = archive_path(folder)
    if while_restoring is None or src is None or (Path(folder) / DB_NAME).exists():
        n = restore_if_needed(folder)  # nothing to rebuild (or nothing to do beside it)
    elif "fork" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("fork")
        receive, send = ctx.Pipe(duplex=False)
        sys.stdout.flush()  # the child would write out its copy of anything still buffered
        sys.stderr.flush()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # fork beside BLAS threads: the child only rebuilds
            worker = ctx.Process(target=_rebuild_in_child, args=(str(folder), send), name="mtjo-restore", daemon=True)
            worker.start()
        send.close()
        try:
            while_restoring()
        finally:
            try:
                kind, value = receive.recv()
            except EOFError:  # the process died without a word (killed, out of memory)
                kind, value = "died", None
            worker.join()
            receive.close()
        if kind == "died":
            raise StoreError(f"{folder}: rebuilding results.sqlite from {src.name} stopped (the rebuilding process "
                             f"ended with code {worker.exitcode}); rerun the command")
        if kind == "error":
            raise value
        n = value
    else:
        outcome: dict[str, Any] = {}

        def rebuild() -> None:
            try:
                outcome["runs"] = restore_if_needed(folder)
            except BaseException as e:  # raised again in the calling thread, below
                outcome["error"] = e

        thread = threading.Thread(target=rebuild, name="mtjo-restore", daemon=True)
        thread.start()
        try:
            while_restoring()
        finally:
            thread.join()
        if "error" in outcome:
            raise outcome["error"]
        n = outcome["runs"]
    if n is not None:
        msg = f"{folder}: rebuilt results.sqlite from {src.name if src else 'its archive'} ({n} runs)"
        console.print(msg, highlight=False, markup=False) if console is not None else print(msg)


def _rebuild_in_child(folder: str, send) -> None:
    """The forked rebuild of :func:`_restore`: sends ("runs", n) or ("error", exception)."""
    import pickle

    from .archive import restore_if_needed

    try:
        send.send(("runs", restore_if_needed(folder)))
    except BaseException as e:  # raised again in the parent, which reports it
        try:
            pickle.loads(pickle.dumps(e))  # what the parent will receive must rebuild there
        except Exception:  # an exception that does not survive pickling: its text
            e = RuntimeError(f"{type(e).__name__}: {e}")
        send.send(("error", e))
    finally:
        send.close()


def _load_report_modules() -> None:
    """SciPy's statistics, which every report needs (imported while an archive is rebuilt;
    pandas is loaded already, with the archive module)."""
    from . import stats  # noqa: F401


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import build_reports

    host = _host()
    failed: dict[str, Exception] = {}

    def prepare() -> None:
        # while a fresh clone's database is rebuilt: the statistics and the reporters' own
        # modules (matplotlib, ...), which would otherwise load after it.  Without --reporter
        # the reporters the experiments name are not known yet: all are prepared, and a
        # failure waits for its reporter, which raises it when (and only if) it builds
        _load_report_modules()
        for name in args.reporter or host.reporters.names():
            if name in host.reporters:
                try:
                    host.reporters.get(name).obj.prepare()
                except Exception as e:
                    failed[name] = e

    started: list[str] = []

    def starting(name: str) -> None:
        started.append(name)
        if name in failed:
            raise failed[name]

    _restore(args.dir, while_restoring=prepare)
    report_failures: list = []

    def stale(here: tuple[int, int], archived: tuple[int, int]) -> None:
        from .archive import ARCHIVE_NAME

        print(f"warning: {args.dir}: its database holds {here[0]} runs ({here[1]} finished), its archive "
              f"{ARCHIVE_NAME} {archived[0]} ({archived[1]} finished): the report is built from the archive (what a "
              "clone rebuilds), while show and export read the database. Rerun the run command with --archive "
              "to bring the archive up to date.", file=sys.stderr)

    _print_reports(build_reports(args.dir, args.reporter or None, host=host, on_reporter=starting, html=args.html,
                                 jobs=args.jobs, on_failure=report_failures.append, on_stale=stale))
    _print_report_failures(report_failures, started)
    return 1 if report_failures else 0


#: what to do about a path the system refuses, by errno
_PATH_FIXES = {
    errno.ENAMETOOLONG: "give a shorter path (most file systems allow 255 bytes per name, 4096 in all)",
    errno.EACCES: "make it readable (and its folder writable where results go) or give another path",
    errno.EPERM: "make it readable (and its folder writable where results go) or give another path",
    errno.ELOOP: "the path is a loop of symbolic links; give the real path",
    errno.EIO: "the device failed to read or write it; check the disk, or give a regular file elsewhere",
}


def _path_fault(e: OSError) -> str | None:
    """One line for a path the system refuses (too long, no permission, a symlink loop, a failing
    device), as bad input; None for any other OS error (not the input's fault: raised as it is)."""
    fix = _PATH_FIXES.get(e.errno)
    if fix is None or e.filename is None:  # no path to name: not a bad input of the user's
        return None
    shown = " -> ".join(_short_path(str(n)) for n in (e.filename, e.filename2) if n is not None)
    return f"{shown}: {e.strerror or e}; {fix}"


def _short_path(name: str) -> str:
    return name if len(name) <= 120 else f"{name[:60]}...{name[-40:]} ({len(name)} characters)"


def _write_in_place(target: Path, write: Callable[[Path], object]) -> None:
    """``write(path)`` to a file beside ``target``, then moved onto it: a full disk or a failure
    midway leaves no truncated file.  On ``OSError`` the partial file is removed (where the folder
    allows it) and the error raised."""
    try:
        mode = target.stat().st_mode
    except OSError:  # not there yet (or not reachable: the write below says why)
        mode = None
    if mode is not None and not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
        # a FIFO, a terminal or a device (/dev/stdout): written into, never replaced by a regular file
        write(target)
        return
    partial = target.with_name(f".{target.name}.partial")
    try:
        write(partial)
        os.replace(partial, target)
    except OSError:
        with contextlib.suppress(OSError):  # a read-only folder refuses the clean-up too
            partial.unlink(missing_ok=True)
        raise


def _refuse_results_file(target: Path) -> None:
    """Refuse a CSV target that would overwrite a results database or archive (this folder's or
    another's): the runs in it would be lost."""
    from .archive import ARCHIVE_NAME
    from .store import DB_NAME

    named = target.name in (DB_NAME, f"{DB_NAME}-wal", f"{DB_NAME}-shm", ARCHIVE_NAME)
    sqlite = False
    if target.is_file():
        try:
            with open(target, "rb") as f:
                sqlite = f.read(16) == b"SQLite format 3\x00"
        except OSError:
            pass
    if named or sqlite:
        raise ConfigError(f"--csv {target}: that file holds stored results (a results database or archive), "
                          "which the CSV would overwrite; give another file name, e.g. --csv runs.csv")


def _stored_experiment(store, name: str | None) -> None:
    """Refuse ``--experiment NAME`` that ``store`` does not hold (None: every experiment)."""
    if name is not None and name not in store.experiments():
        raise ConfigError(f"--experiment: no experiment {name!r} in {store.path}; "
                          f"stored: {', '.join(store.experiments()) or 'none'}")


def _cmd_export(args: argparse.Namespace) -> int:
    from .store import ResultStore

    if args.format == "ioh" and (args.csv is not None or args.table is not None):
        flag = "--csv" if args.csv is not None else "--table"
        raise ConfigError(f"{flag}: only with --format csv (IOHprofiler files hold every run's trace); "
                          "drop it, or give --format csv")
    table = args.table or "runs"
    if args.format == "csv" and args.to is not None:
        raise ConfigError(f"--to {args.to}: only with --format ioh (a folder); "
                          f"a CSV file goes where --csv says, e.g. --csv {Path(args.to) / f'{table}.csv'}")
    _restore(args.dir)
    if args.format == "ioh":
        from .ioh_export import export_ioh

        to = Path(args.to) if args.to else None
        if to is not None and any(p.exists() and not p.is_dir() for p in (to, *to.parents)):
            raise ConfigError(f"--to {args.to}: not a folder (a file has that name or holds it); give a folder "
                              "to write the IOHprofiler files into (it is created if missing)")
        with ResultStore(args.dir, create=False) as store:
            _stored_experiment(store, args.experiment)
            where = Path(args.to) if args.to else Path(args.dir) / "ioh"
            try:
                done = export_ioh(store, where, args.experiment)
            except OSError as e:
                raise ConfigError(f"--to {where}: cannot write the IOHprofiler files there ({e.strerror}); choose a "
                                  "writable folder with --to") from None
        print(f"wrote {done.runs} runs in IOHprofiler format ({done.files} files) to {done.folder}"
              + (f"; left out {done.skipped} runs without a known optimum or not finished" if done.skipped else ""))
        for prob, (n, lowest) in done.below_optimum.items():
            print(f"mtjo-bench: warning: {prob}: {n} run(s) reached a feasible value below the problem's "
                  f"optimum() (lowest f - f_opt {lowest:.6g}), so that optimum is wrong and their y (f - f_opt) "
                  "goes below 0; written as stored: fix optimum() (`mtjo-bench check PROBLEM` tests it)",
                  file=sys.stderr)
        return 0
    target = Path(args.csv) if args.csv else Path(args.dir) / f"{table}.csv"
    _refuse_results_file(target)
    # salvage: read past damaged rows (skipped and counted) so intact runs can be saved
    with ResultStore(args.dir, create=False, salvage=True) as store:
        if not target.parent.is_dir():
            raise ConfigError(f"--csv {target}: folder {target.parent} does not exist; create it or give another path")
        _stored_experiment(store, args.experiment)
        frame = {"runs": store.runs_frame, "history": store.history_frame}[table](args.experiment)
        damaged = {t: len(k) for t, k in store.damaged.items()}
        problems = list(store.problems)
    target = target.resolve()  # through a symlink: its target is written, the link kept
    try:
        _write_in_place(target, lambda path: frame.to_csv(path, index=False))
    except OSError as e:
        raise ConfigError(f"--csv {target}: cannot write ({e.strerror or e}); choose a writable path") from None
    print(f"wrote {len(frame)} rows to {target}")
    if damaged or problems:
        what = [f"skipped {n} damaged {t} row(s)" for t, n in damaged.items()] + problems
        print(f"mtjo-bench: warning: {Path(args.dir) / 'results.sqlite'} is damaged ({'; '.join(what)}); "
              "the CSV holds every run that could be read", file=sys.stderr)
        return 1
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from .show import show_folder

    _restore(args.dir)
    show_folder(args.dir, _console(args.width), args.experiment)
    return 0


def _cmd_describe(args: argparse.Namespace) -> int:
    from .describe import describe

    describe(args.name, _console(args.width), _host())
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    import json

    from rich.table import Table

    from mtjo_bench.testing import check_plugin

    params = None
    if args.params is not None:
        try:
            params = json.loads(args.params)
        except json.JSONDecodeError as e:
            raise ConfigError(f"--params {args.params!r}: not JSON ({e.msg}); give an object, e.g. "
                              "--params '{\"dim\": 5}'") from None
        if not isinstance(params, dict):
            raise ConfigError(f"--params {args.params!r}: give a JSON object, e.g. --params '{{\"dim\": 5}}'")
    console = _console(args.width)
    results = check_plugin(args.name, host=_host(), params=params)
    if not results:
        console.print(f"{args.name}: a reporter; reporters have no contract checks", markup=False)
        return 0
    table = Table(title=f"contract checks of {args.name}", title_justify="left")
    for col in ("kind", "check", "verdict", "detail"):
        table.add_column(col, overflow="fold", no_wrap=col in ("kind", "check", "verdict"))
    colour = {"pass": "green", "FAIL": "red", "not exercised": "yellow"}
    for r in results:
        table.add_row(escape(r.kind), escape(r.check), f"[{colour[r.verdict]}]{r.verdict}[/{colour[r.verdict]}]",
                      escape(r.detail))
    console.print(table)
    failed = sum(not r.passed for r in results)
    open_ = [r.check for r in results if r.verdict == "not exercised"]
    idle = f"; not exercised: {', '.join(open_)} (neither passed nor failed)" if open_ else ""
    console.print(f"{args.name}: {len(results) - failed - len(open_)} of {len(results)} checks passed{idle}",
                  highlight=False, markup=False)
    return 1 if failed else 0


def _warn_broken_plugins() -> None:
    """Name each plugin that failed to load, once, before the command runs."""
    for b in _host().broken:
        print(f"mtjo-bench: warning: {b.message}", file=sys.stderr)


class _Parser(argparse.ArgumentParser):
    """argparse with a usage error in one line (the choice it was closest to, and where the help is)."""

    def error(self, message: str) -> NoReturn:
        import difflib

        hint = ""
        # the value in single quotes, or double ones when it holds a single quote
        bad = re.search(r"invalid choice: (?:'([^']*)'|\"([^\"]*)\") \(choose from (.*)\)$", message)
        if bad:  # the choices are quoted or not, by Python version
            value = bad.group(1) if bad.group(1) is not None else bad.group(2)
            choices = re.findall(r"'([^']*)'", bad.group(3)) or [c.strip() for c in bad.group(3).split(",")]
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
        elif "invalid int value" in message:
            hint = "; give a whole number"
        elif message.startswith("unrecognized arguments: "):
            options = [o for a in self._actions for o in a.option_strings if o.startswith("--")]
            unknown = [t.split("=")[0] for t in message.split(": ", 1)[1].split() if t.startswith("--")]
            close = next((m[0] for t in unknown if (m := difflib.get_close_matches(t, options, n=1))), None)
            hint = f"; did you mean {close}?" if close else ""
        self.exit(2, f"{self.prog}: error: {message}{hint} (`{self.prog} --help` lists the options)\n")


def build_parser() -> argparse.ArgumentParser:
    from mtjo_bench import __version__

    p = _Parser(prog="mtjo-bench", description="Reproducible metaheuristic benchmarking.")
    p.add_argument("--version", action="version", version=f"mtjo-bench {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("list", help="list registered optimizers, strategies, problems and reporters")
    s.add_argument("--width", type=int, default=None, help="table width (default: terminal)")
    s.set_defaults(func=_cmd_list)
    s = sub.add_parser("scenarios", help="list the built-in experiments, environments and fleets (usable by name)")
    s.add_argument("--width", type=int, default=None, help="table width (default: terminal)")
    s.set_defaults(func=_cmd_scenarios)
    s = sub.add_parser("validate", help="validate an experiment file without running it")
    s.add_argument("config")
    s.set_defaults(func=_cmd_validate)
    s = sub.add_parser("run", help="run (or resume) one or more experiments into one results folder")
    s.add_argument("config", nargs="+", help="experiment file(s) or built-in name(s) such as demo; all are "
                   "validated before any run starts")
    s.add_argument("--out", help="output folder (default: results/<experiment name>)")
    s.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    s.add_argument("--executor", default=None, choices=["serial", "process", "dask"],
                   help="where runs execute (default: process pool; serial in this process with --jobs 1)")
    s.add_argument("--scheduler", default=None, help="Dask scheduler address (with --executor dask)")
    s.add_argument("--reporter", action="append", help="reporter to build afterwards (repeatable)")
    s.add_argument("--no-report", action="store_true", help="do not build the report afterwards")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--new-version", action="store_true",
                   help="if the folder holds another configuration under the same name, store this one "
                        "as NAME.v2 (.v3, ...) beside it instead of refusing; both are reported")
    s.add_argument("--html", action="store_true", help="also a self-contained report.html and SVG figures")
    s.add_argument("--archive", action="store_true", help="also write results.jsonl.xz, the compact form "
                   "to commit (kept current without the flag in a folder that has one)")
    s.add_argument("--archive-digits", type=int, default=None, metavar="N",
                   help="keep the histories' best-so-far values to N significant digits (3-17) in the archive "
                        "(implies --archive; kept by later rewrites; default: lossless)")
    s.set_defaults(func=_cmd_run)
    s = sub.add_parser("report", help="build the report of a results folder")
    s.add_argument("dir")
    s.add_argument("--reporter", action="append", help="reporter to use (repeatable)")
    s.add_argument("--html", action="store_true", help="also a self-contained report.html and SVG figures")
    s.add_argument("--jobs", type=int, default=None, help="processes to draw the figures in (default: all cores)")
    s.set_defaults(func=_cmd_report)
    s = sub.add_parser("generate", help="write a generated problem instance (scenario, fleet, certificate)",
                       description="Options after the known ones go to the problem's generator, e.g. "
                                   "mtjo-bench generate --uavs 8 --seed 3 --out inst/ (docs/offshore.md)")
    s.add_argument("--out", required=True, help="folder for the instance files")
    s.add_argument("--problem", default=None, help="problem to generate for (default: the only one with a generator)")
    s.add_argument("--force", action="store_true", help="overwrite existing files")
    s.set_defaults(func=_cmd_generate, takes_extra=True)
    s = sub.add_parser("export", help="export a results folder to CSV or to IOHprofiler files")
    s.add_argument("dir")
    s.add_argument("--format", choices=["csv", "ioh"], default="csv",
                   help="csv: one table; ioh: IOHprofiler files (IOHanalyzer, iohinspector)")
    s.add_argument("--to", default=None, help="with --format ioh: target folder (default: DIR/ioh)")
    s.add_argument("--table", choices=["runs", "history"], default=None,
                   help="with --format csv: one row per run and agent (runs, the default) or per history point")
    s.add_argument("--experiment", default=None)
    s.add_argument("--csv", default=None, help="with --format csv: target file (default: DIR/<table>.csv)")
    s.set_defaults(func=_cmd_export)
    s = sub.add_parser("show", help="print a results folder as one table per problem (who won)")
    s.add_argument("dir")
    s.add_argument("--experiment", default=None, help="only this experiment of the folder")
    s.add_argument("--width", type=int, default=None, help="table width (default: terminal)")
    s.set_defaults(func=_cmd_show)
    s = sub.add_parser("describe", help="an optimizer's, strategy's, problem's or reporter's parameters, "
                       "package and references")
    s.add_argument("name")
    s.add_argument("--width", type=int, default=None, help="table width (default: terminal)")
    s.set_defaults(func=_cmd_describe)
    s = sub.add_parser("check", help="run the framework's contract checks on an installed optimizer, strategy "
                       "or problem (exit 1 if one fails)")
    s.add_argument("name")
    s.add_argument("--params", default=None, help="the plugin's params as a JSON object (default: an "
                   "optimizer's or strategy's defaults, a problem's example)")
    s.add_argument("--width", type=int, default=None, help="table width (default: terminal)")
    s.set_defaults(func=_cmd_check)
    return p


class _Terminated(KeyboardInterrupt):
    """SIGTERM, turned into the interruption Ctrl-C raises: the same clean stop (pools shut
    down, finished runs already stored), a message, and exit code 143."""

    #: a signal's, not a plugin's: the serial executor lets it stop the experiment
    from_signal = True


def _on_sigterm(signum, frame) -> None:
    raise _Terminated


def _default_sigterm_in_child() -> None:
    """A forked child (a figure pool's worker, the archive rebuild) gets SIGTERM's default
    back: ``Pool.terminate`` ends it with SIGTERM, which must not raise in it."""
    import signal

    if signal.getsignal(signal.SIGTERM) is _on_sigterm:
        try:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
        except ValueError:  # pragma: no cover - not the child's main thread
            pass


if hasattr(os, "register_at_fork"):  # it acts only while main() has its handler in place
    os.register_at_fork(after_in_child=_default_sigterm_in_child)


#: columns of the tables written to a file or pipe when COLUMNS does not say (rich's default, 80,
#: cut the last columns of the wider tables)
_FILE_WIDTH = 160
#: the narrowest --width a table of this tool can be drawn in
_MIN_WIDTH = 40


def _console(width: int | None = None):
    """A rich console ``width`` columns wide (default: the terminal's; a file or pipe: ``COLUMNS``, else 160)."""
    from rich.console import Console

    if width is None and "COLUMNS" not in os.environ and not sys.stdout.isatty():
        width = _FILE_WIDTH
    return Console(width=width)


def _subparser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """The parser of ``command`` (a subcommand of ``parser``)."""
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]


def _repeated_option(parser: argparse.ArgumentParser, command: str, argv: list[str]) -> str | None:
    """The first single-value option of ``command`` that ``argv`` gives more than once, else None."""
    for action in _subparser(parser, command)._actions:
        if type(action) is not argparse._StoreAction:  # flags and repeatable (append) options may repeat
            continue
        seen = sum(1 for tok in argv for opt in action.option_strings if tok == opt or tok.startswith(opt + "="))
        if seen > 1:
            return action.option_strings[-1]
    return None


def main(argv: list[str] | None = None) -> int:
    # pydantic warns, in several lines, when it dumps a default that breaks its own field's type; every
    # such default is said in one line (validate and run refuse it, describe and check warn of it)
    warnings.filterwarnings("ignore", message="Pydantic serializer warnings", category=UserWarning)
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "takes_extra", False):  # the command's own help lists what it takes
        _subparser(parser, args.command).error(f"unrecognized arguments: {' '.join(extra)}")
    twice = _repeated_option(parser, args.command, sys.argv[1:] if argv is None else argv)
    if twice is not None:  # argparse keeps the last value without a word
        print(f"mtjo-bench {args.command}: error: option {twice} is given twice; give it once", file=sys.stderr)
        return 2
    if getattr(args, "jobs", None) is not None and args.jobs < 1:
        print(f"mtjo-bench: error: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return 2
    width = getattr(args, "width", None)
    if width is not None and width < _MIN_WIDTH:
        print(f"mtjo-bench: error: --width {width}: tables need at least {_MIN_WIDTH} columns; give "
              f"--width {_MIN_WIDTH} or more, or leave it out (the terminal's width)", file=sys.stderr)
        return 2
    digits = getattr(args, "archive_digits", None)
    if digits is not None and not 3 <= digits <= 17:
        print(f"mtjo-bench: error: --archive-digits must be 3-17 significant digits, got {digits}; "
              "leave it out for a lossless archive", file=sys.stderr)
        return 2
    import signal

    previous = None
    # a handler needs the main thread; a caller's SIG_IGN (or a handler set from C) is left alone
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) not in (signal.SIG_IGN, None):
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        if args.command != "export":  # export reads the store only; every other command needs plugins
            _warn_broken_plugins()
        if getattr(args, "takes_extra", False):
            return int(args.func(args, extra))
        return int(args.func(args))
    except _Terminated:
        what = ("finished runs are stored, rerun the same command to resume" if args.command == "run"
                else "rerun the same command")
        print(f"mtjo-bench: terminated (SIGTERM); {what}", file=sys.stderr)
        return 143
    except MtjoError as e:
        # several errors (a file's every bad field) are one line each, each a whole error line
        print("\n".join(f"mtjo-bench: error: {line}" for line in str(e).splitlines() or [""]), file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except OSError as e:
        line = _path_fault(e)
        if line is None:
            raise
        print(f"mtjo-bench: error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        what = ("finished runs are stored, rerun the same command to resume" if args.command == "run"
                else "rerun the same command")
        print(f"mtjo-bench: interrupted; {what}", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if argv is None and threading.current_thread() is threading.main_thread():
            # the console script: its work is done and the exit code is chosen; a signal in the
            # interpreter's last moments (flushing, tearing modules down) must not replace that code
            # with a death by signal or a traceback
            for sig in (signal.SIGTERM, signal.SIGINT):
                if signal.getsignal(sig) is not None:
                    signal.signal(sig, signal.SIG_IGN)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
