"""The authors' setup (cpgrl_jax.setups): each switch against the authors' code's arithmetic, the published policy
behind our interface, the fixed-std network, and the train_gap flags."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax import rewards, setups
from cpgrl_jax.cpg import oscillator, pattern
from cpgrl_jax.envs import randomize, scene
from cpgrl_jax.envs.base import TerminationConfig
from cpgrl_jax.envs.gap import GapEnvConfig
from cpgrl_jax.observations import AUTHORS_LAYOUT, AUTHORS_OBS_SIZE, authors_observation
from cpgrl_jax.robots import get_robot
from cpgrl_jax.terrain import gaps, heightmap
from cpgrl_jax.training import mlp_policy, presets


# ----- action mapping, pattern, CPG reset ---------------------------------------------------------------------
def test_authors_action_mapping():
    ranges = pattern.authors_gap_ranges()
    raw = jnp.array([0.0, 4.0, -4.0, 2.0, 0.0, 8.0, -8.0, 1.0, 0.0, 4.0, -4.0, 2.0])
    mu, omega, x_off = pattern.split_action(raw, ranges)
    # x 0.25, clip to [-1, 1], mu = lerp to [1, 16], r -> sqrt(mu)
    np.testing.assert_allclose(mu, np.sqrt([8.5, 16.0, 1.0, 1.0 + 0.75 * 15.0]), rtol=1e-6)
    np.testing.assert_allclose(omega, [17.5, 40.0, -5.0, -5.0 + 0.625 * 45.0], rtol=1e-6)
    np.testing.assert_allclose(x_off, [0.0, 0.07, -0.07, 0.035], atol=1e-7)
    np.testing.assert_allclose(pattern.applied_action(raw, ranges)[:4], [0.0, 1.0, -1.0, 0.5])
    with pytest.raises(ValueError, match="mu_map"):
        pattern.ActionRanges(mu_map="cube")
    with pytest.raises(ValueError, match="action_scale"):
        pattern.ActionRanges(action_scale=float("nan"))


def test_authors_pattern_and_ik_links():
    robot = get_robot("a1")
    params = pattern.authors_gap_pattern()
    controller = params.controller_robot(robot)
    assert (controller.abduction_offset, controller.thigh_length, controller.calf_length) == (0.0838, 0.213, 0.213)
    assert params.controller_robot(robot) is not robot and pattern.PatternParams().controller_robot(robot) is robot
    theta = jnp.array([0.0, np.pi / 2, np.pi, 0.0])
    r = jnp.array([4.0, 4.0, 7.0, 0.05])  # the last two outside [1, 4]: clipped to 4 and 1
    feet = pattern.foot_targets(r, theta, jnp.zeros(4), controller, params, (1.0, 4.0))
    # their CPG.py: x = -0.03 (clip(r, 1, 4) - 1) / 3 cos(theta) - x_off; z = -0.30 + 0.07 sin in swing
    np.testing.assert_allclose(feet[:, 0], [-0.03, 0.0, 0.03, 0.0], atol=1e-7)
    np.testing.assert_allclose(feet[:, 2], [-0.30, -0.23, -0.30, -0.30], atol=1e-6)
    np.testing.assert_allclose(feet[:, 1], np.array([1, -1, 1, -1]) * 0.0838, atol=1e-7)
    with pytest.raises(ValueError, match="ik_links"):
        pattern.PatternParams(ik_links=(0.1, -0.2, 0.2))


def test_trot_reset_phases():
    params = oscillator.CPGParams(gait="none", initial_phases=oscillator.AUTHORS_TROT_PHASES)
    state = oscillator.initial_state(jax.random.PRNGKey(3), params)
    np.testing.assert_allclose(state.theta, [np.pi, 0.0, 0.0, np.pi], atol=1e-6)
    assert np.all((state.r >= 0) & (state.r <= 0.1))
    random = oscillator.initial_state(jax.random.PRNGKey(3), oscillator.CPGParams(gait="none"))
    assert not np.allclose(random.theta, state.theta)
    with pytest.raises(ValueError, match="initial_phases"):
        oscillator.CPGParams(initial_phases=(0.0, 1.0))
    with pytest.raises(ValueError, match="coupling strength"):
        oscillator.CPGParams(coupling_strength=float("nan"))


# ----- reward, course, randomisation, termination -------------------------------------------------------------
def _measures(**kw):
    base = dict(dx=jnp.array(0.0), d_max=jnp.array(0.012), foot_forces=jnp.zeros(4), power=jnp.array(0.0),
                rpy=jnp.zeros(3), gravity_in_base=jnp.array([0.0, 0.0, -1.0]), lin_vel_base=jnp.zeros(3),
                command=jnp.array(1.1), action=jnp.zeros(12), previous_action=jnp.zeros(12))
    base.update(kw)
    return rewards.GapStepMeasures(**base)


def test_authors_reward_by_hand():
    w = rewards.authors_gap_reward_weights()
    assert (w.progress, w.progress_cap_speed, w.only_positive) == (pytest.approx(8.00723), 1.2, False)
    g = jnp.array([0.1, -0.2, -0.9746794])  # a tilted unit gravity vector
    m = _measures(dx=jnp.array(0.02), foot_forces=jnp.array([200.0, 0.0, 250.0, 100.0]), power=jnp.array(300.0),
                  gravity_in_base=g, lin_vel_base=jnp.array([1.0, 0.3, 0.0]))
    terms = rewards.gap_reward_terms(w, m)
    # quadruped.py: clipped - 0.13 (dx - clipped), x 800.723 dt
    assert float(terms["reward/progress"]) == pytest.approx(8.00723 * (0.012 - 0.13 * 0.008), rel=1e-5)
    assert float(terms["reward/force"]) == pytest.approx(-1e-4 * (20.0 + 70.0), rel=1e-5)
    assert float(terms["reward/power"]) == pytest.approx(-1e-5 * 300.0, rel=1e-5)
    assert float(terms["reward/orientation"]) == pytest.approx(-0.2 * (0.01 + 0.04), rel=1e-5)
    assert float(terms["reward/gravity_z"]) == pytest.approx(-0.30003 * (1.0 - 0.9746794) ** 2, rel=1e-4)
    assert float(terms["reward/velocity"]) == pytest.approx(1e-4 * math.exp(-(0.01 + 0.09) / 0.25), rel=1e-5)
    back = rewards.gap_reward_terms(w, _measures(dx=jnp.array(-0.05)))
    total = float(rewards.gap_reward(w, back))
    assert total == pytest.approx(8.00723 * -0.05, rel=1e-5)  # negative totals are not clipped
    table = rewards.gap_reward_terms(rewards.gap_reward_weights(), m)
    assert set(table) == {"reward/progress", "reward/force", "reward/power", "reward/orientation"}
    with pytest.raises(ValueError, match="gravity_z"):
        rewards.GapRewardWeights(gravity_z=0.1)
    with pytest.raises(ValueError, match="orientation_form"):
        rewards.GapRewardWeights(orientation_form="quaternion")


def test_authors_course_geometry():
    cfg = gaps.authors_course()
    layout = gaps.sample_layout(jax.random.PRNGKey(0), cfg)
    start = np.asarray(layout.gap_start)
    width = np.asarray(layout.gap_width)
    np.testing.assert_allclose(width[:12], [0.30, 0.30, 0.30, 0.40, 0.40, 0.40] * 2, atol=1e-6)
    landings = start[1:] - (start[:-1] + width[:-1])
    np.testing.assert_allclose(landings[:6], [0.10, 0.10, 0.10, 0.15, 0.15, 3.30], atol=1e-5)
    assert start[0] == pytest.approx(2.7872, abs=1e-5)
    np.testing.assert_allclose(start[6::6] - start[:-6:6], 6.0, atol=1e-4)  # one 6 m sub-terrain per group
    assert layout.num_gaps == 30
    same = gaps.sample_layout(jax.random.PRNGKey(1), cfg)
    np.testing.assert_array_equal(np.asarray(same.gap_start), start)  # fixed: the key is unused
    with pytest.raises(ValueError, match="curriculum"):
        GapEnvConfig(course=cfg)  # the curriculum is on by default
    with pytest.raises(ValueError, match="repeat_unit"):
        gaps.GapCourseConfig(repeat_unit=((0.3, -0.1),))


def test_randomization_draws_and_model():
    cfg = randomize.authors_randomization()
    draws = jax.vmap(lambda k: randomize.sample(k, cfg))(jax.random.split(jax.random.PRNGKey(0), 2000))
    f, m = np.asarray(draws["friction"]), np.asarray(draws["added_mass"])
    assert f.min() >= 0.6 - 1e-6 and f.max() <= 1.25 + 1e-6 and abs(f.mean() - 0.925) < 0.02  # (U(0.2, 1.5) + 1) / 2
    assert m.min() >= -1.0 and m.max() <= 6.0 and abs(m.mean() - 2.5) < 0.15
    assert randomize.sample(jax.random.PRNGKey(0), randomize.RandomizationConfig()) == {}
    robot_only = randomize.RandomizationConfig(friction_range=(0.5, 0.5), friction_combine="robot")
    assert float(randomize.sample(jax.random.PRNGKey(0), robot_only)["friction"]) == pytest.approx(0.5)
    from mujoco import mjx
    model = mjx.put_model(scene.flat_scene(get_robot("a1"), scene.PhysicsConfig()))
    trunk = 1
    out = randomize.apply(model, {"friction": jnp.float32(1.1), "added_mass": jnp.float32(4.713)}, trunk)
    np.testing.assert_allclose(np.asarray(out.pair_friction)[:, :2], 1.1)
    np.testing.assert_allclose(np.asarray(out.pair_friction)[:, 2:], np.asarray(model.pair_friction)[:, 2:])
    assert float(out.body_mass[trunk]) == pytest.approx(2 * float(model.body_mass[trunk]))
    np.testing.assert_allclose(np.asarray(out.body_inertia[trunk]), 2 * np.asarray(model.body_inertia[trunk]),
                               rtol=1e-6)
    with pytest.raises(ValueError, match="friction_combine"):
        randomize.RandomizationConfig(friction_combine="max")


def test_termination_and_physics_options():
    with pytest.raises(ValueError, match="height_reference"):
        TerminationConfig(height_reference="sea")
    with pytest.raises(ValueError, match="angle limits"):
        TerminationConfig(max_roll=4.0)
    model = scene.flat_scene(get_robot("a1"), scene.authors_physics())
    assert np.all(model.dof_damping == 0) and np.all(model.dof_frictionloss == 0) and np.all(model.dof_armature == 0)
    np.testing.assert_allclose(model.pair_solref[:, 0], 0.005)
    default = scene.flat_scene(get_robot("a1"), scene.PhysicsConfig())
    np.testing.assert_allclose(default.pair_solref[:, 0], 0.02)  # MuJoCo's default
    with pytest.raises(ValueError, match="contact_timeconst"):
        scene.PhysicsConfig(contact_timeconst=0.001)


# ----- observation ------------------------------------------------------------------------------------------
def test_authors_observation_by_hand():
    assert AUTHORS_OBS_SIZE == 128 and [n for n, _, _ in AUTHORS_LAYOUT][-1] == "heights"
    cpg = oscillator.CPGState(r=jnp.array([1.0, 2.5, 4.0, 0.0]), dr=jnp.array([30.0, 0.0, -30.0, 0.0]),
                              theta=jnp.array([0.0, np.pi, 1.5 * np.pi, np.pi / 2]),
                              dtheta=jnp.array([15.0, 45.0, -15.0, 0.0]))
    layout = gaps.fixed_layout([0.3], [], gaps.GapCourseConfig(num_gaps=1))  # gap (1.0, 1.3)
    base = jnp.array([0.6, 0.0, 0.3])
    heights = heightmap.heights_at(layout, base, jnp.array(0.0), heightmap.authors_grid_points())
    obs = np.asarray(authors_observation(
        lin_vel_base=jnp.array([1.0, 0.1, 0.0]), ang_vel_base=jnp.array([0.0, 0.0, 4.0]),
        gravity_in_base=jnp.array([0.0, 0.0, -1.0]), command=jnp.array(1.2), yaw=jnp.array(0.4),
        q=jnp.tile(jnp.array([0.0, 0.9, -1.8]), 4), dq=jnp.full(12, 10.0), previous_action=jnp.arange(12.0),
        contact=jnp.array([True, False, True, False]), cpg=cpg, mu_range=(1.0, 4.0), base_z=base[2],
        terrain_heights=heights))
    np.testing.assert_allclose(obs[0:3], [2.0, 0.2, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs[5], 1.0)
    np.testing.assert_allclose(obs[9:12], [2.4, 0.0, 0.25 * -0.2], atol=1e-6)  # heading hold: -0.5 yaw
    np.testing.assert_allclose(obs[12:15], [0.0, 0.9 - 0.785, -1.8 + 1.57], atol=1e-6)
    np.testing.assert_allclose(obs[24:36], 0.5)
    np.testing.assert_allclose(obs[36:48], np.arange(12.0))
    np.testing.assert_allclose(obs[48:52], [1, 0, 1, 0])
    np.testing.assert_allclose(obs[52:56], [-1.5, 0.0, 1.5, -2.5], atol=1e-6)
    np.testing.assert_allclose(obs[56:60], [-1.0, 0.0, 0.5, -0.5], atol=1e-6)
    np.testing.assert_allclose(obs[60:64], [1.0, 0.0, -1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs[64:68], [0.0, 1.0, -1.0, -0.5], atol=1e-6)
    grid = np.asarray(obs[68:]).reshape(12, 5)  # x-major; the gap (1.0, 1.3) lies 0.4-0.7 m ahead
    xs = 0.6 + np.asarray(heightmap.AUTHORS_GRID_X)
    expected = np.where((xs > 1.0) & (xs < 1.3), 5 * np.clip(0.3 - 0.5 + 0.7, -1, 1), 5 * (0.3 - 0.5))
    np.testing.assert_allclose(grid, np.repeat(expected[:, None], 5, axis=1), atol=1e-5)


# ----- the published policy -----------------------------------------------------------------------------------
def test_deeptransition_weights_and_check_value():
    params = mlp_policy.load_mlp(mlp_policy.DEEPTRANSITION_POLICY)
    assert [k.shape for k in params.kernels] == [(512, 128), (256, 512), (128, 256), (12, 128)]
    out = np.asarray(mlp_policy.mlp_apply(params, jnp.zeros(128)))
    np.testing.assert_allclose(out, [0.599, -0.875, 0.851, -0.061, -1.074, -0.326, -0.753, 0.572, -0.186, 0.181,
                                     1.251, 0.988], atol=6e-4)  # the anchor's check value


def test_deeptransition_leg_reordering(tmp_path):
    # A linear "network" copying selected inputs to outputs shows which of our values reach which of theirs.
    kernel = np.zeros((12, 128), np.float32)
    kernel[np.arange(12), 52 + np.arange(12)] = 1.0  # their outputs 0-11 <- their CPG blocks r, theta, dr (52-63)
    np.savez(tmp_path / "copy.npz", kernel_0=kernel, bias_0=np.zeros(12, np.float32))
    params = mlp_policy.load_mlp(tmp_path / "copy.npz")
    obs = jnp.zeros(128).at[52:64].set(jnp.arange(12.0))  # ours: r of FL, FR, HL, HR = 0, 1, 2, 3, ...
    action = np.asarray(mlp_policy._deeptransition_act(params, obs, None))  # pylint: disable=protected-access
    # their input is in their leg order FR, FL, RR, RL: [1, 0, 3, 2, ...]; their output back in ours: [0, 1, 2, 3, ...]
    np.testing.assert_allclose(action, np.arange(12.0))
    np.testing.assert_array_equal(mlp_policy._OBS_INDEX[36:40], [37, 36, 39, 38])  # previous mu actions
    np.testing.assert_array_equal(mlp_policy._OBS_INDEX[:36], np.arange(36))  # base, commands, joints: unchanged
    np.savez(tmp_path / "small.npz", kernel_0=kernel[:, :64], bias_0=np.zeros(12, np.float32))
    with pytest.raises(ValueError, match="128 observations"):
        mlp_policy.deeptransition_policy(tmp_path / "small.npz")
    np.savez(tmp_path / "broken.npz", kernel_0=kernel, bias_0=np.zeros(12, np.float32), kernel_1=kernel,
             bias_1=np.zeros(12, np.float32))
    with pytest.raises(ValueError, match="do not chain"):
        mlp_policy.load_mlp(tmp_path / "broken.npz")
    with pytest.raises(FileNotFoundError):
        mlp_policy.load_mlp(tmp_path / "missing.npz")


def test_deeptransition_as_our_checkpoint_acts_as_the_published_weights(tmp_path):
    from cpgrl_jax import pretrained
    from cpgrl_jax.training import checkpoint as ckpt
    from cpgrl_jax.training.policy import load_policy

    path = mlp_policy.save_deeptransition_checkpoint(tmp_path / "policy")
    reference = mlp_policy.deeptransition_policy()
    obs = 3.0 * jax.random.normal(jax.random.PRNGKey(0), (32, 128))
    for checkpoint in (path, pretrained.info("deeptransition_a1").path):  # written here, and the shipped copy
        policy, meta = load_policy(checkpoint)
        assert (meta.env_name, meta.step, meta.ppo_config["distribution"]) == ("gap", 0, "fixed_normal")
        np.testing.assert_allclose(policy(obs, jax.random.PRNGKey(1)), reference(obs, jax.random.PRNGKey(1)),
                                   atol=2e-5, rtol=1e-5)
    shipped = ckpt.load_checkpoint(pretrained.info("deeptransition_a1").path)[0]
    assert ckpt.params_digest(shipped[:2]) == ckpt.params_digest(ckpt.load_checkpoint(path)[0][:2])
    from cpgrl_jax.envs.gap import GapEnvConfig

    assert GapEnvConfig.from_dict(dict(meta.env_config)) == setups.authors_gap_config()


# ----- PPO: the fixed-std network and the preset --------------------------------------------------------------
def test_fixed_std_network():
    cfg = presets.make_ppo_config("authors", num_envs=64, batch_size=16)
    nets = cfg.make_networks(10, 3)
    params = nets.policy_network.init(jax.random.PRNGKey(0))
    assert "std_param" not in str(jax.tree_util.tree_structure(params))  # nothing to learn but the mean
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 10))
    mean, std = nets.policy_network.apply(None, params, obs)
    np.testing.assert_allclose(std, 1.0)
    dist = nets.parametric_action_distribution

    def entropy(p):
        return jnp.sum(dist.entropy(nets.policy_network.apply(None, p, obs), jax.random.PRNGKey(2)))

    grads = jax.grad(entropy)(params)
    assert all(float(jnp.max(jnp.abs(g))) == 0.0 for g in jax.tree.leaves(grads))  # entropy_cost moves nothing
    shifted = (mean + 0.1, std)
    kl = dist.create_dist(shifted).kl_divergence(dist.create_dist((mean, std)))
    np.testing.assert_allclose(kl, 3 * 0.01 / 2, atol=1e-4)  # rsl_rl's sum (dmu)^2 / (2 std^2) (brax adds 1e-5 per action)
    kwargs = cfg.to_brax_kwargs()
    assert (kwargs["vf_loss_coefficient"], kwargs["clipping_epsilon_value"], kwargs["normalize_observations"],
            kwargs["episode_length"]) == (2.0, 0.2, False, 2000)
    with pytest.raises(ValueError, match="fixed_std"):
        presets.make_ppo_config("authors", fixed_std=0.0)


def test_authors_preset_is_their_run_size_and_rsl_rl_value_loss():
    cfg = presets.PRESETS["authors"]
    assert (cfg.num_envs, cfg.samples_per_update, cfg.minibatch_samples) == (2048, 2048 * 24, 2048 * 24 // 4)
    assert cfg.num_timesteps == presets.AUTHORS_ITERATIONS * cfg.samples_per_update == 3000 * 49152
    assert cfg.log_training_metrics and cfg.kernel_init == "torch"
    # rsl_rl: value_loss_coef * mean(max((V - R)^2, (V_clip - R)^2)), coef 1.0; brax halves it, hence 2.0 here.
    from brax.training import types
    from brax.training.agents.ppo import losses

    small = presets.make_ppo_config("authors", num_envs=4, batch_size=1)
    nets = small.make_networks(6, 2)
    params = losses.PPONetworkParams(policy=nets.policy_network.init(jax.random.PRNGKey(0)),
                                     value=nets.value_network.init(jax.random.PRNGKey(1)))
    b, t = 3, 5
    k = jax.random.split(jax.random.PRNGKey(2), 6)
    obs = jax.random.normal(k[0], (b, t, 6))
    logits = jax.vmap(lambda o: nets.policy_network.apply(None, params.policy, o))(obs)
    raw = jax.random.normal(k[1], (b, t, 2))
    old_values = jax.random.normal(k[2], (b, t))
    data = types.Transition(
        observation=obs, action=raw, reward=jax.random.normal(k[3], (b, t)), discount=jnp.ones((b, t)),
        next_observation=jax.random.normal(k[4], (b, t, 6)),
        extras={"state_extras": {"truncation": jnp.zeros((b, t))},
                "policy_extras": {"raw_action": raw, "log_prob": nets.parametric_action_distribution.log_prob(
                    logits, raw), "value": old_values, "distribution_params": logits}})
    kw = small.to_brax_kwargs()
    _, metrics = losses.compute_ppo_loss(
        params, None, data, jax.random.PRNGKey(3), nets, entropy_cost=kw["entropy_cost"],
        discounting=kw["discounting"], gae_lambda=kw["gae_lambda"], clipping_epsilon=kw["clipping_epsilon"],
        vf_coefficient=kw["vf_loss_coefficient"], clipping_epsilon_value=kw["clipping_epsilon_value"])
    # rsl_rl's value loss by hand, with GAE returns computed here (numpy, backwards over the 5 steps)
    values = np.asarray(jax.vmap(lambda o: nets.value_network.apply(None, params.value, o))(obs))
    boot = np.asarray(nets.value_network.apply(None, params.value, data.next_observation[:, -1]))
    rew, gamma, lam = np.asarray(data.reward), kw["discounting"], kw["gae_lambda"]
    adv, last = np.zeros((b, t)), np.zeros(b)
    for i in reversed(range(t)):
        nxt = boot if i == t - 1 else values[:, i + 1]
        last = rew[:, i] + gamma * nxt - values[:, i] + gamma * lam * last
        adv[:, i] = last
    returns = adv + values
    clipped = np.asarray(old_values) + np.clip(values - np.asarray(old_values), -0.2, 0.2)
    rsl_rl = 1.0 * np.mean(np.maximum((values - returns) ** 2, (clipped - returns) ** 2))
    np.testing.assert_allclose(float(metrics["v_loss"]), rsl_rl, rtol=1e-5)


def test_torch_kernel_init():
    from cpgrl_jax.training import networks

    for distribution in ("fixed_normal", "normal"):
        torch_cfg = presets.make_ppo_config("isaacgym", distribution=distribution, kernel_init="torch")
        brax_cfg = dataclasses.replace(torch_cfg, kernel_init="lecun_uniform")
        for cfg, bound in ((torch_cfg, 1.0), (brax_cfg, math.sqrt(3.0))):  # bound x 1/sqrt(fan_in)
            nets = cfg.make_networks(128, 12)
            for net in (nets.policy_network, nets.value_network):
                params = net.init(jax.random.PRNGKey(0))
                kernels = [x for path, x in jax.tree_util.tree_leaves_with_path(params) if "kernel" in str(path)]
                assert len(kernels) == 4
                for w in kernels:
                    limit = bound / math.sqrt(w.shape[0])
                    assert float(jnp.max(jnp.abs(w))) <= limit and float(jnp.max(jnp.abs(w))) > 0.95 * limit
                    np.testing.assert_allclose(float(jnp.var(w)), limit**2 / 3.0, rtol=0.1)  # uniform's variance
    with pytest.raises(ValueError, match="kernel_init"):
        presets.make_ppo_config("authors", kernel_init="xavier")
    with pytest.raises(ValueError, match="unknown kernel_init"):
        networks.kernel_init_fn("he")


def test_authors_training_log():
    log = setups.authors_training_log()
    assert len(log["updates"]) == presets.AUTHORS_ITERATIONS and log["updates"][0] == 1.0
    np.testing.assert_array_equal(log["step"], log["updates"] * setups.AUTHORS_SAMPLES_PER_ITERATION)
    # rsl_rl's fps = int(samples per iteration / (collection + learning time)): 48,576 samples per iteration
    samples = log["total_fps"] * (log["collection_s"] + log["learning_s"])
    assert np.all(np.abs(samples / setups.AUTHORS_SAMPLES_PER_ITERATION - 1.0) < 2e-4)
    assert np.all(log["mean_noise_std"] == 1.0)  # their std is fixed
    np.testing.assert_array_equal(log["train/episode_reward"], log["mean_reward"])
    assert log["mean_reward"][-1] > 70.0 and log["mean_episode_length"][-1] > 1000.0  # the run they published


# ----- the switches and the command line ----------------------------------------------------------------------
def test_each_switch_turns_back_one_choice():
    env, ppo = setups.authors_gap_config(), setups.authors_ppo_overrides()
    ours = GapEnvConfig()
    changed = {}
    for name in setups.GAP_SWITCHES:
        reverted, ppo_r = setups.revert(env, ppo, [name])
        fields = {f.name for f in dataclasses.fields(env) if getattr(env, f.name) != getattr(reverted, f.name)}
        changed[name] = (fields, set(ppo_r))
    assert changed["action_noise"] == ({"ranges"}, {"distribution"})
    assert changed["cpg_ranges"] == ({"ranges", "pattern"}, set())
    assert changed["reward"] == ({"rewards"}, set()) and changed["observation"] == ({"obs_layout"}, set())
    assert changed["course"] == ({"course", "curriculum"}, set())
    assert changed["episode"] == ({"termination", "episode_length"}, {"episode_length"})
    assert changed["ppo"] == (set(), {"vf_loss_coefficient", "clipping_epsilon_value", "normalize_observations",
                                      "kernel_init"})
    assert all(env_fields or ppo_fields for env_fields, ppo_fields in changed.values())
    every, _ = setups.revert(env, ppo, setups.GAP_SWITCHES)
    for field in ("ranges", "rewards", "obs_layout", "course", "curriculum", "randomization", "termination",
                  "episode_length"):
        if field == "ranges":
            assert every.ranges.mu == ours.ranges.mu and every.ranges.action_scale == 1.0
        else:
            assert getattr(every, field) == getattr(ours, field), field
    assert every.cpg.initial_phases is None and every.pattern == ours.pattern
    with pytest.raises(ValueError, match="unknown switch"):
        setups.revert(env, ppo, ["gravity"])


def test_ideas_grouped_courses_and_smooth_actions(monkeypatch, tmp_path):
    a, prev = jnp.array([0.5, 1.5, -3.0]), jnp.array([0.0, 0.8, 2.0])
    assert float(rewards.action_rate(a, prev)) == pytest.approx(0.25 + 0.04 + 4.0)  # clipped to [-1, 1] first
    assert float(rewards.action_bound_excess(a)) == pytest.approx(0.25 + 4.0)
    with pytest.raises(ValueError, match="action_rate"):
        rewards.GapRewardWeights(action_rate=0.1)
    env, ppo = setups.authors_gap_config(), setups.authors_ppo_overrides()
    grouped, ppo_g = setups.extend(env, ppo, ["grouped_courses"])
    assert grouped.course == gaps.grouped_random_course() and not grouped.curriculum.enabled and ppo_g == ppo
    assert dataclasses.replace(grouped, course=env.course, curriculum=env.curriculum) == env
    mixed, ppo_m = setups.extend(env, ppo, ["mixed_courses"])
    assert mixed.course == dataclasses.replace(gaps.grouped_random_course(), fixed_course=gaps.AUTHORS_COURSE_UNIT,
                                               fixed_course_share=setups.MIXED_COURSE_SHARE)
    assert not mixed.curriculum.enabled and ppo_m == ppo
    smooth, _ = setups.extend(env, ppo, ["smooth_actions"])
    assert (smooth.rewards.action_rate, smooth.rewards.action_bound) == (setups.SMOOTH_ACTION_RATE,
                                                                         setups.SMOOTH_ACTION_BOUND)
    assert dataclasses.replace(smooth.rewards, action_rate=0.0, action_bound=0.0) == env.rewards
    with pytest.raises(ValueError, match="unknown idea"):
        setups.extend(env, ppo, ["curiosity"])
    # in the env: the terms read this step's and the previous step's raw actions, scaled by the setup's 0.25
    from cpgrl_jax.envs.gap import GapEnv

    both, _ = setups.extend(env, ppo, ["smooth_actions", "mixed_courses"])
    gap_env = GapEnv(both)
    states = jax.jit(jax.vmap(gap_env.reset))(jax.random.split(jax.random.PRNGKey(0), 8))
    starts = np.asarray(states.info["layout"].gap_start)
    theirs = np.asarray(gaps.sample_layout(jax.random.PRNGKey(0), gaps.authors_course(num_gaps=12)).gap_start)
    on_theirs = np.all(np.abs(starts - theirs) < 1e-5, axis=1)
    assert 0 < on_theirs.sum() < 8  # each reset draws their course or a random one
    assert np.all(np.ptp(np.diff(starts, axis=1), axis=1) > 1.5)  # groups: long and short steps, both kinds
    state = jax.tree.map(lambda x: x[0], states)
    raw, raw_prev = jnp.linspace(-5.0, 5.0, 12), jnp.linspace(2.0, -2.0, 12)
    info = {**state.info, "last_action": raw, "previous_action": raw_prev}
    _, terms, _ = gap_env._task_reward(state.pipeline_state, state.pipeline_state, info, gap_env._zero_loop_stats())
    scaled, scaled_prev = 0.25 * np.asarray(raw), 0.25 * np.asarray(raw_prev)
    rate = np.sum((np.clip(scaled, -1, 1) - np.clip(scaled_prev, -1, 1)) ** 2)
    bound = np.sum(np.maximum(np.abs(scaled) - 1.0, 0.0) ** 2)
    assert float(terms["reward/action_rate"]) == pytest.approx(setups.SMOOTH_ACTION_RATE * rate, rel=1e-5)
    assert float(terms["reward/action_bound"]) == pytest.approx(setups.SMOOTH_ACTION_BOUND * bound, rel=1e-5)
    # the flags and the ablation's variant names
    from experiments import ablation_variants as av
    from experiments import train_gap
    from experiments import transition_ablation as ta

    args = train_gap.parse_args(["--setup", "authors", "--robot", "a1", "--with", "grouped_courses",
                                 "smooth_actions", "--viability", "low"])
    cfg = train_gap.env_config_from_args(args)
    assert cfg.course == gaps.grouped_random_course() and cfg.rewards.action_rate == setups.SMOOTH_ACTION_RATE
    assert cfg.rewards.progress == pytest.approx(0.800723)
    assert str(train_gap.default_out(args)).endswith("authors_with_grouped_courses_with_smooth_actions_viability_low")
    for bad in (["--with", "grouped_courses"], ["--setup", "authors", "--with", "curiosity"]):
        with pytest.raises(SystemExit):
            train_gap.parse_args(bad)
    assert av.variant_ideas("with_grouped_courses+smooth_actions_viability_zero") == ["grouped_courses",
                                                                                      "smooth_actions"]
    assert av.variant_switches("with_smooth_actions") == [] and av.variant_ideas("without_reward") == []
    with pytest.raises(ValueError, match="unknown idea"):
        av.variant_switches("with_curiosity")
    seen = []
    monkeypatch.setattr(train_gap, "main", lambda argv: seen.append(argv) or 0)
    variant = "with_grouped_courses+smooth_actions"
    assert ta.train_variant(ta.parse_args(["--variants", variant, "--out", str(tmp_path), "--train_only"]), variant,
                            None)
    argv = seen[0]
    assert argv[argv.index("--with") + 1:argv.index("--with") + 3] == ["grouped_courses", "smooth_actions"]
    assert "--without" not in argv and argv[argv.index("--viability") + 1] == "high"
    # an idea kept and switches turned back (the ablation of a setup that needs the idea), with a viability level
    variant = "with_smooth_actions_without_reward+action_noise_viability_low"
    assert av.split_ideas("with_smooth_actions_without_reward") == ("with_smooth_actions", "without_reward")
    assert av.split_ideas("without_reward") == ("", "without_reward")
    assert av.variant_ideas(variant) == ["smooth_actions"] and av.variant_switches(variant) == ["reward", "action_noise"]
    assert av.variant_switches("with_grouped_courses+smooth_actions") == []
    for bad, match in (("with_smooth_actions_without_rewards", "unknown switch"),
                       ("with_smoothness_without_reward", "unknown idea")):
        with pytest.raises(ValueError, match=match):
            av.variant_switches(bad)
    assert ta.train_variant(ta.parse_args(["--variants", variant, "--out", str(tmp_path), "--train_only"]), variant,
                            None)
    argv = seen[1]
    assert argv[argv.index("--seed") + 1] == "0"  # --seed's default
    assert argv[argv.index("--without") + 1:argv.index("--without") + 3] == ["reward", "action_noise"]
    assert argv[argv.index("--with") + 1] == "smooth_actions" and argv[argv.index("--viability") + 1] == "low"
    args = train_gap.parse_args(argv)
    cfg = train_gap.env_config_from_args(args)
    assert cfg.rewards.action_rate == setups.SMOOTH_ACTION_RATE
    # a seed suffix: that seed, its own run directory
    seeded = "with_smooth_actions_seed_3"
    assert ta.train_variant(ta.parse_args(["--variants", seeded, "--out", str(tmp_path), "--train_only"]), seeded,
                            None)
    argv = seen[2]
    assert argv[argv.index("--seed") + 1] == "3" and argv[argv.index("--out") + 1].endswith("train_" + seeded)


def test_ablation_scores_every_variant_on_the_same_courses(tmp_path):
    from experiments import transition_ablation as ta

    assert ta.eval_course_config("random") == gaps.GapCourseConfig()  # not the course a variant trained on
    assert ta.eval_course_config("grouped") == gaps.grouped_random_course()
    authors = ta.eval_course_config("authors")
    assert authors.repeat_unit == gaps.AUTHORS_COURSE_UNIT and authors.num_gaps == 12
    with pytest.raises(ValueError, match="course must be one of"):
        ta.eval_course_config("mixed")
    args = ta.parse_args(["--variants", "with_grouped_courses", "--out", str(tmp_path), "--evaluate", "--eval_on",
                          "random", "grouped"])
    random, grouped = (ta.study_config(args, c).evaluation for c in args.eval_on)
    assert random.widths == grouped.widths == (0.25, 0.30) and (random.seconds, grouped.seconds) == (12.0, 20.0)
    assert ta.study_config(args, "authors").evaluation.widths == ()
    with pytest.raises(SystemExit):
        ta.parse_args(["--variants", "authors", "--eval_on", "mixed"])


def test_course_verdict_is_the_least_success_over_speeds():
    from experiments import transition_ablation as ta

    def row(course, width, speed, success):
        return {"course": course, "width": width, "speed": speed, "success": success}

    rows = [row("authors", math.nan, 1.0, 1.0), row("authors", math.nan, 1.3, 0.9),
            row("random", 0.25, 1.0, 0.95), row("random", 0.25, 1.3, 0.92),
            row("random", 0.3, 1.0, 0.70), row("random", 0.3, 1.3, 0.81)]
    bar = ta.Bar()
    assert ta.course_verdict(rows, bar) == {"success_authors": 0.9, "success_random_0.25": 0.92,
                                            "success_random_0.3": 0.70, "courses": True}
    rows[5]["success"] = 0.69  # one speed below 70% at 0.30 m fails it
    assert ta.course_verdict(rows, bar)["courses"] is False
    only_authors = ta.course_verdict(rows[:2], bar)
    assert only_authors["courses"] is None and math.isnan(only_authors["success_random_0.25"])


def test_gait_verdict_counts_the_leap_at_wide_gaps():
    from experiments import transition_ablation as ta

    def row(trot=0.0, pronk=0.0, flight=0.0, cpg_trot=math.nan, cpg_pronk=math.nan):
        return {"trot": trot, "pronk": pronk, "flight": flight, "cpg_trot": cpg_trot, "cpg_pronk": cpg_pronk}

    bar, away = ta.Bar(), row(trot=0.2, cpg_trot=0.9, flight=0.05)
    # A leap at most crossings, but at only 20% of the wide ones: the bar (30% there) is not met.
    v = ta.verdict(row(flight=0.6), row(flight=0.2), away, 0.05, bar)
    assert (v["trot_away"], v["pronk_or_flight_near"], v["pronk_or_flight_near_wide"]) == (0.9, 0.6, 0.2)
    assert v["transition"] is False
    assert ta.verdict(row(flight=0.2), row(cpg_pronk=0.4), away, 0.05, bar)["transition"] is True
    assert ta.verdict(row(), row(flight=0.14), away, 0.05, bar)["transition"] is False  # under 3x the 5% away
    assert ta.verdict(row(), row(flight=0.4), away, 0.25, bar)["transition"] is False  # saturated
    assert ta.verdict(row(), row(flight=math.nan), away, 0.05, bar)["transition"] is False  # no wide crossing
    # The intervals are those of the share that counts: the CPG trot away, the flight at wide crossings.
    interval = ta.verdict(row(), {**row(flight=0.4, pronk=0.1), "flight_low": 0.3, "flight_high": 0.5},
                          {**away, "cpg_trot_low": 0.8, "cpg_trot_high": 0.95, "trot_low": 0.0}, 0.05, bar)
    assert [interval[k] for k in ("trot_away_low", "trot_away_high", "pronk_or_flight_near_wide_low",
                                  "pronk_or_flight_near_wide_high")] == [0.8, 0.95, 0.3, 0.5]
    assert math.isnan(v["trot_away_low"])  # rows without intervals


def test_gait_shares_pooled_over_the_episodes_of_both_courses():
    import numpy as np

    from experiments import transition_ablation as ta

    def counts(windows, flight):
        zeros = np.zeros(len(windows), int)
        return {"windows": np.asarray(windows), "trot": zeros, "pronk": zeros, "cpg_trot": np.asarray(windows),
                "cpg_pronk": zeros, "flight": np.asarray(flight)}

    # Their course: 2 episodes of 12 crossings, a flight at all; ours: 4 episodes of 2, a flight at none.
    pooled = ta._pool([counts([12, 12], [12, 12]), counts([2, 2, 2, 2], [0, 0, 0, 0])])
    assert pooled["windows"] == 32 and pooled["flight"] == pytest.approx(24 / 32) and pooled["cpg_trot"] == 1.0
    assert pooled["flight_low"] < 24 / 32 < pooled["flight_high"]  # episodes differ: a spread
    assert pooled["cpg_trot_low"] == pooled["cpg_trot_high"] == 1.0  # every window: none
    assert math.isnan(ta._pool([counts([0], [0])])["flight"])


def test_train_gap_setup_flags():
    from experiments import common, train_gap

    args = train_gap.parse_args(["--setup", "authors", "--robot", "a1", "--num_envs", "64"])
    cfg = train_gap.env_config_from_args(args)
    assert cfg == setups.authors_gap_config(robot="a1")
    ppo = common.ppo_config_from_args(args)
    assert (ppo.distribution, ppo.episode_length, ppo.vf_loss_coefficient, ppo.kernel_init) == (
        "fixed_normal", 2000, 2.0, "torch")
    assert (ppo.num_envs, ppo.batch_size, ppo.num_timesteps) == (64, 16, 3000 * 2048 * 24)  # --num_envs rescales batches
    args = train_gap.parse_args(["--setup", "authors", "--without", "action_noise", "episode"])
    ppo = common.ppo_config_from_args(args)
    assert (ppo.distribution, ppo.episode_length) == ("normal", 1000)
    assert train_gap.env_config_from_args(args).episode_length == 1000
    assert str(train_gap.default_out(args)).endswith("gap_go1_authors_without_action_noise_without_episode")
    low = train_gap.parse_args(["--setup", "authors", "--viability", "low", "--without", "action_noise"])
    cfg = train_gap.env_config_from_args(low)
    assert cfg.rewards.progress == pytest.approx(0.800723) and cfg.rewards.power == pytest.approx(-1e-5)
    assert str(train_gap.default_out(low)).endswith("gap_go1_authors_without_action_noise_viability_low")
    for bad in (["--setup", "authors", "--obs", "lidar"], ["--without", "reward"],
                ["--setup", "authors", "--viability", "half"]):
        with pytest.raises(SystemExit):
            train_gap.parse_args(bad)
    ours = train_gap.parse_args([])
    assert common.ppo_config_from_args(ours).episode_length == 1000 and common.preset_name(ours) == "isaacgym"


def test_train_flat_setup_authors_is_the_noise_model():
    from experiments import common, train_flat

    args = train_flat.parse_args(["--setup", "authors", "--gait", "walk"])
    cfg = train_flat.env_config_from_args(args)
    assert cfg.ranges.action_scale == 0.25 and cfg.ranges.mu == (1.0, 2.0) and cfg.cpg.gait == "walk"
    ppo = common.ppo_config_from_args(args)
    assert (ppo.distribution, ppo.fixed_std, ppo.episode_length) == ("fixed_normal", 1.0, 1000)
    ours = train_flat.parse_args([])
    assert train_flat.env_config_from_args(ours).ranges.action_scale == 1.0
    assert common.ppo_config_from_args(ours).distribution == "tanh_normal"


# ----- integration: the published policy in our simulator, the ablation end to end ------------------------------
@pytest.mark.slow
def test_deeptransition_policy_runs_the_authors_course_in_our_simulator():
    from cpgrl_jax.envs.gap import GapEnv

    env = GapEnv(setups.authors_gap_config())
    policy = mlp_policy.deeptransition_policy()
    steps, n = 150, 4  # 1.5 s: the first gap opens 2.79 m ahead

    @jax.jit
    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, n))

        def body(s, k):
            s = jax.vmap(env.step)(s, policy(s.obs, k))
            return s, (s.done, s.obs, s.pipeline_state.qpos[:, 0])

        return jax.lax.scan(body, state, jax.random.split(key, steps))

    state, (done, obs, x) = run(jax.random.PRNGKey(0))
    assert obs.shape == (steps, n, 128) and bool(jnp.all(jnp.isfinite(obs)))
    assert not bool(jnp.any(done))  # nobody falls on the run-up
    # Their policy gets up to its commanded speed (1.0-1.243 m/s) within a second: our obs and actions fit it.
    speed = np.asarray(x[-1] - x[-51]) / 0.5  # m/s over the last 0.5 s
    command = np.asarray(state.info["command"])
    assert np.all(np.abs(speed / command - 1.0) < 0.25), (speed, command)


def test_viability_share_and_sweep_variants(monkeypatch, tmp_path):
    authors = rewards.authors_gap_reward_weights()
    for level, share in (("zero", 0.0), ("low", 0.1), ("medium", 0.5), ("high", 1.0)):
        w = rewards.with_viability_share(authors, level)
        assert w.progress == pytest.approx(8.00723 * share)
        assert dataclasses.replace(w, progress=authors.progress) == authors  # nothing else changes
    ours = rewards.gap_reward_weights()  # Table 4's high: the share gives Table 4's levels
    assert rewards.with_viability_share(ours, "medium") == rewards.gap_reward_weights(viability="medium")
    with pytest.raises(ValueError, match="viability must be one of"):
        rewards.with_viability_share(authors, "half")

    from experiments import ablation_variants as av
    from experiments import transition_ablation as ta

    assert av.split_viability("authors") == ("authors", "high")
    assert av.split_seed("with_smooth_actions_viability_low_seed_1") == ("with_smooth_actions_viability_low", "1")
    assert av.split_seed("authors") == ("authors", None)
    assert av.split_viability("with_smooth_actions_viability_low_seed_1") == ("with_smooth_actions", "low")
    assert av.variant_ideas("with_smooth_actions_seed_2") == ["smooth_actions"]
    assert av.variant_switches("without_reward_seed_2") == ["reward"]
    for bad, match in (("authors_seed_x", "non-negative integer"), ("deeptransition_seed_1", "no seed")):
        with pytest.raises(ValueError, match=match):
            av.variant_switches(bad)
    assert av.split_viability("without_action_noise+reward_viability_zero") == ("without_action_noise+reward", "zero")
    assert av.variant_switches("without_action_noise_viability_low") == ["action_noise"]
    assert av.variant_switches("authors_viability_medium") == []
    for bad, match in (("authors_viability_half", "viability level"), ("deeptransition_viability_low", "only evaluated"),
                       ("deeptransition_without_contacts_viability_low", "only evaluated"),
                       ("without_course_viability_", "viability level")):
        with pytest.raises(ValueError, match=match):
            av.variant_switches(bad)
    seen = []

    def fake_train(argv):
        seen.append(argv)
        return 0

    from experiments import train_gap

    monkeypatch.setattr(train_gap, "main", fake_train)
    args = ta.parse_args(["--variants", "authors_viability_low", "--out", str(tmp_path), "--train_only"])
    assert ta.train_variant(args, "authors_viability_low", None)
    argv = seen[0]
    assert argv[argv.index("--viability") + 1] == "low" and argv[argv.index("--out") + 1].endswith(
        "train_authors_viability_low")


@pytest.mark.slow
@pytest.mark.xdist_group("gap_ppo")
def test_transition_ablation_quick_trains_evaluates_and_reports(tmp_path, monkeypatch):
    import csv
    import json

    from experiments import transition_ablation

    assert transition_ablation.main(["--quick", "--variants", "authors", "deeptransition", "--out",
                                     str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "train_authors" / "train_summary.json").read_text())
    assert summary["complete"] and summary["num_samples"] >= 3072
    # the run kept its policy at its first report past 1536 samples (QUICK_SNAPSHOTS), scored as authors@<samples>
    from cpgrl_jax.training import checkpoint
    from cpgrl_jax.training.policy import load_policy

    kept = checkpoint.list_snapshots(tmp_path / "train_authors")
    assert [p.name for p in kept] == [str(summary["num_samples"])]  # a quick run reports once, at its end
    at = f"authors@{kept[0].name}"
    assert transition_ablation.policy_path(tmp_path, at) == kept[0] and transition_ablation.trained(tmp_path, at)
    assert transition_ablation.run_dir(tmp_path, at) == tmp_path / "train_authors"
    assert load_policy(kept[0])[1].step == summary["num_samples"] and not transition_ablation.trained(tmp_path,
                                                                                                      "authors@7")
    with open(tmp_path / "ablation.csv") as f:
        rows = list(csv.DictReader(f))
    # per variant: the authors' course at 2 speeds, then random courses of 2 widths at 2 speeds
    assert [(r["variant"], r["course"], r["width"], r["speed"]) for r in rows][:6] == [
        ("authors", "authors", "nan", "1.0"), ("authors", "authors", "nan", "1.3"),
        ("authors", "random", "0.25", "1.0"), ("authors", "random", "0.25", "1.3"),
        ("authors", "random", "0.3", "1.0"), ("authors", "random", "0.3", "1.3")]
    assert len(rows) == 12 and all(0.0 <= float(r["action_saturation"]) <= 1.0 for r in rows)
    with open(tmp_path / "verdicts.csv") as f:
        verdicts = {r["variant"]: r for r in csv.DictReader(f)}
    assert set(verdicts) == {"authors", "deeptransition"} and verdicts["authors"]["transition"] in ("True", "False")
    assert verdicts["authors"]["courses"] in ("True", "False")
    assert 0.0 <= float(verdicts["authors"]["success_authors"]) <= 1.0
    for r in rows:  # the gait change measure: NaN (a quick run's 2 s may hold no crossing window) or in [0, 0.5]
        low, shift, high = (float(r[k]) for k in ("phase_shift_low", "phase_shift", "phase_shift_high"))
        assert (np.isnan(shift) and np.isnan(low)) or 0.0 <= low <= high <= 0.5
    assert {"phase_shift_authors", "phase_shift_random"} <= set(verdicts["deeptransition"])
    for v in verdicts.values():  # the leap at the >= 0.30 m crossings per course: NaN (no such window yet) or a share
        for course in ("authors", "random"):
            leap = float(v[f"leap_wide_{course}"])
            assert np.isnan(leap) or 0.0 <= leap <= 1.0
    report = (tmp_path / "report.md").read_text()
    assert "--quick run" in report and "Bar (per variant" in report
    for name in ("course_cpg_deeptransition_authors.png", "course_footfalls_authors_random.png"):
        assert (tmp_path / name).stat().st_size > 0
    # scored again: each variant's saved score is reused while its policy and the settings are the same
    first = (tmp_path / "ablation.csv").read_text(), (tmp_path / "verdicts.csv").read_text()

    def rescored(args, variant, out, bar):
        raise AssertionError(f"{variant} scored again")

    monkeypatch.setattr(transition_ablation, "evaluate_variant", rescored)
    argv = ["--quick", "--variants", "authors", "deeptransition", "--out", str(tmp_path), "--evaluate"]
    assert transition_ablation.main(argv) == 0
    assert ((tmp_path / "ablation.csv").read_text(), (tmp_path / "verdicts.csv").read_text()) == first
    with pytest.raises(AssertionError, match="authors scored again"):
        transition_ablation.main(argv + ["--rescore"])
    with pytest.raises(AssertionError, match="authors scored again"):
        transition_ablation.main(argv + ["--eval_speeds", "1.0"])  # other settings: another key
    with pytest.raises(AssertionError, match="authors scored again"):
        transition_ablation.main(["--quick", "--variants", "authors", "--out", str(tmp_path), "--evaluate",
                                  "--sampled"])  # sampled actions: another key
    import jax

    for sampled in (False, True):  # the mean acts the same whatever the key; a sampled action does not
        env, policy, _ = transition_ablation.load_variant(tmp_path, "authors", "random", sampled)
        obs = env.reset(jax.random.PRNGKey(0)).obs
        first, second = policy(obs, jax.random.PRNGKey(1)), policy(obs, jax.random.PRNGKey(2))
        assert bool(np.allclose(first, second)) is not sampled


def test_transition_ablation_time_limit_stop_is_incomplete(tmp_path, monkeypatch):
    from experiments import common, train_gap, transition_ablation

    calls = []

    def stopped(argv):
        calls.append(argv)
        return common.EXIT_INCOMPLETE  # train_gap's exit status where --time_limit stopped it at a checkpoint

    monkeypatch.setattr(train_gap, "main", stopped)
    status = transition_ablation.main(["--variants", "authors", "without_ppo", "--out", str(tmp_path),
                                       "--time_limit", "100"])
    assert status == common.EXIT_INCOMPLETE and len(calls) == 1  # no time is left for the second variant
    argv = calls[0]
    assert argv[argv.index("--num_envs") + 1] == "2048" and argv[argv.index("--num_timesteps") + 1] == str(3000 * 49152)


def test_transition_ablation_train_only_never_evaluates(tmp_path, monkeypatch):
    import json

    from experiments import train_gap, transition_ablation

    def done(argv):
        out = tmp_path / "train_authors"
        out.mkdir(parents=True, exist_ok=True)
        (out / "train_summary.json").write_text(json.dumps({"complete": True}))
        return 0

    def evaluate(*args, **kwargs):
        raise AssertionError("--train_only evaluated")

    monkeypatch.setattr(train_gap, "main", done)
    monkeypatch.setattr(transition_ablation, "evaluate", evaluate)
    assert transition_ablation.main(["--variants", "authors", "--out", str(tmp_path), "--train_only"]) == 0
    with pytest.raises(SystemExit):
        transition_ablation.parse_args(["--train_only", "--evaluate"])


def test_snapshot_variant_names(capsys):
    from experiments import ablation_variants as av
    from experiments import transition_ablation as ta

    name = "with_mixed_courses+smooth_actions_viability_low_seed_1@98402304"
    assert av.split_step(name) == (name.split("@")[0], 98402304) and av.split_step("authors") == ("authors", None)
    assert av.split_seed(name) == ("with_mixed_courses+smooth_actions_viability_low", "1")
    assert av.split_viability(name) == ("with_mixed_courses+smooth_actions", "low")
    assert av.variant_ideas(name) == ["mixed_courses", "smooth_actions"] and av.variant_switches(name) == []
    assert av.variant_switches("without_reward@5") == ["reward"]
    with pytest.raises(ValueError, match="sample count of a policy snapshot, got 'x'"):
        av.split_step("authors@x")
    with pytest.raises(ValueError, match="no seed or snapshots"):
        av.variant_switches("deeptransition@5")
    for argv, message in ((["--variants", "authors@5"], "authors@5 is a policy snapshot, scored only"),
                          (["--variants", "authors@-1", "--evaluate"], "sample count of a policy snapshot, got '-1'"),
                          (["--variants", "authors", "--sampled"], "--sampled sets how policies act when scored"),
                          (["--variants", "deeptransition", "--evaluate", "--sampled"],
                           "deeptransition is published as its mean action only")):
        with pytest.raises(SystemExit):
            ta.parse_args(argv)
        assert message in capsys.readouterr().err
    assert ta.parse_args(["--variants", "authors@5", "authors", "--evaluate"]).variants == ["authors@5", "authors"]


def test_transition_ablation_evaluate_never_trains(tmp_path, monkeypatch):
    import json

    from experiments import train_gap, transition_ablation

    def train(argv):
        raise AssertionError("--evaluate trained")

    scored = []
    monkeypatch.setattr(train_gap, "main", train)
    monkeypatch.setattr(transition_ablation, "evaluate", lambda args, variants, command: scored.append(variants))
    done, half = tmp_path / "train_authors", tmp_path / "train_without_reward"
    for run, complete in ((done, True), (half, False)):
        (run / "policy").mkdir(parents=True)
        (run / "train_summary.json").write_text(json.dumps({"complete": complete, "num_samples": 4096}))
    variants = ["authors", "without_reward", "without_course", "deeptransition"]
    argv = ["--variants", *variants, "--out", str(tmp_path), "--evaluate"]
    assert transition_ablation.main(argv) == 0 and scored[-1] == ["authors", "deeptransition"]
    assert transition_ablation.main(argv + ["--unfinished"]) == 0
    assert scored[-1] == ["authors", "without_reward", "deeptransition"]  # without_course has no policy yet
    assert transition_ablation.main(["--variants", "without_course", "--out", str(tmp_path), "--evaluate"]) == 2
    with pytest.raises(SystemExit):
        transition_ablation.parse_args(["--unfinished"])
