"""Experiment files: loading, complete validation, and resolution.

An experiment is a TOML file (reference: ``docs/config.md``).  :func:`load_experiment`
validates all of it before any run starts; every error names the file, the field
path, the bad value and what is allowed.  The result is a :class:`ResolvedExperiment`
whose variants carry fully resolved, JSON-able parameters (defaults filled in,
presets expanded, scenario files inlined), ready to expand into runs.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import itertools
import json
import math
import numbers
import os
import re
import tomllib
import types
import typing
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping, Sequence

from pydantic import AfterValidator, BaseModel, Field, StringConstraints, ValidationError, model_validator

from .errors import ConfigError, MtjoError
from .models import StrictModel, fits, invalid_defaults
from .optimizer import FRAMEWORK_HOOKS, missing_module
from .problem import bounds_error
from .registry import PluginHost, Preset, plugin_versions
from .runconfig import (
    AlgorithmConfig, BoundHandling, Budget, ComparisonName, ComparisonRule, EpsilonSchedule, ProblemConfig, RunConfig,
)

__all__ = [
    "ExperimentFile",
    "ResolvedExperiment",
    "Variant",
    "ProblemSetup",
    "load_experiment",
    "read_toml",
    "resolve_experiment",
    "algorithm_of",
    "sweep_variants",
    "format_validation_error",
    "refuse_invalid_defaults",
    "invalid_default_messages",
    "AnalysisModel",
    "ROLES",
]

#: what an experiment is for; reporters choose their sections by it (``[analysis] role``)
ROLES = ("comparison", "ablation", "sensitivity")


class BudgetModel(StrictModel):
    iterations: int | None = Field(None, ge=1, description="iterations after initialisation, per agent")
    evaluations: int | None = Field(None, ge=1, description="function evaluations, per agent")

    @model_validator(mode="after")
    def _one(self) -> "BudgetModel":
        if self.iterations is None and self.evaluations is None:
            raise ValueError("set iterations, evaluations, or both (e.g. iterations = 100)")
        return self


def _one_line_label(value: str | None) -> str | None:
    """A label is one line of printable text: it names tables, figures and files."""
    if value is None:
        return value
    bad = next((c for c in value if unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp")), None)
    if bad is not None:
        raise ValueError(f"holds the control character {bad!r} at position {value.index(bad)}; a label is one "
                         "line of printable text: remove it")
    if value != value.strip():
        raise ValueError("starts or ends with white space, which tables and file names would hide; remove it")
    return value


Label = Annotated[str, AfterValidator(_one_line_label)]
#: a name that must not be empty either (the empty check comes first, with pydantic's own message)
NonEmptyLabel = Annotated[str, StringConstraints(min_length=1), AfterValidator(_one_line_label)]


class StrategyEntry(StrictModel):
    name: str
    params: dict[str, Any] = Field(default_factory=dict)


class AlgorithmEntry(StrictModel):
    label: Label = Field(min_length=1)
    optimizer: str
    params: dict[str, Any] = Field(default_factory=dict)
    strategies: list[StrategyEntry] = Field(default_factory=list)
    population: int | None = Field(None, ge=2, le=1_000_000)
    budget: BudgetModel | None = Field(
        None, description="this algorithm's own budget, replacing the experiment's (e.g. plain TJO given "
                          "the evaluations another variant spends)")


class ProblemEntry(StrictModel):
    name: str
    label: Annotated[str | None, AfterValidator(_one_line_label)] = None
    params: dict[str, Any] = Field(default_factory=dict)


class SweepEntry(StrictModel):
    base: str = Field(description="label of the algorithm entry to vary")
    mode: Literal["one_at_a_time", "grid"] = "one_at_a_time"
    parameters: dict[str, list[Any]] = Field(min_length=1)
    keep_base: bool = True


class EpsilonModel(StrictModel):
    theta: float = Field(0.2, ge=0.0, le=1.0, description="eps(0) is the violation at this fraction of the "
                         "initial population sorted by violation (Takahama and Sakai: 0.2)")
    control: float = Field(0.2, gt=0.0, le=1.0, description="fraction of the run after which eps = 0 (T_c / T)")
    cp: float = Field(5.0, gt=0.0, le=1000.0, description="exponent of eps(p) = eps(0) (1 - p / control)^cp")


class AnalysisModel(StrictModel):
    """``[analysis]``: what the experiment is for and how its reports compare the algorithms."""

    role: Literal["comparison", "ablation", "sensitivity"] | None = Field(
        None, description="comparison, ablation or sensitivity (default: sensitivity with [[sweeps]], else comparison)")
    reference: str | None = Field(
        None, description="label every other algorithm is tested against (default: the first algorithm)")
    base: str | None = Field(
        None, description="ablation only: the variant the others add strategies to (default: the one with fewest)")
    alpha: float = Field(0.05, gt=0.0, lt=0.5, description="significance level of the reports' tests")


class ExperimentFile(StrictModel):
    name: str = Field(min_length=1, max_length=200, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$",
                      description="a plain folder name: letters, digits, _ . - (not starting with . or -)")
    description: str = ""
    runs: int = Field(ge=1, le=100_000)
    seed: int = Field(ge=0)
    population: int = Field(ge=2, le=1_000_000)
    comparison: ComparisonName = "fitness"
    epsilon: EpsilonModel | None = Field(None, description="schedule of comparison = \"epsilon\" (defaults if omitted)")
    bound_handling: BoundHandling = "clip"
    budget: BudgetModel
    problem: ProblemEntry | None = None
    problems: list[ProblemEntry] | None = Field(None, min_length=1)
    algorithms: list[AlgorithmEntry] = Field(min_length=1)
    sweeps: list[SweepEntry] = Field(default_factory=list)
    timeout_s: float | None = Field(None, gt=0, le=1e7,
                                    description="per-run time limit in seconds; a run past it is stored as failed")
    reporters: list[str] = Field(default_factory=lambda: ["markdown"],
                                 description="reporters `run` builds afterwards (and `report` by default)")
    analysis: AnalysisModel = Field(default_factory=AnalysisModel)
    report_options: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="per reporter name, that reporter's options (its Options model)")

    @model_validator(mode="after")
    def _problems(self) -> "ExperimentFile":
        if (self.problem is None) == (self.problems is None):
            raise ValueError("give exactly one of [problem] (one table) or [[problems]] (a list)")
        if self.epsilon is not None and self.comparison != "epsilon":
            raise ValueError(f"[epsilon] is the schedule of comparison = \"epsilon\" but comparison = "
                             f"{self.comparison!r}; remove [epsilon] or set comparison = \"epsilon\"")
        return self


@dataclass(frozen=True, kw_only=True)
class ProblemSetup:
    """One problem of an experiment: its label in reports and its resolved configuration."""

    label: str
    name: str
    params: dict[str, Any]  # resolved, self-contained
    #: distribution -> version of the problem's plugin package, unless built in (``registry.plugin_versions``)
    plugins: dict[str, str] = dataclasses.field(default_factory=dict)

    @property
    def config(self) -> ProblemConfig:
        return ProblemConfig(name=self.name, params=self.params)


@dataclass(frozen=True, kw_only=True)
class Variant:
    """One algorithm configuration, fully resolved, with its label."""

    label: str
    optimizer: str
    params: dict[str, Any]
    strategies: tuple[tuple[str, dict[str, Any]], ...]
    population: int
    preset: str | None = None
    #: the algorithm's own budget (``[[algorithms]] budget``), else None: the experiment's
    budget: Budget | None = None
    #: distribution -> version of the packages of its preset, optimizer and strategies, unless built in
    plugins: dict[str, str] = dataclasses.field(default_factory=dict)

    @property
    def algorithm(self) -> AlgorithmConfig:
        return AlgorithmConfig(optimizer=self.optimizer, params=self.params, strategies=self.strategies,
                               population=self.population)

    def as_dict(self) -> dict[str, Any]:
        return self.algorithm.as_dict()


@dataclass(frozen=True, kw_only=True)
class ResolvedExperiment:
    """A validated experiment file: the typed values every run of it is built from."""

    name: str
    description: str
    source: str
    runs: int
    seed: int
    comparison: ComparisonRule
    bound_handling: BoundHandling
    budget: Budget
    problems: tuple[ProblemSetup, ...]
    variants: tuple[Variant, ...]
    raw: dict[str, Any]
    reporters: tuple[str, ...] = ("markdown",)
    #: warnings of the problems about valid but doubtful parameters (``Problem.notes``)
    notes: tuple[str, ...] = ()
    #: resolved ``[analysis]``: role, reference, base (labels checked), alpha
    analysis: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: per reporter, its validated options (defaults filled in)
    report_options: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: per-run time limit in seconds (not part of any run key)
    timeout_s: float | None = None

    def run_config(self, problem: ProblemSetup, variant: Variant) -> RunConfig:
        """The configuration of every run of ``variant`` on ``problem``."""
        return RunConfig(problem=problem.config, algorithm=variant.algorithm, budget=variant.budget or self.budget,
                         comparison=self.comparison, bound_handling=self.bound_handling, seed=self.seed,
                         plugins=dict(sorted({**problem.plugins, **variant.plugins}.items())))


# ---------------------------------------------------------------- errors
def _loc(loc: Sequence[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<top level>"


def format_validation_error(source: str, prefix: str, err: ValidationError, model: type[BaseModel] | None) -> str:
    """One line per pydantic error: ``source: field.path: what is wrong; got value``, and the fix.

    Plugins that validate files of their own (scenario files) use it so their errors
    read like the experiment file's.  An empty ``source`` leaves it out (for an error
    that its caller prefixes with the file and section).  A misspelt required key
    (an unknown key next to the missing field it is close to) is one line, not two.
    """
    errors = err.errors()

    def where(loc: Sequence[Any]) -> str:
        path = _loc([*filter(None, [prefix]), *loc]) if prefix else _loc(loc)
        return f"{source}: {path}" if source else path

    # unknown keys that are a misspelling of a missing required field at the same level
    missing = {tuple(e["loc"]) for e in errors if e["type"] == "missing" and e["loc"] and isinstance(e["loc"][-1], str)}
    renamed: dict[tuple, str] = {}
    for e in errors:
        if e["type"] == "extra_forbidden":
            parent = tuple(e["loc"][:-1])
            names = [str(m[-1]) for m in missing if m[:-1] == parent and m not in renamed.values()]
            # paired only when no other key of that level is closer ('sweep' is 'sweeps', not a missing 'seed')
            known = _parent_fields(model, parent) if model is not None else []
            close = difflib.get_close_matches(str(e["loc"][-1]), list(dict.fromkeys([*names, *known])), n=1)
            if close and close[0] in names:
                renamed[tuple(e["loc"])] = (*parent, close[0])
    lines = []
    said: set[tuple] = set()  # a tuple two items short is one error per missing item: said once
    for e in errors:
        loc = tuple(e["loc"])
        field = _field_of(model, loc) if model is not None else None
        if e["type"] == "extra_forbidden":
            if loc in renamed:
                want = renamed[loc][-1]
                lines.append(f"{where(loc)}: unknown key; the required key {want!r} is missing here. "
                             f"Rename {loc[-1]!r} to {want!r}.")
                continue
            parent = _parent_fields(model, loc[:-1]) if model is not None else []
            allowed = f"; allowed keys here: {', '.join(parent)}" if parent else ""
            close = difflib.get_close_matches(str(loc[-1]), parent, n=1)
            fix = f"Rename it to {close[0]!r} or remove it." if close else "Remove or rename it."
            lines.append(f"{where(loc)}: unknown key{allowed}. {fix}")
        elif e["type"] == "missing" and loc in renamed.values():
            continue  # said with the misspelt key
        elif e["type"] == "missing" and loc and isinstance(loc[-1], int):  # an array too short for its tuple
            if loc[:-1] not in said:
                said.add(loc[:-1])
                tuple_field = _field_of(model, loc[:-1]) if model is not None else None
                lines.append(f"{where(loc[:-1])}: {_length_hint(tuple_field, loc[:-1], e.get('input'))}")
        elif e["type"] == "missing":
            what = f" ({field.description})" if field is not None and field.description else ""
            lines.append(f"{where(loc)}: required field is missing{what}. Add it.")
        elif e["type"] in ("too_short", "too_long") and _fixed_length(field) is not None:
            lines.append(f"{where(loc)}: {_length_hint(field, loc, e.get('input'))}")
        elif e["type"] == "string_pattern_mismatch" and field is not None and field.description:
            # the rule in words (the field's description), not the regular expression
            lines.append(f"{where(loc)}: {_shown(e.get('input'))} is not allowed: {field.description}"
                         f"{_pattern_fix(loc, e.get('input'), (e.get('ctx') or {}).get('pattern', ''))}")
        else:
            got = _shown(e.get("input"))
            value_error = e["type"] == "value_error"
            # a validator's own message names the values it refused; a whole table is not repeated
            tail = "" if value_error and ("got " in e["msg"] or isinstance(e.get("input"), Mapping)) else f"; got {got}"
            hint = _hint(e, field)
            # a validator's message is the fix itself: pydantic's "Value error, " before it is noise
            msg = e["msg"].removeprefix("Value error, ") if value_error else e["msg"]
            lines.append(f"{where(loc)}: {msg}{tail}{hint}")
    return "\n".join(lines)


def _pattern_fix(loc: Sequence[Any], value: Any, pattern: str) -> str:
    """``; e.g. name = "..."``: the value with what the pattern refuses taken out, where that fits."""
    if isinstance(value, str) and pattern:
        for candidate in (re.sub(r"[^A-Za-z0-9_.\-]", "", value).lstrip(".-"),
                          re.sub(r"[^A-Za-z0-9_]", "_", value).strip("_")):
            if candidate and re.fullmatch(pattern, candidate):
                return f"; rename it, e.g. {loc[-1]} = \"{candidate}\""
        if re.fullmatch(pattern, f"my_{loc[-1]}"):  # nothing of the value is left (".." say)
            return f"; rename it, e.g. {loc[-1]} = \"my_{loc[-1]}\""
    return "; rename it"


def _shown(value: Any) -> str:
    """A refused value as it is shown: a whole section (an inlined scenario) is named, not dumped;
    a long string is cut, with its own length (not its quoted form's)."""
    got = repr(value)
    if len(got) <= 120:
        return got
    size = f"{len(value)} characters" if isinstance(value, str) else f"{len(got)} characters as written"
    return got[:100] + f"... ({size})"


def _fixed_length(field: Any) -> int | None:
    """The length of a fixed-length tuple field (``tuple[float, float, float]``), else ``None``."""
    ann = getattr(field, "annotation", None)
    for a in (ann, *(getattr(ann, "__args__", ()) or ())):  # Optional[tuple[...]] too
        if typing.get_origin(a) is tuple:
            args = typing.get_args(a)
            if args and Ellipsis not in args:
                return len(args)
    return None


def _length_hint(field: Any, loc: Sequence[Any], value: Any) -> str:
    """A tuple (``field``, at ``loc``) given with the wrong number of items: how many it takes,
    and an example."""
    n = _fixed_length(field)
    name = next((str(p) for p in reversed(loc) if isinstance(p, str)), "value")
    count = f"{len(value)} item(s)" if isinstance(value, (list, tuple)) else "not an array"
    what = f" ({field.description})" if field is not None and field.description else ""
    if n is None:
        return f"wrong number of items; got {_shown(value)} ({count}){what}"
    example = ""
    if _legal_default(field) and _scalars(field.default):
        example = f", e.g. {name} = {_toml(field.default)}"
    return f"give exactly {n} items{what}; got {_shown(value)} ({count}){example}"


#: what a value of each pydantic type error should have been, with an example
_KINDS = {
    "float_type": ("a number", "0.5"), "int_type": ("an integer", "10"), "int_from_float": ("an integer", "10"),
    "bool_type": ("true or false", "true"), "string_type": ("a string in quotes", '"name"'),
    "tuple_type": ("an array", "[1.0, 2.0]"), "list_type": ("an array", "[1, 2]"),
    "dict_type": ("a table", "{ key = 1 }"), "model_type": ("a table", "{ key = 1 }"),
}
_BOUNDS = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))


