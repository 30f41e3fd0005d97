"""Lateral push test (Supplementary Method 4): the largest lateral force a policy survives, per speed.

A push is an external force on the trunk, written into MuJoCo's ``xfrc_applied`` (world frame,
applied at the trunk's centre of mass) before every policy step: the push force while the push is
on, zero otherwise. ``xfrc_applied`` is an input that ``mjx.step`` carries unchanged, so the force
acts on all ``physics.substeps`` physics steps of that policy step. :class:`PushWrapper` does this
inside the env's ``step``; each episode's push (start step and force vector) lives in
``State.info`` and is set through reset overrides, so one batched rollout holds many pushes.

The test (:func:`push_sweep`): at every commanded speed and every force level, ``trials`` (50) runs of
``seconds`` (7 s) with a push of ``duration_s`` (0.7 s) along +y or -y (drawn at random) starting at
a random moment; a run has fallen when its base height drops below ``fall_height`` (0.15 m) at
any sample. The largest force survived at a speed is the largest level whose survival rate is at
least ``survival_threshold`` (0.5), then refined by bisection between it and the next level until the
bracket is at most ``resolution`` wide (2.5 N); the whole survival curve is returned as well. The
runs of one speed share their ``trials`` push moments, directions and episode keys at every force
(common random numbers): two forces differ only by the force, so survival falls with force as the
policy does, not as the draws do.

All episodes go through one compiled program: batches are cut into chunks of ``chunk_size``
episodes (the last one padded), and the compiled rollout is cached per (env, policy, steps), so
an unpushed evaluation and a sweep of the same env and policy share it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State, Wrapper
from mujoco import mjx

from cpgrl_jax import validation
from cpgrl_jax.analysis.rollout import Policy, Trajectory, compile_rollout
from cpgrl_jax.envs.base import CpgEnv

PUSH_START = "push/start_step"
"""``State.info`` key: policy step at which the push starts (int32)."""
PUSH_FORCE = "push/force"
"""``State.info`` key: (3,) push force, world frame (N)."""
PUSH_STEP = "push/step"
"""``State.info`` key: policy steps taken since the reset (int32)."""


# ----- pure push arithmetic ----------------------------------------------------------------------
def push_active(step, start_step, duration_steps: int) -> jax.Array:
    """Whether policy step ``step`` lies in the push window ``[start, start + duration)``.

    Args:
      step: (...) policy step index (int).
      start_step: (...) first pushed policy step (int).
      duration_steps: pushed policy steps (int, static).

    Returns:
      (...) bool.
    """
    step, start_step = jnp.asarray(step), jnp.asarray(start_step)
    return (step >= start_step) & (step < start_step + duration_steps)


def push_force(step, start_step, duration_steps: int, force) -> jax.Array:
    """The external force during policy step ``step``: ``force`` inside the window, else zero.

    Args:
      step: (...) policy step index.
      start_step: (...) first pushed policy step.
      duration_steps: pushed policy steps (static).
      force: (..., 3) push force, world frame (N).

    Returns:
      (..., 3) force (N).
    """
    active = push_active(step, start_step, duration_steps)
    return jnp.where(active[..., None], jnp.asarray(force), 0.0)


def lateral_force(magnitude, direction) -> jax.Array:
    """World-frame lateral force vectors ``(0, direction * magnitude, 0)``.

    Args:
      magnitude: (...) force magnitude (N), >= 0.
      direction: (...) +1 for +y, -1 for -y.

    Returns:
      (..., 3) force (N).
    """
    fy = jnp.asarray(magnitude, jnp.float32) * jnp.asarray(direction, jnp.float32)
    zero = jnp.zeros_like(fy)
    return jnp.stack([zero, fy, zero], axis=-1)


def apply_body_force(data: mjx.Data, body: int, force: jax.Array) -> mjx.Data:
    """Sets body ``body``'s external wrench to ``(force, 0 torque)``; other bodies keep theirs.

    Args:
      data: MJX data.
      body: body id.
      force: (3,) force at the body's centre of mass, world frame (N).

    Returns:
      data with ``xfrc_applied[body] = [force, 0, 0, 0]``.
    """
    wrench = jnp.concatenate([jnp.asarray(force, data.xfrc_applied.dtype), jnp.zeros(3, data.xfrc_applied.dtype)])
    return data.replace(xfrc_applied=data.xfrc_applied.at[body].set(wrench))


# ----- wrappers ------------------------------------------------------------------------------------
class InfoWrapper(Wrapper):
    """Adds entries to ``State.info`` that ``reset(rng, overrides)`` can set per episode.

    The wrapped env's own overrides pass through; the added names take their ``defaults`` unless
    overridden (values are cast to the default's dtype and shape).
    """

    def __init__(self, env: CpgEnv, defaults: Mapping[str, Any]):
        super().__init__(env)
        self._defaults = {name: jnp.asarray(value) for name, value in defaults.items()}

    def reset(self, rng: jax.Array, overrides: Mapping[str, Any] | None = None) -> State:
        overrides = dict(overrides or {})
        extra = {name: jnp.asarray(overrides.pop(name, default), default.dtype).reshape(default.shape)
                 for name, default in self._defaults.items()}
        state = self.env.reset(rng, overrides)
        return state.replace(info={**state.info, **extra})


class PushWrapper(InfoWrapper):
    """Applies each episode's push to the trunk inside the physics.

    Info entries (reset overrides): ``PUSH_START`` (int32 policy step, default 0) and
    ``PUSH_FORCE`` ((3,) world force in N, default zero: no push); ``PUSH_STEP`` counts policy steps.
    Before every ``step`` the trunk's ``xfrc_applied`` is set to the push force when
    ``PUSH_START <= PUSH_STEP < PUSH_START + duration_steps`` and to zero otherwise, so
    ``state.pipeline_state.xfrc_applied`` after a step holds the force that acted during it.

    Attributes:
      duration_steps: pushed policy steps, ``round(duration_s / env.dt)``.
      body: trunk body id.
    """

    def __init__(self, env: CpgEnv, duration_s: float = 0.7):
        if duration_s <= 0.0:
            raise ValueError(f"duration_s must be positive (s), got {duration_s}")
        super().__init__(env, {PUSH_START: jnp.zeros((), jnp.int32), PUSH_FORCE: jnp.zeros(3, jnp.float32),
                               PUSH_STEP: jnp.zeros((), jnp.int32)})
        self.duration_steps = max(1, int(round(duration_s / env.dt)))
        self.body = int(env.index.trunk_body)

    def step(self, state: State, action: jax.Array) -> State:
        step = state.info[PUSH_STEP]
        force = push_force(step, state.info[PUSH_START], self.duration_steps, state.info[PUSH_FORCE])
        data = apply_body_force(state.pipeline_state, self.body, force)
        state = self.env.step(state.replace(pipeline_state=data), action)
        return state.replace(info={**state.info, PUSH_STEP: step + 1})


# ----- configuration -------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, kw_only=True)
class PushTestConfig:
    """Lateral push test settings (Supplementary Method 4).

    Attributes:
      forces: push magnitudes tested, increasing (N); include 0 for an unpushed reference.
      trials: runs per (speed, force) level.
      seconds: duration of each run (s).
      duration_s: push duration (s).
      earliest_start_s: earliest push start (s), so the gait has settled after the standing start.
      recovery_s: time left after the push ends, at least (s): the push starts at a uniformly
        random policy step in ``[earliest_start_s, seconds - duration_s - recovery_s]``.
      fall_height: base height below which a run has fallen (m).
      survival_threshold: survival rate a force level needs to count as survived (0..1).
      resolution: width the bracket of the largest force survived is bisected down to (N); None: the
        grid's level, a bracket as wide as its spacing.
      chunk_size: episodes per compiled rollout call; every batch is padded up to a multiple of
        it, so all calls of one env and policy share one compiled program.
    """

    forces: tuple[float, ...] = tuple(float(f) for f in range(0, 151, 10))
    trials: int = 50
    seconds: float = 7.0
    duration_s: float = 0.7
    earliest_start_s: float = 1.0
    recovery_s: float = 1.0
    fall_height: float = 0.15
    survival_threshold: float = 0.5
    resolution: float | None = 2.5
    chunk_size: int = 1024

    def __post_init__(self):
        validation.require_finite(self, "PushTestConfig")
        forces = np.asarray(self.forces, dtype=float)
        if forces.ndim != 1 or forces.size == 0 or (forces < 0).any() or (np.diff(forces) <= 0).any():
            raise ValueError(f"forces must be a non-empty increasing tuple of magnitudes >= 0 (N), got {self.forces}")
        if self.trials < 1 or self.chunk_size < 1:
            raise ValueError(f"trials and chunk_size must be >= 1, got {self.trials}, {self.chunk_size}")
        if self.duration_s <= 0.0 or self.earliest_start_s < 0.0 or self.recovery_s < 0.0:
            raise ValueError("duration_s must be positive, earliest_start_s and recovery_s >= 0 (s)")
        if self.earliest_start_s + self.duration_s + self.recovery_s > self.seconds:
            raise ValueError(f"seconds ({self.seconds}) must cover earliest_start_s + duration_s + recovery_s "
                             f"({self.earliest_start_s} + {self.duration_s} + {self.recovery_s})")
        if self.fall_height < 0.0 or not 0.0 < self.survival_threshold <= 1.0:
            raise ValueError("fall_height must be >= 0 (m) and survival_threshold in (0, 1]")
        if self.resolution is not None and not self.resolution > 0.0:
            raise ValueError(f"resolution must be None or positive (N), got {self.resolution}")

    def refinement_rounds(self) -> int:
        """Bisection rounds that narrow the widest grid bracket to ``resolution``."""
        if self.resolution is None or len(self.forces) < 2:
            return 0
        widest = float(np.max(np.diff(np.asarray(self.forces, dtype=float))))
        return max(0, math.ceil(math.log2(widest / self.resolution))) if widest > self.resolution else 0

    def num_steps(self, dt: float) -> int:
        """Policy steps per run."""
        return int(round(self.seconds / dt))

    def start_range(self, dt: float) -> tuple[int, int]:
        """(earliest, latest) push start, policy steps, inclusive."""
        duration = max(1, int(round(self.duration_s / dt)))
        latest = self.num_steps(dt) - duration - int(round(self.recovery_s / dt))
        return int(round(self.earliest_start_s / dt)), latest


def sample_pushes(key: jax.Array, num: int, config: PushTestConfig, dt: float) -> tuple[jax.Array, jax.Array]:
    """Random push starts and directions.

    Args:
      key: PRNG key.
      num: number of runs.
      config: test settings.
      dt: policy period (s).

    Returns:
      start_steps: (num,) int32 first pushed policy step.
      directions: (num,) +1.0 (+y) or -1.0 (-y), equally likely.
    """
    k_start, k_dir = jax.random.split(key)
    lo, hi = config.start_range(dt)
    start = jax.random.randint(k_start, (num,), lo, hi + 1, dtype=jnp.int32)
    direction = jnp.where(jax.random.bernoulli(k_dir, 0.5, (num,)), 1.0, -1.0)
    return start, direction


# ----- batched runs -------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _wrapped(env: CpgEnv, duration_s: float) -> PushWrapper:
    return env if isinstance(env, PushWrapper) else PushWrapper(env, duration_s)


@functools.lru_cache(maxsize=8)
def _compiled(env: PushWrapper, policy: Policy, num_steps: int) -> Callable:
    return compile_rollout(env, policy, num_steps)


def clear_compiled() -> None:
    """Forgets the cached wrapped envs and compiled rollouts (their memory goes with the next ``gc``)."""
    _wrapped.cache_clear()
    _compiled.cache_clear()


def push_rollout(env: CpgEnv, policy: Policy, key: jax.Array, commands, start_steps, forces, num_steps: int, *,
                 duration_s: float = 0.7, chunk_size: int = 1024,
                 reduce: Callable[[Trajectory, jax.Array], Any] | None = None) -> Any:
    """Runs N pushed (or, with zero force, unpushed) episodes in parallel, chunk by chunk.

    Args:
      env: a task env with a "command" in its info (wrapped in a PushWrapper here unless it is one).
      policy: inference function (obs, key) -> action; pass the same object to every
        call to reuse the compiled rollout.
      key: PRNG key (episode n's reset/policy key is then ``split(key, N)[n]``), or (N, 2) keys, one
        per episode (e.g. the same key for runs that should differ only by their push).
      commands: (N,) commanded forward speed (m/s).
      start_steps: (N,) first pushed policy step.
      forces: (N, 3) push force, world frame (N).
      num_steps: policy steps T per episode.
      duration_s: push duration (s).
      chunk_size: episodes per compiled call (the last chunk is padded).
      reduce: optional ``(Trajectory (T, n), episodes (n,) int) -> pytree of (n, ...) arrays``
        applied to each chunk (``episodes`` are the chunk's indices into the N episodes), so long
        sweeps keep only what they need.

    Returns:
      Trajectory with (T, N, ...) arrays, or the concatenated (N, ...) outputs of ``reduce``.
    """
    commands = jnp.asarray(commands, jnp.float32)
    if commands.ndim != 1:
        raise ValueError(f"commands must be (N,) speeds (m/s), got shape {commands.shape}")
    num = commands.shape[0]
    start_steps = jnp.broadcast_to(jnp.asarray(start_steps, jnp.int32), (num,))
    forces = jnp.broadcast_to(jnp.asarray(forces, jnp.float32), (num, 3))
    if num < 1 or num_steps < 1 or chunk_size < 1:
        raise ValueError(f"need >= 1 episode, step and chunk size, got {num}, {num_steps}, {chunk_size}")
    run = _compiled(_wrapped(env, float(duration_s)), policy, int(num_steps))
    keys = jnp.asarray(key) if jnp.ndim(key) == 2 else jax.random.split(key, num)
    if keys.shape[0] != num:
        raise ValueError(f"got {keys.shape[0]} episode keys for {num} episodes")
    per_episode = {"command": commands, PUSH_START: start_steps, PUSH_FORCE: forces}
    outputs = []
    for lo in range(0, num, chunk_size):
        episodes = jnp.arange(lo, min(lo + chunk_size, num))
        traj = _run_chunk(run, env, keys, per_episode, episodes, chunk_size)
        outputs.append(traj if reduce is None else jax.tree.map(np.asarray, reduce(traj, episodes)))
    if reduce is None:
        return jax.tree.map(lambda *x: jnp.concatenate(x, axis=1), *outputs)
    return jax.tree.map(lambda *x: np.concatenate(x, axis=0), *outputs)


def _run_chunk(run: Callable, env: CpgEnv, keys: jax.Array, per_episode: dict, episodes: jax.Array,
               chunk_size: int) -> Trajectory:
    """Runs ``episodes`` padded to ``chunk_size`` (repeating the last one); returns their (T, n) record."""
    pad = jnp.concatenate([episodes, jnp.full(chunk_size - episodes.shape[0], episodes[-1])])
    rec = run(keys[pad], {name: value[pad] for name, value in per_episode.items()})
    rec = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1)[:, :episodes.shape[0]], rec)
    return Trajectory(**rec, dt=env.dt, mass=env.mass)


def fell_below(traj: Trajectory, fall_height: float) -> jax.Array:
    """(N,) True where the base height dropped below ``fall_height`` (m) at any sample (or went NaN)."""
    return ~jnp.all(traj.base_pos[..., 2] >= fall_height, axis=0)


def max_survived_force(forces, survival_rate, threshold: float = 0.5) -> np.ndarray:
    """The largest force level whose survival rate is at least ``threshold``.

    Args:
      forces: (M,) force levels, increasing (N).
      survival_rate: (..., M) fraction of runs that did not fall at each level.
      threshold: rate needed (0..1).

    Returns:
      (...) force (N); NaN where no level, not even the weakest, reaches the threshold.
    """
    forces, rate = np.asarray(forces, dtype=float), np.asarray(survival_rate, dtype=float)
    if rate.shape[-1:] != forces.shape:
        raise ValueError(f"survival_rate's last axis must match forces {forces.shape}, got {rate.shape}")
    ok = rate >= threshold
    best = np.where(ok, forces, -np.inf).max(axis=-1)
    return np.where(ok.any(axis=-1), best, np.nan)


class PushSweepResult(NamedTuple):
    """Outcome of :func:`push_sweep`; S speeds, M force levels, K trials each, R bisection rounds.

    Attributes:
      speeds: (S,) commanded speeds (m/s).
      forces: (M,) push magnitudes of the grid (N).
      survived: (S, M, K) bool, base height stayed >= fall_height for the whole run.
      terminated: (S, M, K) bool, the env's own fall test fired (low base, tilt or trunk contact).
      start_s: (S, K) push start (s), the same at every force.
      direction: (S, K) +1 (+y) or -1 (-y), the same at every force.
      lateral_drift: (S, M, K) base y displacement from the push start to the end of the run
        times the push direction (m): positive when pushed the way the force points.
      survival_rate: (S, M) fraction of runs survived.
      max_force: (S,) largest force survived at ``survival_threshold`` (N), after the bisection; NaN
        where not even the weakest level is survived.
      max_force_bracket: (S, 2) the force survived and the weakest force found not survived above it
        (N): the measurement's resolution is their difference; inf where the strongest level is survived
        (``max_force`` is then only a lower bound), NaN where none is.
      refined_forces: (R, S) forces of the bisection rounds (N).
      refined_rate: (R, S) survival rate at them.
    """

    speeds: np.ndarray
    forces: np.ndarray
    survived: np.ndarray
    terminated: np.ndarray
    start_s: np.ndarray
    direction: np.ndarray
    lateral_drift: np.ndarray
    survival_rate: np.ndarray
    max_force: np.ndarray
    max_force_bracket: np.ndarray
    refined_forces: np.ndarray
    refined_rate: np.ndarray


def _sweep_reduce(fall_height: float, start_steps: jax.Array) -> Callable[[Trajectory, jax.Array], dict]:
    """Per-chunk reduction of pushed runs to per-episode outcomes."""

    def reduce(traj: Trajectory, episodes: jax.Array) -> dict:
        y = traj.base_pos[..., 1]
        before_push = jnp.maximum(start_steps[episodes] - 1, 0)
        y0 = jnp.take_along_axis(y, before_push[None], axis=0)[0]
        return {"survived": ~fell_below(traj, fall_height), "terminated": ~traj.alive[-1], "drift": y[-1] - y0}

    return reduce


def grid_bracket(forces, survival_rate, threshold: float = 0.5) -> np.ndarray:
    """(..., 2) [largest level survived, the next level up] of each survival curve.

    Args:
      forces: (M,) force levels, increasing (N).
      survival_rate: (..., M) fraction of runs survived at each level.
      threshold: rate needed (0..1).

    Returns:
      (..., 2) forces (N); the upper end is inf where the strongest level is survived, both NaN where
      no level is.
    """
    forces = np.asarray(forces, dtype=float)
    low = max_survived_force(forces, survival_rate, threshold)
    index = np.searchsorted(forces, np.nan_to_num(low, nan=-1.0), side="right")
    high = np.where(index < forces.size, forces[np.minimum(index, forces.size - 1)], np.inf)
    return np.stack([low, np.where(np.isnan(low), np.nan, high)], axis=-1)


def bisect_brackets(bracket, survival_rate_at: Callable[[np.ndarray], np.ndarray], rounds: int,
                    threshold: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Narrows each [survived, not survived] force bracket by bisection.

    Args:
      bracket: (S, 2) forces (N), e.g. from :func:`grid_bracket`; rows with a non-finite end stay as they are.
      survival_rate_at: (S,) forces (N) -> (S,) survival rates; called once per round with every row's
        midpoint (0 N for rows left as they are).
      rounds: bisection rounds R; each halves every open bracket.
      threshold: rate a force needs to count as survived (0..1).

    Returns:
      (bracket (S, 2), forces tried (R, S), their rates (R, S)); NaN in the last two where a row stayed.
    """
    bracket = np.array(bracket, dtype=float)
    forces, rates = [], []
    for _ in range(rounds):
        open_ = np.isfinite(bracket).all(axis=-1)
        mid = np.where(open_, bracket.mean(axis=-1), 0.0)
        rate = np.asarray(survival_rate_at(mid), dtype=float)
        survived = rate >= threshold
        bracket[open_ & survived, 0] = mid[open_ & survived]
        bracket[open_ & ~survived, 1] = mid[open_ & ~survived]
        forces.append(np.where(open_, mid, np.nan))
        rates.append(np.where(open_, rate, np.nan))
    num = bracket.shape[0]
    return bracket, np.asarray(forces).reshape(-1, num), np.asarray(rates).reshape(-1, num)


def push_sweep(env: CpgEnv, policy: Policy, speeds: tuple[float, ...], config: PushTestConfig,
               key: jax.Array) -> PushSweepResult:
    """Survival rate vs push force at each speed, and the largest force survived to ``config.resolution``.

    The grid's ``S * M * K`` runs go in parallel, then each bisection round's ``S * K`` runs (one force per
    speed, the midpoint of its bracket).

    Args:
      env: a task env with a "command" (m/s) in its info (e.g. FlatEnv).
      policy: inference function (obs, key) -> action.
      speeds: commanded forward speeds (m/s).
      config: test settings.
      key: PRNG key.

    Returns:
      PushSweepResult (NumPy arrays).
    """
    speeds_a = np.asarray(speeds, dtype=float)
    if speeds_a.ndim != 1 or speeds_a.size == 0 or (speeds_a < 0).any():
        raise ValueError(f"speeds must be a non-empty sequence of speeds >= 0 (m/s), got {speeds}")
    num_speeds, trials = speeds_a.size, config.trials
    k_push, k_run = jax.random.split(key)
    start, direction = (np.asarray(x).reshape(num_speeds, trials)
                        for x in sample_pushes(k_push, num_speeds * trials, config, env.dt))
    episode_keys = np.asarray(jax.random.split(k_run, num_speeds * trials)).reshape(num_speeds, trials, -1)

    def run(magnitudes: np.ndarray) -> dict:
        """Outcomes of every speed's K runs at each of its forces: magnitudes (S, L) -> (S, L, K) arrays."""
        levels = magnitudes.shape[1]
        tile = lambda x: np.broadcast_to(x[:, None], (num_speeds, levels, *x.shape[1:])).reshape(  # noqa: E731
            num_speeds * levels * trials, *x.shape[2:])
        starts = tile(start)
        forces = lateral_force(np.repeat(magnitudes.reshape(-1), trials), tile(direction))
        out = push_rollout(env, policy, jnp.asarray(tile(episode_keys)), np.repeat(speeds_a, levels * trials),
                           starts, forces, config.num_steps(env.dt), duration_s=config.duration_s,
                           chunk_size=config.chunk_size, reduce=_sweep_reduce(config.fall_height, jnp.asarray(starts)))
        return {name: value.reshape(num_speeds, levels, trials) for name, value in out.items()}

    grid = np.asarray(config.forces, dtype=float)
    out = run(np.broadcast_to(grid, (num_speeds, grid.size)))
    rate = out["survived"].mean(axis=-1)
    bracket = grid_bracket(grid, rate, config.survival_threshold)
    bracket, refined_forces, refined_rate = bisect_brackets(
        bracket, lambda f: run(f[:, None])["survived"].mean(axis=-1)[:, 0], config.refinement_rounds(),
        config.survival_threshold)
    return PushSweepResult(
        speeds=speeds_a, forces=grid, survived=out["survived"], terminated=out["terminated"],
        start_s=start * env.dt, direction=direction, lateral_drift=out["drift"] * direction[:, None, :],
        survival_rate=rate, max_force=bracket[:, 0], max_force_bracket=bracket,
        refined_forces=np.asarray(refined_forces).reshape(-1, num_speeds),
        refined_rate=np.asarray(refined_rate).reshape(-1, num_speeds))


def survival_rows(result: PushSweepResult) -> list[dict]:
    """One record per (speed, force) of the grid (``stage`` "grid": survival rate, env-termination rate, mean
    drift in m) and per bisection round (``stage`` "bisection": survival rate)."""
    rows, trials = [], int(result.survived.shape[-1])
    for s, speed in enumerate(result.speeds):
        for m, force in enumerate(result.forces):
            rows.append({"speed": float(speed), "stage": "grid", "force": float(force),
                         "survival_rate": float(result.survival_rate[s, m]),
                         "termination_rate": float(result.terminated[s, m].mean()),
                         "mean_drift": float(np.mean(result.lateral_drift[s, m])), "trials": trials})
        for force, rate in zip(result.refined_forces[:, s], result.refined_rate[:, s]):
            if np.isfinite(force):
                rows.append({"speed": float(speed), "stage": "bisection", "force": float(force),
                             "survival_rate": float(rate), "termination_rate": float("nan"),
                             "mean_drift": float("nan"), "trials": trials})
    return rows
