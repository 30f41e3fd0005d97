"""Speed-tracking evaluation of a flat-terrain policy: all commanded speeds in one batched rollout."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax.analysis.rollout import Policy, Trajectory, episode_summary, rollout
from cpgrl_jax.envs.base import CpgEnv


def evaluate_speeds(env: CpgEnv, policy: Policy, speeds: tuple[float, ...], episodes_per_speed: int,
                    seconds: float, key: jax.Array, warmup_s: float = 1.0) -> tuple[list[dict], Trajectory]:
    """Runs ``episodes_per_speed`` episodes at each commanded speed, all in parallel.

    Args:
      env: a task env whose info has a "command" (m/s).
      policy: inference function.
      speeds: commanded forward speeds (m/s).
      episodes_per_speed: episodes per speed.
      seconds: episode duration (s).
      key: PRNG key.
      warmup_s: start-up time excluded from the mean speed (s).

    Returns:
      (rows, trajectory): one row per speed with ``command``, ``mean_speed`` (m/s, over alive
      samples after the warm-up, averaged over the episodes that did not fall), ``speed_error``
      (relative), ``fall_rate``, ``episodes``; and the (T, N) trajectory, speeds in blocks.
    """
    if not speeds or episodes_per_speed < 1 or seconds <= 0.0:
        raise ValueError("need at least one speed, episodes_per_speed >= 1 and seconds > 0")
    if not seconds > warmup_s:  # the mean speed would average no sample (NaN seconds included)
        raise ValueError(f"the evaluation's seconds ({seconds:g}) must be longer than its warm-up ({warmup_s:g} s), "
                         "which the mean speed leaves out")
    commands = jnp.repeat(jnp.asarray(speeds, jnp.float32), episodes_per_speed)
    num_steps = int(round(seconds / env.dt))
    traj = rollout(env, policy, key, commands.shape[0], num_steps, overrides={"command": commands})
    summary = jax.tree.map(np.asarray, episode_summary(traj, warmup_s))
    rows = []
    for i, v in enumerate(speeds):
        sl = slice(i * episodes_per_speed, (i + 1) * episodes_per_speed)
        fell = summary["fell"][sl]
        kept = summary["mean_speed"][sl][~fell] if (~fell).any() else summary["mean_speed"][sl]
        mean_speed = float(np.mean(kept))
        rows.append({"command": float(v), "mean_speed": mean_speed,
                     "speed_error": (mean_speed - v) / v if v > 0 else float("nan"),
                     "fall_rate": float(np.mean(fell)), "episodes": episodes_per_speed})
    return rows, traj
