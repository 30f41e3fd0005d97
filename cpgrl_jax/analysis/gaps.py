"""Gap-crossing evaluation: success vs gap width (and speed), all courses in one batched rollout.

``evaluate_gap_crossing`` runs a policy on ``courses`` fixed courses per (width, v_max) pair: every
gap of a course has the same width, the landings are drawn from the course's landing range with a
fixed seed (so every width and speed sees the same landings), and v_max is set through the reset
override ``command``. One row per (width, speed):

  * ``success``: fraction of episodes whose base crossed every gap without falling (reaching the
    finish line ends an episode without a fall); ``success_low`` / ``success_high``, its Wilson 95% interval
    over the block's episodes (``stats.wilson_interval``);
  * ``gaps_crossed``: mean number of gaps the base crossed before the episode ended;
  * ``mean_speed``: mean forward (world x) base speed over the live samples after ``warmup_s`` (m/s);
  * ``peak_force``: mean over the episodes of the largest foot normal force of the episode (N);
  * ``airborne_near_gaps``: fraction of the live samples with the base within ``near_gap``
    metres of a gap that have all four feet in the air (``gait.all_feet_airborne_fraction``), a
    pronk/flight indicator;
  * ``falls_near_gaps``: fraction of the block's falls with the base within ``near_gap`` metres of a
    gap at the step of the fall (``gap_distance`` at ``at_fall``; NaN without falls): falling into or
    at a gap vs falling on a platform (an unstable gait); compare it with
  * ``time_near_gaps``: fraction of the live samples with the base within ``near_gap`` of a gap, the
    share a fall would have if falls were spread evenly along the episodes;
  * ``episode_return``: mean over the episodes of the env's reward r2 summed over the live steps,
    under the env's own weights (``experiments.eval_gap --viability ...`` scores a policy under
    other weights);
  * ``pitch_over_gaps`` / ``pitch_elsewhere``: mean base pitch (deg, positive nose down) over the live
    samples after ``warmup_s`` with the base over a gap / not over one, and ``roll_over_gaps`` /
    ``roll_elsewhere`` the mean |roll| (deg) of the same samples (Supplementary Fig. 7's question: does the
    body tilt at the gaps?); NaN for records built without ``roll_pitch``;
  * ``fall_rate``, ``courses``;
  * ``action_saturation`` / ``action_jump``: smoothness of the CPG inputs (``smoothness.action_smoothness``
    over all action components and live steps): the share of steps with |a| at least
    ``SmoothnessConfig.saturation`` (0.99 by default) and the mean |a_t - a_{t-1}|; NaN for records
    built without ``action``.

Where the falls happen: ``gap_falls`` (the gaps each episode reached, the one it fell at) and
``fall_hazard_table`` (falls per reached gap by the length of the landing after it).

Beyond the table (used by ``experiments.gap_study``): ``block_cost_of_transport`` (CoT of each
block from the record's mechanical power) and ``gap_gaits``, the gaits around gaps: all-feet
airborne samples near vs away from gaps, and the gait class (``gait.classify_gait``, debounced, the
per-window classifier of ``gait.classify_windows``) of short windows ending where the base crosses
each gap vs windows that stay far from every gap, with the footfalls of those windows pooled
(``pooled_footfalls``: each leg's touchdown phase after FL, its consistency across windows, and the
duty factor), so an irregular gait still shows which legs move together. The same windows also get the
gait of the CPG phases (``gait.classify_phases``: the oscillators' phase lags behind FL, which need no
complete stride inside a short window) and whether they hold an all-four-feet flight of at least
``GapGaitConfig.min_flight_s`` (``gait.flight_mask``). ``course_trace`` takes one
episode of a record with the CPG inputs per leg and where the base and each foot were over a gap
(Supplementary Fig. 8).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from cpgrl_jax.analysis.cot import cost_of_transport
from cpgrl_jax.analysis.gait import (DEBOUNCE, GAITS, MIN_FLIGHT_S, GaitFeatures, PhaseGaitConfig,
                                     all_feet_airborne_fraction, circular_mean, classify_features, classify_phases,
                                     flight_mask, gait_features, phase_distance)
from cpgrl_jax.analysis.rollout import Policy, as_argument
from cpgrl_jax.analysis.smoothness import SmoothnessConfig, action_smoothness
from cpgrl_jax.analysis.stats import resample_weights, wilson_interval
from cpgrl_jax.cpg import pattern
from cpgrl_jax import validation
from cpgrl_jax.terrain.gaps import (MAX_GAP_WIDTH, GapCourseConfig, GapLayout, authors_course, fixed_layout,
                                    gaps_crossed, in_gap, sample_layout)


EVAL_COURSES = ("random", "authors")
"""Courses of ``eval_course``: random landings with fixed widths, or the authors' course."""

AUTHORS_EVAL_GAPS = 12
"""Gaps of the authors' course in an evaluation: its first two groups (0.30 m x 3, 0.40 m x 3, twice), 12.5 m to
the finish line, which a robot at 1.0 m/s reaches in a 20 s episode."""


def eval_course(current: GapCourseConfig, course: str) -> GapCourseConfig:
    """The course config to evaluate an env of course ``current`` on (with its curriculum off): "random" courses
    (``current``, or our default random courses if ``current`` is fixed; ``GapEvalConfig.widths`` then sets the
    widths), or "authors" (``terrain.gaps.authors_course`` with AUTHORS_EVAL_GAPS gaps; widths ())."""
    if course not in EVAL_COURSES:
        raise ValueError(f"course must be one of {EVAL_COURSES}, got {course!r}")
    if course == "authors":
        return authors_course(num_gaps=AUTHORS_EVAL_GAPS)
    return current if current.repeat_unit is None else GapCourseConfig()


