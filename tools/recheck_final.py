"""Run the current final check (the problem's ``describe``) again on the best plans stored in a folder.

    python tools/recheck_final.py reports/fleets > recheck.md
    python tools/recheck_final.py reports/paper --by-problem   # one row per problem too

A run's verdict is stored when the run finishes, by the code of that day. When a later
version checks more (the offshore problem now also tests the straight flight between two
path samples against the terrain), the stored verdicts of earlier runs do not change. This
tool rebuilds each run's problem from its stored configuration, decodes its stored best
plan, calls ``describe`` again and counts, per experiment, label and comparison rule, the
runs declared feasible then and now. It reads the store and writes nothing.
"""

from __future__ import annotations

import argparse
import collections
import json

import numpy as np

from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.store import ResultStore


def recheck(folder: str, by_problem: bool = False) -> list[dict]:
    host = get_host()
    details = ResultStore(folder, create=False).run_details()
    details = details[details["status"] == "ok"]
    problems: dict[str, object] = {}
    rows: dict[tuple, collections.Counter] = collections.defaultdict(collections.Counter)
    for rec in details.itertuples(index=False):
        pc = rec.config.problem
        key = json.dumps([pc.name, pc.params], sort_keys=True, default=str)
        if key not in problems:
            problems[key] = host.registry("problem").get(pc.name).obj.from_params(pc.params)
        team = [np.asarray(a["best_x"], float) for a in sorted(rec.agents, key=lambda a: a["agent"])]
        now = problems[key].describe(team)
        if "feasible" not in rec.summary or "feasible" not in now:
            continue  # a problem without a final verdict
        c = rows[(rec.experiment, rec.problem if by_problem else "", rec.label, rec.config.comparison.name)]
        c["runs"] += 1
        c["then"] += bool(rec.summary["feasible"])
        c["now"] += bool(now["feasible"])
    return [{"experiment": e, "problem": prob, "label": lab, "rule": rule, **dict(c)}
            for (e, prob, lab, rule), c in sorted(rows.items())]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="a results folder (its results.sqlite, or the archive beside it)")
    parser.add_argument("--by-problem", action="store_true", help="one row per problem of each experiment too")
    args = parser.parse_args()
    rows = recheck(args.folder, args.by_problem)
    problem = "problem | " if args.by_problem else ""
    print(f"| experiment | {problem}label | rule | runs | feasible as stored | feasible now |")
    print("|---|---|---|---|---|---|" + ("---|" if args.by_problem else ""))
    for r in rows:
        cell = f"{r['problem']} | " if args.by_problem else ""
        print(f"| {r['experiment']} | {cell}{r['label']} | {r['rule']} | {r['runs']} | {r['then']} | {r['now']} |")
    total = collections.Counter()
    for r in rows:
        total.update({k: r[k] for k in ("runs", "then", "now")})
    print(f"| all | {'| ' if args.by_problem else ''}| | {total['runs']} | {total['then']} | {total['now']} |")


if __name__ == "__main__":
    main()
