"""The typed run configuration: every value a run is built from, with its type.

Past the config boundary (:mod:`mtjo_bench.framework.config` validates the TOML file)
a run is described by these frozen dataclasses, never by nested dicts:

* :class:`Budget`: the stopping rule;
* :class:`ComparisonRule`: how two evaluated rows are compared and ranked;
* :class:`ProblemConfig` and :class:`AlgorithmConfig`: what is built (plugin names and
  their resolved, JSON-able parameters);
* :class:`RunConfig`: all of the above plus bound handling, the master seed and the
  versions of the third-party plugin packages the run is built from.

:meth:`RunConfig.as_dict` is the canonical JSON form: it is what is hashed into a
run's key and stored in the results database, and :meth:`RunConfig.from_dict` reads
it back.  Plugin parameters stay dicts here: their types live in each plugin's
``Params`` model, which validated them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Mapping, get_args

import numpy as np

__all__ = [
    "AlgorithmConfig", "BOUND_HANDLINGS", "BoundHandling", "Budget", "COMPARISONS", "ComparisonName",
    "ComparisonRule", "Comparator", "comparator_of", "EpsilonLevel", "EpsilonSchedule", "ProblemConfig", "RunConfig",
]

#: names of the comparison rules (``comparison`` in an experiment file)
ComparisonName = Literal["fitness", "feasibility_first", "epsilon"]
#: how a row outside the bounds is brought back (``bound_handling`` in an experiment file)
BoundHandling = Literal["clip", "reflect", "random"]
COMPARISONS: tuple[str, ...] = get_args(ComparisonName)
BOUND_HANDLINGS: tuple[str, ...] = get_args(BoundHandling)


@dataclass(frozen=True, kw_only=True)
class Budget:
    """Stopping rule of a run; at least one of the two limits is set.

    Attributes
    ----------
    iterations : iterations after initialisation, per agent
    evaluations : function evaluations, per agent, initial population included
    """

    iterations: int | None = None
    evaluations: int | None = None

    def __post_init__(self) -> None:
        if self.iterations is None and self.evaluations is None:
            raise ValueError("budget: set iterations, evaluations, or both")

    def as_dict(self) -> dict[str, int | None]:
        return {"iterations": self.iterations, "evaluations": self.evaluations}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Budget":
        return cls(iterations=d.get("iterations"), evaluations=d.get("evaluations"))


def _deb(f_new, v_new, f_old, v_old) -> np.ndarray:
    return (v_new < v_old) | ((v_new == v_old) & (f_new < f_old))


@dataclass(frozen=True)
class EpsilonLevel:
    """The epsilon-level comparison of Takahama and Sakai at one level ``epsilon``.

    Two rows whose violations are both ``<= epsilon`` (or equal) compare by fitness;
    otherwise the lower violation wins.  ``epsilon = 0`` is Deb's feasibility-first
    rule.  During an ``"epsilon"`` run each agent's state holds the level of the
    current iteration as its ``comparison``.
    """

    epsilon: float

    name: ClassVar[str] = "epsilon"

    def effective(self, violation: np.ndarray) -> np.ndarray:
        """Violations with everything ``<= epsilon`` folded to 0 (same order otherwise)."""
        v = np.asarray(violation, float)
        return np.where(v <= self.epsilon, 0.0, v)

    def better(self, f_new: np.ndarray, v_new: np.ndarray, f_old: np.ndarray, v_old: np.ndarray) -> np.ndarray:
        """Row-wise "new is strictly better than old" at this level (arrays broadcast)."""
        return _deb(np.asarray(f_new, float), self.effective(v_new), np.asarray(f_old, float), self.effective(v_old))

    def ranking(self, fitness: np.ndarray, violation: np.ndarray) -> np.ndarray:
        """Row indices, best first, at this level (stable)."""
        return np.lexsort((fitness, self.effective(violation)))


@dataclass(frozen=True, kw_only=True)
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

    def as_dict(self) -> dict[str, float]:
        return {"theta": self.theta, "control": self.control, "cp": self.cp}


@dataclass(frozen=True)
class ComparisonRule:
    """The run's rule for comparing evaluated rows: selection, bests and every ranking.

    ``"fitness"`` compares the (penalised) fitness only, as the paper does;
    ``"feasibility_first"`` is Deb's rule: lower violation wins, ties by fitness;
    ``"epsilon"`` is Takahama and Sakai's epsilon-level comparison, whose level
    follows ``epsilon`` (default :class:`EpsilonSchedule`); it compares rows through
    the :class:`EpsilonLevel` in force (:meth:`comparator`), never by itself.
    """

    name: ComparisonName = "fitness"
    epsilon: EpsilonSchedule | None = None

    def __post_init__(self) -> None:
        if self.name not in COMPARISONS:
            raise ValueError(f"comparison = {self.name!r}: unknown rule; use one of {', '.join(COMPARISONS)}")
        if self.name == "epsilon" and self.epsilon is None:
            object.__setattr__(self, "epsilon", EpsilonSchedule())
        if self.name != "epsilon" and self.epsilon is not None:
            raise ValueError(f"comparison = {self.name!r} takes no epsilon schedule (only \"epsilon\" does)")

    @classmethod
    def of(cls, rule: "ComparisonRule | str") -> "ComparisonRule":
        """``rule`` itself, or the rule of that name."""
        return rule if isinstance(rule, ComparisonRule) else cls(rule)

    def comparator(self, level: float = 0.0) -> "Comparator":
        """What compares rows: the rule itself, or under ``"epsilon"`` the level ``level``."""
        return EpsilonLevel(level) if self.name == "epsilon" else self

    def better(self, f_new: np.ndarray, v_new: np.ndarray, f_old: np.ndarray, v_old: np.ndarray) -> np.ndarray:
        """Row-wise "new is strictly better than old" (arrays broadcast)."""
        self._direct()
        f_new, f_old = np.asarray(f_new, float), np.asarray(f_old, float)
        if self.name == "fitness":
            return f_new < f_old
        return _deb(f_new, np.asarray(v_new, float), f_old, np.asarray(v_old, float))

    def ranking(self, fitness: np.ndarray, violation: np.ndarray) -> np.ndarray:
        """Row indices, best first (stable: ties keep their order; ``inf`` sorts last)."""
        self._direct()
        if self.name == "feasibility_first":
            return np.lexsort((fitness, violation))
        return np.argsort(fitness, kind="stable")

    def _direct(self) -> None:
        if self.name == "epsilon":
            raise ValueError("the epsilon rule compares rows at its current level: use the comparator in "
                             "force (ctx.comparison, an EpsilonLevel), not the rule")

    def as_config(self) -> str:
        """The JSON form stored with a run (the rule's name; an epsilon schedule is stored beside it)."""
        return self.name


#: what compares rows at a given moment of a run: a rule, or the current epsilon level
Comparator = ComparisonRule | EpsilonLevel


def comparator_of(rule: "Comparator | str") -> "Comparator":
    """``rule`` if it compares rows already, else the rule of that name."""
    return rule if isinstance(rule, (ComparisonRule, EpsilonLevel)) else ComparisonRule(rule)


@dataclass(frozen=True, kw_only=True)
class ProblemConfig:
    """A problem plugin by name and its resolved, self-contained parameters."""

    name: str
    params: dict[str, Any]

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "params": self.params}


