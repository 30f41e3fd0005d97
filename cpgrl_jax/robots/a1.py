"""Unitree A1 constants (ROBOTS.md; MuJoCo Menagerie unitree_a1 and the A1 URDF)."""

from cpgrl_jax.robots.spec import PassiveJoints, RobotSpec

A1 = RobotSpec(
    name="a1",
    mjcf_file="a1/a1.xml",
    hip_offset=(0.183, 0.047),
    abduction_offset=0.08505,
    thigh_length=0.2,
    calf_length=0.2,
    foot_radius=0.02,
    joint_lower=(-0.802851, -1.0472, -2.69653),
    joint_upper=(0.802851, 4.18879, -0.916298),
    torque_limit=(33.5, 33.5, 33.5),
    nominal_foot_height=0.27,
    total_mass=12.453,
    body_length=0.36,
    # unitree_ros a1_description (xacro/const.xacro) and the authors' legged_gym a1.urdf: damping 0, friction 0
    urdf_joints=PassiveJoints(),
)
