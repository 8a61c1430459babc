"""Every kind of bad experiment file gives one clear error before any run starts."""

from __future__ import annotations

import copy

import pytest

from mtjo_bench.framework.config import load_experiment, resolve_experiment
from mtjo_bench.framework.errors import ConfigError

from conftest import small_experiment
from mtjo_bench.framework.registry import get_host

HOST = get_host()


def _err(raw, source="exp.toml") -> str:
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, source=source, host=HOST)
    return str(info.value)


def _with_alg(**alg):
    raw = small_experiment()
    raw["algorithms"] = [{"label": "A", "optimizer": "tjo", **alg}]
    return raw


def test_unknown_optimizer_lists_valid_names():
    msg = _err(_with_alg(optimizer="tj0"))
    assert "exp.toml: algorithms[0].optimizer: unknown optimizer 'tj0'" in msg
    assert "did you mean 'tjo'" in msg and "random_search" in msg


def test_unknown_problem_lists_valid_names():
    raw = small_experiment(problem={"name": "spher", "params": {}})
    msg = _err(raw)
    assert "problem.name: unknown problem 'spher'" in msg and "rastrigin" in msg


def test_wrong_type():
    msg = _err(small_experiment(runs="ten"))
    assert "exp.toml: runs:" in msg and "'ten'" in msg and "integer" in msg


def test_out_of_range_value():
    msg = _err(small_experiment(population=1))
    assert "population" in msg and "greater than or equal to 2" in msg and "got 1" in msg


def test_missing_field():
    raw = small_experiment()
    del raw["seed"]
    msg = _err(raw)
    assert "exp.toml: seed: required field is missing" in msg


def test_unknown_top_level_key_lists_allowed_keys():
    msg = _err(small_experiment(iteratoins=5))
    assert "iteratoins: unknown key" in msg and "allowed keys here:" in msg and "budget" in msg


def test_unknown_optimizer_parameter():
    msg = _err(_with_alg(params={"gama": 1.0}))
    assert "algorithms[0].params.gama: unknown key" in msg and "schedule" in msg


def test_bad_optimizer_parameter_value():
    msg = _err(_with_alg(params={"schedule": "fast"}))
    assert "algorithms[0].params.schedule" in msg and "'table1'" in msg and "'fast'" in msg


def test_strategy_hook_point_mismatch(host_with):
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.optimizer import Strategy

    class NeedsGuidance(Strategy):
        name = "needs_guidance"
        requires = frozenset({"guidance"})

        def guidance_centre(self, state, ctx, centre):
            return centre

    class NeedsOwnHook(Strategy):  # a hook point only a third-party optimizer could offer
        name = "needs_own_hook"
        requires = frozenset({"before_step"})

    class Plugin:
        @hookimpl
        def mtjo_register_strategies(self, registry):
            registry.add(NeedsGuidance)
            registry.add(NeedsOwnHook)

    host = host_with(Plugin())
    raw = small_experiment()
    raw["algorithms"] = [{"label": "RS", "optimizer": "random_search", "strategies": [{"name": "needs_guidance"}]}]
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, source="exp.toml", host=host)
    msg = str(info.value)
    assert "algorithms[0].strategies[0]" in msg and "needs hook point(s) ['guidance']" in msg
    assert "'random_search' does not offer" in msg
    assert msg.endswith("Use an optimizer that offers them ('tjo') or drop the strategy."), msg
    raw["algorithms"][0]["strategies"] = [{"name": "needs_own_hook"}]
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, source="exp.toml", host=host)
    msg = str(info.value)  # no optimizer to point to: it used to say "e.g. 'tjo'", which offers no such point
    assert msg.endswith("No registered optimizer offers them: drop the strategy, or install the package whose "
                        "optimizer offers them."), msg


def test_unknown_strategy():
    msg = _err(_with_alg(strategies=[{"name": "nope"}]))
    assert "algorithms[0].strategies[0].name: unknown strategy 'nope'" in msg


def test_budget_needs_a_limit():
    msg = _err(small_experiment(budget={}))
    assert "budget" in msg and "set iterations, evaluations, or both" in msg


def test_duplicate_labels():
    raw = small_experiment()
    raw["algorithms"] = [{"label": "A", "optimizer": "tjo"}, {"label": "A", "optimizer": "random_search"}]
    assert "labels must be unique; repeated: A" in _err(raw)


def test_problem_and_problems_exclusive():
    raw = small_experiment(problems=[{"name": "sphere"}])
    assert "exactly one of [problem]" in _err(raw)


def test_problem_parameter_validated():
    raw = small_experiment(problem={"name": "sphere", "params": {"dim": 0}})
    msg = _err(raw)
    assert "problem.params.dim" in msg and "greater than or equal to 1" in msg


def test_sweep_unknown_base_and_bad_path():
    raw = small_experiment(sweeps=[{"base": "X", "parameters": {"params.schedule": ["text"]}}])
    assert "sweeps[0].base: no algorithm labelled 'X'" in _err(raw)
    raw = small_experiment(sweeps=[{"base": "TJO", "parameters": {"schedule": ["text"]}}])
    assert "sweeps[0].parameters.schedule" in _err(raw) and "'params.NAME'" in _err(raw)
    raw = small_experiment(sweeps=[{"base": "TJO", "parameters": {"params.schedule": ["warp"]}}])
    assert "sweeps[0] (TJO[params.schedule=warp]).params.schedule" in _err(raw)


def test_a_sweep_of_too_many_variants_is_refused_before_any_is_built():
    import time

    grid = {"params.adjust_threshold": [0.1 + i / 2000 for i in range(1000)], "population": list(range(10, 1010))}
    raw = small_experiment(sweeps=[{"base": "TJO", "mode": "grid", "parameters": grid}])
    start = time.monotonic()
    msg = _err(raw)  # a million variants: validation ran for minutes, building each
    assert time.monotonic() - start < 10
    assert msg == ("exp.toml: sweeps[0]: grid of 1000 x 1000 values makes 1,000,000 variants, above 10,000; sweep "
                   "fewer values, or split it into several sweeps or files"), msg


