"""``python -m mtjo_bench`` runs the command-line interface."""

from mtjo_bench.framework.cli import main

raise SystemExit(main())
