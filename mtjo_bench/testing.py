"""The framework's contract checks, for any installed optimizer, strategy or problem.

The checks the project applies to its own plugins, as one public call (in the spirit
of scikit-learn's ``check_estimator``)::

    from mtjo_bench.testing import assert_plugin

    def test_my_optimizer_keeps_the_contract():
        assert_plugin("gaussian_es")          # raises AssertionError naming every failed check

:func:`check_plugin` returns the results instead (``mtjo-bench check NAME`` prints
them).  A name is looked up in the installed registries; a name used by several kinds
is checked once per kind.

Optimizers and presets are run by the framework's loop on a small recording problem
(a shifted sphere on asymmetric bounds that keeps every row it is asked to score):

``shape``        every evaluated batch is ``(n, d)`` with the problem's ``d``;
``bounds``       no evaluated point leaves the bounds;
``counting``     with an evaluation budget ``B`` the problem scores exactly ``B`` search
                 rows (plus the one final re-scoring of the best, which is reporting)
                 and the run reports ``B``; with an iteration budget every row is counted;
``determinism``  the same seed gives the same history and best point; another seed gives
                 a different best point (a rule that ignores its generator and population
                 and proposes fixed points ends alike for every seed);
``comparison``   the best never gets worse under the run's comparison rule: under
                 ``fitness`` the best-fitness history is non-increasing; under
                 ``feasibility_first`` (Deb's rule) on a problem whose cheaper half is
                 infeasible, the final best is feasible and (violation, fitness) never worsens;
``inf/nan``      half the space scoring ``inf`` or ``NaN`` does not crash the run and a
                 finite best is kept;
``state``        the plugins write nothing of the framework's :class:`SearchState` (no field
                 but ``memory`` assigned, no array written in place: they are read-only).

A strategy is checked the same way, attached to the first registered optimizer that
offers every hook point it needs (``tjo`` when it qualifies).

A problem is built from ``params`` (default: its class's ``example_params`` if it has
them, else its parameter model's defaults) and checked for: valid ``bounds`` per agent
(``shape``/``bounds``), ``Evaluation`` arrays of shape ``(n,)`` (``shape``), equal results
batch-wise and row-wise and on a repeated call (``determinism``), non-negative violations
(``comparison``), a short seeded search on it that counts its evaluations exactly
(``counting``), and a result the store can hold: ``describe()`` a dict of plain values,
``agent_names()`` and the cost components storable (``storable``).

A check that finds nothing to judge is neither passed nor failed: its
:attr:`CheckResult.verdict` is ``"not exercised"`` (a strategy that recorded no stats).
"""

from __future__ import annotations

import traceback
from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping

import numpy as np

from pydantic import BaseModel, ValidationError

from .framework.config import format_validation_error, invalid_default_messages, resolve_experiment
from .framework.errors import ConfigError, MtjoError, StateWriteError
from .framework.models import invalid_defaults
from .framework.loop import Budget, run_search
from .framework.optimizer import FRAMEWORK_HOOKS, missing_module
from .framework.problem import Evaluation, Problem, ProblemParams, below_optimum, bounds_error
from .framework.registry import KINDS, PluginHost, Preset, get_host
from .framework.runs import expand_runs

__all__ = ["CheckResult", "check_plugin", "assert_plugin", "check_optimizer", "check_strategy", "check_problem"]


@dataclass(frozen=True)
class CheckResult:
    """The verdict of one check on one plugin.

    ``passed`` is False for a failure only.  ``exercised`` is False when the check found
    nothing of the plugin's to judge (a strategy that recorded no stats leaves "storable"
    open): neither a pass nor a failure, :attr:`verdict` says so.
    """

    plugin: str
    kind: str
    check: str
    passed: bool
    detail: str
    exercised: bool = True

    @property
    def verdict(self) -> str:
        """``"pass"``, ``"FAIL"`` or ``"not exercised"``."""
        return "FAIL" if not self.passed else "pass" if self.exercised else "not exercised"


class _Fail(AssertionError):
    pass


