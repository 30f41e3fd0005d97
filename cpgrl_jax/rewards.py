"""Reward terms of Supplementary Method 2 as pure functions, and their weights.

Every term is computed once per 100 Hz policy step and weighted as printed in
Supplementary Table 4 (no extra multiplication by dt). Environments report each weighted
term as its own metric (``reward/<name>``).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
from flax import struct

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


def passive_power(dq: jax.Array, damping: jax.Array, frictionloss: jax.Array) -> jax.Array:
    """Power the joints' passive terms dissipate, sum_j (b_j dq_j^2 + f_j |dq_j|) (W) over the last axis.

    Args:
      dq: (..., J) joint velocities (rad/s).
      damping: (J,) viscous damping b (N m s/rad).
      frictionloss: (J,) dry friction f (N m): the friction torque of a moving joint is f (a stuck one
        dissipates nothing).
    """
    return jnp.sum(damping * jnp.square(dq) + frictionloss * jnp.abs(dq), axis=-1)


def printed_power(tau: jax.Array, dq: jax.Array, dq_prev: jax.Array) -> jax.Array:
    """|tau . (dq_t - dq_{t-1})| as printed in Supplementary Method 2 (N m rad/s)."""
    return jnp.abs(jnp.sum(tau * (dq - dq_prev), axis=-1))


def orientation_deviation(roll: jax.Array, pitch: jax.Array, yaw: jax.Array | None = None) -> jax.Array:
    """||o_base - o_zero||: norm of (roll, pitch[, yaw]) from level (rad)."""
    angles = [roll, pitch] if yaw is None else [roll, pitch, yaw]
    return jnp.sqrt(sum(jnp.square(a) for a in angles))


def gravity_tilt(gravity_in_base: jax.Array) -> jax.Array:
    """g_x^2 + g_y^2 of the unit gravity vector in the base frame (0 when level; the authors' "orientation")."""
    return jnp.sum(jnp.square(gravity_in_base[..., :2]), axis=-1)


def gravity_z_deviation(gravity_in_base: jax.Array) -> jax.Array:
    """(g_z + 1)^2 of the unit gravity vector in the base frame: 0 when level, 4 upside down (the authors'
    "orientation_yaw", a second tilt term despite its name)."""
    return jnp.square(gravity_in_base[..., 2] + 1.0)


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
        _check_weights(self, penalties=("power", "orientation"))


def _check_weights(weights, penalties: tuple[str, ...]) -> None:
    """Raises ValueError for an unknown power_mode, a negative progress_overshoot or a positive penalty weight."""
    if weights.power_mode not in POWER_MODES:
        raise ValueError(f"power_mode must be one of {POWER_MODES}, got {weights.power_mode!r}")
    if weights.progress_overshoot < 0.0:
        raise ValueError(f"progress_overshoot must be >= 0, got {weights.progress_overshoot}")
    for name in penalties:
        if getattr(weights, name) > 0.0:
            raise ValueError(f"{name} is a penalty weight and must be <= 0, got {getattr(weights, name)}")


# ----- r2: gap crossing -------------------------------------------------------------------

WEIGHT_LEVELS = ("zero", "low", "medium", "high")
"""Names of the weight levels of Supplementary Table 4 (low ~10 %, medium ~50 % of high)."""

GAP_LEVEL_WEIGHTS: dict[str, dict[str, float]] = {
    "viability": {"zero": 0.0, "low": 0.8, "medium": 4.0, "high": 8.0},
    "force": {"zero": 0.0, "low": -0.001, "medium": -0.005, "high": -0.01},
    "power": {"zero": 0.0, "low": -0.0001, "medium": -0.0005, "high": -0.001},
}
"""alpha_1 (viability = forward progress, per m), alpha_2 (peak contact force, per N) and alpha_3
(power, per W) of r2 at each level, as printed in Supplementary Table 4."""

GAP_TERMS = tuple(GAP_LEVEL_WEIGHTS)
"""The r2 terms with Table 4 levels, ("viability", "force", "power")."""

ORIENTATION_FORMS = ("angles", "gravity")
"""The orientation penalty: "angles", ||(roll, pitch[, yaw])|| (Supplementary Method 2); "gravity",
g_x^2 + g_y^2 of gravity in the base frame (the authors' code)."""

FORCE_SAMPLINGS = ("peak", "last")
"""Which foot force the force term sees: "peak" over the step's 10 substeps, or the "last" substep's (the
authors' code, which reads the contact forces once after its 10 substeps)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class GapRewardWeights:
    """Weights of r2 (Supplementary Method 2 and Table 4, gap crossing), per 100 Hz step.

    The defaults are ``gap_reward_weights(viability="high", force="low", power="low")``: full
    progress reward with mild force and power regularisation (our choice; the study sweeps them).

    Attributes:
      progress: alpha_1 on min(f_x, d_max) (per m); d_max = v_max * control_dt.
      force: alpha_2 on sum_i max(0, F_i - force_threshold) (per N), F_i the foot normal forces.
      power: alpha_3 on the power term (per W, see POWER_MODES).
      orientation: alpha_4 on the base orientation deviation (per rad).
      force_threshold: F_c,max (N); 180 N in the study (flat trot at 1.2 m/s).
      progress_overshoot: extra penalty per m beyond d_max (0 = as printed; the authors' code uses one).
      power_mode: one of POWER_MODES ("mechanical" by default).
      penalize_yaw: include yaw in the "angles" orientation deviation.
      only_positive: clip r2 at 0 from below (legged_gym's ``only_positive_rewards``), so that
        ending an episode never pays. Every term but progress is a penalty: unclipped, PPO learns
        to fall within half a second (A1 heightmap, 4096 envs, 1e7 samples: episode length 152 ->
        58 steps, every eval episode a fall; benchmarks/NOTES.md 9). The metrics report each term
        unclipped. With viability "zero" (no progress term) the clipped reward is always 0.
      orientation_form: one of ORIENTATION_FORMS.
      gravity_z: weight on (g_z + 1)^2 (``gravity_z_deviation``; 0 = no such term).
      velocity: weight on the velocity-tracking kernel exp(-|v_cmd - v_base,xy|^2 / 0.25) with the
        command (v_cmd, 0) and the base-frame velocity (0 = no such term).
      progress_cap_speed: v_max of the progress cap d_max = v_max * control_dt (m/s); None: the
        episode's command (the observed v_max). The authors' code caps at a fixed 1.2 m/s.
      force_sampling: one of FORCE_SAMPLINGS.
      action_rate: weight on sum_j (a_t - a_t-1)_j^2 of the applied actions in [-1, 1] (``action_rate``;
        0 = no such term; an idea of ours for smoother CPG inputs, not the study's).
      action_bound: weight on sum_j max(|s a_j| - 1, 0)^2 of the raw action a scaled by ``action_scale`` s
        (``action_bound_excess``): what the clip to [-1, 1] throws away, so a policy whose mean sits beyond the
        bounds, where the fixed exploration noise is clipped off, pays (0 = no such term; ours, not the study's).
    """

    progress: float = 8.0
    force: float = -0.001
    power: float = -0.0001
    orientation: float = -0.25
    force_threshold: float = 180.0
    progress_overshoot: float = 0.0
    power_mode: str = "mechanical"
    penalize_yaw: bool = True
    only_positive: bool = True
    orientation_form: str = "angles"
    gravity_z: float = 0.0
    velocity: float = 0.0
    progress_cap_speed: float | None = None
    force_sampling: str = "peak"
    action_rate: float = 0.0
    action_bound: float = 0.0

    def __post_init__(self):
        _check_weights(self, penalties=("force", "power", "orientation", "gravity_z", "action_rate",
                                        "action_bound"))
        if self.force_threshold < 0.0:
            raise ValueError(f"force_threshold must be >= 0 N, got {self.force_threshold}")
        if self.orientation_form not in ORIENTATION_FORMS:
            raise ValueError(f"orientation_form must be one of {ORIENTATION_FORMS}, got {self.orientation_form!r}")
        if self.force_sampling not in FORCE_SAMPLINGS:
            raise ValueError(f"force_sampling must be one of {FORCE_SAMPLINGS}, got {self.force_sampling!r}")
        if not 0.0 <= self.velocity < math.inf:
            raise ValueError(f"velocity is a bonus weight and must be a finite number >= 0, got {self.velocity!r}")
        if self.progress_cap_speed is not None and not 0.0 < self.progress_cap_speed < math.inf:
            raise ValueError(f"progress_cap_speed must be None or > 0 m/s, got {self.progress_cap_speed!r}")


AUTHORS_CONTROL_DT = 0.01
"""The authors' policy period (s): their code multiplies every reward scale by it."""


def authors_gap_reward_weights() -> GapRewardWeights:
    """The authors' gap reward (DeepTransition ``quadruped_config.py`` scales x dt = 0.01 s, ``quadruped.py`` terms).

    Progress 800.723 x 0.01 per m, capped at 1.2 m/s x dt with 0.13 per m of overshoot; velocity tracking
    0.01 x 0.01; orientation -20 x 0.01 on g_x^2 + g_y^2 and -30.003 x 0.01 on (g_z + 1)^2; energy -0.001 x 0.01
    per W (sum |tau dq|); foot contact force -0.01 x 0.01 per N above 180 N, at the last substep (their 3-D force
    norm; ours is the normal force); negative totals not clipped. Against Supplementary Table 4: progress at
    "high", force and power 10x below "low".
    """
    dt = AUTHORS_CONTROL_DT
    return GapRewardWeights(progress=800.723 * dt, force=-0.01 * dt, power=-0.001 * dt, orientation=-20.0 * dt,
                            force_threshold=180.0, progress_overshoot=0.13, power_mode="mechanical",
                            penalize_yaw=False, only_positive=False, orientation_form="gravity",
                            gravity_z=-30.003 * dt, velocity=0.01 * dt, progress_cap_speed=1.2,
                            force_sampling="last")


DEFAULT_LEVELS: dict[str, str] = {"viability": "high", "force": "low", "power": "low"}
"""The r2 weight levels of a default gap run (``GapRewardWeights()`` holds their weights)."""


def gap_reward_weights(viability: str = DEFAULT_LEVELS["viability"], force: str = DEFAULT_LEVELS["force"],
                       power: str = DEFAULT_LEVELS["power"], **overrides) -> GapRewardWeights:
    """r2 weights at the levels of Supplementary Table 4.

    Args:
      viability: level of alpha_1 (forward progress), one of WEIGHT_LEVELS.
      force: level of alpha_2 (peak contact force).
      power: level of alpha_3 (power).
      **overrides: other GapRewardWeights fields (e.g. ``power_mode="printed"``).

    Returns:
      The weights; alpha_4 (orientation) is always -0.25.

    Raises:
      ValueError: for an unknown level name.
    """
    return with_levels(GapRewardWeights(**overrides), viability=viability, force=force, power=power)


def with_levels(weights: GapRewardWeights, viability: str | None = None, force: str | None = None,
                power: str | None = None) -> GapRewardWeights:
    """``weights`` with the named terms set to Supplementary Table 4 levels; None keeps a term's weight.

    Every other field (orientation, force threshold, power mode, clipping) is kept, so a saved
    policy's env can be rescored under another sweep setting.

    Raises:
      ValueError: for an unknown level name.
    """
    fields = {"viability": "progress", "force": "force", "power": "power"}
    changes = {}
    for term, level in (("viability", viability), ("force", force), ("power", power)):
        if level is None:
            continue
        if level not in WEIGHT_LEVELS:
            raise ValueError(f"{term} must be one of {WEIGHT_LEVELS}, got {level!r}")
        changes[fields[term]] = GAP_LEVEL_WEIGHTS[term][level]
    return dataclasses.replace(weights, **changes)


def with_viability_share(weights: GapRewardWeights, level: str) -> GapRewardWeights:
    """``weights`` with the progress (viability) weight at Table 4's ``level`` relative to its own, taken as "high":
    x 0, 0.1, 0.5 or 1 (zero, low, medium, high), every other term kept. The viability sweep of a setup whose progress
    weight is not Table 4's (the authors' 8.00723 per m), at that setup's scale.

    Raises:
      ValueError: for an unknown level name.
    """
    if level not in WEIGHT_LEVELS:
        raise ValueError(f"viability must be one of {WEIGHT_LEVELS}, got {level!r}")
    levels = GAP_LEVEL_WEIGHTS["viability"]
    return dataclasses.replace(weights, progress=weights.progress * levels[level] / levels["high"])


def gap_reward(weights: GapRewardWeights, terms: dict[str, jax.Array]) -> jax.Array:
    """r2: the sum of ``gap_reward_terms``, clipped at 0 from below if ``weights.only_positive``."""
    total = sum(terms.values())
    return jnp.maximum(total, 0.0) if weights.only_positive else total


def action_rate(action: jax.Array, previous_action: jax.Array) -> jax.Array:
    """sum_j (a_j - a'_j)^2 of two (A,) actions after clipping each to [-1, 1] (what the CPG receives)."""
    return jnp.sum(jnp.square(jnp.clip(action, -1.0, 1.0) - jnp.clip(previous_action, -1.0, 1.0)))


def action_bound_excess(action: jax.Array) -> jax.Array:
    """sum_j max(|a_j| - 1, 0)^2 of an (A,) scaled raw action: how far beyond the clip to [-1, 1] it reaches."""
    return jnp.sum(jnp.square(jnp.maximum(jnp.abs(action) - 1.0, 0.0)))


@struct.dataclass
class GapStepMeasures:
    """What r2 reads of one policy step (the gap env fills it from the physics loop and the state).

    Attributes:
      dx: forward (world x) progress over the step (m).
      d_max: progress cap v_max * control_dt (m).
      foot_forces: (4,) foot normal forces (N), sampled as ``GapRewardWeights.force_sampling`` says.
      power: the power term already chosen by ``GapRewardWeights.power_mode`` (W).
      rpy: (3,) base roll, pitch, yaw (rad).
      gravity_in_base: (3,) unit gravity vector in the base frame.
      lin_vel_base: (3,) base linear velocity in the base frame (m/s).
      command: () commanded forward speed (m/s).
      action: (A,) this step's raw action times ``action_scale`` (unclipped).
      previous_action: (A,) the previous step's, likewise (zeros at an episode's first step).
    """

    dx: jax.Array
    d_max: jax.Array
    foot_forces: jax.Array
    power: jax.Array
    rpy: jax.Array
    gravity_in_base: jax.Array
    lin_vel_base: jax.Array
    command: jax.Array
    action: jax.Array
    previous_action: jax.Array


def gap_reward_terms(weights: GapRewardWeights, m: GapStepMeasures) -> dict[str, jax.Array]:
    """The weighted terms of r2, one metric each (``reward/<name>``); r2 is their sum.

    Returns:
      {"reward/progress", "reward/force", "reward/power", "reward/orientation"} -> () weighted terms, plus
      "reward/gravity_z", "reward/velocity", "reward/action_rate" and "reward/action_bound" where their weights
      are non-zero.
    """
    if weights.orientation_form == "gravity":
        tilt = gravity_tilt(m.gravity_in_base)
    else:
        tilt = orientation_deviation(m.rpy[0], m.rpy[1], m.rpy[2] if weights.penalize_yaw else None)
    terms = {
        "reward/progress": weights.progress * forward_progress(m.dx, m.d_max, weights.progress_overshoot),
        "reward/force": weights.force * contact_force_excess(m.foot_forces, weights.force_threshold),
        "reward/power": weights.power * m.power,
        "reward/orientation": weights.orientation * tilt,
    }
    if weights.gravity_z:
        terms["reward/gravity_z"] = weights.gravity_z * gravity_z_deviation(m.gravity_in_base)
    if weights.velocity:
        command = jnp.stack([m.command, jnp.zeros_like(m.command)])
        terms["reward/velocity"] = weights.velocity * velocity_tracking(command, m.lin_vel_base[:2])
    if weights.action_rate:
        terms["reward/action_rate"] = weights.action_rate * action_rate(m.action, m.previous_action)
    if weights.action_bound:
        terms["reward/action_bound"] = weights.action_bound * action_bound_excess(m.action)
    return terms
