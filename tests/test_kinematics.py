"""IK/FK round trips over the workspace, for both robots and both body sides."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.kinematics import leg_fk, leg_ik
from cpgrl_jax.robots import ROBOTS, get_robot


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_fk_of_ik_is_identity(name):
    robot = get_robot(name)
    key = jax.random.PRNGKey(1)
    lo, hi = jnp.array([-0.5, -0.5, -2.4]), jnp.array([0.5, 1.6, -1.0])
    q = jax.random.uniform(key, (500, 4, 3), minval=lo, maxval=hi)
    targets = jax.vmap(leg_fk, (0, None))(q, robot)
    q_ik = jax.vmap(leg_ik, (0, None))(targets, robot)
    np.testing.assert_allclose(jax.vmap(leg_fk, (0, None))(q_ik, robot), targets, atol=1e-5)
    # The IK takes the branch with the foot below the thigh axis (z < 0 in the abducted
    # frame), the locomotion workspace; there the joint angles are unique.
    below = np.asarray(robot.thigh_length * jnp.cos(q[..., 1]) + robot.calf_length * jnp.cos(q[..., 1] + q[..., 2])) > 0.05
    assert below.mean() > 0.8
    np.testing.assert_allclose(np.asarray(q_ik)[below], np.asarray(q)[below], atol=1e-4)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_ik_of_pattern_targets(name):
    """Foot targets of the CPG pattern (strides up to 0.18 m around the nominal height) are reached."""
    robot = get_robot(name)
    x = jnp.linspace(-0.18, 0.18, 7)
    z = -robot.nominal_foot_height + jnp.linspace(-0.01, 0.07, 5)
    xx, zz = jnp.meshgrid(x, z)
    sides = jnp.array([1.0, -1.0, 1.0, -1.0]) * robot.abduction_offset
    p = jnp.stack([jnp.broadcast_to(xx.ravel()[:, None], (35, 4)), jnp.broadcast_to(sides, (35, 4)),
                   jnp.broadcast_to(zz.ravel()[:, None], (35, 4))], axis=-1)
    q = jax.vmap(leg_ik, (0, None))(p, robot)
    np.testing.assert_allclose(jax.vmap(leg_fk, (0, None))(q, robot), p, atol=1e-5)


def test_ik_clips_to_joint_limits_and_stays_finite():
    robot = get_robot("go1")
    far = jnp.tile(jnp.array([[0.0, 0.0, -2.0]]), (4, 1))  # beyond reach
    q = leg_ik(far, robot)
    assert jnp.all(jnp.isfinite(q))
    assert jnp.all(q >= jnp.asarray(robot.joint_lower) - 1e-6) and jnp.all(q <= jnp.asarray(robot.joint_upper) + 1e-6)
    np.testing.assert_allclose(q[:, 2], robot.joint_upper[2], atol=1e-6)  # knee as straight as allowed
