"""Bad scenario content is refused before any run, with a message that teaches."""

from __future__ import annotations

import math
import tomllib

import pytest
from pydantic import ValidationError

from _offshore_util import SCEN
from mtjo_bench.framework.config import load_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.plugins.problems.offshore import OffshoreUAV
from mtjo_bench.framework.registry import get_host

HOST = get_host()

EXPERIMENT = """
name = "bad"
runs = 1
seed = 1
population = 10
[budget]
iterations = 2
[problem]
name = "offshore_uav"
params = {{ environment = "env.toml", fleet = "fleet.toml"{extra} }}
[[algorithms]]
label = "TJO"
optimizer = "tjo"
"""


def _toml(d: dict) -> str:
    lines: list[str] = []

    def val(v):
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, float) and math.isnan(v):
            return "nan"
        return repr(v)

    def table(prefix, t):
        scalars = {k: v for k, v in t.items() if not isinstance(v, (dict, list)) or (isinstance(v, list) and v and not isinstance(v[0], dict))}
        for k, v in scalars.items():
            lines.append(f"{k} = {val(v)}")
        for k, v in t.items():
            if isinstance(v, dict):
                lines.append(f"[{prefix}{k}]")
                table(f"{prefix}{k}.", v)
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    lines.append(f"[[{prefix}{k}]]")
                    table(f"{prefix}{k}.", item)

    table("", d)
    return "\n".join(lines) + "\n"


def _base():
    env = tomllib.loads((SCEN / "env/scenario1.toml").read_text())
    fleet = tomllib.loads((SCEN / "fleet/two_uav.toml").read_text())
    return env, fleet


def _load(tmp_path, env, fleet, extra=""):
    (tmp_path / "env.toml").write_text(_toml(env))
    (tmp_path / "fleet.toml").write_text(_toml(fleet))
    (tmp_path / "exp.toml").write_text(EXPERIMENT.format(extra=extra))
    return load_experiment(tmp_path / "exp.toml", host=HOST)


def _error(tmp_path, env, fleet, extra="") -> str:
    with pytest.raises(ConfigError) as e:
        _load(tmp_path, env, fleet, extra)
    msg = str(e.value)
    assert "exp.toml" in msg and "problem.params" in msg
    return msg


def test_good_files_load_and_inline_content(tmp_path):
    env, fleet = _base()
    exp = _load(tmp_path, env, fleet)
    params = exp.problems[0].params
    assert params["environment"]["zones"][0]["radius"] == 12
    assert len(params["fleet"]["uavs"]) == 2 and params["key_points"] == 10
    # workers never read files: the resolved params rebuild the problem alone
    (tmp_path / "env.toml").unlink()
    assert OffshoreUAV.from_params(params).n_agents == 2


def test_start_inside_terrain(tmp_path):
    env, fleet = _base()
    env["terrain"]["peaks"].append({"centre": [6, 34], "height": 3.0, "spread": [2, 2]})
    msg = _error(tmp_path, env, fleet)
    assert "fleet.uavs[0].start" in msg and "[6.0, 34.0, 2.0]" in msg and "below the terrain" in msg
    assert "must exceed 3." in msg and "raise z" in msg


def test_goal_inside_zone(tmp_path):
    env, fleet = _base()
    env["zones"].append({"centre": [80, 65, 0], "radius": 7, "risk": 1})
    msg = _error(tmp_path, env, fleet)
    assert "fleet.uavs[1].goal" in msg and "inside restricted zone environment.zones[4]" in msg
    # the values come from two files: the line names them
    assert msg.endswith(f"(from environment = {tmp_path / 'env.toml'}; fleet = {tmp_path / 'fleet.toml'})"), msg
    assert "radius 7" in msg and "must be >= 7" in msg and "move the point" in msg


def test_vmin_above_vmax(tmp_path):
    env, fleet = _base()
    fleet["uavs"][1]["speed"] = [70, 60]
    msg = _error(tmp_path, env, fleet)
    assert "fleet.toml" in msg and "fleet.uavs[1]" in msg and "speed = [70.0, 60.0]" in msg
    assert "0 < v_min <= v_max" in msg and "e.g. speed = [40, 60]" in msg


