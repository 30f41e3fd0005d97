"""Analytic 3-DoF leg kinematics (abduction about x, hip and knee about y).

Hip frame: origin at the abduction joint, axes of the trunk. Chain of leg i with side s_i:
rotate by q_abd about x; offset (0, s_i * l1, 0); rotate by q_hip about y; thigh (0, 0, -l2);
rotate by q_knee about y; calf (0, 0, -l3) to the foot-sphere centre.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax.robots.spec import LEG_SIDE, RobotSpec


def _sides() -> jax.Array:
    return jnp.asarray(np.array(LEG_SIDE, np.float32))


def leg_fk(q: jax.Array, robot: RobotSpec) -> jax.Array:
    """Foot positions in the hip frames.

    Args:
      q: (4, 3) joint angles (abduction, hip, knee) per leg (rad).
      robot: link lengths.

    Returns:
      (4, 3) foot-centre positions (m).
    """
    l1, l2, l3 = robot.abduction_offset, robot.thigh_length, robot.calf_length
    q_abd, q_hip, q_knee = q[:, 0], q[:, 1], q[:, 2]
    x = -l2 * jnp.sin(q_hip) - l3 * jnp.sin(q_hip + q_knee)
    z_sag = -l2 * jnp.cos(q_hip) - l3 * jnp.cos(q_hip + q_knee)
    y_sag = _sides() * l1
    c, s = jnp.cos(q_abd), jnp.sin(q_abd)
    return jnp.stack([x, c * y_sag - s * z_sag, s * y_sag + c * z_sag], axis=-1)


def leg_ik(p: jax.Array, robot: RobotSpec) -> jax.Array:
    """Joint angles that place each foot at ``p``; unreachable targets give the closest pose.

    Takes the branch with the foot below the thigh axis and the knee bent backwards
    (q_knee < 0), which is unique over the locomotion workspace.

    Args:
      p: (4, 3) foot-centre targets in the hip frames (m).
      robot: link lengths and joint limits.

    Returns:
      (4, 3) joint angles (rad), clipped to the robot's joint limits.
    """
    l1, l2, l3 = robot.abduction_offset, robot.thigh_length, robot.calf_length
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    side_l1 = _sides() * l1
    # Sagittal-plane depth below the thigh after abduction (negative: the foot is below).
    z_sag = -jnp.sqrt(jnp.maximum(y**2 + z**2 - l1**2, 1e-8))
    q_abd = jnp.arctan2(z, y) - jnp.arctan2(z_sag, side_l1)
    q_abd = jnp.mod(q_abd + jnp.pi, 2.0 * jnp.pi) - jnp.pi
    cos_knee = (x**2 + z_sag**2 - l2**2 - l3**2) / (2.0 * l2 * l3)
    q_knee = -jnp.arccos(jnp.clip(cos_knee, -1.0, 1.0))
    a = l2 + l3 * jnp.cos(q_knee)
    b = l3 * jnp.sin(q_knee)
    q_hip = jnp.arctan2(-x, -z_sag) - jnp.arctan2(b, a)
    q = jnp.stack([q_abd, q_hip, q_knee], axis=-1)
    return jnp.clip(q, jnp.asarray(robot.joint_lower), jnp.asarray(robot.joint_upper))
