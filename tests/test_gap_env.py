"""Gap env: observation variants, r2 terms and presets, falls into gaps, per-env courses, the box window
that follows the robot, the curriculum, and the train_gap / eval_gap command lines."""

import csv
import dataclasses
import json
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax import rewards
from cpgrl_jax.envs import scene
from cpgrl_jax.envs.base import foot_forces
from cpgrl_jax.envs.gap import (MIN_WINDOW_BOXES, OBSERVATIONS, GapCurriculumConfig, GapEnvConfig, exteroception, exteroception_size,
                                finish_x, gap_action_ranges, gap_features, next_width_scale, width_range)
from cpgrl_jax.observations import PROPRIO_SIZE
from cpgrl_jax.terrain import GapCourseConfig, fixed_layout, gaps_crossed, platform_window

N = 4
TWO_GAPS = fixed_layout([0.2, 0.3], [0.5], GapCourseConfig(num_gaps=2))  # gaps (1.0, 1.2) and (1.7, 2.0)
ATOL = 1e-5


# ----------------------------------------------------------------------------- observations (pure)


def _extero(observation, base_pos, yaw=0.0, feet_x=(0.0,) * 4):
    cfg = GapEnvConfig(observation=observation)
    out = exteroception(cfg, TWO_GAPS, jnp.asarray(base_pos, jnp.float32), jnp.asarray(yaw), jnp.asarray(feet_x))
    assert out.shape == (exteroception_size(cfg),)
    return np.asarray(out)


def test_observation_sizes():
    sizes = {name: exteroception_size(GapEnvConfig(observation=name)) for name in OBSERVATIONS}
    assert sizes == {"blind": 0, "features": 15, "heightmap": 60, "heightmap_centered": 187, "lidar": 11}


def test_features_on_a_known_layout():
    # FL over gap 0, FR on the landing, HL on the run-up, HR past every gap, base before gap 0.
    obs = _extero("features", (0.8, 0.0, 0.3), feet_x=(1.1, 1.3, 0.5, 2.5)).reshape(5, 3)
    expected_m = np.array([
        [0.0, 0.2, 0.1],  # FL: over gap 0 -> edge 0, landing 0.1 m ahead
        [0.4, 0.3, 0.7],  # FR: next is gap 1
        [0.5, 0.2, 0.7],  # HL
        [2.0, 0.0, 2.0],  # HR: nothing left -> max distance, width 0
        [0.2, 0.2, 0.4],  # base
    ])
    np.testing.assert_allclose(obs, expected_m * np.array([0.5, 2.5, 0.5]), atol=ATOL)


def test_heightmaps_on_a_known_layout():
    hm = _extero("heightmap", (0.8, 0.0, 0.3)).reshape(12, 5)  # x-major, x from 0.93 to 1.47 m
    xs = 0.8 + np.linspace(0.13, 0.67, 12)
    expected = np.where((xs > 1.0) & (xs < 1.2), -1.0, -0.3)  # gap floor 0.7 m below, base 0.3 m up
    np.testing.assert_allclose(hm, np.repeat(expected[:, None], 5, axis=1), atol=ATOL)
    centered = _extero("heightmap_centered", (1.12, 0.0, 0.3)).reshape(17, 11)  # no point on an edge
    xs = 1.12 + np.linspace(-0.8, 0.8, 17)
    expected = np.where(((xs > 1.0) & (xs < 1.2)) | ((xs > 1.7) & (xs < 2.0)), -1.0, -0.3)
    np.testing.assert_allclose(centered, np.repeat(expected[:, None], 11, axis=1), atol=ATOL)
    assert _extero("blind", (0.8, 0.0, 0.3)).shape == (0,)


def test_lidar_on_a_known_layout():
    rays = _extero("lidar", (0.0, 0.0, 0.3))
    pitches = np.deg2rad(np.linspace(10.0, 80.0, 11))
    hit_x = 0.25 + 0.3 / np.tan(pitches)
    on_platform = ~(((hit_x > 1.0) & (hit_x < 1.2)) | ((hit_x > 1.7) & (hit_x < 2.0)))
    flat = np.minimum(0.3 / np.sin(pitches), 2.0) / 2.0
    np.testing.assert_allclose(rays[on_platform], flat[on_platform], atol=ATOL)
    assert np.all(rays > 0.0) and np.all(rays <= 1.0)
    assert np.all(rays[~on_platform] > flat[~on_platform])  # those rays see into a gap


# ----------------------------------------------------------------------------- r2 and presets (pure)


def test_with_levels_rescores_only_the_named_terms():
    trained = rewards.gap_reward_weights("high", "low", "low", power_mode="printed", only_positive=False)
    medium = rewards.with_levels(trained, viability="medium")
    assert (medium.progress, medium.force, medium.power) == (4.0, -0.001, -0.0001)
    assert (medium.power_mode, medium.only_positive, medium.orientation) == ("printed", False, -0.25)
    both = rewards.with_levels(trained, force="high", power="zero")
    assert (both.progress, both.force, both.power) == (8.0, -0.01, 0.0)
    assert rewards.with_levels(trained) == trained
    with pytest.raises(ValueError, match="viability"):
        rewards.with_levels(trained, viability="extreme")


