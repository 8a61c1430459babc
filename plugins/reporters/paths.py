"""Path data of a case's best runs, for the path figures and the path-length table.

Works with any problem plugin that offers ``environment`` (``.terrain.height``,
``.wind.velocity``, ``.zones``, ``.extent``), ``fleet`` and ``decode(X, agent)``
(``offshore_uav`` does).  The problem is rebuilt from the stored run configuration
exactly as a worker builds it; the paths are decoded from the stored best decision
vectors, lengths and the synchronized arrival time come from the run's stored
``describe()`` summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from mtjo_bench.framework.registry import Registry
from mtjo_bench.framework.stats import best_runs

__all__ = ["PathData", "path_data", "distance_series"]


@dataclass
class PathData:
    environment: Any
    fleet: Any
    #: label -> one (samples, 3) world path per UAV (best run of that label)
    paths: dict[str, list[np.ndarray]] = field(default_factory=dict)
    #: label -> pair name -> (time in h, distance in km)
    distances: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    #: label -> {"names", "lengths", "arrival_time", "windows_intersect", "arrival_window"} of the best run
    summaries: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: pair name -> (safety, communication) distance limits of that pair
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: the labels without a feasible run: their best run (lowest total; where every total is infinite, least violation) violates a constraint
    infeasible: list[str] = field(default_factory=list)


def distance_series(paths: list[np.ndarray], names: list[str], arrival_time: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Distance of every UAV pair at each sample index k, placed at time k / (M - 1) * arrival_time.

    The problem compares sample k of one UAV with sample k of another (synchronized
    progress), so this is the distance its separation constraint sees.
    """
    out = {}
    m = paths[0].shape[0]
    t = np.linspace(0.0, arrival_time, m)
    for i in range(len(paths)):
        for j in range(i + 1, len(paths)):
            out[f"{names[i]}-{names[j]}"] = (t, np.linalg.norm(paths[i] - paths[j], axis=-1))
    return out


def path_data(details: pd.DataFrame, totals: pd.DataFrame, problems: Registry) -> PathData | None:
    """Path data of one case (``run_details`` and ``run_totals`` rows of one experiment and
    problem), or None when the problem has no environment or decoder, or nothing ran.

    ``problems`` is the problem registry the stored configuration's problem is rebuilt from.
    """
    ok = details[details["status"] == "ok"]
    if ok.empty or totals.empty:
        return None
    cfg = ok.iloc[0]["config"].problem
    if cfg.name not in problems:
        return None
    problem = problems.get(cfg.name).obj.from_params(cfg.params)
    if not all(hasattr(problem, a) for a in ("environment", "fleet", "decode")):
        return None
    data = PathData(problem.environment, problem.fleet)
    names = problem.agent_names()
    for i in range(problem.n_agents):
        for j in range(i + 1, problem.n_agents):
            data.limits[f"{names[i]}-{names[j]}"] = tuple(float(v) for v in problem.fleet.pair_limits(i, j))
    by_key = ok.set_index(["label", "run"])
    expected = getattr(problem, "final_checks", ())  # checks this build's final verdict makes
    order = list(dict.fromkeys(totals.sort_values("position", kind="stable")["label"]))
    best = best_runs(totals).set_index("label").loc[order].reset_index()
    for rec in best.itertuples(index=False):
        row = by_key.loc[(rec.label, rec.run)]
        agents = sorted(row["agents"], key=lambda a: a["agent"])
        paths = [problem.decode(np.asarray(a["best_x"], float)[None, :], a["agent"])[0] for a in agents]
        names = [a["name"] for a in agents]
        data.paths[rec.label] = paths
        if not bool(rec.feasible):
            data.infeasible.append(rec.label)
        summary = row["summary"]
        if "uavs" in summary and "arrival_time" in summary:
            t_arr = float(summary["arrival_time"])
            data.summaries[rec.label] = {"names": names, "lengths": [float(u["length"]) for u in summary["uavs"]],
                                         "arrival_time": t_arr, "feasible": bool(rec.feasible),
                                         # older stores lack the two: their windows were taken to intersect
                                         "windows_intersect": bool(summary.get("windows_intersect", True)),
                                         "arrival_window": summary.get("arrival_window"),
                                         # the UAVs whose flight between two samples meets the terrain
                                         "terrain_between": [u["name"] for u in summary["uavs"]
                                                             if not u.get("checks", {}).get("terrain_between_samples", True)],
                                         # stored by a build whose final check did not test that flight yet
                                         "between_unchecked": "terrain_between_samples" in expected and any(
                                             "terrain_between_samples" not in u.get("checks", {}) for u in summary["uavs"])}
            if len(paths) > 1:
                data.distances[rec.label] = distance_series(paths, names, t_arr)
    return data
