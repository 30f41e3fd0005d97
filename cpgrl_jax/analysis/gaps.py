"""Gap-crossing evaluation: success vs gap width (and speed), all courses in one batched rollout.

``evaluate_gap_crossing`` runs a policy on ``courses`` fixed courses per (width, v_max) pair: every
gap of a course has the same width, the landings are drawn from the course's landing range with a
fixed seed (so every width and speed sees the same landings), and v_max is set through the reset
override ``command``. One row per (width, speed):

  * ``success``: fraction of episodes whose base crossed every gap without falling (reaching the
    finish line ends an episode without a fall);
  * ``gaps_crossed``: mean number of gaps the base crossed before the episode ended;
  * ``mean_speed``: mean forward (world x) base speed over the live samples after ``warmup_s`` (m/s);
  * ``peak_force``: mean over the episodes of the largest foot normal force of the episode (N);
  * ``airborne_near_gaps``: fraction of the live samples with the base within ``near_gap``
    metres of a gap that have all four feet in the air (``gait.all_feet_airborne_fraction``), a
    pronk/flight indicator;
  * ``fall_rate``, ``courses``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from cpgrl_jax.analysis.gait import all_feet_airborne_fraction
from cpgrl_jax.terrain.gaps import GapCourseConfig, GapLayout, fixed_layout, gaps_crossed

Policy = Callable[[jax.Array, jax.Array], jax.Array]
"""(obs (obs_size,), key) -> action (A,), e.g. ``training.load_policy``'s inference function."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class GapEvalConfig:
    """What ``evaluate_gap_crossing`` runs.

    Attributes:
      widths: gap widths, one block of courses each (m).
      speeds: v_max values (the env's ``command``), one block each per width (m/s).
      courses: fixed courses per (width, speed).
      seconds: rollout length (s); long enough to reach the finish line at the slowest speed.
      warmup_s: start-up time left out of the mean speed (s).
      near_gap: a sample is "near a gap" when the base is within this distance of one (m).
      seed: seed of the landings and of the rollout.
    """

    widths: tuple[float, ...] = (0.15, 0.25, 0.30)
    speeds: tuple[float, ...] = (1.3,)
    courses: int = 256
    seconds: float = 12.0
    warmup_s: float = 1.0
    near_gap: float = 0.3
    seed: int = 0

    def __post_init__(self):
        if not self.widths or min(self.widths) <= 0.0:
            raise ValueError(f"widths must be a non-empty tuple of positive widths (m), got {self.widths}")
        if not self.speeds or min(self.speeds) <= 0.0:
            raise ValueError(f"speeds must be a non-empty tuple of positive speeds (m/s), got {self.speeds}")
        if self.courses < 1:
            raise ValueError(f"courses must be >= 1, got {self.courses}")
        if self.seconds <= 0.0 or self.warmup_s < 0.0 or self.near_gap < 0.0:
            raise ValueError("seconds must be > 0, warmup_s and near_gap >= 0")


@struct.dataclass
class GapRecord:
    """Time-major gap rollout record: T samples at the policy rate, N episodes.

    Attributes:
      base_x: (T, N) world x of the base (m).
      forward_speed: (T, N) world x velocity of the base (m/s).
      contact: (T, N, 4) foot contact flags.
      peak_foot_force: (T, N) largest foot normal force over the step's substeps (N).
      gaps_crossed: (T, N) int, gaps of the episode's course the base has crossed.
      fall: (T, N) the step ended in a fall.
      live: (T, N) the episode had not ended before this step (the ending step is live).
    """

    base_x: jax.Array
    forward_speed: jax.Array
    contact: jax.Array
    peak_foot_force: jax.Array
    gaps_crossed: jax.Array
    fall: jax.Array
    live: jax.Array


def eval_layouts(course: GapCourseConfig, widths: tuple[float, ...], courses: int, key: jax.Array) -> GapLayout:
    """Fixed courses: ``courses`` landing draws, repeated for each width (all gaps of one width).

    Args:
      course: course description (gap count, landing range, platforms).
      widths: W gap widths (m).
      courses: C courses per width.
      key: PRNG key of the landings.

    Returns:
      A GapLayout batched over W * C courses, width-major.
    """
    low, high = course.landing_length_range
    landings = jax.random.uniform(key, (courses, course.num_gaps - 1), minval=low, maxval=high)
    layouts = [jax.vmap(lambda land, w=w: fixed_layout(w, land, course))(landings) for w in widths]
    return jax.tree.map(lambda *x: jnp.concatenate(x), *layouts)


