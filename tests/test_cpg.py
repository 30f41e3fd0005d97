"""Oscillators, coupling, action rescaling and pattern formation against independent math."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.cpg import (COUPLINGS, GAIT_OFFSETS, ActionRanges, CPGParams, CPGState, PatternParams, foot_targets,
                           integrate, leg_phase_lags, phase_bias_matrix, rescale, split_action)
from cpgrl_jax.cpg.oscillator import initial_state
from cpgrl_jax.robots import get_robot


def _state(r, theta):
    z = jnp.zeros(4)
    return CPGState(r=jnp.asarray(r, jnp.float32), dr=z, theta=jnp.asarray(theta, jnp.float32), dtheta=z)


def test_amplitude_converges_to_mu_without_overshoot():
    params = CPGParams(gait="none")
    mu = jnp.array([1.0, 1.3, 1.7, 2.0])
    _, traj = integrate(_state(jnp.zeros(4), jnp.zeros(4)), mu, jnp.full(4, 10.0), params, 300)
    np.testing.assert_allclose(traj.r[-1], mu, atol=1e-4)
    assert jnp.all(traj.r <= mu[None] + 1e-6)  # critically damped: monotone approach
    assert jnp.all(jnp.diff(traj.r, axis=0) >= -1e-6)
    # Closed form of the critically damped response: r(t) = mu (1 - (1 + a t / 2) exp(-a t / 2)).
    t = 0.05
    expected = mu * (1 - (1 + 75 * t) * np.exp(-75 * t))
    np.testing.assert_allclose(traj.r[49], expected, rtol=0.05)


@pytest.mark.parametrize("gait", sorted(GAIT_OFFSETS))
def test_coupled_phases_lock_to_gait_offsets(gait):
    params = CPGParams(gait=gait)
    lags = leg_phase_lags(gait)
    for seed in range(3):
        theta0 = jax.random.uniform(jax.random.PRNGKey(seed), (4,), maxval=2 * np.pi)
        final, _ = integrate(_state(jnp.full(4, 1.5), theta0), jnp.full(4, 1.5), jnp.full(4, 2 * np.pi * 2.0),
                             params, 8000)
        lag = np.mod(np.asarray(final.theta[0] - final.theta), 2 * np.pi)
        err = np.angle(np.exp(1j * (lag - lags)))
        np.testing.assert_allclose(err, 0.0, atol=0.02)


def test_walk_is_a_lateral_sequence():
    """Events (phase crossing 0) come in the order FL, HR, FR, HL, a quarter cycle apart."""
    lags = leg_phase_lags("walk")
    order = [["FL", "FR", "HL", "HR"][i] for i in np.argsort(lags)]
    assert order == ["FL", "HR", "FR", "HL"]
    np.testing.assert_allclose(np.sort(lags), [0, np.pi / 2, np.pi, 3 * np.pi / 2], atol=1e-6)


def test_phase_bias_matrix_is_eq19():
    a, b, c = GAIT_OFFSETS["trot"]
    expected = np.array([[0, -a, -b, -c], [a, 0, a - b, a - c], [b, b - a, 0, b - c], [c, c - a, c - b, 0]])
    np.testing.assert_allclose(phase_bias_matrix("trot"), expected, atol=1e-6)


def test_uncoupled_oscillators_keep_their_own_frequency():
    params = CPGParams(gait="none")
    omega = jnp.array([5.0, 10.0, 15.0, 20.0])
    final, traj = integrate(_state(jnp.full(4, 1.5), jnp.zeros(4)), jnp.full(4, 1.5), omega, params, 100)
    np.testing.assert_allclose(traj.dtheta[-1], omega, rtol=1e-6)
    np.testing.assert_allclose(final.theta, np.mod(omega * 0.1, 2 * np.pi), atol=1e-4)


def test_initial_state_and_bad_names():
    s = initial_state(jax.random.PRNGKey(0), CPGParams(gait="trot"))
    assert jnp.all((s.r >= 0) & (s.r <= 0.1))
    np.testing.assert_allclose(np.mod(s.theta[0] - s.theta, 2 * np.pi), leg_phase_lags("trot"), atol=1e-6)
    assert set(COUPLINGS) == {"walk", "trot", "pace", "bound", "pronk", "none"}
    with pytest.raises(ValueError, match="unknown gait"):
        CPGParams(gait="gallop")
    with pytest.raises(ValueError, match="dt"):
        CPGParams(dt=0.0)


def test_rescale_and_split_action():
    np.testing.assert_allclose(rescale(jnp.array([-1.0, 0.0, 1.0, 3.0]), 1.0, 2.0), [1.0, 1.5, 2.0, 2.0])
    ranges = ActionRanges()
    mu, omega, x_off = split_action(jnp.concatenate([jnp.ones(4), -jnp.ones(4), jnp.zeros(4)]), ranges)
    np.testing.assert_allclose(mu, 2.0)
    np.testing.assert_allclose(omega, 0.0)
    np.testing.assert_allclose(x_off, 0.0, atol=1e-7)
    _, _, x_off8 = split_action(jnp.zeros(8), ranges)
    np.testing.assert_allclose(x_off8, 0.0)
    with pytest.raises(ValueError, match="shape"):
        split_action(jnp.zeros(5), ranges)
    with pytest.raises(ValueError, match="low < high"):
        ActionRanges(omega=(10.0, 5.0))


def test_pattern_formation():
    robot = get_robot("go1")
    params = PatternParams()
    theta = jnp.array([0.0, np.pi / 2, np.pi, 3 * np.pi / 2])
    feet = foot_targets(jnp.full(4, 2.0), theta, jnp.zeros(4), robot, params, mu_range=(1.0, 2.0))
    d, h = params.step_length, robot.nominal_foot_height
    np.testing.assert_allclose(feet[:, 0], [-d, 0.0, d, 0.0], atol=1e-6)
    np.testing.assert_allclose(feet[:, 2], [-h, -h + params.ground_clearance, -h, -h - params.ground_penetration],
                               atol=1e-6)
    np.testing.assert_allclose(feet[:, 1], np.array([1, -1, 1, -1]) * robot.abduction_offset, atol=1e-7)
    zero_stride = foot_targets(jnp.ones(4), theta, jnp.full(4, 0.05), robot, params, mu_range=(1.0, 2.0))
    np.testing.assert_allclose(zero_stride[:, 0], -0.05, atol=1e-6)  # only the offset remains