def test_safety_above_communication(tmp_path):
    env, fleet = _base()
    fleet["uavs"][0]["distance"] = [50, 40]
    msg = _error(tmp_path, env, fleet)
    assert "fleet.uavs[0]" in msg and "distance = [50.0, 40.0]" in msg and "safety distance" in msg
    assert "e.g. distance = [3, 40]" in msg


def test_pair_safety_above_other_communication(tmp_path):
    env, fleet = _base()
    fleet["uavs"][0]["distance"] = [10, 40]
    fleet["uavs"][1]["distance"] = [3, 8]
    msg = _error(tmp_path, env, fleet)
    assert "safety distance 10.0 km exceeds its communication distance 8.0 km" in msg


@pytest.mark.parametrize("what, move, says", [
    ("goal", [90, 70, 5], "are 0.000 km apart, below the pair's safety distance 3.0 km; every goal pair"),
    ("goal", [91, 70, 5], "are 1.000 km apart, below the pair's safety distance 3.0 km"),
    ("start", [6, 80, 2], "are 46.000 km apart, beyond the pair's communication distance 40.0 km; every start pair"),
    ("goal", [30, 70, 5], "are 60.000 km apart, beyond the pair's communication distance 40.0 km"),
])
def test_fixed_points_that_break_the_pair_distances_in_every_run_are_refused(tmp_path, what, move, says):
    env, fleet = _base()
    fleet["uavs"][0].update(start=[6, 34, 2], goal=[90, 70, 5])
    fleet["uavs"][1].update(start=[10, 30, 2], goal=[90, 64, 5])
    _load(tmp_path, env, fleet)  # within the limits: accepted
    fleet["uavs"][1][what] = move
    msg = _error(tmp_path, env, fleet)
    assert f"fleet.uavs[0].{what} and fleet.uavs[1].{what} {says}" in msg and "\n" not in msg, msg
    assert f"move a {what}" in msg


def test_two_uavs_with_one_name_are_refused(tmp_path):
    env, fleet = _base()
    for u in fleet["uavs"]:
        u["name"] = "A"
    msg = _error(tmp_path, env, fleet)
    assert "uavs[1] is named 'A' like uavs[0]" in msg and "rename one" in msg
    fleet["uavs"][0]["name"] = "UAV-2"  # the default name of the unnamed second UAV
    del fleet["uavs"][1]["name"]
    assert "uavs[1] is named 'UAV-2' like uavs[0]" in _error(tmp_path, env, fleet)


@pytest.mark.parametrize("name, says", [("", "at least 1 character"), (" A", "white space"),
                                         ("A\tB", "control character")])
def test_a_uav_name_is_one_non_empty_line(tmp_path, name, says):
    env, fleet = _base()
    fleet["uavs"][0]["name"] = name  # "" once fell back to 'UAV-1' silently
    msg = _error(tmp_path, env, fleet)
    assert "fleet.uavs[0].name" in msg and says in msg and "\n" not in msg, msg


@pytest.mark.parametrize("where", ["zone", "peak", "vortex"])
def test_non_positive_radius(tmp_path, where):
    env, fleet = _base()
    if where == "zone":
        env["zones"][2]["radius"] = 0
        field = "environment.zones[2].radius"
    elif where == "peak":
        env["terrain"]["peaks"][1]["spread"] = [5, -1]
        field = "environment.terrain.peaks[1].spread"
    else:
        env["wind"]["vortices"][0]["radius"] = -3
        field = "environment.wind.vortices[0].radius"
    msg = _error(tmp_path, env, fleet)
    assert "env.toml" in msg and field in msg
    assert "must lie in [0.001, 10000] km" in msg and "e.g." in msg


