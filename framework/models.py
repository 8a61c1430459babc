"""The base of every configuration and parameter model: numbers and booleans as declared.

TOML values are typed, so a number or a boolean of the wrong type is a mistake to
report, not to repair: ``F = "0.5"``, ``runs = "5"``, ``runs = 5.0`` or
``population = true`` are refused (pydantic's lax mode would read them as 0.5, 5, 5
and 1).  :class:`StrictModel` checks, before pydantic validates a field, that:

* a ``float`` is given an integer or a float, never a string or a boolean;
* an ``int`` is given an integer, never a float, a string or a boolean;
* a ``bool`` is given ``true`` or ``false``, never ``1`` or ``"yes"``;

through ``Optional`` / union, ``Annotated``, ``list``, ``tuple`` and ``dict`` annotations
(the elements are checked, and a wrong one is named: ``at [1]``).  A union is satisfied
by one option that takes the value (``float | Literal["auto"]`` takes ``"auto"``, not
``"0.5"``).  Every other type is left to pydantic's lax mode, so an array still fills a
tuple, a string a ``Path`` and a name an ``Enum``.  A field's own ``mode="before"``
validator runs first (e.g. a name that it turns into an id), and a field annotated with
a ``BeforeValidator``, ``PlainValidator`` or ``WrapValidator`` is left to it.

Unknown keys are errors, instances are frozen, and NaN or infinity is refused unless
a field says otherwise (:data:`mtjo_bench.framework.values.ExtendedFloat`).
"""

from __future__ import annotations

import collections.abc
import decimal
import numbers
import types
import typing
from typing import Any, Mapping

import numpy as np
from pydantic import (BaseModel, BeforeValidator, ConfigDict, PlainValidator, ValidationInfo, WrapValidator,
                      field_validator)
from pydantic_core import PydanticCustomError

__all__ = ["StrictModel", "declared_type_error", "fits", "invalid_defaults"]

_SEQUENCES = (list, tuple, collections.abc.Sequence, collections.abc.MutableSequence)
_MAPPINGS = (dict, collections.abc.Mapping, collections.abc.MutableMapping)
_WANTED = {
    float: ("float_type", "Input should be a valid number"),
    int: ("int_type", "Input should be a valid integer"),
    bool: ("bool_type", "Input should be a valid boolean"),
}


def _converts_itself(metadata: Any) -> bool:
    """Whether a field's metadata holds a validator of its own that takes the raw input."""
    return any(isinstance(m, (BeforeValidator, PlainValidator, WrapValidator)) for m in metadata)


def fits(kind: type, value: Any) -> bool:
    """Whether ``value`` is acceptable as ``kind`` (``float``, ``int`` or ``bool``)."""
    if kind is bool:
        return isinstance(value, (bool, np.bool_))
    if isinstance(value, (bool, np.bool_)):
        return False
    if kind is int:
        return isinstance(value, numbers.Integral)
    return isinstance(value, (numbers.Real, decimal.Decimal))


#: an error: (pydantic error type, message, where in the value: "" or "[1]", "[a][0]", ...)
TypeProblem = tuple[str, str, str]


def declared_type_error(annotation: Any, value: Any) -> TypeProblem | None:
    """The problem if ``value`` gives a number or boolean of ``annotation`` a value of
    another type (see the module docstring), else ``None``."""
    if annotation in _WANTED:
        return None if fits(annotation, value) else (*_WANTED[annotation], "")
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        if _converts_itself(args[1:]):
            return None
        return declared_type_error(args[0], value)
    if origin is typing.Union or origin is types.UnionType:
        return _union_error(args, value)
    if isinstance(value, (list, tuple)) and (origin in _SEQUENCES):
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            pairs = zip(args, value)
        else:
            pairs = ((args[0] if args else Any, v) for v in value)
        for i, (a, v) in enumerate(pairs):
            err = declared_type_error(a, v)
            if err is not None:
                return err[0], err[1], f"[{i}]{err[2]}"
        return None
    if isinstance(value, dict) and origin in _MAPPINGS and len(args) == 2:
        for k, v in value.items():
            err = declared_type_error(args[1], v)
            if err is not None:
                return err[0], err[1], f"[{k}]{err[2]}"
    return None


