"""The Problem contract.

A problem evaluates a whole population at once: ``X.shape == (n, d)`` in, one
:class:`Evaluation` out with per-row arrays.  Problems made of several coupled
agents (one population per UAV, each candidate scored against the other agents'
current best) use the same contract: the framework passes ``team``, the list of
every agent's current best decision vector, and the index ``agent`` whose
candidates are in ``X``.  Single-agent problems ignore both, so no optimizer ever
needs a special case for cooperation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from .errors import ConfigError
from .models import StrictModel

__all__ = ["Evaluation", "Problem", "ProblemParams", "BlockInfo", "bounds_error", "below_optimum", "OPTIMUM_TOLERANCE"]


class ProblemParams(StrictModel):
    """Base class of a problem's parameter model (unknown keys and values of another
    type than declared are errors: :class:`~mtjo_bench.framework.models.StrictModel`)."""


#: how far below a problem's ``optimum()`` a feasible value may lie and still be rounding:
#: relative to ``|f_opt|``, absolute where ``|f_opt| < 1``
OPTIMUM_TOLERANCE = 1e-9


def below_optimum(value: Any, f_opt: Any) -> np.ndarray:
    """Where ``value`` lies below the known optimum ``f_opt`` by more than rounding
    (:data:`OPTIMUM_TOLERANCE`): a feasible value there proves ``optimum()`` wrong.  The
    one rule of ``mtjo-bench check``, ``show``'s ``!``, the fixed-target report and the
    IOHprofiler export; arrays broadcast, NaN is never below."""
    value, f_opt = np.asarray(value, dtype=float), np.asarray(f_opt, dtype=float)
    return value - f_opt < -OPTIMUM_TOLERANCE * np.maximum(1.0, np.abs(f_opt))


def _real_rows(what: str, given: Any) -> np.ndarray:
    """``given`` as a float array, converted once; strings and complex numbers refused (numpy would
    read "0.5" as 0.5 and drop an imaginary part without a word)."""
    raw = np.asarray(given)
    if raw.dtype.kind in "USc":
        raise TypeError(f"Evaluation.{what} holds {'complex numbers' if raw.dtype.kind == 'c' else 'strings'}; "
                        "give real numbers, one per row")
    return raw.astype(float, copy=False)


@dataclass(frozen=True)
class Evaluation:
    """Per-row result of evaluating a population.

    Attributes
    ----------
    fitness : ndarray, shape (n,)
        Objective value to minimise; ``+inf`` is legal (e.g. a path below terrain).
    violation : ndarray, shape (n,)
        Constraint-violation degree, ``0`` for a feasible row, larger is worse.
    components : mapping of str to ndarray, shape (n,)
        Named cost components (for the multi-UAV problem: length, risk, ...).
    """

    fitness: np.ndarray
    violation: np.ndarray
    components: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        f, v = (_real_rows(what, given) for what, given in (("fitness", self.fitness), ("violation", self.violation)))
        if f.ndim != 1:
            raise ValueError(f"Evaluation.fitness must be 1-D (n,), got shape {f.shape}")
        if v.shape != f.shape:
            raise ValueError(
                f"Evaluation.violation shape {v.shape} differs from fitness shape {f.shape}"
            )
        # NaN means "could not be scored": treat it as the worst possible value so it
        # never wins a comparison and never poisons a mean silently.
        f = np.where(np.isnan(f), np.inf, f)
        v = np.where(np.isnan(v), np.inf, v)
        object.__setattr__(self, "fitness", f)
        object.__setattr__(self, "violation", v)
        comps = {}
        for k, c in self.components.items():
            try:
                comps[k] = np.asarray(c, dtype=float)
            except (TypeError, ValueError) as e:
                raise TypeError(f"Evaluation component {k!r} is not an array of numbers ({e}); give one number "
                                "per row") from None
        for k, c in comps.items():
            if c.shape != f.shape:
                raise ValueError(f"Evaluation component {k!r} has shape {c.shape}, expected {f.shape} (one value per "
                                 "row)")
        object.__setattr__(self, "components", comps)

    def __len__(self) -> int:
        return int(self.fitness.shape[0])

    def take(self, index: np.ndarray | slice) -> "Evaluation":
        """Rows ``index`` of this evaluation."""
        return Evaluation(
            self.fitness[index],
            self.violation[index],
            {k: c[index] for k, c in self.components.items()},
        )

    @staticmethod
    def concat(parts: Sequence["Evaluation"]) -> "Evaluation":
        names = list(parts[0].components) if parts else []
        return Evaluation(
            np.concatenate([p.fitness for p in parts]),
            np.concatenate([p.violation for p in parts]),
            {k: np.concatenate([p.components[k] for p in parts]) for k in names},
        )


@dataclass(frozen=True)
class BlockInfo:
    """Optional structure of the decision vector, for block-wise strategies.

    ``blocks[k]`` holds the indices of the decision variables of control block
    ``k`` (for the multi-UAV problem: ``(y'_k, z'_k)`` of key point ``k``).  Blocks
    are ordered so that ``k - 1`` and ``k + 1`` are geometric neighbours.
    """

    blocks: tuple[tuple[int, ...], ...]


class Problem(ABC):
    """Base class of every problem plugin.

    Subclasses set ``name`` and ``Params`` and implement :meth:`evaluate`.
    The problem is built once per run in the worker from its validated params.
    """

    name: ClassVar[str] = ""
    Params: ClassVar[type[ProblemParams]] = ProblemParams
    #: number of coupled agents (populations); 1 for ordinary problems
    n_agents: int = 1
    #: parameters an experiment file may give a list of values for: the framework
    #: expands such lists into one problem per combination (a grid, in this order)
    expandable: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: ProblemParams) -> None:
        self.params = params

    # -- configuration -------------------------------------------------
    @classmethod
    def resolve_params(cls, raw: Mapping[str, Any], base_dir: Any = None) -> dict[str, Any]:
        """Validate ``raw`` and return a self-contained, JSON-able dict.

        Problems whose params name files (scenario TOML files) override this to
        inline the files' content, so a run's key hashes content, not paths.
        """
        return cls.Params.model_validate(dict(raw)).model_dump(mode="json")

    @classmethod
    def notes(cls, resolved: Mapping[str, Any]) -> list[str]:
        """Warnings about valid but doubtful parameters, shown by ``validate`` and ``run``."""
        return []

    @classmethod
    def generate(cls, options: Mapping[str, Any]) -> dict[str, str]:
        """Files (name -> text) of one generated instance; ``options`` as given on the command line.

        Problems with an instance generator (``mtjo-bench generate``) override this;
        raise :class:`~mtjo_bench.framework.errors.ConfigError` for a request that
        cannot be met.
        """
        raise ConfigError(f"problem {cls.name!r} has no instance generator")

    @classmethod
    def has_generator(cls) -> bool:
        """Whether this problem overrides :meth:`generate`."""
        return cls.generate.__func__ is not Problem.generate.__func__

    @classmethod
    def from_params(cls, resolved: Mapping[str, Any]) -> "Problem":
        return cls(cls.Params.model_validate(dict(resolved)))

    # -- geometry ---------------------------------------------------------
    def dimension(self, agent: int = 0) -> int:
        return int(self.bounds(agent)[0].shape[0])

    @abstractmethod
    def bounds(self, agent: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds, each of shape (d,)."""

    def agent_names(self) -> list[str]:
        return [f"agent{i + 1}" for i in range(self.n_agents)] if self.n_agents > 1 else ["agent1"]

    def initial_population(self, n: int, agent: int, rng: np.random.Generator) -> np.ndarray | None:
        """Initial population (n, d) of ``agent`` drawn from ``rng``, or ``None``.

        ``None`` (the default) lets the framework sample uniformly in the bounds.
        Rows outside the bounds are clipped.
        """
        return None

    # -- evaluation ---------------------------------------------------------
    @abstractmethod
    def evaluate(
        self, X: np.ndarray, agent: int = 0, team: Sequence[np.ndarray] | None = None
    ) -> Evaluation:
        """Evaluate the rows of ``X`` (shape (n, d)) for ``agent``.

        ``team[j]`` is agent ``j``'s current best decision vector; ``team[agent]``
        is ignored (the candidates replace it).  Single-agent problems get
        ``team=None``.
        """

    def optimum(self, agent: int = 0) -> float | None:
        """The known optimal objective value ``f_opt`` of ``agent``, or ``None``.

        Problems that know it (benchmark suites, test functions) return it; every run
        then stores it with its result, so the error ``f - f_opt`` of each recorded
        best is known and fixed-target analyses (runtime to reach ``f - f_opt <=
        target``) apply.
        """
        return None

    # -- optional structure for strategies ---------------------------------
    def block_info(self, agent: int = 0) -> BlockInfo | None:
        """Control-block structure of the decision vector, or ``None``."""
        return None

    def block_risks(
        self, X: np.ndarray, agent: int = 0, team: Sequence[np.ndarray] | None = None
    ) -> Mapping[str, np.ndarray] | None:
        """Per-block risk surrogates, each of shape (n, n_blocks) in [0, 1].

        Keys the multi-UAV problem offers: ``"obstacle"`` (terrain clearance),
        ``"cooperation"`` (inter-UAV distance violation), ``"smoothness"``.
        ``None`` when the problem has no such data; strategies then fall back.
        """
        return None

    def describe(self, team: Sequence[np.ndarray]) -> dict[str, Any]:
        """Problem-specific summary of a final solution set (JSON-able).

        The multi-UAV problem reports path lengths, synchronized arrival time and a
        per-pair feasibility check here; the default is empty.
        """
        return {}


