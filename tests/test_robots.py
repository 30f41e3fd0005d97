"""Robot models: masses, limits, registry, and our FK against MuJoCo's kinematics."""

import mujoco
import numpy as np
import pytest

from cpgrl_jax.kinematics import leg_fk
from cpgrl_jax.robots import ROBOTS, get_robot
from cpgrl_jax.robots.spec import LEG_NAMES, foot_geom_name, joint_names


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_model_matches_spec(name):
    robot = get_robot(name)
    model = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    assert np.sum(model.body_mass) == pytest.approx(robot.total_mass, abs=0.01)
    for i, joint in enumerate(joint_names()):
        kind = i % 3
        rng = model.jnt_range[model.joint(joint).id]
        np.testing.assert_allclose(rng, (robot.joint_lower[kind], robot.joint_upper[kind]), atol=1e-6)
        np.testing.assert_allclose(model.actuator_ctrlrange[i], (-robot.torque_limit[kind], robot.torque_limit[kind]))
    for leg in LEG_NAMES:
        assert model.geom(foot_geom_name(leg)).size[0] == pytest.approx(robot.foot_radius)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_fk_matches_mujoco(name):
    """Our analytic FK equals MuJoCo's foot positions relative to the hip bodies, for random poses."""
    robot = get_robot(name)
    model = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in joint_names()])
    for _ in range(5):
        q = rng.uniform(np.tile(robot.joint_lower, 4) * 0.5, np.tile(robot.joint_upper, 4) * 0.5)
        data.qpos[:] = model.qpos0
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        ours = np.asarray(leg_fk(q.reshape(4, 3).astype(np.float32), robot))
        for i, leg in enumerate(LEG_NAMES):
            foot = data.geom_xpos[model.geom(foot_geom_name(leg)).id]
            hip = data.xpos[model.body(f"{leg}_hip").id]
            np.testing.assert_allclose(ours[i], foot - hip, atol=1e-5)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_standing_pose_puts_feet_under_hips(name):
    robot = get_robot(name)
    q = np.tile(robot.standing_joints, (4, 1)).astype(np.float32)
    feet = np.asarray(leg_fk(q, robot))
    np.testing.assert_allclose(feet[:, 0], 0.0, atol=1e-6)
    depth = -feet[:, 2] + robot.foot_radius
    np.testing.assert_allclose(depth, robot.standing_height, atol=0.03)


def test_unknown_robot_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown robot 'spot'"):
        get_robot("spot")
