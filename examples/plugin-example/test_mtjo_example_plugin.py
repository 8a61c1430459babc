"""The plugin's own test: the framework's contract checks, in one call."""

from mtjo_bench.testing import assert_plugin


def test_gaussian_es_keeps_the_framework_contract():
    assert_plugin("gaussian_es")  # shape, bounds, exact counting, determinism, comparison rule, inf/NaN