def bounds_error(problem: Problem, agent: int = 0) -> str | None:
    """Why ``problem.bounds(agent)`` cannot be searched in, in words naming the bad entries (the
    caller names the problem), or None.

    The bounds must be two finite float arrays of one shape ``(d,)``, ``d >= 1``, with
    ``lower < upper`` everywhere (an empty interval leaves nothing to search) and a finite
    ``upper - lower`` (a span that overflows makes every sampled point infinite).
    """
    where = f"bounds(agent={agent})"
    fix = (f"every lower bound must be finite and below its upper bound: fix the problem's parameters or "
           f"{type(problem).__module__}.{type(problem).__qualname__}.bounds")
    out = problem.bounds(agent)
    try:
        lo, hi = (np.asarray(b, dtype=float) for b in out)
    except (TypeError, ValueError) as e:
        return f"{where} returned {type(out).__name__}, not two arrays (lower, upper) ({e}); {fix}"
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        return f"{where}: lower and upper have shapes {lo.shape} and {hi.shape}, expected one shape (d,), d >= 1; {fix}"
    bad = np.flatnonzero(~(np.isfinite(lo) & np.isfinite(hi) & (lo < hi)))
    if bad.size:
        j = int(bad[0])
        return (f"{where}: lower[{j}] = {lo[j]:g}, upper[{j}] = {hi[j]:g} ({bad.size} of {lo.size} coordinates "
                f"like this); {fix}")
    with np.errstate(over="ignore"):
        span = hi - lo
    wide = np.flatnonzero(~np.isfinite(span))
    if wide.size:  # finite bounds whose span overflows: every sampled point would be infinite
        j = int(wide[0])
        return (f"{where}: lower[{j}] = {lo[j]:g}, upper[{j}] = {hi[j]:g}: the span upper - lower overflows to "
                f"infinity ({wide.size} of {lo.size} coordinates like this); bounds must be less than about 1.8e308 "
                f"apart: {fix}")
    return None