class _NotExercised(Exception):
    """Raised by a check that found nothing to judge; its message says what was tried."""


def _expect(cond: bool, msg: str) -> None:
    if not cond:
        raise _Fail(msg)


# ------------------------------------------------------------------ recording problems
class _DimParams(ProblemParams):
    dim: int = 6


class _Recorder(Problem):
    """Shifted sphere on asymmetric bounds; keeps every evaluated batch.

    ``poison`` scores the half with ``x0`` below the batch median ``inf`` or ``NaN``;
    ``constrained`` makes ``x0 < 0`` infeasible (violation ``-x0``) and cheaper there,
    so a rule that ignores violations would pick an infeasible best; ``flat`` scores
    every row 1 (the search stalls from its first iteration).
    """

    name = "contract_recorder"
    Params = _DimParams

    def __init__(self, params: _DimParams = _DimParams(), poison: str | None = None,
                 constrained: bool = False, flat: bool = False) -> None:
        super().__init__(params)
        self.lo = np.linspace(-3.0, -1.0, params.dim)
        self.hi = np.linspace(2.0, 7.0, params.dim)
        self.batches: list[np.ndarray] = []
        self.poison = poison
        self.constrained = constrained
        self.flat = flat

    @property
    def rows(self) -> int:
        return sum(b.shape[0] for b in self.batches)

    def bounds(self, agent: int = 0):
        return self.lo.copy(), self.hi.copy()

    def evaluate(self, X, agent: int = 0, team=None):
        X = np.array(X, dtype=float, copy=True)
        self.batches.append(X)
        f = np.sum((X - 0.5) ** 2, axis=X.ndim - 1) if X.ndim == 2 else np.full(len(X), np.inf)
        v = np.zeros_like(f)
        if self.constrained and X.ndim == 2:
            v = np.maximum(0.0, -X[:, 0])
            f = f - 10.0 * (X[:, 0] < 0)
        if self.flat:  # a plateau: the best never improves, so every stall-triggered branch fires
            f = np.ones_like(f)
        if self.poison is not None and X.ndim == 2:
            bad = X[:, 0] < np.median(X[:, 0])
            f = np.where(bad, np.inf if self.poison == "inf" else np.nan, f)
        return Evaluation(f, v, {"sq": f})


# ------------------------------------------------------------------ helpers
def _host(host: PluginHost | None) -> PluginHost:
    return host or get_host()


def _instances(host: PluginHost, optimizer: str, strategies: list[str] | None = None,
               optimizer_params: Mapping[str, Any] | None = None, strategy_params: Mapping[str, Any] | None = None):
    """Optimizer and strategy instances of a registry name, resolved the way an experiment file is."""
    alg: dict[str, Any] = {"label": "x", "optimizer": optimizer}
    if optimizer_params:
        alg["params"] = dict(optimizer_params)
    if strategies is not None:
        alg["strategies"] = [{"name": s, **({"params": dict(strategy_params)} if strategy_params else {})}
                             for s in strategies]
    raw = {"name": "contract", "runs": 1, "seed": 1, "population": 12, "budget": {"iterations": 3},
           "problem": {"name": "sphere", "params": {"dim": 6}}, "algorithms": [alg]}
    spec = expand_runs(resolve_experiment(raw, host=host))[0]
    alg = spec.config.algorithm
    ocls = host.optimizers.get(alg.optimizer).obj
    strats = [host.strategies.get(s).obj(host.strategies.get(s).obj.Params.model_validate(p))
              for s, p in alg.strategies]
    return ocls(ocls.Params.model_validate(alg.params)), strats


def _run(make: Callable[[], tuple[Any, list[Any]]], problem: Problem, budget: Budget, seed: int = 3,
         comparison: str = "fitness"):
    opt, strategies = make()
    return run_search(problem, [opt], [strategies], budget, 12, [np.random.default_rng(seed)],
                      comparison=comparison)


