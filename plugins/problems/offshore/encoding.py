"""Path encoding (Section 4.4): local frame, key points, spline as a linear operator.

Per UAV the local frame translates by the start ``S`` and rotates about z by
``theta = atan2(yT - yS, xT - xS)``, so ``S -> T`` lies on the x' axis (Eq. 48).
``K`` key points sit at fixed x' fractions ``k / (K + 1)`` of ``L = |S T|_xy``; the
decision vector is their y' (first ``K`` entries) then their z' (last ``K``).
A cubic spline (not-a-knot) through start, key points and goal, as a function of
x', is linear in the knot values, so sampling it at ``M`` x' positions is a fixed
(M, K + 2) matrix.  Folding in the inverse frame transform gives one affine map
``decision vector -> world points``: decoding a population is one matrix product.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .fleet import UAV

__all__ = ["spline_matrix", "LocalFrame", "PathEncoding"]


def spline_matrix(n_key: int, at: np.ndarray) -> np.ndarray:
    """(len(at), K + 2) matrix of the not-a-knot cubic spline through K + 2 knots.

    Knots sit at fractions ``0, 1/(K+1), ..., 1``; ``at`` are fractions in [0, 1].
    Row ``m`` holds the weights of the knot values in the spline's value at ``at[m]``.
    The caller gets its own copy of a matrix computed once per ``(K, at)`` in a process
    (a generated fleet builds hundreds of encodings with the same few).
    """
    at = np.ascontiguousarray(at, dtype=float)
    return _spline_matrix(int(n_key), at.tobytes()).copy()


@functools.lru_cache(maxsize=64)
def _spline_matrix(n_key: int, at: bytes) -> np.ndarray:
    from scipy.interpolate import CubicSpline  # not at plugin discovery: only a built problem needs it

    knots = np.linspace(0.0, 1.0, n_key + 2)
    B = CubicSpline(knots, np.eye(n_key + 2), axis=0, bc_type="not-a-knot")(np.frombuffer(at, dtype=float))
    B.flags.writeable = False
    return B


@dataclass(frozen=True)
class LocalFrame:
    origin: np.ndarray  # (3,)
    theta: float

    @classmethod
    def of(cls, uav: UAV) -> "LocalFrame":
        d = uav.goal - uav.start
        return cls(uav.start.copy(), float(np.arctan2(d[1], d[0])))

    def to_local(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, float) - self.origin
        c, s = np.cos(self.theta), np.sin(self.theta)
        out = p.copy()
        out[..., 0] = c * p[..., 0] + s * p[..., 1]
        out[..., 1] = -s * p[..., 0] + c * p[..., 1]
        return out

    def to_world(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, float)
        c, s = np.cos(self.theta), np.sin(self.theta)
        out = p.copy()
        out[..., 0] = c * p[..., 0] - s * p[..., 1]
        out[..., 1] = s * p[..., 0] + c * p[..., 1]
        return out + self.origin


class PathEncoding:
    """Affine maps from one UAV's decision vectors (n, 2K) to world points.

    Attributes
    ----------
    knot_fractions : ndarray (K + 2,)
        x' fractions of start, key points and goal.
    sample_fractions : ndarray (M,)
        x' fractions of the path samples (``linspace(0, 1, M)``).
    """

    def __init__(self, uav: UAV, n_key: int, n_samples: int, zone_samples: int) -> None:
        self.uav = uav
        self.n_key = K = n_key
        self.n_samples = n_samples
        self.frame = LocalFrame.of(uav)
        self.length_xy = float(np.hypot(*(uav.goal - uav.start)[:2]))
        self.goal_local = self.frame.to_local(uav.goal)
        self.knot_fractions = np.linspace(0.0, 1.0, K + 2)
        self.sample_fractions = np.linspace(0.0, 1.0, n_samples)
        self.B = B = spline_matrix(K, self.sample_fractions)  # (M, K + 2)
        self.A, self.c = self._affine(B, self.sample_fractions)
        self.zone_fractions = np.arange(zone_samples) / zone_samples
        # each path sample belongs to the nearest knot; blocks are the key knots 1..K
        nearest = np.abs(self.sample_fractions[:, None] - self.knot_fractions[None, :]).argmin(1)
        self.block_mask = (nearest[:, None] == np.arange(1, K + 1)[None, :])  # (M, K)
        #: block (0..K-1) of every sample, -1 for the samples nearest the start or goal
        self.block_of = np.where((nearest >= 1) & (nearest <= K), nearest - 1, -1)

    def _affine(self, B: np.ndarray, frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fold spline weights ``B`` (Q, K+2) and the frame into ``X @ A + c`` -> (n, 3Q).

        The output is coordinate-major: columns ``[x_0..x_Q-1, y_0.., z_0..]``, so each
        coordinate of a population is a contiguous (n, Q) block for the cost code.
        """
        K, Q = self.n_key, B.shape[0]
        c_, s_ = np.cos(self.frame.theta), np.sin(self.frame.theta)
        Bk = B[:, 1:K + 1]  # (Q, K) weights of the key points
        xl = frac * self.length_xy
        zl = B[:, K + 1] * self.goal_local[2]  # start knot is 0 in the local frame
        A = np.zeros((2 * K, 3, Q))
        A[:K, 0, :] = -s_ * Bk.T
        A[:K, 1, :] = c_ * Bk.T
        A[K:, 2, :] = Bk.T
        c = np.empty((3, Q))
        c[0] = self.frame.origin[0] + c_ * xl
        c[1] = self.frame.origin[1] + s_ * xl
        c[2] = self.frame.origin[2] + zl
        return A.reshape(2 * K, 3 * Q), c.reshape(3 * Q)

    def decode_coords(self, X: np.ndarray) -> np.ndarray:
        """World path samples, coordinate-major: shape (n, 3, M)."""
        X = np.atleast_2d(X)
        return (X @ self.A + self.c).reshape(X.shape[0], 3, -1)

    def decode(self, X: np.ndarray) -> np.ndarray:
        """World path samples, shape (n, M, 3)."""
        return np.ascontiguousarray(self.decode_coords(X).transpose(0, 2, 1))

    def decode_zone_coords(self, X: np.ndarray, coords: np.ndarray | None = None) -> np.ndarray:
        """Samples inserted along every segment, coordinate-major: (n, 3, (M - 1) * s).

        Sample ``i * s + j`` is ``P_i + (j / s) (P_{i+1} - P_i)``; pass ``coords``
        (``decode_coords(X)``) to reuse decoded paths.
        """
        C = self.decode_coords(X) if coords is None else coords
        d = np.diff(C, axis=2)
        out = C[:, :, :-1, None] + d[:, :, :, None] * self.zone_fractions
        return out.reshape(C.shape[0], 3, -1)

    def decode_zone_samples(self, X: np.ndarray) -> np.ndarray:
        """Samples inserted along every segment, shape (n, (M - 1) * s, 3)."""
        return np.ascontiguousarray(self.decode_zone_coords(X).transpose(0, 2, 1))

    def key_points_local(self, X: np.ndarray) -> np.ndarray:
        """Knots (start, key points, goal) in the local frame, shape (n, K + 2, 3)."""
        X = np.atleast_2d(X)
        n, K = X.shape[0], self.n_key
        P = np.zeros((n, K + 2, 3))
        P[:, :, 0] = self.knot_fractions * self.length_xy
        P[:, 1:K + 1, 1] = X[:, :K]
        P[:, 1:K + 1, 2] = X[:, K:]
        P[:, K + 1, 2] = self.goal_local[2]
        return P
