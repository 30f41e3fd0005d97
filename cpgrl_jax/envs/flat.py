"""Flat terrain, blind, velocity command, reward r1 (Supplementary Method 2)."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import mujoco
from mujoco import mjx

from cpgrl_jax import rewards
from cpgrl_jax.envs import scene
from cpgrl_jax.envs.base import CpgEnv, CpgEnvConfig


@dataclasses.dataclass(frozen=True, kw_only=True)
class FlatEnvConfig(CpgEnvConfig):
    """Flat-terrain task.

    Attributes:
      command_range: (low, high) forward velocity command, drawn uniformly at each reset (m/s).
        Use (v, v) to evaluate at one speed.
      rewards: r1 weights.
    """

    command_range: tuple[float, float] = (0.5, 2.0)
    rewards: rewards.FlatRewardWeights = dataclasses.field(default_factory=rewards.FlatRewardWeights)

    def __post_init__(self):
        super().__post_init__()
        lo, hi = self.command_range
        if not 0.0 <= lo <= hi:
            raise ValueError(f"command_range must satisfy 0 <= low <= high (m/s), got {self.command_range}")


class FlatEnv(CpgEnv):
    """Blind locomotion on a plane; the observation ends with the commanded speed (m/s)."""

    env_name = "flat"
    _task_obs_size = 1

    def __init__(self, config: FlatEnvConfig | None = None):
        super().__init__(config or FlatEnvConfig())

    def _build_model(self) -> mujoco.MjModel:
        return scene.flat_scene(self.robot, self.config.physics, self.config.termination.trunk_pairs)

    def _task_reset(self, key: jax.Array) -> dict[str, Any]:
        lo, hi = self.config.command_range
        return {"command": jax.random.uniform(key, (), minval=lo, maxval=hi)}

    def _task_obs(self, data: mjx.Data, info: dict[str, Any]) -> jax.Array:
        return info["command"][None]

    def _task_reward(self, data, prev_data, info, loop):
        w = self.config.rewards
        x, x_prev = self.base_pose(data)[0][0], self.base_pose(prev_data)[0][0]
        v_x = self.base_velocity(data)[0][0]
        tau, dq = loop["tau"], data.qvel[self.index.joint_dof]
        power = loop["power"] if w.power_mode == "mechanical" else rewards.printed_power(tau, dq, info["prev_dq"])
        roll, pitch, _ = self.roll_pitch_yaw(data)
        d_max = info["command"] * self.dt
        terms = {
            "reward/progress": w.progress * rewards.forward_progress(x - x_prev, d_max, w.progress_overshoot),
            "reward/velocity": w.velocity * rewards.velocity_tracking(info["command"], v_x),
            "reward/power": w.power * power,
            "reward/orientation": w.orientation * rewards.orientation_deviation(roll, pitch),
        }
        extras = {"forward_speed": v_x, "command": info["command"], "power": loop["power"],
                  "passive_power": loop["passive_power"]}
        return sum(terms.values()), terms, extras