def _blind(ev: Evaluation) -> bool:
    """Whether no comparison rule can rank the rows of ``ev``: every fitness +inf (NaN included) and every
    violation the same."""
    v = np.asarray(ev.violation, dtype=float)
    return bool(len(ev) and np.all(ev.fitness == np.inf) and np.all(v == v[0]))


def _lex_not_worse(hist_v: np.ndarray, hist_f: np.ndarray) -> bool:
    for i in range(1, len(hist_f)):
        if hist_v[i] > hist_v[i - 1] or (hist_v[i] == hist_v[i - 1] and hist_f[i] > hist_f[i - 1]):
            return False
    return True


def _search_checks(make: Callable[[], tuple[Any, list[Any]]]) -> dict[str, Callable[[], str]]:
    """The checks of a search (an optimizer with its strategies) on the recording problem."""

    def shape() -> str:
        p = _Recorder()
        _run(make, p, Budget(iterations=4))
        bad = [b.shape for b in p.batches if b.ndim != 2 or b.shape[1] != p.dimension() or b.shape[0] < 1]
        _expect(not bad, f"evaluated batches must be (n, {p.dimension()}); got {bad[:3]}")
        return f"{len(p.batches)} batches, all (n, {p.dimension()})"

    def bounds() -> str:
        p = _Recorder()
        _run(make, p, Budget(iterations=8))
        allx = np.concatenate(p.batches)
        out = int(np.sum(np.any((allx < p.lo) | (allx > p.hi), axis=1)))
        _expect(out == 0, f"{out} of {len(allx)} evaluated points lie outside the bounds")
        return f"{len(allx)} evaluated points inside the bounds"

    def counting() -> str:
        for budget in (37, 100, 251):
            p = _Recorder()
            out = _run(make, p, Budget(evaluations=budget))
            _expect(p.rows == budget + 1, f"budget {budget} evaluations: the problem scored {p.rows} rows, "
                    f"expected {budget} + 1 (the final re-scoring of the best)")
            _expect(out.agents[0].evaluations == budget,
                    f"budget {budget}: the run reports {out.agents[0].evaluations} evaluations")
            hist = out.agents[0].history
            _expect(hist[-1, 1] == budget and bool(np.all(np.diff(hist[:, 1]) >= 0)),
                    f"budget {budget}: the history's evaluation column must rise to {budget}")
        p = _Recorder()
        out = _run(make, p, Budget(iterations=6))
        hist = out.agents[0].history
        _expect(out.iterations == 6 and hist.shape[0] == 7, f"6 iterations: ran {out.iterations}, "
                f"{hist.shape[0]} history rows (expected 7: the initial population and one per iteration)")
        _expect(out.agents[0].evaluations == p.rows - 1,
                f"6 iterations: the problem scored {p.rows - 1} search rows, the run counts "
                f"{out.agents[0].evaluations}")
        return "evaluation budgets 37, 100, 251 met exactly; every row of an iteration budget counted"

    def determinism() -> str:
        a = _run(make, _Recorder(), Budget(iterations=5), seed=99)
        b = _run(make, _Recorder(), Budget(iterations=5), seed=99)
        c = _run(make, _Recorder(), Budget(iterations=5), seed=100)
        _expect(np.array_equal(a.agents[0].history, b.agents[0].history)
                and np.array_equal(a.agents[0].best_x, b.agents[0].best_x),
                "the same seed gave different results (is there a random call that does not use state.rng?)")
        _expect(not np.array_equal(a.agents[0].best_x, c.agents[0].best_x),
                "seeds 99 and 100 gave the same best point (is the generator ignored?)")
        return "seed 99 twice: identical; seed 100: different"

    def comparison() -> str:
        out = _run(make, _Recorder(), Budget(iterations=8))
        h = out.agents[0].history
        _expect(bool(np.all(np.diff(h[:, 2]) <= 0)), "under 'fitness' the best fitness got worse")
        out = _run(make, _Recorder(constrained=True), Budget(iterations=8), comparison="feasibility_first")
        h = out.agents[0].history
        _expect(out.agents[0].violation == 0.0, f"under 'feasibility_first' the best has violation "
                f"{out.agents[0].violation} although the initial population holds feasible points")
        _expect(_lex_not_worse(h[:, 3], h[:, 2]), "under 'feasibility_first' the best (violation, fitness) got worse")
        return "best never worse under 'fitness' and 'feasibility_first'"

    def inf_nan() -> str:
        for poison in ("inf", "nan"):
            out = _run(make, _Recorder(poison=poison), Budget(iterations=5))
            f = out.agents[0].fitness
            _expect(not np.isnan(f), f"{poison}: a NaN best was kept (NaN must count as +inf)")
            _expect(bool(np.isfinite(f)), f"{poison}: half the space is finite, yet the best is {f}")
        return "half the space inf or NaN: a finite best kept"

    def state() -> str:
        try:
            out = _run(make, _Recorder(), Budget(iterations=8))
        except StateWriteError as e:  # the loop names the plugin, the field and the line
            raise _Fail(str(e)) from None
        return f"{out.iterations} iterations without writing the framework's state"

    return {"shape": shape, "bounds": bounds, "counting": counting, "determinism": determinism,
            "comparison": comparison, "inf/nan": inf_nan, "state": state}


