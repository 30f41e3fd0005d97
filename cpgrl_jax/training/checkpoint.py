"""Checkpoints of Brax PPO parameters plus run metadata.

A checkpoint is a directory holding

* brax's own PPO checkpoint (orbax pytree of `(normalizer_params,
  policy_params, value_params)` and `ppo_network_config.json`), written by
  `brax.training.checkpoint.save`, so brax's `ppo.checkpoint.load_policy` also
  reads it;
* `metadata.json`: `CheckpointMetadata` (env name and config, PPO config,
  observation/action sizes, step count, wall time).

Training checkpoints live in `<run_dir>/checkpoints/<step>/` (the last k kept);
the final policy of a run is `<run_dir>/policy/`, in the same format. Every
checkpoint is written into a staging directory and renamed into place, so a
process killed while saving leaves the previous checkpoints intact and never a
half-written `<step>/`.

In a multi-process (`jax.distributed`) run, saving and loading touch only the
calling process: orbax's checkpointer otherwise waits at a barrier for every
process, and only process 0 saves (see `training.train`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import json
import logging
import os
import pathlib
import shutil
from collections.abc import Mapping
from typing import Any
from unittest import mock

import jax
import numpy as np
from brax.training import checkpoint as brax_checkpoint
from flax import serialization
from orbax import checkpoint as ocp

from cpgrl_jax.training import presets

METADATA_FILE = "metadata.json"
NETWORK_CONFIG_FILE = "ppo_network_config.json"
CHECKPOINTS_DIR = "checkpoints"
POLICY_DIR = "policy"  # a run's final policy, beside CHECKPOINTS_DIR
_STAGING_PREFIX = ".staging-"
FORMAT_VERSION = 1

_LOG = logging.getLogger(__name__)

Params = tuple[Any, Any, Any]
"""(normalizer_params, policy_params, value_params) as brax's ppo.train returns."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class CheckpointMetadata:
    """What a checkpoint needs besides its parameters.

    Attributes:
      step: training samples (environment steps over all envs) so far.
      wall_time_s: training wall time accumulated up to `step`, s (over resumed
        segments; time after a segment's last checkpoint is not counted).
      observation_size: observation shape brax built the networks for: `(n,)`,
        or a dict name -> shape for dict observations.
      action_size: action dimension.
      ppo_config: `PPOConfig.to_dict()` of the run.
      env_name: registry name of the training environment ('' if unknown).
      env_config: environment config as a JSON-ready dict.
      format_version: layout version of this checkpoint format.
    """

    step: int
    wall_time_s: float
    observation_size: Any
    action_size: int
    ppo_config: Mapping[str, Any]
    env_name: str = ""
    env_config: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    format_version: int = FORMAT_VERSION

    def to_json(self) -> str:
        """JSON text of the metadata; raises ValueError for non-JSON values."""
        return json.dumps(to_jsonable(dataclasses.asdict(self)), indent=2,
                          sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> CheckpointMetadata:
        """Inverse of `to_json` (shapes come back as tuples).

        Raises:
          ValueError: not JSON, unknown or missing fields, or another format version.
        """
        data = json.loads(text)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        missing = sorted(f.name for f in dataclasses.fields(cls)
                         if f.name not in data and f.default is dataclasses.MISSING
                         and f.default_factory is dataclasses.MISSING)
        if unknown or missing:
            raise ValueError(f"unknown fields {unknown} / missing fields {missing}")
        version = data.get("format_version", FORMAT_VERSION)
        if version != FORMAT_VERSION:
            raise ValueError(f"format version {version}; this code reads version {FORMAT_VERSION}")
        data["observation_size"] = _shape_from_json(data["observation_size"])
        return cls(**data)


def to_jsonable(value: Any, where: str = "value") -> Any:
    """Converts dataclasses, tuples, numpy/jax scalars and arrays to JSON types.

    Args:
      value: a nest of dataclasses, mappings, sequences and scalars.
      where: name used in error messages.

    Returns:
      The same nest made of dict, list, str, int, float, bool and None.

    Raises:
      ValueError: for a value with no JSON form (naming where it sits).
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value, where)
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    if isinstance(value, pathlib.PurePath):
        return str(value)
    if hasattr(value, "shape") and hasattr(value, "dtype"):
        return np.asarray(value).tolist()
    raise ValueError(f"{where} = {value!r} ({type(value).__name__}) cannot be "
                     "stored as JSON metadata; use numbers, strings, sequences, "
                     "dicts or dataclasses of those.")


def _shape_from_json(size: Any) -> Any:
    if isinstance(size, Mapping):
        return {k: _shape_from_json(v) for k, v in size.items()}
    if isinstance(size, list):
        return tuple(size)
    return size


class _ProcessLocalOrbax:
    """Stands in for the `orbax.checkpoint` module inside brax's checkpoint code.

    Everything is orbax's, except that `PyTreeCheckpointer()` returns a
    checkpointer whose only active (and primary) process is the calling one, so
    it neither waits for nor writes on behalf of the other processes.
    """

    def __getattr__(self, name: str) -> Any:
        return getattr(ocp, name)

    @staticmethod
    def PyTreeCheckpointer() -> ocp.Checkpointer:  # pylint: disable=invalid-name
        index = jax.process_index()
        options = ocp.options.MultiprocessingOptions(primary_host=index,
                                                     active_processes={index})
        return ocp.Checkpointer(
            ocp.PyTreeCheckpointHandler(multiprocessing_options=options),
            multiprocessing_options=options)


@contextlib.contextmanager
def _process_local():
    """Makes brax's checkpoint save/load process-local in multi-process runs."""
    if jax.process_count() == 1:
        yield
        return
    with mock.patch.object(brax_checkpoint, "ocp", _ProcessLocalOrbax()):
        yield


def _host_arrays(params: Params) -> Params:
    """`params` as nested dicts of numpy arrays (the tree orbax stores anyway).

    orbax refuses to save process-local `jax.Array`s (what brax's `_unpmap`
    returns) once `jax.process_count() > 1`; flax structs (brax's `UInt64` count)
    turn numpy leaves back into `jax.Array`s, hence the state dicts.
    """
    return tuple(jax.tree.map(np.asarray, serialization.to_state_dict(p))
                 for p in params)


def brax_network_config(metadata: CheckpointMetadata) -> Any:
    """brax's network config (ConfigDict) of the networks `metadata` describes."""
    cfg = presets.PPOConfig.from_dict(metadata.ppo_config)
    return brax_checkpoint.network_config(
        observation_size=metadata.observation_size,
        action_size=metadata.action_size,
        normalize_observations=cfg.normalize_observations,
        network_factory=cfg.network_factory())


def save_checkpoint(path: str | os.PathLike, params: Params,
                    metadata: CheckpointMetadata) -> pathlib.Path:
    """Writes one checkpoint directory at `path` (replacing one already there).

    Args:
      path: the checkpoint directory to create.
      params: (normalizer_params, policy_params, value_params).
      metadata: the run metadata.

    Returns:
      `path` as an absolute Path.
    """
    path = pathlib.Path(path).resolve()  # orbax needs absolute paths
    text = metadata.to_json()
    network_config = brax_network_config(metadata)
    staging = path.parent / f"{_STAGING_PREFIX}{path.name}-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    with _process_local():
        brax_checkpoint.save(staging, metadata.step, _host_arrays(params),
                             network_config, NETWORK_CONFIG_FILE)
    written = staging / f"{metadata.step:012d}"
    (written / METADATA_FILE).write_text(text)
    old = path.parent / f"{_STAGING_PREFIX}{path.name}-old-{os.getpid()}"
    if path.exists():
        path.rename(old)
    written.rename(path)
    shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(staging, ignore_errors=True)
    return path


def save_step(run_dir: str | os.PathLike, params: Params,
              metadata: CheckpointMetadata, keep: int = 3) -> pathlib.Path:
    """Saves `<run_dir>/checkpoints/<metadata.step>/` and keeps the last `keep`.

    Args:
      run_dir: the run directory.
      params: (normalizer_params, policy_params, value_params).
      metadata: the run metadata (its `step` names the directory).
      keep: number of most recent checkpoints to keep (>= 1).

    Returns:
      The new checkpoint directory.
    """
    if keep < 1:
        raise ValueError(f"keep must be >= 1 checkpoint, got {keep}")
    root = pathlib.Path(run_dir) / CHECKPOINTS_DIR
    root.mkdir(parents=True, exist_ok=True)
    for stale in root.glob(f"{_STAGING_PREFIX}*"):
        shutil.rmtree(stale, ignore_errors=True)
    path = save_checkpoint(root / str(metadata.step), params, metadata)
    for old in list_checkpoints(run_dir)[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
    _LOG.info("saved checkpoint %s", path)
    return path


def list_checkpoints(run_dir: str | os.PathLike) -> tuple[pathlib.Path, ...]:
    """Complete checkpoints of a run, oldest (smallest step) first."""
    root = pathlib.Path(run_dir) / CHECKPOINTS_DIR
    if not root.is_dir():
        return ()
    found = [p for p in root.iterdir()
             if p.name.isdigit() and (p / METADATA_FILE).is_file()]
    return tuple(sorted(found, key=lambda p: int(p.name)))


def latest_checkpoint(run_dir: str | os.PathLike) -> pathlib.Path | None:
    """The checkpoint with the largest step in `run_dir`, or None if none."""
    found = list_checkpoints(run_dir)
    return found[-1] if found else None


def load_metadata(path: str | os.PathLike) -> CheckpointMetadata:
    """Reads `metadata.json` of the checkpoint at `path`.

    Raises:
      FileNotFoundError: no checkpoint directory at `path`.
      ValueError: the metadata is missing or unreadable.
    """
    path = pathlib.Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"no checkpoint directory at {path}")
    if not (path / METADATA_FILE).exists() and (path / POLICY_DIR / METADATA_FILE).exists():
        raise FileNotFoundError(f"{path} is a run directory, not a checkpoint: did you mean {path / POLICY_DIR}?")
    try:
        return CheckpointMetadata.from_json((path / METADATA_FILE).read_text())
    except (OSError, ValueError, TypeError, KeyError) as err:
        raise ValueError(f"checkpoint {path} has no valid {METADATA_FILE} (corrupt "
                         f"or not a cpgrl checkpoint): {err!r}") from err


def load_checkpoint(path: str | os.PathLike
                    ) -> tuple[Params, CheckpointMetadata]:
    """Loads parameters and metadata of the checkpoint at `path`.

    Args:
      path: a `checkpoints/<step>/` or `policy/` directory.

    Returns:
      ((normalizer_params, policy_params, value_params), metadata), arrays as
      numpy, ready for brax's `restore_params` or the inference function.

    Raises:
      FileNotFoundError: no checkpoint directory at `path`.
      ValueError: the checkpoint is incomplete or corrupt.
    """
    path = pathlib.Path(path).resolve()  # orbax needs absolute paths
    metadata = load_metadata(path)
    try:
        with _process_local():
            params = brax_checkpoint.load(path)
    except Exception as err:  # orbax raises many types for damaged files.
        raise ValueError(f"checkpoint {path} could not be restored (corrupt or "
                         f"incomplete): {type(err).__name__}: {err}") from err
    if len(params) != 3:
        raise ValueError(f"checkpoint {path} holds {len(params)} parameter sets; "
                         "expected (normalizer, policy, value)")
    return tuple(params), metadata
