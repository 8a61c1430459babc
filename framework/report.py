"""Reporter contract: a reporter turns a results folder into report files."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import TYPE_CHECKING, Callable, ClassVar

if TYPE_CHECKING:  # pragma: no cover - the store (pandas) is loaded only when a report is built
    from .store import ResultStore

__all__ = ["Reporter", "build_reports", "DEFAULT_REPORTERS"]

#: reporters `mtjo-bench run` and `mtjo-bench report` use unless told otherwise
DEFAULT_REPORTERS: tuple[str, ...] = ("markdown",)


class Reporter(ABC):
    """Base class of every reporter plugin."""

    name: ClassVar[str] = ""

    @abstractmethod
    def build(self, store: "ResultStore", out_dir: Path) -> list[Path]:
        """Write report files for everything in ``store`` into ``out_dir``; return their paths."""


def build_reports(folder: str | Path, names: tuple[str, ...] | list[str] | None = None,
                  on_reporter: Callable[[str], None] | None = None) -> list[Path]:
    """Run the reporters ``names`` (default: those the stored experiments name) on ``folder``.

    ``on_reporter(name)`` is called as each reporter starts.
    """
    from .registry import get_host
    from .store import ResultStore

    host = get_host()
    with ResultStore(folder, create=False) as store:
        if not names:
            # the reporters named by the stored experiments, in order, else the defaults
            wanted: list[str] = []
            for exp in store.experiments():
                for n in store.experiment_config(exp).get("reporters", DEFAULT_REPORTERS):
                    if n not in wanted:
                        wanted.append(n)
            names = wanted or list(DEFAULT_REPORTERS)
        classes = [(n, host.reporters.get(n).obj) for n in names]  # unknown names fail before any work
        written: list[Path] = []
        for n, cls in classes:
            if on_reporter is not None:
                on_reporter(n)
            written.extend(cls().build(store, Path(folder)))
    return written
