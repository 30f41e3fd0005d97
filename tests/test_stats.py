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


def _bootstrap(hits, totals, seed=0, **kw):
    import jax

    from cpgrl_jax.analysis.stats import bootstrap_share_interval
    return tuple(np.asarray(x) for x in bootstrap_share_interval(np.asarray(hits), np.asarray(totals),
                                                                  jax.random.PRNGKey(seed), **kw))


def test_bootstrap_of_identical_units_has_no_spread():
    low, high = _bootstrap(np.tile([[3, 0, 6]], (20, 1)), np.full(20, 6))
    np.testing.assert_allclose(low, [0.5, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(high, [0.5, 0.0, 1.0], atol=1e-6)


def test_bootstrap_of_independent_trials_near_wilson():
    rng = np.random.default_rng(0)
    hits = (rng.random(400) < 0.3).astype(int)[:, None]  # 400 units of one trial each
    low, high = _bootstrap(hits, np.ones(400), resamples=4000)
    w_low, w_high = wilson_interval(hits.sum(), 400)
    assert abs(low[0] - w_low) < 0.01 and abs(high[0] - w_high) < 0.01


def test_bootstrap_wider_when_an_episode_s_windows_agree():
    # 40 episodes of 10 windows, 120 hits in all: spread evenly (3 per episode) vs all-or-nothing (12 episodes of 10)
    even = _bootstrap(np.full((40, 1), 3), np.full(40, 10))
    clumped = _bootstrap(np.r_[np.full(12, 10), np.zeros(28)][:, None], np.full(40, 10))
    assert even[0][0] == pytest.approx(0.3) and even[1][0] == pytest.approx(0.3)
    assert clumped[0][0] < 0.2 and clumped[1][0] > 0.4


def test_bootstrap_no_windows_is_nan_and_is_deterministic():
    assert np.all(np.isnan(_bootstrap(np.zeros((5, 2)), np.zeros(5))))
    hits, totals = np.arange(10)[:, None], np.full(10, 9)
    np.testing.assert_equal(_bootstrap(hits, totals, seed=3), _bootstrap(hits, totals, seed=3))


@pytest.mark.parametrize("shape, kw, match", [((5, 1), {"level": 1.0}, "level"),
                                              ((5, 1), {"resamples": 0}, "resamples"), ((5,), {}, "hits must be")])
def test_bootstrap_bad_input_names_the_problem(shape, kw, match):
    with pytest.raises(ValueError, match=match):
        _bootstrap(np.zeros(shape), np.ones(5), **kw)