def test_toml_syntax_error_names_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("name = 'x\nruns = 3\n")
    with pytest.raises(ConfigError) as info:
        load_experiment(f, host=HOST)
    assert str(f) in str(info.value) and "not valid TOML" in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no such experiment file"):
        load_experiment(tmp_path / "none.toml", host=HOST)


def test_valid_file_resolves_defaults_and_sweeps():
    raw = small_experiment(sweeps=[{"base": "TJO", "mode": "grid",
                                    "parameters": {"params.schedule": ["table1", "text"], "population": [10, 20]}}])
    exp = resolve_experiment(copy.deepcopy(raw), host=HOST)
    labels = [v.label for v in exp.variants]
    assert labels[:2] == ["TJO", "RS"]
    assert "TJO[params.schedule=text,population=20]" in labels and len(labels) == 6
    tjo = exp.variants[0]
    assert tjo.params["schedule"] == "table1" and tjo.params["adjust_threshold"] == 0.5


def test_keep_base_false_in_one_sweep_does_not_take_the_base_from_another_that_keeps_it():
    one_at_a_time = {"base": "TJO", "parameters": {"params.adjust_threshold": [0.3, 0.7]}}
    grid = {"base": "TJO", "mode": "grid", "keep_base": False,
            "parameters": {"params.schedule": ["table1", "text"], "population": [10, 20]}}
    labels = [v.label for v in resolve_experiment(small_experiment(sweeps=[one_at_a_time, grid]), host=HOST).variants]
    assert labels[:2] == ["TJO", "RS"] and len(labels) == 2 + 2 + 4
    # every sweep over the base leaves it out: then it is left out
    labels = [v.label for v in resolve_experiment(small_experiment(
        sweeps=[{**one_at_a_time, "keep_base": False}, grid]), host=HOST).variants]
    assert "TJO" not in labels and labels[0] == "RS" and len(labels) == 1 + 2 + 4


def test_sweep_must_not_add_a_strategy():
    raw = small_experiment(sweeps=[{"base": "TJO", "parameters": {"strategies.gqi.stall_trigger": [3]}}])
    msg = _err(raw)
    assert "must not add a strategy" in msg and "adds ['gqi']" in msg


def test_bad_sweep_value_is_a_config_error_not_a_traceback():
    raw = small_experiment(sweeps=[{"base": "TJO", "parameters": {"population": [1]}}])
    msg = _err(raw)
    assert "sweeps[0] (TJO[population=1]).population" in msg and "greater than or equal to 2" in msg


def test_a_preset_sweep_on_its_own_strategy_is_allowed():
    raw = small_experiment(algorithms=[{"label": "MTJO", "optimizer": "mtjo"}],
                           sweeps=[{"base": "MTJO", "parameters": {"strategies.gqi.stall_trigger": [3, 7]}}])
    exp = resolve_experiment(raw, host=HOST)
    assert [v.label for v in exp.variants] == ["MTJO", "MTJO[strategies.gqi.stall_trigger=3]",
                                               "MTJO[strategies.gqi.stall_trigger=7]"]


# -- values of another type than declared (strict models) --------------------------
@pytest.mark.parametrize("field, value, wanted", [
    ("runs", "5", "Give an integer without quotes, e.g. runs = 10"),
    ("seed", "12345", "Give an integer without quotes, e.g. seed = 10"),
    ("population", True, "Give an integer, e.g. population = 10"),
    ("runs", 5.0, "Give an integer, e.g. runs = 10"),
])
def test_a_value_of_another_type_is_refused_not_converted(field, value, wanted):
    """TOML values are typed: "5", true or 5.0 for an integer is a mistake to report
    (pydantic's lax mode read them as 5, 1 and 5)."""
    msg = _err(small_experiment(**{field: value}))
    assert msg.count("\n") == 0 and f"exp.toml: {field}:" in msg and f"got {value!r}" in msg and wanted in msg


def test_a_quoted_or_boolean_parameter_is_refused_with_the_fix():
    msg = _err(_with_alg(optimizer="woa", params={"b": "1"}))
    assert msg == ("exp.toml: algorithms[0].params.b: Input should be a valid number; got '1'. "
                   "Give a number without quotes, e.g. b = 1.0")
    msg = _err(small_experiment(budget={"evaluations": "1000"}))
    assert "budget.evaluations" in msg and "without quotes" in msg
    msg = _err(_with_alg(optimizer="woa", params={"b": True}))
    assert "algorithms[0].params.b" in msg and "got True" in msg


def test_an_integer_where_a_float_is_declared_is_accepted():
    exp = resolve_experiment(_with_alg(optimizer="woa", params={"b": 2}), source="exp.toml", host=HOST)
    assert exp.variants[0].params["b"] == 2.0 and isinstance(exp.variants[0].params["b"], float)


def test_a_range_error_gives_the_whole_legal_range():
    msg = _err(small_experiment(runs=0))
    assert msg.endswith("got 0. Legal range: 1 <= runs <= 100000")
    msg = _err(_with_alg(params={"adjust_threshold": 2.0}))
    assert msg.endswith("got 2.0. Legal range: 0 <= adjust_threshold <= 1, e.g. adjust_threshold = 0.5")


