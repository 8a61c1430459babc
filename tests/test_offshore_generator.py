"""Generated instances: certificates pass the final verdict, refusals, files, problem parameter, init."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from mtjo_bench.framework.cli import main
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.registry import get_host
from mtjo_bench.plugins.problems.offshore import OffshoreUAV
from mtjo_bench.plugins.problems.offshore.environment import EnvironmentSpec
from mtjo_bench.plugins.problems.offshore.fleet import FleetSpec
from mtjo_bench.plugins.problems.offshore.generator import generate_instance, to_toml, verify_certificate


@pytest.mark.parametrize("uavs", [1, 2, 3, 5, 8, 12])
def test_every_certificate_passes_the_final_verdict(uavs):
    for seed in range(8):
        inst = generate_instance({"uavs": uavs, "seed": seed})
        verdict = verify_certificate(inst)
        assert verdict["feasible"], (uavs, seed, verdict["failures"])
        assert len(verdict["uavs"]) == uavs
        # obstacles were really drawn, around the plan and not only far away
        assert len(inst.environment["zones"]) == 4 and len(inst.environment["terrain"]["peaks"]) == 6


def test_same_options_same_instance_and_seeds_differ():
    a = generate_instance({"uavs": 5, "seed": 3})
    b = generate_instance({"uavs": 5, "seed": 3})
    c = generate_instance({"uavs": 5, "seed": 4})
    assert a.environment == b.environment and a.fleet == b.fleet and a.certificate == b.certificate
    assert a.environment != c.environment and a.fleet != c.fleet


def test_certificate_is_not_the_straight_line():
    """Half of the obstacles sit on the straight start-goal lines: flying straight is not feasible."""
    from mtjo_bench.plugins.problems.offshore.generator import Instance

    straight = 0
    for seed in range(6):
        inst = generate_instance({"uavs": 5, "seed": seed})
        K = inst.certificate["key_points"]
        lines = {**inst.certificate, "paths": [
            {"name": p["name"], "x": [0.0] * K + p["x"][K:]} for p in inst.certificate["paths"]]}
        straight += verify_certificate(Instance(inst.options, inst.environment, inst.fleet, lines))["feasible"]
    assert straight < 6


@pytest.mark.parametrize("opts, match", [
    ({"uavs": 14, "communication": 40}, r"uavs = 14: .* use at most 8 UAVs"),
    ({"uavs": 3, "spacing": 3.0}, r"spacing = 3.0 km is below 1.05 x safety"),
    ({"uavs": 3, "bend": 29.0}, r"bend = 29.0 km"),
    ({"uavs": 3, "speed_low": [50, 61]}, r"arrival windows cannot be made to intersect"),
    ({"uavs": 3, "stagger": 45.0}, r"stagger = 45.0 km"),
])
def test_impossible_requests_are_refused_in_one_line(opts, match):
    with pytest.raises(ConfigError, match=match) as e:
        generate_instance({"seed": 0, **opts})
    assert "\n" not in str(e.value)


def test_cli_writes_loadable_files_and_refuses_with_exit_2(tmp_path, capsys):
    out = tmp_path / "inst"
    assert main(["generate", "--uavs", "5", "--seed", "2", "--out", str(out)]) == 0
    env = tomllib.loads((out / "scenario.toml").read_text())
    fleet = tomllib.loads((out / "fleet.toml").read_text())
    cert = tomllib.loads((out / "certificate.toml").read_text())
    EnvironmentSpec.model_validate(env)
    FleetSpec.model_validate(fleet)
    inst = generate_instance({"uavs": 5, "seed": 2})
    assert env == inst.environment and fleet == inst.fleet
    assert cert["paths"] == inst.certificate["paths"] and cert["options"]["uavs"] == 5
    # an experiment naming the written files gives the same problem as the parameter
    exp = resolve_experiment({
        "name": "e", "runs": 1, "seed": 0, "population": 4, "budget": {"iterations": 1},
        "problems": [{"label": "files", "name": "offshore_uav",
                      "params": {"environment": "inst/scenario.toml", "fleet": "inst/fleet.toml"}},
                     {"label": "param", "name": "offshore_uav", "params": {"generate": {"uavs": 5, "seed": 2}}}],
        "algorithms": [{"label": "tjo", "optimizer": "tjo"}]}, base_dir=tmp_path, host=get_host())
    files, param = exp.problems
    assert files.params["environment"] == param.params["environment"]
    assert files.params["fleet"] == param.params["fleet"]
    assert param.params["generate"]["uavs"] == 5
    # existing files are not overwritten; impossible requests exit 2 with one line
    assert main(["generate", "--uavs", "5", "--seed", "2", "--out", str(out)]) == 2
    assert "already exist" in capsys.readouterr().err
    assert main(["generate", "--uavs", "20", "--communication", "40", "--seed", "1", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "use at most" in err
    assert not (tmp_path / "x").exists()


def test_generate_parameter_excludes_files():
    with pytest.raises(ConfigError, match="generate and environment are both given"):
        OffshoreUAV.resolve_params({"generate": {"uavs": 2, "seed": 0}, "environment": {}})


def test_paper_parameters_keep_their_keys():
    """New parameters at their defaults stay out of the resolved params (run keys unchanged)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "scenarios"
    params = OffshoreUAV.resolve_params({"environment": "env/scenario1.toml", "fleet": "fleet/two_uav.toml"}, root)
    assert sorted(params) == sorted([
        "environment", "fleet", "key_points", "samples", "zone_samples", "weights", "lateral_bound",
        "altitude", "climb_cost", "wind_a", "wind_b", "clearance_scale"])


