"""Lateral push test: push window arithmetic, the force inside the physics, drift and the sweep."""

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State
from flax import struct

from cpgrl_jax.analysis import push

START, DURATION_S, FORCE, STEPS = 10, 0.3, 100.0, 60


# ----- pure functions -------------------------------------------------------------------------------
def test_push_force_is_on_exactly_inside_the_window():
    steps = jnp.arange(12)
    force = push.push_force(steps, 3, 4, jnp.array([0.0, 5.0, 0.0]))
    on = np.asarray(force[:, 1]) != 0
    np.testing.assert_array_equal(np.flatnonzero(on), [3, 4, 5, 6])
    np.testing.assert_array_equal(force[on], np.tile([0.0, 5.0, 0.0], (4, 1)))


def test_lateral_force_points_along_plus_or_minus_y():
    np.testing.assert_allclose(push.lateral_force([10.0, 20.0], [1.0, -1.0]), [[0, 10, 0], [0, -20, 0]])


def test_max_survived_force_is_the_largest_level_reaching_the_threshold():
    forces = (0.0, 10.0, 20.0, 30.0)
    rates = np.array([[1.0, 0.8, 0.4, 0.6], [1.0, 0.5, 0.49, 0.0], [0.2, 0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(push.max_survived_force(forces, rates, 0.5), [30.0, 10.0, np.nan])
    with pytest.raises(ValueError, match="last axis"):
        push.max_survived_force(forces, rates[:, :3])


def test_grid_bracket_spans_the_largest_level_survived_and_the_next():
    forces = (0.0, 10.0, 20.0, 30.0)
    rates = np.array([[1.0, 0.8, 0.4, 0.0], [1.0, 1.0, 1.0, 0.9], [0.2, 0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(push.grid_bracket(forces, rates, 0.5),
                                  [[10.0, 20.0], [30.0, np.inf], [np.nan, np.nan]])


def test_bisection_finds_a_threshold_force_to_the_resolution():
    true = np.array([37.3, 3.0, 80.0, np.nan])  # a robot survives every force below its threshold (N)
    cfg = push.PushTestConfig(forces=(0.0, 20.0, 40.0, 60.0), resolution=2.5)
    assert cfg.refinement_rounds() == 3  # 20 -> 10 -> 5 -> 2.5 N
    rate_at = lambda f: np.where(np.isnan(true), 0.0, (f < true).astype(float))  # noqa: E731
    grid_rates = np.stack([rate_at(np.full(4, f)) for f in cfg.forces], axis=-1)
    bracket = push.grid_bracket(cfg.forces, grid_rates)
    calls = []
    bracket, tried, rates = push.bisect_brackets(bracket, lambda f: calls.append(f) or rate_at(f),
                                                 cfg.refinement_rounds())
    assert len(calls) == 3 and tried.shape == rates.shape == (3, 4)
    np.testing.assert_allclose(bracket[:2], [[35.0, 37.5], [2.5, 5.0]])
    assert (bracket[:2, 0] < true[:2]).all() and (bracket[:2, 1] >= true[:2]).all()
    assert np.ptp(bracket[:2], axis=-1).max() <= cfg.resolution
    np.testing.assert_array_equal(bracket[2], [60.0, np.inf])  # survives the strongest level: a lower bound
    assert np.isnan(bracket[3]).all() and np.isnan(tried[:, 2:]).all()
    assert push.PushTestConfig(forces=(0.0, 20.0), resolution=None).refinement_rounds() == 0
    assert push.PushTestConfig(forces=(0.0, 2.0, 4.0), resolution=2.5).refinement_rounds() == 0


def test_sampled_pushes_stay_in_the_start_range_and_go_both_ways():
    cfg = push.PushTestConfig(seconds=7.0, duration_s=0.7, earliest_start_s=1.0, recovery_s=1.0)
    start, direction = push.sample_pushes(jax.random.PRNGKey(0), 2000, cfg, 0.01)
    assert cfg.start_range(0.01) == (100, 530)
    assert int(start.min()) >= 100 and int(start.max()) <= 530
    assert set(np.unique(np.asarray(direction))) == {-1.0, 1.0}
    assert 0.4 < float(np.mean(np.asarray(direction) > 0)) < 0.6


@pytest.mark.parametrize("kwargs, match", [
    ({"forces": (10.0, 5.0)}, "increasing"), ({"forces": ()}, "non-empty"), ({"trials": 0}, "trials"),
    ({"seconds": 1.0}, "cover"), ({"survival_threshold": 0.0}, "survival_threshold"),
    ({"resolution": 0.0}, "resolution"), ({"resolution": float("nan")}, "finite"),
])
def test_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        push.PushTestConfig(**kwargs)


# ----- the wrapper, on a fake env (no MJX compile) ------------------------------------------------
@struct.dataclass
class FakeData:
    """Stand-in for mjx.Data: three bodies, body 1 a point mass moved by its external force."""

    xfrc_applied: jax.Array
    qpos: jax.Array


class FakeEnv(Env):
    dt = 0.01
    index = types.SimpleNamespace(trunk_body=1)

    def reset(self, rng, overrides=None):
        assert not overrides, "the push entries must not reach the wrapped env"
        data = FakeData(xfrc_applied=jnp.zeros((3, 6)), qpos=jnp.zeros(3))
        zero = jnp.zeros(())
        return State(pipeline_state=data, obs=jnp.zeros(1), reward=zero, done=zero, metrics={}, info={"n": 0})

    def step(self, state, action):
        data = state.pipeline_state
        data = data.replace(qpos=data.qpos + self.dt * data.xfrc_applied[1, :3])
        return state.replace(pipeline_state=data, info={**state.info, "n": state.info["n"] + 1})

    observation_size = 1
    action_size = 1
    backend = "jax"


def _fake_run(force, steps=STEPS):
    wrapped = push.PushWrapper(FakeEnv(), duration_s=DURATION_S)
    state = wrapped.reset(jax.random.PRNGKey(0), {push.PUSH_START: START, push.PUSH_FORCE: force})

    def body(state, _):
        state = wrapped.step(state, jnp.zeros(1))
        return state, state.pipeline_state.xfrc_applied

    state, xfrc = jax.jit(lambda s: jax.lax.scan(body, s, None, length=steps))(state)
    return wrapped, state, np.asarray(xfrc)


@pytest.mark.parametrize("sign", [1.0, 0.0, -1.0])
def test_wrapper_pushes_the_trunk_along_y_exactly_during_the_window(sign):
    wrapped, state, xfrc = _fake_run(jnp.array([0.0, sign * FORCE, 0.0]))
    assert wrapped.duration_steps == 30 and wrapped.body == 1
    window = (np.arange(STEPS) >= START) & (np.arange(STEPS) < START + wrapped.duration_steps)
    expected = np.zeros((STEPS, 6))
    expected[window, 1] = sign * FORCE
    np.testing.assert_allclose(xfrc[:, 1], expected)
    assert not np.delete(xfrc, 1, axis=1).any(), "only the trunk is pushed"
    assert int(state.info[push.PUSH_STEP]) == STEPS and int(state.info["n"]) == STEPS
    np.testing.assert_allclose(state.pipeline_state.qpos, [0.0, sign * FORCE * 30 * FakeEnv.dt, 0.0], atol=1e-5)


def test_wrapper_defaults_to_no_push():
    _, _, xfrc = _fake_run(jnp.zeros(3))
    wrapped = push.PushWrapper(FakeEnv())
    state = wrapped.reset(jax.random.PRNGKey(0))
    assert not xfrc.any() and not np.asarray(state.info[push.PUSH_FORCE]).any()


def test_apply_body_force_sets_one_body_wrench():
    data = FakeData(xfrc_applied=jnp.ones((3, 6)), qpos=jnp.zeros(3))
    out = np.asarray(push.apply_body_force(data, 2, jnp.array([1.0, 2.0, 3.0])).xfrc_applied)
    np.testing.assert_array_equal(out[2], [1, 2, 3, 0, 0, 0])
    np.testing.assert_array_equal(out[:2], np.ones((2, 6)))


# ----- in MJX: pushed runs and a sweep share one compiled rollout ------------------------------------
# The sizes are flat_gait_transition's --quick ones (2 s runs, chunks of 8, the tiny policy, trot). The env has the
# MJCF's damped joints: with the URDF's (the default) the untrained policy does not stay up for 2 s unpushed.
SECONDS, PUSH_AT, CHUNK = 2.0, 50, 8
MJX_FORCE = 20.0  # N, for 0.7 s: a clear drift; stronger pushes roll the untrained policy over


@pytest.fixture(scope="module")
def damped_env():
    from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig
    from cpgrl_jax.envs.scene import PhysicsConfig

    return FlatEnv(FlatEnvConfig(physics=PhysicsConfig(passive_joints="mjcf")))


@pytest.fixture(scope="module")
def tiny_policy(tiny_policy_path):
    from cpgrl_jax.training import load_policy

    return load_policy(tiny_policy_path)[0]


@pytest.fixture(scope="module")
def drift(damped_env, tiny_policy):
    """Runs from one reset key, pushed +y, unpushed and pushed -y with MJX_FORCE for 0.7 s."""
    env = damped_env
    keys = jnp.tile(jax.random.PRNGKey(3)[None], (3, 1))
    forces = jnp.array([[0.0, MJX_FORCE, 0.0], [0.0, 0.0, 0.0], [0.0, -MJX_FORCE, 0.0]])
    traj = push.push_rollout(env, tiny_policy, keys, jnp.full(3, 0.5), PUSH_AT, forces, int(SECONDS / env.dt),
                             duration_s=0.7, chunk_size=CHUNK)
    return np.asarray(traj.base_pos), np.asarray(traj.alive)


@pytest.mark.slow
def test_pushed_robot_drifts_the_way_the_force_points(drift):
    base, alive = drift
    assert base.shape == (200, 3, 3) and alive[:, 1].all()
    np.testing.assert_allclose(base[:PUSH_AT, 0], base[:PUSH_AT, 1], atol=1e-6)  # identical before the push
    np.testing.assert_allclose(base[:PUSH_AT, 2], base[:PUSH_AT, 1], atol=1e-6)
    y_plus, y_none, y_minus = base[-1, :, 1] - base[PUSH_AT, :, 1]
    assert y_plus > y_none + 0.1 and y_minus < y_none - 0.1, (y_plus, y_none, y_minus)


@pytest.mark.slow
def test_sweep_survives_no_push_and_falls_to_a_huge_one(damped_env, tiny_policy, drift):
    env = damped_env
    # 12 runs in 2 chunks (exercises the padding), then one bisection round of 6 runs at 200 N
    cfg = push.PushTestConfig(forces=(0.0, 400.0), trials=6, seconds=SECONDS, earliest_start_s=0.5, recovery_s=0.5,
                              resolution=200.0, chunk_size=CHUNK)
    result = push.push_sweep(env, tiny_policy, (0.5,), cfg, jax.random.PRNGKey(0))
    assert result.survived.shape == (1, 2, 6) and result.start_s.shape == (1, 6)
    assert result.survived[0, 0].all() and not result.survived[0, 1].any()
    np.testing.assert_array_equal(result.survival_rate, [[1.0, 0.0]])
    np.testing.assert_array_equal(result.refined_forces, [[200.0]])
    survived_200 = result.refined_rate[0, 0] >= 0.5
    np.testing.assert_array_equal(result.max_force_bracket, [[200.0, 400.0] if survived_200 else [0.0, 200.0]])
    assert result.max_force[0] == result.max_force_bracket[0, 0]
    assert ((result.start_s >= 0.5 - 1e-6) & (result.start_s <= 0.8 + 1e-6)).all()  # [0.5, 2 - 0.7 - 0.5] s
    assert (result.lateral_drift[0, 1] > 1.0).all(), "400 N throws the robot the way it pushes"
    rows = push.survival_rows(result)
    assert [(r["stage"], r["force"]) for r in rows] == [("grid", 0.0), ("grid", 400.0), ("bisection", 200.0)]