def test_numbers_and_booleans_are_checked_at_any_depth_and_other_types_stay_lax():
    """Arrays fill tuples (TOML and the store's JSON have arrays only), a string fills a
    Path or an Enum, and the model's JSON dump validates again; but a string or a
    boolean is never a number, at any depth."""
    import enum
    from pathlib import Path
    from typing import Annotated, Optional

    from pydantic import Field, ValidationError

    from mtjo_bench.framework.models import StrictModel, declared_type_error

    class Colour(enum.Enum):
        RED = "red"

    class Inner(StrictModel):
        pair: tuple[float, float] = (0.0, 1.0)

    class P(StrictModel):
        span: tuple[float, float] = (0.0, 1.0)
        maybe: Optional[tuple[int, int]] = None
        many: list[tuple[float, float]] = Field(default_factory=list)
        named: dict[str, tuple[float, ...]] = Field(default_factory=dict)
        ann: Annotated[tuple[float, float], Field(description="x")] = (0.0, 0.0)
        inner: Inner = Field(default_factory=Inner)
        either: int | str = 0
        flag: bool = False
        where: Path = Path(".")
        colour: Colour = Colour.RED

    p = P.model_validate({"span": [1, 2.5], "maybe": [3, 4], "many": [[1, 2], [3, 4]], "named": {"a": [1, 2, 3]},
                          "ann": [5, 6], "inner": {"pair": [7, 8]}, "either": "x", "where": "data/f.csv",
                          "colour": "red"})
    assert p.span == (1.0, 2.5) and p.maybe == (3, 4) and p.many == [(1.0, 2.0), (3.0, 4.0)]
    assert p.named == {"a": (1.0, 2.0, 3.0)} and p.ann == (5.0, 6.0) and p.inner.pair == (7.0, 8.0)
    assert p.either == "x" and p.where == Path("data/f.csv") and p.colour is Colour.RED
    assert P.model_validate(p.model_dump(mode="json")) == p
    for bad in ({"span": ["1", 2]}, {"maybe": [3, 4.5]}, {"many": [[1, True]]}, {"named": {"a": [1, "2"]}},
                {"inner": {"pair": [1, "x"]}}, {"flag": 1}, {"flag": "yes"}, {"either": 2.5}):
        with pytest.raises(ValidationError) as info:
            P.model_validate(bad)
        assert next(iter(bad)) in str(info.value), bad
    with pytest.raises(ValidationError):
        P.model_validate({"span": [1, 2, 3]})  # the length is pydantic's to check
    assert declared_type_error(Optional[float], None) is None
    assert declared_type_error(float, 3) is None
    assert declared_type_error(int, 3.0) == ("int_type", "Input should be a valid integer", "")


def test_an_unknown_name_without_a_near_match_points_at_the_entry_point():
    msg = _err(_with_alg(optimizer="de_rand1bin"))
    assert "unknown optimizer 'de_rand1bin'" in msg and "entry point in the group 'mtjo_bench'" in msg
    assert msg.count("\n") == 0
    assert "entry point" not in _err(_with_alg(optimizer="tj0"))  # a typo gets 'did you mean' instead


def test_a_misspelled_key_gets_the_key_it_was_meant_to_be():
    raw = small_experiment()
    raw["budgett"] = raw.pop("budget")
    msg = _err(raw)  # budget is required: one line for the misspelt key and the missing one
    assert msg == "exp.toml: budgett: unknown key; the required key 'budget' is missing here. Rename 'budgett' to 'budget'."
    msg = _err(small_experiment(descriptoin="x"))  # an optional key: the allowed keys and a guess
    assert "descriptoin: unknown key; allowed keys here:" in msg and "Rename it to 'description' or remove it." in msg
    assert "Remove or rename it." in _err(small_experiment(zzz=1))  # nothing close: no guess


def test_an_unknown_key_is_not_paired_with_a_missing_key_when_another_key_is_closer():
    raw = small_experiment()
    del raw["seed"]
    raw["sweep"] = {"base": "T"}  # meant [[sweeps]]; 'seed' is missing and close too, but not the closest
    msg = _err(raw)
    assert "seed: required field is missing" in msg
    assert "sweep: unknown key; allowed keys here:" in msg and "Rename it to 'sweeps' or remove it." in msg
    assert "Rename 'sweep' to 'seed'" not in msg


def test_pydantic_messages_come_with_their_fix():
    from pydantic import Field, ValidationError

    from mtjo_bench.framework.config import format_validation_error
    from mtjo_bench.framework.models import StrictModel

    class Inner(StrictModel):
        centre: tuple[float, float, float] = Field(description="centre (x, y, z) in km")
        radius: float = 1.0

    class Outer(StrictModel):
        uavs: list[Inner] = Field(min_length=1)
        inner: Inner | None = None
        x: float = 0.5
        spread: tuple[float, float] = (6.0, 6.0)

    def msg(raw):
        with pytest.raises(ValidationError) as info:
            Outer.model_validate(raw)
        return format_validation_error("f.toml", "", info.value, Outer)

    ok = {"uavs": [{"centre": [1, 2, 3]}]}
    assert msg({"uavs": []}) == "f.toml: uavs: List should have at least 1 item after validation, not 0; got []. " \
                                "Give at least 1 item(s)"
    assert msg({"uavs": [{"centre": [1, 2]}]}) == \
        "f.toml: uavs[0].centre: give exactly 3 items (centre (x, y, z) in km); got [1, 2] (2 item(s))"
    assert msg({**ok, "spread": [1, 2, 3]}) == \
        "f.toml: spread: give exactly 2 items; got [1, 2, 3] (3 item(s)), e.g. spread = [6.0, 6.0]"
    assert msg({**ok, "x": float("nan")}) == "f.toml: x: Input should be a finite number; got nan. " \
                                             "Give a finite number (nan and inf are not allowed here), e.g. x = 0.5"
    assert msg({**ok, "inner": 5}).endswith("got 5. Give a table with the keys centre, radius, e.g. inner = { centre = ... }")
    assert msg({"uavs": [{}]}) == "f.toml: uavs[0].centre: required field is missing (centre (x, y, z) in km). Add it."
    # a fixed-length array given a string: an example of its own length (it showed two items for three)
    assert msg({"uavs": [{"centre": "a"}]}).endswith("got 'a'. Give an array, e.g. centre = [1.0, 2.0, 3.0]")


