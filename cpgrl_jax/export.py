"""Export a trained policy's deterministic action (its mode) to ONNX, the observation normaliser included.

    from cpgrl_jax import export
    path = export.to_onnx("a1_gap_heightmap", "a1_gap_heightmap.onnx")   # a shipped name or a policy/ folder
    # onnxruntime.InferenceSession(str(path)).run(["action"], {"obs": obs})   obs: (batch, obs_size) float32

The graph is built with the ``onnx`` package from the checkpoint's parameters (jax2onnx, the maintained JAX
converter, pins an older orbax-checkpoint than this project uses). It reads brax's policy MLPs generically:
the ``Dense`` layers of the policy's parameter tree in the order the network applies them (the layers of a
nested ``MLP_*`` module first, then sibling heads such as ``Dense_0``; ``hidden_<i>`` by index), the run's
activation between consecutive layers and none after the last (which is how brax's ``MLP`` and
``PolicyModuleWithStd`` apply it), of any depth and width. Then:

    obs (batch, n) -> (obs - mean) / std    [brax's running_statistics.normalize, if the run normalised]
      -> Dense, activation, ..., Dense      [the policy MLP]
      -> the first A outputs (the distribution's location; a tanh_normal head also outputs its scale)
      -> tanh for brax's tanh_normal distribution, nothing for a Gaussian     = action (batch, A)

Learned or fixed standard deviations are not part of the graph: they do not change the mode. Every export is
checked against the JAX policy on random observations (``check``) when onnxruntime is installed
(``pip install "cpgrl-jax[export]"``).
"""

from __future__ import annotations

import json
import os
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np

OPSET = 17
"""ONNX opset of the exported graph (onnxruntime >= 1.14 runs it)."""

TOLERANCE = 1e-5
"""Largest |ONNX - JAX| action difference ``check`` accepts, relative to max(1, the largest |action|).

float32 GEMMs that sum in another order (XLA's, onnxruntime's) differ by a few float32 epsilons of the
intermediate values: for a tanh policy (actions in [-1, 1]) that is ~2e-6 absolute, while the Gaussian gap
policies' means reach several hundred (the env clips them to [-1, 1]), where the same rounding is ~1e-4 absolute,
~4e-7 of the largest action."""

Layer = tuple[np.ndarray, np.ndarray]
"""(kernel (in, out), bias (out,)) of one Dense layer."""


def _index(name: str) -> int:
    tail = name.rpartition("_")[2]
    return int(tail) if tail.isdigit() else 0


def _has_dense(tree: Any) -> bool:
    if not isinstance(tree, Mapping):
        return False
    return "kernel" in tree or any(_has_dense(v) for v in tree.values())


def dense_layers(tree: Mapping[str, Any]) -> list[Layer]:
    """The Dense layers of a flax parameter tree in the order brax's policy networks apply them.

    Args:
      tree: ``policy_params["params"]`` (or any sub-tree of it).

    Returns:
      [(kernel, bias), ...] as float32 numpy arrays: nested modules (``MLP_0``) before sibling layers
      (``Dense_0``), layers of one kind by their index (``hidden_0``, ``hidden_1``, ...); entries without
      kernels (``std_param``) are left out.
    """
    if "kernel" in tree:
        kernel = np.asarray(tree["kernel"], np.float32)
        bias = np.asarray(tree["bias"], np.float32) if "bias" in tree else np.zeros(kernel.shape[1], np.float32)
        return [(kernel, bias)]
    children = [(name, child) for name, child in tree.items() if _has_dense(child)]
    children.sort(key=lambda item: ("kernel" in item[1], item[0].rpartition("_")[0], _index(item[0])))
    return [layer for _, child in children for layer in dense_layers(child)]


def _activation_nodes(name: str, x: str, out: str, helper) -> list:
    """ONNX nodes computing activation ``name`` (a PPOConfig.activation) of tensor ``x`` into ``out``."""
    if name == "tanh":
        return [helper.make_node("Tanh", [x], [out])]
    if name == "relu":
        return [helper.make_node("Relu", [x], [out])]
    if name == "elu":
        return [helper.make_node("Elu", [x], [out], alpha=1.0)]
    if name in ("swish", "silu"):
        return [helper.make_node("Sigmoid", [x], [f"{out}_sigmoid"]), helper.make_node("Mul", [x, f"{out}_sigmoid"], [out])]
    raise ValueError(f"no ONNX export for activation {name!r}; add it to cpgrl_jax.export._activation_nodes")


def _postprocess(ppo_cfg, observation_size: int, action_size: int) -> str:
    """'tanh' or 'identity': what brax's action distribution applies to the location for the mode."""
    from brax.training import distribution  # pylint: disable=import-outside-toplevel

    dist = ppo_cfg.make_networks(observation_size, action_size).parametric_action_distribution
    post = dist._postprocessor  # pylint: disable=protected-access
    if isinstance(post, distribution.IdentityPostprocessor):
        return "identity"
    if isinstance(post, distribution.TanhBijector):
        return "tanh"
    raise ValueError(f"no ONNX export for the {ppo_cfg.distribution!r} distribution's {type(post).__name__}")