def test_lines_initialisation_is_centred_on_the_straight_line():
    params = OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 0}, "initialisation": "lines",
                                         "init_noise": 0.05})
    p = OffshoreUAV.from_params(params)
    assert OffshoreUAV.from_params({**params, "initialisation": "uniform"}).initial_population(
        5, 0, np.random.default_rng(0)) is None
    X = p.initial_population(4000, 1, np.random.default_rng(1))
    K = p.params.key_points
    u = p.fleet[1]
    np.testing.assert_allclose(X[:, :K].mean(0), 0.0, atol=0.1)
    np.testing.assert_allclose(X[:, :K].std(0), 0.05 * 30.0, rtol=0.05)
    z_line = (u.goal[2] - u.start[2]) * np.arange(1, K + 1) / (K + 1)
    np.testing.assert_allclose(X[:, K:].mean(0), z_line, atol=0.05)
    assert p.describe([np.zeros(2 * K)] * 3)["initialisation"] == "lines"


def _fleet(uavs):
    return {"uavs": uavs}


def test_windows_that_need_a_detour_warn_and_impossible_ones_are_refused():
    env = {"extent": [[0, 100], [0, 100]]}
    slow = {"start": [0, 0, 2], "goal": [80, 0, 2], "speed": [10, 12]}
    fast = {"start": [0, 10, 2], "goal": [80, 10, 2], "speed": [50, 60]}
    params = OffshoreUAV.resolve_params({"environment": env, "fleet": _fleet([slow, fast])})
    notes = OffshoreUAV.notes(params)
    assert len(notes) == 1 and "fleet.uavs[1]" in notes[0] and "4.17 x its straight distance" in notes[0]
    hopeless = {"start": [0, 0, 2], "goal": [80, 0, 2], "speed": [0.2, 0.25]}
    with pytest.raises(ConfigError, match=r"fleet.uavs\[1\] .*impossible time windows"):
        OffshoreUAV.resolve_params({"environment": env, "fleet": _fleet([hopeless, fast])})


def test_toml_writer_round_trips():
    t = {"a": 1, "b": [1.5, 2.0], "s": 'x"y', "t": {"u": [{"v": 1}, {"v": 2}]}, "e": []}
    assert tomllib.loads(to_toml(t, header="h\ni")) == t


def _problem(**over):
    return OffshoreUAV.from_params(OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1}, **over}))