def test_a_string_where_an_array_of_tables_is_wanted_gets_a_working_entry():
    # strategies = ["gqi"]: the hint is an entry that validates, with the entry's required keys
    msg = _err(_with_alg(strategies=["gqi"]))
    assert msg.endswith("got 'gqi'. Give a table with the keys name, params, e.g. strategies = [{ name = \"gqi\" }, ...]")
    raw = small_experiment()
    raw["algorithms"] = ["tjo"]
    assert _err(raw).endswith('e.g. algorithms = [{ label = "tjo", optimizer = "tjo" }, ...]')
    # one string where the array is: an array of one table naming it (it suggested [1, 2])
    assert _err(_with_alg(strategies="gqi")).endswith(
        "got 'gqi'. Give an array of tables, e.g. strategies = [{ name = \"gqi\" }]")
    fixed = small_experiment()
    fixed["algorithms"] = [{"label": "tjo", "optimizer": "tjo", "strategies": [{"name": "gqi"}]}]
    resolve_experiment(fixed, source="exp.toml", host=HOST)  # the suggested entries are accepted


def test_a_type_hint_shows_an_array_default_and_array_elements():
    raw = small_experiment(problem={"name": "offshore_uav", "params": {
        "environment": "scenario1", "fleet": "two_uav", "altitude": "x"}})
    assert _err(raw).endswith("got 'x'. Give an array, e.g. altitude = [0.5, 6.0]")
    msg = _err(small_experiment(reporters=["markdown", 2]))
    assert msg.endswith('got 2. Give a string in quotes, e.g. reporters = ["name", ...]')


def test_a_union_with_a_literal_still_refuses_a_quoted_number_or_a_boolean():
    from decimal import Decimal
    from typing import Annotated, Literal

    import numpy as np
    from pydantic import BeforeValidator, ValidationError

    from mtjo_bench import OptimizerParams

    class P(OptimizerParams):
        step: float | Literal["auto"] = "auto"
        flag: bool = False
        f: float = 0.0
        q: Annotated[int, BeforeValidator(lambda v: 3 if v == "three" else v)] = 0

    for bad in ({"step": "0.5"}, {"step": True}):
        with pytest.raises(ValidationError):
            P.model_validate(bad)
    p = P.model_validate({"step": 2, "flag": np.True_, "f": Decimal("0.5"), "q": "three"})
    assert p.step == 2.0 and p.flag is True and p.f == 0.5 and p.q == 3  # a field's own conversion runs
    assert P.model_validate({"step": "auto"}).step == "auto"


def test_a_wrong_element_is_named_and_without_quotes_is_advised_only_when_it_would_work():
    raw = small_experiment(problem={"name": "offshore_uav", "params": {"fleet": "two_uav", "environment": {
        "zones": [{"centre": [20, "40", 0], "radius": 12, "risk": 12}]}}})
    msg = _err(raw)
    assert "zones[0].centre: Input should be a valid number at [1]; got [20, '40', 0]" in msg
    assert "Give a number without quotes, e.g. centre = [0.5, ...]" in msg
    assert "without quotes" not in _err(small_experiment(runs="5.0"))  # runs = 5.0 would be refused too
    assert "without quotes" in _err(small_experiment(runs="5"))


def test_generated_sizes_are_validated_like_the_problems_own():
    raw = small_experiment(problem={"name": "offshore_uav", "params": {
        "generate": {"uavs": 3, "seed": 1}, "key_points": 10.0}})
    assert _err(raw) == ("exp.toml: problem.params: key_points: Input should be a valid integer; got 10.0. "
                         "Give an integer, e.g. key_points = 10")


def test_a_plugin_default_outside_its_own_range_is_refused_before_any_run(host_with):
    from pydantic import Field

    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.optimizer import Strategy, StrategyParams
    from mtjo_bench.testing import check_plugin

    class EveryParams(StrategyParams):
        every: int = Field(0, ge=1, description="act every this many iterations")
        scale: float = Field(0.5, gt=0.0)

    class Every(Strategy):
        name = "every_bad_default"
        Params = EveryParams

    class Plugin:
        @hookimpl
        def mtjo_register_strategies(self, registry):
            registry.add(Every)

    host = host_with(Plugin())
    raw = small_experiment()
    raw["algorithms"] = [{"label": "RS", "optimizer": "random_search", "strategies": [{"name": "every_bad_default"}]}]
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, source="exp.toml", host=host)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("exp.toml: algorithms[0].strategies[0].params.every: the plugin's default 0 breaks its own")
    assert "greater than or equal to 1" in msg and "give every a legal value here" in msg
    raw["algorithms"][0]["strategies"][0]["params"] = {"every": 3}  # a legal value given: accepted
    resolve_experiment(raw, source="exp.toml", host=host)
    verdicts = {r.check: r for r in check_plugin("every_bad_default", host=host)}
    assert not verdicts["defaults"].passed and verdicts["defaults"].detail.startswith("every = 0: ")
    assert all(r.passed for r in check_plugin("tjo", host=host) if r.check == "defaults")


def test_a_failed_run_is_named_by_its_exception_not_by_the_last_line_of_the_traceback():
    import traceback

    import pydantic

    from mtjo_bench.framework.cli import _error_line

    class P(pydantic.BaseModel):
        every: int = pydantic.Field(0, ge=1)

    try:
        P(every=0)
    except pydantic.ValidationError:
        text = traceback.format_exc()
    line = _error_line(text)
    assert line.startswith("pydantic_core._pydantic_core.ValidationError: 1 validation error for P every Input")
    assert "errors.pydantic.dev" not in line and "greater than or equal to 1" in line
    try:
        try:
            1 / 0
        except ZeroDivisionError as e:
            raise ValueError("bad value\nsecond line") from e
    except ValueError:
        text = traceback.format_exc()
    assert _error_line(text) == "ValueError: bad value second line"
    assert _error_line("the run timed out after 5 s") == "the run timed out after 5 s"
    try:
        raise ExceptionGroup("group", [ValueError("first"), KeyError("second")])
    except ExceptionGroup:
        text = traceback.format_exc()
    assert _error_line(text) == "ExceptionGroup: group (2 sub-exceptions) ValueError: first KeyError: 'second'"
    try:
        raise ValueError('one\n  File "x.py", line 3\nthree')  # a message line that looks like a frame
    except ValueError:
        text = traceback.format_exc()
    assert _error_line(text) == 'ValueError: one File "x.py", line 3 three'
    try:
        raise ValueError("diff:\n- a\n+ b\n| table | row |\n-1.5")  # margins of a message, not of a group
    except ValueError:
        text = traceback.format_exc()
    assert _error_line(text) == "ValueError: diff: - a + b | table | row | -1.5"
    assert _error_line("") == "failed"


