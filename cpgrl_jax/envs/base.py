"""CpgEnv: policy action -> CPG -> pattern formation -> IK -> PD -> mjx.step, at 1 kHz.

One ``jax.lax.scan`` of ``physics.substeps`` steps per 100 Hz policy action; each step
integrates the CPG, recomputes the foot targets and q_des, applies the torque-limited PD
torque and advances MJX by ``physics.timestep``. Task envs (flat, gap) subclass CpgEnv and
supply the observation's task blocks, the reward and the terrain.

The env follows Brax's unbatched API: ``reset(rng) -> State``, ``step(state, action) -> State``,
with the CPG state, command and bookkeeping in ``State.info`` and per-step numbers in
``State.metrics``.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax import math as bmath
from brax.envs.base import Env, State
from mujoco import mjx

from cpgrl_jax import control, kinematics, rewards, validation
from cpgrl_jax.cpg import oscillator, pattern
from cpgrl_jax.envs import randomize, scene
from cpgrl_jax.observations import PROPRIO_SIZE, add_noise, proprioception
from cpgrl_jax.robots import get_robot
from cpgrl_jax.robots.spec import (LEG_NAMES, TRUNK_BODY, TRUNK_COLLISION_GEOM, RobotSpec, foot_geom_name,
                                   joint_names)
from cpgrl_jax.terrain import gaps


TRUNK_CONTACT_MODES: tuple[str, ...] = ("terrain", "mjx", "off")
"""How a trunk-terrain contact (a fall) is detected, see ``TerminationConfig.trunk_contact``."""

ACTION_CLIP = 100.0
"""Bound of the raw actions kept as ``info["last_action"]`` (the authors' ``clip_actions``): Gaussian samples pass,
an inf or NaN does not reach the observation."""

_RANDOMIZATION_SALT = 0xD0
"""Folded into the reset key for the randomisation draws (the reset's other draws keep their keys)."""

HEIGHT_REFERENCES: tuple[str, ...] = ("ground", "world")
"""What ``TerminationConfig.min_base_height`` is measured from, see there."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class TerminationConfig:
    """When an episode ends early (a fall).

    The authors' gap code ends an episode on a base contact or a base below z = 0.19 m, with no
    tilt limit (``authors_termination``).

    Attributes:
      min_base_height: base height below which the robot has fallen (m), measured as
        ``height_reference`` says.
      height_reference: one of HEIGHT_REFERENCES: "ground", above the terrain under the base (over
        a gap, the gap env's floor); "world", the base's world z (the authors' code).
      max_roll: |roll| above which the robot has fallen (rad); pi disables the limit.
      max_pitch: |pitch| above which the robot has fallen (rad); pi disables the limit.
      trunk_contact: the trunk touching the terrain ends the episode; one of TRUNK_CONTACT_MODES:
        "terrain" (default): tested once per policy step against the terrain geometry (trunk
        collision box vs the plane or the gap course, ``_trunk_touches_terrain``), and the trunk has
        no MJX contact pairs, which makes bare MJX physics 1.2x (flat) to 1.5x-1.6x (gap) faster on
        the CPU (``benchmarks/NOTES.md`` 10). Between the touch and the episode's end (< 10 ms) the trunk
        may sink into the terrain; the episode is over either way. "mjx": trunk-terrain contact
        pairs in MJX, fall on a penetrating trunk contact (the design before; a saved policy's
        config with ``trunk_contact: true`` loads as this). "off": the trunk never ends an episode.
    """

    min_base_height: float = 0.15
    height_reference: str = "ground"
    max_roll: float = 0.8
    max_pitch: float = 0.8
    trunk_contact: str = "terrain"

    def __post_init__(self):
        if isinstance(self.trunk_contact, bool):  # configs saved before TRUNK_CONTACT_MODES
            object.__setattr__(self, "trunk_contact", "mjx" if self.trunk_contact else "off")
        if self.trunk_contact not in TRUNK_CONTACT_MODES:
            raise ValueError(f"trunk_contact must be one of {TRUNK_CONTACT_MODES}, got {self.trunk_contact!r}")
        if self.height_reference not in HEIGHT_REFERENCES:
            raise ValueError(f"height_reference must be one of {HEIGHT_REFERENCES}, got {self.height_reference!r}")
        limits_ok = 0.0 < self.max_roll <= np.pi and 0.0 < self.max_pitch <= np.pi
        if not (0.0 <= self.min_base_height < 1.0 and limits_ok):
            raise ValueError("TerminationConfig: min_base_height must be in [0, 1) m and the angle limits in (0, pi] rad")

    @property
    def trunk_pairs(self) -> bool:
        """Whether the trunk needs MJX contact pairs with the terrain."""
        return self.trunk_contact == "mjx"


def authors_termination() -> TerminationConfig:
    """Base contact or base z below 0.19 m, no tilt limit (DeepTransition ``check_termination``)."""
    return TerminationConfig(min_base_height=0.19, height_reference="world", max_roll=float(np.pi),
                             max_pitch=float(np.pi), trunk_contact="terrain")


@dataclasses.dataclass(frozen=True, kw_only=True)
class CpgEnvConfig:
    """Configuration shared by every CPG task.

    Attributes:
      robot: robot name ("go1" or "a1").
      physics: simulation options (1 ms physics, 10 substeps per policy step).
      cpg: oscillator constants, including the gait coupling.
      ranges: physical ranges of the policy outputs.
      pattern: pattern-formation constants.
      pd: joint PD gains.
      foot_offsets: include a_off = x_off in R^4 in the action (action size 12 instead of 8).
      episode_length: policy steps per episode (1000 = 10 s).
      termination: fall conditions.
      obs_noise: amplitude of uniform observation noise (0 = none), in observation units.
      init_joint_noise: amplitude of uniform noise on the initial joint angles (rad).
      contact_force_threshold: normal force above which a foot counts as in contact (N).
      randomization: per-episode domain randomisation (``envs.randomize``; none by default).
    """

    robot: str = "go1"
    physics: scene.PhysicsConfig = dataclasses.field(default_factory=scene.PhysicsConfig)
    cpg: oscillator.CPGParams = dataclasses.field(default_factory=oscillator.CPGParams)
    ranges: pattern.ActionRanges = dataclasses.field(default_factory=pattern.ActionRanges)
    pattern: pattern.PatternParams = dataclasses.field(default_factory=pattern.PatternParams)
    pd: control.PDGains = dataclasses.field(default_factory=control.PDGains)
    foot_offsets: bool = False
    episode_length: int = 1000
    termination: TerminationConfig = dataclasses.field(default_factory=TerminationConfig)
    obs_noise: float = 0.0
    init_joint_noise: float = 0.05
    contact_force_threshold: float = 1.0
    randomization: randomize.RandomizationConfig = dataclasses.field(default_factory=randomize.RandomizationConfig)

    def __post_init__(self):
        validation.require_finite(self, type(self).__name__)  # every float of every nested config
        get_robot(self.robot)  # raises on an unknown name
        if self.episode_length < 1:
            raise ValueError(f"episode_length must be >= 1, got {self.episode_length}")
        if self.obs_noise < 0.0 or self.init_joint_noise < 0.0:
            raise ValueError("obs_noise and init_joint_noise must be >= 0")
        if self.contact_force_threshold < 0.0:
            raise ValueError(f"contact_force_threshold must be >= 0 N, got {self.contact_force_threshold}")
        if abs(self.cpg.dt - self.physics.timestep) > 1e-12:
            raise ValueError(f"cpg.dt ({self.cpg.dt}) must equal physics.timestep ({self.physics.timestep}): "
                             "the CPG is integrated inside the physics loop")

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        """Rebuilds a config of this class from ``dataclasses.asdict`` / JSON form (e.g. checkpoint
        metadata); keys it does not know are left out, so older metadata still loads."""
        return _dataclass_from_dict(cls, data)


def _dataclass_from_dict(cls, data: dict[str, Any]):
    """cls(**data) with nested dataclass fields rebuilt from dicts and lists turned into tuples; a field missing
    from ``data`` takes ``cls.LEGACY_DEFAULTS``' value where it has one (what configs saved before the field
    existed ran with), else its default."""
    kwargs = {}
    legacy = getattr(cls, "LEGACY_DEFAULTS", {})
    for field in dataclasses.fields(cls):
        if field.name not in data:
            if field.name in legacy:
                kwargs[field.name] = legacy[field.name]
            continue
        value = data[field.name]
        default = field.default_factory() if field.default_factory is not dataclasses.MISSING else field.default
        if dataclasses.is_dataclass(default) and isinstance(value, dict):
            value = _dataclass_from_dict(type(default), value)
        kwargs[field.name] = _tuples(value)
    return cls(**kwargs)


def _tuples(value):
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


@dataclasses.dataclass(frozen=True)
class ModelIndex:
    """Addresses looked up by name in the compiled model (no magic indices elsewhere).

    Attributes:
      joint_qpos: (12,) qpos addresses of the leg joints, leg-major.
      joint_dof: (12,) qvel addresses of the leg joints.
      root_qpos: first qpos address of the free joint (position 3, quaternion 4).
      root_dof: first qvel address of the free joint (linear 3 world, angular 3 local).
      trunk_body: body id of the trunk.
      trunk_geom: geom id of the trunk's collision box.
      foot_geoms: (4,) geom ids of the feet.
      foot_contacts: (4, K) contact slots of each foot (one per terrain geom).
      trunk_contacts: (M,) contact slots of the trunk (none without trunk pairs).
      contact_efc: (ncon,) first constraint row of each contact slot.
      contact_rows: constraint rows per contact (pyramidal cone: 2 * (condim - 1)).
    """

    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    root_qpos: int
    root_dof: int
    trunk_body: int
    trunk_geom: int
    foot_geoms: np.ndarray
    foot_contacts: np.ndarray
    trunk_contacts: np.ndarray
    contact_efc: np.ndarray
    contact_rows: int


def build_index(mj_model: mujoco.MjModel, mjx_model: mjx.Model, qpos0: np.ndarray) -> ModelIndex:
    """Looks up joint, body, geom and contact-slot addresses by name."""
    names = joint_names()
    for i, name in enumerate(names):
        if mj_model.actuator(i).trnid[0] != mj_model.joint(name).id:
            raise ValueError(f"actuator {i} must drive joint {name}: keep the MJCF actuator order leg-major")
    root = mj_model.joint(0)
    if root.type[0] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError("the first joint of the robot must be its free joint")
    foot_geoms = np.array([mj_model.geom(foot_geom_name(leg)).id for leg in LEG_NAMES])
    trunk_geom = mj_model.geom(TRUNK_COLLISION_GEOM).id
    data = mjx.make_data(mjx_model).replace(qpos=jnp.asarray(qpos0))
    contact = jax.jit(mjx.forward)(mjx_model, data)._impl.contact
    geom = np.asarray(contact.geom)
    foot_contacts = np.stack([np.flatnonzero((geom == g).any(axis=1)) for g in foot_geoms])
    dims = np.asarray(contact.dim)
    if not (dims == 3).all():
        raise ValueError("all contact pairs must use condim 3")
    return ModelIndex(
        joint_qpos=np.array([mj_model.jnt_qposadr[mj_model.joint(n).id] for n in names]),
        joint_dof=np.array([mj_model.jnt_dofadr[mj_model.joint(n).id] for n in names]),
        root_qpos=int(mj_model.jnt_qposadr[root.id]),
        root_dof=int(mj_model.jnt_dofadr[root.id]),
        trunk_body=mj_model.body(TRUNK_BODY).id,
        trunk_geom=int(trunk_geom),
        foot_geoms=foot_geoms,
        foot_contacts=foot_contacts,
        trunk_contacts=np.flatnonzero((geom == trunk_geom).any(axis=1)),
        contact_efc=np.asarray(contact.efc_address),
        contact_rows=4,
    )


def contact_normal_forces(data: mjx.Data, index: ModelIndex) -> jax.Array:
    """(ncon,) normal force of every contact slot (N): the sum of its pyramid rows."""
    rows = index.contact_efc[:, None] + np.arange(index.contact_rows)[None, :]
    return jnp.sum(data._impl.efc_force[rows], axis=1)  # pylint: disable=protected-access


def foot_forces(data: mjx.Data, index: ModelIndex) -> jax.Array:
    """(4,) total normal contact force on each foot (N)."""
    return jnp.sum(contact_normal_forces(data, index)[index.foot_contacts], axis=1)


def trunk_touching(data: mjx.Data, index: ModelIndex) -> jax.Array:
    """True when any trunk contact slot is penetrating."""
    dist = data._impl.contact.dist[index.trunk_contacts]  # pylint: disable=protected-access
    return jnp.any(dist < 0.0)


def _cast_like(name: str, value, reference) -> jax.Array:
    """``value`` as an array with the dtype and shape of ``reference`` (a leaf of the reset override ``name``).

    Raises:
      ValueError: ``value`` has another number of elements (named with both shapes).
    """
    reference = jnp.asarray(reference)
    value = jnp.asarray(value, dtype=reference.dtype)
    if value.size != reference.size:
        raise ValueError(f"reset override {name!r} must have shape {reference.shape}, got {value.shape}")
    return value.reshape(reference.shape)


class CpgEnv(Env):
    """Base environment: the CPG/IK/PD/physics loop, fall detection and proprioception.

    Subclasses implement ``_build_model``, ``_task_reset``, ``_task_obs`` (size
    ``_task_obs_size``) and ``_task_reward``, and may override ``_physics_model`` (per-env
    terrain), ``_ground_height`` and ``_trunk_touches_terrain``; they build their scene with
    ``trunk_pairs=self.config.termination.trunk_pairs``.
    """

    env_name: str = ""
    """Task name stored in checkpoints (``"flat"``, ``"gap"``): a policy is loaded only into its task's env."""
    _task_obs_size: int = 0
    _track_peak_foot_force: bool = False
    """True: loop stats' ``peak_foot_force`` is the max over the substeps (else the last substep's)."""

    def __init__(self, config: CpgEnvConfig):
        self.config = config
        self.robot: RobotSpec = get_robot(config.robot)
        self._controller_robot: RobotSpec = config.pattern.controller_robot(self.robot)
        """The robot as the controller's IK and foot targets see it (``PatternParams.ik_links``)."""
        self.mj_model = self._build_model()
        self.mjx_model = mjx.put_model(self.mj_model, impl=config.physics.impl)
        self._q_standing = self.robot.tiled(self.robot.standing_joints)
        self._qpos0 = scene.standing_qpos(self.mj_model, self.robot, self._joint_qpos_index())
        self.index = build_index(self.mj_model, self.mjx_model, self._qpos0)
        self._torque_limit = jnp.asarray(self.robot.tiled(self.robot.torque_limit))
        self.mass = float(np.sum(self.mj_model.body_mass))
        """Total mass of the compiled model (kg): what cost of transport and DCM divide by."""
        self._trunk_half_size = jnp.asarray(self.mj_model.geom_size[self.index.trunk_geom], jnp.float32)

    # ----- hooks for task envs -------------------------------------------------------------
    def _build_model(self) -> mujoco.MjModel:
        raise NotImplementedError

    def _task_reset(self, key: jax.Array) -> dict[str, Any]:
        """Task entries of ``State.info`` at reset (e.g. the velocity command)."""
        return {}

    def _task_obs(self, data: mjx.Data, info: dict[str, Any]) -> jax.Array:
        return jnp.zeros((0,))

    def _task_reward(self, data: mjx.Data, prev_data: mjx.Data, info: dict[str, Any], loop: dict[str, jax.Array]):
        """Returns (reward, {name: weighted term}, extra metrics)."""
        raise NotImplementedError

    def _terrain_model(self, info: dict[str, Any]) -> mjx.Model:
        """The MJX model with this env instance's terrain (task envs may move terrain geoms)."""
        return self.mjx_model

    def _physics_model(self, info: dict[str, Any]) -> mjx.Model:
        """The MJX model this env instance simulates: its terrain, then its episode's randomisation."""
        return randomize.apply(self._terrain_model(info), info.get("randomization", {}), self.index.trunk_body)

    def _ground_height(self, info: dict[str, Any], xy: jax.Array) -> jax.Array:
        """Terrain height (m) under the points xy (..., 2)."""
        return jnp.zeros(xy.shape[:-1])

    def _trunk_touches_terrain(self, info: dict[str, Any], center: jax.Array, rotation: jax.Array) -> jax.Array:
        """Whether the trunk collision box (center (3,) m, box-to-world rotation (3, 3)) touches the terrain.

        Flat ground: a corner below z = 0.
        """
        corners = gaps.box_corners(center, rotation, self._trunk_half_size)
        return jnp.any(corners[:, 2] < 0.0)

    def _trunk_touching(self, data: mjx.Data, info: dict[str, Any]) -> jax.Array:
        """() bool: the trunk touches the terrain, detected as ``termination.trunk_contact`` says."""
        mode = self.config.termination.trunk_contact
        if mode == "mjx":
            return trunk_touching(data, self.index)
        if mode == "terrain":
            g = self.index.trunk_geom
            return self._trunk_touches_terrain(info, data.geom_xpos[g], data.geom_xmat[g])
        return jnp.zeros((), bool)

    # ----- Brax Env API ----------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return PROPRIO_SIZE + self.action_size + self._task_obs_size

    @property
    def action_size(self) -> int:
        return 12 if self.config.foot_offsets else 8

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        """Policy period (s)."""
        return self.config.physics.control_dt

    def reset(self, rng: jax.Array, overrides: dict[str, jax.Array] | None = None) -> State:
        """Starts an episode from the standing pose.

        Args:
          rng: PRNG key.
          overrides: task entries of ``State.info`` to set instead of sampling them (e.g.
            ``{"command": 1.0}`` to evaluate at one speed); keys must exist in the task's info.
        """
        k_cpg, k_joint, k_task, k_next = jax.random.split(rng, 4)
        qpos = jnp.asarray(self._qpos0, dtype=jnp.float32)
        joint_noise = self.config.init_joint_noise * jax.random.uniform(k_joint, (12,), minval=-1.0, maxval=1.0)
        qpos = qpos.at[self.index.joint_qpos].add(joint_noise)
        info: dict[str, Any] = {
            "rng": k_next,
            "cpg": oscillator.initial_state(k_cpg, self.config.cpg),
            "last_action": jnp.zeros(self.action_size),
            "previous_action": jnp.zeros(self.action_size),
            "prev_dq": jnp.zeros(12),
            **self._task_reset(k_task),
        }
        if self.config.randomization.enabled:
            info["randomization"] = randomize.sample(jax.random.fold_in(rng, _RANDOMIZATION_SALT),
                                                     self.config.randomization)
        for name, value in (overrides or {}).items():
            if name not in info:
                raise ValueError(f"unknown reset override {name!r}; this task's info has {sorted(info)}")
            info[name] = jax.tree.map(functools.partial(_cast_like, name), value, info[name])  # or pytrees
        model = self._physics_model(info)
        data = mjx.forward(model, mjx.make_data(model).replace(qpos=qpos))
        obs = self._observation(data, info, k_next)
        zero = jnp.zeros(())
        _, terms, extras = self._task_reward(data, data, info, self._zero_loop_stats())
        metrics = {**{k: zero for k in terms}, **{k: zero for k in extras}, **self._fall_metrics(data, info)}
        return State(pipeline_state=data, obs=obs, reward=zero, done=zero, metrics=metrics, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        mu, omega, x_off = pattern.split_action(action, self.config.ranges)
        model = self._physics_model(info)
        data, cpg, loop = self._physics_loop(model, state.pipeline_state, info["cpg"], mu, omega, x_off)
        key, k_obs = jax.random.split(info["rng"])
        # The raw action as the policy sent it (the authors' observation holds it so), kept finite for the obs.
        info.update(rng=key, cpg=cpg, previous_action=info["last_action"],
                    last_action=jnp.clip(jnp.nan_to_num(action), -ACTION_CLIP, ACTION_CLIP))
        reward, terms, extras = self._task_reward(data, state.pipeline_state, info, loop)
        info["prev_dq"] = data.qvel[self.index.joint_dof]
        fall = self._fall_metrics(data, info)
        finite = fall["fall/non_finite"] == 0.0
        done = fall["fall"]
        obs = jnp.where(finite, self._observation(data, info, k_obs), 0.0)
        reward = jnp.where(finite, reward, 0.0)
        new_metrics = {**{k: jnp.where(finite, v, 0.0) for k, v in {**terms, **extras}.items()}, **fall}
        metrics = {**state.metrics, **new_metrics}  # keep keys that wrappers added (e.g. brax's eval "reward")
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=info)

    # ----- the 1 kHz loop ----------------------------------------------------------------
    def _physics_loop(self, model, data, cpg, mu, omega, x_off):
        """Runs ``substeps`` of CPG -> pattern -> IK -> PD -> mjx.step.

        Returns:
          (data, cpg, loop stats): loop stats hold the substep means of the motors' mechanical power
          sum |tau dq| ("power", W) and of the power the joints' passive damping and friction dissipate
          ("passive_power", W), the last torque (N m) and each foot's normal force ((4,) N): the max over the substeps
          with ``_track_peak_foot_force``, else the last substep's.
        """
        cfg, index = self.config, self.index
        damping, frictionloss = model.dof_damping[index.joint_dof], model.dof_frictionloss[index.joint_dof]

        def substep(carry, _):
            data, cpg = carry
            cpg = oscillator.step(cpg, mu, omega, cfg.cpg)
            feet = pattern.foot_targets(cpg.r, cpg.theta, x_off, self._controller_robot, cfg.pattern, cfg.ranges.mu)
            q_des = kinematics.leg_ik(feet, self._controller_robot).reshape(12)
            q, dq = data.qpos[index.joint_qpos], data.qvel[index.joint_dof]
            tau = control.pd_torque(q_des, q, dq, cfg.pd, self._torque_limit)
            data = mjx.step(model, data.replace(ctrl=tau))
            dq_next = data.qvel[index.joint_dof]
            power = jnp.stack([rewards.mechanical_power(tau, dq_next),
                               rewards.passive_power(dq_next, damping, frictionloss)])
            # Per-substep foot forces only for tasks that penalise peaks (static flag: no cost otherwise).
            forces = foot_forces(data, index) if self._track_peak_foot_force else jnp.zeros(4)
            return (data, cpg), (power, tau, forces)

        (data, cpg), (power, tau, forces) = jax.lax.scan(substep, (data, cpg), None, length=cfg.physics.substeps)
        peak = jnp.max(forces, axis=0) if self._track_peak_foot_force else foot_forces(data, index)
        motor, passive = jnp.mean(power, axis=0)
        return data, cpg, {"power": motor, "passive_power": passive, "tau": tau[-1], "peak_foot_force": peak}

    @staticmethod
    def _zero_loop_stats():
        return {"power": jnp.zeros(()), "passive_power": jnp.zeros(()), "tau": jnp.zeros(12),
                "peak_foot_force": jnp.zeros(4)}

    # ----- state quantities ------------------------------------------------------------------
    def base_pose(self, data: mjx.Data):
        """(position (3,) m, quaternion (4,) wxyz) of the base."""
        i = self.index.root_qpos
        return data.qpos[i:i + 3], data.qpos[i + 3:i + 7]

    def base_velocity(self, data: mjx.Data):
        """(linear velocity (3,) world m/s, angular velocity (3,) base frame rad/s)."""
        i = self.index.root_dof
        return data.qvel[i:i + 3], data.qvel[i + 3:i + 6]

    def roll_pitch_yaw(self, data: mjx.Data) -> jax.Array:
        """(3,) base roll, pitch, yaw (rad)."""
        return bmath.quat_to_euler(self.base_pose(data)[1])

    def foot_positions(self, data: mjx.Data) -> jax.Array:
        """(4, 3) world positions of the foot-sphere centres (m), legs in LEG_NAMES order."""
        return data.geom_xpos[self.index.foot_geoms]

    def foot_contact(self, data: mjx.Data) -> jax.Array:
        """(4,) bool, foot normal force above the threshold."""
        return foot_forces(data, self.index) > self.config.contact_force_threshold

    def _observation(self, data: mjx.Data, info: dict[str, Any], key: jax.Array) -> jax.Array:
        _, quat = self.base_pose(data)
        lin_world, ang_base = self.base_velocity(data)
        proprio = proprioception(
            gravity_in_base=bmath.inv_rotate(jnp.array([0.0, 0.0, -1.0]), quat),
            lin_vel_base=bmath.inv_rotate(lin_world, quat),
            ang_vel_base=ang_base,
            q_rel=data.qpos[self.index.joint_qpos] - self._q_standing,
            dq=data.qvel[self.index.joint_dof],
            contact=self.foot_contact(data),
            cpg=info["cpg"],
        )
        obs = jnp.concatenate([proprio, info["last_action"], self._task_obs(data, info)])
        if self.config.obs_noise > 0.0:
            obs = add_noise(key, obs, self.config.obs_noise)
        return obs

    def _fall_metrics(self, data: mjx.Data, info: dict[str, Any]) -> dict[str, jax.Array]:
        term = self.config.termination
        pos, _ = self.base_pose(data)
        rpy = self.roll_pitch_yaw(data)
        ground = self._ground_height(info, pos[:2]) if term.height_reference == "ground" else 0.0
        low = pos[2] - ground < term.min_base_height
        tilted = (jnp.abs(rpy[0]) > term.max_roll) | (jnp.abs(rpy[1]) > term.max_pitch)
        trunk = self._trunk_touching(data, info)
        # A non-finite physics state (NaN/inf qpos or qvel) is a fall of its own cause; the others are not
        # measured in it.
        bad = ~(jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel)))
        causes = {"fall/low_base": low, "fall/tilt": tilted, "fall/trunk_contact": trunk}
        metrics = {"fall": low | tilted | trunk | bad, **{k: v & ~bad for k, v in causes.items()},
                   "fall/non_finite": bad}
        return {k: v.astype(jnp.float32) for k, v in metrics.items()}

    def _joint_qpos_index(self) -> np.ndarray:
        return np.array([self.mj_model.jnt_qposadr[self.mj_model.joint(n).id] for n in joint_names()])
