"""The built-in scenario library: what each file is, and how a name finds it."""

from __future__ import annotations

import pytest

from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.library import builtins, data_file, experiment_path

from _inproc import cli_here


def test_an_environment_kept_beside_the_experiments_is_listed_and_found_as_one():
    # scenarios/paper/terrain_b.toml was listed as an experiment; validating it gave 11 errors
    kinds = {b.name: b.kind for b in builtins()}
    assert kinds["paper/terrain_b"] == "environment" and kinds["paper/comparison"] == "experiment"
    assert kinds["scenario1"] == "environment" and kinds["two_uav"] == "fleet"
    assert data_file("environment", "paper/terrain_b", None).name == "terrain_b.toml"
    with pytest.raises(ConfigError, match=r'a built-in environment, not an experiment; .*environment = "paper/terrain_b"'):
        experiment_path("paper/terrain_b")
    listed = cli_here("scenarios", "--width", "200").stdout
    environments = listed[listed.index("environments"):]
    assert "paper/terrain_b" in environments and "paper/terrain_b" not in listed[:listed.index("environments")]


def test_every_built_in_experiment_validates():
    for b in builtins("experiment"):
        res = cli_here("validate", b.name)
        assert res.returncode == 0, (b.name, res.stderr)


@pytest.mark.parametrize("rel, kind", [("env/scenario1.toml", "an environment"), ("fleet/two_uav.toml", "a fleet"),
                                       ("paper/terrain_b.toml", "an environment")])
def test_an_environment_or_fleet_file_given_by_path_is_one_line(rel, kind):
    # by path it still gave a dozen schema errors ("name: required field is missing", ...)
    path = _root() / rel
    res = cli_here("validate", path)
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    assert res.stderr.startswith(f"mtjo-bench: error: {path}: {kind} file, not an experiment")


@pytest.mark.parametrize("key", ["environment", "fleet"])
def test_an_experiment_file_given_as_an_environment_or_fleet_is_one_line(tmp_path, key):
    # its every top-level key was refused on a line of its own ("environment.runs: unknown key", ...)
    params = {"environment": "scenario1", "fleet": "two_uav", key: "exp.toml"}
    exp = tmp_path / "exp.toml"
    exp.write_text('name = "e"\nruns = 2\nseed = 1\npopulation = 10\n[budget]\niterations = 3\n'
                   '[problem]\nname = "offshore_uav"\nparams = { '
                   + ", ".join(f'{k} = "{v}"' for k, v in params.items())
                   + ' }\n[[algorithms]]\nlabel = "T"\noptimizer = "tjo"\n', encoding="utf-8")
    res = cli_here("validate", exp)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    article = "an" if key == "environment" else "a"
    assert f"{key} = 'exp.toml': {exp} is an experiment file (it has [[algorithms]]), not {article} {key} file" \
        in res.stderr


def _root():
    from mtjo_bench.framework.library import builtin_root

    return builtin_root()


def test_a_fleet_file_given_as_the_environment_is_named_a_fleet_file(tmp_path):
    # it read "environment.uavs: unknown key"
    fleet = _root() / "fleet" / "two_uav.toml"
    exp = tmp_path / "exp.toml"
    exp.write_text('name = "e"\nruns = 2\nseed = 1\npopulation = 10\n[budget]\niterations = 3\n'
                   f'[problem]\nname = "offshore_uav"\nparams = {{ environment = "{fleet}", fleet = "two_uav" }}\n'
                   '[[algorithms]]\nlabel = "T"\noptimizer = "tjo"\n', encoding="utf-8")
    res = cli_here("validate", exp)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert f"{fleet} is a fleet file (it has uavs), not an environment file" in res.stderr