def test_a_sweep_value_listed_twice_is_refused():
    raw = small_experiment(sweeps=[{"base": "TJO", "parameters": {"params.adjust_threshold": [0.2, 0.5, 0.2]}}])
    msg = _err(raw)
    assert msg == ("exp.toml: sweeps[0].parameters.params.adjust_threshold = [0.2, 0.5, 0.2]: 0.2 is listed twice; "
                   "list each value once")


def test_show_and_check_name_what_is_wrong(tmp_path):
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment

    from _inproc import cli_here

    run_experiment(resolve_experiment(small_experiment(runs=1), host=get_host()), tmp_path,
                   executor=SerialExecutor(host=get_host()))
    res = cli_here("show", tmp_path, "--experiment", "nope")
    assert res.returncode == 2 and res.stderr.strip().endswith("--experiment 'nope': no such experiment in "
                                                               f"{tmp_path}; stored: t")
    res = cli_here("check", "tjo", "--params", '{"dim": 3}')  # an optimizer's params are its own
    assert res.returncode == 2 and res.stderr.startswith("mtjo-bench: error: params: dim: unknown key")


def test_defaults_are_judged_only_where_they_can_be():
    from pydantic import AliasChoices, Field, field_validator

    from mtjo_bench.framework.config import _validate_params
    from mtjo_bench.framework.models import StrictModel, invalid_defaults

    class Ordered(StrictModel):  # a validator that reads another field, required and given
        lo: float
        hi: float = 2.0

        @field_validator("hi")
        @classmethod
        def _above(cls, v, info):
            assert v >= info.data["lo"]
            return v

    assert _validate_params("e.toml", "p", Ordered, {"lo": 1.0}) == {"lo": 1.0, "hi": 2.0}
    assert invalid_defaults(Ordered) == ()  # lo missing: the validator cannot run, nothing is claimed

    class Aliased(StrictModel):
        x: int = Field(5, validation_alias="xx")
        unset: int = None  # a sentinel, left alone
        z: int = Field(0, ge=1, validation_alias=AliasChoices("zz", "z"))

    assert [(k, v) for k, v, _ in invalid_defaults(Aliased)] == [("zz", 0)]
    assert invalid_defaults(Aliased, {"zz": 3}) == () == invalid_defaults(Aliased, {"z": 3})  # either name
    with pytest.raises(ConfigError, match=r"p\.zz: the plugin's default 0 breaks its own declaration"):
        _validate_params("e.toml", "p", Aliased, {})


def test_hints_for_short_tuples_and_lists_of_tables_are_said_once_and_right():
    from pydantic import Field, ValidationError

    from mtjo_bench.framework.config import format_validation_error
    from mtjo_bench.framework.models import StrictModel

    class Sub(StrictModel):
        a: float = 1.0

    class M(StrictModel):
        pos: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="position")
        subs: list[Sub] = []

    def msg(raw):
        with pytest.raises(ValidationError) as info:
            M.model_validate(raw)
        return format_validation_error("f.toml", "", info.value, M)

    assert msg({"pos": [1.0]}) == "f.toml: pos: give exactly 3 items (position); got [1.0] (1 item(s)), " \
                                  "e.g. pos = [0.0, 0.0, 0.0]"
    # an element: the element's own keys, not the list's default
    assert msg({"subs": [5]}).endswith("got 5. Give a table with the keys a, e.g. subs = [{ a = ... }, ...]")
    with pytest.raises(ValidationError) as info:
        M.model_validate(5)
    assert format_validation_error("f.toml", "", info.value, M).startswith("f.toml: <top level>: ")


def test_a_validators_message_comes_without_pydantics_prefix_and_bbob_ranges_are_declared():
    raw = small_experiment()
    raw["problem"] = {"name": "bbob", "params": {"function": "Lunacek", "dim": 1}}
    msg = _err(raw)
    assert "problem.params.function: 'Lunacek' is not a BBOB function name (nearest: LunacekBiRastrigin)" in msg
    assert "Value error" not in msg
    assert "problem.params.dim: Input should be greater than or equal to 2; got 1. Legal range: 2 <= dim <= 10000" in msg


@pytest.mark.parametrize("overrides, where", [
    ({"budget": {"evaluations": 5}}, "budget.evaluations = 5"),
    ({"budget": {"evaluations": 10}}, "budget.evaluations = 10"),
    ({"algorithms": [{"label": "TJO", "optimizer": "tjo"},
                     {"label": "RS", "optimizer": "random_search", "budget": {"evaluations": 8}}]},
     "algorithms[1].budget.evaluations = 8"),
    ({"algorithms": [{"label": "TJO", "optimizer": "tjo", "population": 40}], "budget": {"evaluations": 30}},
     "budget.evaluations = 30"),
], ids=["below", "equal", "own-budget", "own-population"])
def test_an_evaluation_budget_the_initial_population_spends_is_refused(overrides, where):
    # every algorithm would end as its initial sample: a comparison with nothing compared
    with pytest.raises(ConfigError) as e:
        resolve_experiment(small_experiment(**overrides), host=get_host())
    msg = str(e.value)
    assert where in msg and "spends it all, so no iteration would run" in msg and "\n" not in msg
    assert resolve_experiment(small_experiment(budget={"evaluations": 11}), host=get_host()).budget.evaluations == 11


