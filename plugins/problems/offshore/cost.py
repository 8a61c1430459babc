"""Cost settings of Eq. 37 and the path geometry the report uses.

``C = w1 Cl + w2 Cl Cr + w3 Cs + w4 Cv + w5 Ct + w6 Cd``; ``Ct`` is 0 or ``+inf``,
so a path touching the terrain has fitness ``+inf`` whenever ``w5 > 0``.  The cost
itself is computed by the compiled kernel (``kernel.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["COMPONENTS", "VIOLATIONS", "TOUCH", "CostSettings", "segment_geometry"]

#: violation added per path point that touches the terrain exactly (km), so that
#: ``z == Z(x, y)`` is infeasible (Eq. 46 says "at or below") with a positive degree
TOUCH = 1e-6

#: the named components of an evaluation, in the kernel's column order.  The first six
#: are the terms of Eq. 37; the others are the constraint families (terrain, zones,
#: heading/climb limits, inter-UAV safety and communication distance, arrival-time
#: window), and a row's violation degree is their sum.
COMPONENTS = (
    "length", "smoothness", "wind", "zone", "terrain", "distance",
    "violation_terrain", "violation_zone", "violation_limits", "violation_safety",
    "violation_communication", "time_gap",
)
#: the constraint-family components
VIOLATIONS = COMPONENTS[6:]


@dataclass(frozen=True)
class CostSettings:
    weights: tuple[float, float, float, float, float, float]
    wind_a: float
    wind_b: float
    climb_cost: str = "both"  # "change", "angle" or "both"


def segment_geometry(C: np.ndarray):
    """Segments, lengths, horizontal turn and climb angles of paths ``C`` (n, 3, M).

    Returns ``(dx, dy, dz)`` each (n, M-1), ``seg_len`` (n, M-1), ``turn`` (n, M-2)
    in [0, pi] (Eq. 39, on the Oxy projection) and ``climb`` (n, M-1) in
    [-pi/2, pi/2] (Eq. 40).
    """
    d = np.diff(C, axis=2)
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    h2 = dx * dx + dy * dy
    seg_len = np.sqrt(h2 + dz * dz)
    cross = dx[:, :-1] * dy[:, 1:] - dy[:, :-1] * dx[:, 1:]
    dot = dx[:, :-1] * dx[:, 1:] + dy[:, :-1] * dy[:, 1:]
    turn = np.arctan2(np.abs(cross), dot)
    climb = np.arctan2(dz, np.sqrt(h2))
    return (dx, dy, dz), seg_len, turn, climb