def test_gap_weight_presets_are_table4():
    high = rewards.gap_reward_weights("high", "high", "high")
    assert (high.progress, high.force, high.power, high.orientation) == (8.0, -0.01, -0.001, -0.25)
    medium = rewards.gap_reward_weights("medium", "medium", "medium")
    assert (medium.progress, medium.force, medium.power) == (4.0, -0.005, -0.0005)
    low = rewards.gap_reward_weights("low", "low", "low")
    assert (low.progress, low.force, low.power) == (0.8, -0.001, -0.0001)
    zero = rewards.gap_reward_weights("zero", "zero", "zero")
    assert (zero.progress, zero.force, zero.power, zero.orientation) == (0.0, 0.0, 0.0, -0.25)
    assert rewards.GapRewardWeights() == rewards.gap_reward_weights()
    assert rewards.gap_reward_weights(power_mode="printed").power_mode == "printed"
    with pytest.raises(ValueError, match="force"):
        rewards.gap_reward_weights(force="huge")
    with pytest.raises(ValueError, match="power_mode"):
        rewards.GapRewardWeights(power_mode="electrical")
    with pytest.raises(ValueError, match="orientation"):
        rewards.GapRewardWeights(orientation=0.1)


def _measures(dx, d_max, forces, power, rpy):
    return rewards.GapStepMeasures(dx=dx, d_max=d_max, foot_forces=forces, power=power, rpy=rpy,
                                   gravity_in_base=jnp.array([0.0, 0.0, -1.0]), lin_vel_base=jnp.zeros(3),
                                   command=jnp.array(1.0), action=jnp.zeros(12), previous_action=jnp.zeros(12))


def test_gap_reward_terms_by_hand():
    w = rewards.gap_reward_weights("high", "medium", "low")
    forces = jnp.array([100.0, 200.0, 250.0, 0.0])  # 20 + 70 N above 180 N
    rpy = jnp.array([0.3, 0.0, 0.4])
    terms = rewards.gap_reward_terms(w, _measures(jnp.array(0.02), jnp.array(0.013), forces, jnp.array(50.0), rpy))
    assert float(terms["reward/progress"]) == pytest.approx(8.0 * 0.013)  # capped at d_max
    assert float(terms["reward/force"]) == pytest.approx(-0.005 * 90.0)
    assert float(terms["reward/power"]) == pytest.approx(-0.0001 * 50.0)
    assert float(terms["reward/orientation"]) == pytest.approx(-0.25 * 0.5)
    no_yaw = rewards.gap_reward_terms(dataclasses.replace(w, penalize_yaw=False),
                                      _measures(jnp.array(0.005), jnp.array(0.013), forces, jnp.array(50.0), rpy))
    assert float(no_yaw["reward/orientation"]) == pytest.approx(-0.25 * 0.3)
    assert float(no_yaw["reward/progress"]) == pytest.approx(8.0 * 0.005)
    total = 8.0 * 0.013 - 0.005 * 90.0 - 0.0001 * 50.0 - 0.25 * 0.5  # < 0: clipped by default
    assert float(rewards.gap_reward(w, terms)) == 0.0
    assert float(rewards.gap_reward(dataclasses.replace(w, only_positive=False), terms)) == pytest.approx(total)
    calm = rewards.gap_reward_terms(w, _measures(jnp.array(0.01), jnp.array(0.013), jnp.zeros(4), jnp.array(50.0),
                                                 rpy * 0.1))
    assert float(rewards.gap_reward(w, calm)) == pytest.approx(8.0 * 0.01 - 0.0001 * 50.0 - 0.25 * 0.05)


def test_curriculum_rule_and_width_range():
    cur = GapCurriculumConfig(initial_scale=0.5)
    assert float(next_width_scale(cur, jnp.float32(0.5), jnp.array(True))) == pytest.approx(0.55)
    assert float(next_width_scale(cur, jnp.float32(0.5), jnp.array(False))) == pytest.approx(0.4)
    assert float(next_width_scale(cur, jnp.float32(0.05), jnp.array(False))) == 0.0
    assert float(next_width_scale(cur, jnp.float32(0.98), jnp.array(True))) == 1.0
    np.testing.assert_allclose(width_range(GapEnvConfig(), 0.5), [0.10, 0.225], atol=ATOL)


def test_gap_config_defaults_and_validation():
    cfg = GapEnvConfig()
    assert cfg.foot_offsets and cfg.cpg.gait == "none" and cfg.ranges == gap_action_ranges()
    assert cfg.course.num_gaps == 8 and cfg.course.gap_width_range == (0.10, 0.35)
    assert GapEnvConfig.from_dict(dataclasses.asdict(cfg)) == cfg
    lidar = GapEnvConfig(observation="lidar", speed_range=(1.3, 1.3))
    assert GapEnvConfig.from_dict(dataclasses.asdict(lidar)) == lidar
    for kwargs, field in [(dict(observation="camera"), "observation"), (dict(speed_range=(1.3, 1.0)), "speed_range"),
                          (dict(window_boxes=1), "window_boxes"),
                          (dict(collision_window="shared", window_boxes=4), "window_boxes"),
                          (dict(collision_window="grid"), "collision_window"), (dict(finish_distance=5.0), "finish_distance"),
                          (dict(gap_fall_margin=-0.1), "gap_fall_margin")]:
        with pytest.raises(ValueError, match=field):
            GapEnvConfig(**kwargs)
    with pytest.raises(ValueError, match="initial_scale"):
        GapCurriculumConfig(min_scale=0.5, initial_scale=0.2)


# ----------------------------------------------------------------------------- the MJX env


def _batch(layout, n=N):
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), layout)


def _teleport(env, state, x, z=None):
    """Moves every env's base to world x (and height z); returns the new state."""
    data = state.pipeline_state
    i = env.index.root_qpos
    qpos = data.qpos.at[:, i].set(x)
    if z is not None:
        qpos = qpos.at[:, i + 2].set(z)
    return state.replace(pipeline_state=data.replace(qpos=qpos))


