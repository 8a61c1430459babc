"""Built-in reporters."""

from __future__ import annotations

from framework.hookspec import hookimpl

from .full import FullReport
from .markdown import MarkdownSummary
from .paper import PaperReport


@hookimpl
def mtjo_register_reporters(registry) -> None:
    registry.add(MarkdownSummary)
    registry.add(FullReport)
    registry.add(PaperReport)
