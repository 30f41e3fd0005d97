"""Physics options reach the compiled MuJoCo model; bad options are clear errors."""

import mujoco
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
])
def test_bad_physics_options_are_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        scene.PhysicsConfig(**{field: value})
