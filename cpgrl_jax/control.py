"""Torque-limited joint PD law, evaluated at every 1 kHz physics step."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True, kw_only=True)
class PDGains:
    """Joint PD gains (Supplementary Method 1).

    Attributes:
      kp: stiffness (N m / rad).
      kd: damping (N m s / rad).
    """

    kp: float = 100.0
    kd: float = 2.0

    def __post_init__(self):
        if self.kp < 0.0 or self.kd < 0.0:
            raise ValueError(f"PD gains must be non-negative, got kp={self.kp}, kd={self.kd}")


def pd_torque(q_des: jax.Array, q: jax.Array, dq: jax.Array, gains: PDGains, torque_limit: jax.Array) -> jax.Array:
    """tau = clip(kp * (q_des - q) - kd * dq, -limit, limit).

    Args:
      q_des: (12,) desired joint angles (rad).
      q: (12,) joint angles (rad).
      dq: (12,) joint velocities (rad/s).
      gains: PD gains.
      torque_limit: (12,) motor torque limits (N m).

    Returns:
      (12,) joint torques (N m).
    """
    tau = gains.kp * (q_des - q) - gains.kd * dq
    return jnp.clip(tau, -torque_limit, torque_limit)