def _hint(e: Mapping[str, Any], field: Any) -> str:
    """The fix of a type error (the kind of value wanted) or of a range error (the whole
    legal range, where pydantic names only the bound that was broken)."""
    name = next((str(p) for p in reversed(e["loc"]) if isinstance(p, str)), "value")
    kind = _KINDS.get(e["type"])
    if kind is not None:
        where = (e.get("ctx") or {}).get("where", "")  # an element of an array or table (StrictModel)
        value = _element(e.get("input"), where)
        quoted = " without quotes" if _unquoted_fits(e["type"], value) else ""
        example = kind[1]
        size = _fixed_length(field) if e["type"] == "tuple_type" else None
        if size:  # a fixed-length array: an example of its own length ("start = [1.0, 2.0, 3.0]")
            example = "[" + ", ".join(f"{k + 1}.0" for k in range(size)) + "]"
        given = e.get("input")
        item = _list_item(getattr(field, "annotation", None))
        if e["type"] in ("list_type", "tuple_type") and not where and isinstance(given, Mapping) \
                and _model_itself(item) is not None:
            # one [table] where an array of tables is wanted ([problem] vs [[problems]], say)
            return (f". Give an array of tables: write [[{name}]] (two brackets) above each table, or "
                    f"{name} = [{{ ... }}, ...]")
        element_model = _model_itself(item)
        if element_model is not None and element_model.model_fields and e["type"] == "list_type" and not where \
                and isinstance(given, str):  # strategies = "gqi": an array of one table that names it
            first = ", ".join(f"{k} = {json.dumps(given)}" for k in _required_keys(element_model))
            return f". Give an array of tables, e.g. {name} = [{{ {first} }}]"
        if element_model is not None and element_model.model_fields and e["type"] in ("dict_type", "model_type") \
                and (where or (e["loc"] and isinstance(e["loc"][-1], int))):
            # an element of an array of tables given something else: the model's own keys
            shown = json.dumps(value) if isinstance(value, str) else "..."  # a bare string names the entry
            first = ", ".join(f"{k} = {shown}" for k in _required_keys(element_model))
            return (f". Give a table with the keys {', '.join(element_model.model_fields)}, "
                    f"e.g. {name} = [{{ {first} }}, ...]")
        if where or (e["loc"] and isinstance(e["loc"][-1], int)):  # an element of an array
            example = f"[{example}, ...]"
        elif (e["type"] in ("list_type", "tuple_type") and isinstance(given, str)
              and str in typing.get_args(getattr(field, "annotation", None))):
            example = json.dumps([given])  # an array of strings given one string: that one, as an array
        elif _legal_default(field) and _scalars(field.default):
            example = _toml(field.default)
        elif getattr(field, "default_factory", None) is not None and _scalars(made := field.default_factory()):
            example = _toml(made)  # a list default is a factory (reporters = ["markdown"])
        table = _model_itself(getattr(field, "annotation", None)) if e["type"] in ("dict_type", "model_type") else None
        if table is not None and table.model_fields and not where and not (e["loc"] and isinstance(e["loc"][-1], int)):
            keys = list(table.model_fields)  # a table of a known model: its keys, not a made-up one
            return f". Give a table with the keys {', '.join(keys)}, e.g. {name} = {{ {keys[0]} = ... }}"
        return f". Give {kind[0]}{quoted}, e.g. {name} = {example}"
    if e["type"] == "literal_error":
        choices = re.findall(r"'((?:[^'\\]|\\.)*)'", str((e.get("ctx") or {}).get("expected", "")))
        if choices:
            close = _closest_choice(e.get("input"), choices)
            if close is not None:
                return f". Did you mean {close!r}? e.g. {name} = \"{close}\""
            default = field.default if _legal_default(field) and field.default in choices else choices[0]
            return f". Give one of them, e.g. {name} = \"{default}\""
        return ""
    if e["type"] == "finite_number":
        default = (f", e.g. {name} = {_toml(field.default)}" if _legal_default(field)
                   and isinstance(field.default, (int, float)) and not isinstance(field.default, bool) else "")
        return f". Give a finite number (nan and inf are not allowed here){default}"
    if e["type"] == "too_short":
        least = (e.get("ctx") or {}).get("min_length")
        return f". Give at least {least} item(s)" if least is not None else ""
    if e["type"] == "too_long":
        most = (e.get("ctx") or {}).get("max_length")
        return f". Give at most {most} item(s)" if most is not None else ""
    if e["type"] in ("greater_than", "greater_than_equal", "less_than", "less_than_equal") and field is not None:
        bounds = {}
        for meta in field.metadata:
            for attr, sym in _BOUNDS:
                if getattr(meta, attr, None) is not None:
                    bounds[sym] = getattr(meta, attr)
        if not bounds:  # the bound is on an element (list[Annotated[float, Field(le=1)]]): pydantic's says it
            return ""
        lower = next((f"{bounds[s]} {s.replace('>', '<')} " for s in (">", ">=") if s in bounds), "")
        upper = next((f" {s} {bounds[s]}" for s in ("<", "<=") if s in bounds), "")
        legal = f"{lower}{name}{upper}"
        default = (f", e.g. {name} = {_toml(field.default)}"
                   if _legal_default(field) and isinstance(field.default, (int, float)) else "")
        return f". Legal range: {legal}{default}"
    return ""


