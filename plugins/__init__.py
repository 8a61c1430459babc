"""Built-in plugins of mtjo-bench, registered through the ``mtjo_bench`` entry points."""