def _with_layout(state, layout):
    """Every env on ``layout``, each leg's CPG phase at 3 pi / 2 (mid-stance) so that STAND keeps the feet down."""
    cpg = state.info["cpg"]
    cpg = cpg.replace(theta=jnp.full_like(cpg.theta, 1.5 * np.pi))
    return state.replace(info={**state.info, "cpg": cpg, "layout": _batch(layout, state.obs.shape[0])})


_OMEGA_LO, _OMEGA_HI = gap_action_ranges().omega
STAND = jnp.concatenate([-jnp.ones((N, 4)), jnp.full((N, 4), -2.0 * _OMEGA_LO / (_OMEGA_HI - _OMEGA_LO) - 1.0),
                         jnp.zeros((N, 4))], axis=1)
"""mu = mu_low (no stride), omega = 0 rad/s, x_off = 0: with the phases in stance the feet stay put."""


@pytest.mark.slow
def test_reset_shapes_and_courses_differ_across_envs_and_resets(gap_env):
    env, reset, _ = gap_env
    assert env.action_size == 12 and env.observation_size == PROPRIO_SIZE + 12 + 1 + 15
    a = reset(jax.random.split(jax.random.PRNGKey(0), N))
    b = reset(jax.random.split(jax.random.PRNGKey(1), N))
    assert a.obs.shape == (N, env.observation_size)
    widths_a, widths_b = np.asarray(a.info["layout"].gap_width), np.asarray(b.info["layout"].gap_width)
    assert widths_a.shape == (N, 8)
    assert len({tuple(np.round(w, 6)) for w in widths_a}) == N  # every env its own course
    assert not np.allclose(widths_a, widths_b)  # redrawn at reset
    assert np.all(widths_a >= 0.10 - ATOL) and np.all(widths_a <= 0.225 + ATOL)  # scale 0.5
    assert not np.allclose(np.asarray(a.info["layout"].gap_start), np.asarray(b.info["layout"].gap_start))
    speeds = np.asarray(a.info["command"])
    assert np.all((speeds >= 1.0) & (speeds <= 1.3))


@pytest.mark.slow
def test_step_obs_reward_and_metrics_on_a_known_layout(gap_env):
    env, reset, step = gap_env
    layout = fixed_layout(0.25, 0.5, env.config.course)
    state = step(_with_layout(reset(jax.random.split(jax.random.PRNGKey(2), N)), layout), STAND)
    data = state.pipeline_state
    base = data.qpos[:, env.index.root_qpos:env.index.root_qpos + 3]
    feet_x = data.geom_xpos[:, env.index.foot_geoms, 0]
    expected = jax.vmap(lambda b, f: gap_features(layout, b[0], f, 2.0))(base, feet_x)
    np.testing.assert_allclose(state.obs[:, -15:], expected, atol=1e-5)
    np.testing.assert_allclose(state.obs[:, -16], state.info["command"], atol=1e-6)
    terms = sum(v for k, v in state.metrics.items() if k.startswith("reward/"))
    np.testing.assert_allclose(state.reward, np.maximum(terms, 0.0), rtol=1e-5, atol=1e-7)  # only_positive
    for name in ("reward/progress", "reward/force", "reward/power", "reward/orientation", "gaps_crossed",
                 "forward_speed", "peak_foot_force", "width_scale", "finished"):
        assert state.metrics[name].shape == (N,)
    assert np.all(np.asarray(state.metrics["gaps_crossed"]) == 0.0)
    assert np.all(np.asarray(state.done) == 0.0)
    np.testing.assert_array_equal(state.info["previous_action"], 0.0)  # the reset's
    np.testing.assert_allclose(state.info["last_action"], np.broadcast_to(STAND, state.info["last_action"].shape))
    later = step(state, -STAND)
    np.testing.assert_array_equal(later.info["previous_action"], state.info["last_action"])  # what action_rate reads


@pytest.mark.slow
def test_window_follows_the_robot_and_carries_it(gap_env):
    env, reset, step = gap_env
    layout = fixed_layout(0.25, [0.4, 0.6, 0.8, 1.0, 0.5, 0.7, 0.9], env.config.course)
    x = float(layout.gap_end[3]) + 0.5  # middle of landing 3 (1.0 m long), 5.3 m from the start
    state = _teleport(env, _with_layout(reset(jax.random.split(jax.random.PRNGKey(3), N)), layout), x)
    for _ in range(30):  # the base drops ~1 mm in the first step (window still at x = 0), then settles
        state = step(state, STAND)
    window_xy, data = state.info["window_xy"], state.pipeline_state
    assert window_xy.shape == (N, 5, 2)  # FL, FR, HL, HR, base
    np.testing.assert_allclose(window_xy[:, :4], data.geom_xpos[:, env.index.foot_geoms, :2], atol=1e-6)
    np.testing.assert_allclose(window_xy[:, 4], data.qpos[:, env.index.root_qpos:env.index.root_qpos + 2], atol=1e-6)
    model = jax.vmap(env._physics_model)(state.info)  # the model the next step simulates
    k, rows = env.config.window_boxes, len(scene.window_bodies(env.config.termination.trunk_pairs))
    assert rows == 4  # feet only: the trunk has no MJX pairs by default
    centers, halves = jax.vmap(jax.vmap(lambda wx: platform_window(layout, wx, k)))(window_xy[:, :rows, 0])
    np.testing.assert_allclose(model.geom_pos[:, env.box_geoms, 0], centers.reshape(N, -1), atol=1e-5)
    np.testing.assert_allclose(model.geom_size[:, env.box_geoms, 0], halves.reshape(N, -1), atol=1e-5)
    np.testing.assert_allclose(model.geom_pos[:, env.box_geoms, 2] + model.geom_size[:, env.box_geoms, 2], 0.0,
                               atol=1e-6)  # box tops at z = 0
    for row in range(rows):  # each body's own boxes: the platform under it (distance <= 0) among them
        gaps_to_boxes = np.abs(np.asarray(centers[:, row]) - np.asarray(window_xy[:, row, :1])) - np.asarray(
            halves[:, row])
        assert np.all(np.min(gaps_to_boxes, axis=1) <= 0.0) and np.all(gaps_to_boxes < 1.0)
    # The robot stands on the landing 5 m down the course: the boxes there carry its weight.
    assert np.all(np.asarray(state.done) == 0.0)
    forces = jax.vmap(lambda d: foot_forces(d, env.index))(state.pipeline_state)
    np.testing.assert_allclose(np.sum(forces, axis=1), env.mass * 9.81, rtol=0.15)
    np.testing.assert_allclose(state.metrics["gaps_crossed"], 0.0)  # none crossed in the last step
    assert np.all(np.asarray(jax.vmap(lambda q: gaps_crossed(layout, q[env.index.root_qpos]))(
        state.pipeline_state.qpos)) == 4)


