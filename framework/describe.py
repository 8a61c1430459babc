"""``mtjo-bench describe NAME``: one plugin's parameters, package and references.

A name is looked up in every registry (optimizers, strategies, problems, reporters);
a name several kinds use is described once per kind.  References are the plugin
class's ``references`` attribute (a tuple of citations) when it declares one, and
nothing else: a module docstring describes the module, it is no citation.
"""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING, Any

from .docgen import field_constraints, field_default, plain, type_name
from .errors import PluginError
from .registry import KINDS, Entry, PluginHost, Preset

if TYPE_CHECKING:  # pragma: no cover
    from rich.console import Console

__all__ = ["find_entries", "describe", "parameter_rows"]


def find_entries(name: str, host: PluginHost) -> list[Entry]:
    """Every registered plugin called ``name``; an unknown name is a :class:`PluginError` listing the valid ones."""
    found = [host.registry(k).get(name) for k in KINDS if name in host.registry(k)]
    if not found:
        valid = sorted({n for k in KINDS for n in host.registry(k).names()})
        import difflib

        close = difflib.get_close_matches(name, valid, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise PluginError(f"no optimizer, strategy, problem or reporter is called {name!r}{hint}. "
                          f"Registered names: {', '.join(valid)} (`mtjo-bench list` describes them)")
    return found


def parameter_rows(model: Any) -> list[tuple[str, str, str, str, str]]:
    """(name, type, range, default, description) of every field of a pydantic parameter model."""
    if model is None:
        return []
    return [(n, type_name(f.annotation), field_constraints(f), field_default(f), f.description or "")
            for n, f in model.model_fields.items()]


def _references(obj: Any) -> list[str]:
    """The citations ``obj`` declares (its ``references``: a tuple of strings, or one string)."""
    refs = getattr(obj, "references", ()) or ()
    return [refs] if isinstance(refs, str) else [str(r) for r in refs]


def _params_table(title: str, model: Any, overrides: dict[str, Any] | None = None):
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(title), title_justify="left")
    for col in ("parameter", "type", "range", "default", "description"):
        t.add_column(col, overflow="fold", no_wrap=col == "parameter")
    for n, typ, rng, default, desc in parameter_rows(model):
        if overrides and n in overrides:
            default = f"{plain(overrides[n])!r} (preset; plain default {default})"
        t.add_row(*map(escape, (n, typ, rng or "-", str(default), desc)))
    return t


def describe(name: str, console: "Console", host: PluginHost) -> None:
    """Print every plugin called ``name``: kind, package, plugin, summary, parameters, references."""
    from rich.markup import escape

    for e in find_entries(name, host):
        console.print(f"[bold]{escape(e.name)}[/bold] " + escape(f"({e.kind}) from {e.package}, plugin {e.plugin}"),
                      highlight=False)
        if e.summary:
            console.print(textwrap.indent(e.summary, "  "), highlight=False, markup=False)
        if isinstance(e.obj, Preset):
            p = e.obj
            strat = ", ".join(s for s, _ in p.strategies) or "none"
            console.print(f"  preset: optimizer {p.optimizer} with strategies {strat}", highlight=False, markup=False)
            opt = host.optimizers.get(p.optimizer).obj
            console.print(_params_table(f"optimizer {p.optimizer}", opt.Params, p.params))
            for s, sp in p.strategies:
                console.print(_params_table(f"strategy {s}", host.strategies.get(s).obj.Params, sp))
            console.print()
            continue
        obj = e.obj
        console.print(f"  class: {obj.__module__}.{obj.__qualname__}", highlight=False, markup=False)
        if e.kind == "optimizer":
            hooks = ", ".join(sorted(obj.hook_points)) or "none beyond the framework's"
            console.print(f"  selection: {obj.selection}; extra hook points offered: {hooks}", highlight=False,
                          markup=False)
        if e.kind == "strategy":
            console.print(f"  hook points needed: {', '.join(sorted(obj.requires)) or 'none'}", highlight=False,
                          markup=False)
        model = getattr(obj, "Params", None)
        heading = "parameters"
        if e.kind == "reporter":  # a reporter's settings are its options ([report_options.NAME])
            model, heading = getattr(obj, "Options", None), "options"
        if model is not None and model.model_fields:
            console.print(_params_table(heading, model))
            from .config import invalid_default_messages

            for key, why in invalid_default_messages(model, {}, "in the experiment file"):
                console.print(f"  warning: {key}: {why}", highlight=False, markup=False, soft_wrap=True)
        else:
            console.print(f"  {heading}: none")
        refs = _references(obj)
        if refs:
            console.print("  references:", highlight=False)
            for r in refs:
                console.print(textwrap.indent(textwrap.fill(r, width=max(40, console.width - 6)), "    "),
                              highlight=False, markup=False)
        console.print()
