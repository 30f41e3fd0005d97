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
      penalize_yaw: include yaw in the orientation deviation (the authors' gap code does).
      only_positive: clip r2 at 0 from below (legged_gym's ``only_positive_rewards``), so that
        ending an episode never pays. Every term but progress is a penalty: unclipped, PPO learns
        to fall within half a second (A1 heightmap, 4096 envs, 1e7 samples: episode length 152 ->
        58 steps, every eval episode a fall; benchmarks/NOTES.md 9). The metrics report each term
        unclipped. With viability "zero" (no progress term) the clipped reward is always 0.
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

    def __post_init__(self):
        _check_weights(self, penalties=("force", "power", "orientation"))
        if self.force_threshold < 0.0:
            raise ValueError(f"force_threshold must be >= 0 N, got {self.force_threshold}")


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


def gap_reward(weights: GapRewardWeights, terms: dict[str, jax.Array]) -> jax.Array:
    """r2: the sum of ``gap_reward_terms``, clipped at 0 from below if ``weights.only_positive``."""
    total = sum(terms.values())
    return jnp.maximum(total, 0.0) if weights.only_positive else total


def gap_reward_terms(weights: GapRewardWeights, dx: jax.Array, d_max: jax.Array, foot_forces: jax.Array,
                     power: jax.Array, rpy: jax.Array) -> dict[str, jax.Array]:
    """The four weighted terms of r2, one metric each (``reward/<name>``); r2 is their sum.

    Args:
      weights: r2 weights.
      dx: forward (world x) progress over the last policy step (m).
      d_max: progress cap v_max * control_dt (m).
      foot_forces: (4,) peak foot normal forces over the step (N).
      power: the power term already chosen by ``weights.power_mode`` (W).
      rpy: (3,) base roll, pitch, yaw (rad).

    Returns:
      {"reward/progress", "reward/force", "reward/power", "reward/orientation"} -> () weighted terms.
    """
    yaw = rpy[2] if weights.penalize_yaw else None
    return {
        "reward/progress": weights.progress * forward_progress(dx, d_max, weights.progress_overshoot),
        "reward/force": weights.force * contact_force_excess(foot_forces, weights.force_threshold),
        "reward/power": weights.power * power,
        "reward/orientation": weights.orientation * orientation_deviation(rpy[0], rpy[1], yaw),
    }