@pytest.mark.parametrize("overrides, tail", [
    ({"comparison": "feasible_first"},
     "got 'feasible_first'. Did you mean 'feasibility_first'? e.g. comparison = \"feasibility_first\""),
    ({"bound_handling": "bounce"}, "got 'bounce'. Give one of them, e.g. bound_handling = \"clip\""),
    ({"algorithms": [{"label": "P", "optimizer": "pso", "params": {"bound_velocity": "revers"}}]},
     "got 'revers'. Did you mean 'reverse'? e.g. bound_velocity = \"reverse\""),
], ids=["close", "none-close", "plugin-param"])
def test_a_value_outside_a_fixed_set_gets_the_closest_choice(overrides, tail):
    # such values named the choices but, unlike a misspelt name, offered none of them
    msg = _err(small_experiment(**overrides))
    assert msg.endswith(tail) and "\n" not in msg, msg


def test_a_sweep_label_another_configuration_already_has_is_refused():
    # the hand-written variant took the sweep's place and the swept setting never ran
    raw = small_experiment(algorithms=[{"label": "P", "optimizer": "pso"},
                                       {"label": "P[params.c1=1.0]", "optimizer": "pso"}],
                           sweeps=[{"base": "P", "parameters": {"params.c1": [1.0, 2.0]}}])
    msg = _err(raw)
    assert msg.endswith("sweeps[0]: it makes the variant 'P[params.c1=1.0]', a label algorithms[1] already gives to "
                        "another configuration; rename that one (or drop it, if the sweep is meant to make it)"), msg
    # the same configuration under that label, and two sweeps making one variant, are one variant
    raw["algorithms"][1]["params"] = {"c1": 1.0}
    raw["sweeps"].append({"base": "P", "mode": "grid", "parameters": {"params.c1": [1.0]}})
    exp = resolve_experiment(raw, host=get_host())
    assert [v.label for v in exp.variants] == ["P", "P[params.c1=1.0]", "P[params.c1=2.0]"]


def test_unequal_budgets_are_said_before_any_run():
    # accepted without a word: TJO at 500 evaluations against PSO at 110, only the evaluations column told
    raw = small_experiment(budget={"evaluations": 500},
                           algorithms=[{"label": "TJO", "optimizer": "tjo"},
                                       {"label": "PSO", "optimizer": "pso", "budget": {"iterations": 10}}])
    exp = resolve_experiment(raw, host=get_host())
    (note,) = exp.notes
    assert note.endswith("the algorithms search with unequal budgets (500 evaluations: TJO; 10 iterations x "
                         "population 10: PSO); an iteration's evaluations also differ by optimizer, so one "
                         "iteration budget is no equal cost either; their costs compare unequal searches (give one "
                         "[budget] of evaluations to compare at equal cost)"), note
    # every label under an evaluation budget: nothing per iteration to warn of
    raw = small_experiment(budget={"evaluations": 500},
                           algorithms=[{"label": "TJO", "optimizer": "tjo"},
                                       {"label": "PSO", "optimizer": "pso", "budget": {"evaluations": 300}}])
    (note,) = resolve_experiment(raw, host=get_host()).notes
    assert "an iteration's evaluations" not in note, note
    # one iteration budget and two populations: unequal evaluations too; equal ones say nothing
    raw = small_experiment(algorithms=[{"label": "A", "optimizer": "tjo"},
                                       {"label": "B", "optimizer": "tjo", "population": 20}])
    assert "5 iterations x population 10: A; 5 iterations x population 20: B" in resolve_experiment(
        raw, host=get_host()).notes[0]
    assert resolve_experiment(small_experiment(budget={"evaluations": 300}), host=get_host()).notes == ()
    # a population sweep: one budget per value, the note stays one short line
    raw = small_experiment(sweeps=[{"base": "TJO", "parameters": {"population": list(range(10, 110))}}])
    (note,) = resolve_experiment(raw, host=get_host()).notes
    assert "; and 96 other budgets)" in note and len(note) < 500, note  # 100 values, 10 shared with TJO and RS


def test_validate_prints_each_variant_budget_and_the_comparison_rule(tmp_path):
    from _inproc import cli_here

    cfg = tmp_path / "e.toml"
    cfg.write_text('name = "e"\nruns = 2\nseed = 1\npopulation = 10\ncomparison = "epsilon"\n[budget]\n'
                   'evaluations = 300\n[problem]\nname = "sphere"\n[[algorithms]]\nlabel = "A"\noptimizer = "tjo"\n'
                   '[[algorithms]]\nlabel = "B"\noptimizer = "pso"\nbudget = { iterations = 5 }\n')
    res = cli_here("validate", cfg)
    assert res.returncode == 0 and "unequal budgets" in res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].endswith("; comparison = epsilon, bound_handling = clip")
    assert lines[1].split()[-1] == "evaluations=300" and lines[2].split()[-1] == "iterations=5"
    # an optimizer's parameters that differ from its defaults are in the plan (two nevergrad entries read alike)
    cfg.write_text(cfg.read_text().replace('optimizer = "pso"', 'optimizer = "pso"\nparams = { c1 = 1.0 }'))
    lines = cli_here("validate", cfg).stdout.splitlines()
    assert "optimizer=pso params={c1=1.0} strategies=-" in lines[2] and "params=" not in lines[1], lines


