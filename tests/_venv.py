"""Throw-away virtual environments for tests that install packages.

A test never installs into (or removes from) the environment running it.  It
creates a venv under ``tmp_path`` instead, which sees the running environment's
packages read-only, so installing into it needs no network and no copy of the
dependencies:

* ``inherit="all"``: the running environment's site folders are processed as site
  folders, ``.pth`` files included, so an editable mtjo-bench is importable too (a
  plugin installed into the venv finds the framework it was written for);
* ``inherit="packages"``: the same folders as plain path entries, after the venv's
  own: their ``.pth`` files are not run, so an editable install's import hook stays
  off and a wheel installed into the venv is the mtjo-bench that imports (its
  dependencies, numba and the rest, still come from the running environment).  Its
  own ``dist-info`` comes first on the path, so its entry points win.
"""

from __future__ import annotations

import os
import site
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

__all__ = ["TempVenv"]


class TempVenv:
    """A venv in ``root`` with ``python``, ``pip_install`` and ``run``."""

    def __init__(self, root: Path, *, inherit: str = "all") -> None:
        if inherit not in ("all", "packages"):
            raise ValueError(f"inherit must be 'all' or 'packages', not {inherit!r}")
        self.root = Path(root)
        self.inherit = inherit
        venv.EnvBuilder(system_site_packages=True, with_pip=False, symlinks=os.name != "nt").create(self.root)
        bindir = "Scripts" if os.name == "nt" else "bin"
        self.bin = self.root / bindir
        self.python = self.bin / ("python.exe" if os.name == "nt" else "python")
        # the running environment's site folders, after the venv's own
        purelib = Path(subprocess.run(
            [self.python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True, capture_output=True, text=True).stdout.strip())
        dirs = [d for d in dict.fromkeys([sysconfig.get_paths()["purelib"], *site.getsitepackages()])
                if Path(d) != purelib]
        if inherit == "all":  # processed as site folders: their .pth files (an editable install) run
            lines = "".join(f"import site; site.addsitedir({d!r})\n" for d in dirs)
        else:  # plain path entries: no .pth file of theirs runs
            lines = "".join(f"{d}\n" for d in dirs)
        (purelib / "_mtjo_test_inherit.pth").write_text(lines, encoding="utf-8")

    def pip_install(self, *args: str | Path, timeout: float = 1800) -> subprocess.CompletedProcess:
        """``pip install ARGS`` into this venv, run by the current pip (the venv has none of its own)."""
        cmd = [sys.executable, "-m", "pip", "--python", str(self.python), "install", "--quiet",
               "--disable-pip-version-check", *map(str, args)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0:
            raise AssertionError(f"pip install failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        return proc

    def environ(self) -> dict[str, str]:
        """The environment for this venv's processes: no PYTHONPATH or VIRTUAL_ENV of the caller,
        COLUMNS=200, MPLBACKEND=Agg, and for a venv with its own mtjo-bench (``inherit="packages"``)
        a numba cache under the venv: the kernel compiled for its install path stays in the test's
        temporary folder, not in the user's ``~/.cache/mtjo-bench/numba`` (one folder per venv path)."""
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        env.update(COLUMNS="200", MPLBACKEND="Agg")
        if self.inherit == "packages":
            env["NUMBA_CACHE_DIR"] = str(self.root / "numba-cache")
        return env

    def run(self, *args: str | Path, cwd: Path | None = None, check: bool = True,
            timeout: float = 1800) -> subprocess.CompletedProcess:
        """``python -m mtjo_bench ARGS`` in this venv (:meth:`environ`)."""
        proc = subprocess.run([self.python, "-m", "mtjo_bench", *map(str, args)], capture_output=True,
                              text=True, cwd=cwd, env=self.environ(), timeout=timeout)
        if check and proc.returncode != 0:
            raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
        return proc
