"""mtjo-bench: plugin-based, reproducible benchmarking of metaheuristics.

The public API for plugin authors is re-exported here::

    from mtjo_bench import Optimizer, OptimizerParams, Strategy, Problem, hookimpl

The core lives in :mod:`mtjo_bench.framework` (contracts, plugin host, config, run loop,
executors, store, statistics); everything concrete in :mod:`mtjo_bench.plugins`.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from .framework import (
    BlockInfo,
    Budget,
    ComparisonRule,
    ConfigError,
    Context,
    Evaluated,
    Evaluation,
    ExtendedFloat,
    FiniteFloat,
    MtjoError,
    Optimizer,
    OptimizerParams,
    PluginError,
    Problem,
    ProblemParams,
    Reporter,
    ReporterOptions,
    Search,
    SearchState,
    StoreError,
    Strategy,
    StrategyParams,
    StrictModel,
    hookimpl,
    run_search,
)

try:
    __version__ = version("mtjo-bench")
except PackageNotFoundError:  # a checkout that is not installed
    __version__ = "0+unknown"

__all__ = [
    "BlockInfo", "Budget", "ComparisonRule", "ConfigError", "Context", "Evaluated", "Evaluation", "ExtendedFloat",
    "FiniteFloat", "MtjoError",
    "Optimizer", "OptimizerParams", "PluginError", "Problem", "ProblemParams", "Reporter",
    "ReporterOptions", "Search", "SearchState", "StoreError", "Strategy", "StrategyParams", "StrictModel", "__version__", "hookimpl",
    "run_search",
]
