"""Options of the built-in reporters: ``[report_options.full]`` and ``[report_options.paper]``.

Kept apart from the reporters (pydantic only) so an experiment file is validated
without importing matplotlib or pandas.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator

from mtjo_bench.framework.report import ReporterOptions

__all__ = ["FullOptions", "PaperOptions", "PUBLISHED_DIR"]

#: the published papers the paper reporter knows, one TOML file each
PUBLISHED_DIR = Path(__file__).with_name("published")


class FullOptions(ReporterOptions):
    """``[report_options.full]`` (and the paper reporter's, which extends it)."""

    bootstrap_resamples: int = Field(2000, ge=100, le=100_000, description="resamples of every bootstrap interval")
    bootstrap_seed: int = Field(0, ge=0, description="seed of the Generator every bootstrap starts from")
    path_figures: Literal["comparison", "all", "none"] = Field(
        "comparison", description="which experiments get the environment, 3-D, top-view and distance figures of "
                                  "their best paths: comparison (the first experiment with [analysis] role "
                                  "comparison that has the problem), all, or none")


class PaperOptions(FullOptions):
    """``[report_options.paper]``: what this experiment replicates, and the equivalence margin."""

    published: str = Field("jmse_2026_14_1187", description="file stem in plugins/reporters/published/")
    table: Literal["comparison", "ablation", "sensitivity"] | None = Field(
        None, description="which published table the experiment replicates (default: its [analysis] role)")
    protocol: Literal["paper", "equal-evaluations"] = Field(
        "paper", description="paper: the paper's equal-iteration protocol; equal-evaluations: every algorithm "
                             "gets the same evaluations")
    setting: str = Field("", description="a setting label shown with every claim, e.g. 'individual_fraction = 0.1'")
    labels: dict[str, str] = Field(default_factory=dict,
                                   description="published algorithm or variant name -> label in this experiment")
    cases: dict[str, str] = Field(default_factory=dict, description="published case -> problem label")
    equivalence_margin: float = Field(0.10, gt=0.0, lt=0.5,
                                      description="A12 within 0.5 +/- margin counts as no relevant difference")

    @field_validator("published")
    @classmethod
    def _exists(cls, v: str) -> str:
        if not (PUBLISHED_DIR / f"{v}.toml").is_file():
            known = sorted(p.stem for p in PUBLISHED_DIR.glob("*.toml"))
            raise ValueError(f"no published file {v!r}; known: {', '.join(known)}")
        return v


def load_published(name: str = "jmse_2026_14_1187") -> dict[str, Any]:
    """The published numbers of ``published/NAME.toml``."""
    return tomllib.loads((PUBLISHED_DIR / f"{name}.toml").read_text(encoding="utf-8"))


def paper_option_faults(options: dict[str, Any], labels: list[str], problems: list[str]) -> str | None:
    """The paper reporter's :meth:`~mtjo_bench.framework.report.Reporter.option_faults`: a published
    name or an experiment label in ``labels`` / ``cases`` that does not exist (a typo there would
    leave claims silently unjudged)."""
    from mtjo_bench.framework.config import _closest as _did_you_mean  # the config errors' own hint

    published = load_published(options.get("published", "jmse_2026_14_1187"))
    names = list(dict.fromkeys([*published.get("algorithms", []), *published.get("ablation", {}).get("variants", [])]))
    cases = list(published.get("cases", {}))
    for key, known, theirs, what in (("labels", names, labels, "algorithm labelled"),
                                     ("cases", cases, problems, "problem labelled")):
        for pub, ours in options.get(key, {}).items():
            if pub not in known:
                return (f"{key}: {pub!r} is not a name of the published results; published: "
                        f"{', '.join(known)}{_did_you_mean(pub, known)}; use one of those as the key")
            if ours not in theirs:
                return (f"{key}.{pub} = {ours!r}: no {what} {ours!r} in this experiment; labels: "
                        f"{', '.join(theirs)}{_did_you_mean(ours, theirs)}; map {pub!r} to one of them")
    return None
