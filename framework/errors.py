"""Error types that the CLI turns into one clear message (never a traceback)."""

from __future__ import annotations

__all__ = ["MtjoError", "ConfigError", "PluginError", "StoreError"]


class MtjoError(Exception):
    """Base of every user-facing error; its message says what is wrong and the fix."""


class ConfigError(MtjoError):
    """A configuration file or value is invalid."""


class PluginError(MtjoError):
    """A plugin could not be registered or found."""


class StoreError(MtjoError):
    """The results store cannot be opened or written."""
