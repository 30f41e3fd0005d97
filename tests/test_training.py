"""Tests of cpgrl_jax.training on a tiny pure-JAX brax env, on CPU.

The training tests share one short PPO run (module fixture); tests/conftest.py
turns on the JAX persistent compilation cache, which makes reruns faster.
"""

import csv
import dataclasses
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax import envs as brax_envs

from cpgrl_jax.training import checkpoint as ckpt
from cpgrl_jax.training import presets
from cpgrl_jax.training.cadence import EVERY_REPORT
from cpgrl_jax.training.policy import load_policy
from cpgrl_jax.training.train import _EVAL_TIME_KEY, RESET_RNG_KEY, train, wrap_for_training
from toy_env import TINY, PointMass  # noqa: F401  (also imported from here by subprocesses)

REPO = pathlib.Path(__file__).resolve().parents[1]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    result = train(PointMass(), TINY, run_dir, env_name="point_mass",
                   env_config={"dt": PointMass.dt, "bounds": (-2.5, 2.5)},
                   progress=True, keep_checkpoints=5)
    return result


# ---------------------------------------------------------------- presets


def test_pybullet_preset_matches_table_2():
    cfg = presets.make_ppo_config("pybullet")
    assert cfg.samples_per_update == 4096 and cfg.minibatch_samples == 128
    assert (cfg.num_updates_per_batch, cfg.learning_rate) == (10, 1e-4)
    assert cfg.learning_rate_schedule is None
    assert (cfg.clipping_epsilon, cfg.entropy_cost) == (0.2, 0.01)
    assert (cfg.discounting, cfg.gae_lambda) == (0.99, 0.95)
    assert cfg.policy_hidden_layer_sizes == (256, 256)
    assert cfg.activation == "tanh" and cfg.num_timesteps == 35_000_000


def test_isaacgym_preset_matches_table_3():
    cfg = presets.make_ppo_config("isaacgym")
    assert cfg.num_envs * cfg.unroll_length == cfg.samples_per_update == 98304
    assert cfg.num_minibatches == 4 and cfg.minibatch_samples == 24576
    assert cfg.num_updates_per_batch == 5
    assert (cfg.learning_rate_schedule, cfg.desired_kl) == ("ADAPTIVE_KL", 0.01)
    assert cfg.policy_hidden_layer_sizes == (512, 256, 128)
    assert cfg.value_hidden_layer_sizes == (512, 256, 128)
    assert cfg.activation == "elu" and cfg.num_timesteps == 364_000_000


def test_to_brax_kwargs_are_ppo_train_arguments():
    import inspect  # pylint: disable=import-outside-toplevel
    from brax.training.agents.ppo import train as ppo_train  # pylint: disable=import-outside-toplevel
    kwargs = presets.make_ppo_config("isaacgym").to_brax_kwargs()
    assert set(kwargs) <= set(inspect.signature(ppo_train.train).parameters)
    assert kwargs["deterministic_eval"] is True  # progress evaluations run the policy's mode
    network = kwargs["network_factory"](7, 3)
    params = network.policy_network.init(jax.random.PRNGKey(0))
    widths = [p["kernel"].shape[1] for p in params["params"].values()
              if "kernel" in p]
    assert widths == [512, 256, 128, 2 * 3]


def test_bad_preset_and_fields_raise():
    with pytest.raises(ValueError, match="isaacgym.*pybullet"):
        presets.make_ppo_config("mujoco")
    with pytest.raises(ValueError, match="unknown PPOConfig field"):
        presets.make_ppo_config("pybullet", num_env=4)
    with pytest.raises(ValueError, match="activation"):
        presets.make_ppo_config("pybullet", activation="gelu")
    with pytest.raises(ValueError, match="deterministic_eval must be a bool"):
        presets.make_ppo_config("pybullet", deterministic_eval="yes")
    with pytest.raises(ValueError, match="learning_rate_schedule"):
        presets.make_ppo_config("pybullet", learning_rate_schedule="cosine")
    with pytest.raises(ValueError, match="distribution"):
        presets.make_ppo_config("isaacgym", distribution="beta")


