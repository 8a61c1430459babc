"""The one run loop.

:func:`run_search` drives one independent run: every agent's population, in turn,
every iteration, until the budget is spent.  Optimizers and strategies reach the
framework only through their agent's :class:`Context`.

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

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Sequence

import numpy as np

from .optimizer import Evaluated, Optimizer, SearchState, Strategy
from .problem import Evaluation, Problem

__all__ = [
    "Budget", "Context", "RunOutcome", "AgentOutcome", "run_search", "better", "ranking",
    "EpsilonLevel", "EpsilonSchedule", "COMPARISON_RULES",
]

#: the comparison rules an experiment may name (``comparison = ...``)
COMPARISON_RULES = ("fitness", "feasibility_first", "epsilon")
BoundHandling = Literal["clip", "reflect", "random"]


@dataclass(frozen=True)
class EpsilonLevel:
    """The epsilon-level comparison of Takahama and Sakai at one level ``epsilon``.

    Two rows whose violations are both ``<= epsilon`` (or equal) compare by fitness;
    otherwise the lower violation wins.  ``epsilon = 0`` is Deb's feasibility-first
    rule.  During an ``"epsilon"`` run each agent's :class:`Context` holds the level
    of the current iteration as its ``comparison``.
    """

    epsilon: float

    def effective(self, violation: np.ndarray) -> np.ndarray:
        """Violations with everything ``<= epsilon`` folded to 0 (same order otherwise)."""
        v = np.asarray(violation, float)
        return np.where(v <= self.epsilon, 0.0, v)


@dataclass(frozen=True)
class EpsilonSchedule:
    """Epsilon-level control (Takahama and Sakai): ``eps(0) = v_theta``, then
    ``eps(p) = eps(0) (1 - p / control)^cp`` for progress ``p < control``, 0 after.

    ``v_theta`` is the violation of the row at fraction ``theta`` of the agent's
    initial population sorted by violation; ``p`` is the run's progress in [0, 1]
    (iterations or evaluations used, whichever is further).
    """

    theta: float = 0.2
    control: float = 0.2
    cp: float = 5.0

    def initial(self, violation: np.ndarray) -> float:
        v = np.sort(np.asarray(violation, float))
        v = v[np.isfinite(v)]
        if v.size == 0:
            return 0.0
        return float(v[min(int(self.theta * v.size), v.size - 1)])

    def level(self, eps0: float, progress: float) -> EpsilonLevel:
        if progress >= self.control:
            return EpsilonLevel(0.0)
        return EpsilonLevel(float(eps0 * (1.0 - progress / self.control) ** self.cp))


#: a rule name or, inside an ``"epsilon"`` run, the current epsilon level
Comparison = Literal["fitness", "feasibility_first"] | EpsilonLevel


@dataclass(frozen=True)
class Budget:
    """Stopping rule of a run; at least one of the two limits is set."""

    iterations: int | None = None
    evaluations: int | None = None

    def __post_init__(self) -> None:
        if self.iterations is None and self.evaluations is None:
            raise ValueError("budget: set iterations, evaluations, or both")


def better(
    f_new: np.ndarray, v_new: np.ndarray, f_old: np.ndarray, v_old: np.ndarray, rule: Comparison
) -> np.ndarray:
    """Row-wise "new is strictly better than old".

    ``"fitness"`` compares the (penalised) fitness only, as the paper does;
    ``"feasibility_first"`` is Deb's rule: lower violation wins, ties by fitness;
    an :class:`EpsilonLevel` is Deb's rule on the violations above its level.
    """
    f_new, f_old = np.asarray(f_new, float), np.asarray(f_old, float)
    if rule == "fitness":
        return f_new < f_old
    v_new, v_old = np.asarray(v_new, float), np.asarray(v_old, float)
    if isinstance(rule, EpsilonLevel):
        v_new, v_old = rule.effective(v_new), rule.effective(v_old)
    return (v_new < v_old) | ((v_new == v_old) & (f_new < f_old))


def ranking(fitness: np.ndarray, violation: np.ndarray, rule: Comparison) -> np.ndarray:
    """Row indices, best first, under the comparison rule (stable; ``inf`` sorts last)."""
    if rule == "feasibility_first":
        return np.lexsort((fitness, violation))
    if isinstance(rule, EpsilonLevel):
        return np.lexsort((fitness, rule.effective(violation)))
    return np.argsort(fitness, kind="stable")


class Context:
    """The framework as one agent's optimizer and strategies see it."""

    def __init__(
        self,
        problem: Problem,
        agent: int,
        team: list[np.ndarray],
        max_evaluations: int | None,
        comparison: Comparison,
        bound_handling: BoundHandling,
        strategies: Sequence[Strategy],
        rng: np.random.Generator,
    ) -> None:
        self.problem = problem
        self.agent = agent
        self.team = team
        self.max_evaluations = max_evaluations
        self.comparison: Comparison = comparison
        self.bound_handling: BoundHandling = bound_handling
        self.strategies = list(strategies)
        self.rng = rng
        self.evaluations = 0
        self.exhausted = False
        self.lower, self.upper = (np.asarray(b, dtype=float) for b in problem.bounds(agent))
        self.state: SearchState | None = None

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
        if self.bound_handling == "reflect":
            span = hi - lo
            Y = np.mod(X - lo, 2 * span)
            Y = np.where(Y > span, 2 * span - Y, Y)
            return lo + Y
        out = (X < lo) | (X > hi)
        if not out.any():
            return X
        fresh = lo + self.rng.random(X.shape) * (hi - lo)
        return np.where(out, fresh, X)

    def evaluate(self, X: np.ndarray) -> Evaluated:
        """Repair and evaluate ``X`` (n, d), counting every evaluated row.

        Rows beyond the remaining evaluation budget are not evaluated: they get
        ``+inf`` fitness and violation and ``evaluated=False``.
        """
        X = self.repair(np.atleast_2d(X))
        n = X.shape[0]
        allowed = n if self.remaining is None else min(n, self.remaining)
        evaluated = np.zeros(n, dtype=bool)
        evaluated[:allowed] = True
        if allowed > 0:
            team = self.team if self.problem.n_agents > 1 else None
            ev = self.problem.evaluate(X[:allowed], agent=self.agent, team=team)
            if len(ev) != allowed:
                raise ValueError(
                    f"problem {self.problem.name!r} returned {len(ev)} rows for {allowed} candidates"
                )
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
        if self.state is not None:
            self.state.evaluations = self.evaluations
        return Evaluated(X, ev, evaluated)

    def better(self, f_new, v_new, f_old, v_old) -> np.ndarray:
        return better(f_new, v_new, f_old, v_old, self.comparison)

    # -- problem structure for strategies ------------------------------
    def block_info(self):
        return self.problem.block_info(self.agent)

    def block_risks(self, X: np.ndarray):
        team = self.team if self.problem.n_agents > 1 else None
        return self.problem.block_risks(np.atleast_2d(X), agent=self.agent, team=team)

    # -- hook point "guidance" -----------------------------------------
    def guidance_centre(self, centre: np.ndarray) -> np.ndarray:
        for s in self.strategies:
            centre = s.guidance_centre(self.state, self, centre)
        return centre

    def guidance_points(self, guides: np.ndarray) -> np.ndarray:
        for s in self.strategies:
            guides = s.guidance_points(self.state, self, guides)
        return guides

    # -- replacing individuals -----------------------------------------
    def accept(self, index: np.ndarray, cand: Evaluated, *, force: bool = False) -> np.ndarray:
        """Offer ``cand`` rows to replace population rows ``index``.

        A row is replaced when it is strictly better under the run's comparison
        rule (or always, with ``force``, if it was evaluated).  Personal and global
        bests are refreshed.  Returns the boolean mask of accepted rows.
        """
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
            st.X[rows] = cand.X[take]
            st.fitness[rows] = cand.fitness[take]
            st.violation[rows] = cand.violation[take]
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
        """
        st = self.state
        index = np.asarray(index, dtype=int)
        take = np.asarray(cand.evaluated, dtype=bool).copy()
        if take.any():
            rows = index[take]
            st.X[rows] = cand.X[take]
            st.fitness[rows] = cand.fitness[take]
            st.violation[rows] = cand.violation[take]
            _refresh_bests(st, rows, self.comparison, force=True)
        return take


def _refresh_bests(st: SearchState, rows: np.ndarray, rule: Comparison, force: bool = False) -> None:
    """Personal bests of ``rows`` (all of them with ``force``), then the global best."""
    imp = (np.ones(rows.shape, dtype=bool) if force else
           better(st.fitness[rows], st.violation[rows], st.pbest_f[rows], st.pbest_v[rows], rule))
    r = rows[imp]
    st.pbest_X[r] = st.X[r]
    st.pbest_f[r] = st.fitness[r]
    st.pbest_v[r] = st.violation[r]
    st.ind_stall[r] = -1  # reset; incremented to 0 at the end of the iteration
    if r.size:
        j = r[ranking(st.pbest_f[r], st.pbest_v[r], rule)[0]]
        if better(st.pbest_f[j], st.pbest_v[j], st.best_f, st.best_v, rule):
            st.best_x = st.pbest_X[j].copy()
            st.best_f = float(st.pbest_f[j])
            st.best_v = float(st.pbest_v[j])


@dataclass
class AgentOutcome:
    best_x: np.ndarray
    fitness: float
    violation: float
    components: dict[str, float]
    evaluations: int
    #: rows of (iteration, evaluations used, best fitness, best violation)
    history: np.ndarray
    strategy_stats: dict[str, dict[str, float]] = field(default_factory=dict)


@dataclass
class RunOutcome:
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


def _checked(opt: Optimizer, X: Any, st: SearchState, t: int) -> np.ndarray:
    """``X`` if it is an (n, d) array of finite positions, else an error naming the optimizer."""
    where = f"optimizer {opt.name!r} (iteration {t})"
    if X is None:
        raise TypeError(f"{where}: step() returned None; it must return the new positions, "
                        f"an array of shape {st.X.shape}, or an Evaluated")
    try:
        A = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{where}: step() returned {type(X).__name__}, not an array of shape {st.X.shape} ({e})") from None
    if A.shape != st.X.shape:
        raise ValueError(f"{where}: step() returned shape {A.shape}, expected {st.X.shape} "
                         "(one row per individual, one column per decision variable)")
    bad = ~np.isfinite(A)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        kind = "NaN" if np.isnan(A).any() else "infinite"
        raise ValueError(f"{where}: step() returned {kind} positions in {rows.size} of {A.shape[0]} rows "
                         f"(first: row {int(rows[0])}); the run is failed rather than stored with them")
    return A


def _initial_state(ctx: Context, population: int, rng: np.random.Generator) -> SearchState:
    lo, hi = ctx.lower, ctx.upper
    X = ctx.problem.initial_population(population, ctx.agent, rng)
    if X is None:  # the default: uniform in the bounds
        X = lo + rng.random((population, lo.shape[0])) * (hi - lo)
    else:
        X = np.asarray(X, dtype=float)
        if X.shape != (population, lo.shape[0]):
            raise ValueError(f"problem {ctx.problem.name!r}: initial_population returned shape {X.shape}, "
                             f"expected {(population, lo.shape[0])}")
        X = np.clip(X, lo, hi)
    nan = np.full(population, np.inf)
    st = SearchState(
        X=X, fitness=nan.copy(), violation=nan.copy(), pbest_X=X.copy(), pbest_f=nan.copy(),
        pbest_v=nan.copy(), best_x=X[0].copy(), best_f=np.inf, best_v=np.inf,
        lower=lo, upper=hi, rng=rng, ind_stall=np.zeros(population, dtype=int),
        comparison=ctx.comparison,
    )
    ctx.state = st
    return st


def run_search(
    problem: Problem,
    optimizers: Sequence[Optimizer],
    strategies: Sequence[Sequence[Strategy]],
    budget: Budget,
    population: int,
    rngs: Sequence[np.random.Generator],
    comparison: str = "fitness",
    bound_handling: BoundHandling = "clip",
    on_iteration: Callable[[int], None] | None = None,
    epsilon: EpsilonSchedule | None = None,
) -> RunOutcome:
    """Run one independent search; one optimizer (and strategy list) per agent.

    Agents are updated in turn within each iteration; a candidate of agent ``i`` is
    scored against the current best of every other agent (``team``).  Initial
    populations are sampled uniformly for every agent first; the provisional team is
    each agent's first sampled row, and agent ``i``'s initial population is scored
    against the team as refreshed by agents ``0..i-1``.

    ``comparison`` is ``"fitness"``, ``"feasibility_first"`` or ``"epsilon"``; the
    latter follows ``epsilon`` (default :class:`EpsilonSchedule`), one level per agent
    from its own initial population, updated before every iteration.
    """
    start = time.perf_counter()
    m = problem.n_agents
    if not (len(optimizers) == len(strategies) == len(rngs) == m):
        raise ValueError(f"need one optimizer, strategy list and rng per agent ({m})")
    if comparison not in COMPARISON_RULES:
        raise ValueError(f"comparison = {comparison!r}; use one of {', '.join(COMPARISON_RULES)}")
    schedule = (epsilon or EpsilonSchedule()) if comparison == "epsilon" else None
    eps0 = [0.0] * m
    team: list[np.ndarray] = []
    ctxs: list[Context] = []
    states: list[SearchState] = []
    for i in range(m):
        rule0: Comparison = EpsilonLevel(0.0) if schedule is not None else comparison  # type: ignore[assignment]
        ctx = Context(problem, i, team, budget.evaluations, rule0, bound_handling, strategies[i], rngs[i])
        st = _initial_state(ctx, population, rngs[i])
        team.append(st.X[0].copy())
        ctxs.append(ctx)
        states.append(st)
    histories: list[list[tuple[int, int, float, float]]] = [[] for _ in range(m)]
    for i in range(m):
        ctx, st = ctxs[i], states[i]
        init = ctx.evaluate(st.X)
        st.X = init.X
        st.fitness = init.fitness.copy()
        st.violation = init.violation.copy()
        # personal bests start "unset" so that _refresh_bests takes every evaluated row
        # and sets the global best from the initial population
        st.pbest_X = st.X.copy()
        st.pbest_f = np.full(st.n, np.inf)
        st.pbest_v = np.full(st.n, np.inf)
        if schedule is not None:
            eps0[i] = schedule.initial(st.violation)
            ctx.comparison = schedule.level(eps0[i], 0.0)
        _refresh_bests(st, np.arange(st.n), ctx.comparison)
        st.ind_stall[:] = 0
        team[i] = st.best_x.copy()
        optimizers[i].setup(st, ctx)
        for s in strategies[i]:
            s.setup(st, ctx)
        histories[i].append((0, ctx.evaluations, st.best_f, st.best_v))

    T = budget.iterations
    E = budget.evaluations
    t = 0
    while True:
        if T is not None and t >= T:
            break
        active = [i for i in range(m) if not ctxs[i].exhausted and (E is None or ctxs[i].remaining > 0)]
        if not active:
            break
        t += 1
        for i in active:
            ctx, st, opt = ctxs[i], states[i], optimizers[i]
            st.t = t
            frac_t = t / T if T is not None else 0.0
            frac_e = ctx.evaluations / E if E is not None else 0.0
            st.progress = float(min(1.0, max(frac_t, frac_e)))
            if schedule is not None:
                ctx.comparison = schedule.level(eps0[i], st.progress)
            best_before = (st.best_f, st.best_v)
            out = opt.step(st, ctx)
            cand = out if isinstance(out, Evaluated) else ctx.evaluate(_checked(opt, out, st, t))
            _checked(opt, cand.X, st, t)
            ctx.accept(np.arange(st.n), cand, force=opt.selection == "replace")
            for s in strategies[i]:
                s.after_update(st, ctx)
            for s in strategies[i]:
                s.end_of_iteration(st, ctx)
            improved = better(st.best_f, st.best_v, best_before[0], best_before[1], ctx.comparison)
            st.stall = 0 if improved else st.stall + 1
            st.ind_stall += 1
            team[i] = st.best_x.copy()
            histories[i].append((t, ctx.evaluations, st.best_f, st.best_v))
        if on_iteration is not None:
            on_iteration(t)

    # final, consistent re-scoring of the best set against the final team
    agents: list[AgentOutcome] = []
    for i in range(m):
        ev = problem.evaluate(team[i][None, :], agent=i, team=team if m > 1 else None)
        agents.append(
            AgentOutcome(
                best_x=team[i].copy(),
                fitness=float(ev.fitness[0]),
                violation=float(ev.violation[0]),
                components={k: float(c[0]) for k, c in ev.components.items()},
                evaluations=ctxs[i].evaluations,
                history=np.asarray(histories[i], dtype=float),
                strategy_stats={s.name: dict(s.stats) for s in strategies[i]},
            )
        )
    return RunOutcome(agents, t, time.perf_counter() - start, problem.describe(team))
