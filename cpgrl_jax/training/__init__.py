"""Brax PPO training: presets, jax compatibility, checkpoints, policy loading.

Importing this package installs `compat` (jax.device_put_replicated for
brax 0.14.2 on jax >= 0.10).
"""

from cpgrl_jax.training import compat

compat.install()

# pylint: disable=wrong-import-position
from cpgrl_jax.training.checkpoint import (CheckpointMetadata, latest_checkpoint,
                                           list_checkpoints, load_checkpoint)
from cpgrl_jax.training.policy import load_policy
from cpgrl_jax.training.presets import PRESETS, PPOConfig, make_ppo_config
from cpgrl_jax.training.train import (TrainResult, train, wrap_for_training)

__all__ = [
    "CheckpointMetadata", "PPOConfig", "PRESETS", "TrainResult",
    "latest_checkpoint", "list_checkpoints", "load_checkpoint", "load_policy",
    "make_ppo_config", "train", "wrap_for_training",
]
