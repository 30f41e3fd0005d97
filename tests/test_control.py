"""Joint PD law and its torque clipping."""

import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.control import PDGains, pd_torque


def test_pd_matches_hand_computation_and_clips():
    limit = jnp.full(12, 20.0)
    q_des = jnp.linspace(-0.5, 0.5, 12)
    q = jnp.zeros(12)
    dq = jnp.linspace(1.0, -1.0, 12)
    tau = pd_torque(q_des, q, dq, PDGains(), limit)
    expected = np.clip(100 * np.asarray(q_des) - 2 * np.asarray(dq), -20, 20)
    np.testing.assert_allclose(tau, expected, rtol=1e-6)
    assert float(jnp.max(jnp.abs(tau))) == pytest.approx(20.0)
    assert float(pd_torque(jnp.ones(12), q, jnp.zeros(12), PDGains(kp=10.0), limit)[0]) == pytest.approx(10.0)


def test_pd_rejects_negative_gains():
    with pytest.raises(ValueError, match="non-negative"):
        PDGains(kp=-1.0)
