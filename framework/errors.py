"""Error types that the CLI turns into one clear message (never a traceback)."""

from __future__ import annotations

__all__ = ["MtjoError", "ConfigError", "PluginError", "StoreError", "StateWriteError", "ExecutorError"]


class MtjoError(Exception):
    """Base of every user-facing error; its message says what is wrong and the fix."""


class ConfigError(MtjoError):
    """A configuration file or value is invalid."""


class PluginError(MtjoError):
    """A plugin could not be registered or found."""


class StoreError(MtjoError):
    """The results store cannot be opened or written."""


class StateWriteError(MtjoError):
    """A plugin wrote to the framework's part of the search state (``docs/hooks.md``).

    Raised when a field of :class:`~mtjo_bench.framework.optimizer.SearchState` other than
    ``memory`` is assigned; the run loop re-raises it, and an in-place write to one of the
    state's read-only arrays, naming the plugin, and the run fails.
    """


class ExecutorError(MtjoError):
    """The executor lost what runs the tasks (the Dask scheduler): the experiment stops.

    The runs it had not finished are not the runs' fault and are not stored as failed:
    they stay pending, and rerunning the same command computes them.
    """

