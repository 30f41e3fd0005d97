"""Reward terms of Supplementary Method 2 as pure functions, and their weights.

Every term is computed once per 100 Hz policy step and weighted as printed in
Supplementary Table 4 (no extra multiplication by dt). Environments report each weighted
term as its own metric (``reward/<name>``).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

POWER_MODES = ("mechanical", "printed")
"""Power term definitions: "mechanical" = sum_j |tau_j * dq_j| (W; the authors' code and the
text's intent, our default); "printed" = |tau . (dq_t - dq_{t-1})| as typeset in the paper."""


def forward_progress(dx: jax.Array, d_max: jax.Array, overshoot_weight: float = 0.0) -> jax.Array:
    """min(f_x, d_max) minus an optional penalty ``overshoot_weight * max(0, f_x - d_max)``.

    Args:
      dx: forward (world x) displacement over the last policy step (m).
      d_max: cap, v_max * control_dt (m).
      overshoot_weight: penalty per metre beyond the cap (the authors' code uses one).
    """
    return jnp.minimum(dx, d_max) - overshoot_weight * jnp.maximum(dx - d_max, 0.0)


def velocity_tracking(v_des: jax.Array, v_real: jax.Array, sigma_sq: float = 0.25) -> jax.Array:
    """exp(-|v_des - v_real|^2 / sigma_sq); velocities in m/s (world x in our envs)."""
    return jnp.exp(-jnp.sum(jnp.square(jnp.atleast_1d(v_des - v_real)), axis=-1) / sigma_sq)


def mechanical_power(tau: jax.Array, dq: jax.Array) -> jax.Array:
    """sum_j |tau_j * dq_j| (W) over the last axis: tau (..., 12) N m, dq (..., 12) rad/s."""
    return jnp.sum(jnp.abs(tau * dq), axis=-1)


def printed_power(tau: jax.Array, dq: jax.Array, dq_prev: jax.Array) -> jax.Array:
    """|tau . (dq_t - dq_{t-1})| as printed in Supplementary Method 2 (N m rad/s)."""
    return jnp.abs(jnp.sum(tau * (dq - dq_prev), axis=-1))


def orientation_deviation(roll: jax.Array, pitch: jax.Array, yaw: jax.Array | None = None) -> jax.Array:
    """||o_base - o_zero||: norm of (roll, pitch[, yaw]) from level (rad)."""
    angles = [roll, pitch] if yaw is None else [roll, pitch, yaw]
    return jnp.sqrt(sum(jnp.square(a) for a in angles))


def contact_force_excess(foot_forces: jax.Array, f_max: float) -> jax.Array:
    """sum_i max(0, F_c,i - F_c,max) over the last axis: foot normal forces (..., 4) in N."""
    return jnp.sum(jnp.maximum(foot_forces - f_max, 0.0), axis=-1)


@dataclasses.dataclass(frozen=True, kw_only=True)
class FlatRewardWeights:
    """Weights of r1 (Supplementary Table 4, flat terrain), per 100 Hz step.

    Attributes:
      progress: alpha_1 on min(f_x, d_max) (per m).
      velocity: alpha_2 on the velocity-tracking kernel.
      power: alpha_3 on the power term (per W).
      orientation: alpha_4 on the roll/pitch deviation (per rad).
      progress_overshoot: extra penalty per m beyond d_max (0 = as printed).
      power_mode: one of POWER_MODES.
    """

    progress: float = 0.03
    velocity: float = 0.03
    power: float = -0.00001
    orientation: float = -0.02
    progress_overshoot: float = 0.0
    power_mode: str = "mechanical"

    def __post_init__(self):
        if self.power_mode not in POWER_MODES:
            raise ValueError(f"power_mode must be one of {POWER_MODES}, got {self.power_mode!r}")
        if self.progress_overshoot < 0.0:
            raise ValueError("progress_overshoot must be >= 0")
