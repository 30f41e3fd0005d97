"""Policies given as plain MLP weights (other codebases' trained networks), behind our inference interface.

``load_mlp`` reads an ``.npz`` of ``kernel_<i>`` (out, in), as torch ``Linear`` stores them, and ``bias_<i>``
(out,); ``mlp_apply`` runs it (activation after every layer but the last). ``deeptransition_policy`` wraps the
study authors' published gap policy (``cpgrl_jax/data/deeptransition``) as an ``InferenceFn`` for the gap env in
the authors' setup (``GapEnvConfig.obs_layout="authors"``, ``cpgrl_jax.setups``): our observation keeps our leg
order FL, FR, HL, HR in every block, their network's CPG blocks and actions are in their CPG order FR, FL, RR, RL
(``CPG_RL.LEG_INDICES`` of their ``CPG.py``), so the wrapper reorders those blocks on the way in and the actions on
the way out. Joints and feet are in Isaac Gym's order for their URDF, FL, FR, RL, RR, which is ours.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from cpgrl_jax.observations import AUTHORS_LAYOUT, AUTHORS_OBS_SIZE

DEEPTRANSITION_POLICY = pathlib.Path(__file__).resolve().parents[1] / "data" / "deeptransition" / "policy_1.npz"
"""The authors' gap policy (A1, heights; see the README beside it)."""

CPG_LEG_ORDER = np.array([1, 0, 3, 2])
"""Their CPG leg order in ours: their leg k is our leg CPG_LEG_ORDER[k] (FR, FL, RR, RL); its own inverse."""

_REORDERED_BLOCKS = ("previous_action", "cpg_amplitude", "cpg_phase", "cpg_amplitude_rate", "cpg_phase_rate")
"""Blocks of AUTHORS_LAYOUT in the authors' CPG leg order (per leg, or per 4-leg group of the action)."""


@struct.dataclass
class MLPParams:
    """Weights of a plain MLP: ``kernels[i]`` (out, in) and ``biases[i]`` (out,)."""

    kernels: tuple[jax.Array, ...]
    biases: tuple[jax.Array, ...]

    @property
    def input_size(self) -> int:
        return int(self.kernels[0].shape[1])

    @property
    def output_size(self) -> int:
        return int(self.kernels[-1].shape[0])


def load_mlp(path: str | os.PathLike) -> MLPParams:
    """Reads ``kernel_<i>`` / ``bias_<i>`` (i = 0, 1, ...) from an .npz file.

    Raises:
      FileNotFoundError: no file at ``path``.
      ValueError: no layers, a missing bias, or layer shapes that do not chain.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no MLP weights at {path}")
    with np.load(path) as data:
        count = sum(1 for name in data.files if name.startswith("kernel_"))
        if count == 0:
            raise ValueError(f"{path} holds no kernel_<i> arrays (has {sorted(data.files)})")
        try:
            kernels = [np.asarray(data[f"kernel_{i}"], np.float32) for i in range(count)]
            biases = [np.asarray(data[f"bias_{i}"], np.float32) for i in range(count)]
        except KeyError as err:
            raise ValueError(f"{path}: layers must be kernel_0..kernel_{count - 1} with a bias each ({err})") from err
    for i, (k, b) in enumerate(zip(kernels, biases)):
        if k.ndim != 2 or b.shape != (k.shape[0],) or (i and k.shape[1] != kernels[i - 1].shape[0]):
            raise ValueError(f"{path}: layer {i} has kernel {k.shape} and bias {b.shape}, which do not chain")
        if not (np.all(np.isfinite(k)) and np.all(np.isfinite(b))):
            raise ValueError(f"{path}: layer {i} holds non-finite weights")
    return MLPParams(kernels=tuple(map(jnp.asarray, kernels)), biases=tuple(map(jnp.asarray, biases)))


def mlp_apply(params: MLPParams, x: jax.Array, activation: Callable[[jax.Array], jax.Array] = jax.nn.elu) -> jax.Array:
    """(..., out) = the MLP of ``params`` on ``x`` (..., in); ``activation`` after every layer but the last."""
    for i, (k, b) in enumerate(zip(params.kernels, params.biases)):
        x = x @ k.T + b
        if i < len(params.kernels) - 1:
            x = activation(x)
    return x


def _authors_obs_permutation() -> np.ndarray:
    """(128,) index: their observation = ours[index] (the reordered blocks per 4-leg group)."""
    index, start = [], 0
    for name, size, _ in AUTHORS_LAYOUT:
        block = np.arange(start, start + size)
        if name in _REORDERED_BLOCKS:
            block = block.reshape(-1, 4)[:, CPG_LEG_ORDER].reshape(-1)
        index.append(block)
        start += size
    return np.concatenate(index)


_OBS_INDEX = _authors_obs_permutation()
_ACTION_INDEX = np.arange(12).reshape(3, 4)[:, CPG_LEG_ORDER].reshape(-1)  # their action <-> ours (involution)


def _deeptransition_act(params: MLPParams, obs: jax.Array, key: jax.Array) -> jax.Array:
    del key  # the policy's mean (their act_inference)
    return mlp_apply(params, obs[..., _OBS_INDEX])[..., _ACTION_INDEX]


def deeptransition_policy(path: str | os.PathLike = DEEPTRANSITION_POLICY) -> jax.tree_util.Partial:
    """The authors' gap policy as an ``InferenceFn`` (obs, key) -> action for the authors' setup (mean action).

    Raises:
      ValueError: the weights do not take 128 observations to 12 actions.
    """
    params = load_mlp(path)
    if (params.input_size, params.output_size) != (AUTHORS_OBS_SIZE, 12):
        raise ValueError(f"{path}: a DeepTransition gap policy takes {AUTHORS_OBS_SIZE} observations to 12 actions, "
                         f"this one {params.input_size} -> {params.output_size}")
    return jax.tree_util.Partial(jax.jit(_deeptransition_act), params)
