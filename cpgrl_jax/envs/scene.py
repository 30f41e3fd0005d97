"""Scene assembly: robot MJCF + terrain geoms + the only contact pairs that matter.

Collisions are limited to explicit ``<pair>``s: each foot sphere against the terrain geoms near
it (the plane on flat ground; its own window of platform boxes on gaps) and, only with
``trunk_pairs=True``, the trunk box too. Legs never touch each other or the trunk (no
self-collision), which keeps MJX's contact count, and so its cost, minimal. The trunk touching the
terrain ends an episode, so the envs detect it from the terrain geometry by default
(``TerminationConfig.trunk_contact``) and leave its pairs out: a box pair adds 4 contact slots (16
constraint rows) and, against a box, MJX's costliest collision test (``benchmarks/NOTES.md`` 10).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from cpgrl_jax.robots.spec import FLOOR_GEOM, LEG_NAMES, TRUNK_COLLISION_GEOM, RobotSpec, foot_geom_name
from cpgrl_jax.terrain.mjcf_boxes import parked_boxes
from cpgrl_jax.validation import require_count


@dataclasses.dataclass(frozen=True, kw_only=True)
class PhysicsConfig:
    """MuJoCo/MJX simulation options.

    Attributes:
      timestep: physics step (s); 1 ms is the study's rate for CPG, PD and physics.
      substeps: physics steps per 100 Hz policy step.
      solver: "newton" or "cg".
      iterations: constraint-solver iterations per step.
      ls_iterations: line-search iterations per solver iteration.
      integrator: "euler" or "implicitfast".
      jacobian: constraint Jacobian and mass matrix layout, "auto" (MJX: dense below 60 dofs off
        TPU, so dense for our 18-dof robots), "dense" or "sparse".
      impl: MJX implementation ("jax").
      passive_joints: whose passive joint terms the leg joints get: "urdf" (default), the robot's URDF
        (``RobotSpec.urdf_joints``: A1 none, Go1 damping 0.01 N m s/rad and friction 0.2 N m, armature 0), what
        the study's Isaac Gym and PyBullet simulated, so that the robot's energy goes into motor work against
        the ground and its own inertia; or "mjcf", the MJCF files' (MuJoCo Menagerie's damping 2, abduction 1,
        armature 0.01, friction loss 0.2), which every policy trained before this option existed ran (a config
        saved without this field loads as "mjcf"). The authors' policy crosses their course in 99.6% of 256
        episodes with its URDF's joints and in 0% with the MJCF's (results/deeptransition_policy/setup_parts).
      joint_damping: passive damping of every leg joint (N m s/rad), in place of ``passive_joints``'; None: theirs.
      joint_armature: armature of every leg joint (kg m^2), likewise.
      joint_frictionloss: dry friction of every leg joint (N m), likewise.
      contact_timeconst: time constant of the foot-terrain contacts (s, MuJoCo solref[0] with damping
        ratio 1); None: MuJoCo's default 0.02 s. Stiffer contacts come closer to PhysX's rigid ones:
        the authors' policy crossed their course in 3.1% of 256 episodes at 0.02 s and in 99.6% at
        0.005 s (``authors_physics``; results/deeptransition_policy/setup_parts).
    """

    timestep: float = 0.001
    substeps: int = 10
    solver: str = "newton"
    iterations: int = 1
    ls_iterations: int = 5
    integrator: str = "euler"
    jacobian: str = "auto"
    impl: str = "jax"
    passive_joints: str = "urdf"
    joint_damping: float | None = None
    joint_armature: float | None = None
    joint_frictionloss: float | None = None
    contact_timeconst: float | None = None

    def __post_init__(self):
        if not 0.0 < self.timestep <= 0.01:
            raise ValueError(f"PhysicsConfig.timestep must be in (0, 0.01] s, got {self.timestep}")
        if self.substeps < 1:
            raise ValueError(f"PhysicsConfig.substeps must be >= 1, got {self.substeps}")
        if self.solver not in _SOLVERS:
            raise ValueError(f"PhysicsConfig.solver must be one of {sorted(_SOLVERS)}, got {self.solver!r}")
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"PhysicsConfig.integrator must be one of {sorted(_INTEGRATORS)}, got {self.integrator!r}")
        if self.jacobian not in _JACOBIANS:
            raise ValueError(f"PhysicsConfig.jacobian must be one of {sorted(_JACOBIANS)}, got {self.jacobian!r}")
        if self.iterations < 1 or self.ls_iterations < 1:
            raise ValueError("PhysicsConfig.iterations and ls_iterations must be >= 1")
        if self.impl not in _IMPLS:
            raise ValueError(f"PhysicsConfig.impl must be one of {list(_IMPLS)}, got {self.impl!r} (MJX's Warp "
                             "implementation needs warp-lang and is not supported by these envs)")
        if self.passive_joints not in PASSIVE_JOINT_SOURCES:
            raise ValueError(f"PhysicsConfig.passive_joints must be one of {PASSIVE_JOINT_SOURCES}, got "
                             f"{self.passive_joints!r}")
        for name in _PASSIVE_FIELDS:
            value = getattr(self, name)
            if value is not None and not 0.0 <= value < 100.0:
                raise ValueError(f"PhysicsConfig.{name} must be None or in [0, 100), got {value!r}")
        tc = self.contact_timeconst
        if tc is not None and not 2.0 * self.timestep <= tc <= 1.0:
            raise ValueError(f"PhysicsConfig.contact_timeconst must be None or in [2 timestep, 1] s (MuJoCo needs "
                             f">= 2 timesteps), got {tc!r}")

    LEGACY_DEFAULTS = {"passive_joints": "mjcf"}
    """Values of fields that configs saved before the field existed ran with (``CpgEnvConfig.from_dict``)."""

    def joint_terms(self, robot: RobotSpec) -> dict[str, float | None]:
        """MjsJoint attribute -> the value every leg joint gets, None where the MJCF's stays."""
        source = dataclasses.asdict(robot.urdf_joints) if self.passive_joints == "urdf" else {}
        return {attribute: getattr(self, field) if getattr(self, field) is not None else source.get(attribute)
                for field, attribute in _PASSIVE_FIELDS.items()}

    @property
    def pair_solref(self) -> list[float] | None:
        """solref of the foot-terrain contact pairs, None for MuJoCo's default."""
        return None if self.contact_timeconst is None else [self.contact_timeconst, 1.0]

    @property
    def control_dt(self) -> float:
        """Policy period (s)."""
        return self.timestep * self.substeps


