"""Plugin manager and registries.

Built-ins and third-party plugins arrive by the same path: every module named in
the ``mtjo_bench`` entry-point group is loaded by pluggy and its ``mtjo_register_*``
hooks are called with a :class:`Registry`.  Discovery by entry points works in
any process (workers included), because it never relies on import side effects.
"""

from __future__ import annotations

import difflib
import inspect
import re
import sys
from dataclasses import dataclass, field
from typing import Any, Generic, Iterable, TypeVar

import pluggy

from . import hookspec
from .errors import PluginError

__all__ = ["BrokenPlugin", "Entry", "Preset", "PluginContractError", "Registry", "contract_fault", "PluginHost", "get_host", "build_host", "plugin_versions"]

T = TypeVar("T")

KINDS = ("optimizer", "strategy", "problem", "reporter")

#: what an uninstalled checkout (no entry points, so no plugins) is told
NO_PLUGINS_HINT = "install mtjo-bench (pip install -e .)"
#: the distribution of the framework and its built-in plugins (its version is stored with every run already)
FRAMEWORK_DISTRIBUTION = "mtjo-bench"


def _normalized(name: str) -> str:
    """A distribution name in its canonical form (PEP 503: case, ``-``, ``_`` and ``.`` folded)."""
    return "-".join(name.replace("_", "-").replace(".", "-").lower().split("-"))


@dataclass(frozen=True)
class Entry(Generic[T]):
    """One registered plugin class and where it came from."""

    name: str
    obj: T
    plugin: str
    package: str
    kind: str

    @property
    def summary(self) -> str:
        """The first paragraph of the plugin's docstring as one line (a sentence wrapped over
        several lines of source is not cut at the first line break)."""
        doc = self.obj.doc if isinstance(self.obj, Preset) else (getattr(self.obj, "__doc__", None) or "")
        return " ".join(re.split(r"\n\s*\n", inspect.cleandoc(doc))[0].split())

    @property
    def distribution(self) -> tuple[str, str] | None:
        """``(name, version)`` of the installed distribution that registered this plugin, None
        for mtjo-bench itself and for a plugin that came from no distribution (``"<not installed>"``,
        registered directly, as tests do)."""
        name, _, version = self.package.partition(" ")
        if not version or name.startswith("<") or _normalized(name) == FRAMEWORK_DISTRIBUTION:
            return None
        return name, version


@dataclass(frozen=True)
class Preset:
    """A named configuration of an existing optimizer (e.g. ``mtjo`` = TJO + G + M + Q)."""

    name: str
    optimizer: str
    params: dict[str, Any] = field(default_factory=dict)
    strategies: tuple[tuple[str, dict[str, Any]], ...] = ()
    doc: str = ""


@dataclass(frozen=True)
class BrokenPlugin:
    """A plugin that could not be loaded or could not register; the others work."""

    name: str
    entry_point: str  # "name = module" as declared, or the plugin name for a failing hook
    package: str
    error: str  # "ExceptionType: message"

    @property
    def message(self) -> str:
        if self.package == "<direct>":  # given to build_host(plugins=...), not installed
            return f"plugin {self.name!r} (registered directly) was skipped: {self.error}"
        return (f"plugin {self.name!r} (entry point {self.entry_point!r}, package {self.package}) is broken "
                f"and was skipped: {self.error}. Fix or reinstall that package, or uninstall it; "
                "every other plugin works")


#: the distribution of the built-in plugins (their package string is "mtjo-bench VERSION")
_OWN_DIST = "mtjo-bench"


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


class PluginContractError(PluginError):
    """A plugin class that breaks its kind's contract (no name, no ``step``, a ``Params`` that
    is not strict, ...): its plugin is skipped as broken, the others work."""


def _qualname(obj: Any) -> str:
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', type(obj).__name__)}"


#: the methods a strategy implements for each hook point the framework knows (one is enough)
STRATEGY_HOOK_METHODS = {"guidance": ("guidance_centre", "guidance_points"), "after_update": ("after_update",),
                         "end_of_iteration": ("end_of_iteration",)}


