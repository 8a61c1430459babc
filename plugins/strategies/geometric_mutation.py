r"""M: risk-based geometric multiscale adaptive mutation (Eqs. 22-29), hook ``after_update``.

Work happens in normalised coordinates ``u = (x - l) / (u - l)``, so scales are
fractions of the span.  Per iteration, for the population after selection:

1. blocks ``b_k`` from ``ctx.block_info()`` (multi-UAV: ``(y'_k, z'_k)``; Eq. 22);
   without block info every variable is a block (fallback, logged once);
2. block risk (Eq. 23) ``R_k = w_obs R_obs + w_coop R_coop + w_smooth R_smooth +
   w_elite R_elite``; ``R_obs, R_coop, R_smooth`` come from ``ctx.block_risks``,
   ``R_elite`` is the RMS normalised distance to the best's block; a missing
   component (fallback) is dropped and the remaining weights are renormalised;
   without a ``"smoothness"`` key the normalised second difference of adjacent
   blocks is used;
3. trigger score (Eq. 24) ``G_k = b_stall Q_k + b_risk R_k + b_ind P``, ``Q_k`` =
   ``min(iterations the block did not move / block_stall_window, 1)``, ``P = 1`` when
   the individual's personal best stalled for ``ind_stall_window`` iterations;
   blocks with ``G_k > threshold``, the ``max_blocks`` highest per individual, in the
   ``individual_fraction`` of the population with the highest score;
4. direction (Eq. 25) ``m_k = a_e d_elite + a_s d_smooth + a_o d_avoid``, each a unit
   vector: towards the best's block, towards the mean of the neighbour blocks, and
   towards the same block of the lowest-hazard individual (hazard = obstacle and
   cooperation risk, ties to the better individual under the run's comparison rule;
   zero without them);
5. one candidate per scale (Eq. 26), the core block moved by ``delta_q m_k`` and
   the neighbours ``k +- 1`` by ``neighbour_attenuation * delta_q m_k`` (Eq. 28);
   evaluated (counted), the best per individual chosen feasibility-first
   (violation, then fitness; Eq. 29) and offered through ``ctx.accept``;
6. scale adaptation (Eq. 27): ``delta_q <- clip(delta_q exp(xi_fit F_q + xi_suc S_q))``,
   ``F_q`` the mean rank score of scale ``q`` among each individual's candidates
   (+1 best, -1 worst), ``S_q`` the scale's smoothed success rate minus the mean.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from pydantic import Field, model_validator

from mtjo_bench.framework.loop import ranking
from mtjo_bench.framework.optimizer import Evaluated, Strategy, StrategyParams

__all__ = ["GeometricMutation", "GeometricMutationParams", "block_matrix", "block_risk", "pick_feasibility_first"]

log = logging.getLogger("mtjo_bench.strategies")

_PROBLEM_KEYS = ("obstacle", "cooperation", "smoothness")


class GeometricMutationParams(StrategyParams):
    w_obs: float = Field(0.35, ge=0.0, le=1.0, description="weight of the obstacle (terrain clearance) risk in R_k (Eq. 23)")
    w_coop: float = Field(0.25, ge=0.0, le=1.0, description="weight of the cooperation (inter-UAV distance) risk in R_k")
    w_smooth: float = Field(0.20, ge=0.0, le=1.0, description="weight of the smoothness (second difference) risk in R_k")
    w_elite: float = Field(0.20, ge=0.0, le=1.0, description="weight of the elite-deviation risk in R_k")
    b_stall: float = Field(0.3, ge=0.0, le=10.0, description="beta_1: weight of the block stagnation score Q_k in G_k (Eq. 24)")
    b_risk: float = Field(0.5, ge=0.0, le=10.0, description="beta_2: weight of the block risk R_k in G_k")
    b_ind: float = Field(0.2, ge=0.0, le=10.0, description="beta_3: weight of the individual stagnation flag P in G_k")
    threshold: float = Field(0.35, ge=0.0, le=10.0, description="a block is a mutation candidate when G_k exceeds this")
    block_stall_window: int = Field(5, ge=1, le=100_000, description="iterations without movement at which Q_k reaches 1")
    ind_stall_window: int = Field(3, ge=1, le=100_000, description="personal-best stall (iterations) that sets P = 1")
    max_blocks: int = Field(2, ge=1, le=1000, description="at most this many core blocks mutated per individual per iteration (Table 1: 2)")
    individual_fraction: float = Field(0.1, gt=0.0, le=1.0, description="at most ceil(fraction * N) individuals mutated per iteration (each costs len(scales) evaluations)")
    a_elite: float = Field(0.5, ge=0.0, le=10.0, description="a_e: weight of the elite-attraction direction (Eq. 25)")
    a_smooth: float = Field(0.2, ge=0.0, le=10.0, description="a_s: weight of the smoothness-recovery direction")
    a_avoid: float = Field(0.3, ge=0.0, le=10.0, description="a_o: weight of the avoidance direction (towards the lowest-hazard individual's block)")
    scales: list[float] = Field([0.02, 0.06, 0.14], min_length=1, max_length=10, description="initial step scales delta_q, fractions of the span (Table 1: 0.02, 0.06, 0.14)")
    scale_min_factor: float = Field(0.5, gt=0.0, le=1.0, description="delta_q is clipped to [scale_min_factor, scale_max_factor] times its initial value (0.5 and 2 keep the small, medium and large scales ordered)")
    scale_max_factor: float = Field(2.0, ge=1.0, le=100.0, description="upper clip factor of delta_q relative to its initial value")
    xi_fit: float = Field(0.1, ge=0.0, le=10.0, description="xi_1: weight of the candidate-ranking term in the scale update (Eq. 27)")
    xi_suc: float = Field(0.3, ge=0.0, le=10.0, description="xi_2: weight of the success-rate term in the scale update")
    success_memory: float = Field(0.1, gt=0.0, le=1.0, description="smoothing rate c of each scale's success rate, sr <- (1 - c) sr + c s (JADE's c)")
    neighbour_attenuation: float = Field(0.5, ge=0.0, le=1.0, description="zeta: neighbour blocks k-1, k+1 move by zeta times the core step (Eq. 28)")

    @model_validator(mode="after")
    def _check(self) -> "GeometricMutationParams":
        if any(not (0.0 < s <= 1.0) for s in self.scales):
            raise ValueError(f"scales must lie in (0, 1] (fractions of the span); got {self.scales}")
        w = (self.w_obs, self.w_coop, self.w_smooth, self.w_elite)
        if not math.isclose(sum(w), 1.0, abs_tol=1e-9):
            raise ValueError(f"w_obs + w_coop + w_smooth + w_elite must be 1; got {sum(w):.6g} from {w}")
        if self.a_elite + self.a_smooth + self.a_avoid <= 0:
            raise ValueError("a_elite + a_smooth + a_avoid must be positive")
        return self


def block_matrix(block_info, d: int) -> np.ndarray:
    """Block index matrix (K, s); ``None`` block info gives one block per variable."""
    if block_info is None:
        return np.arange(d)[:, None]
    sizes = {len(b) for b in block_info.blocks}
    if len(sizes) != 1 or 0 in sizes:
        raise ValueError(f"geometric_mutation needs equally sized, non-empty control blocks; got sizes {sorted(sizes)}")
    B = np.asarray(block_info.blocks, dtype=int)
    if B.min() < 0 or B.max() >= d:
        raise ValueError(f"block indices must lie in [0, {d}); got range [{B.min()}, {B.max()}]")
    return B


def pick_feasibility_first(f: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Column of the best candidate per row: least violation, ties by fitness (Eq. 29)."""
    return np.lexsort((f, v), axis=1)[:, 0]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-15)


