"""Every comparison optimizer clears random search on 10-D test functions by a clear margin.

Fixed seeds and budgets (N = 30, T = 150, seeds 1, 2 and 3; the median run is compared); measured values are in
``docs/optimizers.md``.  The margins are deliberately loose against the measured
numbers so that a broken update rule (not a lucky seed) is what fails them.

The functions are the textbook, unshifted forms (``shift = false``, optimum at the
centre of the box) the algorithms' papers report; moved off the centre (the default
instances), WOA and HHO no longer clear random search (``tests/test_test_functions.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from _optimizer_helpers import ALL_OPTIMIZERS, problem, run

SEEDS = (1, 2, 3)
#: an optimizer's median best-fitness over SEEDS must be below margin x random search's best
MARGIN = {"sphere": 1e-3, "rastrigin": 0.5, "rosenbrock": 1e-3}
STRONG = ("scipy_de", "pso", "hho", "woa", "tjo")


def _median(opt: str, prob_name: str, iterations: int) -> float:
    P = problem(prob_name, 10, shift=False)
    return float(np.median([run(opt, P, iterations=iterations, population=30, seed=s).agents[0].fitness for s in SEEDS]))


@pytest.fixture(scope="module")
def random_floor() -> dict[str, float]:
    return {p: min(run("random_search", problem(p, 10, shift=False), iterations=150, population=30, seed=s).agents[0].fitness
                   for s in SEEDS) for p in MARGIN}


#: optimizers whose runs here go with the slow tests (``pytest -m slow``, which CI runs):
#: nevergrad's ask/tell loop costs about 4 s per run (11 s per function); its contract,
#: golden-value and BBOB tests stay in the default selection
SLOW_OPTIMIZERS = {"nevergrad"}


@pytest.mark.parametrize(("opt", "prob_name"), [
    pytest.param(o, p, marks=[pytest.mark.slow] if o in SLOW_OPTIMIZERS else [], id=f"{o}-{p}")
    for o in ALL_OPTIMIZERS if o != "random_search" for p in sorted(MARGIN)])
def test_beats_random_search(opt, prob_name, random_floor):
    med = _median(opt, prob_name, 150)
    assert np.isfinite(med)
    assert med < MARGIN[prob_name] * random_floor[prob_name], (
        f"{opt} on {prob_name}: median best {med:.4g} vs random search {random_floor[prob_name]:.4g}"
    )


@pytest.mark.parametrize("opt", STRONG)
def test_strong_optimizers_reach_sphere_optimum(opt):
    # random search's best on this sphere ([-100, 100]^10) is ~6e3; the optimum is 0
    assert _median(opt, "sphere", 300) < 1e-4
