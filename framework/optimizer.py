"""Optimizer and Strategy contracts, and the state the framework owns.

An optimizer plugin supplies its update rule only: :meth:`Optimizer.step` turns the
current :class:`SearchState` into new candidate positions.  Everything else, the
iteration loop, the budget, evaluation counting, bound handling, selection,
personal/global best bookkeeping, history and stall counters, belongs to the
framework (:mod:`mtjo_bench.framework.loop`) and is reached through the :class:`Context`.

Strategies are switchable units attached to named *hook points*:

``guidance``
    offered by optimizers that have a guidance centre (TJO); the optimizer calls
    :meth:`Context.guidance_centre` and :meth:`Context.guidance_points`.
``after_update``
    offered by the framework after every selection, on every optimizer.
``end_of_iteration``
    offered by the framework once per iteration, after ``after_update``; the place
    for refining the best when stalled or late.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from .errors import StateWriteError
from .models import StrictModel
from .problem import Evaluation
from .runconfig import Comparator, ComparisonRule, comparator_of

if TYPE_CHECKING:  # pragma: no cover
    from .loop import Context

__all__ = [
    "FRAMEWORK_HOOKS",
    "FRAMEWORK_OWNED",
    "Evaluated",
    "Optimizer",
    "OptimizerParams",
    "SearchState",
    "Strategy",
    "StrategyParams",
    "StateWriteError",
    "framework_set",
]

#: hook points every optimizer offers, because the framework calls them
FRAMEWORK_HOOKS: frozenset[str] = frozenset({"after_update", "end_of_iteration"})


class OptimizerParams(StrictModel):
    """Base class of an optimizer's parameter model (unknown keys and values of another
    type than declared are errors: :class:`~mtjo_bench.framework.models.StrictModel`)."""


class StrategyParams(StrictModel):
    """Base class of a strategy's parameter model (unknown keys and values of another
    type than declared are errors: :class:`~mtjo_bench.framework.models.StrictModel`)."""


@dataclass
class Evaluated:
    """Positions together with their evaluation.

    ``evaluated[i]`` is False for rows the budget did not allow to evaluate; such
    rows carry ``+inf`` fitness and violation and never replace anything.
    """

    X: np.ndarray
    ev: Evaluation
    evaluated: np.ndarray

    @property
    def fitness(self) -> np.ndarray:
        return self.ev.fitness

    @property
    def violation(self) -> np.ndarray:
        return self.ev.violation

    def where(self, mask: np.ndarray, other: "Evaluated") -> "Evaluated":
        """Row-wise: this row where ``mask`` is True, else ``other``'s row."""
        m = np.asarray(mask, dtype=bool)
        comps = {
            k: np.where(m, c, other.ev.components.get(k, np.full_like(c, np.nan)))
            for k, c in self.ev.components.items()
        }
        return Evaluated(
            np.where(m[:, None], self.X, other.X),
            Evaluation(
                np.where(m, self.ev.fitness, other.ev.fitness),
                np.where(m, self.ev.violation, other.ev.violation),
                comps,
            ),
            np.where(m, self.evaluated, other.evaluated),
        )


@dataclass
class SearchState:
    """Everything the framework tracks for one population (one agent).

    Arrays are owned by the framework; an optimizer reads them and keeps private
    mutable state (velocities, archives) in :attr:`memory`.

    Attributes
    ----------
    X, fitness, violation : current population (n, d), (n,), (n,)
    pbest_X, pbest_f, pbest_v : personal bests
    best_x, best_f, best_v : global best of this population
    lower, upper : bounds, (d,)
    t : 1-based index of the iteration being computed (0 during initialisation)
    progress : what papers write ``t / T``: ``max(t / T, evaluations / max_evaluations)``
        with ``t`` 1-based (1 in the last iteration of an iteration budget) and the
        evaluations used before iteration ``t`` (below 1 throughout an evaluation budget)
    stall : consecutive completed iterations without strict improvement of ``best_f``
    ind_stall : per individual, consecutive iterations without personal-best improvement
    evaluations : rows this agent has evaluated so far
    memory : private mutable state of the optimizer
    rng : this agent's generator; the only source of randomness
    comparison : the comparison in force (rank with ``loop.ranking``): the run's
        ``ComparisonRule``, or under ``"epsilon"`` the current ``EpsilonLevel`` (set by
        the framework each iteration)

    Plugins read every field and draw from ``rng``; only ``memory`` is theirs to write.
    Rows change through ``Context.accept`` and ``Context.restart`` (``docs/hooks.md``).
    The framework enforces it: the arrays are read-only (an in-place write raises
    ``ValueError: ... is read-only``) and assigning a field other than ``memory`` raises
    :class:`StateWriteError`; the run loop turns either into a failed run naming the plugin.
    The framework itself writes through :func:`framework_set` and an array's ``.base``.
    """

    X: np.ndarray
    fitness: np.ndarray
    violation: np.ndarray
    pbest_X: np.ndarray
    pbest_f: np.ndarray
    pbest_v: np.ndarray
    best_x: np.ndarray
    best_f: float
    best_v: float
    lower: np.ndarray
    upper: np.ndarray
    rng: np.random.Generator
    t: int = 0
    progress: float = 0.0
    stall: int = 0
    ind_stall: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    evaluations: int = 0
    memory: dict[str, Any] = field(default_factory=dict)
    comparison: Comparator = ComparisonRule()

    def __post_init__(self) -> None:
        self.comparison = comparator_of(self.comparison)  # a rule's name is accepted too
        for name in _ROW_ARRAYS + _FIXED_ARRAYS:
            framework_set(self, name, getattr(self, name))
        object.__setattr__(self, "_sealed", True)

    def __setattr__(self, name: str, value: Any) -> None:
        if name in FRAMEWORK_OWNED and self.__dict__.get("_sealed", False):
            raise StateWriteError(f"state.{name} belongs to the framework")
        object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        return int(self.X.shape[0])

    @property
    def d(self) -> int:
        return int(self.X.shape[1])

    @property
    def span(self) -> np.ndarray:
        return self.upper - self.lower

    @property
    def best_index(self) -> int:
        """Row of the best current member under :attr:`comparison` (the first on ties)."""
        return int(self.comparison.ranking(self.fitness, self.violation)[0])


