"""Flat env integration: shapes, finiteness over random rollouts, reward bookkeeping, falls."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mujoco import mjx

from cpgrl_jax import rewards
from cpgrl_jax.envs.base import TerminationConfig
from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig

pytestmark = pytest.mark.slow

N = 16


def test_reset_and_step_shapes(flat_env):
    env, reset, step = flat_env
    state = reset(jax.random.split(jax.random.PRNGKey(0), N))
    assert state.obs.shape == (N, env.observation_size) == (N, 66)
    assert env.action_size == 8
    state = step(state, jnp.zeros((N, env.action_size)))
    assert state.reward.shape == state.done.shape == (N,)
    assert state.info["cpg"].r.shape == (N, 4)
    commands = np.asarray(state.info["command"])
    assert np.all((commands >= 0.5) & (commands <= 2.0)) and np.ptp(commands) > 0.1


def test_bad_reset_overrides_are_named(flat_env):
    env = flat_env[0]
    with pytest.raises(ValueError, match=r"reset override 'command' must have shape \(\), got \(2,\)"):
        env.reset(jax.random.PRNGKey(0), {"command": jnp.ones(2)})
    with pytest.raises(ValueError, match=r"unknown reset override 'speed'.*'command'"):
        env.reset(jax.random.PRNGKey(0), {"speed": 1.0})


def test_no_nan_over_200_random_steps(flat_env):
    env, reset, step = flat_env
    state = reset(jax.random.split(jax.random.PRNGKey(1), N))
    key = jax.random.PRNGKey(2)

    @jax.jit
    def rollout(state, key):
        def body(s, k):
            s = step(s, jax.random.uniform(k, (N, env.action_size), minval=-1.0, maxval=1.0))
            return s, (s.obs, s.reward, s.done, s.metrics["passive_power"], s.metrics["power"])
        return jax.lax.scan(body, state, jax.random.split(key, 200))

    state, (obs, rew, done, passive, motor) = rollout(state, key)
    assert np.all(np.isfinite(np.asarray(obs))) and np.all(np.isfinite(np.asarray(rew)))
    assert set(np.unique(np.asarray(done))) <= {0.0, 1.0}
    # The Go1 URDF's joints (friction 0.2 N m, damping 0.01) dissipate a little of what the motors put in.
    passive, motor = np.asarray(passive), np.asarray(motor)
    assert np.all(passive >= 0.0) and passive.mean() > 0.0 and passive.mean() < motor.mean()


def test_reward_is_the_sum_of_reported_terms(flat_env):
    env, reset, step = flat_env
    state = step(reset(jax.random.split(jax.random.PRNGKey(3), N)), jnp.zeros((N, env.action_size)))
    terms = sum(v for k, v in state.metrics.items() if k.startswith("reward/"))
    np.testing.assert_allclose(state.reward, terms, rtol=1e-5, atol=1e-7)
    w = rewards.FlatRewardWeights()
    v = state.metrics["forward_speed"]
    np.testing.assert_allclose(state.metrics["reward/velocity"],
                               w.velocity * np.exp(-np.square(state.info["command"] - v) / 0.25), rtol=1e-4)
    np.testing.assert_allclose(state.metrics["reward/power"], w.power * state.metrics["power"], rtol=1e-5)


def test_standing_robot_has_four_feet_in_contact_and_carries_its_weight(flat_env):
    env, reset, step = flat_env
    state = reset(jax.random.split(jax.random.PRNGKey(4), N))
    stand = -jnp.ones((N, env.action_size))  # mu = mu_low (zero stride), omega = 0
    for _ in range(100):  # 1 s: the drop from the reset height has settled (0.5-0.8 s with the URDF's joints)
        state = step(state, stand)
    data = jax.tree.map(lambda x: x[0], state.pipeline_state)
    from cpgrl_jax.envs.base import foot_forces
    forces = foot_forces(data, env.index)
    assert bool(jnp.all(env.foot_contact(data)))
    assert float(jnp.sum(forces)) == pytest.approx(env.mass * 9.81, rel=0.1)


def test_a_tipped_over_robot_falls_and_nan_state_terminates(flat_env):
    env, _, step = flat_env
    state = jax.jit(env.reset)(jax.random.PRNGKey(5))
    data = state.pipeline_state
    i = env.index.root_qpos
    tipped = data.replace(qpos=data.qpos.at[i + 3:i + 7].set(jnp.array([np.cos(0.6), np.sin(0.6), 0.0, 0.0])))
    batched = jax.tree.map(lambda x: jnp.stack([x, x]), state.replace(pipeline_state=tipped))
    out = step(batched, jnp.zeros((2, env.action_size)))
    assert np.all(np.asarray(out.done) == 1.0) and np.all(np.asarray(out.metrics["fall/tilt"]) == 1.0)
    broken = data.replace(qvel=data.qvel.at[0].set(jnp.nan))
    batched = jax.tree.map(lambda x: jnp.stack([x, x]), state.replace(pipeline_state=broken))
    out = step(batched, jnp.zeros((2, env.action_size)))
    assert np.all(np.asarray(out.done) == 1.0)
    assert np.all(np.isfinite(np.asarray(out.obs))) and np.all(np.isfinite(np.asarray(out.reward)))
    # A non-finite ending is a fall of its own cause, not a fall-free episode (docs/RELIABILITY.md).
    assert np.all(np.asarray(out.metrics["fall"]) == 1.0) and np.all(np.asarray(out.metrics["fall/non_finite"]) == 1.0)
    assert all(np.all(np.asarray(out.metrics[k]) == 0.0) for k in ("fall/low_base", "fall/tilt", "fall/trunk_contact"))


def test_an_infinite_action_stays_out_of_the_observation(flat_env):
    env, reset, step = flat_env
    state = reset(jax.random.split(jax.random.PRNGKey(6), 2))
    action = jnp.zeros((2, env.action_size)).at[0, 0].set(jnp.inf).at[1, 1].set(-jnp.inf)
    out = step(state, action)
    assert np.all(np.isfinite(np.asarray(out.obs))) and np.all(np.asarray(out.metrics["fall/non_finite"]) == 0.0)
    np.testing.assert_array_equal(np.asarray(out.info["last_action"])[:, :2], [[100.0, 0.0], [0.0, -100.0]])
    raw = step(state, jnp.full((2, env.action_size), 3.5))  # a Gaussian sample beyond [-1, 1] is observed as sent
    np.testing.assert_array_equal(np.asarray(raw.info["last_action"]), 3.5)


def test_config_validation():
    with pytest.raises(ValueError, match="unknown robot"):
        FlatEnvConfig(robot="anymal")
    with pytest.raises(ValueError, match="command_range"):
        FlatEnvConfig(command_range=(2.0, 1.0))
    with pytest.raises(ValueError, match="contact_force_threshold must be >= 0 N, got -5"):
        FlatEnvConfig(contact_force_threshold=-5.0)
    with pytest.raises(ValueError, match="cpg.dt"):
        cfg = FlatEnvConfig()
        dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, timestep=0.002))
    with pytest.raises(ValueError, match="trunk_contact"):
        TerminationConfig(trunk_contact="sometimes")
    assert TerminationConfig(trunk_contact=True).trunk_contact == "mjx"  # configs saved before the modes
    assert TerminationConfig(trunk_contact=False).trunk_contact == "off"


def test_config_round_trips_through_its_dict_form():
    from cpgrl_jax.cpg import CPGParams  # pylint: disable=import-outside-toplevel

    cfg = FlatEnvConfig(robot="a1", cpg=CPGParams(gait="walk", coupling_strength=5.0), command_range=(0.3, 1.0))
    data = dataclasses.asdict(cfg)
    assert FlatEnvConfig.from_dict(data) == cfg
    # JSON form (lists for tuples) and unknown keys from other versions load too.
    data["command_range"] = [0.3, 1.0]
    assert FlatEnvConfig.from_dict({**data, "no_such_field": 1}) == cfg
    with pytest.raises(ValueError, match="command_range"):
        FlatEnvConfig.from_dict({**data, "command_range": [1.0, 0.3]})


def test_trunk_contact_from_the_terrain_matches_mjx_contacts(flat_env):
    """The default test (trunk box corners vs the plane, no trunk pairs) agrees with MJX's own trunk contacts."""
    env, _, _ = flat_env
    assert env.config.termination.trunk_contact == "terrain" and env.index.trunk_contacts.size == 0
    assert env.mj_model.npair == 4  # the feet only
    mjx_env = FlatEnv(dataclasses.replace(env.config, termination=TerminationConfig(trunk_contact="mjx")))
    assert mjx_env.mj_model.npair == 5 and mjx_env.index.trunk_contacts.size > 0
    state = jax.jit(env.reset)(jax.random.PRNGKey(6))
    i = env.index.root_qpos
    half_height = float(env.mj_model.geom_size[env.index.trunk_geom][2])
    # Base heights (m) and pitches (rad): trunk clear of the plane, sunk 1 cm, standing, pitched clear, pitched in.
    poses = [(half_height + 0.02, 0.0), (half_height - 0.01, 0.0), (0.25, 0.0), (0.12, 0.3), (0.03, 0.3)]
    seen = []
    for z, pitch in poses:
        qpos = state.pipeline_state.qpos.at[i + 2].set(z).at[i + 3:i + 7].set(
            jnp.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0]))
        ours, theirs = (float(jax.jit(e._fall_metrics)(jax.jit(mjx.forward)(e.mjx_model, state.pipeline_state.replace(
            qpos=qpos)), state.info)["fall/trunk_contact"]) for e in (env, mjx_env))
        assert ours == theirs, (z, pitch, ours, theirs)
        seen.append(ours)
    assert seen[0] == 0.0 and seen[1] == 1.0 and set(seen) == {0.0, 1.0}
