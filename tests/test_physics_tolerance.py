"""The fast solver settings stay close to a high-iteration reference over a short rollout."""

import numpy as np
import pytest

from benchmarks.physics_step import base_positions, make_env
from cpgrl_jax.envs.scene import PhysicsConfig

pytestmark = pytest.mark.slow

STEPS = 50  # policy steps = 0.5 s of trotting in place-to-forward with the mid-range action


def _base_trajectory(physics: PhysicsConfig) -> np.ndarray:
    return base_positions(make_env(physics), STEPS)


def test_default_solver_settings_match_reference():
    fast = _base_trajectory(PhysicsConfig())
    reference = _base_trajectory(PhysicsConfig(iterations=30, ls_iterations=30))
    assert np.all(np.isfinite(fast))
    # Base position within 2 cm of the reference after 0.5 s of trotting; height within 1 cm.
    np.testing.assert_allclose(fast[:, :2], reference[:, :2], atol=0.02)
    np.testing.assert_allclose(fast[:, 2], reference[:, 2], atol=0.01)