@dataclasses.dataclass(frozen=True, kw_only=True)
class GapEvalConfig:
    """What ``evaluate_gap_crossing`` runs.

    Attributes:
      widths: gap widths, one block of courses each (m); () for an env with a fixed course
        (``GapCourseConfig.repeat_unit``, e.g. the authors' course, ``eval_course``), which
        every episode then runs (blocks by speed only, width NaN in the tables).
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
        validation.require_finite(self, "GapEvalConfig")
        validation.require_count("seed", self.seed, least=0, most=2**32 - 1)
        if self.widths and not all(0.0 < w <= MAX_GAP_WIDTH for w in self.widths):
            raise ValueError(f"widths must be gap widths in (0, {MAX_GAP_WIDTH:g}] m (or () for a fixed course), "
                             f"got {self.widths}")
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
      power: (T, N) mechanical joint power sum_j |tau_j dq_j| over the step (W); None in records
        built without it.
      reward: (T, N) the env's reward of the step; None in records built without it.
      foot_x: (T, N, 4) world x of the feet (m); None in records built without it (and the three below).
      cpg_freq: (T, N, 4) oscillator frequency the policy chose, omega / 2 pi (Hz).
      cpg_amp: (T, N, 4) amplitude command mu the policy chose (-).
      foot_offset: (T, N, 4) foot x offset x_off the policy chose (m).
      roll_pitch: (T, N, 2) base roll and pitch (rad); None in records built without it.
      cpg_phase: (T, N, 4) oscillator phases theta after the step (rad, in [0, 2 pi)); None in records built
        without it.
      action: (T, N, A) the actions in [-1, 1] that the env mapped to CPG inputs (``pattern.applied_action``:
        the raw action x action_scale, clipped); None in records built without them.
    """

    base_x: jax.Array
    forward_speed: jax.Array
    contact: jax.Array
    peak_foot_force: jax.Array
    gaps_crossed: jax.Array
    fall: jax.Array
    live: jax.Array
    power: jax.Array | None = None
    reward: jax.Array | None = None
    foot_x: jax.Array | None = None
    cpg_freq: jax.Array | None = None
    cpg_amp: jax.Array | None = None
    foot_offset: jax.Array | None = None
    roll_pitch: jax.Array | None = None
    cpg_phase: jax.Array | None = None
    action: jax.Array | None = None


def eval_layouts(course: GapCourseConfig, widths: tuple[float, ...], courses: int, key: jax.Array) -> GapLayout:
    """Fixed courses: ``courses`` landing draws, repeated for each width (all gaps of one width).

    Args:
      course: course description (gap count, landing range, platforms).
      widths: W gap widths (m).
      courses: C courses per width.
      key: PRNG key of the landings.

    Returns:
      A GapLayout batched over W * C courses, width-major; for a fixed course (``course.repeat_unit``,
      widths ()) that course C times.

    Raises:
      ValueError: widths given for a fixed course, or none for a random one.
    """
    if course.repeat_unit is not None:
        if widths:
            raise ValueError(f"the course is fixed (repeat_unit); evaluate it with widths (), not {widths}")
        return jax.tree.map(lambda x: jnp.repeat(x[None], courses, axis=0), sample_layout(key, course))
    if not widths:
        raise ValueError("a random course needs evaluation widths")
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

    def run(policy, k, layout, command):
        k_reset, k_run = jax.random.split(k)
        state = env.reset(k_reset, {"layout": layout, "command": command})

        def body(carry, k_step):
            state, live = carry
            action = policy(state.obs, k_step)
            state = env.step(state, action)
            data, m = state.pipeline_state, state.metrics
            x = env.base_pose(data)[0][0]
            mu, omega, x_off = pattern.split_action(action, env.config.ranges)
            rec = GapRecord(base_x=x, forward_speed=m["forward_speed"], contact=env.foot_contact(data),
                            peak_foot_force=m["peak_foot_force"], gaps_crossed=gaps_crossed(layout, x),
                            fall=m["fall"] > 0, live=live, power=m["power"], reward=state.reward,
                            foot_x=env.foot_positions(data)[:, 0], cpg_freq=omega / (2 * jnp.pi),
                            cpg_amp=mu, foot_offset=x_off, roll_pitch=env.roll_pitch_yaw(data)[:2],
                            cpg_phase=state.info["cpg"].theta,
                            action=pattern.applied_action(action, env.config.ranges))
            return (state, live & (state.done == 0)), rec

        _, rec = jax.lax.scan(body, (state, jnp.array(True)), jax.random.split(k_run, num_steps))
        return rec

    num = commands.shape[0]
    batched = jax.jit(jax.vmap(run, in_axes=(None, 0, 0, 0)))  # the policy's parameters: arguments, not constants
    rec = batched(as_argument(policy), jax.random.split(key, num), layouts, commands)
    return jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), rec)


