"""The base of every configuration and parameter model: values of the declared type.

TOML values are typed, so a value of the wrong type is a mistake to report, not to
repair: ``F = "0.5"``, ``runs = "5"`` or ``population = true`` are refused (pydantic's
lax mode would read them as 0.5, 5 and 1).  :class:`StrictModel` validates in strict
mode with the two conversions a typed file still needs:

* an integer where a float is declared (``F = 1`` for ``F: float``), which strict mode
  allows itself;
* an array where a tuple is declared (TOML and JSON have arrays only), done by
  :func:`as_declared` before validation, recursively through ``list``, ``dict``,
  ``Optional`` / union and ``Annotated`` annotations.

Unknown keys are errors, instances are frozen, and NaN or infinity is refused unless
a field says otherwise (:data:`mtjo_bench.framework.values.ExtendedFloat`).
"""

from __future__ import annotations

import collections.abc
import types
import typing
from typing import Any

from pydantic import BaseModel, ConfigDict, model_validator

__all__ = ["StrictModel", "STRICT", "as_declared"]

#: the configuration of :class:`StrictModel`, for models that cannot inherit from it
STRICT = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)

_SEQUENCES = (list, collections.abc.Sequence, collections.abc.MutableSequence)
_MAPPINGS = (dict, collections.abc.Mapping, collections.abc.MutableMapping)


def _takes_array(annotation: Any) -> bool:
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _takes_array(typing.get_args(annotation)[0])
    return origin is tuple or origin in _SEQUENCES or annotation is tuple


def as_declared(annotation: Any, value: Any) -> Any:
    """``value`` with its arrays turned into tuples wherever ``annotation`` declares one."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return as_declared(args[0], value)
    if origin is typing.Union or origin is types.UnionType:
        if isinstance(value, list):
            for option in args:
                if _takes_array(option):
                    return as_declared(option, value)
        if isinstance(value, dict):
            for option in args:
                if typing.get_origin(option) in _MAPPINGS:
                    return as_declared(option, value)
        return value
    if isinstance(value, list):
        if origin is tuple:
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(as_declared(args[0], v) for v in value)
            if len(args) == len(value):
                return tuple(as_declared(a, v) for a, v in zip(args, value))
            return tuple(value)  # the wrong length: validation names it
        if annotation is tuple:
            return tuple(value)
        if origin in _SEQUENCES and args:
            return [as_declared(args[0], v) for v in value]
    if isinstance(value, dict) and origin in _MAPPINGS and len(args) == 2:
        return {k: as_declared(args[1], v) for k, v in value.items()}
    return value


class StrictModel(BaseModel):
    """A model whose values must have their declared types (see the module docstring)."""

    model_config = STRICT

    @model_validator(mode="before")
    @classmethod
    def _arrays_as_declared(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        fields = cls.model_fields
        return {k: as_declared(fields[k].annotation, v) if k in fields else v for k, v in data.items()}