@pytest.mark.slow
def test_falling_into_a_gap_ends_the_episode_and_updates_the_curriculum(gap_env):
    env, reset, step = gap_env
    layout = fixed_layout(0.6, 1.0, dataclasses.replace(env.config.course, gap_width_range=(0.1, 0.6)))
    start = reset(jax.random.split(jax.random.PRNGKey(4), N))
    over_gap = float(layout.gap_start[0]) + 0.3
    # Below the platform tops over a gap: fallen at once.
    state = step(_teleport(env, _with_layout(start, layout), over_gap, z=-0.1), STAND)
    assert np.all(np.asarray(state.done) == 1.0) and np.all(np.asarray(state.metrics["fall/low_base"]) == 1.0)
    # The terminal step holds the next episode's course, drawn with a narrower range (0.5 -> 0.4).
    np.testing.assert_allclose(state.info["width_scale"], 0.4, atol=1e-6)
    assert np.all(np.asarray(state.info["layout"].gap_width) <= 0.10 + 0.4 * 0.25 + ATOL)
    assert np.all(np.asarray(state.info["episode_step"]) == 0)
    # Standing over a 0.6 m gap: the robot drops in and the episode ends within 0.6 s.
    state = _teleport(env, _with_layout(start, layout), over_gap)
    done_at = np.full(N, -1)
    for t in range(60):
        state = step(state, STAND)
        done_at = np.where((done_at < 0) & (np.asarray(state.done) == 1.0), t, done_at)
        if np.all(done_at >= 0):
            break
    assert np.all(done_at >= 0), done_at
    assert np.all(np.asarray(state.pipeline_state.qpos[:, env.index.root_qpos + 2]) < 0.2)


@pytest.mark.slow
def test_reaching_the_finish_line_ends_the_episode_without_a_fall(gap_env):
    env, reset, step = gap_env
    layout = fixed_layout(0.2, 0.5, env.config.course)
    x = float(finish_x(layout, env.config.finish_distance)) + 0.2
    state = reset(jax.random.split(jax.random.PRNGKey(5), N))
    state = step(_teleport(env, _with_layout(state, layout), x), STAND)
    assert np.all(np.asarray(state.done) == 1.0) and np.all(np.asarray(state.metrics["finished"]) == 1.0)
    assert np.all(np.asarray(state.metrics["fall"]) == 0.0)
    np.testing.assert_allclose(state.info["width_scale"], 0.55, atol=1e-6)  # success -> wider gaps


# ----------------------------------------------------------------------------- command lines


def test_train_gap_arguments_select_the_env():
    from experiments import common, train_gap

    args = train_gap.parse_args(["--robot", "a1", "--obs", "features", "--viability", "medium", "--force", "high",
                                 "--power", "zero", "--speed", "0.8", "1.1", "--widths", "0.2", "0.3",
                                 "--no_curriculum", "--episode_length", "300"])
    cfg = train_gap.env_config_from_args(args)
    assert (cfg.robot, cfg.observation, cfg.episode_length) == ("a1", "features", 300)
    assert cfg.rewards == rewards.gap_reward_weights("medium", "high", "zero")
    assert cfg.speed_range == (0.8, 1.1) and cfg.course.gap_width_range == (0.2, 0.3)
    assert not cfg.curriculum.enabled and cfg.rewards.only_positive
    signed = train_gap.env_config_from_args(train_gap.parse_args(["--signed_reward"]))
    assert not signed.rewards.only_positive
    assert common.ppo_config_from_args(args).distribution == "normal"  # gap runs: rsl_rl's Gaussian
    tanh = train_gap.parse_args(["--distribution", "tanh_normal"])
    assert common.ppo_config_from_args(tanh).distribution == "tanh_normal"
    tuned = common.ppo_config_from_args(train_gap.parse_args(["--num_envs", "64", "--ppo", "entropy_cost=0.001",
                                                              "batch_size=32", "num_minibatches=2"]))
    assert (tuned.entropy_cost, tuned.batch_size, tuned.num_minibatches, tuned.num_envs) == (0.001, 32, 2, 64)
    with pytest.raises(ValueError, match="use the --num_envs flag"):
        common.ppo_config_from_args(train_gap.parse_args(["--ppo", "num_envs=64"]))
    default = train_gap.env_config_from_args(train_gap.parse_args([]))
    assert default.observation == "heightmap" and default.rewards == rewards.gap_reward_weights("high", "low", "low")
    assert default.curriculum.enabled
    assert (default.curriculum.step_up, default.curriculum.step_down) == (0.05, 0.1)
    gentle = train_gap.env_config_from_args(train_gap.parse_args(["--curriculum_steps", "0.05", "0.025"]))
    assert (gentle.curriculum.step_up, gentle.curriculum.step_down) == (0.05, 0.025)
    with pytest.raises(ValueError, match="step_up and step_down must be >= 0"):
        train_gap.env_config_from_args(train_gap.parse_args(["--curriculum_steps", "0.05", "-0.1"]))


