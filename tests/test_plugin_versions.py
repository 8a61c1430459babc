"""The versions of third-party plugin packages are part of a run's configuration.

A plugin package found through its entry point (here a real distribution: a
``dist-info`` folder with ``METADATA`` and ``entry_points.txt`` on ``sys.path``, as
pip leaves it) puts ``{distribution: version}`` into the configuration of every run
that uses one of its plugins; a new version of the package therefore changes those
runs' keys, and resuming the experiment is refused naming the version change.
Built-in-only runs keep the keys (and stored bytes) they always had.
"""

from __future__ import annotations

import importlib
import sys
import textwrap
from pathlib import Path

import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import StoreError
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.registry import build_host
from mtjo_bench.framework.runconfig import RunConfig
from mtjo_bench.framework.runs import expand_runs
from mtjo_bench.framework.store import ResultStore

from conftest import small_experiment

MODULE = "mtjo_versioned_test_plugin"
DIST = "mtjo-versioned-test-plugin"

PLUGIN = textwrap.dedent('''
    """A third-party optimizer and strategy for the plugin-version tests."""
    import numpy as np
    from mtjo_bench import Optimizer, OptimizerParams, hookimpl
    from mtjo_bench.framework.optimizer import Strategy


    class Walk(Optimizer):
        """Every row steps a little around the best one."""

        name = "versioned_walk"
        Params = OptimizerParams
        selection = "greedy"

        def step(self, state, ctx):
            return state.best_x + 0.1 * state.span * state.rng.normal(size=state.X.shape)


    class Idle(Strategy):
        """A strategy that changes nothing."""

        name = "versioned_idle"


    @hookimpl
    def mtjo_register_optimizers(registry):
        registry.add(Walk)


    @hookimpl
    def mtjo_register_strategies(registry):
        registry.add(Idle)
''')


def install(site: Path, version: str) -> None:
    """Leave ``DIST`` at ``version`` in ``site`` as pip would: the module and its dist-info."""
    (site / f"{MODULE}.py").write_text(PLUGIN, encoding="utf-8")
    for old in site.glob("*.dist-info"):
        for f in old.iterdir():
            f.unlink()
        old.rmdir()
    info = site / f"{DIST.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {DIST}\nVersion: {version}\n", encoding="utf-8")
    (info / "entry_points.txt").write_text(f"[mtjo_bench]\nversioned = {MODULE}\n", encoding="utf-8")
    importlib.invalidate_caches()


@pytest.fixture
def site(tmp_path, monkeypatch):
    folder = tmp_path / "site"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    yield folder
    sys.modules.pop(MODULE, None)


def experiment(**overrides) -> dict:
    return small_experiment(name="pv", runs=2, algorithms=[
        {"label": "Walk", "optimizer": "versioned_walk"},
        {"label": "TJO", "optimizer": "tjo"},
        {"label": "TJO+idle", "optimizer": "tjo", "strategies": [{"name": "versioned_idle"}]},
    ], **overrides)


def configs(host) -> dict[str, RunConfig]:
    return {s.label: s.config for s in expand_runs(resolve_experiment(experiment(), host=host))}


def test_a_run_records_the_versions_of_the_third_party_packages_it_uses(site):
    install(site, "0.1.0")
    host = build_host()
    assert host.optimizers.get("versioned_walk").package == f"{DIST} 0.1.0"
    cfg = configs(host)
    assert cfg["Walk"].plugins == {DIST: "0.1.0"}  # its optimizer
    assert cfg["TJO+idle"].plugins == {DIST: "0.1.0"}  # a built-in optimizer with its strategy
    assert cfg["TJO"].plugins == {}  # built-ins only: mtjo-bench's own version is not recorded here
    assert cfg["Walk"].as_dict()["plugins"] == {DIST: "0.1.0"}
    assert "plugins" not in cfg["TJO"].as_dict()
    for c in cfg.values():
        assert RunConfig.from_dict(c.as_dict()) == c


def test_built_in_runs_keep_their_keys_and_a_directly_registered_plugin_adds_no_version(host_with):
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.plugins.optimizers import RandomSearch

    class Direct(RandomSearch):
        name = "direct_random_search"

    class Plugin:
        @staticmethod
        @hookimpl
        def mtjo_register_optimizers(registry):
            registry.add(Direct)

    host = host_with(Plugin())
    assert host.optimizers.get("direct_random_search").package == "<not installed>"
    raw = small_experiment(algorithms=[{"label": "D", "optimizer": "direct_random_search"},
                                       {"label": "TJO", "optimizer": "tjo"}])
    specs = expand_runs(resolve_experiment(raw, host=host))
    assert all(s.config.plugins == {} and "plugins" not in s.config.as_dict() for s in specs)
    # the key of a built-in run is the one it had before plugin versions were recorded (computed then)
    tjo = next(s for s in specs if s.label == "TJO" and s.run_index == 0)
    assert tjo.config_hash == "4970d0439df40df1963a"


def test_a_new_plugin_version_refuses_the_resume_naming_it_and_new_version_keeps_both(site, tmp_path):
    install(site, "0.1.0")
    host = build_host()
    out = tmp_path / "out"
    first = run_experiment(resolve_experiment(experiment(), host=host), out, executor=SerialExecutor(host=host))
    assert (first.ok, first.failed) == (6, 0)
    again = run_experiment(resolve_experiment(experiment(), host=host), out, executor=SerialExecutor(host=host))
    assert again.skipped == 6 and again.ok == 0  # the same version: resumed

    install(site, "0.2.0")
    sys.modules.pop(MODULE, None)
    host = build_host()
    assert host.optimizers.get("versioned_walk").package == f"{DIST} 0.2.0"
    bumped = resolve_experiment(experiment(), host=host)
    with pytest.raises(StoreError) as err:
        run_experiment(bumped, out, executor=SerialExecutor(host=host))
    line = str(err.value)
    assert "\n" not in line and "experiment 'pv' is already stored" in line
    assert f"'Walk' on 'sphere' changed (plugins.{DIST}: 0.1.0 -> 0.2.0)" in line, line
    assert f"'TJO+idle' on 'sphere' changed (plugins.{DIST}: 0.1.0 -> 0.2.0)" in line, line
    assert "'TJO' on" not in line and "would hide 4 stored run(s)" in line and "--new-version" in line
    with ResultStore(out, create=False) as store:
        assert len(store.runs_frame()) == 6  # refused: nothing was written

    kept = run_experiment(bumped, out, executor=SerialExecutor(host=host), new_version=True)
    assert kept.name == "pv.v2" and kept.ok == 4 and kept.skipped == 2  # TJO's runs are the same runs
    with ResultStore(out, create=False) as store:
        variants = store.variants_frame()
    versions = {(r.experiment, r.label): r.config.plugins for r in variants.itertuples()}
    assert versions[("pv", "Walk")] == {DIST: "0.1.0"} and versions[("pv.v2", "Walk")] == {DIST: "0.2.0"}
    assert versions[("pv", "TJO")] == versions[("pv.v2", "TJO")] == {}
