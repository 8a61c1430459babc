"""The plugin host: registration through pluggy hooks, collisions, unknown names, attribution."""

from __future__ import annotations

import pytest

from mtjo_bench.framework.errors import PluginError
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.optimizer import Optimizer, Strategy
from mtjo_bench.framework.registry import Preset, build_host, get_host
from mtjo_bench.plugins import strategies as builtin_strategies


class Twin(Optimizer):
    name = "tjo"  # collides with the built-in

    def step(self, state, ctx):
        return state.X


class TwinPlugin:
    @hookimpl
    def mtjo_register_optimizers(self, registry):
        registry.add(Twin)


def test_name_collision_names_both_plugins_and_skips_the_newcomer():
    host = build_host(plugins=[TwinPlugin()])
    msg = next(b.error for b in host.broken if "claimed twice" in b.error)
    assert "optimizer name 'tjo' is claimed twice: by plugin 'builtin-optimizers'" in msg
    assert "mtjo-bench" in msg and "which is skipped; rename one of them" in msg
    assert host.optimizers.get("tjo").obj is not Twin and "woa" in host.optimizers


def test_plugins_without_entry_points_register_in_a_fresh_host():
    class Solo(Optimizer):
        name = "solo"

        def step(self, state, ctx):
            return state.X

    class P:
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add(Solo)

    host = build_host(entry_points=False, plugins=[P()])
    assert host.optimizers.names() == ["solo"]
    assert host.problems.names() == []


def test_unknown_name_lists_the_valid_ones():
    # a host of the built-in strategy module alone: what else is installed does not matter
    host = build_host(entry_points=False, plugins=[builtin_strategies])
    with pytest.raises(PluginError) as info:
        host.strategies.get("gqj")
    msg = str(info.value)
    assert "unknown strategy 'gqj' (did you mean 'gqi'?)" in msg
    assert "Valid strategies: geometric_mutation, gqi, risk_guidance" in msg


def test_unknown_name_lists_a_third_party_strategy_too():
    class Extra(Strategy):
        name = "extra_restart"

    class P:
        @hookimpl
        def mtjo_register_strategies(self, registry):
            registry.add(Extra)

    host = build_host(entry_points=False, plugins=[builtin_strategies, P()])
    with pytest.raises(PluginError) as info:
        host.strategies.get("gqj")
    assert "Valid strategies: extra_restart, geometric_mutation, gqi, risk_guidance" in str(info.value)
    # the process-wide host lists whatever is installed, built-ins included
    with pytest.raises(PluginError) as info:
        get_host().strategies.get("gqj")
    listed = str(info.value).split("Valid strategies: ")[1].split(".")[0].split(", ")
    assert {"geometric_mutation", "gqi", "risk_guidance"} <= set(listed)
    assert listed == sorted(get_host().strategies.names())


def test_builtins_come_from_the_projects_entry_points():
    host = get_host()
    tjo = host.optimizers.get("tjo")
    assert tjo.plugin == "builtin-optimizers" and tjo.package.startswith("mtjo-bench ")
    assert host.problems.get("offshore_uav").plugin == "builtin-problems"
    assert host.reporters.get("paper").plugin == "builtin-reporters"
    mtjo = host.optimizers.get("mtjo").obj
    assert isinstance(mtjo, Preset) and mtjo.optimizer == "tjo"
    assert [s for s, _ in mtjo.strategies] == ["risk_guidance", "geometric_mutation", "gqi"]


def test_presets_only_on_the_optimizer_registry():
    with pytest.raises(PluginError, match="presets belong to the optimizer registry"):
        get_host().strategies.add_preset("x", optimizer="tjo")


def _nameless():
    class Nameless(Optimizer):
        def step(self, state, ctx):
            return state.X
    return Nameless


def _abstract():
    class NoStep(Optimizer):
        name = "no_step"
    return NoStep


def _loose_params():
    from pydantic import BaseModel

    class Loose(BaseModel):
        sigma: float = 0.5

    class LooseParams(Optimizer):
        name = "loose_params"
        Params = Loose

        def step(self, state, ctx):
            return state.X
    return LooseParams


def _bad_selection():
    class Typo(Optimizer):
        name = "typo_selection"
        selection = "greedyy"

        def step(self, state, ctx):
            return state.X
    return Typo


def _no_hook_method():
    class Idle(Strategy):
        name = "idle"
        requires = frozenset({"end_of_iteration"})

        def end_of_iteraton(self, state, ctx):  # misspelled: never called
            pass
    return Idle


def _not_a_strategy():
    class Plain:
        name = "plain"
    return Plain