#: arrays the framework updates row by row (through the writable ``.base`` of the view plugins see)
_ROW_ARRAYS = ("X", "fitness", "violation", "pbest_X", "pbest_f", "pbest_v", "ind_stall")
#: arrays the framework replaces rather than writes (read-only, no writable base)
_FIXED_ARRAYS = ("best_x", "lower", "upper")
#: the fields of :class:`SearchState` only the framework assigns (everything but ``memory``)
FRAMEWORK_OWNED: frozenset[str] = frozenset(
    _ROW_ARRAYS + _FIXED_ARRAYS + ("best_f", "best_v", "rng", "t", "progress", "stall", "evaluations", "comparison"))


def framework_set(st: SearchState, name: str, value: Any) -> None:
    """Assign field ``name`` of ``st`` as the framework: arrays are handed to plugins read-only.

    A row array becomes a read-only view of a fresh copy, which the framework writes through
    the view's ``.base`` (``st.X.base[rows] = ...``: no copy, no flag flip per write); ``best_x``,
    ``lower`` and ``upper`` become read-only copies.  Hot scalars may be set with
    ``object.__setattr__`` directly.
    """
    if name in _ROW_ARRAYS:
        owner = np.array(value, dtype=int if name == "ind_stall" else float)  # a copy: owns its data
        value = owner.view()
        value.setflags(write=False)
    elif name in _FIXED_ARRAYS:
        value = np.array(value, dtype=float)
        value.setflags(write=False)
    object.__setattr__(st, name, value)


class Optimizer(ABC):
    """Base class of every optimizer plugin.

    Class attributes
    ----------------
    name : registry name used in config files
    Params : pydantic model of the parameters (defaults documented there)
    hook_points : optimizer-specific hook points this optimizer calls
        (the framework hooks ``after_update`` and ``end_of_iteration`` are always offered)
    selection : how the framework merges ``step``'s candidates into the population:
        ``"greedy"`` keeps the better of old and new per row (Eq. 16 of TJO);
        ``"replace"`` takes the new rows unconditionally (WOA, HHO, SSA move the
        swarm); personal and global bests are kept either way.
    min_population : the smallest population the update rule works with (DE's
        mutation needs distinct partners); a smaller one is refused at validation
    requires_modules : ``(module, how to install it)`` pairs of optional packages the
        optimizer imports when it runs; an experiment naming it while one is missing is
        refused at validation with that install line (``check`` says so too)
    """

    name: ClassVar[str] = ""
    Params: ClassVar[type[OptimizerParams]] = OptimizerParams
    hook_points: ClassVar[frozenset[str]] = frozenset()
    selection: ClassVar[Literal["greedy", "replace"]] = "greedy"
    min_population: ClassVar[int] = 2
    requires_modules: ClassVar[tuple[tuple[str, str], ...]] = ()

    def __init__(self, params: OptimizerParams) -> None:
        self.params = params

    def setup(self, state: SearchState, ctx: "Context") -> None:
        """Called once after the initial population is evaluated (optional)."""

    @abstractmethod
    def step(self, state: SearchState, ctx: "Context") -> np.ndarray | Evaluated:
        """Return the next candidate positions, shape (n, d).

        Return a plain array to let the framework repair bounds and evaluate it, or
        an :class:`Evaluated` when the rule had to evaluate candidates itself
        (through ``ctx.evaluate``, which counts them), e.g. HHO's rapid dives.
        """


class Strategy(ABC):
    """Base class of every strategy plugin.

    ``requires`` names the hook points the strategy needs; a strategy that needs a
    hook point the chosen optimizer does not offer is rejected when the config is
    validated.  Implement the methods of the hook points you use; record what the
    strategy did in ``self.stats`` (counters, stored with the run).
    """

    name: ClassVar[str] = ""
    Params: ClassVar[type[StrategyParams]] = StrategyParams
    requires: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, params: StrategyParams) -> None:
        self.params = params
        self.stats: dict[str, float] = {}

    def count(self, key: str, amount: float = 1.0) -> None:
        self.stats[key] = self.stats.get(key, 0.0) + float(amount)

    def setup(self, state: SearchState, ctx: "Context") -> None:
        """Called once after initialisation (optional)."""

    # hook point "guidance"
    def guidance_centre(self, state: SearchState, ctx: "Context", centre: np.ndarray) -> np.ndarray:
        return centre

    def guidance_points(self, state: SearchState, ctx: "Context", guides: np.ndarray) -> np.ndarray:
        return guides

    # hook point "after_update"
    def after_update(self, state: SearchState, ctx: "Context") -> None:
        """Correct individuals after the optimizer's update and selection."""

    # hook point "end_of_iteration"
    def end_of_iteration(self, state: SearchState, ctx: "Context") -> None:
        """Refine the best (when stalled or late), once per iteration."""


def missing_module(cls: Any) -> str | None:
    """The first of ``cls.requires_modules`` that cannot be imported, as "'mod' (install: ...)",
    or ``None``.  Found without importing it (``importlib.util.find_spec``)."""
    import importlib.util

    for module, install in getattr(cls, "requires_modules", ()) or ():
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            return f"{module!r}, which is not installed: {install}"
    return None
