"""Options of the built-in reporters: ``[report_options.full]`` and ``[report_options.paper]``.

Kept apart from the reporters (pydantic only) so an experiment file is validated
without importing matplotlib or pandas.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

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