@pytest.mark.slow
@pytest.mark.xdist_group("gap_ppo")
def test_train_gap_and_eval_gap_cli(tmp_path, capsys):
    from experiments import eval_gap, train_gap

    out = tmp_path / "run"
    # The default setting at gap_study's --quick sizes (study_policies.QUICK_PPO): the same programs as
    # test_gap_study_quick_train_writes_everything, compiled once for both (persistent cache, same xdist worker).
    rc = train_gap.main(["--num_envs", "8", "--num_timesteps", "400", "--episode_length", "100", "--num_evals", "2",
                         "--eval_courses", "0", "--eval_share", "1", "--out", str(out)])  # brax's evaluations too
    assert rc == 0 and (out / "policy").is_dir() and (out / "metrics.csv").is_file()
    with open(out / "metrics.csv", newline="") as f:
        columns = set(next(csv.reader(f)))
    for name in ("reward/progress", "reward/force", "reward/power", "reward/orientation", "gaps_crossed",
                 "forward_speed", "peak_foot_force"):
        assert f"eval/episode_{name}" in columns, sorted(columns)
    # Fine-tuning under another viability level starts from that policy; another --obs is refused.
    tiny = ["--num_envs", "8", "--num_timesteps", "400", "--episode_length", "100", "--num_evals", "2",
            "--eval_courses", "0", "--init_from", str(out / "policy")]
    rc = train_gap.main([*tiny, "--viability", "medium", "--out", str(tmp_path / "tuned")])
    summary = json.loads((tmp_path / "tuned" / "train_summary.json").read_text())
    assert rc == 0 and summary["init_from"] == str(out / "policy") and summary["num_samples"] >= 400
    assert train_gap.main([*tiny, "--obs", "blind", "--out", str(tmp_path / "blind")]) == 2
    assert "cannot initialize from" in capsys.readouterr().err
    rc = eval_gap.main(["--policy", str(out / "policy"), "--widths", "0.15", "0.30", "--speeds", "1.3",
                        "--courses", "2", "--seconds", "0.3", "--out", str(tmp_path / "eval")])
    assert rc == 0
    stem = tmp_path / "eval" / "gap_eval_w0.15-0.3_c2_s0.3"  # named by the arguments that are not the defaults
    with open(f"{stem}.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["width"]) for r in rows] == [0.15, 0.30]
    assert set(rows[0]) == {"width", "speed", "courses", "success", "success_low", "success_high", "gaps_crossed",
                            "mean_speed", "peak_force", "airborne_near_gaps", "falls_near_gaps", "time_near_gaps",
                            "episode_return", "fall_rate",
                            "pitch_over_gaps", "pitch_elsewhere", "roll_over_gaps", "roll_elsewhere",
                            "action_saturation", "action_jump"}
    assert all(float(r["episode_return"]) >= 0.0 for r in rows)  # r2 clipped at 0 from below
    assert pathlib.Path(f"{stem}.md").read_text().startswith("## go1 gaps (heightmap, the policy's mode)")
    # Rescored without the progress term, the clipped r2 is 0 at every step.
    rc = eval_gap.main(["--policy", str(out / "policy"), "--widths", "0.15", "--courses", "2", "--seconds", "0.3",
                        "--out", str(tmp_path / "zero"), "--viability", "zero", "--name", "gap_eval"])
    assert rc == 0 and "progress 0, force -0.001" in (tmp_path / "zero" / "gap_eval.md").read_text()
    with open(tmp_path / "zero" / "gap_eval.csv", newline="") as f:
        assert [float(r["episode_return"]) for r in csv.DictReader(f)] == [0.0]
    rc = eval_gap.main(["--policy", str(out / "policy"), "--widths", "0.15", "--courses", "2", "--seconds", "0.3",
                        "--out", str(tmp_path / "eval"), "--sampled"])
    assert rc == 0 and pathlib.Path(f"{stem}.csv").is_file()  # the mode's table is kept
    sampled = tmp_path / "eval" / "gap_eval_w0.15_c2_s0.3_sampled.md"
    assert sampled.read_text().startswith("## go1 gaps (heightmap, sampled actions)")
    assert eval_gap.main(["--policy", str(tmp_path / "missing")]) == 2


def test_whole_range_phase_starts_only_with_time_for_its_first_interval():
    from experiments.common import time_for_next_call

    assert time_for_next_call(None, 300.0, 90.0) is None  # no limit
    assert time_for_next_call(470.0, 318.0, 87.0) == 152.0  # 152 s left cover phase 1's first 87 s
    assert time_for_next_call(470.0, 452.0, 231.0) == 0.0  # 18 s left, the first interval took 231 s
    assert time_for_next_call(470.0, 480.0, None) == 0.0  # past the limit
    assert time_for_next_call(470.0, 100.0, None) == 370.0  # phase 1 trained nothing in this call


@pytest.mark.slow
@pytest.mark.xdist_group("gap_ppo")
def test_train_gap_trains_on_over_the_whole_range_after_the_curriculum(tmp_path, capsys):
    from cpgrl_jax.training.policy import load_policy
    from experiments import train_gap

    out = tmp_path / "run"
    tiny = ["--num_envs", "8", "--num_timesteps", "400", "--episode_length", "100", "--num_evals", "2",
            "--eval_courses", "0", "--eval_share", "1", "--full_range_timesteps", "400"]  # brax's evaluations too
    assert train_gap.main([*tiny, "--out", str(out)]) == 0
    # brax's evaluations draw every course from the whole range: the width scale is 1 at each of their steps
    # (the curriculum's envs start at 0), so the per-episode sum of the scale equals the episode length.
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and all(math.isclose(float(r["eval/episode_width_scale"]), float(r["eval/avg_episode_length"]),
                                     rel_tol=1e-5) for r in rows)
    phase = out / train_gap.FULL_RANGE_DIR
    summary = json.loads((phase / "train_summary.json").read_text())
    assert summary["init_from"] == str(out / "policy") and summary["num_samples"] >= 400
    assert load_policy(out / "policy")[1].env_config["curriculum"]["enabled"] is True
    assert load_policy(phase / "policy")[1].env_config["curriculum"]["enabled"] is False
    # Resuming the finished run trains neither phase again.
    assert train_gap.main([*tiny, "--out", str(out), "--resume"]) == 0
    assert json.loads((phase / "train_summary.json").read_text())["num_samples"] == summary["num_samples"]
    # Without the curriculum the phase has nothing to add, and negative sample counts are refused.
    assert train_gap.main([*tiny, "--no_curriculum", "--out", str(tmp_path / "flat")]) == 2
    assert train_gap.main([*tiny[:-1], "-5", "--out", str(tmp_path / "neg")]) == 2
    err = capsys.readouterr().err
    assert err.count("--full_range_timesteps must be >= 0 and follows a curriculum run") == 2, err


# ----------------------------------------------------------------------------- crossing table (pure)


def test_crossing_table_from_a_hand_made_record():
    from cpgrl_jax.analysis.gaps import GapEvalConfig, GapRecord, crossing_table, eval_layouts

    cfg = GapEvalConfig(widths=(0.2, 0.3), speeds=(1.0,), courses=2, seconds=0.05, warmup_s=0.0, near_gap=0.1)
    layouts = eval_layouts(GapCourseConfig(num_gaps=2), cfg.widths, cfg.courses, jax.random.PRNGKey(0))
    np.testing.assert_allclose(layouts.gap_width, [[0.2, 0.2], [0.2, 0.2], [0.3, 0.3], [0.3, 0.3]])
    landings = layouts.gap_start[:, 1] - layouts.gap_end[:, 0]
    np.testing.assert_allclose(landings[:2], landings[2:], atol=ATOL)  # the same landings for every width
    t, n = 5, 4
    live = np.ones((t, n), bool)
    live[3:, 1] = False  # episode 1 ends (falls) at step 2
    fall = np.zeros((t, n), bool)
    fall[2, 1] = True
    fall[4, 3] = True  # episode 3 falls on its last step
    crossed = np.array([[0, 0, 0, 0], [1, 1, 1, 1], [2, 1, 2, 1], [2, 2, 2, 2], [2, 2, 2, 2]])
    base_x = np.where(np.arange(t)[:, None] == 0, 0.95, 5.0) * np.ones((1, n))  # near gap 0 at step 0 only
    base_x[4, 3] = 0.95  # episode 3 falls at gap 0, episode 1 far from the gaps
    contact = np.ones((t, n, 4), bool)
    contact[0, 0] = False  # episode 0 airborne near the gap
    record = GapRecord(base_x=jnp.asarray(base_x), forward_speed=jnp.full((t, n), 1.2),
                       contact=jnp.asarray(contact), peak_foot_force=jnp.asarray(np.arange(t * n).reshape(t, n) * 1.0),
                       gaps_crossed=jnp.asarray(crossed), fall=jnp.asarray(fall), live=jnp.asarray(live),
                       reward=jnp.full((t, n), 0.5))
    rows = crossing_table(record, layouts, cfg, num_gaps=2, dt=0.01)
    assert all(math.isnan(r[k]) for r in rows for k in ("pitch_over_gaps", "roll_elsewhere"))  # no roll_pitch
    assert all(math.isnan(r[k]) for r in rows for k in ("action_saturation", "action_jump"))  # no actions
    # Actions: the 0.2 m block's raw samples of 2.0 clip to 1.0 (saturated, no change; episode 1's zeros after its
    # end left out); the 0.3 m block alternates +-1 in one component and holds 0 in the other.
    action = np.full((t, n, 2), 2.0)
    action[3:, 1] = 0.0
    action[:, 2:, 0] = np.where(np.arange(t) % 2 == 0, 1.0, -1.0)[:, None]
    action[:, 2:, 1] = 0.0
    smooth = crossing_table(record.replace(action=jnp.asarray(action)), layouts, cfg, 2, 0.01)
    assert (smooth[0]["action_saturation"], smooth[0]["action_jump"]) == (1.0, 0.0)
    assert smooth[1]["action_saturation"] == pytest.approx(0.5) and smooth[1]["action_jump"] == pytest.approx(1.0)
    np.testing.assert_equal([{k: r[k] for k in r if not k.startswith("action_")} for r in smooth],
                            [{k: r[k] for k in r if not k.startswith("action_")} for r in rows])  # the others unchanged
    # Base over gap 0 (x in (1.0, 1.2) for the 0.2 m courses) at step 1 of episode 0; roll -2 / pitch 4 deg there,
    # roll 1 / pitch -1 deg elsewhere.
    over_x = base_x.copy()
    over_x[1, 0] = 1.1
    rp = np.broadcast_to(np.radians([1.0, -1.0]), (t, n, 2)).copy()
    rp[1, 0] = np.radians([-2.0, 4.0])
    tilted = crossing_table(record.replace(base_x=jnp.asarray(over_x), roll_pitch=jnp.asarray(rp)), layouts, cfg, 2, 0.01)
    assert tilted[0]["pitch_over_gaps"] == pytest.approx(4.0) and tilted[0]["roll_over_gaps"] == pytest.approx(2.0)
    assert tilted[0]["pitch_elsewhere"] == pytest.approx(-1.0) and tilted[0]["roll_elsewhere"] == pytest.approx(1.0)
    assert math.isnan(tilted[1]["pitch_over_gaps"])  # the 0.3 m courses never have the base over a gap
    assert [(r["width"], r["speed"]) for r in rows] == [(0.2, 1.0), (0.3, 1.0)]
    assert rows[0]["success"] == 0.5 and rows[0]["fall_rate"] == 0.5 and rows[0]["gaps_crossed"] == 1.5
    assert rows[1]["success"] == 0.5 and rows[1]["gaps_crossed"] == 2.0
    from cpgrl_jax.analysis.stats import wilson_interval  # 1 of 2 episodes in each block
    assert all((r["success_low"], r["success_high"]) == tuple(map(float, wilson_interval(1, 2))) for r in rows)
    assert 0.0 < rows[0]["success_low"] < 0.5 < rows[0]["success_high"] < 1.0
    assert rows[0]["mean_speed"] == pytest.approx(1.2)
    assert rows[0]["peak_force"] == pytest.approx((16 + 9) / 2)  # episode 1's peak is its last live step
    assert rows[1]["airborne_near_gaps"] == 0.0
    assert rows[0]["airborne_near_gaps"] == pytest.approx(0.5)
    assert rows[0]["falls_near_gaps"] == 0.0 and rows[1]["falls_near_gaps"] == 1.0
    assert rows[0]["time_near_gaps"] == pytest.approx(2 / 8)  # step 0 of each episode; 5 + 3 live samples
    assert rows[1]["time_near_gaps"] == pytest.approx(3 / 10)  # and episode 3's last step
    assert rows[0]["episode_return"] == pytest.approx((5 + 3) * 0.5 / 2)  # live steps only
    assert rows[1]["episode_return"] == pytest.approx(5 * 0.5)
    assert math.isnan(crossing_table(record.replace(reward=None), layouts, cfg, 2, 0.01)[0]["episode_return"])
    live[:] = True
    no_falls = record.replace(fall=jnp.zeros((t, n), bool), live=jnp.asarray(live))
    assert all(math.isnan(r["falls_near_gaps"]) for r in crossing_table(no_falls, layouts, cfg, 2, 0.01))


def test_falls_per_gap_by_the_landing_after_it():
    from cpgrl_jax.analysis.gaps import GapEvalConfig, GapRecord, fall_hazard_table, gap_falls, landing_after

    course = GapCourseConfig(num_gaps=3)  # gaps (1.0, 1.3), (1.5, 1.8), (2.7, 3.0), then the final platform
    one = fixed_layout([0.3, 0.3, 0.3], [0.2, 0.9], course)
    layouts = jax.tree.map(lambda x: jnp.stack([x] * 3), one)
    np.testing.assert_allclose(landing_after(layouts)[0], [0.2, 0.9, course.final_platform_length], atol=ATOL)
    t = 4
    base_x = np.array([[0.0, 0.0, 0.0], [1.2, 2.0, 1.9], [1.6, 4.0, 2.2], [9.0, 4.5, 9.0]])
    live = np.ones((t, 3), bool)
    live[3, [0, 2]] = False  # episodes 0 and 2 fall at step 2 (the later x is after the end)
    fall = np.zeros((t, 3), bool)
    fall[2, [0, 2]] = True  # 0 over gap 1; 2 on the landing, 0.4 m past gap 1 and 0.5 m before gap 2
    record = GapRecord(base_x=jnp.asarray(base_x), forward_speed=jnp.zeros((t, 3)),
                       contact=jnp.ones((t, 3, 4), bool), peak_foot_force=jnp.zeros((t, 3)),
                       gaps_crossed=jnp.zeros((t, 3), jnp.int32), fall=jnp.asarray(fall), live=jnp.asarray(live))
    reached, fell_at = gap_falls(record, layouts, near_gap=0.1)
    np.testing.assert_array_equal(reached, [[1, 1, 0], [1, 1, 1], [1, 1, 0]])
    np.testing.assert_array_equal(fell_at, [[0, 1, 0], [0, 0, 0], [0, 0, 0]])
    cfg = GapEvalConfig(widths=(0.3,), speeds=(1.0,), courses=3, near_gap=0.1)
    rows = fall_hazard_table(record, layouts, cfg, landing_range=(0.15, 1.0), bins=5)
    got = [(r["landing_lo"], r["landing_hi"], r["reached"], r["falls"]) for r in rows]
    expected = [(0.15, 0.32, 3, 0), (0.32, 0.49, 0, 0), (0.49, 0.66, 0, 0), (0.66, 0.83, 0, 0), (0.83, 1.0, 3, 1),
                (3.0, 3.0, 1, 0)]
    np.testing.assert_allclose(np.array(got), np.array(expected), atol=ATOL)
    assert [r["fall_per_gap"] for r in rows][::4] == [0.0, pytest.approx(1 / 3)]
    assert all(math.isnan(r["fall_per_gap"]) for r in rows[1:4])
    assert all((r["width"], r["speed"]) == (0.3, 1.0) for r in rows)


def test_course_trace_cuts_one_episode_and_marks_base_and_feet_over_gaps():
    from cpgrl_jax.analysis.gaps import GapRecord, course_trace

    course = GapCourseConfig(num_gaps=2)  # gaps (1.0, 1.3) and (1.5, 1.8) with these landings
    layouts = jax.tree.map(lambda *x: jnp.stack(x), fixed_layout([0.3, 0.3], [0.2], course),
                           fixed_layout([0.1, 0.1], [0.5], course))
    t, n = 5, 2
    base_x = np.array([[0.9, 0.0], [1.15, 0.0], [1.4, 0.0], [1.55, 0.0], [2.0, 0.0]])
    foot_x = base_x[..., None] + np.array([0.2, 0.2, -0.2, -0.2])  # front feet 0.2 m ahead, hind 0.2 m behind
    live = np.ones((t, n), bool)
    live[4:, 0] = False  # episode 0 ends (falls) at step 3
    fall = np.zeros((t, n), bool)
    fall[3, 0] = True
    legs = np.arange(4.0)
    record = GapRecord(base_x=jnp.asarray(base_x), forward_speed=jnp.ones((t, n)),
                       contact=jnp.asarray(np.arange(t * n * 4).reshape(t, n, 4) % 3 == 0),
                       peak_foot_force=jnp.zeros((t, n)), gaps_crossed=jnp.asarray([[0, 0], [0, 0], [1, 0], [1, 0],
                                                                                     [2, 0]]),
                       fall=jnp.asarray(fall), live=jnp.asarray(live), foot_x=jnp.asarray(foot_x),
                       cpg_freq=jnp.broadcast_to(jnp.asarray(legs), (t, n, 4)),
                       cpg_amp=jnp.broadcast_to(jnp.asarray(legs + 1.0), (t, n, 4)),
                       foot_offset=jnp.broadcast_to(jnp.asarray(legs / 100.0), (t, n, 4)),
                       roll_pitch=jnp.asarray(np.arange(t * n * 2, dtype=float).reshape(t, n, 2)))
    trace = course_trace(record, layouts, 0, dt=0.01)
    np.testing.assert_allclose(trace.t, [0.0, 0.01, 0.02, 0.03])  # through the falling step, not after it
    np.testing.assert_array_equal(trace.base_over_gap, [False, True, False, True])
    np.testing.assert_array_equal(trace.feet_over_gap, [[True, True, False, False], [False, False, False, False],
                                                        [True, True, True, True], [True, True, False, False]])
    np.testing.assert_array_equal(trace.contact, np.asarray(record.contact)[:4, 0])
    np.testing.assert_allclose(trace.cpg_freq, np.tile(legs, (4, 1)))
    np.testing.assert_allclose(trace.foot_offset[0], legs / 100.0)
    np.testing.assert_allclose(trace.roll_pitch, np.asarray(record.roll_pitch)[:4, 0])
    assert course_trace(record.replace(roll_pitch=None), layouts, 0, dt=0.01).roll_pitch is None
    assert (trace.gaps_crossed, trace.fell) == (1, True)
    other = course_trace(record, layouts, 1, dt=0.01)  # the 0.1 m course, all steps live, base at x = 0
    assert other.t.shape == (5,) and not other.base_over_gap.any() and (other.gaps_crossed, other.fell) == (0, False)
    with pytest.raises(ValueError, match="episode must be in"):
        course_trace(record, layouts, 2, dt=0.01)
    with pytest.raises(ValueError, match="no foot_x"):
        course_trace(record.replace(foot_x=None), layouts, 0, dt=0.01)


def test_two_boxes_per_foot_cover_every_platform_a_foot_reaches_in_one_step():
    from cpgrl_jax.terrain import on_platform

    layout = fixed_layout(0.10, 0.15, GapCourseConfig())  # shortest gaps and landings everywhere
    feet = jnp.linspace(0.4, 3.0, 521)  # foot x at a window update, over run-up, gaps and landings
    reach = 0.05 + 0.025  # 10 ms of a 5 m/s swing plus the foot radius (m)
    points = feet[:, None] + jnp.linspace(-reach, reach, 31)[None]

    def uncovered(k):
        centers, halves = jax.vmap(lambda x: platform_window(layout, x, k))(feet)
        inside = jnp.abs(points[..., None] - centers[:, None, :]) <= halves[:, None, :] + 1e-6
        return np.asarray(on_platform(layout, points) & ~jnp.any(inside, axis=-1))

    assert GapEnvConfig().collision_window == "per_body"
    assert not uncovered(GapEnvConfig().window_boxes).any()
    assert uncovered(1).any()  # why 2 per body, not 1


def test_five_shared_window_boxes_cover_the_feet_reach_on_the_tightest_course():
    from cpgrl_jax.terrain import on_platform

    layout = fixed_layout(0.10, 0.15, GapCourseConfig())  # shortest gaps and landings everywhere
    xs = jnp.linspace(0.6, 3.0, 241)  # base positions over run-up, gaps and landings
    points = xs[:, None] + jnp.linspace(-0.45, 0.45, 181)[None]  # the feet's reach around the base

    def uncovered(k):
        centers, halves = jax.vmap(lambda x: platform_window(layout, x, k))(xs)
        inside = jnp.abs(points[..., None] - centers[:, None, :]) <= halves[:, None, :] + 1e-6
        return np.asarray(on_platform(layout, points) & ~jnp.any(inside, axis=-1))

    assert not uncovered(MIN_WINDOW_BOXES["shared"]).any()
    assert uncovered(4).any()  # why the shared window needs 5, not 4