@pytest.mark.parametrize("kind, make, fault", [
    ("optimizers", _nameless, "has no name: set the class attribute `name = \"...\"`"),
    ("optimizers", _abstract, "leaves the abstract method(s) step() undefined, so it cannot be built: define them"),
    ("optimizers", _loose_params, "has Params = <class "),
    ("optimizers", _bad_selection, "has selection = 'greedyy': use \"greedy\" or \"replace\""),
    ("strategies", _no_hook_method, "requires hook point 'end_of_iteration' but does not define end_of_iteration(), "
                                    "so it would never act"),
    ("strategies", _not_a_strategy, "is not a subclass of mtjo_bench.Strategy: derive the class from it"),
])
def test_a_class_that_breaks_its_contract_skips_its_plugin_with_one_line_and_the_others_work(kind, make, fault):
    bad = make()

    class Good(Optimizer):
        name = "good_one"

        def step(self, state, ctx):
            return state.X

    class P:  # the good class is registered first: it is taken back with its plugin
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add(Good)
            if kind == "optimizers":
                registry.add(bad)

        @hookimpl
        def mtjo_register_strategies(self, registry):
            if kind == "strategies":
                registry.add(bad)

    host = build_host(plugins=[P()])
    assert "good_one" not in host.optimizers and "tjo" in host.optimizers and "gqi" in host.strategies
    (broken,) = [b for b in host.broken if b.error.count(fault)]
    assert "\n" not in broken.message and broken.message.startswith("plugin "), broken.message
    if fault.startswith("has Params"):
        assert "not a subclass of mtjo_bench.OptimizerParams: derive Params from it" in broken.error


def _requires_none():
    class NoneRequires(Strategy):
        name = "none_requires"
        requires = None
    return NoneRequires


def test_requires_that_is_not_a_set_is_named():
    from mtjo_bench.framework.registry import contract_fault

    assert "has requires = None: give a set of hook point names" in contract_fault("strategy", _requires_none())


def test_a_preset_of_a_skipped_plugins_optimizer_is_taken_back_and_said():
    class Theirs(Optimizer):
        name = "theirs_opt"

        def step(self, state, ctx):
            return state.X

    class Skipped:  # registers an optimizer, then a strategy that breaks the contract
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add(Theirs)

        @hookimpl
        def mtjo_register_strategies(self, registry):
            registry.add(_requires_none())

    class Presets:
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add_preset("their_preset", optimizer="theirs_opt")

    host = build_host(plugins=[Skipped(), Presets()])
    assert "theirs_opt" not in host.optimizers and "their_preset" not in host.optimizers
    assert any("preset 'their_preset'" in b.name and "came from plugin" in b.error for b in host.broken), host.broken


def test_every_builtin_class_meets_its_contract():
    from mtjo_bench.framework.registry import contract_fault

    host = get_host()
    for kind in ("optimizer", "strategy", "problem", "reporter"):
        for e in host.registry(kind).entries():
            if not isinstance(e.obj, Preset):
                assert contract_fault(kind, e.obj) is None, e.name
    assert not host.broken


# ---------------------------------------------------------------- an uninstalled checkout
NO_PLUGINS = "no plugins registered: install mtjo-bench (pip install -e .)"


@pytest.fixture
def no_entry_points(monkeypatch):
    """What a checkout that was never installed sees: no distribution declares the entry points."""
    from importlib import metadata

    from mtjo_bench.framework import registry as registry_mod

    monkeypatch.setattr(metadata, "distributions", lambda: iter(()))
    monkeypatch.setattr(registry_mod, "_HOST", None)


def test_an_uninstalled_checkout_is_told_to_install(no_entry_points):
    with pytest.raises(PluginError) as info:
        get_host()
    assert str(info.value) == NO_PLUGINS


def test_the_command_line_of_an_uninstalled_checkout_says_install(no_entry_points, tmp_path, capsys):
    from mtjo_bench.framework.cli import main

    cfg = tmp_path / "exp.toml"
    cfg.write_text('name = "x"\nruns = 1\nseed = 1\npopulation = 5\n[budget]\niterations = 1\n'
                   '[problem]\nname = "sphere"\n[[algorithms]]\nlabel = "T"\noptimizer = "tjo"\n')
    for argv in (["validate", str(cfg)], ["list"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert NO_PLUGINS in err and "Valid" not in err and "Traceback" not in err


def test_an_empty_registry_says_install_instead_of_an_empty_list():
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.errors import ConfigError

    raw = {"name": "x", "runs": 1, "seed": 1, "population": 5, "budget": {"iterations": 1},
           "reporters": [], "problem": {"name": "sphere"}, "algorithms": [{"label": "T", "optimizer": "tjo"}]}
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, host=build_host(entry_points=False), source="exp.toml")
    msg = str(info.value)
    assert msg.startswith("exp.toml: problem.name: unknown problem 'sphere': no problems registered")
    assert "install mtjo-bench (pip install -e .)" in msg and "Valid" not in msg
