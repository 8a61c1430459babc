"""Built-in experiment, environment and fleet files (package data ``mtjo_bench.scenarios``).

This folder holds TOML only; it is a package so that a wheel carries it and
:mod:`mtjo_bench.framework.library` finds it by name.  ``mtjo-bench scenarios`` lists it.
"""
