"""Fixed-CPG ablation (Supplementary Method 5): the CPG driven open loop by one frozen policy output.

A trained policy runs at a commanded speed (2.2 m/s in the study). At a few random moments its
output a = (mu, omega) is frozen: from the step after the freeze on, every action repeats the one
the policy chose at the freeze step, so the CPG runs open loop with constant amplitude and
frequency. The closed-loop run and every frozen case start from the same reset and use the same
PRNG stream, so they are identical up to the freeze step and the frozen action is exactly what the
closed-loop policy output at that moment.

Mechanism: :func:`freezable` adds ``State.info[FREEZE_STEP]`` (set per episode through reset
overrides) and :func:`freeze_actions` is the rollout ``action_hook``: for ``t > FREEZE_STEP`` it
returns ``info["last_action"]``, the action applied at the previous step, which by induction is
the action of the freeze step. All cases and episodes run in one batched rollout.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax import validation
from cpgrl_jax.analysis.push import InfoWrapper
from cpgrl_jax.analysis.rollout import Policy, Trajectory, compile_rollout, episode_summary
from cpgrl_jax.envs.base import CpgEnv

FREEZE_STEP = "freeze/step"
"""``State.info`` key: the policy step whose action is held from then on (int32)."""
NEVER = 2**30
"""``FREEZE_STEP`` value of a closed-loop episode."""


def freeze_actions(t: jax.Array, action: jax.Array, state) -> jax.Array:
    """Rollout ``action_hook``: after ``state.info[FREEZE_STEP]``, repeat the last applied action.

    Args:
      t: () policy step index.
      action: (A,) the policy's output at step t.
      state: env state before step t (its info holds ``FREEZE_STEP`` and ``last_action``).

    Returns:
      (A,) the action to apply.
    """
    return jnp.where(t > state.info[FREEZE_STEP], state.info["last_action"], action)


def freezable(env: CpgEnv) -> InfoWrapper:
    """Wraps ``env`` so that reset overrides can set ``FREEZE_STEP`` (default ``NEVER``)."""
    return InfoWrapper(env, {FREEZE_STEP: jnp.asarray(NEVER, jnp.int32)})


@dataclasses.dataclass(frozen=True, kw_only=True)
class AblationConfig:
    """Fixed-CPG ablation settings.

    Attributes:
      speed: commanded forward speed (m/s).
      seconds: run duration (s).
      num_freezes: frozen cases, each at its own random moment.
      earliest_s: earliest freeze moment (s).
      latest_s: latest freeze moment (s).
      episodes: runs per case (different initial states; each shared by all cases).
      warmup_s: start-up time excluded from mean speeds (s).
    """

    speed: float = 2.2
    seconds: float = 10.0
    num_freezes: int = 3
    earliest_s: float = 1.0
    latest_s: float = 5.0
    episodes: int = 1
    warmup_s: float = 1.0

    def __post_init__(self):
        validation.require_finite(self, "AblationConfig")
        if self.speed < 0.0 or self.seconds <= 0.0:
            raise ValueError(f"speed must be >= 0 (m/s) and seconds > 0 (s), got {self.speed}, {self.seconds}")
        if self.num_freezes < 1 or self.episodes < 1:
            raise ValueError(f"num_freezes and episodes must be >= 1, got {self.num_freezes}, {self.episodes}")
        if not 0.0 <= self.earliest_s <= self.latest_s < self.seconds:
            raise ValueError("need 0 <= earliest_s <= latest_s < seconds (s), got "
                             f"{self.earliest_s}, {self.latest_s}, {self.seconds}")

    def num_steps(self, dt: float) -> int:
        """Policy steps per run."""
        return int(round(self.seconds / dt))


def sample_freeze_steps(key: jax.Array, config: AblationConfig, dt: float) -> np.ndarray:
    """``num_freezes`` distinct random freeze steps in ``[earliest_s, latest_s]``, increasing.

    Args:
      key: PRNG key.
      config: settings.
      dt: policy period (s).

    Returns:
      (num_freezes,) int policy steps.
    """
    lo, hi = int(round(config.earliest_s / dt)), int(round(config.latest_s / dt))
    if hi - lo + 1 < config.num_freezes:
        raise ValueError(f"[earliest_s, latest_s] holds {hi - lo + 1} steps, "
                         f"fewer than num_freezes={config.num_freezes}")
    steps = jax.random.choice(key, jnp.arange(lo, hi + 1), (config.num_freezes,), replace=False)
    return np.sort(np.asarray(steps))


class AblationResult(NamedTuple):
    """Closed loop (case 0) and frozen CPG inputs (cases 1..C-1), E episodes each.

    Attributes:
      labels: (C,) case names.
      freeze_step: (C,) freeze policy step (``NEVER`` for the closed loop).
      trajectory: Trajectory (T, C * E, ...), case-major: episode e of case c is column c * E + e.
      distance: (C, E) x travelled until the fall or the end (m).
      fell: (C, E) bool, the env's fall test fired.
      fall_time_s: (C, E) time of the fall (s), NaN without one.
      distance_after_freeze: (C, E) x travelled from the freeze moment on (m); NaN for case 0.
      closed_loop_after_freeze: (C, E) what the closed loop travelled over the same window (m).
      frozen_action: (C, E, A) the held action in [-1, 1] (NaN for case 0).
    """

    labels: tuple[str, ...]
    freeze_step: np.ndarray
    trajectory: Trajectory
    distance: np.ndarray
    fell: np.ndarray
    fall_time_s: np.ndarray
    distance_after_freeze: np.ndarray
    closed_loop_after_freeze: np.ndarray
    frozen_action: np.ndarray

    def case(self, c: int, episode: int = 0) -> Trajectory:
        """Trajectory of one episode of one case, fields (T, ...)."""
        column = c * self.distance.shape[1] + episode
        return jax.tree.map(lambda x: x[:, column], self.trajectory)


def _x_from(traj_x: np.ndarray, last_alive: np.ndarray, start: np.ndarray) -> np.ndarray:
    """x travelled from sample ``start`` to the last alive sample (at least ``start``): (N,) m."""
    end = np.maximum(last_alive, start)
    cols = np.arange(traj_x.shape[1])
    return traj_x[end, cols] - traj_x[start, cols]


def _outcomes(traj: Trajectory, freeze: np.ndarray, shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """Per-episode outcomes of the (T, C * E) trajectory; ``freeze`` is (C * E,) steps."""
    num_cases, episodes = shape
    alive = np.asarray(traj.alive)
    x = np.asarray(traj.base_pos[..., 0])
    last_alive = np.maximum(alive.sum(axis=0) - 1, 0)
    fell = ~alive[-1]
    frozen = freeze < NEVER
    start = np.where(frozen, np.minimum(freeze, x.shape[0] - 1), 0)
    after = np.where(frozen, _x_from(x, last_alive, start), np.nan)
    closed = np.tile(np.arange(episodes), num_cases)  # closed-loop column of each episode
    closed_after = np.where(frozen, _x_from(x[:, closed], last_alive[closed], start), np.nan)
    action = np.asarray(traj.action)[start, np.arange(x.shape[1])]
    return {
        "distance": np.asarray(episode_summary(traj)["distance"]), "fell": fell,
        "fall_time_s": np.where(fell, (last_alive + 1) * traj.dt, np.nan),
        "distance_after_freeze": after, "closed_loop_after_freeze": closed_after,
        "frozen_action": np.where(frozen[:, None], action, np.nan),
    }


def fixed_cpg_ablation(env: CpgEnv, policy: Policy, config: AblationConfig, key: jax.Array,
                       freeze_steps=None) -> AblationResult:
    """Runs the closed-loop policy and ``num_freezes`` frozen-CPG cases in one batched rollout.

    Args:
      env: a task env with a "command" (m/s) in its info (e.g. FlatEnv with trot coupling).
      policy: inference function (obs, key) -> action.
      config: settings.
      key: PRNG key.
      freeze_steps: optional (num_freezes,) policy steps; random in ``[earliest_s, latest_s]`` if None.

    Returns:
      AblationResult (NumPy outcomes, JAX trajectory).
    """
    k_freeze, k_run = jax.random.split(key)
    if freeze_steps is None:
        freeze_steps = sample_freeze_steps(k_freeze, config, env.dt)
    freeze_steps = np.asarray(freeze_steps, dtype=np.int64).reshape(-1)
    num_steps = config.num_steps(env.dt)
    if freeze_steps.size < 1 or (freeze_steps < 0).any() or (freeze_steps >= num_steps).any():
        raise ValueError(f"freeze_steps must lie in [0, {num_steps}) policy steps, got {freeze_steps}")
    cases = np.concatenate([[NEVER], freeze_steps])
    shape = (cases.size, config.episodes)
    freeze = np.repeat(cases, config.episodes)
    keys = jnp.tile(jax.random.split(k_run, config.episodes), (cases.size, 1))
    overrides = {"command": jnp.full(freeze.shape, config.speed, jnp.float32),
                 FREEZE_STEP: jnp.asarray(freeze, jnp.int32)}
    run = compile_rollout(freezable(env), policy, num_steps, action_hook=freeze_actions)
    rec = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), run(keys, overrides))
    traj = Trajectory(**rec, dt=env.dt, mass=env.mass)
    out = {k: v.reshape(shape + v.shape[1:]) for k, v in _outcomes(traj, freeze, shape).items()}
    labels = ("closed loop",) + tuple(f"frozen at {s * env.dt:.2f} s" for s in freeze_steps)
    return AblationResult(labels=labels, freeze_step=cases, trajectory=traj, **out)


def ablation_rows(result: AblationResult) -> list[dict]:
    """One record per case, averaged over its episodes."""
    rows = []
    for c, label in enumerate(result.labels):
        frozen = result.freeze_step[c] < NEVER
        dt = result.trajectory.dt
        rows.append({
            "case": label, "freeze_time_s": float(result.freeze_step[c] * dt) if frozen else float("nan"),
            "distance_m": float(np.mean(result.distance[c])), "fall_rate": float(np.mean(result.fell[c])),
            "first_fall_s": float(np.nanmin(result.fall_time_s[c])) if result.fell[c].any() else float("nan"),
            "distance_after_freeze_m": float(np.mean(result.distance_after_freeze[c])),
            "closed_loop_same_window_m": float(np.mean(result.closed_loop_after_freeze[c])),
            "episodes": int(result.distance.shape[1]),
        })
    return rows
