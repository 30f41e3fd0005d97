"""Each r1/r2 term against a hand computation."""

import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax import rewards


def test_forward_progress_is_capped_and_penalises_overshoot():
    assert float(rewards.forward_progress(jnp.array(0.005), 0.01)) == pytest.approx(0.005)
    assert float(rewards.forward_progress(jnp.array(0.02), 0.01)) == pytest.approx(0.01)
    assert float(rewards.forward_progress(jnp.array(0.02), 0.01, overshoot_weight=2.0)) == pytest.approx(0.01 - 0.02)
    assert float(rewards.forward_progress(jnp.array(-0.01), 0.01)) == pytest.approx(-0.01)


def test_velocity_tracking_kernel():
    assert float(rewards.velocity_tracking(jnp.array(1.0), jnp.array(1.0))) == pytest.approx(1.0)
    assert float(rewards.velocity_tracking(jnp.array(1.0), jnp.array(0.5))) == pytest.approx(np.exp(-0.25 / 0.25))


def test_power_terms():
    tau = jnp.array([1.0, -2.0, 3.0] * 4)
    dq = jnp.array([2.0, 1.0, -1.0] * 4)
    dq_prev = jnp.array([1.0, 1.0, 1.0] * 4)
    assert float(rewards.mechanical_power(tau, dq)) == pytest.approx(4 * (2 + 2 + 3))
    assert float(rewards.printed_power(tau, dq, dq_prev)) == pytest.approx(abs(4 * (1 * 1 + 0 + 3 * -2)))


def test_orientation_and_contact_force():
    assert float(rewards.orientation_deviation(jnp.array(0.3), jnp.array(0.4))) == pytest.approx(0.5)
    assert float(rewards.orientation_deviation(jnp.array(0.0), jnp.array(0.3), jnp.array(0.4))) == pytest.approx(0.5)
    forces = jnp.array([100.0, 200.0, 250.0, 0.0])
    assert float(rewards.contact_force_excess(forces, 180.0)) == pytest.approx(20.0 + 70.0)


def test_flat_weights_are_table4_and_validated():
    w = rewards.FlatRewardWeights()
    assert (w.progress, w.velocity, w.power, w.orientation) == (0.03, 0.03, -0.00001, -0.02)
    with pytest.raises(ValueError, match="power_mode"):
        rewards.FlatRewardWeights(power_mode="electrical")
    with pytest.raises(ValueError, match="orientation is a penalty weight and must be <= 0, got 0.02"):
        rewards.FlatRewardWeights(orientation=0.02)
    with pytest.raises(ValueError, match="progress_overshoot must be >= 0, got -1"):
        rewards.FlatRewardWeights(progress_overshoot=-1.0)


def test_passive_power_is_viscous_plus_dry_friction_dissipation():
    dq = np.array([[2.0, -1.0, 0.0], [0.5, 0.5, -3.0]])
    b, f = np.array([0.1, 2.0, 1.0]), np.array([0.2, 0.0, 0.5])
    expected = [0.1 * 4 + 0.2 * 2 + 2.0 * 1, 0.1 * 0.25 + 0.2 * 0.5 + 2.0 * 0.25 + 1.0 * 9 + 0.5 * 3]
    np.testing.assert_allclose(rewards.passive_power(dq, b, f), expected, rtol=1e-6)