@pytest.mark.parametrize("where, value, says", [
    ("core", 1e-200, "core must lie in [0.001, 1000] (units of radius), got 1e-200"),
    ("intensity", 1e308, "intensity must lie in [-1e+06, 1e+06] km^2/h, got 1e+308"),
    ("zone_risk", 1e300, "risk must lie in [1e-06, 1e+06], got 1e+300"),
    ("peak_height", 1e-300, "height must lie in [0.001, 100] km, got 1e-300"),
    ("zone_centre", 1e300, "every coordinate must lie within +-1e+06 km"),
    ("speed", 1e-300, "both speeds must lie in [0.01, 100000] km/h"),
    ("goal", 1e300, "every coordinate must lie within +-1e+06 km"),
])
def test_sizes_beyond_any_sea_are_refused_before_they_overflow(tmp_path, where, value, says):
    """Values that passed "> 0" but divided by zero, overflowed to NaN wind costs or printed
    arrival times of 300 digits: one line with the legal range instead."""
    env, fleet = _base()
    if where == "core":
        env["wind"]["vortices"][0]["core"] = value
    elif where == "intensity":
        env["wind"]["vortices"][0]["intensity"] = value
    elif where == "zone_risk":
        env["zones"][0]["risk"] = value
    elif where == "peak_height":
        env["terrain"]["peaks"][0]["height"] = value
    elif where == "zone_centre":
        env["zones"][0]["centre"] = [value, 0, 0]
    elif where == "speed":
        fleet["uavs"][0]["speed"] = [value, value]
    else:
        fleet["uavs"][0]["goal"] = [value, 50, 5]
    msg = _error(tmp_path, env, fleet)
    assert says in msg and ("e.g." in msg or "place it on the map" in msg), msg
    assert len(msg.splitlines()) == 1


def test_nan_is_refused(tmp_path):
    env, fleet = _base()
    env["zones"][0]["centre"] = [20, float("nan"), 0]
    msg = _error(tmp_path, env, fleet)
    assert "environment.zones[0].centre[1]" in msg and "finite number" in msg and "nan" in msg


def test_unknown_keys_in_files_and_params(tmp_path):
    env, fleet = _base()
    env["zones"][0]["danger"] = 3
    msg = _error(tmp_path, env, fleet)
    assert "environment.zones[0].danger: unknown key" in msg and "risk" in msg
    env, fleet = _base()
    msg = _error(tmp_path, env, fleet, extra=", keypoints = 8")
    assert "problem.params.keypoints: unknown key" in msg and "key_points" in msg


def test_missing_scenario_file(tmp_path):
    (tmp_path / "exp.toml").write_text(EXPERIMENT.format(extra=""))
    with pytest.raises(ConfigError, match="env.toml does not exist .*relative to the experiment"):
        load_experiment(tmp_path / "exp.toml", host=HOST)


def test_inline_tables_and_direct_validation():
    env, fleet = _base()
    fleet["uavs"][0]["speed"] = [40, float("nan")]
    with pytest.raises(ValidationError, match="finite number"):
        OffshoreUAV.resolve_params({"environment": env, "fleet": fleet})
    env, fleet = _base()
    with pytest.raises(ValidationError, match="altitude = \\[6.0, 1.0\\]: need z_low < z_high"):
        OffshoreUAV.resolve_params({"environment": env, "fleet": fleet, "altitude": [6, 1]})
    fleet["uavs"][1]["start"] = [7, 35, 2]
    with pytest.raises(ConfigError, match="below the pair's safety distance 3.0 km"):
        OffshoreUAV.resolve_params({"environment": env, "fleet": fleet})


