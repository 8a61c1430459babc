"""``python -m mtjo_bench`` runs the command-line interface."""

from mtjo_bench._console import main

raise SystemExit(main())
