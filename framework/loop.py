"""The one run loop.

:class:`Search` is one independent run: :meth:`Search.setup` samples and evaluates
every agent's population, each :meth:`Search.step` is one iteration of every agent in
turn, :meth:`Search.result` re-scores the bests.  :func:`run_search` drives it until
the budget is spent.  Optimizers and strategies reach the framework only through
their agent's :class:`Context`.

Budget semantics (documented in ``docs/config.md``):

* ``iterations`` counts iterations after initialisation, per agent;
* ``evaluations`` counts every row ever evaluated, initial population, extra points
  of an optimizer (HHO's dives) and strategy candidates included, **per agent**;
  it is never exceeded: a batch that would cross it is cut, the rows beyond it get
  ``+inf`` and are marked unevaluated, and the run stops after that iteration.
* The final re-scoring of the best set (each agent's best against the final team)
  is reporting, not search, and is not charged.
"""

from __future__ import annotations

import re
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import blame
from .errors import StateWriteError
from .optimizer import Evaluated, Optimizer, SearchState, Strategy, framework_set
from .problem import Evaluation, Problem, bounds_error
from .runconfig import (
    COMPARISONS, BoundHandling, Budget, Comparator, ComparisonRule, EpsilonLevel, EpsilonSchedule, comparator_of,
)

__all__ = [
    "Budget", "Context", "RunOutcome", "AgentOutcome", "Search", "run_search", "better", "ranking",
    "EpsilonLevel", "EpsilonSchedule", "COMPARISON_RULES",
]

#: the comparison rules an experiment may name (``comparison = ...``)
COMPARISON_RULES = COMPARISONS


def better(
    f_new: np.ndarray, v_new: np.ndarray, f_old: np.ndarray, v_old: np.ndarray, rule: Comparator | str
) -> np.ndarray:
    """Row-wise "new is strictly better than old" under ``rule``: a :class:`ComparisonRule`
    (or its name) or an :class:`EpsilonLevel`."""
    return comparator_of(rule).better(f_new, v_new, f_old, v_old)


def ranking(fitness: np.ndarray, violation: np.ndarray, rule: Comparator | str) -> np.ndarray:
    """Row indices, best first, under ``rule`` (stable; ``inf`` sorts last)."""
    return comparator_of(rule).ranking(fitness, violation)


