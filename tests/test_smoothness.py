"""Saturation and step-to-step change of policy actions against hand-computed values."""

import numpy as np
import pytest

from cpgrl_jax.analysis.smoothness import SmoothnessConfig, action_smoothness

DT = 0.01  # s, the policy rate


def test_bang_bang_saturates_and_a_sine_does_not():
    t = np.arange(400) * DT
    bang = np.where(np.sin(2 * np.pi * 1.0 * t) >= 0.0, 1.0, -1.0)  # 1 Hz: switches every 50 steps
    amplitude, freq = 0.9, 2.0
    sine = amplitude * np.sin(2 * np.pi * freq * t)
    s = action_smoothness(np.stack([bang, sine], axis=-1), np.ones(t.shape, bool))
    np.testing.assert_allclose(np.asarray(s.saturated), [1.0, 0.0])
    switches = np.count_nonzero(np.diff(bang))
    assert switches == 7
    # sin(w t') - sin(w t) = 2 cos(w (t + t') / 2) sin(w dt / 2): |diff| = 2 A sin(w dt / 2) |cos(w (t + dt / 2))|,
    # whose mean over whole periods tends to 2 A sin(w dt / 2) * 2 / pi.
    w = 2 * np.pi * freq
    sine_jump = np.mean(2 * amplitude * np.sin(w * DT / 2) * np.abs(np.cos(w * (t[:-1] + DT / 2))))
    assert sine_jump == pytest.approx(2 * amplitude * np.sin(w * DT / 2) * 2 / np.pi, rel=5e-3)
    np.testing.assert_allclose(np.asarray(s.jump), [2.0 * switches / 399, sine_jump], rtol=1e-5)
    assert float(s.saturated_all) == pytest.approx(0.5)
    assert float(s.jump_all) == pytest.approx(np.mean(np.asarray(s.jump)), rel=1e-6)


def test_raw_samples_are_clipped_and_dead_steps_left_out():
    actions = np.array([[3.0], [-0.5], [0.995], [0.0], [7.0], [-9.0]])  # a Gaussian policy's raw samples
    live = np.array([True, True, True, True, False, False])  # the episode ended after step 3
    s = action_smoothness(actions, live)
    assert float(s.saturated_all) == pytest.approx(2 / 4)  # 3.0 -> 1.0 and 0.995
    assert float(s.jump_all) == pytest.approx((1.5 + 1.495 + 0.995) / 3)
    at_bound = action_smoothness(actions, live, SmoothnessConfig(saturation=1.0))
    assert float(at_bound.saturated_all) == pytest.approx(1 / 4)  # only the clipped 3.0


def test_pooled_over_episodes_and_nan_without_live_steps():
    actions = np.zeros((5, 2, 3))
    actions[:, 1] = 1.0  # episode 1 saturated throughout, episode 0 at rest
    live = np.ones((5, 2), bool)
    live[2:, 0] = False
    s = action_smoothness(actions, live)
    np.testing.assert_allclose(np.asarray(s.saturated), 5 / 7)
    np.testing.assert_allclose(np.asarray(s.jump), 0.0)
    none = action_smoothness(actions, np.zeros((5, 2), bool))
    assert np.isnan(np.asarray(none.saturated)).all() and np.isnan(float(none.jump_all))
    one_step = action_smoothness(actions, np.eye(5, 2, dtype=bool))  # no two consecutive live steps
    assert np.isnan(float(one_step.jump_all)) and float(one_step.saturated_all) == pytest.approx(0.5)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="saturation"):
        SmoothnessConfig(saturation=0.0)
    with pytest.raises(ValueError, match="same leading shape"):
        action_smoothness(np.zeros((5, 3)), np.ones(4, bool))
    with pytest.raises(ValueError, match="same leading shape"):
        action_smoothness(np.zeros(5), np.ones(5, bool))