def _legal_default(field: Any) -> bool:
    """Whether ``field`` has a default that passes its own declaration: only such a default is
    shown as an example of a legal value (a plugin's default can break its declared range)."""
    if field is None or field.is_required() or field.default_factory is not None:
        return False
    from pydantic import TypeAdapter

    try:
        ann = typing.Annotated[(field.annotation, *field.metadata)] if field.metadata else field.annotation
        TypeAdapter(ann).validate_python(field.default)
    except ValidationError:
        return False
    return True


def _scalars(value: Any) -> bool:
    """A TOML scalar, or a non-empty array of them (what a hint can show as an example)."""
    if isinstance(value, (list, tuple)):
        return bool(value) and all(_scalars(v) for v in value)
    return isinstance(value, (bool, int, float, str))


def _toml(value: Any) -> str:
    """``value`` as TOML writes it (``true``, ``"name"``, ``0.5``, ``[0.5, 6.0]``)."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def _element(value: Any, where: str) -> Any:
    """The element of ``value`` at ``where`` ("[1]", "[key][0]"), or ``value`` itself."""
    for part in re.findall(r"\[([^\]]*)\]", where):
        try:
            value = value[int(part)] if isinstance(value, (list, tuple)) else value[part]
        except (KeyError, IndexError, ValueError, TypeError):
            return value
    return value


def _unquoted_fits(error_type: str, value: Any) -> bool:
    """Whether the string ``value``, read as TOML without its quotes, would be accepted."""
    kind = {"float_type": float, "int_type": int, "bool_type": bool}.get(error_type)
    if kind is None or not isinstance(value, str):
        return False
    parsed = toml_value(value)
    return fits(kind, parsed) and not (isinstance(parsed, float) and not math.isfinite(parsed))


def toml_value(text: str) -> Any:
    """``text`` read as a TOML value (``5`` an integer, ``0.5`` a float, ``true`` a boolean,
    ``[1, 2]`` an array); text that is no TOML value is returned as it is."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _walk(model: type[BaseModel] | None, loc: Sequence[Any]) -> tuple[type[BaseModel] | None, Any]:
    """The model and the pydantic field at ``loc`` of ``model``, through nested models
    (list indices skipped); ``(None, None)`` where ``loc`` leaves the models."""
    m, field = model, None
    for part in loc:
        if isinstance(part, int):
            continue
        if m is None:
            return None, None
        field = m.model_fields.get(str(part))
        if field is None:
            return None, None
        m = _model_in(field.annotation)
    return m, field


