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


def test_name_collision_names_both_plugins():
    with pytest.raises(PluginError) as info:
        build_host(plugins=[TwinPlugin()])
    msg = str(info.value)
    assert "optimizer name 'tjo' is claimed twice" in msg
    assert "builtin-optimizers" in msg and "mtjo-bench" in msg and "rename one of them" in msg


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


def test_a_plugin_class_without_a_name_is_rejected():
    class Nameless(Optimizer):
        def step(self, state, ctx):
            return state.X

    class P:
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add(Nameless)

    with pytest.raises(PluginError, match="has no name"):
        build_host(entry_points=False, plugins=[P()])