def test_a_goal_far_above_the_key_points_altitude_range_or_a_steep_straight_climb_is_noted(tmp_path):
    # a goal at 50 km with key points capped at 6 km validated in silence; every run ended infeasible
    env, fleet = _base()
    assert not [n for n in _load(tmp_path, env, fleet).notes if "climb" in n]  # the paper's fleet climbs gently
    fleet["uavs"] = fleet["uavs"][:1]  # alone: no partner's communication distance to keep
    fleet["uavs"][0]["goal"][2] = 50
    notes = [n for n in _load(tmp_path, env, fleet).notes if "climb" in n]
    assert len(notes) == 1 and "fleet.uavs[0]" in notes[0], notes
    assert "its goal at z = 50 km lies 44 km above the key points' altitude range [0.5, 6.0] km" in notes[0]
    assert "above its limit of 45 deg" in notes[0] and "raise altitude's upper end to 50 km or more" in notes[0]
    assert not [n for n in _load(tmp_path, env, fleet, extra=", altitude = [0.5, 55]").notes if "altitude range" in n]
    # start and goal almost above each other: the straight line itself climbs too steeply
    env, fleet = _base()
    fleet["uavs"] = fleet["uavs"][:1]
    u = fleet["uavs"][0]
    u["goal"] = [u["start"][0] + 0.001, u["start"][1], u["start"][2] + 0.5]
    notes = [n for n in _load(tmp_path, env, fleet).notes if "climb" in n]
    assert len(notes) == 1 and "a straight climb of 90 deg, above its limit of 45 deg" in notes[0], notes


def test_an_island_narrower_than_the_sample_spacing_is_noted(tmp_path):
    env, fleet = _base()
    exp = _load(tmp_path, env, fleet)
    assert not [n for n in exp.notes if "wide at altitude" in n]  # Scenario 1's islands are wide
    env["terrain"]["peaks"].append({"centre": [41.5, 50], "height": 5.5, "spread": [0.6, 3.0]})
    exp = _load(tmp_path, env, fleet, extra=", samples = 12")
    notes = [n for n in exp.notes if "wide at altitude" in n]
    k = len(env["terrain"]["peaks"]) - 1
    # 2 * 0.6 * sqrt(ln(5.5 / 0.5)) = 1.86 km; the first UAV's 91.4 km line over 11 gaps: 8.31 km
    assert len(notes) == 1 and f"terrain.peaks[{k}] is 1.86 km wide at altitude 0.5 km" in notes[0], notes
    assert "raise samples to" in notes[0]
    need = int(notes[0].split("raise samples to ")[1].split()[0])
    assert not [n for n in _load(tmp_path, env, fleet, extra=f", samples = {need}").notes if "wide at" in n]



def test_no_island_note_at_sea_level_altitudes(tmp_path):
    env, fleet = _base()
    exp = _load(tmp_path, env, fleet, extra=", altitude = [0.0, 6.0]")  # no division by zero, no note
    assert not [n for n in exp.notes if "wide at altitude" in n]


def test_key_points_below_sea_level_are_refused(tmp_path):
    env, fleet = _base()
    msg = _error(tmp_path, env, fleet, extra=", altitude = [-1, 6]")
    assert "altitude = [-1.0, 6.0]: z_low must be >= 0 km" in msg and "e.g. altitude = [0.5, 6]" in msg


@pytest.mark.parametrize("field, bad, legal", [
    ("wind_b", "1e307", "1e6"), ("wind_a", "1e308", "1e6"), ("time_weight", "1e300", "1e6"),
    ("weights.w1", "1e308", "1e6"), ("wind_b", "-1e307", "-1e6"),
])
def test_weights_and_wind_constants_that_overflow_every_cost_are_refused(tmp_path, field, bad, legal):
    # wind_b = 1e307 was valid and every run then failed on a fitness of -inf; w1 = 1e308 made every row +inf
    env, fleet = _base()

    def extra(value):
        return f", weights = {{ w1 = {value} }}" if field == "weights.w1" else f", {field} = {value}"

    msg = _error(tmp_path, env, fleet, extra=extra(bad))
    assert f"problem.params.{field}: " in msg and "<= 1000000.0" in msg, msg
    _load(tmp_path, env, fleet, extra=extra(legal))  # the bound itself is legal