def _field_of(model: type[BaseModel] | None, loc: Sequence[Any]) -> Any:
    """The pydantic field at ``loc`` of ``model``, or ``None``."""
    return _walk(model, loc)[1]


def _parent_fields(model: type[BaseModel] | None, loc: Sequence[Any]) -> list[str]:
    """The field names of the model at ``loc`` of ``model`` (none if it is no model)."""
    m = _walk(model, loc)[0]
    return sorted(m.model_fields) if m is not None else []


def _required_keys(model: type[BaseModel]) -> list[str]:
    """The keys an example entry of ``model`` must show: its required fields, else its first."""
    return [k for k, f in model.model_fields.items() if f.is_required()] or list(model.model_fields)[:1]


def _list_item(ann: Any) -> Any:
    """The element type of a list or tuple annotation, alone or in an Optional / a union (else None)."""
    if typing.get_origin(ann) in (list, tuple):
        return (typing.get_args(ann) or (None,))[0]
    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        return next((_list_item(a) for a in typing.get_args(ann) if typing.get_origin(a) in (list, tuple)), None)
    return None


def _model_itself(ann: Any) -> type[BaseModel] | None:
    """The model ``ann`` is, alone or in an Optional / a union (not one inside a list or dict)."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        found = [a for a in typing.get_args(ann) if isinstance(a, type) and issubclass(a, BaseModel)]
        return found[0] if len(found) == 1 else None
    return None


def _model_in(ann: Any) -> type[BaseModel] | None:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in getattr(ann, "__args__", ()) or ():
        found = _model_in(a)
        if found is not None:
            return found
    return None


def _validate_params(source: str, path: str, model: type[BaseModel], params: Mapping[str, Any]) -> dict[str, Any]:
    try:
        out = model.model_validate(dict(params)).model_dump(mode="json")
    except ValidationError as e:
        raise ConfigError(format_validation_error(source, path, e, model)) from None
    refuse_invalid_defaults(source, path, model, params)
    return out


def refuse_invalid_defaults(source: str, path: str, model: type[BaseModel], given: Mapping[str, Any]) -> None:
    """Raise :class:`ConfigError` if a default of ``model`` that ``given`` leaves in force breaks
    its own declaration (pydantic never validates defaults): the field, the default, the reason,
    and the two fixes (the optimizer's, strategy's, problem's or reporter's alike)."""
    for message in invalid_default_messages(model, given, "here"):
        where = f"{path}.{message[0]}" if path else message[0]
        raise ConfigError(f"{source}: {where}: {message[1]}")


def invalid_default_messages(model: type[BaseModel], given: Mapping[str, Any] | None,
                             here: str) -> list[tuple[str, str]]:
    """``(key, message)`` per default of ``model`` that breaks its own declaration; ``here`` says
    where a legal value could be given instead (``"here"``, ``"with --params"``)."""
    from .docgen import field_constraints

    fields = {k: f for n, f in model.model_fields.items() for k in (n, f.alias) if k}
    out = []
    for name, value, reason in invalid_defaults(model, given):
        legal = field_constraints(fields[name]) if name in fields else ""
        legal = f"; legal: {name} {legal}" if legal else ""
        out.append((name, f"the plugin's default {value!r} breaks its own declaration ({reason}{legal}); give "
                          f"{name} a legal value {here}, or fix the default in {model.__module__}.{model.__qualname__}"))
    return out


# ---------------------------------------------------------------- loading
def load_experiment(path: str | Path, *, host: PluginHost) -> ResolvedExperiment:
    """Read, validate and resolve an experiment file; raise :class:`ConfigError`.

    ``path`` is a file, else a built-in name such as ``"demo"``; ``host`` holds the
    plugins the file may name (``registry.build_host()``).
    """
    from .library import article, data_kind, experiment_path

    p = experiment_path(path)  # a file, else a built-in name such as "demo"
    raw = read_toml(p)
    kind = data_kind(raw)
    if kind is not None:  # a dozen schema errors would not say what the file is
        raise ConfigError(f"{p}: {article(kind)} {kind} file, not an experiment (it has no [[algorithms]]); an experiment "
                          f"uses it as params = {{ {kind} = \"PATH\" }} of an offshore problem, PATH relative to the "
                          "experiment file")
    return resolve_experiment(raw, source=str(p), base_dir=p.parent, host=host)


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML file ``path`` as a dict; :class:`ConfigError` in one line for a file that is not UTF-8
    TOML (a byte-order mark, and nesting too deep to read, named as such)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text: {e}") from None
    except OSError as e:  # unreadable (permissions), a device that fails, a name too long ...
        raise ConfigError(f"{path}: cannot read the file ({e.strerror or e}); make it readable or give another "
                          "file") from None
    if text.startswith("\ufeff"):
        raise ConfigError(f"{path}: the file starts with a byte-order mark (U+FEFF), which TOML does not allow; "
                          "save it as UTF-8 without BOM")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    except RecursionError:
        raise ConfigError(f"{path}: arrays or tables nested too deeply to read; an experiment needs a few "
                          "levels at most") from None


def resolve_experiment(
    raw: Mapping[str, Any], *, host: PluginHost, source: str = "<config>", base_dir: Path | None = None,
) -> ResolvedExperiment:
    """Validate and resolve an experiment's TOML table against the plugins of ``host``."""
    try:
        exp = ExperimentFile.model_validate(dict(raw))
    except ValidationError as e:
        raise ConfigError(format_validation_error(source, "", e, ExperimentFile)) from None

    for i, r in enumerate(exp.reporters):
        if r not in host.reporters:
            raise ConfigError(f"{source}: reporters[{i}]: {host.reporters.unknown_message(r)}")
    options = _resolve_report_options(exp, source, host)
    for r in exp.reporters:  # options left at their defaults are checked too: a bad one fails the report
        if r not in exp.report_options:
            refuse_invalid_defaults(source, f"report_options.{r}", host.reporters.get(r).obj.Options, {})
    # the problems and each algorithm are checked apart, and every error among them said at once (a
    # file with a bad problem parameter and a bad optimizer parameter took two rounds of validate)
    errors: list[str] = []
    try:
        problems = _resolve_problems(exp, source, base_dir or Path("."), host)
    except ConfigError as e:
        errors.append(str(e))
    labels = [a.label for a in exp.algorithms]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        errors.append(f"{source}: algorithms: labels must be unique; repeated: {', '.join(dup)}. "
                      "Give each entry its own label (e.g. add its setting: \"TJO (pop 50)\")")
    variants = []
    for i, a in enumerate(exp.algorithms):
        try:
            variants.append(_resolve_algorithm(source, f"algorithms[{i}]", a, exp.population, host))
        except ConfigError as e:
            errors.append(str(e))
    if errors:
        raise ConfigError("\n".join(errors))
    by_label = {v.label: (v, exp.algorithms[i]) for i, v in enumerate(variants)}
    for si, sw in enumerate(exp.sweeps):
        if sw.base not in by_label:
            raise ConfigError(
                f"{source}: sweeps[{si}].base: no algorithm labelled {sw.base!r}; "
                f"labels: {', '.join(labels)}{_closest(sw.base, labels)}. Set base to the label of the entry to vary"
            )
        base_v, base_entry = by_label[sw.base]
        new = _expand_sweep(source, si, sw, base_entry, exp.population, host)
        for v in new:
            same = next((w for w in variants if w.label == v.label), None)
            if same is None:
                variants.append(v)
            elif _setting(same) != _setting(v):  # the same variant made twice is run once; another is a clash
                where = next((f"algorithms[{k}]" for k, a in enumerate(exp.algorithms) if a.label == v.label),
                             "an earlier sweep")
                raise ConfigError(
                    f"{source}: sweeps[{si}]: it makes the variant {v.label!r}, a label {where} already gives to "
                    "another configuration; rename that one (or drop it, if the sweep is meant to make it)")
    # a base is left out only when every sweep over it says keep_base = false (one sweep's
    # choice must not take the base away from another sweep that keeps it)
    kept = {sw.base for sw in exp.sweeps if sw.keep_base}
    dropped = {sw.base for sw in exp.sweeps if not sw.keep_base} - kept
    variants = [v for v in variants if v.label not in dropped]
    _check_sizes(source, problems, variants, host)
    _check_budgets(source, exp, variants)
    for r in exp.reporters:  # what a reporter's options name must exist in the experiment
        fault = host.reporters.get(r).obj.option_faults(options.get(r, {}), [v.label for v in variants],
                                                        [p.label for p in problems])
        if fault:
            raise ConfigError(f"{source}: report_options.{r}.{fault}")
    return ResolvedExperiment(
        name=exp.name, description=exp.description, source=source, runs=exp.runs, seed=exp.seed,
        comparison=ComparisonRule(exp.comparison, epsilon=(
            EpsilonSchedule(**(exp.epsilon or EpsilonModel()).model_dump()) if exp.comparison == "epsilon" else None)),
        bound_handling=exp.bound_handling,
        budget=Budget(**exp.budget.model_dump()), problems=tuple(problems), variants=tuple(variants),
        raw=copy.deepcopy(dict(raw)), reporters=tuple(exp.reporters), timeout_s=exp.timeout_s,
        notes=tuple(f"{source}: problem {p.label!r}: {n}" for p in problems
                    for n in host.problems.get(p.name).obj.notes(p.params)) + _budget_notes(source, exp, variants),
        analysis=_resolve_analysis(exp, source, variants), report_options=options,
    )