def build_model(params, metadata):
    """The ONNX ``ModelProto`` of a checkpoint's deterministic policy.

    Args:
      params: (normalizer_params, policy_params, value_params) as ``training.checkpoint.load_checkpoint`` returns.
      metadata: its ``CheckpointMetadata``.

    Raises:
      ValueError: dict observations, or a network whose layers do not chain from the observation to the action.
    """
    import onnx  # pylint: disable=import-outside-toplevel
    from onnx import TensorProto, helper, numpy_helper  # pylint: disable=import-outside-toplevel

    from cpgrl_jax.training import presets  # pylint: disable=import-outside-toplevel

    if isinstance(metadata.observation_size, Mapping):
        raise ValueError("ONNX export takes policies of vector observations, not dict observations")
    obs_size = int(np.prod(metadata.observation_size))
    action_size = int(metadata.action_size)
    cfg = presets.PPOConfig.from_dict(metadata.ppo_config)
    layers = dense_layers(params[1]["params"])
    sizes = [obs_size] + [k.shape[1] for k, _ in layers]
    if not layers or any(k.shape[0] != n for (k, _), n in zip(layers, sizes)) or sizes[-1] not in (
            action_size, 2 * action_size):
        raise ValueError(f"the policy's Dense layers {[k.shape for k, _ in layers]} do not chain from {obs_size} "
                         f"observations to {action_size} (or {2 * action_size}) outputs")
    nodes, inits = [], []
    x = "obs"
    if cfg.normalize_observations:
        inits += [numpy_helper.from_array(np.asarray(params[0].mean, np.float32).reshape(obs_size), "obs_mean"),
                  numpy_helper.from_array(np.asarray(params[0].std, np.float32).reshape(obs_size), "obs_std")]
        nodes += [helper.make_node("Sub", ["obs", "obs_mean"], ["obs_centred"]),
                  helper.make_node("Div", ["obs_centred", "obs_std"], ["obs_normalised"])]
        x = "obs_normalised"
    for i, (kernel, bias) in enumerate(layers):
        inits += [numpy_helper.from_array(kernel, f"kernel_{i}"), numpy_helper.from_array(bias, f"bias_{i}")]
        nodes.append(helper.make_node("Gemm", [x, f"kernel_{i}", f"bias_{i}"], [f"dense_{i}"]))
        x = f"dense_{i}"
        if i < len(layers) - 1:
            nodes += _activation_nodes(cfg.activation, x, f"act_{i}", helper)
            x = f"act_{i}"
    if sizes[-1] != action_size:  # loc, then the scale parameters
        inits += [numpy_helper.from_array(np.array([0], np.int64), "loc_start"),
                  numpy_helper.from_array(np.array([action_size], np.int64), "loc_end"),
                  numpy_helper.from_array(np.array([1], np.int64), "loc_axis")]
        nodes.append(helper.make_node("Slice", [x, "loc_start", "loc_end", "loc_axis"], ["loc"]))
        x = "loc"
    post = _postprocess(cfg, obs_size, action_size)
    nodes.append(helper.make_node("Tanh" if post == "tanh" else "Identity", [x], ["action"]))
    graph = helper.make_graph(
        nodes, "cpgrl_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", obs_size])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", action_size])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="cpgrl-jax")
    model.ir_version = 8  # runs on onnxruntime >= 1.14
    meta = {"env_name": metadata.env_name, "env_config": json.dumps(metadata.env_config), "step": str(metadata.step),
            "distribution": cfg.distribution, "action": f"{post} of the distribution's location, in [-1, 1] "
            "for tanh; the env clips a Gaussian's to [-1, 1] and rescales (cpg.pattern.split_action)"}
    for key, value in meta.items():
        model.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(model)
    return model


def to_onnx(policy: str | os.PathLike, out: str | os.PathLike) -> pathlib.Path:
    """Writes the ONNX model of a policy (a shipped name or a checkpoint directory) to ``out``; returns its path."""
    import onnx  # pylint: disable=import-outside-toplevel

    from cpgrl_jax import pretrained  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training import checkpoint as ckpt  # pylint: disable=import-outside-toplevel

    params, metadata = ckpt.load_checkpoint(pretrained.resolve(policy))
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(build_model(params, metadata), str(out))
    return out


def check(onnx_path: str | os.PathLike, policy: str | os.PathLike, num_obs: int = 64, seed: int = 0,
          scale: float = 3.0) -> tuple[float, float]:
    """Compares the ONNX model's actions with the JAX policy's mode on ``num_obs`` random observations.

    Observations are the normaliser's mean plus ``scale`` of its std times standard normal noise, so they
    cover the range the policy saw in training and beyond. Needs onnxruntime.

    Returns:
      (largest |ONNX - JAX| difference, largest |JAX action|); ``within_tolerance`` judges them.
    """
    import jax  # pylint: disable=import-outside-toplevel
    import onnxruntime  # pylint: disable=import-outside-toplevel

    from cpgrl_jax import pretrained  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training import checkpoint as ckpt  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training.policy import load_policy  # pylint: disable=import-outside-toplevel

    path = pretrained.resolve(policy)
    params, metadata = ckpt.load_checkpoint(path)
    fn, _ = load_policy(path, deterministic=True)
    n = int(np.prod(metadata.observation_size))
    rng = np.random.default_rng(seed)
    mean = np.asarray(params[0].mean, np.float32).reshape(n)
    std = np.asarray(params[0].std, np.float32).reshape(n)
    obs = (mean + scale * std * rng.standard_normal((num_obs, n))).astype(np.float32)
    expected = np.asarray(fn(obs, jax.random.PRNGKey(0)))
    session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    (actual,) = session.run(["action"], {"obs": obs})
    return float(np.max(np.abs(actual - expected))), float(np.max(np.abs(expected)))


def within_tolerance(difference: float, largest_action: float) -> bool:
    """Whether ``check``'s difference is at most TOLERANCE * max(1, largest |action|)."""
    return difference <= TOLERANCE * max(1.0, largest_action)


__all__ = ["OPSET", "TOLERANCE", "build_model", "check", "dense_layers", "to_onnx", "within_tolerance"]
