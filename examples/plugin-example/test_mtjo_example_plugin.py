"""The plugin's own tests: the framework's contract checks, one call per plugin."""

from mtjo_bench.testing import assert_plugin


def test_gaussian_es_keeps_the_framework_contract():
    assert_plugin("gaussian_es")  # shape, bounds, exact counting, determinism, comparison rule, inf/NaN


def test_spring_design_keeps_the_framework_contract():
    assert_plugin("spring_design")  # bounds, shapes, determinism, violations >= 0, some random row scorable, counting, storable, optimum