def contract_fault(kind: str, obj: Any) -> str | None:
    """What makes ``obj`` unfit to register as a ``kind``, said as "<fault>: <fix>", or None.

    Checked once, at registration, what would otherwise surface in every run, or never:
    the base class, an implemented update rule, the strict ``Params``/``Options`` base that
    refuses unknown keys and quoted numbers, an optimizer's ``selection``, and for a
    strategy a method for each framework hook point it requires.
    """
    from .optimizer import Optimizer, OptimizerParams, Strategy, StrategyParams
    from .problem import Problem, ProblemParams
    from .report import Reporter, ReporterOptions

    base, model, attr = {"optimizer": (Optimizer, OptimizerParams, "Params"),
                         "strategy": (Strategy, StrategyParams, "Params"),
                         "problem": (Problem, ProblemParams, "Params"),
                         "reporter": (Reporter, ReporterOptions, "Options")}[kind]
    lib = f"mtjo_bench.{base.__name__}"
    if not (isinstance(obj, type) and issubclass(obj, base)):
        return f"is not a subclass of {lib}: derive the class from it"
    declared = getattr(obj, attr, None)
    if not (isinstance(declared, type) and issubclass(declared, model)):
        return (f"has {attr} = {declared!r}, not a subclass of mtjo_bench.{model.__name__}: derive {attr} from it "
                "(its strict validation refuses unknown keys and values of the wrong type)")
    if inspect.isabstract(obj):
        missing = ", ".join(f"{m}()" for m in sorted(getattr(obj, "__abstractmethods__", ())))
        return f"leaves the abstract method(s) {missing} undefined, so it cannot be built: define them in the class"
    if kind == "optimizer" and obj.selection not in ("greedy", "replace"):
        return f"has selection = {obj.selection!r}: use \"greedy\" or \"replace\""
    if kind == "strategy":
        requires = obj.requires
        if not isinstance(requires, (set, frozenset, list, tuple)) or not all(isinstance(h, str) for h in requires):
            return f"has requires = {requires!r}: give a set of hook point names, e.g. frozenset({{\"after_update\"}})"
        for hook in sorted(requires):
            methods = STRATEGY_HOOK_METHODS.get(hook, ())
            if methods and all(getattr(obj, m) is getattr(Strategy, m) for m in methods):
                return (f"requires hook point {hook!r} but does not define {' or '.join(f'{m}()' for m in methods)}"
                        ", so it would never act: define it, or drop the hook point from requires")
    return None


