"""Unitree Go1 constants (ROBOTS.md; MuJoCo Menagerie unitree_go1 and the Go1 URDF)."""

from cpgrl_jax.robots.spec import PassiveJoints, RobotSpec

GO1 = RobotSpec(
    name="go1",
    mjcf_file="go1/go1.xml",
    hip_offset=(0.1881, 0.04675),
    abduction_offset=0.08,
    thigh_length=0.213,
    calf_length=0.213,
    foot_radius=0.023,
    joint_lower=(-0.863, -0.686, -2.818),
    joint_upper=(0.863, 4.501, -0.888),
    torque_limit=(23.7, 23.7, 35.55),
    nominal_foot_height=0.30,
    total_mass=12.743,
    body_length=0.376,
    urdf_joints=PassiveJoints(damping=0.01, frictionloss=0.2),  # unitree_ros go1_description/urdf/go1.urdf
)