def authors_physics() -> PhysicsConfig:
    """1 ms physics with the passive joint terms of the robot's URDF (the authors' A1: none; their Isaac Gym asset
    armature 0) and stiff foot contacts (time constant 5 ms)."""
    return PhysicsConfig(passive_joints="urdf", contact_timeconst=0.005)


_PASSIVE_FIELDS = {"joint_damping": "damping", "joint_armature": "armature", "joint_frictionloss": "frictionloss"}
"""PhysicsConfig field -> MjsJoint attribute set on every leg (hinge) joint."""
PASSIVE_JOINT_SOURCES = ("urdf", "mjcf")
"""Values of ``PhysicsConfig.passive_joints``."""
_IMPLS = ("jax",)
_SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}
_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
_JACOBIANS = {"auto": mujoco.mjtJacobian.mjJAC_AUTO, "dense": mujoco.mjtJacobian.mjJAC_DENSE,
              "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}


def robot_spec(robot: RobotSpec, physics: PhysicsConfig) -> mujoco.MjSpec:
    """Loads the robot MJCF into an MjSpec with the physics options applied."""
    spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    spec.option.timestep = physics.timestep
    spec.option.solver = _SOLVERS[physics.solver]
    spec.option.integrator = _INTEGRATORS[physics.integrator]
    spec.option.jacobian = _JACOBIANS[physics.jacobian]
    spec.option.iterations = physics.iterations
    spec.option.ls_iterations = physics.ls_iterations
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    for attribute, value in physics.joint_terms(robot).items():
        if value is None:
            continue
        for joint in spec.joints:
            if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
                if attribute == "damping":  # MjsJoint.damping holds (linear, higher-order terms)
                    joint.damping = [value, 0.0, 0.0]
                else:
                    setattr(joint, attribute, value)
    return spec


WINDOW_BODIES: tuple[str, ...] = (*LEG_NAMES, "trunk")
"""Bodies that may collide with the terrain, in this order (rows of the gap env's ``window_xy``)."""


def window_bodies(trunk_pairs: bool) -> tuple[str, ...]:
    """The colliding bodies: the four feet, then the trunk if it has contact pairs."""
    return WINDOW_BODIES if trunk_pairs else WINDOW_BODIES[:-1]


def _body_collision_geom(body: str) -> str:
    return TRUNK_COLLISION_GEOM if body == "trunk" else foot_geom_name(body)


TERRAIN_FRICTION = (0.8, 0.8, 0.02, 0.01, 0.01)
"""Friction of every robot-terrain pair: sliding (x2), torsional, rolling (x2)."""


def add_pair(spec: mujoco.MjSpec, physics: PhysicsConfig, body: str, terrain: str) -> None:
    """Adds the contact pair of ``body``'s collision geom (a foot or the trunk) and a terrain geom."""
    extra = {} if physics.pair_solref is None else {"solref": physics.pair_solref}
    spec.add_pair(name=f"{body}_{terrain}", geomname1=_body_collision_geom(body), geomname2=terrain,
                  condim=3, friction=list(TERRAIN_FRICTION), **extra)


def add_terrain_pairs(spec: mujoco.MjSpec, physics: PhysicsConfig, terrain_geoms: tuple[str, ...],
                      trunk_pairs: bool = False) -> None:
    """Adds foot-terrain (and with ``trunk_pairs`` trunk-terrain) contact pairs for every named terrain geom."""
    for terrain in terrain_geoms:
        for body in window_bodies(trunk_pairs):
            add_pair(spec, physics, body, terrain)


def add_lighting(spec: mujoco.MjSpec) -> None:
    """A skybox-free light for offscreen rendering."""
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)


