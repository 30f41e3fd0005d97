"""Robot description shared by every module: leg order, link lengths, limits, mass, pose.

The leg order FL, FR, HL, HR (Supplementary Eq. 19) is defined here and nowhere else.
Per-leg arrays throughout the code have a leading axis of size 4 in this order; joint
arrays of size 12 are leg-major: (abduction, hip, knee) for FL, then FR, HL, HR.
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

LEG_NAMES: tuple[str, ...] = ("FL", "FR", "HL", "HR")
"""Leg order everywhere: front-left, front-right, hind-left, hind-right."""

LEG_SIDE: tuple[int, ...] = (1, -1, 1, -1)
"""+1 for a left leg (+y), -1 for a right leg."""

LEG_FRONT: tuple[int, ...] = (1, 1, -1, -1)
"""+1 for a front leg (+x), -1 for a hind leg."""

JOINT_KINDS: tuple[str, ...] = ("abduction", "hip", "knee")
"""Joint order within a leg."""

_PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]


def find_mjcf_dir() -> pathlib.Path:
    """The folder holding the robots' MJCF (``go1/go1.xml``, ``a1/a1.xml``).

    An installed wheel carries the repository's top-level ``mjcf/`` as package data in
    ``cpgrl_jax/mjcf/`` (``pyproject.toml`` maps it there); a source checkout (also an editable
    install) has it beside the package. The first of the two that exists is used; if neither does
    (a broken install), the package-data path, so that the missing file is named when a model loads.
    """
    for candidate in (_PACKAGE_DIR / "mjcf", _PACKAGE_DIR.parent / "mjcf"):
        if candidate.is_dir():
            return candidate
    return _PACKAGE_DIR / "mjcf"


MJCF_DIR = find_mjcf_dir()
"""Where ``RobotSpec.mjcf_path`` looks (``find_mjcf_dir``)."""


def joint_name(leg: str, kind: str) -> str:
    """MJCF joint name, e.g. ``joint_name("FL", "knee") == "FL_knee"``."""
    return f"{leg}_{kind}"


def joint_names() -> tuple[str, ...]:
    """The 12 joint names in the leg-major order used by every (12,) array."""
    return tuple(joint_name(leg, kind) for leg in LEG_NAMES for kind in JOINT_KINDS)


def foot_geom_name(leg: str) -> str:
    """MJCF name of a leg's foot sphere geom."""
    return f"{leg}_foot"


TRUNK_BODY = "trunk"
TRUNK_COLLISION_GEOM = "trunk_collision"
FLOOR_GEOM = "floor"


@dataclasses.dataclass(frozen=True, kw_only=True)
class PassiveJoints:
    """Passive terms of every leg joint.

    Attributes:
      damping: viscous damping (N m s/rad).
      frictionloss: dry (Coulomb) friction (N m).
      armature: rotor inertia added to the joint (kg m^2).
    """

    damping: float = 0.0
    frictionloss: float = 0.0
    armature: float = 0.0

    def __post_init__(self):
        for name in ("damping", "frictionloss", "armature"):
            value = getattr(self, name)
            if not 0.0 <= value < 100.0:
                raise ValueError(f"PassiveJoints.{name} must be in [0, 100), got {value!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """Physical facts of one quadruped (values from ROBOTS.md).

    Attributes:
      name: registry name, e.g. ``"go1"``.
      mjcf_file: robot MJCF path relative to ``mjcf/``.
      hip_offset: (x, y) of the front-left abduction joint from the trunk origin (m);
        other legs mirror it with LEG_FRONT / LEG_SIDE.
      abduction_offset: lateral offset l1 from the abduction axis to the thigh (m).
      thigh_length: l2, hip joint to knee joint (m).
      calf_length: l3, knee joint to foot centre (m).
      foot_radius: foot sphere radius (m).
      joint_lower: (abduction, hip, knee) lower limits (rad).
      joint_upper: (abduction, hip, knee) upper limits (rad).
      torque_limit: (abduction, hip, knee) motor torque limits (N m).
      standing_joints: (abduction, hip, knee) standing pose (rad).
      standing_height: base height of the standing pose as ROBOTS.md gives it (m); the exact
        height of ``standing_joints`` follows from FK (Go1 0.288 m), and ``scene.standing_qpos`` uses that.
      nominal_foot_height: CPG pattern-formation height h, foot centre below the hip (m).
      total_mass: expected total mass (kg), checked against the compiled model (envs use the
        compiled model's, ``CpgEnv.mass``).
      body_length: body length (m) against which the study quotes gap widths (0.30 m = 83% of the A1's).
      urdf_joints: the passive joint terms of the robot's URDF (``<dynamics damping friction>``; URDFs carry no
        armature, and legged_gym's asset option ``armature`` is 0), which the envs simulate by default
        (``scene.PhysicsConfig.passive_joints``); the MJCF files keep MuJoCo Menagerie's (damping 2,
        abduction 1, armature 0.01, friction loss 0.2).
    """

    name: str
    mjcf_file: str
    hip_offset: tuple[float, float]
    abduction_offset: float
    thigh_length: float
    calf_length: float
    foot_radius: float
    joint_lower: tuple[float, float, float]
    joint_upper: tuple[float, float, float]
    torque_limit: tuple[float, float, float]
    standing_joints: tuple[float, float, float] = (0.0, 0.9, -1.8)
    standing_height: float = 0.27
    nominal_foot_height: float = 0.30
    total_mass: float
    body_length: float
    urdf_joints: PassiveJoints

    def __post_init__(self):
        lengths = (self.abduction_offset, self.thigh_length, self.calf_length, self.foot_radius)
        if min(lengths) <= 0.0:
            raise ValueError(f"{self.name}: link lengths and foot radius must be positive, got {lengths}")
        if any(lo >= hi for lo, hi in zip(self.joint_lower, self.joint_upper)):
            raise ValueError(f"{self.name}: joint_lower must be below joint_upper")
        if min(self.torque_limit) <= 0.0:
            raise ValueError(f"{self.name}: torque limits must be positive")
        if not 0.0 < self.nominal_foot_height < self.thigh_length + self.calf_length:
            raise ValueError(f"{self.name}: nominal_foot_height must be within the leg's reach")

    @property
    def mjcf_path(self) -> pathlib.Path:
        """Absolute path of the robot's MJCF file."""
        return MJCF_DIR / self.mjcf_file

    def tiled(self, per_joint: tuple[float, float, float]) -> np.ndarray:
        """(12,) array repeating an (abduction, hip, knee) triple for the four legs."""
        return np.tile(np.asarray(per_joint, dtype=np.float32), len(LEG_NAMES))