@dataclasses.dataclass(frozen=True)
class CourseTrace:
    """One episode of a gap record, cut where it ended; T samples at the policy rate.

    Attributes:
      dt: sample period (s); sample k lies k * dt after the reset (``t``).
      contact: (T, 4) foot contact flags.
      base_over_gap: (T,) the base's x lies inside a gap.
      feet_over_gap: (T, 4) each foot's x lies inside a gap.
      cpg_freq, cpg_amp, foot_offset: (T, 4) the CPG inputs the policy chose (Hz, -, m).
      roll_pitch: (T, 2) base roll and pitch (rad), or None when the record has none.
      gaps_crossed: gaps the base crossed.
      fell: the episode ended in a fall.
    """

    dt: float
    contact: np.ndarray
    base_over_gap: np.ndarray
    feet_over_gap: np.ndarray
    cpg_freq: np.ndarray
    cpg_amp: np.ndarray
    foot_offset: np.ndarray
    roll_pitch: np.ndarray | None
    gaps_crossed: int
    fell: bool

    @property
    def t(self) -> np.ndarray:
        """(T,) time after the reset (s)."""
        return np.arange(self.contact.shape[0]) * self.dt


def course_trace(record: GapRecord, layouts: GapLayout, episode: int, dt: float) -> CourseTrace:
    """Episode ``episode`` of a (T, N) record on its course ``layouts[episode]``, up to its last live step.

    Raises:
      ValueError: if the record has no CPG inputs and feet (one built without them) or ``episode`` is out of range.
    """
    if record.foot_x is None or record.cpg_freq is None:
        raise ValueError("the record has no foot_x / CPG inputs; build it with gap_rollout")
    num = record.base_x.shape[1]
    if not 0 <= episode < num:
        raise ValueError(f"episode must be in [0, {num}), got {episode}")
    rec = jax.tree.map(lambda x: np.asarray(x[:, episode]), record)
    layout = jax.tree.map(lambda x: x[episode], layouts)
    end = int(rec.live.sum())  # the ending step is live, the steps after it are not
    cut = slice(0, end)
    return CourseTrace(dt=dt, contact=rec.contact[cut],
                       base_over_gap=np.asarray(in_gap(layout, rec.base_x[cut])),
                       feet_over_gap=np.asarray(in_gap(layout, rec.foot_x[cut])),
                       cpg_freq=rec.cpg_freq[cut], cpg_amp=rec.cpg_amp[cut], foot_offset=rec.foot_offset[cut],
                       roll_pitch=None if rec.roll_pitch is None else rec.roll_pitch[cut],
                       gaps_crossed=int(rec.gaps_crossed[cut].max(initial=0)),
                       fell=bool(np.any(rec.fall[cut])))


def gap_distance(layouts: GapLayout, base_x: jax.Array) -> jax.Array:
    """(T, N) distance (m) from the base to the nearest gap of its own course (0 over a gap).

    Args:
      layouts: N courses (batched GapLayout).
      base_x: (T, N) world x of the base (m).
    """
    return jnp.min(distance_to_each_gap(layouts, jnp.asarray(base_x)), axis=-1)


def distance_to_each_gap(layouts: GapLayout, x: jax.Array) -> jax.Array:
    """(..., N, G) distance (m) from world x (..., N) to each gap of its own course (0 over it)."""
    outside = jnp.maximum(layouts.gap_start - x[..., None], x[..., None] - layouts.gap_end)
    return jnp.maximum(outside, 0.0)


def landing_after(layouts: GapLayout) -> jax.Array:
    """(N, G) length (m) of the platform after each gap: the landing, or the final platform after the last."""
    next_start = jnp.concatenate([layouts.gap_start[..., 1:], layouts.course_end[..., None]], axis=-1)
    return next_start - layouts.gap_end


def gap_falls(record: GapRecord, layouts: GapLayout, near_gap: float) -> tuple[jax.Array, jax.Array]:
    """Which gaps each episode reached and at which one it fell.

    A gap is reached when the live base came within ``near_gap`` of its near edge; a fall belongs to the
    gap nearest the base at the falling step if that one is within ``near_gap`` (a fall farther from every
    gap belongs to none).

    Args:
      record: (T, N) record of ``gap_rollout`` on ``layouts``.
      layouts: its N courses of G gaps.
      near_gap: distance (m).

    Returns:
      (reached, fell_at): (N, G) bool each.
    """
    live = jnp.asarray(record.live)
    x = jnp.asarray(record.base_x)
    front = jnp.max(jnp.where(live, x, -jnp.inf), axis=0)
    reached = front[:, None] >= layouts.gap_start - near_gap
    fell_now = jnp.asarray(record.fall) & live
    step = jnp.argmax(fell_now, axis=0)
    dist = distance_to_each_gap(layouts, x[step, jnp.arange(x.shape[1])])
    nearest = jnp.argmin(dist, axis=-1)
    fell_at = ((jnp.arange(layouts.num_gaps) == nearest[:, None]) & jnp.any(fell_now, axis=0)[:, None]
               & (jnp.min(dist, axis=-1) <= near_gap)[:, None])
    return reached, fell_at


