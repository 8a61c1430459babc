"""The committed replication (reports/paper/) rebuilds byte-identically from its committed results.

Every figure and number of the committed report must come from the committed results
(``results.jsonl.xz``, the archive form of the store) through the current code: the
database is rebuilt from a copy of the archive, the reporters the stored experiments name
are run on it, and every tracked file of the report tree is compared byte by byte.
A difference means the committed report is stale: regenerate it (README, "Reproducing
the paper replication").
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from mtjo_bench.framework.archive import ARCHIVE_NAME, load_archive
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.report import build_reports
from mtjo_bench.framework.store import ResultStore

HOST = get_host()

ROOT = Path(__file__).resolve().parents[1]
REPLICATION = ROOT / "reports" / "paper"
RESULTS = REPLICATION / ARCHIVE_NAME  # the committed, compact form of the results


def _tracked(folder: Path) -> list[Path]:
    """Files under ``folder`` that git tracks (the committed report), relative to it."""
    out = subprocess.run(["git", "ls-files", "-z", "--", str(folder)], cwd=ROOT, capture_output=True, check=True)
    return sorted(Path(p).relative_to(folder.relative_to(ROOT)) for p in out.stdout.decode().split("\0") if p)


def _stored_with_analysis(folder: Path) -> bool:
    with ResultStore(folder, create=False) as store:
        return all("analysis" in store.experiment_config(e) for e in store.experiments())


@pytest.mark.slow
def test_committed_report_rebuilds_byte_identically(tmp_path):
    if not RESULTS.is_file() or shutil.which("git") is None:
        pytest.skip("no committed replication results, or no git to list the tracked report files")
    copy = tmp_path / "paper"
    copy.mkdir()
    shutil.copy2(RESULTS, copy / RESULTS.name)
    load_archive(copy)  # results.sqlite, as every command rebuilds it from the archive
    assert _stored_with_analysis(copy), ("the committed replication was stored before experiment files had "
                                         "[analysis]: regenerate reports/paper (README)")
    discussion = REPLICATION / "discussion.md"
    if discussion.exists():
        shutil.copy2(discussion, copy / discussion.name)
    build_reports(copy, host=HOST)
    tracked = [p for p in _tracked(REPLICATION) if p.name not in (RESULTS.name, "discussion.md")]
    assert tracked, "nothing of the report is tracked"
    missing = [str(p) for p in tracked if not (copy / p).is_file()]
    differ = [str(p) for p in tracked if (copy / p).is_file() and (copy / p).read_bytes() != (REPLICATION / p).read_bytes()]
    assert missing == [] and differ == [], (
        f"the committed report is not what the committed results give: {len(missing)} missing, "
        f"{len(differ)} different (first: {(missing + differ)[:5]}); regenerate reports/paper")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "fleets", "bbob"])
def test_committed_results_hold_the_experiment_files_as_they_are(tmp_path, name):
    """Rerunning a committed report's command must leave its archive as it is: the definitions
    stored in it are those the experiment files resolve to now (the paper archive lacked a
    report option added to its files later, so the README's rerun rewrote it)."""
    import json

    from mtjo_bench.framework.config import load_experiment
    from mtjo_bench.framework.experiment import _stored_config

    folder = ROOT / "reports" / name
    if not (folder / ARCHIVE_NAME).is_file():
        pytest.skip(f"no committed archive in reports/{name}")
    shutil.copy2(folder / ARCHIVE_NAME, tmp_path / ARCHIVE_NAME)
    load_archive(tmp_path)
    with ResultStore(tmp_path, create=False) as store:
        sources = dict(store.conn.execute("SELECT name, source FROM experiments").fetchall())
        stored = {exp: store.experiment_config(exp) for exp in sources}
    assert sources
    for exp, source in sources.items():
        now = json.loads(json.dumps(_stored_config(load_experiment(ROOT / source, host=HOST))))
        assert now == stored[exp], f"reports/{name}: {exp} ({source}) changed since it was run: rerun its command"