def test_parse_overrides_types_values_by_field():
    got = presets.parse_overrides(["entropy_cost=0.003", "max_grad_norm=none", "learning_rate_schedule=None",
                                   "policy_hidden_layer_sizes=256,128", "normalize_observations=false",
                                   "num_updates_per_batch=4", "activation=elu"])
    assert got == {"entropy_cost": 0.003, "max_grad_norm": None, "learning_rate_schedule": None,
                   "policy_hidden_layer_sizes": (256, 128), "normalize_observations": False,
                   "num_updates_per_batch": 4, "activation": "elu"}
    assert isinstance(got["num_updates_per_batch"], int)
    cfg = presets.make_ppo_config("isaacgym", **got)
    assert cfg.entropy_cost == 0.003 and cfg.max_grad_norm is None
    assert presets.parse_overrides([]) == {}
    for bad, match in [("entropy_cost", "FIELD=VALUE"), ("=3", "FIELD=VALUE"), ("entropy=0.1", "unknown PPOConfig field"),
                       ("num_updates_per_batch=2.5", "expected int"), ("entropy_cost=none", "expected float"),
                       ("normalize_observations=maybe", "expected bool"),
                       ("policy_hidden_layer_sizes=256;128", "comma-separated ints")]:
        with pytest.raises(ValueError, match=match):
            presets.parse_overrides([bad])
    with pytest.raises(ValueError, match="given twice"):
        presets.parse_overrides(["entropy_cost=0.1", "entropy_cost=0.2"])
    with pytest.raises(ValueError, match="entropy_cost must be >= 0"):  # ranges: PPOConfig's own checks
        presets.make_ppo_config("isaacgym", **presets.parse_overrides(["entropy_cost=-1"]))


def test_num_envs_scaling_keeps_divisibility():
    cfg = presets.make_ppo_config("isaacgym", num_envs=2048)
    assert cfg.samples_per_update == 98304
    with pytest.raises(ValueError, match=r"multiple of 2048 \(e.g. batch_size=2048"):
        presets.make_ppo_config("isaacgym", num_envs=8192)
    cfg = presets.make_ppo_config("isaacgym", num_envs=8192, batch_size=2048)
    assert cfg.samples_per_update == 2 * 98304


def test_scale_to_num_envs_keeps_one_unroll_per_env():
    cfg = presets.scale_to_num_envs("isaacgym", 8192)
    assert (cfg.batch_size, cfg.num_minibatches) == (2048, 4)
    assert cfg.samples_per_update == 8192 * 24
    assert presets.scale_to_num_envs("isaacgym", 4096) == presets.PRESETS["isaacgym"]
    assert presets.scale_to_num_envs("pybullet", 128) == presets.PRESETS["pybullet"]
    with pytest.raises(ValueError, match="multiple of num_minibatches"):
        presets.scale_to_num_envs("isaacgym", 4098)


# ---------------------------------------------------------------- wrapper


def test_wrapper_redraws_episode_randomisation():
    num_envs, length = 16, 5
    env = wrap_for_training(PointMass(), episode_length=length, action_repeat=1)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    state = reset(jax.random.split(jax.random.PRNGKey(0), num_envs))
    assert state.info[RESET_RNG_KEY].shape == (num_envs, 2)
    zeros = jnp.zeros((num_envs, 2))
    targets = [state.info["target"]]
    for _ in range(2):
        for _ in range(length):
            state = step(state, zeros)
        np.testing.assert_array_equal(state.done, 1.0)
        np.testing.assert_array_equal(state.info["truncation"], 1.0)
        np.testing.assert_array_equal(state.info["episode_metrics"]["length"],
                                      length)
        np.testing.assert_array_equal(state.obs[:, 2], state.info["target"])
        assert np.all(np.abs(state.info["x"]) <= 0.1)  # a fresh reset state
        targets.append(state.info["target"])
    assert np.all(targets[0] != targets[1]) and np.all(targets[1] != targets[2])
    state = step(state, zeros)  # first step of the new episode
    np.testing.assert_array_equal(state.done, 0.0)
    np.testing.assert_array_equal(state.info["steps"], 1)
    np.testing.assert_allclose(state.info["episode_metrics"]["sum_reward"],
                               state.reward)

    brax_env = brax_envs.training.wrap(PointMass(), episode_length=length)
    brax_state = jax.jit(brax_env.reset)(
        jax.random.split(jax.random.PRNGKey(0), num_envs))
    for _ in range(length):
        brax_state = jax.jit(brax_env.step)(brax_state, zeros)
    np.testing.assert_array_equal(brax_state.obs[:, 2], targets[0])  # never redrawn


