"""Golden regression values: best fitness of a short seeded run, per optimizer.

Setting: sphere 10-D, population 20, 30 iterations, ``default_rng(20260628)``, default
parameters.  A silent behaviour change of an update rule (draw order included) fails
these tests.  To regenerate on purpose, after a deliberate change::

    MTJO_REGEN_GOLDEN=1 python -m pytest tests/test_optimizers_golden.py

which rewrites ``tests/data/golden/<name>.json`` and skips the comparison; review the
diff of those files before committing them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from _optimizer_helpers import ALL_OPTIMIZERS, problem, run

GOLDEN = Path(__file__).parent / "data" / "golden"
SETTING = {"problem": "sphere", "dim": 10, "population": 20, "iterations": 30, "seed": 20260628}


def _measure(name: str) -> dict:
    out = run(name, problem(SETTING["problem"], SETTING["dim"], shift=False), iterations=SETTING["iterations"],
              population=SETTING["population"], seed=SETTING["seed"])
    return {"optimizer": name, **SETTING, "best_fitness": out.agents[0].fitness, "evaluations": out.evaluations}


@pytest.mark.parametrize("name", ALL_OPTIMIZERS)
def test_golden(name):
    got = _measure(name)
    path = GOLDEN / f"{name}.json"
    if os.environ.get("MTJO_REGEN_GOLDEN") == "1":
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(got, indent=2) + "\n", encoding="utf-8")
        pytest.skip(f"regenerated {path.name}")
    assert path.is_file(), f"missing {path}; create it with MTJO_REGEN_GOLDEN=1"
    want = json.loads(path.read_text(encoding="utf-8"))
    assert {k: want[k] for k in SETTING} == SETTING, "golden file was made with another setting"
    assert got["evaluations"] == want["evaluations"]
    assert got["best_fitness"] == pytest.approx(want["best_fitness"], rel=1e-12, abs=0.0)