class Registry(Generic[T]):
    """Name -> plugin class for one kind of plugin.

    A second plugin that claims a taken name is an error naming both plugins; an
    unknown name is an error listing the valid names.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry] = {}
        self._current: tuple[str, str] = ("<direct>", "<unknown>")
        #: plugins that failed to load; named when a name is unknown (one may provide it)
        self.broken: list[BrokenPlugin] = []

    # set by the host while one plugin's hook runs, for attribution
    def _set_current(self, plugin: str, package: str) -> None:
        self._current = (plugin, package)

    def add(self, obj: Any, name: str | None = None) -> None:
        """Register ``obj`` under ``name`` (default: its ``name`` attribute)."""
        key = name or getattr(obj, "name", "")
        if not isinstance(key, str) or not key:
            raise PluginContractError(
                f"{self.kind} {obj!r} from plugin {self._current[0]!r} has no name: "
                "set the class attribute `name = \"...\"`"
            )
        fault = None if isinstance(obj, Preset) else contract_fault(self.kind, obj)
        if fault:
            raise PluginContractError(f"{self.kind} {key!r} ({_qualname(obj)}) from plugin {self._current[0]!r} "
                                      f"{fault}")
        if key in self._entries:
            old = self._entries[key]
            raise PluginError(
                f"{self.kind} name {key!r} is claimed twice: by plugin {old.plugin!r} "
                f"(package {old.package}) and by plugin {self._current[0]!r} "
                f"(package {self._current[1]}), which is skipped; rename one of them"
            )
        self._entries[key] = Entry(key, obj, self._current[0], self._current[1], self.kind)

    def add_preset(
        self,
        name: str,
        *,
        optimizer: str,
        params: dict[str, Any] | None = None,
        strategies: Iterable[tuple[str, dict[str, Any]]] = (),
        doc: str = "",
    ) -> None:
        """Register a named configuration of an optimizer (only on the optimizer registry)."""
        if self.kind != "optimizer":
            raise PluginError(f"presets belong to the optimizer registry, not the {self.kind} one")
        preset = Preset(name, optimizer, dict(params or {}), tuple((s, dict(p)) for s, p in strategies), doc)
        self.add(preset, name=name)

    def get(self, name: str) -> Entry:
        try:
            return self._entries[name]
        except KeyError:
            raise PluginError(self.unknown_message(name)) from None

    def unknown_message(self, name: Any) -> str:
        valid = sorted(self._entries)
        plural = "strategies" if self.kind == "strategy" else f"{self.kind}s"
        if not valid:
            return (f"unknown {self.kind} {name!r}: no {plural} registered; {NO_PLUGINS_HINT}, "
                    f"or the package that provides {plural}")
        close = difflib.get_close_matches(str(name), valid, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        msg = f"unknown {self.kind} {name!r}{hint}. Valid {plural}: {', '.join(valid)}"
        if not close:
            msg += (f". If a package you installed provides it, that package needs an entry point in the group "
                    f"'mtjo_bench' naming its plugin module (docs/plugins.md in the project's repository); "
                    f"`mtjo-bench list` shows what is found")
        if self.broken:
            msg += (". Broken plugin(s) that may provide it: "
                    + "; ".join(f"{b.name!r} (package {b.package}: {b.error})" for b in self.broken))
        return msg

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def names(self) -> list[str]:
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        return [self._entries[k] for k in sorted(self._entries)]


class PluginHost:
    """Holds the pluggy manager and the four registries."""

    def __init__(self, pm: pluggy.PluginManager, packages: dict[int, str] | None = None,
                 broken: Iterable[BrokenPlugin] = ()) -> None:
        self.pm = pm
        self.optimizers: Registry = Registry("optimizer")
        self.strategies: Registry = Registry("strategy")
        self.problems: Registry = Registry("problem")
        self.reporters: Registry = Registry("reporter")
        #: plugins that failed to import or to register (reported once by the CLI, listed by `list`)
        self.broken: list[BrokenPlugin] = list(broken)
        packages = dict(packages or {})
        for p, d in pm.list_plugin_distinfo():
            packages.setdefault(id(p), f"{d.project_name} {d.version}")
        calls = [
            ("mtjo_register_optimizers", self.optimizers),
            ("mtjo_register_strategies", self.strategies),
            ("mtjo_register_problems", self.problems),
            ("mtjo_register_reporters", self.reporters),
        ]
        for hook_name, registry in calls:
            hook = getattr(pm.hook, hook_name)
            # call each implementation separately so every entry knows its plugin: the project's own
            # plugins first, so that a name another plugin claims too stays the built-in one, then
            # the others by package and plugin name (entry points are found in the file system's
            # order, which differs between machines: a clash must resolve alike on every host)
            def order(i) -> tuple[bool, str, str]:
                package = packages.get(id(i.plugin), "")
                if package.startswith(f"{_OWN_DIST} "):
                    return (False, "", "")  # the built-ins keep their own order (a stable sort)
                return (True, package, str(i.plugin_name))

            impls = sorted(reversed(hook.get_hookimpls()), key=order)
            for impl in impls:
                package = packages.get(id(impl.plugin), "<not installed>")
                if any(b.name == impl.plugin_name for b in self.broken):
                    continue
                registry._set_current(impl.plugin_name, package)
                try:
                    impl.function(registry=registry)
                except PluginError as e:
                    # a class unfit to register, or a name another plugin registered first: this plugin is
                    # skipped (the message names both), the others and every command go on
                    self._skip(impl.plugin_name, package, str(e))
                except (Exception, SystemExit) as e:  # noqa: BLE001 - a faulty plugin must not break the others
                    self._skip(impl.plugin_name, package, f"{hook_name} raised {_one_line(e)}")
            registry._set_current("<direct>", "<unknown>")
        for r in (self.optimizers, self.strategies, self.problems, self.reporters):
            r.broken = self.broken

    def _skip(self, plugin: str, package: str, why: str) -> None:
        """Mark ``plugin`` broken and take back what it registered (before it failed) in every registry."""
        self.broken.append(BrokenPlugin(plugin, plugin, package, why))
        for r in (self.optimizers, self.strategies, self.problems, self.reporters):
            for name in [n for n, e in r._entries.items() if e.plugin == plugin]:
                del r._entries[name]
        # another plugin's preset of an optimizer taken back could never resolve: taken back too, and said
        for name, e in list(self.optimizers._entries.items()):
            if isinstance(e.obj, Preset) and e.obj.optimizer not in self.optimizers._entries:
                del self.optimizers._entries[name]
                self.broken.append(BrokenPlugin(f"{e.plugin} (preset {name!r})", e.plugin, e.package,
                                                f"its optimizer {e.obj.optimizer!r} came from plugin {plugin!r}, "
                                                "which was skipped"))

    def warm_up(self, problems: list[str] | None = None) -> None:
        """Run the plugins' ``mtjo_warm_up`` hooks in this process for ``problems`` (None: all); a
        failure is a warning (the runs then start cold: the first pays the loading in its wall time)."""
        try:
            self.pm.hook.mtjo_warm_up(problems=None if problems is None else list(problems))
        except Exception as e:  # noqa: BLE001 - a plugin's warm-up must not stop the runs
            sys.stderr.write(f"mtjo-bench: warning: warming up the plugins failed ({type(e).__name__}: {e}); "
                             "the first run starts cold\n")

    @property
    def empty(self) -> bool:
        """True when no plugin of any kind is registered (e.g. a checkout that is not installed)."""
        return not any(r.names() for r in (self.optimizers, self.strategies, self.problems, self.reporters))

    def registry(self, kind: str) -> Registry:
        return {"optimizer": self.optimizers, "strategy": self.strategies,
                "problem": self.problems, "reporter": self.reporters}[kind]


def plugin_versions(entries: Iterable[Entry]) -> dict[str, str]:
    """Distribution name -> version of the third-party plugins among ``entries`` (sorted by name);
    built-in plugins and plugins from no distribution are left out (:attr:`Entry.distribution`)."""
    found = dict(d for e in entries if (d := e.distribution) is not None)
    return dict(sorted(found.items()))


def build_host(*, entry_points: bool = True, plugins: Iterable[Any] = ()) -> PluginHost:
    """A fresh host: entry-point plugins (unless disabled) plus ``plugins`` objects."""
    pm = pluggy.PluginManager(hookspec.PROJECT)
    pm.add_hookspecs(hookspec)
    packages: dict[int, str] = {}
    broken: list[BrokenPlugin] = []
    if entry_points:
        _load_entry_points(pm, packages, broken)
    for p in plugins:
        name = pm.register(p)
        idle = _does_nothing(pm, p)
        if idle:  # as for an entry point: a misnamed hook or a missing @hookimpl is said, not ignored
            pm.unregister(p)
            label = getattr(p, "__name__", type(p).__name__)  # a module's name, or an object's class
            broken.append(BrokenPlugin(label, label, "<direct>", idle))
    return PluginHost(pm, packages, broken)


def _load_entry_points(pm: pluggy.PluginManager, packages: dict[int, str], broken: list[BrokenPlugin]) -> None:
    """Register every module of the entry-point group; one that fails to import is noted, not fatal."""
    from importlib import metadata

    for dist in list(metadata.distributions()):
        for ep in dist.entry_points:
            if ep.group != hookspec.ENTRY_POINT_GROUP or pm.get_plugin(ep.name) or pm.is_blocked(ep.name):
                continue
            package = f"{dist.metadata['Name']} {dist.version}"
            try:
                plugin = ep.load()
                pm.register(plugin, name=ep.name)
            except (Exception, SystemExit) as e:  # noqa: BLE001 - ImportError, SyntaxError, sys.exit() at import ...
                broken.append(BrokenPlugin(ep.name, f"{ep.name} = {ep.value}", package, _one_line(e)))
                continue
            idle = _does_nothing(pm, plugin)
            if idle:
                pm.unregister(plugin)
                broken.append(BrokenPlugin(ep.name, f"{ep.name} = {ep.value}", package, idle))
                continue
            packages[id(plugin)] = package


def _does_nothing(pm: pluggy.PluginManager, plugin: Any) -> str | None:
    """Why ``plugin`` (just registered) would do nothing or not what its author meant, else None: a
    function marked ``@hookimpl`` whose name is no hook (a typo: pluggy accepts it and never calls
    it), or no hook implementation at all (``@hookimpl`` forgotten, say)."""
    hooks = sorted(n for n in dir(hookspec) if n.startswith("mtjo_") and callable(getattr(hookspec, n)))
    callers = pm.get_hookcallers(plugin) or []
    # a hook of no spec is a typo unless its implementation says it is optional (pluggy's optionalhook)
    unknown = sorted(c.name for c in callers if c.spec is None
                     and not all(i.optionalhook for i in c.get_hookimpls() if i.plugin is plugin))
    if unknown:
        said = []
        for name in unknown:
            near = difflib.get_close_matches(name, hooks, n=1)
            said.append(f"{name!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
        return (f"its @hookimpl function(s) {', '.join(said)} name no hook, so nothing would call them; the hooks "
                f"are {', '.join(hooks)}")
    if callers:
        return None
    unmarked = sorted(n for n in dir(plugin) if n in hooks and callable(getattr(plugin, n, None)))
    if unmarked:
        return (f"{', '.join(unmarked)} is not marked @hookimpl, so it registers nothing; put "
                "`@mtjo_bench.hookimpl` on the line above each hook function")
    return ("it implements no hook, so it registers nothing; mark a function such as "
            "mtjo_register_optimizers(registry) with `@mtjo_bench.hookimpl` (docs/plugins.md)")


_HOST: PluginHost | None = None


def get_host() -> PluginHost:
    """The process-wide host, discovered through entry points on first use.

    Only entry points call it (the command line, a worker process); everything
    else is handed its host.  Raises :class:`PluginError` when no plugin is found.
    """
    global _HOST
    if _HOST is None:
        host = build_host()
        if host.empty:
            raise PluginError(f"no plugins registered: {NO_PLUGINS_HINT}")
        _HOST = host
    return _HOST
