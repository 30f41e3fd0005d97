"""Observation layout of the blind (proprioceptive) observation, defined once.

``PROPRIO_LAYOUT`` lists the blocks in order with their sizes and scales; every env builds
its observation with ``proprioception`` and appends its task blocks (command, terrain).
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