def test_normalized_violation_is_the_scaled_sum_of_the_families_and_keeps_feasibility():
    raw, norm = _problem(), _problem(violation="normalized")
    rng = np.random.default_rng(0)
    lo, hi = raw.bounds(1)
    X = lo + rng.random((300, lo.size)) * (hi - lo)
    team = [lo + rng.random(lo.size) * (hi - lo) for _ in range(3)]
    a, b = raw.evaluate(X, 1, team), norm.evaluate(X, 1, team)
    np.testing.assert_array_equal(a.fitness, b.fitness)
    assert ((a.violation == 0) == (b.violation == 0)).all() and (a.violation > 0).any()
    scales = norm._scales[1]
    expect = sum(scales[k][0] * a.components[k] / (2 if scales[k][1] else 1) for k in scales if k in a.components)
    np.testing.assert_allclose(b.violation, expect, rtol=1e-12)
    u, M = norm.fleet[1], norm.params.samples
    assert scales["violation_limits"][0] == pytest.approx(1 / (M * u.max_turn))
    assert scales["time_gap"][0] == pytest.approx(u.v_max / np.linalg.norm(u.goal - u.start))
    # the families are comparable: none is orders of magnitude above the others on random paths
    fam = {k: float(np.median(scales[k][0] * a.components[k][a.components[k] > 0]))
           for k in scales if k in a.components and (a.components[k] > 0).any()}
    assert max(fam.values()) / min(fam.values()) < 1e3, fam


def test_time_weight_adds_the_arrival_gap_to_the_cost_only_when_asked():
    base, timed = _problem(), _problem(time_weight=500.0)
    rng = np.random.default_rng(1)
    lo, hi = base.bounds(0)
    X = lo + rng.random((200, lo.size)) * (hi - lo)
    team = [lo + rng.random(lo.size) * (hi - lo) for _ in range(3)]
    a, b = base.evaluate(X, 0, team), timed.evaluate(X, 0, team)
    np.testing.assert_array_equal(b.fitness, a.fitness + 500.0 * a.components["time_gap"])
    np.testing.assert_array_equal(a.violation, b.violation)


