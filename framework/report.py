"""Reporter contract: a reporter turns a results folder into report files."""

from __future__ import annotations

import contextlib
import os
import traceback
from abc import ABC, abstractmethod
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, ClassVar, NamedTuple

from . import blame
from .errors import ConfigError, PluginError, StoreError
from .locks import folder_lock
from .models import StrictModel

if TYPE_CHECKING:  # pragma: no cover - the store (pandas) is loaded only when a report is built
    from .registry import PluginHost
    from .store import ResultStore

__all__ = ["Reporter", "ReporterOptions", "ReporterFailure", "UniqueNames", "build_reports", "DEFAULT_REPORTERS",
           "FAILED_REPORTERS_DIR", "markdown_cell", "markdown_table", "incomplete_note"]

#: reporters `mtjo-bench run` and `mtjo-bench report` use unless told otherwise
DEFAULT_REPORTERS: tuple[str, ...] = ("markdown",)
#: folder (in the results folder) holding the traceback of each reporter whose last build failed
FAILED_REPORTERS_DIR = "failed_reporters"


class ReporterFailure(NamedTuple):
    """A reporter whose build raised or returned something other than a list of paths."""

    name: str
    #: one line: what went wrong and where, and the file holding the traceback
    message: str
    #: the whole traceback (also in ``FAILED_REPORTERS_DIR/<name>.txt`` of the folder)
    traceback: str


class UniqueNames:
    """File or folder names, one per owner, unique however ``slug`` folds the owners' parts.

    A slug folds case and punctuation, so two owners such as the labels "Sphere A" and
    "sphere-a" (or "a/b" and "a_b") would share a name and one would overwrite the other's
    files.  The first owner of a name keeps it; a different owner gets ``_2``, ``_3``, ...
    in the order the names are asked for (deterministic for a store).
    """

    def __init__(self, slug: Callable[..., str]) -> None:
        self._slug = slug
        self._owner: dict[str, tuple[str, ...]] = {}

    def __call__(self, *parts: str) -> str:
        base = name = self._slug(*parts)
        k = 2
        while self._owner.setdefault(name, parts) != parts:
            name, k = f"{base}_{k}", k + 1
        return name


def markdown_cell(text: object) -> str:
    """One Markdown table cell: ``|`` escaped and line breaks folded, so a label such as
    "A | B" cannot split a row into extra columns."""
    return str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\r", " ").replace("\n", " ")