def flat_scene(robot: RobotSpec, physics: PhysicsConfig, trunk_pairs: bool = False) -> mujoco.MjModel:
    """Robot on an infinite ground plane named FLOOR_GEOM (feet, and with ``trunk_pairs`` the trunk, collide)."""
    spec = robot_spec(robot, physics)
    spec.worldbody.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            rgba=[0.5, 0.6, 0.7, 1.0], contype=0, conaffinity=0)
    add_terrain_pairs(spec, physics, (FLOOR_GEOM,), trunk_pairs)
    add_lighting(spec)
    return spec.compile()


def standing_qpos(model: mujoco.MjModel, robot: RobotSpec, joint_qpos_index: np.ndarray) -> np.ndarray:
    """Full qpos of the standing pose, base raised so the feet just touch z = 0."""
    qpos = np.array(model.qpos0, dtype=np.float64)
    l2, l3 = robot.thigh_length, robot.calf_length
    _, q_hip, q_knee = robot.standing_joints
    foot_depth = l2 * np.cos(q_hip) + l3 * np.cos(q_hip + q_knee)
    qpos[0:3] = (0.0, 0.0, foot_depth + robot.foot_radius + 0.002)
    qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    qpos[joint_qpos_index] = robot.tiled(robot.standing_joints)
    return qpos


PLATFORM_PREFIX = "platform"
"""Window boxes of the gap scene: ``platform_<i>`` (shared window) or ``platform_<body>_<i>`` (per body)."""

def platform_geom_names(num_boxes: int, per_body: bool = False, trunk_pairs: bool = False) -> tuple[str, ...]:
    """Names of the window boxes of ``gap_scene``: K shared, or K for each ``window_bodies`` (body-major)."""
    if not per_body:
        return tuple(f"{PLATFORM_PREFIX}_{i}" for i in range(num_boxes))
    return tuple(f"{PLATFORM_PREFIX}_{body}_{i}" for body in window_bodies(trunk_pairs) for i in range(num_boxes))


def gap_scene(robot: RobotSpec, physics: PhysicsConfig, num_boxes: int = 2, depth: float = 0.7,
              half_width: float = 5.0, per_body: bool = True, trunk_pairs: bool = False) -> mujoco.MjModel:
    """Robot above a window of platform boxes (gap course terrain, see ``terrain.mjcf_boxes``).

    The boxes start parked far away and are placed per env and per policy step by the gap env
    (``model.replace(geom_pos=..., geom_size=...)``). Contacts, nothing else:

    * ``per_body`` (default): each foot sphere (and with ``trunk_pairs`` the trunk box) has K
      boxes of its own, the K platforms nearest to it, and collides with those only: 4 K pairs
      (8 for K = 2; 5 K with the trunk).
    * shared: K boxes around the base, each colliding with every foot (and the trunk): 4 K pairs
      (20 for the K = 5 that the feet's reach needs; 5 K with the trunk).

    A plane at z = -depth (the gap bottoms) is drawn but has no contact pair: a robot that drops
    into a gap counts as fallen long before reaching it.

    Args:
      robot: the robot.
      physics: simulation options.
      num_boxes: K, window boxes per body (per_body) or in total (shared).
      depth: gap depth (m); boxes span z in [-depth, 0].
      half_width: half-width of the boxes along y (m).
      per_body: per-body windows (True) or one shared window (False).
      trunk_pairs: give the trunk box contact pairs with the terrain too.

    Returns:
      The compiled MjModel.

    Raises:
      ValueError: if num_boxes < 1 or depth / half_width is not positive.
    """
    require_count("num_boxes", num_boxes)
    spec = robot_spec(robot, physics)
    names = platform_geom_names(num_boxes, per_body, trunk_pairs)
    pos, size = parked_boxes(len(names), depth=depth, half_width=half_width)
    for name, p, s in zip(names, pos, size):
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=p, size=s, rgba=[0.5, 0.6, 0.7, 1.0],
                                contype=0, conaffinity=0)
    spec.worldbody.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0.0, 0.0, -depth],
                            size=[0, 0, 0.05], rgba=[0.3, 0.3, 0.35, 1.0], contype=0, conaffinity=0)
    if per_body:
        for b, body in enumerate(window_bodies(trunk_pairs)):
            for name in names[b * num_boxes:(b + 1) * num_boxes]:
                add_pair(spec, physics, body, name)
    else:
        add_terrain_pairs(spec, physics, names, trunk_pairs)
    add_lighting(spec)
    return spec.compile()