@dataclass(frozen=True, kw_only=True)
class AlgorithmConfig:
    """An optimizer, its strategies (in order) and population size, all resolved."""

    optimizer: str
    params: dict[str, Any]
    strategies: tuple[tuple[str, dict[str, Any]], ...]
    population: int

    @property
    def strategy_names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.strategies)

    def as_dict(self) -> dict[str, Any]:
        return {"optimizer": self.optimizer, "params": self.params,
                "strategies": [[n, p] for n, p in self.strategies], "population": self.population}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "AlgorithmConfig":
        return cls(optimizer=d["optimizer"], params=dict(d["params"]),
                   strategies=tuple((n, dict(p)) for n, p in d["strategies"]), population=int(d["population"]))


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """Everything a run is built from, except its run index (which picks its random stream)."""

    problem: ProblemConfig
    algorithm: AlgorithmConfig
    budget: Budget
    comparison: ComparisonRule
    bound_handling: BoundHandling
    seed: int
    #: distribution name -> version of every plugin package the run is built from (its problem,
    #: optimizer or preset, strategies) other than mtjo-bench itself; empty for built-ins only
    plugins: dict[str, str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """The canonical JSON form: hashed into the run key and stored with every run.

        Only ``"epsilon"`` runs carry an ``epsilon`` key, and only runs of third-party
        plugins a ``plugins`` key, so the keys of the other runs are those they had
        before either existed.  A new version of a plugin package therefore changes
        the key of the runs that use it (a resumed experiment does not reuse them).
        """
        d = {
            "problem": self.problem.as_dict(),
            "algorithm": self.algorithm.as_dict(),
            "budget": self.budget.as_dict(),
            "comparison": self.comparison.as_config(),
            "bound_handling": self.bound_handling,
            "seed": self.seed,
        }
        if self.comparison.epsilon is not None:
            d["epsilon"] = self.comparison.epsilon.as_dict()
        if self.plugins:
            d["plugins"] = dict(sorted(self.plugins.items()))
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "RunConfig":
        """Read :meth:`as_dict`'s form back (e.g. from the results database)."""
        return cls(
            problem=ProblemConfig(name=d["problem"]["name"], params=dict(d["problem"]["params"])),
            algorithm=AlgorithmConfig.from_dict(d["algorithm"]),
            budget=Budget.from_dict(d["budget"]),
            comparison=ComparisonRule(d["comparison"], epsilon=(
                EpsilonSchedule(**d["epsilon"]) if d.get("epsilon") is not None else None)),
            bound_handling=d["bound_handling"],
            seed=int(d["seed"]),
            plugins={str(k): str(v) for k, v in (d.get("plugins") or {}).items()},
        )
