r"""Levy-flight steps by Mantegna's algorithm, shared by HHO and FTO.

For an index ``beta`` in (0, 2], Mantegna (1994) draws ``u ~ N(0, sigma_u^2)`` and
``v ~ N(0, 1)`` and returns ``u / |v|^(1 / beta)``, with

``sigma_u = ( Gamma(1 + beta) sin(pi beta / 2)
             / (Gamma((1 + beta) / 2) beta 2^((beta - 1) / 2)) )^(1 / beta)``

(``sigma_u = 0.6966`` for ``beta = 1.5``).  Callers apply their own scale factor.
"""

from __future__ import annotations

from math import gamma, pi, sin

import numpy as np

__all__ = ["mantegna_sigma", "levy_steps"]


def mantegna_sigma(beta: float) -> float:
    """Standard deviation ``sigma_u`` of the numerator in Mantegna's algorithm."""
    if not 0.0 < beta <= 2.0:
        raise ValueError(f"Levy index beta must lie in (0, 2]; got {beta}")
    num = gamma(1.0 + beta) * sin(pi * beta / 2.0)
    den = gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return float((num / den) ** (1.0 / beta))


def levy_steps(rng: np.random.Generator, shape: tuple[int, ...], beta: float) -> np.ndarray:
    """Unscaled Levy steps of the given shape: ``u`` is drawn first, then ``v``."""
    u = rng.standard_normal(shape) * mantegna_sigma(beta)
    v = rng.standard_normal(shape)
    return u / np.abs(v) ** (1.0 / beta)
