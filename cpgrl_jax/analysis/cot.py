"""Mechanical power and cost of transport (CoT) of rollouts.

Pure ``jax.numpy`` functions; they work under ``jax.jit`` and ``jax.vmap``.
"""

from __future__ import annotations

import jax.numpy as jnp

from cpgrl_jax import rewards
from cpgrl_jax.analysis.dcm import GRAVITY


def mechanical_power(tau, dq) -> jnp.ndarray:
    """Absolute mechanical power of the joints, ``P = sum_j |tau_j * dq_j|``.

    Args:
      tau: (..., 12) joint torques (N m), leg-major order of ``cpgrl_jax.robots.spec``.
      dq: (..., 12) joint velocities (rad/s), same shape as ``tau``.

    Returns:
      (...) power (W).
    """
    tau, dq = jnp.asarray(tau), jnp.asarray(dq)
    if tau.ndim < 1 or tau.shape != dq.shape:
        raise ValueError(f"tau and dq must have the same shape (..., J), got {tau.shape} and {dq.shape}")
    return rewards.mechanical_power(tau, dq)


def cost_of_transport(power, forward_speed, mass, g: float = GRAVITY, axis: int = 0) -> jnp.ndarray:
    """Dimensionless cost of transport ``CoT = mean(P) / (m g mean(v))``.

    Args:
      power: (T, ...) mechanical power per sample (W), e.g. from :func:`mechanical_power`.
      forward_speed: (T, ...) forward speed per sample (m/s), same shape as ``power``.
      mass: total robot mass (kg), positive; a scalar or an array broadcastable to the result.
      g: gravitational acceleration (m/s^2).
      axis: the time axis averaged over.

    Returns:
      CoT with ``axis`` removed, e.g. (...) (dimensionless).
    """
    power, forward_speed = jnp.asarray(power), jnp.asarray(forward_speed)
    if power.shape != forward_speed.shape:
        raise ValueError(f"power {power.shape} and forward_speed {forward_speed.shape} must have the same shape")
    if power.ndim == 0:
        raise ValueError("power must have a time axis, got a scalar")
    if isinstance(mass, (int, float)) and mass <= 0:
        raise ValueError(f"mass must be positive, got {mass}")
    if g <= 0.0:
        raise ValueError(f"g must be positive, got {g}")
    return jnp.mean(power, axis=axis) / (mass * g * jnp.mean(forward_speed, axis=axis))