def _neighbour_mean(Ub: np.ndarray) -> np.ndarray:
    """Mean of blocks k-1 and k+1, edges padded with the block itself; (n, K, s)."""
    P = np.concatenate([Ub[:, :1], Ub, Ub[:, -1:]], axis=1)
    return 0.5 * (P[:, :-2] + P[:, 2:])


def block_risk(p: GeometricMutationParams, Ub: np.ndarray, ub_best: np.ndarray,
               problem_risks) -> tuple[np.ndarray, np.ndarray | None]:
    """Composite block risk ``R`` (n, K) in [0, 1] and the hazard used by ``d_avoid``.

    ``Ub`` are the normalised blocks (n, K, s), ``ub_best`` the best's (K, s).
    Components absent from ``problem_risks`` are dropped and the weights renormalised.
    """
    n, K, s = Ub.shape
    comps: dict[str, np.ndarray] = {}
    for key in _PROBLEM_KEYS:
        if problem_risks is not None and key in problem_risks:
            r = np.asarray(problem_risks[key], dtype=float)
            if r.shape != (n, K):
                raise ValueError(f"block_risks()[{key!r}] has shape {r.shape}, expected {(n, K)}")
            comps[key] = np.clip(np.nan_to_num(r, nan=1.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    if "smoothness" not in comps:
        sd = Ub - _neighbour_mean(Ub)  # half the second difference
        comps["smoothness"] = np.clip(np.linalg.norm(sd, axis=-1) / math.sqrt(s), 0.0, 1.0)
    comps["elite"] = np.clip(np.linalg.norm(Ub - ub_best[None], axis=-1) / math.sqrt(s), 0.0, 1.0)
    weights = {"obstacle": p.w_obs, "cooperation": p.w_coop, "smoothness": p.w_smooth, "elite": p.w_elite}
    total = sum(weights[k] for k in comps)
    R = sum(weights[k] * comps[k] for k in comps) / total if total > 0 else np.zeros((n, K))
    hz = [k for k in ("obstacle", "cooperation") if k in comps]
    hw = sum(weights[k] for k in hz)
    hazard = sum(weights[k] * comps[k] for k in hz) / hw if hz and hw > 0 else None
    return np.clip(R, 0.0, 1.0), hazard


class GeometricMutation(Strategy):
    """Block-wise multiscale geometric mutation of risky or stalled control blocks (Eqs. 22-29)."""

    name = "geometric_mutation"
    references = ("the MTJO paper, Eqs. 22-29 (geometric multiscale adaptive mutation)",)
    Params = GeometricMutationParams
    requires = frozenset({"after_update"})

    def __init__(self, params: GeometricMutationParams) -> None:
        super().__init__(params)
        self.delta0 = np.asarray(params.scales, dtype=float)
        self.delta = self.delta0.copy()
        self.success = np.zeros_like(self.delta)
        self.last_selection: dict[int, tuple[int, ...]] = {}
        self._B: np.ndarray | None = None
        self._fallback = False
        self._prev: np.ndarray | None = None
        self._block_stall: np.ndarray | None = None

    def setup(self, state, ctx) -> None:
        info = ctx.block_info()
        risks = ctx.block_risks(state.X[:1]) if info is not None else None
        self._fallback = info is None or risks is None
        self._B = block_matrix(info, state.d)
        if self._fallback:
            self.stats["fallback"] = 1.0
            log.info(
                "geometric_mutation: problem %r offers no %s; falling back to one block per "
                "variable with smoothness and elite-deviation risk only",
                ctx.problem.name, "block info" if info is None else "block risks",
            )
        self._prev = state.X.copy()
        self._block_stall = np.zeros((state.n, self._B.shape[0]))
        # the bounds are fixed for the run: gather them per block once
        self._lower_b = state.lower[self._B]
        self._span_b = state.span[self._B]
        self.stats["scale_mean"] = float(self.delta.mean())

    # -- per iteration --------------------------------------------------------
    def _update_block_stall(self, state) -> None:
        B = self._B
        moved = np.any(np.abs(state.X[:, B] - self._prev[:, B]) > 1e-12 * self._span_b, axis=-1)
        self._block_stall = np.where(moved, 0.0, self._block_stall + 1.0)

    def normalised(self, state) -> tuple[np.ndarray, np.ndarray]:
        """Normalised blocks ``Ub`` (n, K, s) of the population and ``ub_best`` (K, s) of the best."""
        B = self._B
        return (state.X[:, B] - self._lower_b) / self._span_b, (state.best_x[B] - self._lower_b) / self._span_b

    def trigger_scores(self, state, ctx, norm=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Trigger score G (n, K), block risk R (n, K) and hazard (n, K) or None.

        ``norm``: :meth:`normalised` of ``state`` if already computed.
        """
        p: GeometricMutationParams = self.params
        Ub, ub_best = self.normalised(state) if norm is None else norm
        risks = None if self._fallback else ctx.block_risks(state.X)
        R, hazard = block_risk(p, Ub, ub_best, risks)
        Q = np.minimum(self._block_stall / p.block_stall_window, 1.0)
        P = (state.ind_stall >= p.ind_stall_window).astype(float)
        G = p.b_stall * Q + p.b_risk * R + p.b_ind * P[:, None]
        return G, R, hazard

    def select(self, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Individuals and their core blocks: rows ``idx`` (m,), block mask (m, K)."""
        p: GeometricMutationParams = self.params
        n, K = G.shape
        top = np.argsort(-G, axis=1, kind="stable")[:, : p.max_blocks]
        chosen = np.zeros_like(G, dtype=bool)
        np.put_along_axis(chosen, top, True, axis=1)
        chosen &= G > p.threshold
        score = np.where(chosen, G, -np.inf).max(axis=1)
        cand = np.flatnonzero(np.isfinite(score))
        limit = max(1, math.ceil(p.individual_fraction * n))
        idx = cand[np.argsort(-score[cand], kind="stable")[:limit]]
        return idx, chosen[idx]

    def directions(self, state, idx: np.ndarray, hazard: np.ndarray | None,
                   comparison: str, norm=None) -> np.ndarray:
        """Mutation directions m (m, K, s) in normalised coordinates (Eq. 25).

        The avoidance donor of block ``k`` is the individual with the lowest hazard
        there; ties go to the better individual under ``comparison`` (the run's rule).
        ``norm``: :meth:`normalised` of ``state`` if already computed.
        """
        p: GeometricMutationParams = self.params
        B = self._B
        Ub, ub_best = self.normalised(state) if norm is None else norm
        mine = Ub[idx]
        d_elite = _unit(ub_best[None] - mine)
        d_smooth = _unit(_neighbour_mean(mine) - mine)  # row-wise: only the chosen rows
        if hazard is not None:
            rank = np.empty(state.n)
            rank[ranking(state.fitness, state.violation, comparison)] = np.arange(state.n)
            donor = np.lexsort((np.broadcast_to(rank[:, None], hazard.shape), hazard), axis=0)[0]
            d_avoid = _unit(Ub[donor, np.arange(B.shape[0])][None] - mine)
        else:
            d_avoid = np.zeros_like(mine)
        return p.a_elite * d_elite + p.a_smooth * d_smooth + p.a_avoid * d_avoid

    def candidates(self, state, idx: np.ndarray, core: np.ndarray, m: np.ndarray) -> np.ndarray:
        """Candidate matrix (len(idx), S, d): one per scale (Eqs. 26, 28)."""
        p: GeometricMutationParams = self.params
        B = self._B
        K = B.shape[0]
        step = np.where(core[..., None], m, 0.0)  # (m, K, s), zero off the core blocks
        spread = step.copy()
        spread[:, 1:] += p.neighbour_attenuation * step[:, :-1]
        spread[:, :-1] += p.neighbour_attenuation * step[:, 1:]
        moves = spread * self._span_b[None]  # raw units, (m, K, s)
        S = self.delta.shape[0]
        C = np.repeat(state.X[idx][:, None, :], S, axis=1)
        flat = np.zeros((idx.shape[0], state.d))
        np.add.at(flat, (slice(None), B.reshape(-1)), moves.reshape(idx.shape[0], K * B.shape[1]))
        return C + self.delta[None, :, None] * flat[:, None, :]

    def after_update(self, state, ctx) -> None:
        self._update_block_stall(state)
        self.last_selection = {}
        if ctx.remaining == 0:
            self._prev = state.X.copy()
            return
        norm = self.normalised(state)
        G, _R, hazard = self.trigger_scores(state, ctx, norm)
        idx, core = self.select(G)
        if idx.size:
            m = self.directions(state, idx, hazard, ctx.comparison, norm)
            core = core & (np.linalg.norm(m, axis=-1) > 1e-12)  # no direction, no move
            live = core.any(axis=1)
            idx, core, m = idx[live], core[live], m[live]
        if idx.size == 0:
            self._prev = state.X.copy()
            return
        S = self.delta.shape[0]
        C = self.candidates(state, idx, core, m)
        ev = ctx.evaluate(C.reshape(-1, state.d))
        self.count("triggered_individuals", idx.size)
        self.count("triggered_blocks", int(core.sum()))
        self.count("evaluations", int(ev.evaluated.sum()))
        f = ev.fitness.reshape(-1, S)
        v = ev.violation.reshape(-1, S)
        order = np.lexsort((f, v), axis=1)  # feasibility first, then fitness (Eq. 29)
        pick = pick_feasibility_first(f, v)
        rows = np.arange(idx.size) * S + pick
        chosen = Evaluated(ev.X[rows], ev.ev.take(rows), ev.evaluated[rows])
        best_before = (state.best_f, state.best_v)
        taken = ctx.accept(idx, chosen)
        self.count("accepted", int(taken.sum()))
        self.count("best_improved", float(bool(ctx.better(state.best_f, state.best_v, *best_before))))
        rows, cols = np.nonzero(core)
        chosen_blocks: dict[int, list[int]] = {int(i): [] for i in idx.tolist()}
        for r, c in zip(idx[rows].tolist(), cols.tolist()):
            chosen_blocks[r].append(c)
        self.last_selection = {i: tuple(c) for i, c in chosen_blocks.items()}
        self._adapt(order, pick, taken, ev.evaluated.reshape(-1, S).all(axis=1))
        self._prev = state.X.copy()

    def _adapt(self, order: np.ndarray, pick: np.ndarray, taken: np.ndarray, complete: np.ndarray) -> None:
        """JADE-style scale update from candidate ranks and success rates (Eq. 27)."""
        p: GeometricMutationParams = self.params
        S = self.delta.shape[0]
        if not complete.any():
            return
        pos = np.empty_like(order)
        np.put_along_axis(pos, order, np.arange(S)[None, :], axis=1)
        score = 1.0 - 2.0 * pos / (S - 1) if S > 1 else np.zeros_like(pos, dtype=float)
        fit_term = score[complete].mean(axis=0)
        wins = np.zeros(S)
        np.add.at(wins, pick[complete & taken], 1.0)
        rate = wins / complete.sum()
        self.success = (1.0 - p.success_memory) * self.success + p.success_memory * rate
        suc_term = self.success - self.success.mean()
        self.delta = np.clip(
            self.delta * np.exp(p.xi_fit * fit_term + p.xi_suc * suc_term),
            self.delta0 * p.scale_min_factor, self.delta0 * p.scale_max_factor,
        )
        self.stats["scale_mean"] = float(self.delta.mean())
        for q, val in enumerate(self.delta):
            self.stats[f"scale_{q}"] = float(val)
