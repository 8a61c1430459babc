"""The ``mtjo-bench`` console script and ``python -m mtjo_bench``.

The framework's imports take a few tenths of a second; a Ctrl-C in that time is one
line and exit code 130, not the traceback of whichever import it interrupted.
"""

from __future__ import annotations

import sys


def main() -> int:
    try:
        from mtjo_bench.framework.cli import main as cli_main
    except KeyboardInterrupt:
        print("mtjo-bench: interrupted while starting; nothing was done", file=sys.stderr)
        return 130
    return cli_main()  # from here on the command answers Ctrl-C itself
