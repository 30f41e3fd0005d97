"""Gap crossing: courses of consecutive gaps in MJX, exteroception variants, reward r2.

Terrain. Every env runs its own course (``terrain.gaps``: a run-up, G = 8 gaps with widths and
landing lengths drawn uniformly from ``course.gap_width_range`` / ``landing_length_range``, a
final platform; gaps 0.7 m deep). The layout lives in ``State.info["layout"]`` and is redrawn at
every reset. MJX collides only the 4 foot spheres with platform boxes near them
(``scene.gap_scene``); the trunk touching a platform is a fall, tested against the layout once per
policy step (``terrain.gaps.box_touches_course``; ``termination.trunk_contact="mjx"`` gives the
trunk MJX contact pairs instead, with windows of its own). Default ``collision_window="per_body"``:
each foot has its own K = 2 boxes, the two platforms nearest to it (distance 0 for the platform
under it), so 8 contact pairs. Once per 100 Hz policy step the env reads the feet's and the base's xy at the
end of the previous step (``info["window_xy"]``, (5, 2), rows ``scene.WINDOW_BODIES``), picks
each body's platforms and writes them into the model it steps (``_terrain_model``, via
``model.replace(geom_pos/geom_size)``), so the 1 kHz loop never recomputes the window. Why 2
suffice for a foot: over a gap the two nearest platforms are the gap's edges; on a platform they
are that platform and its nearer neighbour, and in the 10 ms until the next update a foot moves
a few cm, less than the narrowest gap (0.10 m) minus the foot radius, so it can reach no other.
The trunk's two platforms cover it too (it is 0.38 m long at most; on shorter stretches a
trunk low enough to touch a third platform has also dropped below the base-height limit).
``collision_window="shared"`` is the earlier design, kept for comparison
(``benchmarks/NOTES.md``): K = 5 boxes around the base, each colliding with every foot (20
pairs; 25 with the trunk). 5 and not 4 because a foot reaches about 0.45 m from the base (Go1 hip 0.19 m
+ amplitude 0.18 m + x_off 0.07 m): on a stretch of the shortest landings (0.15 m) and gaps (0.10
m) the 5 nearest platforms always cover +-0.45 m around the base, while with 4 and the base over
a gap the second platform ahead and the second behind tie for the last slot and one of them,
possibly under a front foot, is left out. The gap bottoms have no contact: a robot
whose base sinks ``gap_fall_margin`` below the platform tops while over a gap (or off the
course) has fallen (``_ground_height``), as has one whose trunk touches a platform (its collision
box has a corner below the terrain or a platform edge inside it).

Episode end. Falls (base low, tilt, trunk contact) end the episode; so does reaching the finish
line ``finish_distance`` past the last gap's far edge (metric ``finished``, a success, not a fall).

Curriculum (``GapCurriculumConfig``). Each env holds a width scale s in [min_scale, 1] in
``info["width_scale"]``; its courses draw widths from U(w_lo, w_lo + s (w_hi - w_lo)). When an
episode ends (fall, finish or time limit) s grows by ``step_up`` if the base crossed all gaps
and shrinks by ``step_down`` otherwise, and the next course is drawn with the new s (in the
terminal step, so it is in the terminal ``info``). ``GapEnv.persistent_info_keys`` names the
entries ("layout", "width_scale") that an auto-reset carries into the next episode
(``cpgrl_jax.training.autoreset.RedrawAutoResetWrapper`` does, passing them to ``reset`` as
overrides, so the next episode's first observation already shows its course), so the curriculum
starts at ``initial_scale = 0`` (every gap at the narrowest width) and widens as success grows.

Actions. a = [a_osc (8), a_off (4)] in [-1, 1]^12 (``foot_offsets=True``), independent
oscillators (``CPGParams(gait="none")``, Supplementary Table 1). Ranges (``gap_action_ranges``):

  * mu in [1, 2]: with d_step = 0.18 m the amplitude term reaches 0.18 m. The authors' gap code
    uses r in [1, 4] with a tiny step length (amplitude <= 0.03 m) and takes most of the stride
    from x_off; we keep the flat pattern constants so the amplitude alone reaches the gap speeds:
    the no-flight estimate 2 d_step (r - 1) f gives 1.3 m/s at f = 3.6 Hz and 2.3 m/s at the
    omega cap, and a long swing (large r, moderate f) gives the 0.5+ m foot travel that wide
    gaps need. Checked open loop (Go1, trot coupling, constant actions, gapless course, mean
    speed over 1-3 s): mu 1.5 at 3.6 / 4.8 / 6.4 Hz -> 0.94 / 1.05 / 1.18 m/s; mu 1.75 at
    5.6 / 6.4 Hz -> 1.76 / 1.69 m/s, so 1.0-1.3 m/s lies inside the ranges without x_off.
  * omega in [-5, 40] rad/s: the authors' gap range; without coupling a slightly negative
    frequency lets one leg wait (or reverse) to synchronise with the others (e.g. for a pronk).
  * x_off in [-0.07, 0.07] m (Supplementary Table 1).

Observation (size 57 + 12 + 1 + E):

  proprioception (57, ``observations.PROPRIO_LAYOUT``) | previous action (12) |
  v_max (1, m/s, the episode's progress cap) | exteroception (E, ``observation``):

  * ``blind`` (E = 0): nothing.
  * ``features`` (E = 15): for FL, FR, HL, HR, then the base (each at its world x): the next gap
    ahead (``terrain.next_gap_features``) as [near-edge distance / D, width / 0.4 m,
    far-edge (landing) distance / D], D = ``feature_max_distance`` (2 m): all in [0, 1].
    Grouped per point: [FL edge, FL width, FL landing, FR edge, ..., base landing].
  * ``heightmap`` (E = 60): terrain height minus base z (m) on ``heightmap`` (12 x 5 grid ahead of
    the base, 0.13-0.67 m forward, +-0.23 m lateral, yaw frame), x-major, clipped to [-1.5, 1.0]
    m; already about unit range (flat ground under a standing Go1 reads about -0.3).
  * ``heightmap_centered`` (E = 187): the same on ``heightmap_centered`` (17 x 11 grid over
    +-0.8 m x +-0.5 m centred on the base).
  * ``lidar`` (E = 11): sagittal ray fan (``lidar``: 10-80 deg below horizontal from 0.25 m ahead
    of the base), distance / max_range (2 m), in (0, 1].

Reward r2 (per 100 Hz step, weights of Supplementary Table 4 as printed, ``GapRewardWeights``):
progress alpha1 * min(f_x, d_max), d_max = v_max * 0.01 s with v_max drawn per episode from
``speed_range`` (default 1.0-1.3 m/s, the study's gap speeds; the policy observes it, so
``eval_gap --speeds`` can set it); peak contact force alpha2 * sum_i max(0, F_i - 180 N) with F_i
the peak foot normal force over the step's 10 substeps; power alpha3 (mechanical sum |tau dq| by
default, or the printed form); orientation alpha4 = -0.25 on ||(roll, pitch, yaw)||. The sum is
clipped at 0 from below (``GapRewardWeights.only_positive``, on by default: otherwise falling
early pays, since every term but progress is a penalty).

Metrics (per step; brax's ``eval/episode_<name>`` sums them over an episode): each
``reward/<term>``; ``gaps_crossed``, the gaps the base crossed during the step (so its episode sum
is the number of gaps crossed); ``forward_speed`` (world x, m/s); ``peak_foot_force`` (largest
foot normal force over the step, N); ``power`` (mechanical, W); ``command`` (v_max, m/s);
``width_scale``; ``finished`` (1 on the step that reaches the finish line) and the fall metrics.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax import math as bmath
from brax.envs.base import State
from mujoco import mjx

from cpgrl_jax import rewards
from cpgrl_jax.cpg.oscillator import CPGParams
from cpgrl_jax.cpg.pattern import ActionRanges
from cpgrl_jax.envs import scene
from cpgrl_jax.envs.base import CpgEnv, CpgEnvConfig
from cpgrl_jax.observations import AUTHORS_OBS_SIZE, add_noise, authors_observation
from cpgrl_jax.terrain import gaps, mjcf_boxes
from cpgrl_jax.terrain import heightmap as hmap
from cpgrl_jax.terrain.heightmap import HeightmapConfig, LidarConfig

OBSERVATIONS: tuple[str, ...] = ("blind", "features", "heightmap", "heightmap_centered", "lidar")
"""Exteroceptive observation variants (Supplementary Table 1), see the module docstring."""

OBS_LAYOUTS: tuple[str, ...] = ("ours", "authors")
"""Observation layouts: ours (module docstring) or the authors' 128 values (``observations.AUTHORS_LAYOUT``)."""

