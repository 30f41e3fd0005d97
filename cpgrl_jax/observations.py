"""Observation layouts, each defined once.

``PROPRIO_LAYOUT`` lists the blocks of our blind (proprioceptive) observation in order with their sizes and
scales; every env builds its observation with ``proprioception`` and appends its task blocks (command, terrain).
``AUTHORS_LAYOUT`` is the 128-value observation of the authors' gap code (``authors_observation``), which the gap
env offers as ``GapEnvConfig.obs_layout="authors"``. Both keep our leg order FL, FR, HL, HR in every block
(``cpgrl_jax.policies.deeptransition`` reorders the authors' CPG blocks for their own network).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from cpgrl_jax.cpg.oscillator import CPGState

PROPRIO_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("gravity_in_base", 3, "unit vector of gravity in the base frame"),
    ("base_linear_velocity", 3, "base frame, m/s * 0.5"),
    ("base_angular_velocity", 3, "base frame, rad/s * 0.25"),
    ("joint_position", 12, "q - q_standing, rad"),
    ("joint_velocity", 12, "rad/s * 0.05"),
    ("foot_contact", 4, "1 if the foot's normal force > threshold"),
    ("cpg_amplitude", 4, "r - 1.5"),
    ("cpg_amplitude_rate", 4, "dr * 0.05 (1/s)"),
    ("cpg_phase_cos", 4, "cos(theta)"),
    ("cpg_phase_sin", 4, "sin(theta)"),
    ("cpg_phase_rate", 4, "dtheta / 40 (rad/s)"),
)
"""(name, size, meaning/scale) of each block; followed by the previous action (A) and task blocks."""

PROPRIO_SIZE = sum(size for _, size, _ in PROPRIO_LAYOUT)


def proprioception(
    gravity_in_base: jax.Array,
    lin_vel_base: jax.Array,
    ang_vel_base: jax.Array,
    q_rel: jax.Array,
    dq: jax.Array,
    contact: jax.Array,
    cpg: CPGState,
) -> jax.Array:
    """Concatenates the blocks of PROPRIO_LAYOUT, scaled to about unit range; returns (PROPRIO_SIZE,)."""
    return jnp.concatenate([
        gravity_in_base,
        0.5 * lin_vel_base,
        0.25 * ang_vel_base,
        q_rel,
        0.05 * dq,
        contact.astype(jnp.float32),
        cpg.r - 1.5,
        0.05 * cpg.dr,
        jnp.cos(cpg.theta),
        jnp.sin(cpg.theta),
        cpg.dtheta / 40.0,
    ])


def add_noise(key: jax.Array, x: jax.Array, scale: float | jax.Array) -> jax.Array:
    """x + U(-scale, scale) noise, elementwise (scale 0 returns x unchanged)."""
    return x + scale * jax.random.uniform(key, x.shape, minval=-1.0, maxval=1.0)


AUTHORS_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("base_linear_velocity", 3, "base frame, m/s * 2"),
    ("base_angular_velocity", 3, "base frame, rad/s * 0.25"),
    ("gravity_in_base", 3, "unit vector of gravity in the base frame"),
    ("command", 3, "(v_x * 2, v_y * 2, yaw rate * 0.25): (command, 0, clip(-0.5 yaw, -1, 1)), a heading hold"),
    ("joint_position", 12, "q - (0, 0.785, -1.57) per leg, rad"),
    ("joint_velocity", 12, "rad/s * 0.05"),
    ("previous_action", 12, "the raw policy output of the previous step"),
    ("foot_contact", 4, "1 if the foot's normal force > threshold"),
    ("cpg_amplitude", 4, "r - (mu_low + mu_high) / 2"),
    ("cpg_phase", 4, "(theta - pi) / pi"),
    ("cpg_amplitude_rate", 4, "dr / 30 (1/s)"),
    ("cpg_phase_rate", 4, "(dtheta - 15) / 30 (rad/s)"),
    ("heights", 60, "clip(base_z - 0.5 - terrain height, -1, 1) * 5 on the 12 x 5 grid, x-major"),
)
"""(name, size, meaning/scale) of the authors' gap observation (DeepTransition ``quadruped.py``
``compute_observations``; their obs_scales lin_vel 2, ang_vel 0.25, dof_vel 0.05, height_measurements 5)."""

AUTHORS_OBS_SIZE = sum(size for _, size, _ in AUTHORS_LAYOUT)

AUTHORS_DEFAULT_JOINTS: tuple[float, float, float] = (0.0, 0.785, -1.57)
"""The authors' default joint angles (abduction, hip, knee; rad), the reference of their joint positions."""


def authors_observation(
    lin_vel_base: jax.Array,
    ang_vel_base: jax.Array,
    gravity_in_base: jax.Array,
    command: jax.Array,
    yaw: jax.Array,
    q: jax.Array,
    dq: jax.Array,
    previous_action: jax.Array,
    contact: jax.Array,
    cpg: CPGState,
    mu_range: tuple[float, float],
    base_z: jax.Array,
    terrain_heights: jax.Array,
) -> jax.Array:
    """The blocks of AUTHORS_LAYOUT; returns (128,).

    Args:
      lin_vel_base, ang_vel_base: (3,) base velocities in the base frame (m/s, rad/s).
      gravity_in_base: (3,) unit gravity vector in the base frame.
      command: () commanded forward speed (m/s).
      yaw: () base yaw (rad); the yaw-rate command holds heading 0.
      q, dq: (12,) joint angles (rad) and velocities (rad/s), leg-major.
      previous_action: (12,) raw action of the previous step.
      contact: (4,) foot contact flags.
      cpg: oscillator state.
      mu_range: the amplitude range (its middle is subtracted from r).
      base_z: () base height (m, world).
      terrain_heights: (60,) terrain height at the grid points (m, world).
    """
    yaw_rate = jnp.clip(-0.5 * jnp.arctan2(jnp.sin(yaw), jnp.cos(yaw)), -1.0, 1.0)
    commands = jnp.stack([2.0 * command, jnp.zeros_like(command), 0.25 * yaw_rate])
    default = jnp.tile(jnp.asarray(AUTHORS_DEFAULT_JOINTS, jnp.float32), 4)
    heights = 5.0 * jnp.clip(base_z - 0.5 - terrain_heights, -1.0, 1.0)
    return jnp.concatenate([
        2.0 * lin_vel_base,
        0.25 * ang_vel_base,
        gravity_in_base,
        commands,
        q - default,
        0.05 * dq,
        previous_action,
        contact.astype(jnp.float32),
        cpg.r - 0.5 * (mu_range[0] + mu_range[1]),
        (cpg.theta - jnp.pi) / jnp.pi,
        cpg.dr / 30.0,
        (cpg.dtheta - 15.0) / 30.0,
        heights,
    ])
