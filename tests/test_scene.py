"""Physics options reach the compiled MuJoCo model; bad options are clear errors."""

import dataclasses

import mujoco
import numpy as np
import pytest

from cpgrl_jax.envs import scene
from cpgrl_jax.robots import get_robot


def test_default_physics_options_in_the_model():
    model = scene.flat_scene(get_robot("go1"), scene.PhysicsConfig())
    assert model.opt.timestep == 0.001
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert (model.opt.iterations, model.opt.ls_iterations) == (1, 5)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.opt.jacobian == mujoco.mjtJacobian.mjJAC_AUTO
    assert model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL


def test_alternative_physics_options_in_the_model():
    physics = scene.PhysicsConfig(timestep=0.002, substeps=5, solver="cg", iterations=3, ls_iterations=2,
                                  integrator="implicitfast", jacobian="sparse")
    model = scene.flat_scene(get_robot("a1"), physics)
    assert model.opt.timestep == 0.002 and physics.control_dt == pytest.approx(0.01)
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_CG
    assert (model.opt.iterations, model.opt.ls_iterations) == (3, 2)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE


@pytest.mark.parametrize("field, value, message", [
    ("solver", "pgs", "solver"), ("integrator", "rk4", "integrator"), ("jacobian", "banded", "jacobian"),
    ("timestep", 0.0, "timestep"), ("substeps", 0, "substeps"), ("iterations", 0, "iterations"),
    ("impl", "warp", "impl"),
])
def test_bad_physics_options_are_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        scene.PhysicsConfig(**{field: value})


def _pair_names(model):
    return {model.pair(i).name for i in range(model.npair)}


def test_only_the_feet_collide_unless_the_trunk_asks_for_pairs():
    robot, physics = get_robot("go1"), scene.PhysicsConfig()
    assert _pair_names(scene.flat_scene(robot, physics)) == {f"{leg}_floor" for leg in ("FL", "FR", "HL", "HR")}
    assert "trunk_floor" in _pair_names(scene.flat_scene(robot, physics, trunk_pairs=True))
    per_body = scene.gap_scene(robot, physics, num_boxes=2)
    assert per_body.npair == 8 and not any(n.startswith("trunk") for n in _pair_names(per_body))
    assert scene.gap_scene(robot, physics, num_boxes=2, trunk_pairs=True).npair == 10
    assert scene.gap_scene(robot, physics, num_boxes=5, per_body=False).npair == 20
    assert scene.gap_scene(robot, physics, num_boxes=5, per_body=False, trunk_pairs=True).npair == 25
    assert scene.platform_geom_names(2, per_body=True) == tuple(
        f"platform_{leg}_{i}" for leg in ("FL", "FR", "HL", "HR") for i in range(2))


# ----- passive joint terms ------------------------------------------------------------------------
@pytest.mark.parametrize("robot, urdf", [("go1", (0.01, 0.2, 0.0)), ("a1", (0.0, 0.0, 0.0))])
def test_leg_joints_get_the_urdfs_passive_terms_by_default_and_the_mjcfs_on_request(robot, urdf):
    legs = slice(6, 18)  # after the free joint's 6 dofs
    terms = lambda m: (m.dof_damping[legs], m.dof_frictionloss[legs], m.dof_armature[legs])  # noqa: E731
    for value, expected in zip(terms(scene.flat_scene(get_robot(robot), scene.PhysicsConfig())), urdf):
        np.testing.assert_array_equal(value, np.full(12, expected, np.float64))
    damping, friction, armature = terms(scene.flat_scene(get_robot(robot), scene.PhysicsConfig(passive_joints="mjcf")))
    np.testing.assert_array_equal(damping, np.tile([1.0, 2.0, 2.0], 4))  # the MJCF: abduction 1, hip and knee 2
    assert np.all(friction == 0.2) and np.all(armature == 0.01)
    mixed = scene.flat_scene(get_robot(robot), scene.PhysicsConfig(passive_joints="mjcf", joint_damping=0.5))
    assert np.all(mixed.dof_damping[legs] == 0.5) and np.all(mixed.dof_frictionloss[legs] == 0.2)
    assert np.all(scene.flat_scene(get_robot(robot), scene.PhysicsConfig()).dof_damping[:6] == 0.0)  # free joint
    with pytest.raises(ValueError, match="passive_joints"):
        scene.PhysicsConfig(passive_joints="sdf")


def test_configs_saved_before_passive_joints_existed_load_with_the_mjcfs():
    from cpgrl_jax.envs.flat import FlatEnvConfig

    saved = dataclasses.asdict(FlatEnvConfig())
    del saved["physics"]["passive_joints"]
    assert FlatEnvConfig.from_dict(saved).physics.passive_joints == "mjcf"
    assert FlatEnvConfig.from_dict(dataclasses.asdict(FlatEnvConfig())).physics.passive_joints == "urdf"