def fall_hazard_table(record: GapRecord, layouts: GapLayout, cfg: GapEvalConfig, landing_range: tuple[float, float],
                      bins: int = 5) -> list[dict]:
    """Falls per reached gap by the length of the platform after it, per (width, speed) block.

    Landings in ``bins`` equal bins over ``landing_range`` (m; lengths outside it go to the end bins); the
    last gap, followed by the final platform, is its own row (``landing_lo``, ``landing_hi``: the range of
    the final platforms' lengths). Rows: width, speed, landing_lo, landing_hi (m), reached (gaps
    reached), falls (of them, falls at that gap) and ``fall_per_gap`` = falls / reached (NaN when none).
    """
    reached, fell_at = (np.asarray(a) for a in gap_falls(record, layouts, cfg.near_gap))
    landing = np.asarray(landing_after(layouts))
    edges = np.linspace(*landing_range, bins + 1)
    index = np.clip(np.searchsorted(edges, landing[:, :-1], side="right") - 1, 0, bins - 1)
    groups = [(float(edges[b]), float(edges[b + 1]), np.s_[:, :-1], index == b) for b in range(bins)]
    groups.append((float(np.min(landing[:, -1])), float(np.max(landing[:, -1])), np.s_[:, -1:],
                   np.ones_like(landing[:, -1:], bool)))
    rows = []
    for width, speed, sl in eval_blocks(cfg):
        for lo, hi, cols, member in groups:
            r, f = reached[sl][cols] & member[sl], fell_at[sl][cols] & member[sl]
            n = int(r.sum())
            rows.append({"width": width, "speed": speed, "landing_lo": lo, "landing_hi": hi, "reached": n,
                         "falls": int(f.sum()), "fall_per_gap": float(f.sum() / n) if n else math.nan})
    return rows


def eval_blocks(cfg: GapEvalConfig) -> list[tuple[float, float, slice]]:
    """(width, speed, episode slice) of each block of a record, width-major, then speed-major."""
    pairs = [(float(w), float(v)) for w in (cfg.widths or (math.nan,)) for v in cfg.speeds]
    return [(w, v, slice(b * cfg.courses, (b + 1) * cfg.courses)) for b, (w, v) in enumerate(pairs)]


def after_warmup(num_steps: int, dt: float, warmup_s: float) -> np.ndarray:
    """(T, 1) bool, samples at or after ``warmup_s`` (static; float64 times as in ``episode_stats``)."""
    return (np.arange(num_steps) * dt >= warmup_s)[:, None]


def episode_stats(record: GapRecord, num_gaps: int, dt: float, warmup_s: float) -> dict[str, np.ndarray]:
    """Per-episode numbers of a record: success, fell, crossed, mean speed, peak force, return; each (N,).

    ``return`` (the reward summed over the live steps) is NaN for records built without rewards.
    """
    rec = jax.tree.map(np.asarray, record)
    live = rec.live
    fell = np.any(rec.fall & live, axis=0)
    crossed = np.max(np.where(live, rec.gaps_crossed, 0), axis=0)
    moving = live & after_warmup(live.shape[0], dt, warmup_s)
    speed = np.sum(rec.forward_speed * moving, axis=0) / np.maximum(moving.sum(axis=0), 1)
    peak = np.max(np.where(live, rec.peak_foot_force, 0.0), axis=0)
    ret = np.sum(rec.reward * live, axis=0) if rec.reward is not None else np.full(live.shape[1], np.nan)
    return {"success": (crossed >= num_gaps) & ~fell, "fell": fell, "crossed": crossed, "mean_speed": speed,
            "peak_force": peak, "return": ret}


def at_fall(record: GapRecord, values: np.ndarray) -> np.ndarray:
    """(N,) ``values`` (T, N) at the step each episode fell; inf for episodes that did not fall."""
    fell_now = np.asarray(record.fall) & np.asarray(record.live)
    step = np.argmax(fell_now, axis=0)
    return np.where(fell_now.any(axis=0), np.asarray(values)[step, np.arange(step.shape[0])], np.inf)


ORIENTATION_COLUMNS = ("pitch_over_gaps", "pitch_elsewhere", "roll_over_gaps", "roll_elsewhere")
"""``crossing_table``'s body-orientation columns (deg; see the module docstring)."""

SMOOTHNESS_COLUMNS = ("action_saturation", "action_jump")
"""``crossing_table``'s CPG-input smoothness columns (see the module docstring)."""


def smoothness_of(record: GapRecord, sl: slice, cfg: SmoothnessConfig) -> dict[str, float]:
    """``SMOOTHNESS_COLUMNS`` of the episodes ``sl`` of a record over their live steps (NaN without actions)."""
    if record.action is None:
        return dict.fromkeys(SMOOTHNESS_COLUMNS, math.nan)
    s = action_smoothness(jnp.asarray(record.action)[:, sl], jnp.asarray(record.live)[:, sl], cfg)
    return dict(zip(SMOOTHNESS_COLUMNS, (float(s.saturated_all), float(s.jump_all))))


def masked_mean(values: np.ndarray, mask: np.ndarray) -> float:
    """Mean of ``values`` over the True samples of ``mask`` (same shape); NaN without any."""
    mask = np.asarray(mask)
    return float(np.mean(np.asarray(values)[mask])) if mask.any() else math.nan


def airborne_fraction(contact: np.ndarray, mask: np.ndarray) -> float:
    """Fraction of the masked samples (T, N) with all four feet airborne; NaN with < 2 samples."""
    samples = np.asarray(contact)[np.asarray(mask)]
    if samples.shape[0] < 2:
        return math.nan
    return float(all_feet_airborne_fraction(samples))