def _run_checks(plugin: str, kind: str, checks: Mapping[str, Callable[[], str]]) -> list[CheckResult]:
    out = []
    for name, fn in checks.items():
        try:
            out.append(CheckResult(plugin, kind, name, True, fn()))
        except _Fail as e:
            out.append(CheckResult(plugin, kind, name, False, str(e)))
        except _NotExercised as e:
            out.append(CheckResult(plugin, kind, name, True, str(e), exercised=False))
        except (KeyboardInterrupt, GeneratorExit):  # Ctrl-C stops check
            raise
        except BaseException as e:  # noqa: BLE001 - a plugin's fault (sys.exit(), its own BaseException) is that check's verdict
            last = traceback.format_exception_only(type(e), e)[-1].strip()
            out.append(CheckResult(plugin, kind, name, False, f"raised {last}"))
    return out


# ------------------------------------------------------------------ public checks
def _checked_params(obj: Any, params: Mapping[str, Any] | None, host: PluginHost) -> None:
    """Refuse (``ConfigError``, one line) ``params`` that ``obj``'s parameter model does not accept;
    a preset's are its optimizer's, over the preset's own."""
    if not params:
        return
    given = dict(params)
    if isinstance(obj, Preset):
        given = {**obj.params, **given}
        obj = host.optimizers.get(obj.optimizer).obj
    model = getattr(obj, "Params", None)
    if isinstance(model, type) and issubclass(model, BaseModel):
        try:
            model.model_validate(given)
        except ValidationError as e:
            raise ConfigError(format_validation_error("params", "", e, model)) from None


def check_optimizer(name: str, host: PluginHost | None = None,
                    params: Mapping[str, Any] | None = None) -> list[CheckResult]:
    """Run the search checks on the registered optimizer or preset ``name``, built with ``params``
    (default: its defaults)."""
    host = _host(host)
    obj = host.optimizers.get(name).obj  # unknown name: PluginError listing the valid ones
    kind = "preset" if isinstance(obj, Preset) else "optimizer"
    absent = missing_module(host.optimizers.get(obj.optimizer).obj if isinstance(obj, Preset) else obj)
    if absent is not None:  # every check would fail on the import alone
        return [CheckResult(name, kind, "dependencies", False, f"needs the Python package {absent}")]
    _checked_params(obj, params, host)
    return _run_checks(name, kind, _search_checks(lambda: _instances(host, name, optimizer_params=params)))