COLLISION_WINDOWS: tuple[str, ...] = ("per_body", "shared")
"""Ways to pick the platform boxes that collide (see the module docstring)."""

MIN_WINDOW_BOXES = {"per_body": 2, "shared": 5}
"""Fewest window boxes that keep every platform a foot can reach in one step in the window."""

FEATURE_WIDTH_SCALE = 1.0 / 0.4
"""Gap widths in the ``features`` observation are divided by 0.4 m (the widest gaps of the study)."""

FEATURE_POINTS = 5
"""``features`` are computed at the 4 feet (FL, FR, HL, HR) and the base."""


def gap_action_ranges() -> ActionRanges:
    """Default gap ranges: mu [1, 2], omega [-5, 40] rad/s, x_off [-0.07, 0.07] m (see module doc)."""
    return ActionRanges(mu=(1.0, 2.0), omega=(-5.0, 40.0), x_off=(-0.07, 0.07))


@dataclasses.dataclass(frozen=True, kw_only=True)
class GapCurriculumConfig:
    """Per-env width curriculum (see the module docstring).

    Attributes:
      enabled: adapt the width scale; False draws every course from the full width range.
      initial_scale: width scale s at the first reset, in [min_scale, 1].
      min_scale: lowest s (0 = every gap at the narrowest width).
      step_up: increase of s after an episode that crossed all gaps.
      step_down: decrease of s after any other episode. The scale settles where the success
        rate is step_down / (step_up + step_down) (2/3 with the defaults).
    """

    enabled: bool = True
    initial_scale: float = 0.0
    min_scale: float = 0.0
    step_up: float = 0.05
    step_down: float = 0.1

    def __post_init__(self):
        if not 0.0 <= self.min_scale <= 1.0:
            raise ValueError(f"min_scale must be in [0, 1], got {self.min_scale}")
        if not self.min_scale <= self.initial_scale <= 1.0:
            raise ValueError(f"initial_scale must be in [min_scale, 1], got {self.initial_scale}")
        if self.step_up < 0.0 or self.step_down < 0.0:
            raise ValueError(f"step_up and step_down must be >= 0, got {self.step_up}, {self.step_down}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GapEnvConfig(CpgEnvConfig):
    """Gap-crossing task (the CpgEnvConfig fields plus the ones below).

    Attributes:
      cpg: oscillators, uncoupled by default (gait "none").
      ranges: action ranges, ``gap_action_ranges()`` by default.
      foot_offsets: include a_off (True for gaps).
      course: random course description (8 gaps, widths 0.10-0.35 m, landings 0.15-1.0 m).
      observation: exteroception variant, one of OBSERVATIONS.
      heightmap: grid of the ``heightmap`` variant (12 x 5).
      heightmap_centered: grid of the ``heightmap_centered`` variant (17 x 11).
      lidar: ray fan of the ``lidar`` variant.
      feature_max_distance: D, clip and scale of the ``features`` distances (m).
      speed_range: (low, high) v_max of the progress cap, drawn per episode (m/s).
      rewards: r2 weights.
      curriculum: width curriculum.
      collision_window: "per_body" (each foot, and with MJX trunk pairs the trunk, collides with
        its own K nearest platforms) or "shared" (K platforms around the base collide with all
        colliding bodies), see above.
      window_boxes: K, boxes per body ("per_body", >= 2) or in total ("shared", >= 5).
      box_half_width: half-width of the platform boxes along y (m).
      gap_fall_margin: over a gap, the robot has fallen once its base is this far below the
        platform tops (m).
      finish_distance: the episode ends (success) when the base is this far past the last gap's
        far edge (m); must be shorter than the final platform.
      obs_layout: one of OBS_LAYOUTS; "authors" needs the "heightmap" observation and measures
        it on the authors' grid (``heightmap.AUTHORS_GRID_X/Y``).
    """

    cpg: CPGParams = dataclasses.field(default_factory=lambda: CPGParams(gait="none"))
    ranges: ActionRanges = dataclasses.field(default_factory=gap_action_ranges)
    foot_offsets: bool = True
    course: gaps.GapCourseConfig = dataclasses.field(default_factory=gaps.GapCourseConfig)
    observation: str = "heightmap"
    heightmap: HeightmapConfig = dataclasses.field(default_factory=HeightmapConfig)
    heightmap_centered: HeightmapConfig = dataclasses.field(default_factory=HeightmapConfig.centered)
    lidar: LidarConfig = dataclasses.field(default_factory=LidarConfig)
    feature_max_distance: float = 2.0
    speed_range: tuple[float, float] = (1.0, 1.3)
    rewards: rewards.GapRewardWeights = dataclasses.field(default_factory=rewards.GapRewardWeights)
    curriculum: GapCurriculumConfig = dataclasses.field(default_factory=GapCurriculumConfig)
    collision_window: str = "per_body"
    window_boxes: int = 2
    box_half_width: float = 5.0
    gap_fall_margin: float = 0.05
    finish_distance: float = 1.0
    obs_layout: str = "ours"

    def __post_init__(self):
        super().__post_init__()
        if self.obs_layout not in OBS_LAYOUTS:
            raise ValueError(f"obs_layout must be one of {OBS_LAYOUTS}, got {self.obs_layout!r}")
        if self.obs_layout == "authors" and (self.observation != "heightmap" or not self.foot_offsets):
            raise ValueError("obs_layout 'authors' is the authors' height-map observation with foot offsets: "
                             f"it needs observation 'heightmap' and foot_offsets, got {self.observation!r}, "
                             f"foot_offsets={self.foot_offsets}")
        if self.course.repeat_unit is not None and self.curriculum.enabled:
            raise ValueError("a fixed course (course.repeat_unit) has no widths to adapt: disable the curriculum")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")
        lo, hi = self.speed_range
        if not 0.0 < lo <= hi:
            raise ValueError(f"speed_range must satisfy 0 < low <= high (m/s), got {self.speed_range}")
        if self.collision_window not in COLLISION_WINDOWS:
            raise ValueError(f"collision_window must be one of {COLLISION_WINDOWS}, got {self.collision_window!r}")
        least = MIN_WINDOW_BOXES[self.collision_window]
        if isinstance(self.window_boxes, bool) or not isinstance(self.window_boxes, int) or self.window_boxes < least:
            raise ValueError(f"window_boxes must be an int >= {least} for collision_window "
                             f"{self.collision_window!r} (fewer leave feet without ground), got {self.window_boxes!r}")
        if self.feature_max_distance <= 0.0 or self.box_half_width <= 0.0:
            raise ValueError("feature_max_distance and box_half_width must be > 0 m")
        if self.gap_fall_margin < 0.0:
            raise ValueError(f"gap_fall_margin must be >= 0 m, got {self.gap_fall_margin}")
        if not 0.0 < self.finish_distance < self.course.final_platform_length:
            raise ValueError(f"finish_distance must be in (0, course.final_platform_length = "
                             f"{self.course.final_platform_length}) m, got {self.finish_distance}")

    def without_curriculum(self) -> GapEnvConfig:
        """This config with every course drawn from the whole width range (for evaluations)."""
        return dataclasses.replace(self, curriculum=GapCurriculumConfig(enabled=False))

    @property
    def heightmap_grid(self) -> HeightmapConfig:
        """The grid of the chosen height-map variant."""
        return self.heightmap_centered if self.observation == "heightmap_centered" else self.heightmap


# ----- exteroception (pure functions of one layout) --------------------------------------------
def exteroception_size(cfg: GapEnvConfig) -> int:
    """E, the size of the exteroceptive block of the chosen variant."""
    sizes = {"blind": 0, "features": 3 * FEATURE_POINTS, "heightmap": cfg.heightmap.num_points,
             "heightmap_centered": cfg.heightmap_centered.num_points, "lidar": cfg.lidar.num_rays}
    return sizes[cfg.observation]


def gap_features(layout: gaps.GapLayout, base_x: jax.Array, feet_x: jax.Array, max_distance: float) -> jax.Array:
    """The ``features`` observation.

    Args:
      layout: one course.
      base_x: () world x of the base (m).
      feet_x: (4,) world x of the feet FL, FR, HL, HR (m).
      max_distance: D (m).

    Returns:
      (15,) [edge / D, width / 0.4, landing / D] for FL, FR, HL, HR, base.
    """
    xs = jnp.concatenate([feet_x, jnp.reshape(base_x, (1,))])
    edge, width, landing = gaps.next_gap_features(layout, xs, max_distance)
    return jnp.stack([edge / max_distance, width * FEATURE_WIDTH_SCALE, landing / max_distance], axis=-1).reshape(-1)


def exteroception(cfg: GapEnvConfig, layout: gaps.GapLayout, base_pos: jax.Array, base_yaw: jax.Array,
                  feet_x: jax.Array) -> jax.Array:
    """The exteroceptive block of the chosen variant (see the module docstring).

    Args:
      cfg: env config (variant and sensor configs).
      layout: one course.
      base_pos: (3,) world base position (m).
      base_yaw: () base yaw (rad).
      feet_x: (4,) world x of the feet (m).

    Returns:
      (E,) with E = exteroception_size(cfg).
    """
    if cfg.observation == "blind":
        return jnp.zeros((0,))
    if cfg.observation == "features":
        return gap_features(layout, base_pos[0], feet_x, cfg.feature_max_distance)
    if cfg.observation == "lidar":
        return hmap.lidar_distances(layout, base_pos, base_yaw, cfg.lidar) / cfg.lidar.max_range
    return hmap.sample_heightmap(layout, base_pos, base_yaw, cfg.heightmap_grid)


def width_range(cfg: GapEnvConfig, scale: jax.Array) -> jax.Array:
    """(2,) [w_lo, w_lo + scale (w_hi - w_lo)] (m), the curriculum's width range at ``scale``."""
    lo, hi = cfg.course.gap_width_range
    return jnp.stack([jnp.asarray(lo, jnp.float32), lo + jnp.asarray(scale, jnp.float32) * (hi - lo)])


def next_width_scale(curriculum: GapCurriculumConfig, scale: jax.Array, crossed_all: jax.Array) -> jax.Array:
    """The width scale after an episode: +step_up if it crossed all gaps, else -step_down, clipped."""
    step = jnp.where(crossed_all, curriculum.step_up, -curriculum.step_down)
    return jnp.clip(scale + step, curriculum.min_scale, 1.0)


def finish_x(layout: gaps.GapLayout, finish_distance: float) -> jax.Array:
    """World x of the finish line (m): ``finish_distance`` past the last gap's far edge."""
    return layout.gap_end[-1] + finish_distance


class GapEnv(CpgEnv):
    """Consecutive gaps with a per-env course, a moving window of collision boxes and reward r2."""

    env_name = "gap"
    persistent_info_keys: tuple[str, ...] = ("layout", "width_scale")
    """Info entries describing the next episode's course, set in the terminal step (curriculum)."""

    @property
    def _track_peak_foot_force(self) -> bool:
        """r2 penalises landing impacts, which fall between policy steps: the peak over the substeps, unless
        the rewards sample the last substep as the authors' code does."""
        return self.config.rewards.force_sampling == "peak"

    def __init__(self, config: GapEnvConfig | None = None):
        config = config or GapEnvConfig()
        self._task_obs_size = 1 + exteroception_size(config)
        super().__init__(config)
        names = scene.platform_geom_names(config.window_boxes, self._per_body, config.termination.trunk_pairs)
        self.box_geoms = np.array([self.mj_model.geom(n).id for n in names])
        i = self.index.root_qpos
        self._start_xy = jnp.asarray(self._qpos0[i:i + 2], jnp.float32)
        self._start_window_xy = jnp.tile(self._start_xy, (len(scene.WINDOW_BODIES), 1))

    @property
    def _per_body(self) -> bool:
        return self.config.collision_window == "per_body"

    def _build_model(self) -> mujoco.MjModel:
        cfg = self.config
        return scene.gap_scene(self.robot, cfg.physics, cfg.window_boxes, cfg.course.gap_depth, cfg.box_half_width,
                               per_body=self._per_body, trunk_pairs=cfg.termination.trunk_pairs)

    # ----- terrain ---------------------------------------------------------------------------
    def box_window(self, info: dict[str, Any]) -> tuple[jax.Array, jax.Array]:
        """(B, 3) positions and (B, 3) half-sizes (m) of the B window boxes, in ``box_geoms`` order.

        Per body: the K platforms nearest to each colliding body's row of ``info["window_xy"]``
        (feet, then the base for the trunk if it has contact pairs), B = 4 K (5 K). Shared: the K
        platforms nearest to the base, B = K.
        """
        layout, xy, k = info["layout"], info["window_xy"], self.config.window_boxes
        if self._per_body:
            xy = xy[:len(scene.window_bodies(self.config.termination.trunk_pairs))]
        else:
            xy = xy[-1:]  # the base row
        centers, halves = jax.vmap(lambda x: mjcf_boxes.platform_window(layout, x, k))(xy[:, 0])
        y = jnp.repeat(xy[:, 1], k)
        return mjcf_boxes.box_pos_size(centers.reshape(-1), halves.reshape(-1), depth=layout.gap_depth,
                                       half_width=self.config.box_half_width, y_center=y)

    def _terrain_model(self, info: dict[str, Any]) -> mjx.Model:
        pos, size = self.box_window(info)
        model = self.mjx_model
        return model.replace(geom_pos=model.geom_pos.at[self.box_geoms].set(pos),
                             geom_size=model.geom_size.at[self.box_geoms].set(size))

    def _ground_height(self, info: dict[str, Any], xy: jax.Array) -> jax.Array:
        floor = -(self.config.gap_fall_margin + self.config.termination.min_base_height)
        return jnp.maximum(gaps.terrain_height(info["layout"], xy), floor)

    def _trunk_touches_terrain(self, info: dict[str, Any], center: jax.Array, rotation: jax.Array) -> jax.Array:
        return gaps.box_touches_course(info["layout"], center, rotation, self._trunk_half_size)

    # ----- task hooks ------------------------------------------------------------------------
    def _task_reset(self, key: jax.Array) -> dict[str, Any]:
        cfg = self.config
        k_layout, k_speed = jax.random.split(key)
        scale = jnp.float32(cfg.curriculum.initial_scale if cfg.curriculum.enabled else 1.0)
        lo, hi = cfg.speed_range
        return {
            "layout": gaps.sample_layout(k_layout, cfg.course, width_range(cfg, scale)),
            "width_scale": scale,
            "command": jax.random.uniform(k_speed, (), minval=lo, maxval=hi),
            "window_xy": self._start_window_xy,
            "episode_step": jnp.int32(0),
        }

    @property
    def observation_size(self) -> int:
        return AUTHORS_OBS_SIZE if self.config.obs_layout == "authors" else super().observation_size

    def _observation(self, data: mjx.Data, info: dict[str, Any], key: jax.Array) -> jax.Array:
        if self.config.obs_layout != "authors":
            return super()._observation(data, info, key)
        pos, quat = self.base_pose(data)
        lin_world, ang_base = self.base_velocity(data)
        yaw = self.roll_pitch_yaw(data)[2]
        obs = authors_observation(
            lin_vel_base=bmath.inv_rotate(lin_world, quat), ang_vel_base=ang_base,
            gravity_in_base=bmath.inv_rotate(jnp.array([0.0, 0.0, -1.0]), quat), command=info["command"], yaw=yaw,
            q=data.qpos[self.index.joint_qpos], dq=data.qvel[self.index.joint_dof],
            previous_action=info["last_action"], contact=self.foot_contact(data), cpg=info["cpg"],
            mu_range=self.config.ranges.mu, base_z=pos[2],
            terrain_heights=hmap.heights_at(info["layout"], pos, yaw, hmap.authors_grid_points()))
        return add_noise(key, obs, self.config.obs_noise) if self.config.obs_noise > 0.0 else obs

    def _task_obs(self, data: mjx.Data, info: dict[str, Any]) -> jax.Array:
        pos, _ = self.base_pose(data)
        yaw = self.roll_pitch_yaw(data)[2]
        feet_x = self.foot_positions(data)[:, 0]
        return jnp.concatenate([info["command"][None], exteroception(self.config, info["layout"], pos, yaw, feet_x)])

    def _task_reward(self, data, prev_data, info, loop):
        w, layout = self.config.rewards, info["layout"]
        x, x_prev = self.base_pose(data)[0][0], self.base_pose(prev_data)[0][0]
        quat = self.base_pose(data)[1]
        tau, dq = loop["tau"], data.qvel[self.index.joint_dof]
        power = loop["power"] if w.power_mode == "mechanical" else rewards.printed_power(tau, dq, info["prev_dq"])
        forces = loop["peak_foot_force"]
        cap = info["command"] if w.progress_cap_speed is None else w.progress_cap_speed
        measures = rewards.GapStepMeasures(
            dx=x - x_prev, d_max=cap * self.dt, foot_forces=forces, power=power, rpy=self.roll_pitch_yaw(data),
            gravity_in_base=bmath.inv_rotate(jnp.array([0.0, 0.0, -1.0]), quat),
            lin_vel_base=bmath.inv_rotate(self.base_velocity(data)[0], quat), command=info["command"],
            action=self.config.ranges.action_scale * info["last_action"],
            previous_action=self.config.ranges.action_scale * info["previous_action"])
        terms = rewards.gap_reward_terms(w, measures)
        extras = {
            "forward_speed": self.base_velocity(data)[0][0],
            "gaps_crossed": (gaps.gaps_crossed(layout, x) - gaps.gaps_crossed(layout, x_prev)).astype(jnp.float32),
            "peak_foot_force": jnp.max(forces),
            "power": loop["power"],
            "passive_power": loop["passive_power"],
            "command": info["command"],
            "width_scale": info["width_scale"],
            "finished": (x >= finish_x(layout, self.config.finish_distance)).astype(jnp.float32),
        }
        return rewards.gap_reward(w, terms), terms, extras

    # ----- step: finish line, window and curriculum ----------------------------------------------
    def step(self, state: State, action: jax.Array) -> State:
        out = super().step(state, action)
        done = jnp.maximum(out.done, out.metrics["finished"])
        return out.replace(done=done, info={**out.info, **self._next_step_info(out, done)})

    def _next_step_info(self, state: State, done: jax.Array) -> dict[str, Any]:
        """Window position for the next step and, at an episode's end, the next course."""
        cfg, info = self.config, state.info
        data = state.pipeline_state
        pos = self.base_pose(data)[0]
        xy = jnp.concatenate([self.foot_positions(data)[:, :2], pos[None, :2]])
        xy = jnp.where(jnp.all(jnp.isfinite(xy)), xy, self._start_window_xy)
        ended = (done > 0) | (info["episode_step"] + 1 >= cfg.episode_length)
        update = {"window_xy": xy, "episode_step": jnp.where(ended, 0, info["episode_step"] + 1)}
        if not cfg.curriculum.enabled:
            return update
        crossed_all = gaps.gaps_crossed(info["layout"], pos[0]) >= cfg.course.num_gaps
        scale = jnp.where(ended, next_width_scale(cfg.curriculum, info["width_scale"], crossed_all),
                          info["width_scale"])
        key, k_layout = jax.random.split(info["rng"])
        fresh = gaps.sample_layout(k_layout, cfg.course, width_range(cfg, scale))
        layout = jax.tree.map(lambda new, old: jnp.where(ended, new, old), fresh, info["layout"])
        return {**update, "rng": key, "width_scale": scale, "layout": layout}
