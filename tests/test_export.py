"""ONNX export (cpgrl_jax.export, experiments.export): onnxruntime's actions match the JAX policy's mode."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
onnxruntime = pytest.importorskip("onnxruntime")

from cpgrl_jax import export  # noqa: E402
from cpgrl_jax.training import checkpoint as ckpt  # noqa: E402
from cpgrl_jax.training import policy as policy_lib  # noqa: E402
from cpgrl_jax.training.policy import load_policy  # noqa: E402
from experiments import export as export_script  # noqa: E402


def _save_random_policy(path, distribution: str, hidden=(24, 16, 8), activation="elu", obs_size=7, action_size=3):
    """A randomly initialised brax PPO policy with a non-trivial normaliser, saved as a checkpoint."""
    from brax.training.acme import running_statistics, specs

    from cpgrl_jax.training import presets

    cfg = presets.scale_to_num_envs("isaacgym", 8, num_timesteps=192, num_evals=2, num_eval_envs=8,
                                    episode_length=100, policy_hidden_layer_sizes=hidden,
                                    value_hidden_layer_sizes=(8,), activation=activation, distribution=distribution)
    meta = ckpt.CheckpointMetadata(step=0, wall_time_s=0.0, observation_size=(obs_size,), action_size=action_size,
                                   ppo_config=cfg.to_dict(), env_name="toy")
    network = policy_lib.make_ppo_network(meta)
    k_policy, k_value, k_mean, k_std = jax.random.split(jax.random.PRNGKey(3), 4)
    normalizer = running_statistics.init_state(specs.Array((obs_size,), jnp.float32))
    normalizer = normalizer.replace(mean=jax.random.normal(k_mean, (obs_size,)),
                                    std=jnp.exp(jax.random.normal(k_std, (obs_size,))))
    params = (normalizer, network.policy_network.init(k_policy), network.value_network.init(k_value))
    return ckpt.save_checkpoint(path, params, meta)


def _onnx_vs_jax(onnx_path, policy_path, obs):
    fn, _ = load_policy(policy_path, deterministic=True)
    session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    (actual,) = session.run(["action"], {"obs": obs})
    return actual, np.asarray(fn(obs, jax.random.PRNGKey(0)))


@pytest.mark.parametrize("distribution, activation, hidden", [
    ("tanh_normal", "elu", (24, 16, 8)), ("normal", "elu", (24, 16, 8)), ("normal", "tanh", (5,)),
    ("tanh_normal", "swish", (9, 9)), ("normal", "relu", (31, 17, 13, 11)),
])
def test_export_matches_the_jax_policy(tmp_path, distribution, activation, hidden):
    policy_path = _save_random_policy(tmp_path / "policy", distribution, hidden, activation)
    out = tmp_path / "policy.onnx"
    assert export_script.main(["--policy", str(policy_path), "--onnx", str(out)]) == 0
    obs = np.random.default_rng(1).normal(size=(64, 7)).astype(np.float32) * 3.0  # raw: the model normalises
    actual, expected = _onnx_vs_jax(out, policy_path, obs)
    assert actual.shape == (64, 3)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-5)
    model = onnx.load(str(out))
    assert {p.key for p in model.metadata_props} >= {"env_name", "env_config", "distribution"}
    if distribution == "tanh_normal":
        assert np.abs(actual).max() <= 1.0 + 1e-6  # tanh in float32


@pytest.mark.parametrize("name", ["go1_trot", "a1_gap_features"])
def test_export_of_a_shipped_policy(tmp_path, name):
    out = export.to_onnx(name, tmp_path / f"{name}.onnx")
    diff, largest = export.check(out, name, num_obs=32)
    assert export.within_tolerance(diff, largest), (diff, largest)
    if name == "go1_trot":  # a tanh policy: actions in [-1, 1], matched to 1e-5 outright
        assert largest <= 1.0 and diff <= 1e-5


def test_dense_layers_follow_the_networks_order():
    def dense(n_in, n_out, value):
        return {"kernel": np.full((n_in, n_out), value), "bias": np.zeros(n_out)}

    # brax's PolicyModuleWithStd: MLP_0 (sorted after Dense_0 by name) runs first, std_param has no kernel.
    tree = {"Dense_0": dense(4, 2, 9.0), "MLP_0": {"hidden_10": dense(3, 4, 2.0), "hidden_2": dense(5, 3, 1.0)},
            "std_param": {"value": np.ones(2)}}
    assert [k[0, 0] for k, _ in export.dense_layers(tree)] == [1.0, 2.0, 9.0]
    flat = {f"hidden_{i}": dense(2, 2, float(i)) for i in (3, 0, 12, 1)}  # brax's MLP: by index
    assert [k[0, 0] for k, _ in export.dense_layers(flat)] == [0.0, 1.0, 3.0, 12.0]


def test_unexportable_networks_are_value_errors(tmp_path):
    policy_path = _save_random_policy(tmp_path / "policy", "normal")
    params, meta = ckpt.load_checkpoint(policy_path)
    bad = dataclasses.replace(meta, action_size=5)
    with pytest.raises(ValueError, match="do not chain"):
        export.build_model(params, bad)
    cfg = dict(meta.ppo_config, activation="gelu")
    with pytest.raises(ValueError, match="activation"):
        export.build_model(params, dataclasses.replace(meta, ppo_config=cfg))