def test_wrapper_resets_only_done_envs():
    env = wrap_for_training(PointMass(), episode_length=100)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(1), 4))
    push = jnp.array([[1.0, -1.0], [0.0, 0.0], [1.0, -1.0], [0.0, 0.0]])
    step = jax.jit(env.step)
    target0 = state.info["target"]
    for _ in range(60):  # envs 0 and 2 run off the track and fall
        state = step(state, push)
        if state.done[0]:
            break
    np.testing.assert_array_equal(state.done, [1.0, 0.0, 1.0, 0.0])
    changed = np.asarray(state.info["target"] != target0)
    np.testing.assert_array_equal(changed, [True, False, True, False])
    assert np.all(np.asarray(state.info["episode_metrics"]["length"])[[0, 2]] < 100)


# ---------------------------------------------------------------- compat


@pytest.mark.parametrize("num_devices", [1, 2])
def test_compat_device_put_replicated(num_devices):
    script = textwrap.dedent("""
        import jax, jax.numpy as jnp
        from cpgrl_jax.training import compat
        assert compat.install()
        compat.check_brax_pmap()
        devices = jax.local_devices()
        compiles = []
        jax.monitoring.register_event_duration_secs_listener(
            lambda name, *a, **k: compiles.append(name)
            if name == '/jax/core/compile/backend_compile_duration' else None)
        f = jax.pmap(lambda s: jax.tree.map(lambda v: v + 1, s), axis_name='i',
                     donate_argnums=(0,))
        x = jax.device_put_replicated({'w': jnp.ones((4, 3)), 's': 2.0}, devices)
        assert x['w'].shape == (len(devices), 4, 3)
        assert [s.device for s in x['w'].addressable_shards] == devices
        y = f(x)
        assert y['w'].sharding == x['w'].sharding, (y['w'].sharding, x['w'].sharding)
        n = len(compiles)
        z = f(y)
        assert len(compiles) == n, 'pmapped step compiled twice'
        assert float(z['s'][-1]) == 4.0
        if len(devices) > 1:  # brax PPO itself, pmapped over the devices
            import sys, tempfile
            sys.path.insert(0, 'tests')
            from toy_env import PointMass, TINY
            from cpgrl_jax.training import train
            with tempfile.TemporaryDirectory() as run_dir:
                result = train(PointMass(), TINY, run_dir, progress=False)
            assert result.num_samples == TINY.num_timesteps
            assert result.final_metrics['train/avg_episode_length'] == 20.0  # both devices' episodes
        print('devices', len(devices))
        """)
    env = dict(os.environ,
               XLA_FLAGS=f"--xla_force_host_platform_device_count={num_devices}",
               JAX_PLATFORMS="cpu",
               PYTHONPATH=os.pathsep.join(
                   [str(REPO)] + os.environ.get("PYTHONPATH", "").split(os.pathsep)))
    out = subprocess.run([sys.executable, "-c", script], env=env, cwd=REPO,
                         capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    assert f"devices {num_devices}" in out.stdout


def test_placed_evaluator_compiles_once_and_matches_brax():
    """compat.PlacedEvaluator: one compiled eval unroll across evaluations, brax's numbers."""
    from cpgrl_jax.training import compat

    compat.install()
    env = wrap_for_training(PointMass(), episode_length=20)
    params = compat.device_put_replicated({"w": 0.3 * jnp.ones((4, 2))}, jax.local_devices()[:1])
    params = jax.tree.map(lambda x: x[0], params)  # brax's _unpmap: what its evaluator is handed

    def policy_fn(p):
        return lambda obs, key: (jnp.tanh(obs @ p["w"]), {})

    def evaluator(cls):
        return cls(env, policy_fn, num_eval_envs=8, episode_length=20, action_repeat=1,
                   key=jax.random.PRNGKey(3))

    placed, plain = evaluator(compat.PlacedEvaluator), evaluator(compat.PlacedEvaluator.__mro__[1])
    for _ in range(3):
        got, want = placed.run_evaluation(params, {}), plain.run_evaluation(params, {})
        for name in ("eval/episode_reward", "eval/episode_distance", "eval/avg_episode_length"):
            np.testing.assert_allclose(got[name], want[name], rtol=1e-6)
    assert placed._generate_eval_unroll._cache_size() == 1


# ---------------------------------------------------------------- training


def test_training_gives_finite_metrics_and_csv(trained):
    assert trained.num_samples == 640 and trained.start_step == 0
    reward = trained.final_metrics["eval/episode_reward"]
    assert math.isfinite(reward)
    assert math.isfinite(trained.final_metrics["eval/episode_distance"])
    assert math.isfinite(trained.final_metrics["training/total_loss"])
    rows = _rows(trained.metrics_path)
    assert [int(r["step"]) for r in rows] == [0, 320, 640]
    assert float(rows[-1]["steps_per_s"]) > 0 and rows[0]["steps_per_s"] == "nan"
    assert "training/sps" not in rows[-1]
    assert [p.name for p in trained.checkpoint_paths] == ["320", "640"]


def test_rows_hold_training_episode_metrics(trained):
    """train/ columns: the training envs' finished episodes (20-step truncations here)."""
    rows = _rows(trained.metrics_path)
    assert rows[0]["train/avg_episode_length"] == ""  # nothing has trained before the step-0 row
    for row in rows[1:]:
        assert float(row["train/avg_episode_length"]) == 20.0
        # an episode sum of the per-step |target - x|: positive, below 20 steps x the 3.5 m bound
        assert 0.0 < float(row["train/episode_distance"]) < 20 * 3.5
        assert math.isfinite(float(row["train/episode_reward"]))
        assert "train/sps" not in row


def test_checkpoint_reloads_same_policy(trained):
    obs = jax.random.normal(jax.random.PRNGKey(3), (5, 4))
    key = jax.random.PRNGKey(4)
    for deterministic in (True, False):
        expected, _ = trained.make_policy(trained.params, deterministic)(obs, key)
        for path in (trained.policy_path, trained.checkpoint_paths[-1]):
            inference_fn, meta = load_policy(path, deterministic=deterministic)
            np.testing.assert_allclose(inference_fn(obs, key), expected, atol=1e-6)
    assert meta.step == 640 and meta.env_name == "point_mass"
    assert meta.observation_size == (4,) and meta.action_size == 2
    assert meta.env_config == {"dt": PointMass.dt, "bounds": [-2.5, 2.5]}
    assert presets.PPOConfig.from_dict(meta.ppo_config) == TINY


def test_killed_run_resumes_from_last_checkpoint(trained, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(trained.run_dir, run_dir)
    # Simulate a kill after the first interval: its later outputs never existed.
    shutil.rmtree(run_dir / "checkpoints" / "640")
    shutil.rmtree(run_dir / "policy")
    assert ckpt.latest_checkpoint(run_dir).name == "320"
    cfg = presets.PPOConfig(**{**TINY.to_dict(), "num_timesteps": 1280})
    result = train(PointMass(), cfg, run_dir, resume=True, progress=False,
                   env_name="point_mass")
    assert result.resumed_from.name == "320" and result.start_step == 320
    assert result.num_samples == 1280
    steps = [int(r["step"]) for r in _rows(result.metrics_path)]
    assert steps == [0, 320, 800, 1280]  # 960 left: 2 intervals of 480
    assert [p.name for p in result.checkpoint_paths] == ["320", "800", "1280"]
    assert ckpt.load_checkpoint(result.policy_path)[1].step == 1280
    again = train(PointMass(), cfg, run_dir, resume=True, progress=False)
    assert again.num_samples == 1280 and again.start_step == 1280  # done: no-op


def test_gaussian_policy_trains_and_reloads(tmp_path):
    """distribution="normal": one learned std per action (rsl_rl's policy), saved and reloaded with it."""
    cfg = dataclasses.replace(TINY, distribution="normal")
    result = train(PointMass(), cfg, tmp_path / "run", progress=False, env_name="point_mass")
    policy_params = result.params[1]
    stds = [v for k, v in jax.tree_util.tree_flatten_with_path(policy_params)[0] if "std_param" in jax.tree_util.keystr(k)]
    assert len(stds) == 1 and stds[0].shape == (PointMass().action_size,) and np.all(np.isfinite(stds[0]))
    obs = jax.random.normal(jax.random.PRNGKey(5), (3, 4))
    expected, _ = result.make_policy(result.params, True)(obs, jax.random.PRNGKey(6))
    inference_fn, meta = load_policy(result.policy_path, deterministic=True)
    np.testing.assert_allclose(inference_fn(obs, jax.random.PRNGKey(6)), expected, atol=1e-6)
    assert presets.PPOConfig.from_dict(meta.ppo_config).distribution == "normal"
    sampled, _ = result.make_policy(result.params, False)(jnp.zeros((256, 4)), jax.random.PRNGKey(7))
    assert np.abs(np.asarray(sampled)).max() > 1.0  # unsquashed samples: the env clips them


def test_time_limit_stops_at_a_checkpoint_and_resume_finishes(tmp_path):
    run_dir = tmp_path / "run"
    # Any interval is longer than 1 ms: the call stops right after the first checkpoint.
    snapshots = dataclasses.replace(EVERY_REPORT, snapshot_samples=300)  # brax's cadence, and policy snapshots
    first = train(PointMass(), TINY, run_dir, progress=False, env_name="point_mass", time_limit_s=1e-3,
                  cadence=snapshots)
    assert not first.complete and first.num_samples == 320
    assert 0 < first.first_interval_s <= first.wall_time_s  # setup, compilation and the one interval
    assert [p.name for p in first.checkpoint_paths] == ["320"]
    with open(run_dir / "metrics.csv", newline="") as f:  # the stopped interval's metrics row is written
        rows = list(csv.DictReader(f))
    assert [int(float(r["step"])) for r in rows] == [0, 320]
    assert float(rows[0][_EVAL_TIME_KEY]) > 0  # what the interval clock adds to the first interval
    _, meta = ckpt.load_checkpoint(first.policy_path)
    assert meta.step == 320
    obs = jnp.zeros((PointMass().observation_size,))
    action = first.make_policy(first.params, deterministic=True)(obs, jax.random.PRNGKey(0))[0]
    again = load_policy(first.policy_path)[0](obs, jax.random.PRNGKey(0))
    np.testing.assert_allclose(action, again, atol=1e-6)  # policy/ holds the params it returned
    rest = train(PointMass(), TINY, run_dir, resume=True, progress=False, env_name="point_mass",
                 time_limit_s=3600.0, cadence=snapshots)
    assert rest.complete and rest.start_step == 320 and rest.num_samples == 640
    # a snapshot at the first report past each multiple of 300 samples, the resumed call's included
    kept = ckpt.list_snapshots(run_dir)
    assert [p.name for p in kept] == ["320", "640"]
    assert ckpt.load_checkpoint(kept[0])[1].step == 320 and not (kept[0] / ckpt.OPTIMIZER_DIR).exists()
    np.testing.assert_allclose(load_policy(kept[0])[0](obs, jax.random.PRNGKey(0)), again, atol=1e-6)
    assert ckpt.load_metadata(kept[1]).params_sha256 == ckpt.load_metadata(rest.policy_path).params_sha256
    with pytest.raises(ValueError, match="time_limit_s"):
        train(PointMass(), TINY, tmp_path / "bad", progress=False, time_limit_s=0.0)


def test_resume_refuses_another_network(trained, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(trained.run_dir, run_dir)
    for field, value in [("distribution", "normal"), ("policy_hidden_layer_sizes", (8,))]:
        cfg = dataclasses.replace(TINY, num_timesteps=1280, **{field: value})
        with pytest.raises(ValueError, match=f"cannot resume.*{field}"):
            train(PointMass(), cfg, run_dir, resume=True, progress=False, env_name="point_mass")
    with pytest.raises(ValueError, match="cannot resume.*observation_size"):
        train(_WiderPointMass(), TINY, run_dir, resume=True, progress=False, env_name="point_mass")


def test_train_refuses_an_env_with_another_episode_length(tmp_path):
    """The gap env's curriculum counts episodes by its own config.episode_length; brax truncates at the PPO
    config's. Differing, the course would be redrawn mid-episode (or never), so train refuses before compiling."""
    class _Configured(PointMass):
        config = dataclasses.make_dataclass("Cfg", [("episode_length", int)])(TINY.episode_length + 1)

    with pytest.raises(ValueError, match=rf"episode_length \({TINY.episode_length + 1}\) differs.*\({TINY.episode_length}\)"):
        train(_Configured(), TINY, tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="episode_length"):
        train(PointMass(), TINY, tmp_path / "run", progress=False, eval_env=_Configured())
    assert not (tmp_path / "run" / "checkpoints").exists()


class _WiderPointMass(PointMass):
    """PointMass claiming one more observation: only for the size checks, never trained."""

    @property
    def observation_size(self) -> int:
        return 5


def test_init_from_starts_a_new_run_from_a_policy(trained, tmp_path):
    """Learning rate ~0: the init run's policy and value params stay the source policy's."""
    frozen = dataclasses.replace(TINY, learning_rate=1e-20, num_timesteps=320)
    result = train(PointMass(), frozen, tmp_path / "tuned", progress=False, env_name="point_mass",
                   init_from=trained.policy_path)
    assert result.initialized_from == trained.policy_path.resolve() and result.resumed_from is None
    assert result.start_step == 0 and result.num_samples == 320  # the source's 640 samples are not carried over
    source, _ = ckpt.load_checkpoint(trained.policy_path)
    for got, want in zip(jax.tree.leaves(result.params[1:]), jax.tree.leaves(source[1:])):
        np.testing.assert_allclose(np.asarray(got), want, rtol=0, atol=1e-12)
    scratch = train(PointMass(), frozen, tmp_path / "scratch", progress=False, env_name="point_mass")
    assert max(np.abs(np.asarray(a) - b).max()
               for a, b in zip(jax.tree.leaves(scratch.params[1]), jax.tree.leaves(source[1]))) > 1e-3
    # Once the run has checkpoints, resume continues them and init_from is not read again.
    again = train(PointMass(), frozen, tmp_path / "tuned", resume=True, progress=False, env_name="point_mass",
                  init_from=tmp_path / "missing")
    assert again.start_step == 320 and again.initialized_from is None


def test_init_from_refuses_an_incompatible_policy(trained, tmp_path):
    with pytest.raises(ValueError, match="cannot initialize from .*observation_size: checkpoint \\(4,\\) vs env \\(5,\\)"):
        train(_WiderPointMass(), TINY, tmp_path / "a", progress=False, init_from=trained.policy_path)
    wider = dataclasses.replace(TINY, policy_hidden_layer_sizes=(8,))
    with pytest.raises(ValueError, match="cannot initialize from .*policy_hidden_layer_sizes"):
        train(PointMass(), wider, tmp_path / "b", progress=False, init_from=trained.policy_path)
    with pytest.raises(ValueError, match="cannot initialize from .*env_name"):
        train(PointMass(), TINY, tmp_path / "c", progress=False, env_name="flat", init_from=trained.policy_path)
    with pytest.raises(FileNotFoundError):
        train(PointMass(), TINY, tmp_path / "d", progress=False, init_from=tmp_path / "no_such_policy")
    assert ckpt.latest_checkpoint(tmp_path / "a") is None  # refused before training


def test_fresh_run_refuses_used_run_dir(trained):
    with pytest.raises(ValueError, match="resume=True"):
        train(PointMass(), TINY, trained.run_dir, progress=False)


# ---------------------------------------------------------------- checkpoints


def test_save_step_keeps_last_k(trained, tmp_path):
    _, meta = ckpt.load_checkpoint(trained.policy_path)
    for step in (10, 20, 30, 40):
        ckpt.save_step(tmp_path, trained.params,
                       dataclasses.replace(meta, step=step),
                       keep=2)
    assert [p.name for p in ckpt.list_checkpoints(tmp_path)] == ["30", "40"]
    assert ckpt.latest_checkpoint(tmp_path).name == "40"
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "30", "40"]  # no staging leftovers


COMMITTED_POLICIES = sorted(p for p in REPO.glob("results/**/policy*") if p.is_dir())
SHIPPED_POLICIES = sorted(p for p in (REPO / "cpgrl_jax" / "pretrained" / "policies").iterdir() if p.is_dir())


@pytest.mark.parametrize("path", COMMITTED_POLICIES + SHIPPED_POLICIES,
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_committed_policies_load_with_their_env_config(path):
    # The policies under results/ are evidence in README, the shipped ones are cpgrl_jax.pretrained's: they must stay
    # loadable by the current code, into the env their metadata describes (envs.from_checkpoint checks the sizes).
    from cpgrl_jax import envs  # pylint: disable=import-outside-toplevel

    policy, meta = load_policy(path)
    env = envs.from_checkpoint(path, metadata=meta)
    obs = jnp.zeros(meta.observation_size)
    assert obs.shape == (env.observation_size,) and meta.action_size == env.action_size
    action = policy(obs, jax.random.PRNGKey(0))
    assert action.shape == (meta.action_size,) and bool(jnp.all(jnp.isfinite(action)))


def test_loaded_policy_passes_its_parameters_as_arguments(trained):
    # load_policy's inference fn is a pytree of the checkpoint's parameters, so a compiled rollout takes them
    # as arguments (and policies of one architecture share a program) instead of baking them in as constants.
    from brax.training.agents.ppo import networks as ppo_networks  # pylint: disable=import-outside-toplevel

    from cpgrl_jax.analysis.rollout import as_argument  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training.policy import make_ppo_network  # pylint: disable=import-outside-toplevel

    policy, meta = load_policy(trained.policy_path)
    params, _ = ckpt.load_checkpoint(trained.policy_path)
    assert as_argument(policy) is policy
    leaves, want = jax.tree.leaves(policy), jax.tree.leaves(params)
    assert len(leaves) == len(want) and all(np.array_equal(a, b) for a, b in zip(leaves, want))
    obs, key = jnp.linspace(-1.0, 1.0, meta.observation_size[0]), jax.random.PRNGKey(0)
    lowered = jax.jit(lambda pol, o, k: pol(o, k)).lower(policy, obs, key)
    assert len(jax.tree.leaves(lowered.args_info)) == len(want) + 2
    reference = ppo_networks.make_inference_fn(make_ppo_network(meta))(params, deterministic=True)
    np.testing.assert_allclose(policy(obs, key), reference(obs, key)[0], rtol=1e-6)
    plain = as_argument(lambda o, k: o)  # any callable: wrapped, no arrays
    assert jax.tree.leaves(plain) == [] and plain(obs, key) is obs


def test_missing_checkpoint_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(tmp_path / "nope")):
        ckpt.load_checkpoint(tmp_path / "nope")
    assert ckpt.latest_checkpoint(tmp_path) is None


def test_corrupt_checkpoint_raises(trained, tmp_path):
    bad_meta = tmp_path / "bad_meta"
    shutil.copytree(trained.policy_path, bad_meta)
    (bad_meta / ckpt.METADATA_FILE).write_text('{"step": 3')
    with pytest.raises(ValueError, match="bad_meta"):
        ckpt.load_checkpoint(bad_meta)
    bad_params = tmp_path / "bad_params"
    shutil.copytree(trained.policy_path, bad_params)
    for path in bad_params.iterdir():
        if path.name not in (ckpt.METADATA_FILE, ckpt.NETWORK_CONFIG_FILE):
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    with pytest.raises(ValueError, match="bad_params.*could not be restored"):
        load_policy(bad_params)


def test_checkpoint_metadata_errors_name_the_problem(trained, tmp_path):
    good = json.loads((trained.policy_path / ckpt.METADATA_FILE).read_text())
    cases = {"extra": ({**good, "colour": "red"}, r"unknown fields \['colour'\]"),
             "missing": ({k: v for k, v in good.items() if k != "action_size"}, r"missing fields \['action_size'\]"),
             "future": ({**good, "format_version": ckpt.FORMAT_VERSION + 1},
                        rf"format version {ckpt.FORMAT_VERSION + 1}; this code reads version {ckpt.FORMAT_VERSION}")}
    for name, (meta, message) in cases.items():
        shutil.copytree(trained.policy_path, tmp_path / name)
        (tmp_path / name / ckpt.METADATA_FILE).write_text(json.dumps(meta))
        with pytest.raises(ValueError, match=f"{name}.*{message}"):
            load_policy(tmp_path / name)
    with pytest.raises(FileNotFoundError, match=rf"run directory, not a checkpoint: did you mean .*{ckpt.POLICY_DIR}\?"):
        load_policy(trained.run_dir)
