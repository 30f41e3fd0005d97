"""Task environments (Brax API over MJX): ``make(name, **overrides)`` and ``from_checkpoint(path)``."""

from cpgrl_jax.envs.registry import ENV_NAMES, config_class, env_class, from_checkpoint, make, make_config

__all__ = ["ENV_NAMES", "config_class", "env_class", "from_checkpoint", "make", "make_config"]