class Context:
    """The framework as one agent's optimizer and strategies see it.

    Parameters (keywords only)
    --------------------------
    problem : the problem being solved
    agent : index of this agent (population) in the team
    state : this agent's :class:`SearchState`; the context reads its bounds and its
        comparison in force, and keeps its ``evaluations`` counter current
    team : the current best position of every agent (shared with the other contexts;
        a candidate is scored against it on multi-agent problems)
    max_evaluations : this agent's evaluation budget (None: unlimited)
    bound_handling : ``"clip"``, ``"reflect"`` or ``"random"``
    strategies : the agent's strategies, in the order their hooks are called
    rng : the agent's generator (default: ``state.rng``)

    Attributes a plugin may read: ``problem``, ``agent``, ``state``, ``team``,
    ``comparison`` (the comparison in force, ``state.comparison``: the run's
    :class:`ComparisonRule`, or under ``"epsilon"`` the current :class:`EpsilonLevel`),
    ``bound_handling``, ``lower``, ``upper``, ``rng``,
    ``evaluations`` (rows evaluated so far), ``remaining`` (None when unlimited),
    ``exhausted`` (a batch was cut by the budget).
    """

    def __init__(
        self,
        *,
        problem: Problem,
        agent: int,
        state: SearchState,
        team: list[np.ndarray],
        max_evaluations: int | None = None,
        bound_handling: BoundHandling = "clip",
        strategies: Sequence[Strategy] = (),
        rng: np.random.Generator | None = None,
    ) -> None:
        self.problem = problem
        self.agent = agent
        self.state = state
        self.team = team
        self.max_evaluations = max_evaluations
        self.bound_handling: BoundHandling = bound_handling
        self.strategies = list(strategies)
        self.rng = state.rng if rng is None else rng
        self.evaluations = 0
        self.exhausted = False
        self.lower, self.upper = state.lower, state.upper
        #: (evaluation number, value) at every strict improvement of the best feasible
        #: value evaluated so far; kept for problems with a known optimum (``None`` else)
        self.trace: list[tuple[int, float]] | None = [] if problem.optimum(agent) is not None else None
        self._trace_best = np.inf
        #: the point of the trace's last value (the best feasible point evaluated so far)
        self.trace_x: np.ndarray | None = None
        #: (positions, fitness, violation) of every batch evaluated since the optimizer's step began:
        #: an Evaluated the step returns must consist of these rows (:func:`_genuine`)
        self._issued: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    @property
    def comparison(self) -> Comparator:
        """The comparison in force (``state.comparison``)."""
        return self.state.comparison

    # -- budget and evaluation ----------------------------------------
    @property
    def remaining(self) -> int | None:
        if self.max_evaluations is None:
            return None
        return max(self.max_evaluations - self.evaluations, 0)

    def repair(self, X: np.ndarray) -> np.ndarray:
        """Bring rows back inside the bounds (Eq. 15: clipping by default)."""
        X = np.asarray(X, dtype=float)
        lo, hi = self.lower, self.upper
        if self.bound_handling == "clip":
            return np.clip(X, lo, hi)
        out = (X < lo) | (X > hi)
        if self.bound_handling == "reflect":
            if not out.any():  # the modulo would move a point inside the bounds by an ulp
                return X
            span = hi - lo
            Y = np.mod(X - lo, 2 * span)
            Y = np.where(Y > span, 2 * span - Y, Y)
            return np.where(out, lo + Y, X)
        if not out.any():
            return X
        fresh = lo + self.rng.random(X.shape) * (hi - lo)
        return np.where(out, fresh, X)

    def evaluate(self, X: np.ndarray) -> Evaluated:
        """Repair and evaluate ``X`` (n, d), counting every evaluated row.

        Rows beyond the remaining evaluation budget are not evaluated: they get
        ``+inf`` fitness and violation and ``evaluated=False``.  ``X`` must be finite and
        have ``d`` columns (a single row may be a vector); otherwise the error names the
        plugin code that passed it.
        """
        return self._evaluate(_candidates(X, self.lower.shape[0]))

    def _evaluate(self, X: np.ndarray) -> Evaluated:
        """:meth:`evaluate` of an (n, d) array already checked (the loop's own, from ``_checked``)."""
        X = self.repair(X)
        if not X.flags.writeable:  # the read-only state itself (nothing was repaired): a problem may write its input
            X = X.copy()
        n = X.shape[0]
        allowed = n if self.remaining is None else min(n, self.remaining)
        evaluated = np.zeros(n, dtype=bool)
        evaluated[:allowed] = True
        if allowed > 0:
            team = self.team if self.problem.n_agents > 1 else None
            ev = _problem_output(self.problem, _scored(self.problem, X[:allowed], self.agent, team),
                                 allowed)
            if self.trace is not None:
                self._record(X[:allowed], ev)
            self._issued.append((X[:allowed].copy(), ev.fitness.copy(), ev.violation.copy()))
            self.evaluations += allowed
        else:
            ev = Evaluation(np.empty(0), np.empty(0), {})
        if allowed < n:
            self.exhausted = True
            pad = n - allowed
            ev = Evaluation(
                np.concatenate([ev.fitness, np.full(pad, np.inf)]),
                np.concatenate([ev.violation, np.full(pad, np.inf)]),
                {k: np.concatenate([c, np.full(pad, np.nan)]) for k, c in ev.components.items()},
            )
        _set(self.state, "evaluations", self.evaluations)
        return Evaluated(X, ev, evaluated)

    def _record(self, X: np.ndarray, ev: Evaluation) -> None:
        """Append the batch's improvements of the best feasible value to :attr:`trace`
        (and keep the point of the last one in :attr:`trace_x`)."""
        f = np.where(ev.violation == 0, ev.fitness, np.inf)
        running = np.minimum.accumulate(np.minimum(f, self._trace_best))
        before = np.concatenate([[self._trace_best], running[:-1]])
        improved = np.flatnonzero(running < before)
        for i in improved:
            self.trace.append((self.evaluations + int(i) + 1, float(running[i])))
        if improved.size:
            self.trace_x = np.array(X[improved[-1]], dtype=float)
        self._trace_best = float(running[-1])

    def better(self, f_new, v_new, f_old, v_old) -> np.ndarray:
        """Row-wise "new is strictly better than old" under the comparison in force."""
        return self.comparison.better(f_new, v_new, f_old, v_old)

    def ranking(self, fitness: np.ndarray, violation: np.ndarray) -> np.ndarray:
        """Row indices, best first, under the comparison in force."""
        return self.comparison.ranking(fitness, violation)

    # -- problem structure for strategies ------------------------------
    def block_info(self):
        return self.problem.block_info(self.agent)

    def block_risks(self, X: np.ndarray):
        team = self.team if self.problem.n_agents > 1 else None
        return self.problem.block_risks(np.atleast_2d(X), agent=self.agent, team=team)

    # -- hook point "guidance" -----------------------------------------
    def guidance_centre(self, centre: np.ndarray) -> np.ndarray:
        return self._through_strategies("guidance_centre", centre, "return the new centre instead")

    def guidance_points(self, guides: np.ndarray) -> np.ndarray:
        return self._through_strategies("guidance_points", guides, "return the new guides instead")

    def _through_strategies(self, hook: str, value: np.ndarray, fix: str) -> np.ndarray:
        """``value`` passed through every strategy's ``hook``; each output is checked and blamed on its strategy."""
        for s in self.strategies:
            out = _call_plugin("strategy", s, hook, self.state.t, fix, self.state, self, value)
            value = _hook_output(s, hook, out, np.shape(value))
        return value

    # -- replacing individuals -----------------------------------------
    def accept(self, index: np.ndarray, cand: Evaluated, *, force: bool = False) -> np.ndarray:
        """Offer ``cand`` rows to replace population rows ``index``.

        A row is replaced when it is strictly better under the run's comparison
        rule (or always, with ``force``, if it was evaluated).  Personal and global
        bests are refreshed.  Returns the boolean mask of accepted rows.  Every evaluated
        row of ``cand`` must be one this context's ``evaluate`` gave in the current
        iteration, or a population or personal-best row with its own values.
        """
        _genuine("ctx.accept()", cand, self._issued, self.state.t, self.state)
        return self._accept(index, cand, force=force)

    def _accept(self, index: np.ndarray, cand: Evaluated, *, force: bool = False) -> np.ndarray:
        """:meth:`accept` of a candidate the loop has checked already."""
        st = self.state
        index = np.asarray(index, dtype=int)
        if force:
            take = cand.evaluated.copy()
        else:
            take = cand.evaluated & self.better(
                cand.fitness, cand.violation, st.fitness[index], st.violation[index]
            )
        if take.any():
            rows = index[take]
            st.X.base[rows] = cand.X[take]  # .base: the framework's writable array behind the read-only view
            st.fitness.base[rows] = cand.fitness[take]
            st.violation.base[rows] = cand.violation[take]
            _refresh_bests(st, rows, self.comparison)
        return take

    def restart(self, index: np.ndarray, cand: Evaluated) -> np.ndarray:
        """Replace population rows ``index`` by ``cand`` and forget their personal bests.

        Every evaluated row of ``cand`` replaces its row unconditionally and becomes
        that row's personal best (``pbest_X, pbest_f, pbest_v``; ``ind_stall`` starts
        over), so optimizers that move relative to personal bests (TJO's guidance,
        PSO's cognitive term) continue from the new rows.  The global best is never
        forgotten: it changes only if a new row beats it.  Rows the budget cut
        (``evaluated`` False) are left as they were.  Returns the mask of replaced rows.
        The rows are checked as :meth:`accept` checks them.
        """
        _genuine("ctx.restart()", cand, self._issued, self.state.t, self.state)
        return self._restart(index, cand)

    def _restart(self, index: np.ndarray, cand: Evaluated) -> np.ndarray:
        """:meth:`restart` of a candidate already checked (or built by a test of the mechanics)."""
        st = self.state
        index = np.asarray(index, dtype=int)
        take = np.asarray(cand.evaluated, dtype=bool).copy()
        if take.any():
            rows = index[take]
            st.X.base[rows] = cand.X[take]
            st.fitness.base[rows] = cand.fitness[take]
            st.violation.base[rows] = cand.violation[take]
            _refresh_bests(st, rows, self.comparison, force=True)
        return take


