"""The committed report trees stay small: under 15 MB in all, no HTML or SVG (built on demand)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 15_000_000  # bytes, as `git ls-files reports | xargs du -ch` counts them (4 KiB blocks)


def _tracked() -> list[Path]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "ls-files", "-z", "--", "reports"], cwd=ROOT, capture_output=True, check=True)
    return [ROOT / p for p in out.stdout.decode().split("\0") if p]


def test_the_committed_reports_stay_under_15_mb_on_disk():
    files = [p for p in _tracked() if p.is_file()]
    assert files, "no committed report"
    blocks = sum(-(-p.stat().st_size // 4096) * 4096 for p in files)
    assert blocks < LIMIT, f"reports/ holds {blocks / 1e6:.1f} MB on disk (limit 15 MB): commit less, build the rest"


def test_no_html_svg_table_or_database_file_is_committed():
    bad = [p.relative_to(ROOT).as_posix() for p in _tracked()
           if p.suffix in (".html", ".svg", ".sqlite") or "/report/tables/" in p.as_posix()]
    assert bad == []
