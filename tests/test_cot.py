"""Mechanical power and cost of transport against hand computations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.analysis.cot import cost_of_transport, mechanical_power


def test_mechanical_power_by_hand():
    tau = np.zeros(12)
    dq = np.zeros(12)
    tau[[0, 4, 11]] = [2.0, -3.0, 1.5]
    dq[[0, 4, 11]] = [5.0, 2.0, -4.0]
    tau[7] = 10.0  # torque without motion does no work
    # |2*5| + |-3*2| + |1.5*-4| = 10 + 6 + 6
    np.testing.assert_allclose(mechanical_power(tau, dq), 22.0, rtol=1e-6)


def test_mechanical_power_batched():
    rng = np.random.default_rng(0)
    tau, dq = rng.normal(size=(6, 3, 12)), rng.normal(size=(6, 3, 12))
    p = jax.jit(mechanical_power)(tau, dq)
    assert p.shape == (6, 3)
    np.testing.assert_allclose(p, np.abs(tau * dq).sum(-1), rtol=1e-5)


def test_cost_of_transport_by_hand():
    power = np.array([100.0, 140.0, 120.0])  # mean 120 W
    speed = np.array([0.9, 1.1, 1.0])  # mean 1 m/s
    # 120 / (12 kg * 10 m/s^2 * 1 m/s) = 1
    np.testing.assert_allclose(cost_of_transport(power, speed, mass=12.0, g=10.0), 1.0, rtol=1e-6)
    # Per episode along axis 0, with a (T, N) batch; default g.
    power2 = np.stack([power, 2 * power], axis=1)
    speed2 = np.stack([speed, 0.5 * speed], axis=1)
    cot = cost_of_transport(power2, speed2, mass=12.0)
    np.testing.assert_allclose(cot, [120 / (12 * 9.81), 240 / (12 * 9.81 * 0.5)], rtol=1e-6)
    # axis=1 averages the other way.
    np.testing.assert_allclose(cost_of_transport(power2.T, speed2.T, 12.0, axis=1), cot, rtol=1e-6)


def test_cot_from_joint_data_and_vmap_over_mass():
    tau = jnp.ones((10, 12)) * 2.0
    dq = jnp.ones((10, 12)) * 0.5
    p = mechanical_power(tau, dq)  # 12 W every sample
    cot = jax.vmap(lambda m: cost_of_transport(p, jnp.full(10, 2.0), m))(jnp.array([6.0, 12.0]))
    np.testing.assert_allclose(cot, [12 / (6 * 9.81 * 2), 12 / (12 * 9.81 * 2)], rtol=1e-5)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="same shape"):
        mechanical_power(np.zeros((3, 12)), np.zeros((3, 11)))
    with pytest.raises(ValueError, match="same shape"):
        cost_of_transport(np.zeros(5), np.zeros(4), 12.0)
    with pytest.raises(ValueError, match="mass"):
        cost_of_transport(np.ones(5), np.ones(5), 0.0)