def _refresh_bests(st: SearchState, rows: np.ndarray, rule: Comparator | str, force: bool = False) -> None:
    """Personal bests of ``rows`` (all of them with ``force``), then the global best."""
    rule = comparator_of(rule)
    imp = (np.ones(rows.shape, dtype=bool) if force else
           rule.better(st.fitness[rows], st.violation[rows], st.pbest_f[rows], st.pbest_v[rows]))
    r = rows[imp]
    st.pbest_X.base[r] = st.X[r]  # .base: the writable arrays behind the read-only views plugins see
    st.pbest_f.base[r] = st.fitness[r]
    st.pbest_v.base[r] = st.violation[r]
    st.ind_stall.base[r] = -1  # reset; incremented to 0 at the end of the iteration
    if r.size:
        j = r[rule.ranking(st.pbest_f[r], st.pbest_v[r])[0]]
        if rule.better(st.pbest_f[j], st.pbest_v[j], st.best_f, st.best_v):
            best_x = st.pbest_X[j].copy()  # replaced, never written: a plugin's old reference keeps its value
            best_x.setflags(write=False)
            _set(st, "best_x", best_x)
            _set(st, "best_f", float(st.pbest_f[j]))
            _set(st, "best_v", float(st.pbest_v[j]))


@dataclass(kw_only=True)
class AgentOutcome:
    """One agent's result: its best, re-scored against the final team."""

    best_x: np.ndarray
    fitness: float
    violation: float
    components: dict[str, float]
    evaluations: int
    #: rows of (iteration, evaluations used, best fitness, best violation)
    history: np.ndarray
    strategy_stats: dict[str, dict[str, float]] = field(default_factory=dict)
    #: rows of (evaluation number, best feasible value so far) at every improvement, for
    #: problems with a known optimum (``None`` else); see :attr:`Context.trace`
    trace: np.ndarray | None = None
    #: the point of the trace's last value (the best feasible point evaluated), with it
    trace_x: np.ndarray | None = None


@dataclass(kw_only=True)
class RunOutcome:
    """What one run found, per agent, and how long it took."""

    agents: list[AgentOutcome]
    iterations: int
    wall_time: float
    summary: dict[str, Any]

    @property
    def total_fitness(self) -> float:
        return float(sum(a.fitness for a in self.agents))

    @property
    def evaluations(self) -> int:
        return int(sum(a.evaluations for a in self.agents))


#: a plain attribute write that skips SearchState's guard: the framework's own writes of its fields
_set = object.__setattr__
_OPTIMIZER_FIX = "return new positions from step() instead and keep private state in state.memory"
_STRATEGY_FIX = "change rows through ctx.accept() or ctx.restart() instead and keep private state on the strategy"
_ARRAY_FIELD = re.compile(r"\.(X|fitness|violation|pbest_X|pbest_f|pbest_v|ind_stall|best_x|lower|upper)\b")
_FRAMEWORK_DIR = str(Path(__file__).resolve().parent)
_NUMPY_DIR = str(Path(np.__file__).resolve().parent)


