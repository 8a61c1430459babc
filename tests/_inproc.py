"""The command line run inside the test process.

A new interpreter costs each CLI call one to two seconds of imports on the 2-core
machine, and most CLI tests only check what a command prints and what it leaves on
disk.  ``cli_here`` calls the console script's own function, ``main``, with the same
arguments and captures what it writes, so a test reads the same exit code, stdout
and stderr as from a subprocess.  An exception that ``main`` lets through (which a
real process would print as a traceback) propagates and fails the test.

What needs a process of its own keeps one: a plugin environment on PYTHONPATH, a
kill, two processes on one folder, the installed console script itself
(``tests/test_cli.py`` runs the real script for the one-line errors).
"""

from __future__ import annotations

import contextlib
import io
import subprocess

from mtjo_bench.framework.cli import main


def cli_here(*args: object) -> subprocess.CompletedProcess:
    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:  # argparse's own usage errors
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    return subprocess.CompletedProcess(["mtjo-bench", *argv], code, out.getvalue(), err.getvalue())