def test_only_problems_that_override_generate_have_a_generator(tmp_path, capsys):
    host = get_host()
    assert OffshoreUAV.has_generator()
    sphere = host.problems.get("sphere").obj
    assert not sphere.has_generator()
    with pytest.raises(ConfigError, match="'sphere' has no instance generator"):
        sphere.generate({})
    assert main(["generate", "--problem", "sphere", "--uavs", "3", "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "problems with one: offshore_uav" in err[0]
    assert not (tmp_path / "g").exists()


@pytest.mark.parametrize("value, expected", [
    ("10.7", "key_points: Input should be a valid integer; got 10.7. Give an integer, e.g. key_points = 10"),
    ("true", "key_points: Input should be a valid integer; got True. Give an integer, e.g. key_points = 10"),
    ("0", "key_points: Input should be greater than or equal to 1; got 0. Legal range: 1 <= key_points <= 200"),
])
def test_cli_values_are_read_as_toml_and_sizes_are_not_truncated(tmp_path, capsys, value, expected):
    """--key-points 10.7 used to become 10 and true 1 (int() of the parsed value)."""
    assert main(["generate", "--uavs", "3", "--seed", "1", "--key-points", value, "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1
    assert not (tmp_path / "g").exists()
    assert main(["generate", "--uavs", "3", "--seed", "1", "--key-points", "8", "--out", str(tmp_path / "ok")]) == 0
    assert tomllib.loads((tmp_path / "ok" / "certificate.toml").read_text())["key_points"] == 8


def test_cli_array_values_in_toml_or_comma_form(tmp_path):
    for i, text in enumerate(("[39, 41]", "39,41")):
        out = tmp_path / f"g{i}"
        assert main(["generate", "--uavs", "3", "--seed", "1", "--speed-low", text, "--out", str(out)]) == 0
        cert = tomllib.loads((out / "certificate.toml").read_text())
        assert cert["options"]["speed_low"] == [39.0, 41.0]


def test_an_unknown_generator_option_is_offered_the_sizes_too():
    """key_points, samples and zone_samples are options of the generator as well: a misspelt one
    is offered its right name, and the list of known options names them."""
    with pytest.raises(ConfigError) as err:
        OffshoreUAV.generate({"uavs": 3, "seed": 1, "keypoints": 5})
    msg = str(err.value)
    assert "generate: keypoints: unknown key" in msg and "Rename it to 'key_points' or remove it." in msg
    assert all(k in msg.split("allowed keys here: ")[1] for k in ("key_points", "samples", "zone_samples"))


@pytest.mark.parametrize("argv", [["--uavs", "4", "--uavs", "5"], ["--uavs=4", "--uavs", "5"]])
def test_a_generator_option_given_twice_is_one_line(tmp_path, capsys, argv):
    # the last value was used, silently
    assert main(["generate", *argv, "--seed", "1", "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err
    assert err == "mtjo-bench: error: generate: option --uavs is given twice (4 and 5); give it once\n"
    assert not (tmp_path / "g").exists()


def test_the_files_header_counts_uavs_in_the_right_number():
    from mtjo_bench.plugins.problems.offshore.generator import write_instance

    one = write_instance(generate_instance({"uavs": 1, "seed": 2}))["fleet.toml"]
    six = write_instance(generate_instance({"uavs": 6, "seed": 2}))["fleet.toml"]
    assert "generated instance: 1 UAV, seed 2" in one and "generated instance: 6 UAVs, seed 2" in six


def test_cli_refuses_an_out_that_is_a_file_or_unwritable_in_one_line(tmp_path, capsys, monkeypatch):
    from pathlib import Path

    afile = tmp_path / "taken.toml"
    afile.write_text("x = 1\n")
    for out in (afile, afile / "sub"):
        assert main(["generate", "--uavs", "2", "--seed", "1", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "not a folder (a file has that name or holds it)" in err, err
    def refuse(self, *a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "write_text", refuse)  # what a read-only folder does (root ignores chmod)
    assert main(["generate", "--uavs", "2", "--seed", "1", "--out", str(tmp_path / "ro")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write there (Permission denied); choose a writable folder" in err, err
    assert not list((tmp_path / "ro").glob("*"))


def test_a_certificate_outside_the_problems_own_search_box_is_refused():
    # generate.lateral_bound = 50 beside lateral_bound = 20, or altitude = [0.5, 3] under goals at 3-5 km, validated
    # in silence: the "feasibility certificate" lay outside the box the search explores
    with pytest.raises(ConfigError, match=r"generate\.lateral_bound = 50 and lateral_bound = 20 differ"):
        OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1, "lateral_bound": 50}, "lateral_bound": 20})
    with pytest.raises(ConfigError, match=r"fails the final verdict in altitude = \[0\.5, 3\.0\] \(UAV-1: certificate "
                                          r"outside the search box: key-point altitude outside the altitude range.*"
                                          r"widen altitude to hold the starts' and goals' heights \(generate\.start_z"):
        OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1}, "altitude": [0.5, 3.0]})
    # against the problem's default lateral bound (30) too, when only the generator's is given
    with pytest.raises(ConfigError, match=r"generate\.lateral_bound = 50 and lateral_bound = 30\.0 \(its default\)"):
        OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1, "lateral_bound": 50, "bend": 40}})
    # the same lateral bound twice, and an altitude range that holds the certificate, are fine; so are goals above
    # the default range when altitude is widened for them (the generator checked in the default range and refused)
    OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1, "lateral_bound": 20}, "lateral_bound": 20})
    OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1}, "altitude": [0.5, 8.0]})
    OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1, "goal_z": [7.0, 8.0]}, "altitude": [0.5, 9.0]})


def test_a_generator_refusal_in_an_experiment_file_names_its_keys_not_the_command_lines_flags():
    # "raise --spacing or lower --safety" was printed for a [problem.params.generate] table
    with pytest.raises(ConfigError) as info:
        OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1, "bend": 29.0}})
    msg = str(info.value)
    assert "lower generate.bend or raise lateral_bound" in msg and "--" not in msg, msg
    with pytest.raises(ConfigError, match=r"generate\.key_points: key_points, samples, zone_samples are the problem's "
                                          r"own parameters.*set key_points = 5 beside generate"):
        OffshoreUAV.resolve_params({"generate": {"uavs": 3, "seed": 1, "key_points": 5}})