def _setting(v: Variant) -> tuple:
    """What a variant runs, its label apart."""
    return (v.optimizer, _canonical_json(v.params), _canonical_json(v.strategies), v.population, v.budget)


def _canonical_json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def _budget_notes(source: str, exp: ExperimentFile, variants: list[Variant]) -> tuple[str, ...]:
    """A note when the variants search with unequal budgets (own budgets, or populations under an
    iteration budget): allowed, and said, since their costs then compare unequal searches."""
    groups: dict[str, list[str]] = {}
    shared = Budget(**exp.budget.model_dump())
    budgets = [v.budget or shared for v in variants]  # the budget each variant searches with
    short = [(v, b) for v, b in zip(variants, budgets)
             if b.evaluations is not None and b.iterations is None and b.evaluations - v.population < v.population]
    notes: tuple[str, ...] = ()
    if short:  # allowed (a smoke test), and said: no generation after the initial sample is whole
        (v0, b0), names = short[0], [v.label for v, _ in short]
        notes = (f"{source}: {', '.join(names[:4])}{' and others' if len(names) > 4 else ''}: the evaluation budget "
                 f"leaves less than one population after the initial one (e.g. {v0.label}: {b0.evaluations} "
                 f"evaluations, population {v0.population}), so not one generation is whole: the costs compare "
                 "initial samples, not searches (give at least 3 x population, far more to compare optimizers)",)
    for v, b in zip(variants, budgets):
        if b.evaluations is not None:  # with an iteration cap too, the population decides which binds
            what = f"{b.evaluations} evaluations" + (f" or {b.iterations} iterations x population {v.population}"
                                                      if b.iterations else "")
        else:
            what = f"{b.iterations} iterations x population {v.population}"
        groups.setdefault(what, []).append(v.label)
    if len(groups) < 2:
        return notes
    items = list(groups.items())
    shown = "; ".join(f"{what}: {', '.join(labels[:4])}" + (f" and {len(labels) - 4} more" if len(labels) > 4 else "")
                      for what, labels in items[:4])
    if len(items) > 4:  # a population sweep makes one budget per value: the line stays a line
        shown += f"; and {len(items) - 4} other budgets"
    per_iteration = any(b.evaluations is None for b in budgets)
    also = ("; an iteration's evaluations also differ by optimizer, so one iteration budget is no equal cost either"
            if per_iteration else "")
    return notes + (f"{source}: the algorithms search with unequal budgets ({shown}){also}; their costs compare "
                    "unequal searches (give one [budget] of evaluations to compare at equal cost)",)


def _check_budgets(source: str, exp: ExperimentFile, variants: list[Variant]) -> None:
    """Refuse an evaluation budget the initial population spends whole: no variant would search."""
    for v in variants:
        own = v.budget is not None
        evaluations = v.budget.evaluations if own else exp.budget.evaluations
        if evaluations is not None and evaluations <= v.population:
            # a sweep's variant has its base entry's budget: name that entry
            entry = next((k for k, a in enumerate(exp.algorithms) if a.label == v.label), None)
            if entry is None:
                entry = next((k for k, a in enumerate(exp.algorithms) if v.label.startswith(a.label + "[")), None)
            where = "budget.evaluations" if not own or entry is None else f"algorithms[{entry}].budget.evaluations"
            raise ConfigError(
                f"{source}: {where} = {evaluations}: the initial population of {v.population} (label {v.label!r}) "
                f"spends it all, so no iteration would run; give more than the population, e.g. "
                f"evaluations = {v.population * 50}, or lower the population")