def gap_rollout(env, policy: Policy, key: jax.Array, layouts: GapLayout, commands: jax.Array,
                num_steps: int) -> GapRecord:
    """Runs one episode per course in parallel under one jit (no auto-reset).

    Args:
      env: a GapEnv (its curriculum must be off, or the course changes at the time limit).
      policy: inference function (obs, key) -> action.
      key: PRNG key.
      layouts: N courses (batched GapLayout).
      commands: (N,) v_max per episode (m/s).
      num_steps: policy steps T.

    Returns:
      The (T, N) record.

    Raises:
      ValueError: if the env's curriculum is on.
    """
    if env.config.curriculum.enabled:
        raise ValueError("evaluate with curriculum.enabled=False so that each episode keeps its course")

    def run(k, layout, command):
        k_reset, k_run = jax.random.split(k)
        state = env.reset(k_reset, {"layout": layout, "command": command})

        def body(carry, k_step):
            state, live = carry
            state = env.step(state, policy(state.obs, k_step))
            m, x = state.metrics, env.base_pose(state.pipeline_state)[0][0]
            rec = GapRecord(base_x=x, forward_speed=m["forward_speed"], contact=env.foot_contact(state.pipeline_state),
                            peak_foot_force=m["peak_foot_force"], gaps_crossed=gaps_crossed(layout, x),
                            fall=m["fall"] > 0, live=live)
            return (state, live & (state.done == 0)), rec

        _, rec = jax.lax.scan(body, (state, jnp.array(True)), jax.random.split(k_run, num_steps))
        return rec

    num = commands.shape[0]
    rec = jax.jit(jax.vmap(run))(jax.random.split(key, num), layouts, commands)
    return jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), rec)


def near_gaps(layouts: GapLayout, base_x: np.ndarray, distance: float) -> np.ndarray:
    """(T, N) bool: the base is within ``distance`` m of a gap of its own course (N courses)."""
    x = np.asarray(base_x)[..., None]
    start = np.asarray(layouts.gap_start)[None] - distance
    end = np.asarray(layouts.gap_end)[None] + distance
    return np.any((x >= start) & (x <= end), axis=-1)


def episode_stats(record: GapRecord, num_gaps: int, dt: float, warmup_s: float) -> dict[str, np.ndarray]:
    """Per-episode numbers of a record: success, fell, crossed, mean speed, peak force; each (N,)."""
    rec = jax.tree.map(np.asarray, record)
    live = rec.live
    fell = np.any(rec.fall & live, axis=0)
    crossed = np.max(np.where(live, rec.gaps_crossed, 0), axis=0)
    t = np.arange(live.shape[0])[:, None] * dt
    moving = live & (t >= warmup_s)
    speed = np.sum(rec.forward_speed * moving, axis=0) / np.maximum(moving.sum(axis=0), 1)
    peak = np.max(np.where(live, rec.peak_foot_force, 0.0), axis=0)
    return {"success": (crossed >= num_gaps) & ~fell, "fell": fell, "crossed": crossed, "mean_speed": speed,
            "peak_force": peak}


def airborne_fraction(contact: np.ndarray, mask: np.ndarray) -> float:
    """Fraction of the masked samples (T, N) with all four feet airborne; NaN with < 2 samples."""
    samples = np.asarray(contact)[np.asarray(mask)]
    if samples.shape[0] < 2:
        return math.nan
    return float(all_feet_airborne_fraction(samples))


def crossing_table(record: GapRecord, layouts: GapLayout, cfg: GapEvalConfig, num_gaps: int,
                   dt: float) -> list[dict]:
    """One row per (width, speed) block of a width-major, then speed-major, record (see module doc)."""
    stats = episode_stats(record, num_gaps, dt, cfg.warmup_s)
    near = near_gaps(layouts, record.base_x, cfg.near_gap) & np.asarray(record.live)
    contact = np.asarray(record.contact)
    rows = []
    for block, (width, speed) in enumerate((w, v) for w in cfg.widths for v in cfg.speeds):
        sl = slice(block * cfg.courses, (block + 1) * cfg.courses)
        rows.append({
            "width": float(width), "speed": float(speed), "courses": cfg.courses,
            "success": float(np.mean(stats["success"][sl])),
            "gaps_crossed": float(np.mean(stats["crossed"][sl])),
            "mean_speed": float(np.mean(stats["mean_speed"][sl])),
            "peak_force": float(np.mean(stats["peak_force"][sl])),
            "airborne_near_gaps": airborne_fraction(contact[:, sl], near[:, sl]),
            "fall_rate": float(np.mean(stats["fell"][sl])),
        })
    return rows


def evaluate_gap_crossing(env, policy: Policy, cfg: GapEvalConfig) -> tuple[list[dict], GapRecord]:
    """Crossing success vs gap width and speed, all courses in one batched rollout.

    Args:
      env: a GapEnv with its curriculum off.
      policy: inference function (obs, key) -> action.
      cfg: widths, speeds, courses per block, duration.

    Returns:
      (rows, record): one row per (width, speed), width-major (see the module docstring), and the
      (T, N) record with N = len(widths) * len(speeds) * courses, in the same block order.
    """
    course = env.config.course
    key_layout, key_run = jax.random.split(jax.random.PRNGKey(cfg.seed))
    per_width = eval_layouts(course, cfg.widths, cfg.courses, key_layout)
    num_speeds = len(cfg.speeds)
    # Width-major, then speed-major blocks of `courses` episodes.
    layouts = jax.tree.map(
        lambda x: jnp.repeat(x.reshape((len(cfg.widths), 1, cfg.courses) + x.shape[1:]), num_speeds, axis=1)
        .reshape((-1,) + x.shape[1:]), per_width)
    commands = jnp.tile(jnp.repeat(jnp.asarray(cfg.speeds, jnp.float32), cfg.courses), len(cfg.widths))
    num_steps = int(round(cfg.seconds / env.dt))
    record = gap_rollout(env, policy, key_run, layouts, commands, num_steps)
    return crossing_table(record, layouts, cfg, course.num_gaps, env.dt), record
