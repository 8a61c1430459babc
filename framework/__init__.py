"""mtjo-bench core: contracts, plugin host, config, run loop, executors, store."""

from __future__ import annotations

from .errors import ConfigError, MtjoError, PluginError, StoreError
from .hookspec import hookimpl
from .loop import Budget, Context, Search, run_search
from .models import StrictModel
from .runconfig import ComparisonRule
from .optimizer import Evaluated, Optimizer, OptimizerParams, SearchState, Strategy, StrategyParams
from .problem import BlockInfo, Evaluation, Problem, ProblemParams
from .report import Reporter, ReporterOptions
from .values import ExtendedFloat, FiniteFloat

__all__ = [
    "BlockInfo", "Budget", "ComparisonRule", "ConfigError", "Context", "Evaluated", "Evaluation", "ExtendedFloat",
    "FiniteFloat", "MtjoError",
    "Optimizer", "OptimizerParams", "PluginError", "Problem", "ProblemParams", "Reporter",
    "ReporterOptions", "Search", "SearchState", "StoreError", "Strategy", "StrategyParams", "StrictModel", "hookimpl", "run_search",
]