def test_obstacles_that_cannot_matter_where_they_are_are_noted():
    """A zone far off the map or wholly under the sea is valid but most likely a typo: noted."""
    from _offshore_util import SCEN

    from mtjo_bench.plugins.problems.offshore import OffshoreUAV

    def notes(env):
        return OffshoreUAV.notes(OffshoreUAV.resolve_params({"environment": env, "fleet": "two_uav"}, SCEN))

    far = {"zones": [{"centre": [500, 500, 0], "radius": 5, "risk": 1}],
           "terrain": {"peaks": [{"centre": [-400, 50], "height": 3, "spread": [5, 5]}]},
           "wind": {"vortices": [{"centre": [50, 900], "intensity": 100}]}}
    said = notes(far)
    assert len(said) == 3 and all("lies wholly outside [[-30, 130], [-30, 130]] km" in n for n in said), said
    assert said[0].startswith("zones[0]") and said[1].startswith("terrain.peaks[0]") and said[2].startswith("wind.vortices[0]")
    under = notes({"zones": [{"centre": [50, 50, -20], "radius": 5, "risk": 1}]})
    assert under == ["zones[0] (centre [50.0, 50.0, -20.0], radius 5 km) lies wholly below sea level, where no path "
                     "flies: it has no effect; check its centre's z"]
    # just off the map, within a path's reach: no note; the built-in scenarios: none
    assert notes({"zones": [{"centre": [115, 50, 0], "radius": 5, "risk": 1}]}) == []
    assert notes("scenario1") == notes("scenario2") == []


def test_samples_and_zone_samples_legal_alone_but_too_many_together_are_refused(tmp_path):
    from mtjo_bench.framework.cli import main

    env, fleet = _base()
    msg = _error(tmp_path, env, fleet, extra=", samples = 100000, zone_samples = 1000")
    assert "samples = 100000 with zone_samples = 1000 tests 99,999,000 points per path for the zones, above " \
           "200,000" in msg and "lower either, e.g. zone_samples = 2" in msg, msg
    _load(tmp_path, env, fleet, extra=", samples = 2001, zone_samples = 100")  # 200,000 exactly: allowed
    # the generator would sample its certificate with them first: refused before it starts
    assert main(["generate", "--uavs", "2", "--seed", "1", "--out", str(tmp_path / "g"), "--samples", "100000",
                 "--zone-samples", "1000"]) == 2
    assert not (tmp_path / "g").exists()


def test_an_environment_path_that_is_a_folder_or_missing_says_which(tmp_path):
    env, fleet = _base()
    (tmp_path / "envdir").mkdir()
    (tmp_path / "fleet.toml").write_text(_toml(fleet))
    for given, says in (("envdir", "envdir is a folder, not a file"), ("nowhere.toml", "nowhere.toml does not exist")):
        (tmp_path / "exp.toml").write_text(EXPERIMENT.format(extra="").replace('"env.toml"', f'"{given}"'))
        with pytest.raises(ConfigError) as e:
            load_experiment(tmp_path / "exp.toml", host=HOST)
        assert f"environment = '{given}': {tmp_path / given} " in str(e.value) and says in str(e.value), str(e.value)


def test_a_lateral_bound_far_wider_than_a_uavs_flight_is_noted():
    env, fleet = _base()
    fleet["uavs"] = fleet["uavs"][:1]
    fleet["uavs"][0]["goal"] = [6.2, 34.1, 2.5]  # 0.22 km from its start
    notes = OffshoreUAV.notes(OffshoreUAV.resolve_params({"environment": env, "fleet": fleet}))
    said = [n for n in notes if "lateral_bound = 30 km lets its key points swing" in n]
    assert len(said) == 1 and said[0].startswith("fleet.uavs[0] (") and "start and goal are 0.224 km apart" in said[0]
    assert not [n for n in OffshoreUAV.notes(OffshoreUAV.resolve_params({"environment": env, "fleet": _base()[1]}))
                if "lateral_bound" in n]


def test_a_start_at_sea_level_over_an_open_sea_is_not_told_to_lower_a_peak():
    from mtjo_bench.plugins.problems.offshore import OffshoreUAV

    fleet = {"uavs": [{"name": "U", "start": [5, 5, 0], "goal": [50, 40, 3]}]}
    with pytest.raises(ConfigError) as info:
        OffshoreUAV.resolve_params({"environment": {}, "fleet": fleet})
    msg = str(info.value)
    assert "fleet.uavs[0].start = [5.0, 5.0, 0.0] is at or below the terrain" in msg
    assert msg.endswith("raise z (with no terrain peak the surface is the sea at 0 km)") and "lower the" not in msg
