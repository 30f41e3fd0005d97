"""One way to build a task env: by name with config overrides, or as a checkpoint was trained in.

    from cpgrl_jax import envs
    env = envs.make("gap", robot="a1", observation="features", curriculum={"enabled": False})
    env = envs.from_checkpoint("runs/gap_a1/policy", curriculum={"enabled": False})

Overrides name fields of the task's config dataclass (``config_class(name)``: ``FlatEnvConfig``,
``GapEnvConfig``). A field that holds a dataclass takes a dict of its own fields (merged into the
current value, recursively), a dataclass (used as it is) or a callable (given the current value,
returning the new one); lists become tuples. Every config validates itself, so a bad value raises
the config's ValueError, and an unknown field raises one that lists the known fields.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from cpgrl_jax.envs.base import CpgEnv, CpgEnvConfig
    from cpgrl_jax.training.checkpoint import CheckpointMetadata

_REGISTRY: dict[str, tuple[str, str, str]] = {
    "flat": ("cpgrl_jax.envs.flat", "FlatEnv", "FlatEnvConfig"),
    "gap": ("cpgrl_jax.envs.gap", "GapEnv", "GapEnvConfig"),
}

ENV_NAMES: tuple[str, ...] = tuple(_REGISTRY)
"""Task names (``CpgEnv.env_name``, stored in every checkpoint)."""


def _lookup(name: str, which: int):
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; choose one of {ENV_NAMES}")
    module, *classes = _REGISTRY[name]
    return getattr(importlib.import_module(module), classes[which])


def env_class(name: str) -> type[CpgEnv]:
    """The env class registered under ``name`` (ValueError for an unknown name)."""
    return _lookup(name, 0)


def config_class(name: str) -> type[CpgEnvConfig]:
    """The config dataclass of the env ``name`` (ValueError for an unknown name)."""
    return _lookup(name, 1)


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def apply_overrides(config: Any, overrides: Mapping[str, Any], where: str = "") -> Any:
    """``config`` (a frozen dataclass) with ``overrides`` applied as the module docstring says.

    Raises:
      ValueError: a field ``config`` does not have (naming the known ones), or the config's own check.
    """
    names = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"{type(config).__name__} has no field {', '.join(where + u for u in unknown)}; "
                         f"its fields are {sorted(names)}")
    changes = {}
    for key, value in overrides.items():
        current = getattr(config, key)
        if callable(value) and not dataclasses.is_dataclass(value) and not isinstance(value, type):
            value = value(current)
        elif isinstance(value, Mapping) and dataclasses.is_dataclass(current):
            value = apply_overrides(current, value, f"{where}{key}.")
        changes[key] = _tuples(value)
    return dataclasses.replace(config, **changes)


def make_config(name: str, config: Any = None, **overrides: Any) -> Any:
    """The config of env ``name``: ``config`` (default: the task's defaults) with ``overrides`` applied."""
    config = config_class(name)() if config is None else config
    if not isinstance(config, config_class(name)):
        raise ValueError(f"config must be a {config_class(name).__name__} for env {name!r}, "
                         f"got {type(config).__name__}")
    return apply_overrides(config, overrides)


def make(name: str, config: Any = None, **overrides: Any) -> CpgEnv:
    """Builds the env ``name`` ("flat" or "gap") from ``config`` (default: its defaults) and ``overrides``.

    Example: ``make("flat", robot="a1", cpg={"gait": "walk", "coupling_strength": 5.0})``.

    Raises:
      ValueError: unknown env or field, or a value the config refuses.
    """
    return env_class(name)(make_config(name, config, **overrides))


def from_checkpoint(path: str | os.PathLike, *, metadata: CheckpointMetadata | None = None,
                    task: str | None = None, **overrides: Any) -> CpgEnv:
    """The env a checkpoint's policy was trained in (its task and stored config), with ``overrides``.

    Args:
      path: a ``policy/`` or ``checkpoints/<step>/`` directory, or a shipped policy's name
        (``cpgrl_jax.pretrained.resolve``).
      metadata: the checkpoint's metadata if already loaded (else read from ``path``).
      task: the env name for checkpoints that record none (older ones); must agree with one that does.
      **overrides: config changes, as for ``make`` (e.g. ``curriculum={"enabled": False}`` for evaluations
        on fixed courses, ``cpg={"gait": "walk"}``).

    Returns:
      The env; the policy's observation and action sizes are checked against it
      (``training.policy.check_fits``).

    Raises:
      FileNotFoundError: no checkpoint at ``path``.
      ValueError: no task known, another task than ``task``, bad overrides, or a policy that does not fit.
    """
    from cpgrl_jax import pretrained  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training import checkpoint as ckpt  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training.policy import check_fits  # pylint: disable=import-outside-toplevel

    path = pretrained.resolve(path)
    metadata = metadata if metadata is not None else ckpt.load_metadata(path)
    name = metadata.env_name or task
    if not name:
        raise ValueError(f"checkpoint {path} records no env name; pass task= one of {ENV_NAMES}")
    if task is not None and task != name:
        raise ValueError(f"{path} holds a {name!r} policy, not a {task!r} one")
    stored = config_class(name).from_dict(dict(metadata.env_config or {}))
    env = make(name, stored, **overrides)
    check_fits(metadata, env, path)
    return env


OverrideFn = Callable[[Any], Any]
"""An override given as a function of the field's current value."""

__all__ = ["ENV_NAMES", "OverrideFn", "apply_overrides", "config_class", "env_class", "from_checkpoint", "make",
           "make_config"]