def _union_error(options: tuple[Any, ...], value: Any) -> TypeProblem | None:
    """A union is satisfied by one option that takes ``value``: ``None`` for ``None``, a
    string option for a string, a literal holding the very value, a number or boolean
    of the right type.  An option of any other type leaves the decision to pydantic."""
    errors = []
    for a in options:
        if a is type(None):
            if value is None:
                return None
            continue
        if a is str:
            if isinstance(value, str):
                return None
            continue
        if typing.get_origin(a) is typing.Literal:
            if any(v == value and type(v) is type(value) for v in typing.get_args(a)):
                return None
            continue
        if a in _WANTED or typing.get_origin(a) in (typing.Annotated, typing.Union, types.UnionType, *_SEQUENCES,
                                                     *_MAPPINGS):
            err = declared_type_error(a, value)
            if err is None:
                return None
            errors.append(err)
            continue
        return None  # a model, a Path, an Enum ...: pydantic decides
    return errors[0] if errors else None


class StrictModel(BaseModel):
    """A model whose numbers and booleans must have their declared types (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _declared_type(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name) if info.field_name else None
        if field is not None:
            if _converts_itself(field.metadata):  # Annotated[..., BeforeValidator(f)] on the field
                return value
            err = declared_type_error(field.annotation, value)
            if err is not None:
                kind, msg, where = err
                if where:
                    raise PydanticCustomError(kind, msg + " at {where}", {"where": where})
                raise PydanticCustomError(kind, msg)
        return value


def _input_names(field: Any, name: str) -> list[str]:
    """The keys a field may be given under in input, the one pydantic reads first first:
    its validation alias (each plain name of an ``AliasChoices``), its alias, its name."""
    alias = field.validation_alias
    names = [alias] if isinstance(alias, str) else [c for c in getattr(alias, "choices", None) or () if isinstance(c, str)]
    return list(dict.fromkeys([*names, *([field.alias] if field.alias else []), name]))


def invalid_defaults(model: type[BaseModel], given: Mapping[str, Any] | None = None
                     ) -> tuple[tuple[str, Any, str], ...]:
    """The fields whose default fails the field's own declaration: ``(key, default, reason)``,
    ``key`` as the input is written (the field's alias where it has one).

    pydantic does not validate defaults, so a plugin's ``every: int = Field(0, ge=1)``
    would go unnoticed until a run used it.  The model is validated once more with the
    defaults of the fields not in ``given`` written out as if they had been given; an
    error located at one of them is that default's fault.  A ``None`` default (a common
    "unset" sentinel) is left alone, and so is a model whose validation cannot be judged
    that way (a validator that fails on other grounds, e.g. reading a field not given).
    """
    from pydantic import ValidationError
    from pydantic_core import PydanticUndefined

    given = dict(given or {})
    trial = dict(given)
    defaults: dict[str, Any] = {}  # by the key an input file writes
    for name, field in model.model_fields.items():
        if field.default is PydanticUndefined and field.default_factory is None:
            continue
        names = _input_names(field, name)
        if set(names) & set(given):
            continue  # given under one of its names
        value = field.get_default(call_default_factory=True)
        if value is None:
            continue
        trial[names[0]] = defaults[names[0]] = value
    if not defaults:
        return ()
    try:
        model.model_validate(trial)
    except ValidationError as e:
        out: dict[str, tuple[str, Any, str]] = {}
        for err in e.errors():
            key = err["loc"][0] if err["loc"] else None
            if key in defaults and key not in out:
                out[key] = (key, defaults[key], err["msg"])
        return tuple(out.values())
    except Exception:  # noqa: BLE001 - a validator that cannot run this way: nothing to say about defaults
        return ()
    return ()