def check_strategy(name: str, host: PluginHost | None = None, optimizer: str | None = None,
                   params: Mapping[str, Any] | None = None) -> list[CheckResult]:
    """Run the search checks on strategy ``name``, built with ``params`` (default: its defaults), attached to
    ``optimizer`` (default: ``tjo`` if it offers the strategy's hook points, else the first optimizer that does)."""
    host = _host(host)
    scls = host.strategies.get(name).obj
    _checked_params(scls, params, host)
    if optimizer is None:
        fits = [e.name for e in host.optimizers.entries() if not isinstance(e.obj, Preset)
                and set(scls.requires) <= set(e.obj.hook_points) | set(FRAMEWORK_HOOKS)]
        if not fits:
            return [CheckResult(name, "strategy", "host optimizer", False,
                                f"no registered optimizer offers the hook points {sorted(scls.requires)}")]
        optimizer = "tjo" if "tjo" in fits else fits[0]
    make = lambda: _instances(host, optimizer, [name], strategy_params=params)  # noqa: E731
    checks = _search_checks(make)

    def storable() -> str:
        from .framework.values import UnstorableValue, plain

        seen: set[str] = set()
        for problem, iterations in ((_Recorder(), 8), (_Recorder(flat=True), 30)):  # a plateau: stalls fire
            out = _run(make, problem, Budget(iterations=iterations))
            stats = out.agents[0].strategy_stats.get(name, {})
            try:
                plain(stats, f"strategy {name!r} stats")
            except UnstorableValue as e:
                raise _Fail(f"{e} (every run would fail when it is stored)") from None
            seen |= set(stats)
        if not seen:
            raise _NotExercised("no stats recorded in 8 iterations on a sphere and 30 on a plateau: "
                                "nothing to store was checked")
        return f"stats {sorted(seen)[:6]} storable"

    checks["storable"] = storable
    results = _run_checks(name, "strategy", checks)
    return [replace(r, detail=f"{r.detail} (on {optimizer})") for r in results]


