"""The base of every configuration and parameter model: numbers and booleans as declared.

TOML values are typed, so a number or a boolean of the wrong type is a mistake to
report, not to repair: ``F = "0.5"``, ``runs = "5"``, ``runs = 5.0`` or
``population = true`` are refused (pydantic's lax mode would read them as 0.5, 5, 5
and 1).  :class:`StrictModel` checks, before pydantic validates a field, that:

* a ``float`` is given an integer or a float, never a string or a boolean;
* an ``int`` is given an integer, never a float, a string or a boolean;
* a ``bool`` is given ``true`` or ``false``, never ``1`` or ``"yes"``;

through ``Optional`` / union, ``Annotated``, ``list``, ``tuple`` and ``dict`` annotations
(the elements are checked).  Every other type is left to pydantic's lax mode, so an
array still fills a tuple, a string a ``Path`` and a name an ``Enum``.  A field's own
``mode="before"`` validator runs first (e.g. a name that it turns into an id).

Unknown keys are errors, instances are frozen, and NaN or infinity is refused unless
a field says otherwise (:data:`mtjo_bench.framework.values.ExtendedFloat`).
"""

from __future__ import annotations

import collections.abc
import numbers
import types
import typing
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator
from pydantic_core import PydanticCustomError

__all__ = ["StrictModel", "declared_type_error"]

_SEQUENCES = (list, tuple, collections.abc.Sequence, collections.abc.MutableSequence)
_MAPPINGS = (dict, collections.abc.Mapping, collections.abc.MutableMapping)
_WANTED = {
    float: ("float_type", "Input should be a valid number"),
    int: ("int_type", "Input should be a valid integer"),
    bool: ("bool_type", "Input should be a valid boolean"),
}


def _fits(kind: type, value: Any) -> bool:
    if kind is bool:
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    if kind is int:
        return isinstance(value, numbers.Integral)
    return isinstance(value, numbers.Real)


def declared_type_error(annotation: Any, value: Any) -> tuple[str, str] | None:
    """``(error type, message)`` if ``value`` gives a number or boolean of ``annotation``
    a value of another type (see the module docstring), else ``None``."""
    if annotation in _WANTED:
        return None if _fits(annotation, value) else _WANTED[annotation]
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return declared_type_error(args[0], value)
    if origin is typing.Union or origin is types.UnionType:
        errors = [declared_type_error(a, value) for a in args if a is not type(None)]
        if value is None and type(None) in args:
            return None
        return None if not errors or any(e is None for e in errors) else errors[0]
    if isinstance(value, (list, tuple)) and (origin in _SEQUENCES):
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            pairs = zip(args, value)
        else:
            pairs = ((args[0] if args else Any, v) for v in value)
        return next((e for e in (declared_type_error(a, v) for a, v in pairs) if e is not None), None)
    if isinstance(value, dict) and origin in _MAPPINGS and len(args) == 2:
        return next((e for e in (declared_type_error(args[1], v) for v in value.values()) if e is not None), None)
    return None


class StrictModel(BaseModel):
    """A model whose numbers and booleans must have their declared types (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _declared_type(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name) if info.field_name else None
        if field is not None:
            err = declared_type_error(field.annotation, value)
            if err is not None:
                raise PydanticCustomError(*err)
        return value