def _resolve_report_options(exp: ExperimentFile, source: str, host: PluginHost) -> dict[str, dict[str, Any]]:
    """Each ``[report_options.NAME]`` validated by reporter NAME's ``Options`` model (defaults filled)."""
    out: dict[str, dict[str, Any]] = {}
    for name, opts in exp.report_options.items():
        if name not in host.reporters:
            raise ConfigError(f"{source}: report_options.{name}: {host.reporters.unknown_message(name)}")
        if name not in exp.reporters:
            raise ConfigError(f"{source}: report_options.{name}: reporter {name!r} is not in reporters "
                              f"{list(exp.reporters)}; add it there or remove its options")
        model = host.reporters.get(name).obj.Options
        out[name] = _validate_params(source, f"report_options.{name}", model, opts)
    return out


def _closest_choice(value: Any, choices: Sequence[str]) -> str | None:
    """The one of ``choices`` closest to ``value``, case aside (difflib's), else None."""
    lowered = {c.lower(): c for c in choices}
    close = difflib.get_close_matches(str(value).lower(), list(lowered), n=1)
    return lowered[close[0]] if close else None


def _closest(value: str, labels: Sequence[str]) -> str:
    """`` (did you mean 'X'?)`` for the label closest to ``value``, case aside; else nothing."""
    close = _closest_choice(value, labels)
    return f" (did you mean {close!r}?)" if close is not None else ""


def _resolve_analysis(exp: ExperimentFile, source: str, variants: Sequence[Variant]) -> dict[str, Any]:
    """``[analysis]`` with its defaults filled in and every label it names checked."""
    a = exp.analysis
    labels = [v.label for v in variants]
    role = a.role or ("sensitivity" if exp.sweeps else "comparison")
    for key in ("reference", "base"):
        value = getattr(a, key)
        if value is not None and value not in labels:
            raise ConfigError(f"{source}: analysis.{key}: no algorithm labelled {value!r}; "
                              f"labels: {', '.join(labels)}{_closest(value, labels)}. Use one of them or remove the key.")
    if role == "sensitivity" and not exp.sweeps:
        raise ConfigError(f"{source}: analysis.role: 'sensitivity' needs at least one [[sweeps]] entry; "
                          "add one or choose role = 'comparison'")
    base = a.base
    if role == "ablation":
        if len(variants) < 2:
            raise ConfigError(f"{source}: analysis.role: an ablation needs two or more algorithms; got {len(variants)}. "
                              "Add the variant without the strategies (or with fewer), or choose role = 'comparison'")
        sets = {v.label: {n for n, _ in v.strategies} for v in variants}
        largest = max(sets.values(), key=len)
        loose = [lab for lab, s in sets.items() if not s <= largest]
        if loose:
            raise ConfigError(f"{source}: analysis.role: an ablation's strategy sets must be nested (each a subset "
                              f"of the largest, {sorted(largest)}); not nested: {', '.join(loose)}. Give those "
                              "variants strategies of the largest set only, or choose role = 'comparison'")
        base = base or min(sets, key=lambda lab: len(sets[lab]))  # first of the fewest, in file order
        _check_ablation(source, variants, base, sets, explicit=a.base is not None)
    elif base is not None:
        raise ConfigError(f"{source}: analysis.base: only an ablation has a base variant; "
                          f"set role = 'ablation' or remove base")
    return {"role": role, "reference": a.reference or labels[0], "base": base, "alpha": a.alpha}


def _check_ablation(source: str, variants: Sequence[Variant], base: str, sets: Mapping[str, set[str]],
                    *, explicit: bool) -> None:
    """An ablation credits each difference to the strategies a variant adds to the base: refuse
    one whose variants differ in anything else (optimizer, its parameters, population, the
    parameters of a strategy two variants share) or do not all contain the base's strategies.
    An algorithm's own budget may differ (an equal-evaluations control); the budget notes say so."""
    fix = "or choose role = 'comparison'"
    where = "analysis.base" if explicit else "analysis.role"
    by = {v.label: v for v in variants}
    b = by[base]
    short = [lab for lab, st in sets.items() if not sets[base] <= st]
    if short:
        raise ConfigError(f"{source}: {where}: an ablation's variants add strategies to its base {base!r} "
                          f"({sorted(sets[base]) or 'no strategies'}); {', '.join(repr(x) for x in short)} lack some. "
                          f"Set analysis.base to a variant whose strategies every other one has, {fix}")
    for v in variants:
        if v.label == base:
            continue
        diff = None
        if v.optimizer != b.optimizer:
            diff = f"optimizer {v.optimizer!r} against {b.optimizer!r}"
        elif v.population != b.population:
            diff = f"population {v.population} against {b.population}"
        elif (key := _first_difference(v.params, b.params)) is not None:
            diff = f"params.{key} = {_shown(v.params.get(key))} against {_shown(b.params.get(key))}"
        if diff is not None:
            raise ConfigError(f"{source}: analysis.role: an ablation's variants may differ only in the strategies "
                              f"they add to the base {base!r}; {v.label!r} differs from it in {diff}. Give it the "
                              f"base's settings, {fix}")
    # a strategy two variants share (the base among them, first) must be configured alike in both
    seen: dict[str, tuple[str, dict[str, Any]]] = {n: (base, dict(p)) for n, p in b.strategies}
    for v in variants:
        for name, params in v.strategies:
            label, first = seen.setdefault(name, (v.label, dict(params)))
            if (key := _first_difference(dict(params), first)) is not None:
                raise ConfigError(f"{source}: analysis.role: an ablation's variants may differ only in the strategies "
                                  f"they add; {name!r} has {key} = {_shown(dict(params).get(key))} in {v.label!r} and "
                                  f"{_shown(first.get(key))} in {label!r}. Configure it alike in both, {fix}")


def _first_difference(a: Mapping[str, Any], b: Mapping[str, Any]) -> str | None:
    """The first key (sorted) whose value differs between the parameter tables ``a`` and ``b``
    (a key missing on one side differs), or None when they are alike."""
    return next((k for k in sorted(set(a) | set(b)) if _canonical_json(a.get(k)) != _canonical_json(b.get(k))), None)


def _resolve_problems(exp: ExperimentFile, source: str, base_dir: Path, host: PluginHost) -> list[ProblemSetup]:
    entries = [exp.problem] if exp.problem is not None else list(exp.problems or [])
    prefix = (lambda i: "problem") if exp.problem is not None else (lambda i: f"problems[{i}]")
    out: list[ProblemSetup] = []
    errors: list[str] = []  # each entry's first error, every entry's said at once
    for i, pe in enumerate(entries):
        try:
            out += _resolve_problem(source, prefix(i), pe, base_dir, host)
        except ConfigError as e:
            errors.append(str(e))
    if errors:
        raise ConfigError("\n".join(errors))
    plabels = [p.label for p in out]
    if len(set(plabels)) != len(plabels):
        raise ConfigError(f"{source}: problems: give each problem a unique label (labels: {plabels})")
    return out


def _resolve_problem(source: str, where: str, pe: Any, base_dir: Path, host: PluginHost) -> list[ProblemSetup]:
    """The problems of one ``[problem]`` / ``[[problems]]`` entry ``pe`` (one per combination of
    its listed parameters), or the first error among them."""
    if pe.name not in host.problems:
        raise ConfigError(f"{source}: {where}.name: {host.problems.unknown_message(pe.name)}")
    cls = host.problems.get(pe.name).obj
    out = []
    for suffix, raw in _expand_problem(source, f"{where}.params", cls, pe.params):
        try:
            params = cls.resolve_params(raw, base_dir)
        except ValidationError as e:
            raise ConfigError(format_validation_error(source, f"{where}.params", e, cls.Params)) from None
        except MtjoError as e:
            raise ConfigError(f"{source}: {where}.params: {e}") from None
        refuse_invalid_defaults(source, f"{where}.params", cls.Params, raw)
        out.append(ProblemSetup(label=(pe.label or pe.name) + suffix, name=pe.name, params=params,
                                plugins=plugin_versions([host.problems.get(pe.name)])))
    return out