def check_problem(name: str, params: Mapping[str, Any] | None = None,
                  host: PluginHost | None = None) -> list[CheckResult]:
    """Check problem ``name`` built from ``params`` (default: its ``example_params``, else its defaults)."""
    host = _host(host)
    cls = host.problems.get(name).obj
    raw = dict(params if params is not None else getattr(cls, "example_params", {}) or {})
    bad = invalid_default_messages(cls.Params, raw, "with --params")
    if bad:  # the plugin's fault, not the params': a verdict, like any other
        return [CheckResult(name, "problem", "construction", False, f"{name} cannot be built from params {raw!r}: "
                            + "; ".join(f"{key}: {why}" for key, why in bad))]
    try:
        problem = cls.from_params(cls.resolve_params(raw))
    except MtjoError:
        raise
    except ValidationError as e:  # the params given are wrong, not the plugin
        raise ConfigError(format_validation_error("params", "", e, cls.Params)) from None
    except Exception as e:
        last = traceback.format_exception_only(type(e), e)[-1].strip()
        return [CheckResult(name, "problem", "construction", False,
                            f"{name} could not be built from params {raw!r}: {last}; pass params that build it")]
    rng = np.random.default_rng(12345)
    agents = range(problem.n_agents)

    def sample(agent: int, n: int) -> np.ndarray:
        lo, hi = problem.bounds(agent)
        return lo + rng.random((n, lo.shape[0])) * (hi - lo)

    def team() -> list[np.ndarray] | None:
        return [sample(j, 1)[0] for j in agents] if problem.n_agents > 1 else None

    def bounds() -> str:
        dims = []
        for a in agents:
            bad = bounds_error(problem, a)
            _expect(bad is None, str(bad))
            lo = np.asarray(problem.bounds(a)[0])
            _expect(problem.dimension(a) == lo.size, f"agent {a}: dimension() = {problem.dimension(a)} "
                    f"but the bounds have {lo.size} entries")
            dims.append(lo.size)
        return f"{problem.n_agents} agent(s), dimensions {dims}"

    def shape() -> str:
        for a in agents:
            for n in (1, 7):
                ev = problem.evaluate(sample(a, n), a, team())
                _expect(isinstance(ev, Evaluation), f"evaluate must return an Evaluation, got {type(ev).__name__}")
                _expect(len(ev) == n, f"agent {a}: {n} rows in, {len(ev)} values out")
        return "Evaluation of shape (n,) for n = 1 and 7"

    def determinism() -> str:
        for a in agents:
            X, tm = sample(a, 9), team()
            one = problem.evaluate(X, a, tm)
            again = problem.evaluate(X.copy(), a, tm)
            rows = Evaluation.concat([problem.evaluate(X[i:i + 1], a, tm) for i in range(len(X))])
            _expect(np.array_equal(one.fitness, again.fitness) and np.array_equal(one.violation, again.violation),
                    f"agent {a}: the same rows scored twice gave different values")
            _expect(np.allclose(one.fitness, rows.fitness, rtol=1e-12, atol=0, equal_nan=True)
                    and np.allclose(one.violation, rows.violation, rtol=1e-12, atol=0, equal_nan=True),
                    f"agent {a}: scoring rows one at a time differs from scoring the batch (vectorization bug?)")
        return "repeatable; batch and row-by-row agree"

    def comparison() -> str:
        unscorable = 0
        for a in agents:
            ev = problem.evaluate(sample(a, 50), a, team())
            _expect(bool(np.all(ev.violation >= 0)), f"agent {a}: negative violations; 0 means feasible")
            _expect(not np.any(ev.fitness == -np.inf), f"agent {a}: a fitness of -inf (it would win every comparison); "
                                                       "bound the objective below")
            unscorable += int(np.sum(ev.fitness == np.inf))
            # Evaluation reads NaN as +inf: a random sample may well hold unscorable rows (said as a count), but
            # rows that every rule ties (fitness +inf and one violation for all) leave a search blind, most likely
            # a bug (NaN everywhere); a death penalty with distinct violations is ranked by them, and an
            # initial_population() of scorable points gives a search its start
            if _blind(ev):
                start = problem.initial_population(50, a, np.random.default_rng(5))
                _expect(start is not None and not _blind(problem.evaluate(np.asarray(start, dtype=float), a, team())),
                        f"agent {a}: every one of 50 random rows is unscorable (+inf, or NaN, which counts as +inf) "
                        "with the same violation: no comparison rule can rank them, so every search would start "
                        "blind; return a finite value (a penalty) or violations that tell the rows apart, or give "
                        "initial_population() points that can be scored")
        return (f"violations >= 0, no -inf fitness; {unscorable} of {50 * len(agents)} random rows unscorable "
                "(+inf, NaN included)")

    def counting() -> str:
        opt, _ = _instances(host, "random_search")
        seen = [0]
        original = problem.evaluate

        def counted(X, agent=0, team=None):
            seen[0] += np.shape(X)[0]
            return original(X, agent, team)

        problem.evaluate = counted  # type: ignore[method-assign]
        try:
            budget = 60
            out = run_search(problem, [opt] * problem.n_agents, [[] for _ in agents], Budget(evaluations=budget),
                             10, [np.random.default_rng(7 + a) for a in agents])
        finally:
            del problem.evaluate
        reported = sum(ag.evaluations for ag in out.agents)
        _expect(all(ag.evaluations == budget for ag in out.agents),
                f"a {budget}-evaluation random search reported {[ag.evaluations for ag in out.agents]}")
        _expect(seen[0] >= reported, f"the problem scored {seen[0]} rows, fewer than the {reported} counted")
        return f"a {budget}-evaluation search per agent counted exactly"

    def storable() -> str:
        from .framework.runs import storable as stored_form
        from .framework.values import UnstorableValue

        opt, _ = _instances(host, "random_search")
        out = run_search(problem, [opt] * problem.n_agents, [[] for _ in agents], Budget(iterations=2), 6,
                         [np.random.default_rng(11 + a) for a in agents])
        try:
            _, summary = stored_form(name, problem, out)
        except UnstorableValue as e:
            raise _Fail(f"{e} (every run would fail when it is stored)") from None
        return f"describe(), agent_names() and components storable (summary keys {sorted(summary)[:6]})"

    def optimum() -> str:
        known = [(a, problem.optimum(a)) for a in agents]
        known = [(a, float(f)) for a, f in known if f is not None]
        if not known:
            return "no known optimum (optimum() is None): nothing to check"
        opt, _ = _instances(host, "pso")
        tjo, _ = _instances(host, "tjo")
        found = []
        for a, f_opt in known:
            _expect(np.isfinite(f_opt), f"agent {a}: optimum() = {f_opt}; a known optimum is a finite value")
            X = sample(a, 200)
            ev = problem.evaluate(X, a, team())
            values = list(ev.fitness[ev.violation == 0])
            if problem.n_agents == 1:
                # a short search gets closer than a sample; under the feasibility-first rule, so that on a
                # problem whose fitness leaves the violation out it seeks feasible points (under the fitness
                # rule it would end infeasible there and find nothing to compare); the trace holds the best
                # feasible value of every point it evaluated, the final best or not.  Two searches of different
                # kinds from two seeds each: one short search alone often stalls on a constrained problem
                for search, seed in ((opt, 3), (opt, 4), (tjo, 3), (tjo, 4)):
                    out = run_search(problem, [search], [[]], Budget(evaluations=1000), 20,
                                     [np.random.default_rng(seed)], comparison="feasibility_first")
                    best = out.agents[0]
                    if best.violation == 0:
                        values.append(best.fitness)
                    if best.trace is not None and len(best.trace):
                        values.append(float(best.trace[-1, 1]))
            low = min(values, default=np.inf)
            _expect(not below_optimum(low, f_opt),
                    f"agent {a}: optimum() = {f_opt:g}, but a feasible point scores {low:g}, below it; optimum() "
                    "must be the smallest feasible value (show's best - f_opt and the fixed-target report rely on it)")
            found.append(f"{f_opt:g}")
        return f"no feasible point found below optimum() ({', '.join(found)})"

    return _run_checks(name, "problem", {"bounds": bounds, "shape": shape, "determinism": determinism,
                                         "comparison": comparison, "counting": counting, "storable": storable,
                                         "optimum": optimum})