def _call_plugin(kind: str, plugin: Optimizer | Strategy, hook: str, t: int | None, fix: str, *args: Any) -> Any:
    """``plugin.hook(*args)``; a write to the framework's state inside it is re-raised naming the
    plugin, the hook and the iteration ``t`` (:func:`_blame`; the names are built only then)."""
    try:
        return getattr(plugin, hook)(*args)
    except (ValueError, StateWriteError) as e:
        _blame(e, f"{kind} {plugin.name!r}", f"{hook}()" + (f" (iteration {t})" if t is not None else ""), fix)
        raise


def _blame(e: Exception, who: str, where: str, fix: str) -> None:
    """Raise :class:`StateWriteError` naming plugin ``who`` if ``e`` is a write to the framework's
    state (a field assigned, or a read-only array written in place); else return (``e`` is not
    such a write, or an inner plugin call already named its plugin)."""
    if getattr(e, "blamed", False):
        return
    if isinstance(e, StateWriteError):
        what = f"assigned {e.args[0].split(' ')[0]}"  # "state.best_f belongs to the framework"
    elif str(e).endswith("is read-only"):  # numpy's words for a write to a read-only array
        what = "wrote in place to a read-only array"
    else:
        return
    frames = traceback.extract_tb(e.__traceback__)  # the plugin's own line, else the last outside framework and numpy
    frame = blame.plugin_frame(frames) or next(
        (f for f in reversed(frames) if not f.filename.startswith((_FRAMEWORK_DIR, _NUMPY_DIR))), None)
    at = f" at {Path(frame.filename).name}:{frame.lineno}" if frame is not None else ""
    if not isinstance(e, StateWriteError):
        field = _ARRAY_FIELD.search(frame.line or "") if frame is not None else None
        what = f"wrote to state.{field.group(1)} in place" if field else f"{what} (the state's arrays are read-only)"
    err = StateWriteError(f"{who} {what} in {where}{at}; the state belongs to the framework: {fix}")
    err.blamed = True
    raise err from e


def _caller() -> str:
    """Where the plugin that called into the context is: its function, file and line."""
    here = __file__
    for frame in reversed(traceback.extract_stack()[:-1]):
        if frame.filename != here:
            return f"{frame.name} in {Path(frame.filename).name}:{frame.lineno}"
    return "unknown caller"


def _candidates(X: Any, d: int) -> np.ndarray:
    """``X`` as an (n, d) array of finite numbers (one row may be given as a vector), else an
    error naming the shape wanted and the plugin code that passed it."""
    try:
        A = np.atleast_2d(np.asarray(X, dtype=float))
    except (TypeError, ValueError) as e:
        raise TypeError(f"ctx.evaluate: X is {type(X).__name__}, not an array of shape (n, {d}) ({e}); "
                        f"called from {_caller()}") from None
    if A.ndim != 2 or A.shape[1] != d:
        raise ValueError(f"ctx.evaluate: X has shape {np.shape(X)}; this agent's candidates are rows of {d} "
                         f"decision variables: give an array of shape (n, {d}); called from {_caller()}")
    _refuse_nonfinite(A, "ctx.evaluate: X has {kind} entries", lambda: f"candidates must be finite; called from {_caller()}")
    return A


def _refuse_nonfinite(A: np.ndarray, what: str, then: str | Callable[[], str]) -> None:
    """Raise ValueError if (n, d) ``A`` has NaN or infinite entries: ``what`` (with ``{kind}``),
    the rows affected, ``then`` (a callable is called only then: finding the caller is slow)."""
    bad = ~np.isfinite(A)
    if not bad.any():
        return
    rows = np.flatnonzero(bad.any(axis=1))
    kind = "NaN" if np.isnan(A).any() else "infinite"
    raise ValueError(f"{what.format(kind=kind)} in {rows.size} of {A.shape[0]} rows (first: row "
                     f"{int(rows[0])}); {then() if callable(then) else then}")


#: numpy dtype kinds a plugin's array must not have (they convert to floats without an error)
_NOT_NUMBERS = {"b": "booleans", "U": "strings", "S": "bytes", "c": "complex numbers"}


def _returned_array(call: str, out: Any, shape: tuple[int, ...], must: str, why: str) -> np.ndarray:
    """What plugin ``call`` returned, as a float array of ``shape``, else an error naming the
    call: ``must`` says what it must return instead of None, ``why`` why the shape is that."""
    if out is None:
        raise TypeError(f"{call} returned None; it must return {must}")
    try:
        raw = out if isinstance(out, np.ndarray) else np.asarray(out)
        kind = raw.dtype.kind
        if kind == "O":  # objects: what they hold decides (bools, strings, complex numbers)
            kinds = {np.asarray(v).dtype.kind for v in raw.ravel()[:1000]}
            kind = next((k for k in kinds if k in _NOT_NUMBERS), "O")
        A = None if kind in _NOT_NUMBERS else raw.astype(float, copy=False)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{call} returned {type(out).__name__}, not an array of shape {shape} ({e})") from None
    if A is None:  # numpy would read "0.5" as 0.5, True as 1 and drop an imaginary part
        raise TypeError(f"{call} returned {_NOT_NUMBERS[kind]}, not real numbers; it must return {must} of floats")
    if A.shape != shape:
        raise ValueError(f"{call} returned shape {A.shape}, expected {shape} ({why})")
    return A


