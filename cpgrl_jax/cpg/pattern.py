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
import math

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

    The authors' gap code (``authors_gap_ranges``) scales the raw policy output by 0.25 before the
    clip (``action_scale``) and maps it linearly to [1, 16], a target whose square root the CPG's
    amplitude converges to (``mu_map="sqrt"``): the amplitude ends in [1, 4].

    Attributes:
      mu: (low, high) target amplitude (the range the CPG amplitude converges to).
      omega: (low, high) frequency (rad/s).
      x_off: (low, high) foot x offset (m); used only when the action includes a_off.
      mu_map: how [-1, 1] maps to ``mu``, one of MU_MAPS: "linear" (CPG-RL), or "sqrt":
        sqrt(lerp(a, low^2, high^2)), the authors' gap code (mu in [low^2, high^2], r -> sqrt(mu)).
      action_scale: the raw policy output is multiplied by this before the clip to [-1, 1] (1 =
        none; the authors' gap code uses 0.25, so its fixed Gaussian noise of std 1 is 0.25 of
        the range).
    """

    mu: tuple[float, float] = (1.0, 2.0)
    omega: tuple[float, float] = (0.0, 40.0)
    x_off: tuple[float, float] = (-0.07, 0.07)
    mu_map: str = "linear"
    action_scale: float = 1.0

    def __post_init__(self):
        for name in ("mu", "omega", "x_off"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"ActionRanges.{name} must be finite (low, high) with low < high, got {(lo, hi)}")
        if self.mu[0] < 0.0:
            raise ValueError(f"ActionRanges.mu must be non-negative, got {self.mu}")
        if self.mu_map not in MU_MAPS:
            raise ValueError(f"ActionRanges.mu_map must be one of {MU_MAPS}, got {self.mu_map!r}")
        if not 0.0 < self.action_scale < math.inf:
            raise ValueError(f"ActionRanges.action_scale must be a finite number > 0, got {self.action_scale!r}")


MU_MAPS = ("linear", "sqrt")
"""Amplitude maps of ``ActionRanges.mu_map``."""


def authors_gap_ranges() -> ActionRanges:
    """The authors' gap ranges: raw action x 0.25, mu in [1, 16] with r -> sqrt(mu) (r in [1, 4]),
    omega in [-5, 40] rad/s, x_off in [-0.07, 0.07] m (DeepTransition ``CPG.py``, ``quadruped_config.py``)."""
    return ActionRanges(mu=(1.0, 4.0), omega=(-5.0, 40.0), x_off=(-0.07, 0.07), mu_map="sqrt", action_scale=0.25)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PatternParams:
    """Pattern-formation constants (m).

    The authors' gap code (``authors_gap_pattern``): h = 0.30 m, d_step = 0.01 m (0.03 m over
    r in [1, 4]), the amplitude clipped to the mu range, and its IK and lateral foot target with
    links 0.0838 / 0.213 / 0.213 m on an A1 whose URDF has 0.08505 / 0.2 / 0.2 m (its IK reuses the
    thigh length for the calf), so the feet sit about 0.02 m higher than commanded.

    Attributes:
      height: h, nominal foot-centre depth below the hip; None uses the robot's own.
      step_length: d_step, stride amplitude per unit of (r - mu_low).
      ground_clearance: g_c, swing apex height.
      ground_penetration: g_p, stance depth below the nominal height.
      clip_amplitude: clip r to the mu range in the stride term (the authors' code does).
      ik_links: (l1, l2, l3) link lengths (m) that the IK and the lateral foot target assume; None:
        the robot's own.
    """

    height: float | None = None
    step_length: float = 0.18
    ground_clearance: float = 0.07
    ground_penetration: float = 0.01
    clip_amplitude: bool = False
    ik_links: tuple[float, float, float] | None = None

    def __post_init__(self):
        if self.height is not None and not 0.0 < self.height < math.inf:
            raise ValueError(f"PatternParams.height must be positive, got {self.height}")
        for name in ("step_length", "ground_clearance", "ground_penetration"):
            if not 0.0 <= getattr(self, name) < math.inf:
                raise ValueError(f"PatternParams.{name} must be >= 0, got {getattr(self, name)}")
        if self.ik_links is not None:
            links = tuple(float(v) for v in self.ik_links)
            if len(links) != 3 or not all(0.0 < v < math.inf for v in links):
                raise ValueError(f"PatternParams.ik_links must be three positive lengths (m), got {self.ik_links!r}")
            object.__setattr__(self, "ik_links", links)

    def controller_robot(self, robot: RobotSpec) -> RobotSpec:
        """``robot`` with the link lengths the controller assumes (``ik_links``), for IK and foot targets."""
        if self.ik_links is None:
            return robot
        l1, l2, l3 = self.ik_links
        return dataclasses.replace(robot, abduction_offset=l1, thigh_length=l2, calf_length=l3)


def authors_gap_pattern() -> PatternParams:
    """The authors' gap pattern constants (see ``PatternParams``)."""
    return PatternParams(height=0.30, step_length=0.01, ground_clearance=0.07, ground_penetration=0.01,
                         clip_amplitude=True, ik_links=(0.0838, 0.213, 0.213))


def clip_action(action: jax.Array) -> jax.Array:
    """Policy actions clipped to their range [-1, 1] (what the env applies of a Gaussian policy's samples)."""
    return jnp.clip(action, -1.0, 1.0)


def applied_action(action: jax.Array, ranges: ActionRanges) -> jax.Array:
    """The action in [-1, 1] that the ranges map to CPG inputs: the raw action x ``action_scale``, clipped."""
    return clip_action(ranges.action_scale * action)


def rescale(action: jax.Array, low: float, high: float) -> jax.Array:
    """Maps values in [-1, 1] linearly to [low, high]; inputs are clipped to [-1, 1] first (``clip_action``)."""
    a = clip_action(action)
    return low + 0.5 * (a + 1.0) * (high - low)


def amplitude_target(action: jax.Array, ranges: ActionRanges) -> jax.Array:
    """mu from the (scaled) amplitude actions per ``ranges.mu_map``; in ``ranges.mu`` either way."""
    low, high = ranges.mu
    if ranges.mu_map == "sqrt":
        return jnp.sqrt(rescale(action, low**2, high**2))
    return rescale(action, low, high)


def split_action(action: jax.Array, ranges: ActionRanges):
    """Splits a policy action into physical CPG inputs.

    Args:
      action: (8,) [mu (4), omega (4)] or (12,) [mu, omega, x_off], multiplied by
        ``ranges.action_scale`` and clipped to [-1, 1] (``rescale``; Gaussian samples fall outside).
      ranges: the physical ranges.

    Returns:
      (mu (4,), omega (4,) rad/s, x_off (4,) m); x_off is zero for an (8,) action.
    """
    if action.shape not in ((8,), (12,)):
        raise ValueError(f"action must have shape (8,) or (12,), got {action.shape}")
    action = applied_action(action, ranges)
    mu = amplitude_target(action[0:4], ranges)
    omega = rescale(action[4:8], *ranges.omega)
    x_off = rescale(action[8:12], *ranges.x_off) if action.shape[0] == 12 else jnp.zeros(4)
    return mu, omega, x_off


def foot_targets(
    r: jax.Array, theta: jax.Array, x_off: jax.Array, robot: RobotSpec, params: PatternParams,
    mu_range: tuple[float, float]
) -> jax.Array:
    """(4, 3) foot-centre targets in each leg's hip frame (m).

    Args:
      r: (4,) CPG amplitudes.
      theta: (4,) CPG phases (rad).
      x_off: (4,) foot x offsets (m), subtracted from x.
      robot: provides the nominal height and the lateral offset l1 (pass
        ``params.controller_robot(robot)``).
      params: pattern constants.
      mu_range: (mu_low, mu_high): mu_low is the amplitude of zero stride; r is clipped to the
        range with ``params.clip_amplitude``.
    """
    h = robot.nominal_foot_height if params.height is None else params.height
    mu_low, mu_high = mu_range
    if params.clip_amplitude:
        r = jnp.clip(r, mu_low, mu_high)
    sin_t = jnp.sin(theta)
    x = -params.step_length * (r - mu_low) * jnp.cos(theta) - x_off
    lift = jnp.where(sin_t > 0.0, params.ground_clearance, params.ground_penetration)
    z = -h + lift * sin_t
    y = jnp.asarray(np.array(LEG_SIDE, np.float32) * robot.abduction_offset)
    return jnp.stack([x, y, z], axis=-1)
