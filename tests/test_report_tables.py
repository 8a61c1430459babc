"""Report tables and headlines built from small hand-made frames: what they print in edge cases."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from mtjo_bench.plugins.reporters import tables as T


def _totals(values: dict[str, list[float]], problem: str = "p") -> pd.DataFrame:
    rows = []
    for pos, (lab, vals) in enumerate(values.items()):
        for r, v in enumerate(vals):
            rows.append({"experiment": "e", "problem": problem, "position": pos, "label": lab, "run": r,
                         "total": v, "feasible": math.isfinite(v), "evaluations": 10, "wall_time": 0.1})
    return pd.DataFrame(rows)


def test_ablation_improvement_is_positive_for_a_lower_mean_when_costs_are_negative():
    totals = _totals({"B": [-100.0, -100.0], "V": [-110.0, -110.0], "W": [-90.0, -90.0]})
    t = T.ablation_table(totals, {"B": (), "V": ("g",), "W": ("g",)}, ["g"], "B", "k", "t")
    imp = t.frame.set_index("Variant")["Improvement over B (%)"]
    assert imp["V"] == pytest.approx(10.0) and imp["W"] == pytest.approx(-10.0)
    assert T.fmt(imp["B"]) == "0.0000" and not str(T.to_markdown(t.frame)).count("-0.0000")


def test_fmt_prints_negative_zero_as_zero():
    assert T.fmt(-0.0) == "0.0000" and T.fmt(np.float64(-0.0)) == "0.0000"
