"""The hook specifications of mtjo-bench (entry-point group ``mtjo_bench``).

Every hook hands the plugin a typed registry; the plugin calls ``registry.add``.
A plugin module or object implements any subset of these with ``@hookimpl``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from .registry import Registry

__all__ = [
    "PROJECT",
    "ENTRY_POINT_GROUP",
    "hookspec",
    "hookimpl",
    "mtjo_register_optimizers",
    "mtjo_register_strategies",
    "mtjo_register_problems",
    "mtjo_register_reporters",
    "mtjo_warm_up",
]

PROJECT = "mtjo_bench"
ENTRY_POINT_GROUP = "mtjo_bench"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def mtjo_register_optimizers(registry: "Registry") -> None:
    """Register optimizer classes and presets.

    :param registry: call ``registry.add(OptimizerClass)`` for each optimizer and
        ``registry.add_preset(name, optimizer=..., params=..., strategies=...)`` for
        a named configuration of an existing optimizer (e.g. ``mtjo``).
    """


@hookspec
def mtjo_register_strategies(registry: "Registry") -> None:
    """Register strategy classes.

    :param registry: call ``registry.add(StrategyClass)`` for each strategy.
    """


@hookspec
def mtjo_register_problems(registry: "Registry") -> None:
    """Register problem classes.

    :param registry: call ``registry.add(ProblemClass)`` for each problem.
    """


@hookspec
def mtjo_register_reporters(registry: "Registry") -> None:
    """Register reporter classes (they turn a results folder into report files).

    :param registry: call ``registry.add(ReporterClass)`` for each reporter.
    """


@hookspec
def mtjo_warm_up(problems: "list[str] | None") -> None:
    """Prepare this process for running: import heavy modules, load compiled code.

    Called once in the process from which the local pool's workers are forked (the
    ``forkserver`` start method, where the platform has it), with ``problems = None``:
    every worker starts with the work done.  Called by the serial executor before the
    first run of each problem, with ``problems = [its name]``: that run's wall time then
    holds no loading, and a plugin loads nothing for problems it does not provide.  An
    implementation may leave the argument out of its signature (pluggy passes only the
    arguments it names); a second call in a process should return at once.  Optional;
    it must not change any result, and what it loads must be safe to use after a fork
    (no threads started).  An exception is reported as a warning and the runs start cold.
    """
