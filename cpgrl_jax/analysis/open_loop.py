"""The robot's own energetics per gait: the CPG driven open loop by constant inputs, no policy.

Each episode holds one constant action (the same amplitude and frequency on all four legs, so the coupled CPG's
gait sets the legs' phases) for ``seconds``; from the samples after ``warmup_s`` it reports the mean forward speed,
the cost of transport of the motors and of the joints' passive terms, and whether it stayed up and on course.
Over a grid of actions, the cheapest viable episode per speed bin is the lower envelope of what that gait costs
at that speed with constant inputs: if the walk's envelope lies below the trot's at low speed and above it at high
speed, the physics itself has the walk -> trot crossover, and a trained pair that reverses it (issue 52) reverses
it through training. Closed-loop policies can do better than constant inputs, so the envelope bounds what is
possible from above, and it compares the gaits under one rule.

Mechanism: :func:`open_loop` adds ``State.info[ACTION]`` (set per episode through reset overrides) and
:func:`hold_action` is the rollout ``action_hook`` that applies it at every step.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax import validation
from cpgrl_jax.analysis.cot import GRAVITY
from cpgrl_jax.analysis.push import InfoWrapper
from cpgrl_jax.analysis.rollout import Trajectory, compile_rollout
from cpgrl_jax.cpg import pattern
from cpgrl_jax.envs.base import CpgEnv

ACTION = "open_loop/action"
"""``State.info`` key: the constant action of the episode, (A,) in [-1, 1]."""


def hold_action(t: jax.Array, action: jax.Array, state) -> jax.Array:
    """Rollout ``action_hook``: the episode's constant action ``state.info[ACTION]`` instead of the policy's."""
    del t, action
    return state.info[ACTION]


def open_loop(env: CpgEnv) -> InfoWrapper:
    """Wraps ``env`` so that reset overrides can set ``ACTION`` (default: the zero action, mid-range inputs)."""
    return InfoWrapper(env, {ACTION: jnp.zeros(env.action_size)})


@dataclasses.dataclass(frozen=True, kw_only=True)
class OpenLoopConfig:
    """Grid and measurement of the open-loop sweep.

    Attributes:
      amplitudes: amplitude actions in [-1, 1] (all four legs' mu inputs; -1 is the range's low end).
      frequencies: frequency actions in [-1, 1] (all four legs' omega inputs).
      seconds: episode length (s).
      warmup_s: start-up time left out of every measure (s); the CPG's amplitude and the gait settle in it.
      episodes: episodes per grid point (initial joint noise and CPG phases differ).
      min_speed: slower episodes are "standing", not locomotion (m/s).
      max_heading_rad: an episode whose yaw leaves this band around the start, or whose lateral speed exceeds
        ``max_heading_rad`` times its forward speed, is off course (rad).
      speed_bins: edges of the speed bins of the envelope (m/s), increasing.
    """

    amplitudes: tuple[float, ...] = tuple(np.round(np.linspace(-0.6, 1.0, 9), 4))
    frequencies: tuple[float, ...] = tuple(np.round(np.linspace(-0.8, 1.0, 10), 4))
    seconds: float = 6.0
    warmup_s: float = 2.0
    episodes: int = 2
    min_speed: float = 0.05
    max_heading_rad: float = 0.35
    speed_bins: tuple[float, ...] = tuple(np.round(np.arange(0.1, 2.31, 0.2), 4))

    def __post_init__(self):
        validation.require_finite(self, "OpenLoopConfig")
        for name in ("amplitudes", "frequencies"):
            values = getattr(self, name)
            if not values or any(not -1.0 <= v <= 1.0 for v in values):
                raise ValueError(f"OpenLoopConfig.{name} must be a non-empty list of actions in [-1, 1], got {values}")
        if not 0.0 <= self.warmup_s < self.seconds:
            raise ValueError(f"need 0 <= warmup_s < seconds (s), got {self.warmup_s}, {self.seconds}")
        if self.episodes < 1 or self.min_speed < 0.0 or self.max_heading_rad <= 0.0:
            raise ValueError("need episodes >= 1, min_speed >= 0 and max_heading_rad > 0, got "
                             f"{self.episodes}, {self.min_speed}, {self.max_heading_rad}")
        if len(self.speed_bins) < 2 or np.any(np.diff(self.speed_bins) <= 0):
            raise ValueError(f"OpenLoopConfig.speed_bins must be >= 2 increasing edges, got {self.speed_bins}")

    def grid(self, action_size: int) -> np.ndarray:
        """(P, action_size) constant actions, amplitude-major: [mu x 4, omega x 4, zeros for the rest]."""
        amp, freq = np.meshgrid(self.amplitudes, self.frequencies, indexing="ij")
        actions = np.zeros((amp.size, action_size), np.float32)
        actions[:, 0:4], actions[:, 4:8] = amp.reshape(-1, 1), freq.reshape(-1, 1)
        return actions


def episode_measures(traj: Trajectory, warmup_s: float, min_speed: float, max_heading_rad: float
                     ) -> dict[str, jax.Array]:
    """Per-episode measures of an open-loop rollout, from the samples after ``warmup_s``.

    Args:
      traj: (T, N, ...) record.
      warmup_s: left-out start (s).
      min_speed: below this mean forward speed the episode is not locomotion (m/s).
      max_heading_rad: yaw band and lateral-to-forward speed ratio of an episode on course.

    Returns:
      dict of (N,) arrays: ``speed`` (mean world-x velocity, m/s), ``cot`` (motors: mean sum |tau dq| over
      m g speed; NaN where speed <= 0), ``passive_cot`` (what the joints' passive damping and friction dissipate, same units),
      ``duty`` (the feet's mean share of samples in contact), ``fell``, ``off_course``, ``viable`` (up, on course and faster than ``min_speed``).
    """
    t = jnp.arange(traj.alive.shape[0])[:, None] * traj.dt
    window = t >= warmup_s
    n = jnp.maximum(window.sum(axis=0), 1)
    mean = lambda x: jnp.where(window, x, 0.0).sum(axis=0) / n  # noqa: E731
    speed = mean(traj.base_lin_vel[..., 0])
    lateral = jnp.abs(mean(traj.base_lin_vel[..., 1]))
    weight = jnp.where(speed > 0.0, traj.mass * GRAVITY * speed, jnp.nan)  # no CoT for no forward progress
    yaw = traj.rpy[..., 2] - traj.rpy[:1, :, 2]
    yaw = jnp.abs(jnp.arctan2(jnp.sin(yaw), jnp.cos(yaw)))
    off_course = jnp.any(window & (yaw > max_heading_rad), axis=0) | (lateral > max_heading_rad * jnp.abs(speed))
    fell = ~traj.alive[-1]
    return {"speed": speed, "cot": mean(traj.power) / weight, "passive_cot": mean(traj.passive_power) / weight,
            "duty": mean(traj.contact.astype(jnp.float32).mean(axis=-1)), "fell": fell, "off_course": off_course, "viable": ~fell & ~off_course & (speed > min_speed)}


def sweep(env: CpgEnv, config: OpenLoopConfig, key: jax.Array) -> dict[str, np.ndarray]:
    """Every grid action of ``config`` for ``config.episodes`` episodes of ``env``, in one batched rollout.

    Returns:
      dict of (P, E) arrays (P grid points, amplitude-major as ``config.grid``): the measures of
      :func:`episode_measures`, and ``amplitude`` / ``frequency`` (P,) actions with ``mu`` / ``omega`` (P,)
      the CPG inputs they map to (the range's units: mu, rad/s).
    """
    actions = config.grid(env.action_size)
    points = actions.shape[0]
    wrapped = open_loop(env)
    steps = int(round(config.seconds / env.dt))
    run = compile_rollout(wrapped, lambda obs, k: jnp.zeros(env.action_size), steps, hold_action)
    per_episode = jnp.repeat(jnp.asarray(actions), config.episodes, axis=0)
    rec = run(jax.random.split(key, points * config.episodes), {ACTION: per_episode})
    traj = Trajectory(**jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), rec), dt=env.dt, mass=env.mass)
    measures = episode_measures(traj, config.warmup_s, config.min_speed, config.max_heading_rad)
    out = {k: np.asarray(v).reshape(points, config.episodes) for k, v in measures.items()}
    mu, omega, _ = jax.vmap(lambda a: pattern.split_action(a, env.config.ranges))(jnp.asarray(actions))
    mu, omega = np.asarray(mu[:, 0]), np.asarray(omega[:, 0])
    return {**out, "amplitude": actions[:, 0], "frequency": actions[:, 4], "mu": mu, "omega": omega}


def envelope(speed: np.ndarray, cot: np.ndarray, viable: np.ndarray, bins: tuple[float, ...]) -> list[dict]:
    """The cheapest viable episode per speed bin.

    Args:
      speed, cot, viable: (...) per-episode speed (m/s), CoT and viability, any equal shapes (flattened).
      bins: bin edges (m/s), increasing; a bin holds speeds in [low, high).

    Returns:
      one dict per bin: ``low``, ``high``, ``viable`` (count), ``min_cot`` and ``speed_at_min`` (NaN where no
      viable episode), ``index`` (the flat index of that episode, -1 where none).
    """
    speed, cot, viable = (np.asarray(x).reshape(-1) for x in (speed, cot, viable))
    if not speed.shape == cot.shape == viable.shape:
        raise ValueError(f"speed, cot and viable must have one shape, got {speed.shape}, {cot.shape}, {viable.shape}")
    rows = []
    for low, high in zip(bins[:-1], bins[1:]):
        inside = viable.astype(bool) & (speed >= low) & (speed < high)
        index = int(np.flatnonzero(inside)[np.argmin(cot[inside])]) if inside.any() else -1
        rows.append({"low": float(low), "high": float(high), "viable": int(inside.sum()),
                     "min_cot": float(cot[index]) if index >= 0 else float("nan"),
                     "speed_at_min": float(speed[index]) if index >= 0 else float("nan"), "index": index})
    return rows


def crossovers(walk: list[dict], trot: list[dict]) -> list[dict]:
    """Where the cheaper gait's envelope changes between bins that both gaits reach.

    Args:
      walk, trot: :func:`envelope` rows of the two gaits over the same bins (``low``, ``high``, ``min_cot``).

    Returns:
      one dict per change: ``speed`` (m/s; the boundary between the two bins, their shared edge or the midpoint of
      a run of bins where a gait has no viable episode), ``below`` and ``above`` (the cheaper gait on either side;
      the study's walk -> trot transition is below "walk", above "trot").
    """
    edges, cheaper = [], []
    for w, t in zip(walk, trot):
        if np.isfinite(w["min_cot"]) and np.isfinite(t["min_cot"]) and w["min_cot"] != t["min_cot"]:
            edges.append((w["low"], w["high"]))
            cheaper.append("walk" if w["min_cot"] < t["min_cot"] else "trot")
    return [{"speed": 0.5 * (edges[i][1] + edges[i + 1][0]), "below": cheaper[i], "above": cheaper[i + 1]}
            for i in range(len(cheaper) - 1) if cheaper[i] != cheaper[i + 1]]
