"""Values that may cross into the results store: finite floats and strict JSON.

Two rules keep every results folder readable on every SQLite version:

* parameter models accept finite floats only (:data:`FiniteFloat`, and
  ``allow_inf_nan=False`` in the base parameter models); a field that means
  "no limit" says so explicitly with :data:`ExtendedFloat` (``±inf`` allowed,
  NaN never);
* the JSON written to the store is strict JSON: a non-finite float (a legal
  ``+inf`` fitness, say) is written as ``{"$float": "inf"}`` and read back as
  the float, never as the ``NaN`` / ``Infinity`` tokens that SQLite 3.40's JSON
  functions reject as "malformed JSON".

Plugin output (``Strategy.stats``, ``Problem.describe()``, cost components) is
made storable at the boundary by :func:`plain`: numpy scalars become Python
numbers, small arrays become lists; anything else raises :class:`UnstorableValue`
naming the plugin and the key, which fails that run only.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any

import numpy as np
from pydantic import AfterValidator, Field

__all__ = [
    "FiniteFloat",
    "ExtendedFloat",
    "UnstorableValue",
    "plain",
    "dumps_strict",
    "loads_strict",
    "MAX_ARRAY_ITEMS",
]

#: a float that is neither NaN nor infinite (the default for every parameter)
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]


def _not_nan(v: float) -> float:
    if math.isnan(v):
        raise ValueError("NaN is not a number this field accepts; give a number or inf / -inf")
    return v


#: a float that may be ``inf`` / ``-inf`` (a field whose meaning includes "no limit"), never NaN
ExtendedFloat = Annotated[float, Field(allow_inf_nan=True), AfterValidator(_not_nan)]

#: arrays up to this many items are stored as (nested) lists; larger ones are refused
MAX_ARRAY_ITEMS = 100_000

_TAG = "$float"


class UnstorableValue(TypeError):
    """A plugin produced a value the store cannot hold; the message names plugin and key."""


#: the deepest nesting of dicts and lists a stored value may have
MAX_DEPTH = 32


def plain(value: Any, where: str, _depth: int = 0) -> Any:
    """``value`` as plain JSON-able Python (dict / list / str / int / float / bool / None).

    numpy scalars and arrays of at most :data:`MAX_ARRAY_ITEMS` items are converted;
    tuples become lists.  ``where`` names the plugin and key for the error message
    (``"strategy 'gqi' stats['hits']"``); nested keys are appended to it.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):
        return value if type(value) in (int, float) else (int(value) if isinstance(value, int) else float(value))
    if isinstance(value, np.generic):
        if isinstance(value, np.bool_):
            return bool(value)
        if isinstance(value, np.integer):
            return int(value)
        if isinstance(value, np.floating):
            return float(value)
        raise UnstorableValue(f"{where}: numpy value of type {value.dtype} cannot be stored; "
                              "return an int, float, bool or str")
    if isinstance(value, np.ndarray):
        if value.size > MAX_ARRAY_ITEMS:
            raise UnstorableValue(f"{where}: array of {value.size} items (shape {value.shape}) is too large to "
                                  f"store with a run (at most {MAX_ARRAY_ITEMS}); store a summary of it")
        if value.dtype.kind not in "biuf":
            raise UnstorableValue(f"{where}: array of dtype {value.dtype} cannot be stored; "
                                  "return numbers (bool, int or float arrays)")
        return value.tolist()
    if isinstance(value, (dict, list, tuple)) and _depth >= MAX_DEPTH:  # a self-nesting value, say
        shown = where if len(where) <= 160 else where[:160] + "..."
        raise UnstorableValue(f"{shown}: nested more than {MAX_DEPTH} levels deep; store a flatter summary of it")
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if isinstance(k, np.generic):
                k = k.item()
            if not isinstance(k, (str, int, float, bool)) or isinstance(k, float) and not math.isfinite(k):
                raise UnstorableValue(f"{where}: key {k!r} of type {type(k).__name__} cannot be stored; "
                                      "use str keys")
            out[str(k) if not isinstance(k, str) else k] = plain(v, f"{where}[{k!r}]", _depth + 1)
        return out
    if isinstance(value, (list, tuple)):
        return [plain(v, f"{where}[{i}]", _depth + 1) for i, v in enumerate(value)]
    raise UnstorableValue(f"{where}: value of type {type(value).__module__}.{type(value).__qualname__} "
                          "cannot be stored; return numbers, strings, lists or dicts of them")


def _encode(obj: Any) -> Any:
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        return {_TAG: "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")}
    if isinstance(obj, dict):
        return {k: _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    return obj


def _decode_hook(d: dict[str, Any]) -> Any:
    if len(d) == 1 and _TAG in d and isinstance(d[_TAG], str):
        return float(d[_TAG])
    return d


def dumps_strict(obj: Any) -> str:
    """Canonical strict JSON (sorted keys, no spaces); non-finite floats tagged.

    Raises ``TypeError`` for values that are not plain JSON (convert them with
    :func:`plain` first) and never writes ``NaN`` / ``Infinity``.
    """
    return json.dumps(_encode(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def loads_strict(text: str) -> Any:
    """Inverse of :func:`dumps_strict` (also reads the non-standard tokens of older stores)."""
    return json.loads(text, object_hook=_decode_hook)
