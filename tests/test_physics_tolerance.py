"""The fast solver settings stay close to a high-iteration reference over a short rollout."""

import numpy as np
import pytest

from benchmarks.physics_step import base_positions, make_env
from cpgrl_jax.envs.scene import PhysicsConfig

pytestmark = pytest.mark.slow

STEPS = 50  # policy steps = 0.5 s of trotting in place-to-forward with the mid-range action


def _base_trajectory(physics: PhysicsConfig) -> np.ndarray:
    return base_positions(make_env(physics), STEPS)


@pytest.mark.parametrize("passive_joints, xy_tol", [("urdf", 0.06), ("mjcf", 0.02)])
def test_default_solver_settings_match_reference(passive_joints, xy_tol):
    fast = _base_trajectory(PhysicsConfig(passive_joints=passive_joints))
    reference = _base_trajectory(PhysicsConfig(passive_joints=passive_joints, iterations=30, ls_iterations=30))
    assert np.all(np.isfinite(fast))
    # Base position after 0.5 s of trotting, against 30 solver iterations (2-core CPU, 2026-12-23): with the MJCF's
    # damped joints within 0.84 cm (xy) and 0.23 cm (z); with the URDF's undamped ones (the default) 5.08 cm and
    # 0.61 cm: one Newton iteration tracks the damped legs better.
    np.testing.assert_allclose(fast[:, :2], reference[:, :2], atol=xy_tol)
    np.testing.assert_allclose(fast[:, 2], reference[:, 2], atol=0.01)