def _expand_problem(source: str, path: str, cls: Any, params: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """One ``(label suffix, params)`` per combination of the listed expandable params.

    A parameter named in ``cls.expandable`` whose value is a list is a grid axis; the
    suffix names the combination (``[function=3,dim=5]``), empty when nothing is listed.
    """
    axes = [(k, params[k]) for k in cls.expandable if isinstance(params.get(k), list)]
    for k, values in axes:
        if not values:
            raise ConfigError(f"{source}: {path}.{k}: an empty list expands into no problem; give at least one value")
    if not axes:
        return [("", dict(params))]
    out = []
    for combo in itertools.product(*[v for _, v in axes]):
        raw = {**params, **{k: v for (k, _), v in zip(axes, combo)}}
        out.append(("[" + ",".join(f"{k}={_fmt(v)}" for (k, _), v in zip(axes, combo)) + "]", raw))
    return out


def algorithm_of(raw: Mapping[str, Any], label: str, *, host: PluginHost) -> AlgorithmConfig | None:
    """The resolved configuration of the ``[[algorithms]]`` entry ``label`` of an experiment
    table (``raw``, as stored), also when a sweep did not keep it (``keep_base = false``);
    None when no entry has that label."""
    exp = ExperimentFile.model_validate(dict(raw))
    entry = next((a for a in exp.algorithms if a.label == label), None)
    if entry is None:
        return None
    return _resolve_algorithm("<stored experiment>", "algorithms", entry, exp.population, host).algorithm


def _resolve_algorithm(source: str, path: str, a: AlgorithmEntry, population: int, host: PluginHost) -> Variant:
    if a.optimizer not in host.optimizers:
        raise ConfigError(f"{source}: {path}.optimizer: {host.optimizers.unknown_message(a.optimizer)}")
    obj = host.optimizers.get(a.optimizer).obj
    preset: str | None = None
    params = dict(a.params)
    strategies: list[tuple[str, dict[str, Any]]] = []
    if isinstance(obj, Preset):
        preset = obj.name
        opt_name = obj.optimizer
        cls = host.optimizers.get(opt_name).obj
        _check_preset(source, path, obj, cls, host)
        params = {**obj.params, **params}
        strategies = [(n, dict(p)) for n, p in obj.strategies]
    else:
        opt_name, cls = a.optimizer, obj
    given = [se.name for se in a.strategies]
    twice = sorted({n for n in given if given.count(n) > 1})
    if twice:  # before a preset's strategies are merged in: a second entry would silently override the first
        raise ConfigError(f"{source}: {path}.strategies: each strategy may appear once; {', '.join(map(repr, twice))} "
                          f"is given {max(given.count(n) for n in twice)} times ({given}); keep one entry and put "
                          "all its parameters in it")
    for se in a.strategies:
        for k, (n, p) in enumerate(strategies):
            if n == se.name:
                strategies[k] = (n, {**p, **se.params})
                break
        else:
            strategies.append((se.name, dict(se.params)))
    absent = missing_module(cls)
    if absent is not None:  # before its parameters: their validators may need the module themselves
        raise ConfigError(f"{source}: {path}.optimizer = {a.optimizer!r}: needs the Python package {absent}; "
                          "or use another optimizer")
    params = _validate_params(source, f"{path}.params", cls.Params, params)
    offered = set(cls.hook_points) | set(FRAMEWORK_HOOKS)
    resolved_s: list[tuple[str, dict[str, Any]]] = []
    names = [n for n, _ in strategies]
    if len(set(names)) != len(names):
        raise ConfigError(f"{source}: {path}.strategies: each strategy may appear once; got {names}")
    for k, (sname, sparams) in enumerate(strategies):
        spath = f"{path}.strategies[{k}]"
        if sname not in host.strategies:
            raise ConfigError(f"{source}: {spath}.name: {host.strategies.unknown_message(sname)}")
        scls = host.strategies.get(sname).obj
        missing = set(scls.requires) - offered
        if missing:
            needed = set(scls.requires)
            able = [e.name for e in host.optimizers.entries() if isinstance(e.obj, type)
                    and needed <= set(getattr(e.obj, "hook_points", ())) | set(FRAMEWORK_HOOKS)]
            fix = (f"Use an optimizer that offers them ({', '.join(repr(n) for n in able[:3])}"
                   f"{', ...' if len(able) > 3 else ''}) or drop the strategy" if able else
                   "No registered optimizer offers them: drop the strategy, or install the package whose "
                   "optimizer offers them")
            raise ConfigError(
                f"{source}: {spath}: strategy {sname!r} needs hook point(s) {sorted(missing)}, "
                f"which optimizer {opt_name!r} does not offer (it offers {sorted(offered)}). {fix}."
            )
        resolved_s.append((sname, _validate_params(source, f"{spath}.params", scls.Params, sparams)))
    pop = a.population or population
    if pop < cls.min_population:
        where = f"{path}.population" if a.population else "population"
        raise ConfigError(f"{source}: {where}: optimizer {opt_name!r} needs a population of at least "
                          f"{cls.min_population}, got {pop} (label {a.label!r}). Raise the population.")
    used = [host.optimizers.get(a.optimizer), host.optimizers.get(opt_name),
            *(host.strategies.get(n) for n, _ in resolved_s)]
    return Variant(label=a.label, optimizer=opt_name, params=params, strategies=tuple(resolved_s),
                   population=pop, preset=preset,
                   budget=Budget(**a.budget.model_dump()) if a.budget is not None else None,
                   plugins=plugin_versions(used))


def _check_preset(source: str, path: str, preset: Preset, cls: type, host: PluginHost) -> None:
    """Refuse a preset whose own parameters or strategies are wrong, naming the preset (and the
    plugin that registered it), not the experiment file that only named it."""
    entry = host.optimizers.get(preset.name)
    who = f"preset {preset.name!r} (registered by plugin {entry.plugin!r})"
    where = f"{path}.optimizer = {preset.name!r}"
    try:
        _validate_params(who, "params", cls.Params, preset.params)
        for k, (sname, sparams) in enumerate(preset.strategies):
            if sname not in host.strategies:
                raise ConfigError(f"{who}: strategies[{k}]: {host.strategies.unknown_message(sname)}")
            _validate_params(who, f"strategies[{k}] ({sname}).params", host.strategies.get(sname).obj.Params, sparams)
    except ConfigError as e:
        raise ConfigError(f"{source}: {where}: {e} (a fault of the preset: fix its registration, or name "
                          f"{preset.optimizer!r} with your own parameters and strategies)") from None


def _set_path(entry: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    if parts[0] == "population" and len(parts) == 1:
        entry["population"] = value
    elif parts[0] == "params" and len(parts) == 2:
        entry.setdefault("params", {})[parts[1]] = value
    elif parts[0] == "strategies" and len(parts) == 3:
        for s in entry.setdefault("strategies", []):
            if s["name"] == parts[1]:
                s.setdefault("params", {})[parts[2]] = value
                return
        entry["strategies"].append({"name": parts[1], "params": {parts[2]: value}})
    else:
        raise ValueError(
            f"parameter path {dotted!r} is not one of 'population', 'params.NAME' or "
            "'strategies.STRATEGY.NAME'"
        )


def _fmt(v: Any) -> str:
    return "[" + ",".join(_fmt(x) for x in v) + "]" if isinstance(v, list) else str(v)


def sweep_setting(cfg: AlgorithmConfig, dotted: str) -> str | None:
    """The value a resolved configuration has at a sweep's parameter path (the paths
    :func:`_set_path` writes), formatted as in sweep labels; ``None`` where it has none."""
    parts = dotted.split(".")
    if parts == ["population"]:
        value: Any = cfg.population
    elif parts[0] == "params" and len(parts) == 2:
        value = cfg.params.get(parts[1])
    elif parts[0] == "strategies" and len(parts) == 3:
        value = dict(cfg.strategies).get(parts[1], {}).get(parts[2])
    else:
        return None
    return None if value is None else _fmt(value)


#: the most variants one sweep may make
MAX_SWEEP_VARIANTS = 10_000


def sweep_variants(base: str, parameters: Mapping[str, Sequence[Any]], mode: str = "one_at_a_time"
                   ) -> list[tuple[str, tuple[tuple[str, Any], ...]]]:
    """(label, ((parameter path, value), ...)) of every variant a sweep of ``base`` makes, in order:
    one per value of each parameter (``one_at_a_time``), or one per combination (``grid``)."""
    items = list(parameters.items())
    if mode == "grid":
        combos = [tuple(zip([k for k, _ in items], vals)) for vals in itertools.product(*[v for _, v in items])]
    else:
        combos = [((k, v),) for k, vals in items for v in vals]
    return [(f"{base}[" + ",".join(f"{k}={_fmt(v)}" for k, v in combo) + "]", combo) for combo in combos]


def _expand_sweep(source: str, si: int, sw: SweepEntry, base: AlgorithmEntry, population: int,
                  host: PluginHost) -> list[Variant]:
    base_strategies = [n for n, _ in _resolve_algorithm(source, "sweeps base", base, population, host).strategies]
    items = list(sw.parameters.items())
    for pname, values in items:
        if not values:
            raise ConfigError(f"{source}: sweeps[{si}].parameters.{pname}: give at least one value")
        seen = [_fmt(v) for v in values]
        twice = next((v for i, v in enumerate(seen) if v in seen[:i]), None)
        if twice is not None:  # the two would be one variant with one label: the list would mislead
            raise ConfigError(f"{source}: sweeps[{si}].parameters.{pname} = {values!r}: {twice} is listed twice; "
                              "list each value once")
    made = math.prod(len(v) for _, v in items) if sw.mode == "grid" else sum(len(v) for _, v in items)
    if made > MAX_SWEEP_VARIANTS:  # each is validated and run: the file would hang validation, not just run long
        sizes = " x ".join(str(len(v)) for _, v in items) if sw.mode == "grid" else " + ".join(str(len(v)) for _, v in items)
        raise ConfigError(f"{source}: sweeps[{si}]: {sw.mode} of {sizes} values makes {made:,} variants, above "
                          f"{MAX_SWEEP_VARIANTS:,}; sweep fewer values, or split it into several sweeps or files")
    out = []
    for label, combo in sweep_variants(base.label, sw.parameters, sw.mode):
        entry = base.model_dump(mode="python")
        entry["strategies"] = [dict(s) for s in entry["strategies"]]
        for pname, value in combo:
            try:
                _set_path(entry, pname, value)
            except ValueError as e:
                raise ConfigError(f"{source}: sweeps[{si}].parameters.{pname}: {e}") from None
        entry["label"] = label
        where = f"sweeps[{si}] ({label})"
        try:
            ae = AlgorithmEntry.model_validate(entry)
        except ValidationError as e:
            raise ConfigError(format_validation_error(source, where, e, AlgorithmEntry)) from None
        variant = _resolve_algorithm(source, where, ae, population, host)
        if [n for n, _ in variant.strategies] != base_strategies:
            added = sorted({n for n, _ in variant.strategies} - set(base_strategies))
            raise ConfigError(
                f"{source}: sweeps[{si}].parameters: a sweep varies parameters of {base.label!r} and must not "
                f"add a strategy; {base.label!r} has strategies {base_strategies or '[]'}, the sweep adds {added}. "
                f"Add the strategy to {base.label!r} itself or sweep one of its own strategies.")
        out.append(variant)
    return out


def _physical_memory() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # not POSIX
        return None


#: float arrays of population size the run loop holds at once at least (positions,
#: personal bests, candidates, their repaired copy)
_ARRAYS_PER_RUN = 4


def _check_sizes(source: str, problems: Sequence[ProblemSetup], variants: Sequence[Variant],
                 host: PluginHost) -> None:
    """Refuse a population x dimension that cannot fit in this machine's memory.

    Builds each problem once (as a worker will) to learn its dimension; a problem
    that cannot be built from its validated parameters is refused here too.
    """
    memory = _physical_memory()
    for i, p in enumerate(problems):
        cls = host.problems.get(p.name).obj
        try:
            prob = cls.from_params(p.params)
            bad = next(filter(None, (bounds_error(prob, a) for a in range(prob.n_agents))), None)
            if bad is not None:  # refused before any run: every run would search an empty or unbounded box
                raise ConfigError(bad if p.label == p.name else f"problem {p.name!r}: {bad}")
            which = "" if p.label == p.name else f"problem {p.name!r}: "  # the caller names the label
            for a in range(prob.n_agents):  # the framework samples and repairs by the bounds, sizes by dimension()
                size = len(prob.bounds(a)[0])
                if prob.dimension(a) != size:
                    raise ConfigError(f"{which}agent {a}: dimension() = {prob.dimension(a)} but its "
                                      f"bounds have {size} entries; make dimension() return the length of the "
                                      "bounds (the default does)")
                try:
                    f_opt = prob.optimum(a)  # a NaN here made every run's f - f_opt NaN, in the IOH export too
                except Exception as e:  # noqa: BLE001 - the plugin's fault, named as optimum()'s
                    raise ConfigError(f"{which}agent {a}: optimum() raised {type(e).__name__}: "
                                      f"{' '.join(str(e).split())}; fix the problem's optimum() (None when the "
                                      "optimum is not known)") from None
                if f_opt is not None and not (isinstance(f_opt, numbers.Real) and not isinstance(f_opt, bool)
                                              and math.isfinite(float(f_opt))):
                    raise ConfigError(f"{which}agent {a}: optimum() = {f_opt!r}; a known optimum is a "
                                      "finite number, else None: fix the problem's optimum()")
            dims = sum(prob.dimension(a) for a in range(prob.n_agents))
        except MtjoError as e:
            raise ConfigError(f"{source}: problem {p.label!r}: {e}") from None
        except Exception as e:  # noqa: BLE001 - a plugin's fault, reported as where it happens
            first = str(e).strip().splitlines()[0] if str(e).strip() else ""
            which = "" if p.label == p.name else f" (problem {p.name!r})"
            raise ConfigError(f"{source}: problem {p.label!r}{which} cannot be built from its "
                              f"parameters ({type(e).__name__}: {first})") from None
        if memory is None:
            continue
        for v in variants:
            need = v.population * dims * 8 * _ARRAYS_PER_RUN
            if need > memory:
                raise ConfigError(
                    f"{source}: variant {v.label!r} on {p.label!r}: population {v.population} x dimension "
                    f"{dims} needs at least {need / 2**30:.1f} GiB for its populations alone, more than this "
                    f"machine's {memory / 2**30:.1f} GiB of memory. Lower the population or the dimension.")