@pytest.mark.parametrize("overrides, tail", [
    ({"sweeps": [{"base": "TJ0", "parameters": {"population": [10]}}]},
     "labels: TJO, RS (did you mean 'TJO'?). Set base to the label of the entry to vary"),
    ({"analysis": {"reference": "rs"}}, "(did you mean 'RS'?). Use one of them or remove the key."),
    ({"algorithms": [{"label": "T", "optimizer": "tjo"}], "analysis": {"role": "ablation"}},
     "got 1. Add the variant without the strategies (or with fewer), or choose role = 'comparison'"),
    ({"algorithms": [{"label": "T", "optimizer": "tjo"}, {"label": "T", "optimizer": "pso"}]},
     "repeated: T. Give each entry its own label (e.g. add its setting: \"TJO (pop 50)\")"),
    ({"algorithms": [{"label": "G", "optimizer": "tjo", "strategies": [{"name": "gqi"}]},
                     {"label": "R", "optimizer": "tjo", "strategies": [{"name": "risk_guidance"}]}],
      "analysis": {"role": "ablation"}},
     "Give those variants strategies of the largest set only, or choose role = 'comparison'"),
], ids=["sweep-base", "reference", "ablation-of-one", "duplicate-label", "not-nested"])
def test_a_label_error_says_the_fix(overrides, tail):
    # these named what was wrong and stopped there
    msg = _err(small_experiment(**overrides))
    assert msg.endswith(tail) and "\n" not in msg, msg


def test_unequal_budgets_with_both_limits_are_said():
    # evaluations = 1000 or 10 iterations: population 10 stops at 110 evaluations, population 50 at 550
    raw = small_experiment(budget={"evaluations": 1000, "iterations": 10},
                           algorithms=[{"label": "A", "optimizer": "tjo"},
                                       {"label": "B", "optimizer": "tjo", "population": 50}])
    (note,) = resolve_experiment(raw, host=get_host()).notes
    assert ("1000 evaluations or 10 iterations x population 10: A; 1000 evaluations or 10 iterations x population "
            "50: B") in note


def test_a_sweep_variant_whose_base_budget_its_population_spends_names_the_base_entry():
    raw = small_experiment(algorithms=[{"label": "T", "optimizer": "tjo", "budget": {"evaluations": 30}}],
                           sweeps=[{"base": "T", "parameters": {"population": [10, 40]}}])
    msg = _err(raw)
    assert "algorithms[0].budget.evaluations = 30: the initial population of 40 (label 'T[population=40]')" in msg


@pytest.mark.parametrize("label, says", [
    ("TJO\nfast", "holds the control character '\\n' at position 3; a label is one line of printable text"),
    ("T\u200bJO", "holds the control character '\\u200b' at position 1"),
    (" TJO", "starts or ends with white space"),
])
def test_a_label_that_is_not_one_line_of_printable_text_is_refused(label, says):
    msg = _err(_with_alg(label=label))
    assert msg.startswith("exp.toml: algorithms[0].label: ") and says in msg, msg
    raw = small_experiment(problem={"name": "sphere", "label": label})
    assert says in _err(raw)


def test_an_optimizer_whose_package_is_missing_is_refused_with_the_install_line(monkeypatch):
    # without the nevergrad extra the error blamed the plugin's default and suggested another name
    import importlib.util

    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.errors import ConfigError
    from mtjo_bench.framework.registry import get_host
    from mtjo_bench.testing import check_optimizer

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "nevergrad" else real(name, *a))
    raw = {"name": "ng", "runs": 1, "seed": 1, "population": 8, "budget": {"iterations": 2},
           "problem": {"name": "sphere", "params": {"dim": 2}},
           "algorithms": [{"label": "RS", "optimizer": "random_search"}, {"label": "NG", "optimizer": "nevergrad"}]}
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, host=get_host())
    msg = str(info.value)
    assert msg.startswith("<config>: algorithms[1].optimizer = 'nevergrad': needs the Python package 'nevergrad', "
                          "which is not installed: pip install -e \".[nevergrad]\"") and "default" not in msg, msg
    (res,) = check_optimizer("nevergrad", get_host())
    assert not res.passed and res.check == "dependencies" and "'nevergrad', which is not installed" in res.detail


@pytest.mark.parametrize("change, says", [
    # an array of names given one name: that name as an array, not "reporters = [1, 2]"
    ({"reporters": "full"}, 'reporters: Input should be a valid list; got \'full\'. Give an array, e.g. reporters = ["full"]'),
    # one [problems] table: the two brackets, not "problems = [1, 2]"
    ({"problems": {"name": "sphere"}, "problem": None},
     "problems: Input should be a valid list; got {'name': 'sphere'}. Give an array of tables: write [[problems]] "
     "(two brackets) above each table"),
    # a table where an array of names is wanted: not told to write [[reporters]]
    ({"reporters": {"markdown": True}}, "reporters: Input should be a valid list; got {'markdown': True}. Give an "
     'array, e.g. reporters = ["markdown"]'),
    # the characters of the name, not of its quoted form
    ({"name": "a" * 201}, "(201 characters)"),
    ({"name": ".."}, 'rename it, e.g. name = "my_name"'),
    ({"algorithms": [{"label": "A", "optimizer": "tjo", "population": 2_000_000}]}, "2 <= population <= 1000000"),
])
def test_a_wrong_value_gets_a_fix_that_fits_the_field(change, says):
    raw = small_experiment()
    raw.update(change)
    raw = {k: v for k, v in raw.items() if v is not None}
    msg = _err(raw)
    assert says in msg and "\n" not in msg, msg


def test_a_broken_preset_is_blamed_on_itself_not_on_the_file_that_names_it():
    # its strategy parameter out of range read "abl.toml: algorithms[2].strategies[0].params.blend", a key
    # the file never set
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.errors import ConfigError
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.registry import build_host

    class Plugin:
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add_preset("tjo_bad_gqi", optimizer="tjo", strategies=[("gqi", {"stall_trigger": -1})])
            registry.add_preset("tjo_ghost", optimizer="tjo", strategies=[("no_such_strategy", {})])

    host = build_host(plugins=[Plugin()])
    for name, says in (("tjo_bad_gqi", "strategies[0] (gqi).params.stall_trigger: Input should be greater"),
                       ("tjo_ghost", "strategies[0]: unknown strategy 'no_such_strategy'")):
        raw = small_experiment(algorithms=[{"label": "P", "optimizer": name}])
        with pytest.raises(ConfigError) as info:
            resolve_experiment(raw, source="abl.toml", host=host)
        msg = str(info.value)
        assert msg.startswith(f"abl.toml: algorithms[0].optimizer = {name!r}: preset {name!r} (registered by plugin ")
        assert says in msg and "a fault of the preset" in msg and "\n" not in msg, msg


