"""Wilson score intervals against their definition and closed forms."""

import math

import numpy as np
import pytest

from cpgrl_jax.analysis.stats import Z_95, wilson_interval


def test_bounds_solve_the_defining_equation():
    k, n = np.array([1, 7, 32, 47, 63]), 64
    low, high = wilson_interval(k, n)
    p_hat = k / n
    for p in (low, high):  # (p_hat - p)^2 = z^2 p (1 - p) / n at both ends
        np.testing.assert_allclose((p_hat - p) ** 2, Z_95 ** 2 * p * (1 - p) / n, rtol=1e-9)
    assert np.all((low < p_hat) & (p_hat < high))


def test_closed_forms_at_none_and_all():
    z2 = Z_95 ** 2
    low, high = wilson_interval([0, 64], 64)
    np.testing.assert_allclose([low[0], high[0]], [0.0, z2 / (64 + z2)])  # 0 of 64: 0-5.7%
    np.testing.assert_allclose([low[1], high[1]], [64 / (64 + z2), 1.0])
    assert high[0] == pytest.approx(0.0566, abs=1e-4)


def test_symmetric_in_successes_and_failures():
    k = np.arange(0, 257)
    low, high = wilson_interval(k, 256)
    low_r, high_r = wilson_interval(256 - k, 256)
    np.testing.assert_allclose(low, 1 - high_r, atol=1e-12)
    np.testing.assert_allclose(high, 1 - low_r, atol=1e-12)


def test_exact_binomial_coverage_near_95_percent():
    n = 64
    k = np.arange(n + 1)
    low, high = wilson_interval(k, n)
    for p in (0.1, 0.3, 0.5, 0.9):
        pmf = np.array([math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in k])
        coverage = float(np.sum(pmf[(low <= p) & (p <= high)]))
        assert 0.92 <= coverage <= 0.98, (p, coverage)


def test_wider_with_fewer_trials_and_larger_z():
    (low64, high64), (low256, high256) = wilson_interval(32, 64), wilson_interval(128, 256)
    assert high64 - low64 > high256 - low256
    low_z, high_z = wilson_interval(32, 64, z=2.576)
    assert low_z < low64 and high_z > high64


@pytest.mark.parametrize("k, n, z, match", [(1, 0, Z_95, "trials"), (5, 4, Z_95, "successes"),
                                            (-1, 4, Z_95, "successes"), (1, 4, 0.0, "z")])
def test_bad_input_names_the_problem(k, n, z, match):
    with pytest.raises(ValueError, match=match):
        wilson_interval(k, n, z)