def crossing_table(record: GapRecord, layouts: GapLayout, cfg: GapEvalConfig, num_gaps: int,
                   dt: float, smoothness: SmoothnessConfig = SmoothnessConfig()) -> list[dict]:
    """One row per (width, speed) block of a width-major, then speed-major, record (see module doc);
    ``smoothness`` sets the saturation threshold of ``action_saturation``."""
    stats = episode_stats(record, num_gaps, dt, cfg.warmup_s)
    dist = np.asarray(gap_distance(layouts, record.base_x))
    near = (dist <= cfg.near_gap) & np.asarray(record.live)
    contact = np.asarray(record.contact)
    fall_near = at_fall(record, dist) <= cfg.near_gap
    moving = np.asarray(record.live) & after_warmup(dist.shape[0], dt, cfg.warmup_s)
    over = np.asarray(jax.vmap(in_gap, in_axes=(0, 1), out_axes=1)(layouts, jnp.asarray(record.base_x)))
    roll, pitch = np.moveaxis(np.degrees(np.asarray(record.roll_pitch)) if record.roll_pitch is not None
                              else np.full(dist.shape + (2,), np.nan), -1, 0)
    rows = []
    for width, speed, sl in eval_blocks(cfg):
        on_gap, off_gap = (moving & over)[:, sl], (moving & ~over)[:, sl]
        rows.append({
            "width": width, "speed": speed, "courses": cfg.courses,
            "success": float(np.mean(stats["success"][sl])),
            **dict(zip(("success_low", "success_high"),
                       map(float, wilson_interval(np.sum(stats["success"][sl]), stats["success"][sl].size)))),
            "gaps_crossed": float(np.mean(stats["crossed"][sl])),
            "mean_speed": float(np.mean(stats["mean_speed"][sl])),
            "peak_force": float(np.mean(stats["peak_force"][sl])),
            "airborne_near_gaps": airborne_fraction(contact[:, sl], near[:, sl]),
            "falls_near_gaps": (float(np.sum(fall_near[sl]) / np.sum(stats["fell"][sl]))
                                if np.any(stats["fell"][sl]) else math.nan),
            "time_near_gaps": float(np.sum(near[:, sl]) / max(np.sum(np.asarray(record.live)[:, sl]), 1)),
            "episode_return": float(np.mean(stats["return"][sl])),
            **dict(zip(ORIENTATION_COLUMNS, (masked_mean(pitch[:, sl], on_gap), masked_mean(pitch[:, sl], off_gap),
                                             masked_mean(np.abs(roll[:, sl]), on_gap),
                                             masked_mean(np.abs(roll[:, sl]), off_gap)))),
            "fall_rate": float(np.mean(stats["fell"][sl])),
            **smoothness_of(record, sl, smoothness),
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
    layouts, commands = eval_courses(course, cfg)
    key_run = jax.random.split(jax.random.PRNGKey(cfg.seed))[1]
    num_steps = int(round(cfg.seconds / env.dt))
    record = gap_rollout(env, policy, key_run, layouts, commands, num_steps)
    return crossing_table(record, layouts, cfg, course.num_gaps, env.dt), record


def eval_courses(course: GapCourseConfig, cfg: GapEvalConfig) -> tuple[GapLayout, jax.Array]:
    """The courses and v_max of ``evaluate_gap_crossing`` (deterministic in ``cfg.seed``).

    Returns:
      (layouts, commands): N = len(widths) * len(speeds) * courses courses and (N,) v_max (m/s),
      width-major, then speed-major blocks of ``courses`` episodes (``eval_blocks``).
    """
    key_layout = jax.random.split(jax.random.PRNGKey(cfg.seed))[0]
    per_width = eval_layouts(course, cfg.widths, cfg.courses, key_layout)
    num_speeds, num_widths = len(cfg.speeds), max(len(cfg.widths), 1)
    layouts = jax.tree.map(
        lambda x: jnp.repeat(x.reshape((num_widths, 1, cfg.courses) + x.shape[1:]), num_speeds, axis=1)
        .reshape((-1,) + x.shape[1:]), per_width)
    commands = jnp.tile(jnp.repeat(jnp.asarray(cfg.speeds, jnp.float32), cfg.courses), num_widths)
    return layouts, commands


# ----- cost of transport and gaits around gaps ----------------------------------------------------
def block_cost_of_transport(record: GapRecord, cfg: GapEvalConfig, mass: float, dt: float,
                            min_speed: float = 0.05) -> jax.Array:
    """Cost of transport of each (width, speed) block (``cot.cost_of_transport``).

    mean(P) / (m g mean(v)) over the live samples after ``cfg.warmup_s`` of the block's episodes
    (masked samples count as zero in both means, so the ratio is that of the kept samples).

    Args:
      record: (T, N) record with ``power``, blocks as in ``evaluate_gap_crossing``.
      cfg: its evaluation config.
      mass: robot mass (kg).
      dt: sample period (s).
      min_speed: blocks slower than this (m/s) get NaN (the CoT of a standing robot is meaningless).

    Returns:
      (B,) dimensionless CoT, B = len(widths) * len(speeds), in ``eval_blocks`` order.
    """
    if record.power is None:
        raise ValueError("the record has no power; collect it with gap_rollout")
    live = jnp.asarray(record.live)
    keep = (live & after_warmup(live.shape[0], dt, cfg.warmup_s)).astype(jnp.float32)
    num_blocks = len(eval_blocks(cfg))

    def by_block(x):  # (T, N) -> (T * courses, B)
        x = jnp.asarray(x, jnp.float32).reshape(x.shape[0], num_blocks, cfg.courses)
        return jnp.swapaxes(x, 1, 2).reshape(-1, num_blocks)

    power, speed = by_block(record.power * keep), by_block(record.forward_speed * keep)
    mean_speed = jnp.sum(speed, axis=0) / jnp.maximum(jnp.sum(by_block(keep), axis=0), 1.0)
    return jnp.where(mean_speed >= min_speed, cost_of_transport(power, speed, mass), jnp.nan)


@dataclasses.dataclass(frozen=True, kw_only=True)
class GapGaitConfig:
    """Windows of ``gap_gaits``.

    Attributes:
      window_s: window length (s); short (0.3-0.5 s, one to three strides) to resolve single gaps.
      hop_s: start-to-start spacing of the candidate windows away from gaps (s).
      away_distance: a window is "away from gaps" when the base stays farther than this from every
        gap for the whole window (m); on the default courses it fits on the longest landings and
        the final platform.
      debounce: debounce radius of the windows' footfalls (samples, ``gait.debounce_contacts``).
      min_flight_s: shortest all-four-feet flight that makes a flight event (s, ``gait.flight_mask``).
      phases: rules of the gait class from the CPG phases (``gait.classify_phases``).
      wide_gap: crossings of gaps at least this wide (m) are also pooled on their own (``gap_study``'s
        ``near_wide_gaps``): issue 51's pronk bar counts the 0.30-0.35 m crossings.
    """

    window_s: float = 0.4
    hop_s: float = 0.1
    away_distance: float = 0.2
    debounce: int = DEBOUNCE
    min_flight_s: float = MIN_FLIGHT_S
    phases: PhaseGaitConfig = dataclasses.field(default_factory=PhaseGaitConfig)
    wide_gap: float = 0.30

    def __post_init__(self):
        validation.require_finite(self, "GapGaitConfig")
        if self.window_s <= 0.0 or self.hop_s <= 0.0 or self.away_distance < 0.0 or self.wide_gap < 0.0:
            raise ValueError(f"window_s and hop_s must be > 0 s, away_distance and wide_gap >= 0 m, got {self}")
        validation.require_count("debounce (samples)", self.debounce, least=0)
        if not self.min_flight_s > 0.0:
            raise ValueError(f"min_flight_s must be a positive duration (s), got {self.min_flight_s}")


@struct.dataclass
class GapGaits:
    """Gait evidence around gaps, per episode (N episodes, G gaps, W candidate windows away).

    Attributes:
      near_class: (N, G) int32 gait (index into ``gait.GAITS``) of the window ending where the base
        crosses each gap (its far edge).
      near_valid: (N, G) bool, the base crossed that gap while live, a full window after t = 0.
      near_width: (N, G) width of each of those gaps (m).
      away_class: (N, W) int32 gait of windows starting every hop.
      away_valid: (N, W) bool, every sample of the window is live, after the warm-up and farther
        than ``away_distance`` from every gap.
      near_features, away_features: the footfall features (``gait.GaitFeatures``, leaves (N, G, ...)
        and (N, W, ...)) of the same windows.
      near_phase_class, away_phase_class: (N, G) and (N, W) int32 gait of the CPG phases of the same
        windows (``gait.classify_phases``).
      near_flight, away_flight: (N, G) and (N, W) bool, the window holds a sample of an all-four-feet
        flight of at least ``min_flight_s`` (``gait.flight_mask`` over the episode's live samples, so a
        flight across a window edge counts with its whole length).
      airborne_near, samples_near: (N,) int live samples within ``near_gap`` of a gap with all four
        feet airborne, and all of them.
      airborne_away, samples_away: (N,) int the same for live samples after the warm-up farther
        than ``near_gap`` from every gap.
    """

    near_class: jax.Array
    near_valid: jax.Array
    near_width: jax.Array
    away_class: jax.Array
    away_valid: jax.Array
    near_features: GaitFeatures
    away_features: GaitFeatures
    near_phase_class: jax.Array
    away_phase_class: jax.Array
    near_flight: jax.Array
    away_flight: jax.Array
    airborne_near: jax.Array
    samples_near: jax.Array
    airborne_away: jax.Array
    samples_away: jax.Array


def crossing_window_starts(gaps_crossed: jax.Array, live: jax.Array, num_gaps: int,
                           window: int) -> tuple[jax.Array, jax.Array]:
    """First samples of the windows of ``window`` samples ending where the base crosses each gap.

    Args:
      gaps_crossed: (T, N) int, gaps the base has crossed.
      live: (T, N) bool.
      num_gaps: G.
      window: samples per window (static).

    Returns:
      starts: (N, G) int (0 where not valid); the window is [start, start + window).
      valid: (N, G) bool, gap g was crossed at a live sample >= window - 1.
    """
    crossed = (jnp.asarray(gaps_crossed)[..., None] > jnp.arange(num_gaps)) & jnp.asarray(live)[..., None]
    start = jnp.argmax(crossed, axis=0) - (window - 1)
    valid = jnp.any(crossed, axis=0) & (start >= 0)
    return jnp.where(valid, start, 0), valid


def steady_window_starts(ok: jax.Array, window: int, hop: int) -> tuple[jax.Array, jax.Array]:
    """Windows every ``hop`` samples in which every sample is ``ok``.

    Args:
      ok: (T, N) bool per sample.
      window, hop: window length and start spacing (samples, static).

    Returns:
      starts: (N, W) int, W = 1 + (T - window) // hop, the same for every episode.
      valid: (N, W) bool, ``ok`` over the whole window [start, start + window).
    """
    ok = jnp.asarray(ok)
    csum = jnp.concatenate([jnp.zeros((1, ok.shape[1]), jnp.int32), jnp.cumsum(ok.astype(jnp.int32), axis=0)])
    starts = jnp.arange(1 + (ok.shape[0] - window) // hop) * hop
    valid = (csum[starts + window] - csum[starts]).T == window
    return jnp.broadcast_to(starts, valid.shape), valid


def window_samples(x: jax.Array, starts: jax.Array, window: int) -> jax.Array:
    """The windows [start, start + window) of each episode of a time-major array.

    Args:
      x: (T, N, ...) per-sample values.
      starts: (N, K) int first samples (start + window <= T).
      window: samples per window (static).

    Returns:
      (N, K, window, ...) the samples of each window.
    """
    idx = jnp.asarray(starts)[..., None] + jnp.arange(window)
    return jnp.asarray(x)[idx, jnp.arange(idx.shape[0])[:, None, None]]


def window_features(contact: jax.Array, starts: jax.Array, window: int, dt: float,
                    debounce: int = DEBOUNCE) -> GaitFeatures:
    """Footfall features (debounced) of the windows [start, start + window) of each episode.

    Args:
      contact: (T, N, 4) bool foot contacts.
      starts: (N, K) int first samples (start + window <= T).
      window: samples per window (static).
      dt: sample period (s).
      debounce: debounce radius (samples, ``gait.debounce_contacts``), each window on its own.

    Returns:
      ``gait.GaitFeatures`` with leaves of leading shape (N, K).
    """
    windows = window_samples(contact, starts, window)  # (N, K, window, 4)
    features = jax.vmap(functools.partial(gait_features, dt=dt, debounce=debounce))(
        windows.reshape((-1,) + windows.shape[2:]))
    return jax.tree.map(lambda x: x.reshape(windows.shape[:2] + x.shape[1:]), features)


def live_flight(contact: jax.Array, live: jax.Array, dt: float, min_duration: float) -> jax.Array:
    """(T, N) bool, samples inside an all-four-feet flight of at least ``min_duration`` (s) of the live samples
    of each episode (``gait.flight_mask``; samples after the episode ended count as stance)."""
    standing_after_end = jnp.where(jnp.asarray(live)[..., None], jnp.asarray(contact), True)
    mask = functools.partial(flight_mask, dt=dt, min_duration=min_duration)
    return jax.vmap(mask, in_axes=1, out_axes=1)(standing_after_end)


def classes_of(features: GaitFeatures) -> jax.Array:
    """Gait class of each window of ``features`` (any leading shape), default classifier rules."""
    lead = features.n_strides.shape
    flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[len(lead):]), features)
    return jax.vmap(classify_features)(flat).reshape(lead)


def pooled_footfalls(features: GaitFeatures, valid: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Touchdown phases and duty factor pooled over the valid windows (any leading shape).

    Args:
      features: per-window ``gait.GaitFeatures`` (leaves of leading shape S).
      valid: S bool, the windows to pool.

    Returns:
      phase: (4,) circular mean over the windows of each leg's touchdown phase after FL (cycles, FL 0),
        over the windows in which the leg touched down inside an FL stride; 0 where none did.
      consistency: (4,) mean resultant length of those per-window phases in [0, 1] (1: the same
        phase in every window); 0 where no window counts.
      duty: () mean duty factor (all legs) of the valid windows; NaN without one.
      counted: (4,) int, the valid windows each leg's phase rests on (those where it touched down inside an FL
        stride); far fewer than the valid windows when strides are longer than the windows.
    """
    valid = jnp.asarray(valid)
    has = (valid[..., None] & (features.coherence > 0)).reshape(-1, 4)
    phase, consistency = circular_mean(features.phase.reshape(-1, 4), has, axis=0)
    duty = jnp.mean(features.duty_factor, axis=-1).reshape(-1)
    num = jnp.sum(valid)
    mean_duty = jnp.where(num > 0, jnp.sum(jnp.where(valid.reshape(-1), duty, 0.0)) / jnp.maximum(num, 1), jnp.nan)
    return phase, consistency, mean_duty, jnp.sum(has, axis=0)


def _pooled_phases(features: GaitFeatures, valid: jax.Array, episode_weights: jax.Array) -> jax.Array:
    """(4,) ``pooled_footfalls``' touchdown phases with each episode's windows counted ``episode_weights`` (N,)
    times; NaN for a leg without such a window. Leaves of leading shape (N, K)."""
    has = jnp.asarray(valid)[..., None] & (jnp.asarray(features.coherence) > 0)  # (N, K, 4)
    weights = (has * episode_weights[:, None, None]).reshape(-1, 4)
    phase, _ = circular_mean(jnp.asarray(features.phase).reshape(-1, 4), weights, axis=0)
    return jnp.where(jnp.sum(weights, axis=0) > 0, phase, jnp.nan)


@functools.partial(jax.jit, static_argnames="resamples")
def phase_shift(near: GaitFeatures, near_valid: jax.Array, away: GaitFeatures, away_valid: jax.Array,
                key: jax.Array, resamples: int = 1000) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """How far the legs' touchdown phases at gap crossings lie from those away from gaps: a gait change measure
    that needs no gait names (a trot away and a pronk near differ by 0.5, 0.5, 0 cycles for FR, HL, HR; one gait
    kept everywhere by 0).

    Args:
      near, away: footfall features (``gait.GaitFeatures``) of the windows at crossings and away, leaves of
        leading shape (N, G) and (N, W): N episodes.
      near_valid, away_valid: (N, G) and (N, W) bool, the windows to pool.
      key: PRNG key of the bootstrap.
      resamples: number of bootstrap resamples (static).

    Returns:
      shift: (4,) per leg the circular distance (cycles, [0, 0.5]) between the pooled touchdown phases after FL
        near and away (``pooled_footfalls``' phases); FL 0; NaN where a side has no window with that leg's phase.
      mean: () the mean of ``shift`` over FR, HL and HR; NaN when one of them is NaN.
      low, high: () the 2.5 and 97.5 percentiles of ``mean`` over ``resamples`` resamples of the episodes with
        replacement (an episode's windows are not independent of each other), leaving out resamples without a
        window on a side; NaN where ``mean`` is. Sampling noise alone gives a positive ``mean``, and an interval
        resting on a few windows is narrow only if they agree: read it with the windows each phase rests on and
        their consistency (``pooled_footfalls``).
    """
    def shift_of(episode_weights):  # (4,), NaN where a side has no phase
        return phase_distance(_pooled_phases(near, near_valid, episode_weights),
                              _pooled_phases(away, away_valid, episode_weights))

    episodes = jnp.asarray(near_valid).shape[0]
    shift = shift_of(jnp.ones(episodes))
    counts = resample_weights(key, resamples, episodes)  # (B, N)
    means = jnp.mean(jax.vmap(shift_of)(counts)[:, 1:], axis=-1)
    mean = jnp.mean(shift[1:])
    low, high = jnp.nanpercentile(means, jnp.array([2.5, 97.5]))
    unknown = jnp.isnan(mean)
    return shift, mean, jnp.where(unknown, jnp.nan, low), jnp.where(unknown, jnp.nan, high)


def gap_gaits(record: GapRecord, layouts: GapLayout, eval_cfg: GapEvalConfig, gait_cfg: GapGaitConfig,
              dt: float) -> GapGaits:
    """Airborne samples, gait windows (footfalls and CPG phases) and flight events near vs away from gaps
    (see :class:`GapGaits`).

    Args:
      record: (T, N) record of ``gap_rollout`` on ``layouts`` (with ``cpg_phase``).
      layouts: its N courses.
      eval_cfg: ``near_gap`` and ``warmup_s``.
      gait_cfg: window length, hop, away distance, debounce, flight duration and phase rules.
      dt: sample period (s).

    Raises:
      ValueError: a window outside 2 samples to the rollout length, or a record without ``cpg_phase``.
    """
    live, contact = jnp.asarray(record.live), jnp.asarray(record.contact)
    window, hop = int(round(gait_cfg.window_s / dt)), max(int(round(gait_cfg.hop_s / dt)), 1)
    if not 2 <= window <= live.shape[0]:
        raise ValueError(f"window_s={gait_cfg.window_s} s is {window} samples; need 2 to {live.shape[0]} "
                         "(the rollout length)")
    if record.cpg_phase is None:
        raise ValueError("the record has no cpg_phase; collect it with gap_rollout")
    dist = gap_distance(layouts, record.base_x)
    settled = live & after_warmup(live.shape[0], dt, eval_cfg.warmup_s)
    near, away = live & (dist <= eval_cfg.near_gap), settled & (dist > eval_cfg.near_gap)
    flight = ~jnp.any(contact, axis=-1)
    near_start, near_valid = crossing_window_starts(record.gaps_crossed, live, layouts.num_gaps, window)
    away_start, away_valid = steady_window_starts(settled & (dist > gait_cfg.away_distance), window, hop)
    starts = jnp.concatenate([near_start, away_start], axis=1)
    features = window_features(contact, starts, window, dt, gait_cfg.debounce)
    phase_classes = classify_phases(window_samples(record.cpg_phase, starts, window), gait_cfg.phases).gait
    flights = jnp.any(window_samples(live_flight(contact, live, dt, gait_cfg.min_flight_s), starts, window), axis=-1)
    near_of = lambda x: x[:, :layouts.num_gaps]  # noqa: E731  the windows at gap crossings come first
    away_of = lambda x: x[:, layouts.num_gaps:]  # noqa: E731
    classes = classes_of(features)
    count = lambda mask: jnp.sum(mask, axis=0).astype(jnp.int32)  # noqa: E731
    return GapGaits(near_class=near_of(classes), near_valid=near_valid,
                    near_width=jnp.broadcast_to(layouts.gap_width, near_valid.shape), away_class=away_of(classes),
                    away_valid=away_valid, near_features=jax.tree.map(near_of, features),
                    away_features=jax.tree.map(away_of, features), near_phase_class=near_of(phase_classes),
                    away_phase_class=away_of(phase_classes), near_flight=near_of(flights),
                    away_flight=away_of(flights), airborne_near=count(near & flight), samples_near=count(near),
                    airborne_away=count(away & flight), samples_away=count(away))


def gait_counts(classes: jax.Array, valid: jax.Array) -> jax.Array:
    """(len(GAITS),) int number of valid windows of each gait label (any leading shape)."""
    hits = (jnp.asarray(classes)[..., None] == jnp.arange(len(GAITS))) & jnp.asarray(valid)[..., None]
    return jnp.sum(hits.reshape(-1, len(GAITS)), axis=0)
