"""Measure crash safety with real processes: kill -9 trials, two concurrent runs, orphans.

Usage::

    nice -n 10 python tools/crash_trials.py --trials 10 --work /tmp/crash-trials > trials.md

1. A reference: one uninterrupted serial run of the experiment.
2. Kill trials, per executor (serial, process with 2 workers): start ``mtjo-bench run``,
   send SIGKILL to the CLI process alone at a random moment (seeded) while runs are
   in flight, record which of its child processes are still running 60 s later
   (orphans), rerun the same command, then check: every run stored exactly once,
   every run ``ok``, ``PRAGMA integrity_check`` = ``ok``, and every stored result
   (per-agent fitness, best positions, strategy counters, summary, histories)
   bit-identical to the reference.
3. Concurrency trials: two ``run`` processes started together on one folder; the sum
   of the "N run(s) done" they print must be the number of runs, each run stored once,
   bit-identical to the reference.

Prints a Markdown table per part; exit status 1 if any check failed.
Linux only (child processes are found through /proc).
"""

from __future__ import annotations

import argparse
import os
import random
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

PY = sys.executable

CONFIG = """\
name = "trials"
runs = 6
seed = 424242
population = 30

[budget]
iterations = 300

[[problems]]
name = "rastrigin"
params = {{ dim = 20 }}

[[problems]]
name = "rosenbrock"
params = {{ dim = 20 }}

[[algorithms]]
label = "TJO"
optimizer = "tjo"

[[algorithms]]
label = "PSO"
optimizer = "pso"

[[algorithms]]
label = "RS"
optimizer = "random_search"
"""


def cmd(cfg: Path, out: Path, executor: str) -> list[str]:
    extra = ["--jobs", "2"] if executor == "process" else []
    return [PY, "-m", "mtjo_bench.framework.cli", "run", str(cfg), "--out", str(out), "--executor", executor,
            "--quiet", "--no-report", *extra]


def stored(db: Path) -> dict[str, tuple]:
    """key -> (status, agents_json, summary_json, histories...) and the duplicate count."""
    con = sqlite3.connect(db)
    try:
        runs = con.execute("SELECT key, status, agents_json, summary_json FROM runs").fetchall()
        hist: dict[str, list[str]] = {}
        for key, agent, h in con.execute("SELECT key, agent, history_json FROM histories ORDER BY key, agent"):
            hist.setdefault(key, []).append(h)
    finally:
        con.close()
    return {k: (s, a, m, tuple(hist.get(k, []))) for k, s, a, m in runs}


def check(db: Path, ref: dict[str, tuple]) -> dict[str, object]:
    con = sqlite3.connect(db)
    try:
        n, distinct = con.execute("SELECT COUNT(*), COUNT(DISTINCT key) FROM runs").fetchone()
        integrity = con.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        con.close()
    got = stored(db)
    return {
        "runs": n, "once": n == distinct == len(ref), "integrity": integrity,
        "all_ok": all(v[0] == "ok" for v in got.values()),
        "identical": got == ref,
    }


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def descendants(pid: int) -> list[int]:
    """Children, their children, ... (pool workers are children of the fork server)."""
    out, todo = [], [pid]
    while todo:
        kids = children(todo.pop())
        out += kids
        todo += kids
    return out


def running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def count_runs(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(db, timeout=1)
        try:
            return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10, help="kill trials per executor")
    ap.add_argument("--concurrent", type=int, default=3, help="concurrency trials")
    ap.add_argument("--work", type=Path, required=True, help="scratch folder (emptied)")
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args()
    shutil.rmtree(args.work, ignore_errors=True)
    args.work.mkdir(parents=True)
    cfg = args.work / "trials.toml"
    cfg.write_text(CONFIG.replace("{{", "{").replace("}}", "}"))
    rnd = random.Random(args.seed)
    failures = 0

    t0 = time.perf_counter()
    ref_out = args.work / "reference"
    subprocess.run(cmd(cfg, ref_out, "serial"), check=True, capture_output=True)
    ref_time = time.perf_counter() - t0
    ref = stored(ref_out / "results.sqlite")
    total = len(ref)
    print(f"reference: {total} runs, serial, {ref_time:.1f} s wall (load {os.getloadavg()[0]:.1f})\n")

    print("| executor | trial | killed after (s) | runs stored when killed | children alive 60 s after | "
          "after rerun: runs | each once | all ok | integrity | bit-identical |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for executor in ("serial", "process"):
        for trial in range(1, args.trials + 1):
            out = args.work / f"{executor}-{trial}"
            db = out / "results.sqlite"
            proc = subprocess.Popen(cmd(cfg, out, executor), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            # kill at a random point after the first run is stored and before the last
            target = rnd.randint(1, int(total * 0.8))
            start = time.perf_counter()
            while count_runs(db) < target and proc.poll() is None:
                time.sleep(0.05)
            time.sleep(rnd.uniform(0.0, 0.3))
            kids = descendants(proc.pid)  # workers are children of the fork server
            if proc.poll() is not None:
                print(f"| {executor} | {trial} | - | finished before the kill: trial not counted | | | | | | |")
                continue
            killed_after = time.perf_counter() - start
            before = count_runs(db)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            deadline = time.monotonic() + 60
            while any(running(p) for p in kids) and time.monotonic() < deadline:
                time.sleep(0.2)
            alive = [p for p in kids if running(p)]
            for p in alive:  # leave nothing behind for the next trial
                os.kill(p, signal.SIGKILL)
            subprocess.run(cmd(cfg, out, executor), check=True, capture_output=True)
            r = check(db, ref)
            good = r["once"] and r["all_ok"] and r["integrity"] == "ok" and r["identical"] and not alive
            failures += not good
            print(f"| {executor} | {trial} | {killed_after:.1f} | {before} | {len(alive)} of {len(kids)} | "
                  f"{r['runs']} | {r['once']} | {r['all_ok']} | {r['integrity']} | {r['identical']} |")

    print("\n| concurrency trial | 'done' printed by the two processes | sum | runs stored | each once | "
          "bit-identical |")
    print("|---|---|---|---|---|---|")
    for trial in range(1, args.concurrent + 1):
        out = args.work / f"concurrent-{trial}"
        procs = [subprocess.Popen(cmd(cfg, out, ex), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for ex in ("process", "serial")]
        outs = [p.communicate() for p in procs]
        done = []
        for (so, se), p in zip(outs, procs):
            m = re.search(r"(\d+) run\(s\) done", " ".join(so.split()))
            done.append(int(m.group(1)) if m else f"exit {p.returncode}: {se.strip()[-200:]}")
        r = check(out / "results.sqlite", ref)
        nums = [d for d in done if isinstance(d, int)]
        good = len(nums) == 2 and sum(nums) == total and r["once"] and r["identical"]
        failures += not good
        print(f"| {trial} | {done[0]} + {done[1]} | {sum(nums)} | {r['runs']} | {r['once']} | {r['identical']} |")
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}; checks failed: {failures}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
