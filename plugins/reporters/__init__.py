"""Built-in reporters.

The report modules (statistics, matplotlib, scikit-posthocs) are imported when a
report is built, not when plugins are discovered: every worker process discovers
plugins, and none of them builds reports.
"""

from __future__ import annotations

import importlib
from typing import Any
from pathlib import Path

from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.report import Reporter, ReporterOptions

from .options import FullOptions, PaperOptions, paper_option_faults


def _lazy(name: str, target: str, summary: str, options: type[ReporterOptions] = ReporterOptions,
          formats: frozenset[str] = frozenset(), option_faults: Any = None) -> type[Reporter]:
    """A reporter class that imports its implementation (``module:Class``) when it builds."""
    module, attr = target.split(":")

    def __init__(self, *, host: Any, html: bool = False) -> None:
        self.host, self.html = host, html

    def build(self, store, out_dir: Path) -> list[Path]:
        impl = getattr(importlib.import_module(module), attr)
        rep = impl(host=self.host, html=True) if self.html else impl(host=self.host)
        rep.jobs = self.jobs
        return rep.build(store, out_dir)

    def prepare(cls) -> None:
        importlib.import_module(module)

    extra = {"option_faults": classmethod(lambda cls, *a: option_faults(*a))} if option_faults else {}
    return type(attr, (Reporter,), {"name": name, "__doc__": summary, "Options": options, "__init__": __init__,
                                    "build": build, "prepare": classmethod(prepare), "__module__": __name__,
                                    "target": target, "formats": formats, **extra})


MarkdownSummary = _lazy("markdown", "mtjo_bench.plugins.reporters.markdown:MarkdownSummary",
                        "summary.md: per experiment and problem, the fitness statistics of every algorithm.")
FullReport = _lazy("full", "mtjo_bench.plugins.reporters.full:FullReport",
                   "report/report.md with headline findings, all tables and figures (--html: also a "
                   "self-contained report.html and SVG figures).", FullOptions, frozenset({"html"}))
PaperReport = _lazy("paper", "mtjo_bench.plugins.reporters.paper:PaperReport",
                    "The full report plus the comparison with a published paper's tables, claim by claim.",
                    PaperOptions, frozenset({"html"}), paper_option_faults)
FleetReport = _lazy("fleets", "mtjo_bench.plugins.reporters.fleets:FleetReport",
                    "fleets.md: feasible-run rates, costs of feasible runs and wall time by fleet size, algorithm and rule.")
FixedTargetReport = _lazy("fixed_target", "mtjo_bench.plugins.reporters.fixed_target:FixedTargetReport",
                          "fixed_target/fixed_target.md: runtime ECDFs (per function, aggregated), ERT and "
                          "fixed-budget errors for problems with a known optimum.")


@hookimpl
def mtjo_register_reporters(registry) -> None:
    registry.add(MarkdownSummary)
    registry.add(FullReport)
    registry.add(PaperReport)
    registry.add(FleetReport)
    registry.add(FixedTargetReport)