def markdown_table(df: Any, cell: Callable[[Any], str] = str) -> str:
    """A pipe table of a DataFrame: header from its columns, ``cell(value)`` for every value,
    every header and cell passed through :func:`markdown_cell`."""
    cols = [markdown_cell(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for rec in df.itertuples(index=False):
        lines.append("| " + " | ".join(markdown_cell(cell(v)) for v in rec) + " |")
    return "\n".join(lines)


def incomplete_note(experiment: str, runs: Any, expected: dict[tuple[str, str, str], int]) -> str | None:
    """The sentence a report gives an experiment with fewer runs stored than it asks for (one
    interrupted or still running), or ``None`` when every run is stored.

    ``runs`` is a runs frame (:meth:`ResultStore.runs_frame`), ``expected`` is
    :meth:`ResultStore.expected_runs`; a run counts once, finished or failed."""
    want = {k: n for k, n in expected.items() if k[0] == experiment}
    if not want:
        return None
    mine = runs[runs["experiment"] == experiment]
    have = mine.groupby(["problem", "label"], sort=False)["run"].nunique().to_dict()
    stored = sum(min(int(have.get((prob, lab), 0)), n) for (_, prob, lab), n in want.items())
    total = sum(want.values())
    if stored >= total:
        return None
    empty = [f"{lab} on {prob}" for (_, prob, lab) in want if not have.get((prob, lab))]
    return (f"{experiment}: incomplete: {stored} of the {total} runs it asks for are stored (interrupted or still "
            "running; rerun the same `mtjo-bench run` command to finish it), so every finding on it is of the "
            "stored runs only" + (f"; no run stored yet of {', '.join(empty)}" if empty else "") + ".")


class ReporterOptions(StrictModel):
    """A reporter's options: an experiment file's ``[report_options.NAME]`` table.

    The base model has no field (a reporter without options rejects any key);
    a reporter subclasses it and sets ``Options`` to the subclass.  Values must have
    their declared types (:class:`~mtjo_bench.framework.models.StrictModel`).
    """


class Reporter(ABC):
    """Base class of every reporter plugin.

    Options are per experiment: each stored experiment carries its validated
    ``[analysis]`` and ``[report_options.NAME]`` tables, read with :meth:`analysis`
    and :meth:`options`.  A reporter is built with the keyword ``host``: the plugins
    of the session (a reporter that rebuilds a problem from a stored configuration
    looks it up there).
    """

    name: ClassVar[str] = ""
    Options: ClassVar[type[ReporterOptions]] = ReporterOptions
    #: processes the reporter may use to draw its figures (``None``: the cores this
    #: process may use); :func:`build_reports` sets it, a reporter is free to ignore it
    jobs: int | None = None

    @classmethod
    def option_faults(cls, options: dict[str, Any], labels: list[str], problems: list[str]) -> str | None:
        """What in this reporter's validated ``options`` (its ``[report_options.NAME]``) names something
        the experiment lacks, as "KEY...: fault; fix" (``validate`` and ``run`` refuse the file), or None.

        ``labels`` are the experiment's algorithm labels (sweep variants included), ``problems`` its
        problem labels.  Called once per experiment, before any run; the default finds nothing.
        """
        return None

    @staticmethod
    def analysis(config: dict[str, Any]) -> dict[str, Any]:
        """The stored experiment's resolved ``[analysis]`` (role, reference, base, alpha).

        ``config`` is :meth:`ResultStore.experiment_config`.  A store written before
        ``[analysis]`` existed gets the defaults: role sensitivity with sweeps, else
        comparison; reference the first algorithm; alpha 0.05.
        """
        found = config.get("analysis")
        if found:
            return dict(found)
        variants = config.get("variants") or []
        raw = config.get("raw", {})
        return {"role": "sensitivity" if raw.get("sweeps") else "comparison",
                "reference": variants[0]["label"] if variants else None, "base": None, "alpha": 0.05}

    def options(self, config: dict[str, Any]) -> ReporterOptions:
        """This reporter's validated options for one stored experiment (defaults if none are given)."""
        return self.Options.model_validate(config.get("report_options", {}).get(self.name, {}))

    #: optional outputs the reporter writes when asked (``"html"``: a self-contained HTML
    #: page and SVG figures, `mtjo-bench report DIR --html`); its constructor takes
    #: ``html=True`` then
    formats: ClassVar[frozenset[str]] = frozenset()

    @classmethod
    def prepare(cls) -> None:
        """Load what :meth:`build` will need (its modules, say) ahead of time.

        ``mtjo-bench report`` calls it while it rebuilds a folder's database from its
        archive (for the reporters named with ``--reporter``, else for every registered
        one), so the imports overlap the rebuild; an error here is raised when the
        reporter builds, and not at all if it does not.  The default does nothing; a
        reporter that imports its implementation lazily imports it here.
        """

    def __init__(self, *, host: "PluginHost") -> None:
        self.host = host

    @abstractmethod
    def build(self, store: "ResultStore", out_dir: Path) -> list[Path]:
        """Write report files for everything in ``store`` into ``out_dir``; return their paths."""


def _written(name: str, out: Any, folder: Path | None = None) -> list[Path]:
    """A reporter's return value as paths (any iterable of them), or a TypeError saying what it must
    return; a path that names no file (none, relative to ``folder`` either) is a FileNotFoundError."""
    if isinstance(out, (str, bytes, os.PathLike)) or not hasattr(out, "__iter__"):
        raise TypeError(f"build() returned {type(out).__name__} {out!r:.80}; it must return a list of the "
                        "paths of the files it wrote")
    out = list(out)
    bad = [p for p in out if not isinstance(p, (str, os.PathLike))]
    if bad:
        raise TypeError(f"build() returned a list holding {type(bad[0]).__name__} {bad[0]!r:.80}; every item "
                        "must be the path of a file it wrote")
    paths = [Path(p) for p in out]
    missing = [p for p in paths if not p.exists() and not (folder is not None and (folder / p).exists())]
    if missing:
        raise FileNotFoundError(f"build() returned {len(missing)} path(s) of no file, e.g. {str(missing[0])!r:.120}; "
                                "return the paths of the files it wrote")
    return paths


def _failure(name: str, e: BaseException, folder: Path, locate: bool = True) -> ReporterFailure:
    """Record a reporter's failure: its traceback in a file, and one line naming it (and, with
    ``locate``, the function, file and line of the reporter's code that raised: the deepest
    frame outside the framework, the standard library and installed libraries)."""
    text = "".join(traceback.format_exception(e))
    frames = traceback.extract_tb(e.__traceback__) if locate else []
    where = ""
    if frames:  # the reporter's own deepest line, else (no such frame) the line that raised
        where = f" ({blame.where(blame.plugin_frame(frames) or frames[-1])})"
    first = (str(e).strip().splitlines() or [""])[0]
    log = folder / FAILED_REPORTERS_DIR / f"{name}.txt"
    try:
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(text, encoding="utf-8")
        kept = f"; traceback in {log}"
    except OSError as err:  # the line still names the fault; the traceback goes with it
        kept = f"; its traceback could not be written to {log} ({err.strerror})"
    return ReporterFailure(name, f"reporter {name!r} failed: {type(e).__name__}: {first}{where}{kept}", text)


def _check_html(classes: list[tuple[str, Any]], host: "PluginHost") -> None:
    """Refuse ``html`` when none of the reporters writes HTML (it would silently do nothing)."""
    if not any("html" in cls.formats for _, cls in classes):
        can = [e.name for e in host.reporters.entries() if "html" in getattr(e.obj, "formats", ())]
        raise ConfigError(f"--html: none of the reporters {[n for n, _ in classes]} writes HTML; those that do: "
                          f"{', '.join(can) or 'none'}: add --reporter {can[0] if can else 'NAME'}")


def build_reports(folder: str | Path, names: tuple[str, ...] | list[str] | None = None, *,
                  host: "PluginHost", on_reporter: Callable[[str], None] | None = None,
                  html: bool = False, jobs: int | None = None,
                  on_failure: Callable[[ReporterFailure], None] | None = None,
                  on_stale: Callable[[tuple[int, int], tuple[int, int]], None] | None = None) -> list[Path]:
    """Run the reporters ``names`` of ``host`` (default: those the stored experiments name) on ``folder``.

    ``on_reporter(name)`` is called as each reporter starts; ``html`` asks the reporters
    that can (``"html" in formats``) for their HTML page and SVG figures too; ``jobs``
    is the number of processes a reporter may draw figures in (default: all cores).
    A folder with a results archive is reported from the archive's content
    (:func:`~mtjo_bench.framework.archive.archived_view`; ``on_stale`` is called when the
    folder's database holds other runs than its archive).

    A reporter that raises (or whose ``build`` does not return a list of paths) fails
    alone: the others still build.  Its traceback is written to
    ``FAILED_REPORTERS_DIR/<name>.txt`` in ``folder`` (removed when it next builds), and
    ``on_failure`` gets a :class:`ReporterFailure`; without ``on_failure`` the first
    failure's exception is raised once every reporter has had its turn.

    Two reports of one folder (two ``report`` commands, or one beside a ``run`` that builds
    its own) do not write its files at once: the second waits for the folder's lock.
    """
    from .archive import archived_view
    from .store import ResultStore

    # a missing folder is left to the store to name
    lock = folder_lock(folder) if Path(folder).is_dir() else contextlib.nullcontext()
    with lock, archived_view(folder, on_stale) as source, ResultStore(source, create=False) as store:
        absent: dict[str, str] = {}  # reporter -> the experiment naming it, for reporters no plugin provides
        if not names:
            # the reporters named by the stored experiments, in order, else the defaults
            wanted: list[str] = []
            for exp in store.experiments():
                for n in store.experiment_config(exp).get("reporters", DEFAULT_REPORTERS):
                    if n not in wanted and n not in host.reporters:
                        absent.setdefault(n, exp)
                    elif n not in wanted:
                        wanted.append(n)
            names = wanted or ([] if absent else list(DEFAULT_REPORTERS))
        classes = [(n, host.reporters.get(n).obj) for n in names]  # names asked for: unknown ones fail before any work
        if html and classes:
            _check_html(classes, host)
        written: list[Path] = []
        first: BaseException | None = None
        for n, exp in absent.items():  # the experiment's others are built; this one fails alone
            e = PluginError(f"{host.reporters.unknown_message(n)}; experiment {exp!r} names it and no installed "
                            "plugin provides it: install the package that does, or build the others by name "
                            "(--reporter NAME)")
            if on_failure is not None:
                on_failure(ReporterFailure(n, f"reporter {n!r} failed: {e}", str(e)))
            elif first is None:
                first = e
        for n, cls in classes:
            returned = False
            try:
                if on_reporter is not None:
                    on_reporter(n)
                rep = cls(host=host, html=True) if html and "html" in cls.formats else cls(host=host)
                rep.jobs = jobs
                out = rep.build(store, Path(folder))
                returned = True
                written.extend(_written(n, out, Path(folder)))
            except StoreError:
                raise  # the folder is at fault (a damaged results database), not this reporter
            except (Exception, SystemExit) as e:  # one reporter's fault: recorded, and the others still build
                failure = _failure(n, e, Path(folder), locate=not returned)  # a bad return: no framework line
                if on_failure is not None:
                    on_failure(failure)
                elif first is None:
                    first = e
                continue
            stale = Path(folder) / FAILED_REPORTERS_DIR
            (stale / f"{n}.txt").unlink(missing_ok=True)
            if stale.is_dir() and not any(stale.iterdir()):
                stale.rmdir()
        if first is not None:
            raise first
    return written