def _scored(problem: Problem, X: np.ndarray, agent: int, team: Any) -> Any:
    """``problem.evaluate(X, agent, team)``; an :class:`Evaluation` that ``evaluate`` built wrongly
    (mismatched shapes, say) is blamed on the problem by name.  The problem's own errors keep
    their words (a failed run's line names the problem and the plugin's line already)."""
    try:
        return problem.evaluate(X, agent=agent, team=team)
    except (ValueError, TypeError) as e:
        if len(e.args) == 1 and isinstance(e.args[0], str) and e.args[0].startswith("Evaluation"):
            e.args = (f"problem {problem.name!r}: evaluate(): {e.args[0]}",)
        raise


def _problem_output(problem: Problem, ev: Any, n: int) -> Evaluation:
    """What ``problem.evaluate`` returned for ``n`` rows if it is an :class:`Evaluation` of ``n``
    rows with no fitness of ``-inf`` and violations >= 0 (NaN already counts as ``+inf``), else an
    error naming the problem."""
    if not isinstance(ev, Evaluation):
        raise TypeError(f"problem {problem.name!r}: evaluate() returned {type(ev).__name__}; it must return "
                        f"an Evaluation(fitness, violation, components) of {n} rows")
    if len(ev) != n:
        raise ValueError(f"problem {problem.name!r} returned {len(ev)} rows for {n} candidates")
    unbounded = ev.fitness == -np.inf
    if unbounded.any():  # no comparison, rank or mean can hold it honestly: -inf would win every one
        rows = np.flatnonzero(unbounded)
        raise ValueError(f"problem {problem.name!r}: evaluate() returned a fitness of -inf in {rows.size} of {n} "
                         f"rows (first: row {int(rows[0])}); a fitness to minimise is finite, or +inf for a row "
                         "that cannot be scored: return a finite value (bound the objective below)")
    negative = ev.violation < 0
    if negative.any():
        rows = np.flatnonzero(negative)
        raise ValueError(f"problem {problem.name!r}: evaluate() returned negative violations in {rows.size} of {n} "
                         f"rows (first: row {int(rows[0])}, {ev.violation[rows[0]]:g}); a violation is >= 0, "
                         "0 meaning feasible: return max(0, g) summed over the constraints g <= 0")
    return ev