def test_a_budget_below_one_generation_is_said_before_any_run():
    # 50 evaluations at population 40: one cut batch after the initial sample, reported as a comparison
    raw = small_experiment(budget={"evaluations": 50}, population=40)
    (note,) = resolve_experiment(raw, host=get_host()).notes
    assert note.endswith("TJO, RS: the evaluation budget leaves less than one population after the initial one "
                         "(e.g. TJO: 50 evaluations, population 40), so not one generation is whole: the costs "
                         "compare initial samples, not searches (give at least 3 x population, far more to compare "
                         "optimizers)"), note
    assert resolve_experiment(small_experiment(budget={"evaluations": 300}), host=get_host()).notes == ()


def test_a_strategy_given_twice_is_refused_not_merged():
    # the second entry used to override the first's parameters without a word
    msg = _err(_with_alg(strategies=[{"name": "gqi", "params": {"candidates": 1}},
                                     {"name": "gqi", "params": {"candidates": 5}}]))
    assert msg == ("exp.toml: algorithms[0].strategies: each strategy may appear once; 'gqi' is given 2 times "
                   "(['gqi', 'gqi']); keep one entry and put all its parameters in it")
    # a strategy the preset already has may still be given once, to set its parameters
    raw = small_experiment()
    raw["algorithms"] = [{"label": "M", "optimizer": "mtjo", "strategies": [{"name": "gqi", "params": {"candidates": 2}}]}]
    exp = resolve_experiment(raw, source="exp.toml", host=HOST)
    assert [dict(p)["candidates"] for n, p in exp.variants[0].strategies if n == "gqi"] == [2]


def _ablation(*algorithms, base=None):
    raw = small_experiment()
    raw["algorithms"] = list(algorithms)
    raw["analysis"] = {"role": "ablation", **({"base": base} if base else {})}
    return raw


NONE = {"label": "none", "optimizer": "tjo"}
G = {"label": "G", "optimizer": "tjo", "strategies": [{"name": "risk_guidance"}]}
Q = {"label": "Q", "optimizer": "tjo", "strategies": [{"name": "gqi"}]}
GQ = {"label": "G+Q", "optimizer": "tjo", "strategies": [{"name": "risk_guidance"}, {"name": "gqi"}]}


@pytest.mark.parametrize("raw, said", [
    # a base the others do not add to: the full variant, or one another variant lacks
    (_ablation(NONE, G, GQ, base="G+Q"), "analysis.base: an ablation's variants add strategies to its base 'G+Q' "
                                         "(['gqi', 'risk_guidance']); 'none', 'G' lack some."),
    (_ablation(NONE, G, Q, GQ, base="G"), "'none', 'Q' lack some."),
    # anything but the strategies differs: the difference would be credited to them
    (_ablation(NONE, {**G, "optimizer": "pso", "strategies": []}), "'G' differs from it in optimizer 'pso' against 'tjo'"),
    (_ablation(NONE, {**G, "params": {"adjust_threshold": 0.9}}), "'G' differs from it in params.adjust_threshold = 0.9 "
                                                                 "against 0.5"),
    (_ablation(NONE, {**G, "population": 12}), "'G' differs from it in population 12 against"),
    (_ablation(NONE, Q, {**GQ, "strategies": [{"name": "risk_guidance"}, {"name": "gqi", "params": {"candidates": 3}}]}),
     "'gqi' has candidates = 3 in 'G+Q' and 1 in 'Q'"),
])
def test_an_ablation_whose_variants_differ_in_more_than_their_strategies_is_refused(raw, said):
    msg = _err(raw)
    assert said in msg and "\n" not in msg and msg.endswith("or choose role = 'comparison'"), msg


def test_an_ablation_with_an_equal_evaluations_control_is_accepted():
    control = {**NONE, "label": "none (2,000 evaluations)", "budget": {"evaluations": 2000}}
    exp = resolve_experiment(_ablation(NONE, G, GQ, control), source="exp.toml", host=HOST)
    assert exp.analysis["base"] == "none" and len(exp.variants) == 4


def test_an_empty_problems_list_is_refused_as_algorithms_is():
    # it validated as "0 problem(s) ... = 0 runs" and run made an empty folder
    raw = small_experiment()
    raw.pop("problem", None)
    raw["problems"] = []
    assert _err(raw) == "exp.toml: problems: List should have at least 1 item after validation, not 0; got []. " \
                        "Give at least 1 item(s)"


def test_errors_in_the_problem_and_in_several_algorithms_are_said_at_once():
    # a bad problem parameter hid the algorithms' errors: one round of validate per error
    raw = small_experiment(problem={"name": "sphere", "params": {"dim": "x"}})
    raw["algorithms"] = [{"label": "A", "optimizer": "tjo", "params": {"nope": 1}},
                         {"label": "B", "optimizer": "tj0"}, {"label": "C", "optimizer": "woa"}]
    lines = _err(raw).splitlines()
    assert len(lines) == 3, lines
    assert lines[0].startswith("exp.toml: problem.params.dim: ")
    assert lines[1].startswith("exp.toml: algorithms[0].params") and "nope" in lines[1]
    assert lines[2].startswith("exp.toml: algorithms[1].optimizer: unknown optimizer 'tj0'")
    # two bad problems: both said (the second was found only once the first was fixed)
    raw.pop("problem", None)
    raw["problems"] = [{"name": "sphere", "params": {"dim": "x"}}, {"name": "rastrigin", "params": {"dim": "y"}}]
    lines = _err(raw).splitlines()
    assert [line.split(":")[1].strip() for line in lines[:2]] == ["problems[0].params.dim", "problems[1].params.dim"], lines