def check_plugin(name: str, host: PluginHost | None = None,
                 params: Mapping[str, Any] | None = None) -> list[CheckResult]:
    """Every check that applies to the plugin(s) called ``name`` (optimizer, preset, strategy, problem),
    built with ``params`` (default: an optimizer's or strategy's defaults, a problem's ``example_params``).

    Reporters have no contract checks here; a name that is only a reporter gives an empty list.
    ``params`` that the plugin's parameter model refuses raise :class:`ConfigError` (one line).
    """
    host = _host(host)
    found = [k for k in KINDS if name in host.registry(k)]
    if not found:
        from .framework.describe import find_entries

        find_entries(name, host)  # raises PluginError listing the registered names
    if params and not set(found) - {"reporter"}:
        raise ConfigError(f"params: {name!r} is a reporter; reporters have no contract checks, so there are no "
                          "params to check: drop them")
    out: list[CheckResult] = []
    for kind in found:  # a default that breaks its own declaration fails the first run that uses it
        model = getattr(host.registry(kind).get(name).obj, "Params", None)
        if isinstance(model, type) and issubclass(model, BaseModel):
            bad = invalid_defaults(model)
            out.append(CheckResult(name, kind, "defaults", not bad, "; ".join(
                f"{n} = {v!r}: {why}" for n, v, why in bad) or "every parameter default passes its own declaration"))
    if "optimizer" in found:
        out += check_optimizer(name, host, params)
    if "strategy" in found:
        out += check_strategy(name, host, params=params)
    if "problem" in found:
        out += check_problem(name, params, host)
    return out


def assert_plugin(name: str, host: PluginHost | None = None, params: Mapping[str, Any] | None = None) -> None:
    """Raise ``AssertionError`` naming every failed check of :func:`check_plugin`."""
    results = check_plugin(name, host, params)
    if not results:
        raise AssertionError(f"{name!r} has no contract checks (reporters are not checked)")
    failed = [r for r in results if not r.passed]  # a check not exercised is no failure
    if failed:
        raise AssertionError(f"{name}: {len(failed)} of {len(results)} contract checks failed:\n" +
                             "\n".join(f"  {r.kind} {r.check}: {r.detail}" for r in failed))