def _hook_output(s: Strategy, hook: str, out: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A strategy's guidance output if it has the shape it was given and is finite, else an
    error naming the strategy (not the optimizer that asked for the guidance)."""
    where = f"strategy {s.name!r}: {hook}()"
    A = _returned_array(where, out, shape, f"an array of shape {shape}", "the shape it was given")
    if not np.isfinite(A).all():  # a centre is one point, not rows: said without row counts
        kind = "NaN" if np.isnan(A).any() else "infinite"
        raise ValueError(f"{where} returned {kind} values; the run is failed rather than searched with them")
    return A


def _checked(opt: Optimizer, X: Any, st: SearchState, t: int) -> np.ndarray:
    """``X`` if it is an (n, d) array of finite positions, else an error naming the optimizer."""
    where = f"optimizer {opt.name!r} (iteration {t})"
    A = _returned_array(f"{where}: step()", X, st.X.shape,
                        f"the new positions, an array of shape {st.X.shape}, or an Evaluated",
                        "one row per individual, one column per decision variable")
    _refuse_nonfinite(A, f"{where}: step() returned {{kind}} positions", "the run is failed rather than stored with them")
    return A


#: iterations in a row an agent may evaluate nothing under an evaluation-only budget (then the run fails)
IDLE_LIMIT = 1000


def _rows_in(R: np.ndarray, K: np.ndarray, key: int = 0) -> np.ndarray:
    """Per row of ``R``: whether ``K`` holds a row equal to it, entry by entry.

    Rows are first matched on column ``key`` alone (a sort and a binary search; no arithmetic
    on the values, which could round equal rows differently), then confirmed entry by entry,
    instead of comparing every pair of rows."""
    found = np.zeros(len(R), dtype=bool)
    if not len(K):
        return found
    order = np.argsort(K[:, key], kind="stable")
    sk = K[order, key]
    lo = np.searchsorted(sk, R[:, key], side="left")
    hi = np.searchsorted(sk, R[:, key], side="right")
    has = hi > lo
    found[has] = (K[order[lo[has]]] == R[has]).all(axis=1)
    for i in np.flatnonzero(has & ~found & (hi - lo > 1)):  # a key shared by several rows: the others too
        found[i] = bool((K[order[lo[i]:hi[i]]] == R[i]).all(axis=1).any())
    return found


def _genuine(where: str, cand: Evaluated, issued: list[tuple[np.ndarray, np.ndarray, np.ndarray]], t: int,
             st: SearchState) -> None:
    """Refuse ``cand`` (handed over by ``where``) when an evaluated row is none that
    ``ctx.evaluate`` gave in this iteration and no row of the population or of the personal
    bests with its own values (a row kept as it is): values made up, or positions changed after
    their evaluation (outside the bounds, say), would enter the population, the bests and the
    history unscored.

    Rows are compared entry by entry on (position, fitness, violation): first against the row of
    the same index of each source (the usual case: one batch ``ctx.evaluate`` returned, or the
    population kept in place), then the rest among every known row (:func:`_rows_in`)."""
    mask = np.asarray(cand.evaluated, dtype=bool)
    if not mask.any():
        return
    X = np.ascontiguousarray(cand.X, dtype=float)
    f = np.asarray(cand.fitness, dtype=float)
    v = np.asarray(cand.violation, dtype=float)
    sources = [*issued, (st.X, st.fitness, st.violation), (st.pbest_X, st.pbest_f, st.pbest_v)]
    # first each row against the row of the same index of every source (a batch, or the population
    # kept in place): vectorised, and all that the usual optimizer needs
    pending = mask.copy()
    for bx, bf, bv in sources:
        if np.ndim(bx) != 2 or bx.shape[1] != X.shape[1]:
            continue
        k = min(bf.shape[0], X.shape[0])
        same = (X[:k] == bx[:k]).all(axis=1) & (f[:k] == bf[:k]) & (v[:k] == bv[:k])
        pending[:k] &= ~same
        if not pending.any():
            return
    rows = np.flatnonzero(pending)  # rows taken from elsewhere (another index): looked up among every known row
    d = X.shape[1]
    R = np.column_stack([X[rows], f[rows], v[rows]])
    found = np.zeros(len(rows), dtype=bool)
    searched: list[np.ndarray] = []  # the known rows looked through, for the message only
    # the batches of this iteration first (a row scattered from a smaller batch, as HHO's second
    # dive), then the population and personal bests; keyed on the fitness, which tells rows apart
    for part in (sources[:-2], sources[-2:]):
        known = [np.column_stack([np.asarray(a, dtype=float).reshape(len(b), -1), b, c])
                 for a, b, c in part if len(b) and np.size(a) == len(b) * d]
        if not known:
            continue
        searched.append(np.concatenate(known))
        found[~found] = _rows_in(R[~found], searched[-1], key=d)
        if found.all():
            return
    r = int(rows[np.flatnonzero(~found)[0]])
    K = np.concatenate(searched) if searched else np.empty((0, d + 2))
    moved = not _rows_in(X[r:r + 1], K[:, :d])[0]
    what = "position" if moved else "fitness or violation"
    raise ValueError(
        f"{where} (iteration {t}): got an Evaluated whose row {r} is marked evaluated, but its {what} is not "
        "one ctx.evaluate() gave in this iteration (nor a population row's): pass the rows ctx.evaluate() "
        "returned (combined with Evaluated.where if need be), or return plain positions for the framework to "
        "evaluate")


def _initial_state(problem: Problem, agent: int, population: int, rng: np.random.Generator,
                   comparison: Comparator | str = "fitness") -> SearchState:
    """A not yet evaluated population of ``agent`` (every value "unset": ``+inf``).

    ``problem.initial_population`` draws it, or, when that gives None, the framework
    samples uniformly in the bounds.
    """
    bad = bounds_error(problem, agent)
    if bad is not None:  # validation refuses these; a Search built by hand is refused here
        raise ValueError(f"problem {problem.name!r}: {bad}")
    lo, hi = (np.asarray(b, dtype=float) for b in problem.bounds(agent))
    X = problem.initial_population(population, agent, rng)
    if X is None:  # the default: uniform in the bounds
        X = lo + rng.random((population, lo.shape[0])) * (hi - lo)
    else:
        X = np.asarray(X, dtype=float)
        if X.shape != (population, lo.shape[0]):
            raise ValueError(f"problem {problem.name!r}: initial_population returned shape {X.shape}, "
                             f"expected {(population, lo.shape[0])}")
        _refuse_nonfinite(X, f"problem {problem.name!r}: initial_population returned {{kind}} positions",
                          "the run is failed rather than started from them")
        X = np.clip(X, lo, hi)
    unset = np.full(population, np.inf)
    return SearchState(
        X=X, fitness=unset.copy(), violation=unset.copy(), pbest_X=X.copy(), pbest_f=unset.copy(),
        pbest_v=unset.copy(), best_x=X[0].copy(), best_f=np.inf, best_v=np.inf,
        lower=lo, upper=hi, rng=rng, ind_stall=np.zeros(population, dtype=int),
        comparison=comparator_of(comparison),
    )


def _evaluate_initial(ctx: Context, schedule: EpsilonSchedule | None = None) -> float:
    """Evaluate the context's sampled population; set personal and global bests from it.

    Under the epsilon rule (``schedule``) the initial level comes from the evaluated
    population and is in force before the bests are set; it is returned (else 0).
    """
    st = ctx.state
    init = ctx.evaluate(st.X)
    framework_set(st, "X", init.X)  # each a fresh read-only view (framework_set copies)
    framework_set(st, "fitness", init.fitness)
    framework_set(st, "violation", init.violation)
    # personal bests start "unset" so that _refresh_bests takes every evaluated row
    # and sets the global best from the initial population
    framework_set(st, "pbest_X", st.X)
    framework_set(st, "pbest_f", np.full(st.n, np.inf))
    framework_set(st, "pbest_v", np.full(st.n, np.inf))
    eps0 = 0.0
    if schedule is not None:
        eps0 = schedule.initial(st.violation)
        _set(st, "comparison", schedule.level(eps0, 0.0))
    _refresh_bests(st, np.arange(st.n), st.comparison)
    st.ind_stall.base[:] = 0
    return eps0


class Search:
    """One independent run, advanced one iteration at a time.

    :func:`run_search` drives it to the end; a notebook can step it by hand and look
    at every agent's :class:`SearchState` in between::

        search = Search(problem=p, optimizers=[opt], strategies=[[]], budget=Budget(iterations=50),
                        population=30, rngs=[np.random.default_rng(1)])
        search.setup()                  # sample and evaluate the initial populations
        while search.step():            # one iteration of every agent within budget
            print(search.t, search.states[0].best_f)
        outcome = search.result()

    Stepping by hand gives exactly the numbers :func:`run_search` gives.

    Parameters (keywords only)
    --------------------------
    problem : the problem; ``problem.n_agents`` populations are searched together
    optimizers, strategies, rngs : one optimizer, one strategy list and one generator per agent
    budget : the stopping rule (per agent)
    population : rows per agent
    comparison : the run's comparison rule (a :class:`ComparisonRule` or its name); under
        ``"epsilon"`` each agent's level follows the rule's schedule, from its own initial
        population, updated before every iteration
    bound_handling : ``"clip"``, ``"reflect"`` or ``"random"``
    epsilon : the schedule of ``comparison="epsilon"`` given by name (default
        :class:`EpsilonSchedule`); a :class:`ComparisonRule` carries its own

    Attributes
    ----------
    t : iterations completed (0 after :meth:`setup`)
    states, contexts : per agent, available after :meth:`setup`
    team : each agent's current best position (what a candidate is scored against)
    """

    def __init__(
        self,
        *,
        problem: Problem,
        optimizers: Sequence[Optimizer],
        strategies: Sequence[Sequence[Strategy]],
        budget: Budget,
        population: int,
        rngs: Sequence[np.random.Generator],
        comparison: ComparisonRule | str = "fitness",
        bound_handling: BoundHandling = "clip",
        epsilon: EpsilonSchedule | None = None,
    ) -> None:
        m = problem.n_agents
        if not (len(optimizers) == len(strategies) == len(rngs) == m):
            raise ValueError(f"need one optimizer, strategy list and rng per agent ({m})")
        self.problem = problem
        self.optimizers = list(optimizers)
        self.strategies = [list(s) for s in strategies]
        self.budget = budget
        self.population = population
        self.rngs = list(rngs)
        if isinstance(comparison, str):
            if comparison not in COMPARISON_RULES:
                raise ValueError(f"comparison = {comparison!r}; use one of {', '.join(COMPARISON_RULES)}")
            comparison = ComparisonRule(comparison, epsilon=epsilon if comparison == "epsilon" else None)
        self.comparison = comparison
        self.bound_handling: BoundHandling = bound_handling
        self._eps0 = [0.0] * m
        self.t = 0
        self.team: list[np.ndarray] = []
        self.states: list[SearchState] = []
        self.contexts: list[Context] = []
        self._histories: list[list[tuple[int, int, float, float]]] = [[] for _ in range(m)]
        self._start: float | None = None
        self._idle = [0] * m  # per agent: iterations in a row without an evaluation

    def setup(self) -> None:
        """Sample every agent's initial population, then evaluate them in turn.

        The provisional team is each agent's first sampled row; agent ``i``'s initial
        population is scored against the team as refreshed by agents ``0..i-1``.
        """
        if self._start is not None:
            raise RuntimeError("Search.setup() was already called; build a new Search to start again")
        self._start = time.perf_counter()
        for i, rng in enumerate(self.rngs):
            st = _initial_state(self.problem, i, self.population, rng, self.comparison.comparator())
            self.team.append(st.X[0].copy())
            self.states.append(st)
            self.contexts.append(Context(
                problem=self.problem, agent=i, state=st, team=self.team,
                max_evaluations=self.budget.evaluations,
                bound_handling=self.bound_handling, strategies=self.strategies[i], rng=rng,
            ))
        for i, (ctx, st) in enumerate(zip(self.contexts, self.states)):
            self._eps0[i] = _evaluate_initial(ctx, self.comparison.epsilon)
            self.team[i] = st.best_x  # read-only and replaced, never written: shared without a copy
            opt = self.optimizers[i]
            _call_plugin("optimizer", opt, "setup", None, _OPTIMIZER_FIX, st, ctx)
            for s in self.strategies[i]:
                _call_plugin("strategy", s, "setup", None, _STRATEGY_FIX, st, ctx)
            self._histories[i].append((0, ctx.evaluations, st.best_f, st.best_v))

    def evaluations_so_far(self) -> int:
        """Function evaluations spent so far, summed over the agents (at any point, a failure's too)."""
        return int(sum(c.evaluations for c in self.contexts))

    def active_agents(self) -> list[int]:
        """Agents that take part in the next iteration (none once the budget is spent)."""
        self._require_setup()
        T, E = self.budget.iterations, self.budget.evaluations
        if T is not None and self.t >= T:
            return []
        return [i for i, c in enumerate(self.contexts) if not c.exhausted and (E is None or c.remaining > 0)]

    @property
    def done(self) -> bool:
        """True once the budget is spent: :meth:`step` does nothing more."""
        return not self.active_agents()

    def step(self) -> bool:
        """Run one iteration of every agent still within budget; False (and nothing done) if none is."""
        active = self.active_agents()
        if not active:
            return False
        self.t += 1
        t, T, E = self.t, self.budget.iterations, self.budget.evaluations
        for i in active:
            ctx, st, opt = self.contexts[i], self.states[i], self.optimizers[i]
            _set(st, "t", t)
            frac_t = t / T if T is not None else 0.0
            frac_e = ctx.evaluations / E if E is not None else 0.0
            _set(st, "progress", float(min(1.0, max(frac_t, frac_e))))
            if self.comparison.epsilon is not None:
                _set(st, "comparison", self.comparison.epsilon.level(self._eps0[i], st.progress))
            best_before = (st.best_f, st.best_v)
            ctx._issued = []  # the rows evaluated in this agent's iteration, strategies' hooks included
            spent = ctx.evaluations
            out = _call_plugin("optimizer", opt, "step", t, _OPTIMIZER_FIX, st, ctx)
            if isinstance(out, Evaluated):
                cand = out
                _checked(opt, cand.X, st, t)
                _genuine(f"optimizer {opt.name!r}: step()", cand, ctx._issued, t, st)
            else:
                cand = ctx._evaluate(_checked(opt, out, st, t))
            ctx._accept(np.arange(st.n), cand, force=opt.selection == "replace")
            for s in self.strategies[i]:
                _call_plugin("strategy", s, "after_update", t, _STRATEGY_FIX, st, ctx)
            for s in self.strategies[i]:
                _call_plugin("strategy", s, "end_of_iteration", t, _STRATEGY_FIX, st, ctx)
            ctx._issued = []
            self._idle[i] = 0 if ctx.evaluations > spent else self._idle[i] + 1
            if self._idle[i] >= IDLE_LIMIT and T is None:
                raise ValueError(f"optimizer {opt.name!r} (iteration {t}): no point was evaluated in {IDLE_LIMIT:,} "
                                 "iterations in a row (step() and the strategies), so an evaluation budget would "
                                 "never be spent: evaluate candidates with ctx.evaluate() or return new positions")
            improved = st.comparison.better(st.best_f, st.best_v, best_before[0], best_before[1])
            _set(st, "stall", 0 if improved else st.stall + 1)
            stalls = st.ind_stall.base  # the writable array behind the read-only view
            stalls += 1
            self.team[i] = st.best_x
            self._histories[i].append((t, ctx.evaluations, st.best_f, st.best_v))
        return True

    def result(self) -> RunOutcome:
        """The outcome so far: each agent's best re-scored against the final team (not charged)."""
        self._require_setup()
        m, team = self.problem.n_agents, self.team
        agents: list[AgentOutcome] = []
        for i in range(m):
            # a copy: the best is read-only, and a problem may write its input
            ev = _problem_output(self.problem, _scored(self.problem, np.array(team[i][None, :]), i,
                                                       team if m > 1 else None), 1)
            agents.append(
                AgentOutcome(
                    best_x=team[i].copy(),
                    fitness=float(ev.fitness[0]),
                    violation=float(ev.violation[0]),
                    components={k: float(c[0]) for k, c in ev.components.items()},
                    evaluations=self.contexts[i].evaluations,
                    history=np.asarray(self._histories[i], dtype=float),
                    strategy_stats={s.name: dict(s.stats) for s in self.strategies[i]},
                    trace=(None if self.contexts[i].trace is None
                           else np.asarray(self.contexts[i].trace, dtype=float).reshape(-1, 2)),
                    trace_x=self.contexts[i].trace_x,
                )
            )
        return RunOutcome(agents=agents, iterations=self.t, wall_time=time.perf_counter() - self._start,
                          summary=self.problem.describe(team))

    def _require_setup(self) -> None:
        if self._start is None:
            raise RuntimeError("call Search.setup() first: it samples and evaluates the initial populations")


def run_search(
    problem: Problem,
    optimizers: Sequence[Optimizer],
    strategies: Sequence[Sequence[Strategy]],
    budget: Budget,
    population: int,
    rngs: Sequence[np.random.Generator],
    comparison: ComparisonRule | str = "fitness",
    bound_handling: BoundHandling = "clip",
    on_iteration: Callable[[int], None] | None = None,
    epsilon: EpsilonSchedule | None = None,
    on_start: Callable[[Search], None] | None = None,
) -> RunOutcome:
    """Run one independent search to the end of its budget (a driver over :class:`Search`).

    One optimizer (and strategy list, and generator) per agent; agents are updated in
    turn within each iteration, and a candidate of agent ``i`` is scored against the
    current best of every other agent.  ``on_iteration(t)`` is called after each iteration;
    ``on_start(search)`` once before the initial populations, so a caller can read
    :meth:`Search.evaluations_so_far` of a search that raised.
    """
    search = Search(problem=problem, optimizers=optimizers, strategies=strategies, budget=budget,
                    population=population, rngs=rngs, comparison=comparison, bound_handling=bound_handling,
                    epsilon=epsilon)
    if on_start is not None:
        on_start(search)
    search.setup()
    while search.step():
        if on_iteration is not None:
            on_iteration(search.t)
    return search.result()
