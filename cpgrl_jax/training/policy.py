"""Loading a trained policy from a checkpoint, without the env or retraining."""

from __future__ import annotations

import os
from collections.abc import Callable

import jax
from brax.training.agents.ppo import networks as ppo_networks

from cpgrl_jax.training import checkpoint as ckpt
from cpgrl_jax.training import presets

InferenceFn = Callable[[jax.Array, jax.Array], jax.Array]
"""(obs, key) -> action: obs `(..., obs_size)` (or a dict), key a PRNG key;
action `(..., action_size)`: in [-1, 1] for brax's tanh-squashed Gaussian; the Gaussian's mean
(or a sample) for the "normal" distribution, which the env clips to [-1, 1].

Any such callable works; `load_policy` returns a `jax.tree_util.Partial` holding the network's
parameters, which the analysis rollouts pass to their compiled programs as arguments (so policies
of one architecture share one compiled program, in memory and in the persistent cache)."""


def make_ppo_network(metadata: ckpt.CheckpointMetadata
                     ) -> ppo_networks.PPONetworks:
    """Rebuilds the brax PPO networks that `metadata` describes.

    Args:
      metadata: checkpoint metadata (observation/action sizes, PPO config with
        hidden sizes, activation and observation normalisation).

    Returns:
      brax `PPONetworks` matching the saved parameters.
    """
    cfg = presets.PPOConfig.from_dict(metadata.ppo_config)
    return cfg.make_networks(metadata.observation_size, metadata.action_size)


def load_policy(path: str | os.PathLike, deterministic: bool = True
                ) -> tuple[InferenceFn, ckpt.CheckpointMetadata]:
    """Loads a saved policy (`<run_dir>/policy/` or a `checkpoints/<step>/`).

    Args:
      path: checkpoint directory.
      deterministic: True: the mode of the action distribution (key unused);
        False: a sample drawn with the key.

    Returns:
      (inference_fn(obs, key) -> action, metadata); inference_fn is a `jax.tree_util.Partial`
      of a jitted function over the loaded parameters (a pytree whose leaves are the parameters).

    Raises:
      FileNotFoundError: no checkpoint at `path`.
      ValueError: corrupt or incomplete checkpoint.
    """
    params, metadata = ckpt.load_checkpoint(path)
    make_policy = ppo_networks.make_inference_fn(make_ppo_network(metadata))

    def inference_fn(params, obs: jax.Array, key: jax.Array) -> jax.Array:
        action, _ = make_policy(params, deterministic=deterministic)(obs, key)
        return action

    return jax.tree_util.Partial(jax.jit(inference_fn), params), metadata


def check_fits(metadata: ckpt.CheckpointMetadata, env, path: str | os.PathLike) -> None:
    """Raises ValueError unless the policy of `metadata` (loaded from `path`, named in the message) was
    trained on `env`'s task (`env.env_name`; or recorded none) and takes `env`'s observation and action sizes."""
    env_name = env.env_name
    if metadata.env_name not in (env_name, ""):
        raise ValueError(f"{path} holds a {metadata.env_name!r} policy, not a {env_name!r} one")
    obs = metadata.observation_size
    obs = tuple(obs) if isinstance(obs, (tuple, list)) else (obs,)
    if obs != (env.observation_size,) or metadata.action_size != env.action_size:
        raise ValueError(f"policy {path} takes obs {obs} -> action {metadata.action_size}, but its {env_name} env "
                         f"has obs {env.observation_size} -> action {env.action_size}")
