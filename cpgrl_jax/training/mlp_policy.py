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


def deeptransition_brax_params(path: str | os.PathLike = DEEPTRANSITION_POLICY) -> dict:
    """The authors' actor as brax policy-MLP parameters (``{"params": {"hidden_<i>": {"kernel", "bias"}}}``, kernels
    (in, out)) that read our observation and write our actions: their leg-order permutations folded into the first
    layer's inputs and the last layer's outputs, so brax's MLP on our observation gives ``deeptransition_policy``'s
    action."""
    params = load_mlp(path)
    if (params.input_size, params.output_size) != (AUTHORS_OBS_SIZE, 12):
        raise ValueError(f"{path}: a DeepTransition gap policy takes {AUTHORS_OBS_SIZE} observations to 12 actions, "
                         f"this one {params.input_size} -> {params.output_size}")
    kernels = [np.asarray(k) for k in params.kernels]
    biases = [np.asarray(b) for b in params.biases]
    first = np.zeros_like(kernels[0])
    first[:, _OBS_INDEX] = kernels[0]  # theirs @ ours[index] == first @ ours
    kernels[0] = first
    kernels[-1], biases[-1] = kernels[-1][_ACTION_INDEX], biases[-1][_ACTION_INDEX]
    return {"params": {f"hidden_{i}": {"kernel": jnp.asarray(k.T), "bias": jnp.asarray(b)}
                       for i, (k, b) in enumerate(zip(kernels, biases))}}


def save_deeptransition_checkpoint(out: str | os.PathLike, path: str | os.PathLike = DEEPTRANSITION_POLICY,
                                   seed: int = 0) -> pathlib.Path:
    """Writes the authors' policy as a checkpoint of ours (``training.load_policy``, ``envs.from_checkpoint``,
    ``--policy``, ``--init_from``): the "authors" PPO preset's networks (fixed std 1, no observation normaliser) with
    their actor's weights, the gap env of ``setups.authors_gap_config()`` in the metadata. Their critic is not
    published: the value network is brax's initialisation from ``seed``, so a fine-tuning run starts with an
    untrained critic. ``step`` is 0: their training budget is not recorded with the weights.

    Returns:
      The checkpoint directory ``out``.
    """
    import dataclasses  # pylint: disable=import-outside-toplevel

    from brax.training.acme import running_statistics, specs  # pylint: disable=import-outside-toplevel

    from cpgrl_jax import setups  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training import checkpoint as ckpt  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training import policy as policy_lib  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training import presets  # pylint: disable=import-outside-toplevel

    env_config = setups.authors_gap_config()
    ppo = presets.make_ppo_config("authors", **setups.authors_ppo_overrides())
    meta = ckpt.CheckpointMetadata(step=0, wall_time_s=0.0, observation_size=(AUTHORS_OBS_SIZE,), action_size=12,
                                   ppo_config=ppo.to_dict(), env_name="gap",
                                   env_config=dataclasses.asdict(env_config))
    network = policy_lib.make_ppo_network(meta)
    policy = deeptransition_brax_params(path)
    init = network.policy_network.init(jax.random.PRNGKey(seed))
    if jax.tree.map(jnp.shape, init) != jax.tree.map(jnp.shape, policy):
        raise ValueError(f"the authors' actor does not fit the 'authors' preset's policy network: "
                         f"{jax.tree.map(jnp.shape, policy)} vs {jax.tree.map(jnp.shape, init)}")
    value = network.value_network.init(jax.random.fold_in(jax.random.PRNGKey(seed), 1))
    normalizer = running_statistics.init_state(specs.Array((AUTHORS_OBS_SIZE,), jnp.float32))
    return ckpt.save_checkpoint(pathlib.Path(out), (normalizer, policy, value), meta)
