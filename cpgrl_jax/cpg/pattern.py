"""Action rescaling and pattern formation: CPG state -> foot targets in the hip frames.

Foot target of leg i (foot-sphere centre, hip frame, m):

    x_i = -d_step * (r_i - mu_low) * cos(theta_i) - x_off_i
    z_i = -h + g_c * sin(theta_i)   if sin(theta_i) > 0      (swing)
    z_i = -h + g_p * sin(theta_i)   otherwise                (stance)
    y_i = side_i * l1                                        (under the thigh)

The hip frame has its origin at the leg's abduction joint and the trunk's orientation.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax.robots.spec import LEG_SIDE, RobotSpec


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActionRanges:
    """Physical ranges that the policy's [-1, 1] outputs are rescaled to, per leg.

    Defaults and why:
      * mu in [1, 2] (CPG-RL): r = mu_low = 1 is zero stride, r = 2 the full stride d_step.
      * omega in [0, 40] rad/s (0-6.4 Hz): CPG.md's arithmetic shows a trot at 2.2 m/s needs
        about 0.17 m of stride amplitude at <= 6.4 Hz; with d_step = 0.18 m the no-flight
        estimate 2 * d_step * (r - 1) * f gives 2.3 m/s at the top of both ranges.
        omega_low = 0 lets the policy stand or walk slowly (0.3 m/s needs ~1 Hz).
      * x_off in [-0.07, 0.07] m (gap scenario only, Supplementary Table 1).

    Attributes:
      mu: (low, high) target amplitude.
      omega: (low, high) frequency (rad/s).
      x_off: (low, high) foot x offset (m); used only when the action includes a_off.
    """

    mu: tuple[float, float] = (1.0, 2.0)
    omega: tuple[float, float] = (0.0, 40.0)
    x_off: tuple[float, float] = (-0.07, 0.07)

    def __post_init__(self):
        for name in ("mu", "omega", "x_off"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"ActionRanges.{name} must be (low, high) with low < high, got {(lo, hi)}")
        if self.mu[0] < 0.0:
            raise ValueError(f"ActionRanges.mu must be non-negative, got {self.mu}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PatternParams:
    """Pattern-formation constants (m).

    Attributes:
      height: h, nominal foot-centre depth below the hip; None uses the robot's own.
      step_length: d_step, stride amplitude per unit of (r - mu_low).
      ground_clearance: g_c, swing apex height.
      ground_penetration: g_p, stance depth below the nominal height.
    """

    height: float | None = None
    step_length: float = 0.18
    ground_clearance: float = 0.07
    ground_penetration: float = 0.01

    def __post_init__(self):
        if self.height is not None and self.height <= 0.0:
            raise ValueError(f"PatternParams.height must be positive, got {self.height}")
        for name in ("step_length", "ground_clearance", "ground_penetration"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"PatternParams.{name} must be >= 0, got {getattr(self, name)}")


def clip_action(action: jax.Array) -> jax.Array:
    """Policy actions clipped to their range [-1, 1] (what the env applies of a Gaussian policy's samples)."""
    return jnp.clip(action, -1.0, 1.0)


def rescale(action: jax.Array, low: float, high: float) -> jax.Array:
    """Maps values in [-1, 1] linearly to [low, high]; inputs are clipped to [-1, 1] first (``clip_action``)."""
    a = clip_action(action)
    return low + 0.5 * (a + 1.0) * (high - low)


def split_action(action: jax.Array, ranges: ActionRanges):
    """Splits a policy action into physical CPG inputs.

    Args:
      action: (8,) [mu (4), omega (4)] or (12,) [mu, omega, x_off] in [-1, 1]; values outside
        (samples of a Gaussian policy) are clipped to it (``rescale``).
      ranges: the physical ranges.

    Returns:
      (mu (4,), omega (4,) rad/s, x_off (4,) m); x_off is zero for an (8,) action.
    """
    if action.shape not in ((8,), (12,)):
        raise ValueError(f"action must have shape (8,) or (12,), got {action.shape}")
    mu = rescale(action[0:4], *ranges.mu)
    omega = rescale(action[4:8], *ranges.omega)
    x_off = rescale(action[8:12], *ranges.x_off) if action.shape[0] == 12 else jnp.zeros(4)
    return mu, omega, x_off


def foot_targets(
    r: jax.Array, theta: jax.Array, x_off: jax.Array, robot: RobotSpec, params: PatternParams, mu_low: float
) -> jax.Array:
    """(4, 3) foot-centre targets in each leg's hip frame (m).

    Args:
      r: (4,) CPG amplitudes.
      theta: (4,) CPG phases (rad).
      x_off: (4,) foot x offsets (m), subtracted from x.
      robot: provides the nominal height and the lateral offset l1.
      params: pattern constants.
      mu_low: amplitude of zero stride.
    """
    h = robot.nominal_foot_height if params.height is None else params.height
    sin_t = jnp.sin(theta)
    x = -params.step_length * (r - mu_low) * jnp.cos(theta) - x_off
    lift = jnp.where(sin_t > 0.0, params.ground_clearance, params.ground_penetration)
    z = -h + lift * sin_t
    y = jnp.asarray(np.array(LEG_SIDE, np.float32) * robot.abduction_offset)
    return jnp.stack([x, y, z], axis=-1)
