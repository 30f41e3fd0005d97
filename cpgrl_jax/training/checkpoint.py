"""Checkpoints of Brax PPO parameters plus run metadata.

A checkpoint is a directory holding

* brax's own PPO checkpoint (orbax pytree of `(normalizer_params,
  policy_params, value_params)` and `ppo_network_config.json`), written by
  `brax.training.checkpoint.save`, so brax's `ppo.checkpoint.load_policy` also
  reads it;
* `metadata.json`: `CheckpointMetadata` (env name and config, PPO config,
  observation/action sizes, step count, wall time, the sha256 of the
  parameters, the config changes a resume accepted);
* in training checkpoints, `optimizer_state/`: brax's optimizer state (Adam's
  moments and step count, the adaptive learning rate), as an orbax pytree of
  its leaves, so a resume continues the same optimisation (`training.train`).

Training checkpoints live in `<run_dir>/checkpoints/<step>/` (the last k kept);
the final policy of a run is `<run_dir>/policy/`, in the same format. Every
checkpoint is written into a staging directory and renamed into place, so a
process killed while saving leaves the previous checkpoints intact and never a
half-written `<step>/`. Loading checks what a rename cannot guarantee: the
parameters' sha256 against the metadata's (flipped bytes, a truncated copy) and
that every parameter is finite; saving refuses non-finite parameters
(`NonFiniteParametersError`), so a diverged run never checkpoints them.

In a multi-process (`jax.distributed`) run, saving and loading touch only the
calling process: orbax's checkpointer otherwise waits at a barrier for every
process, and only process 0 saves (see `training.train`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import json
import logging
import os
import pathlib
import shutil
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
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
SNAPSHOTS_DIR = "snapshots"  # snapshots/<step>/: policies kept along a run (Cadence.snapshot_samples), beside it
OPTIMIZER_DIR = "optimizer_state"  # inside a training checkpoint
LOCK_FILE = ".lock"  # in a run directory while a process trains into it
BROKEN_PREFIX = "broken-"  # checkpoints/broken-<step>-<time>: set aside by a resume that could not load them
_STAGING_PREFIX = ".staging-"
FORMAT_VERSION = 2
READ_VERSIONS = (1, 2)
"""Layouts this code reads: 1 has no parameter hash (its parameters load unverified), 2 records it."""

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
      params_sha256: sha256 of the parameters (`params_digest`), set by `save_checkpoint`; '' in format 1.
      optimizer_sha256: sha256 of the `optimizer_state/` leaves; '' when the checkpoint has none.
      optimizer_treedef: the optimizer state's tree structure (`str(jax.tree.structure(...))`), compared
        with the resumed run's before its state is restored; '' when the checkpoint has none.
      config_changes: the config changes resumes accepted on purpose (`train`'s allow_config_change),
        oldest first: ``{"step": samples at that resume, "changes": {field: {"checkpoint": old,
        "run": new}}}``; `ppo_config` and `env_config` are the latest config.
    """

    step: int
    wall_time_s: float
    observation_size: Any
    action_size: int
    ppo_config: Mapping[str, Any]
    env_name: str = ""
    env_config: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    format_version: int = FORMAT_VERSION
    params_sha256: str = ""
    optimizer_sha256: str = ""
    optimizer_treedef: str = ""
    config_changes: tuple[Mapping[str, Any], ...] = ()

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
        if version not in READ_VERSIONS:
            raise ValueError(f"format version {version}; this code reads version {FORMAT_VERSION} "
                             f"(and {', '.join(map(str, READ_VERSIONS[:-1]))})")
        if version >= 2 and not data.get("params_sha256"):
            raise ValueError(f"format version {version} without params_sha256")
        data["observation_size"] = _shape_from_json(data["observation_size"])
        data["config_changes"] = tuple(data.get("config_changes", ()))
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


_REPORTED_RESTORE_ERRORS: set[str] = set()  # str() of the orbax errors a restore turned into our ValueError
_REPORTED_RESTORE_PATHS: set[str] = set()  # their checkpoints' directories (resolved, with a trailing separator)


def _is_closed_loop_error(unraisable: Any) -> bool:
    exc = getattr(unraisable, "exc_value", None)
    return isinstance(exc, RuntimeError) and str(exc) == "Event loop is closed"


def _is_reported(exc: BaseException | None) -> bool:
    """Whether ``exc`` is the error of a restore already reported, or another read of the same checkpoint that failed
    beside it (tensorstore reads the arrays concurrently; under load several fail before orbax gives up, each with
    its own message naming the checkpoint's directory)."""
    if exc is None:
        return False
    text = str(exc)
    return text in _REPORTED_RESTORE_ERRORS or any(path in text for path in _REPORTED_RESTORE_PATHS)


class _DropReportedAsyncioErrors(logging.Filter):
    """Drops asyncio's "exception was never retrieved" record of an error a restore already reported."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not _is_reported(exc)


def _quiet_closed_loop_errors() -> None:
    """Drops the tracebacks orbax leaves behind a failed restore, once its error has been reported.

    When tensorstore fails to read a damaged checkpoint, its threads still call back into the asyncio
    loop that orbax already closed; Python reports each as an unraisable "RuntimeError: Event loop is
    closed", and asyncio logs the read error again ("Future exception was never retrieved", with its
    traceback) when the abandoned future is collected: tracebacks on stderr after (or among) the one-line
    error of the script. This wraps `sys.unraisablehook` and filters the `asyncio` logger once, for the rest
    of the process, to drop exactly those and pass every other one on.
    """
    previous = sys.unraisablehook
    if getattr(previous, "_cpgrl_quiet", False):
        return

    def hook(unraisable):
        if not (_is_closed_loop_error(unraisable) or _is_reported(getattr(unraisable, "exc_value", None))):
            previous(unraisable)

    hook._cpgrl_quiet = True  # type: ignore[attr-defined]
    sys.unraisablehook = hook
    logging.getLogger("asyncio").addFilter(_DropReportedAsyncioErrors())


def _restore_error(what: str, path: pathlib.Path, err: Exception) -> ValueError:
    """Our one-line error for an orbax restore that failed; its later echoes are dropped (above)."""
    _REPORTED_RESTORE_ERRORS.add(str(err))
    return ValueError(f"{what} {path} could not be restored (corrupt or incomplete): {type(err).__name__}: {err}")


@contextlib.contextmanager
def _restoring(what: str, path: pathlib.Path) -> Iterator[None]:
    """An orbax restore of ``path``: any exception becomes ``_restore_error``'s one-line ValueError, and asyncio's
    echoes of failed reads of ``path`` are dropped from the start of the restore (they can come before its error
    does), for good if it fails."""
    _quiet_closed_loop_errors()
    key = str(pathlib.Path(path).resolve()) + os.sep
    _REPORTED_RESTORE_PATHS.add(key)
    try:
        yield
    except Exception as err:  # orbax raises many types for damaged files.
        raise _restore_error(what, path, err) from err
    _REPORTED_RESTORE_PATHS.discard(key)


def _host_arrays(params: Params) -> Params:
    """`params` as nested dicts of numpy arrays (the tree orbax stores anyway).

    orbax refuses to save process-local `jax.Array`s (what brax's `_unpmap`
    returns) once `jax.process_count() > 1`; flax structs (brax's `UInt64` count)
    turn numpy leaves back into `jax.Array`s, hence the state dicts.
    """
    return tuple(jax.tree.map(np.asarray, serialization.to_state_dict(p))
                 for p in params)


class NonFiniteParametersError(ValueError):
    """Parameters hold NaN or inf: training diverged (or a checkpoint records a diverged run)."""


def _canonical_leaves(tree: Any) -> list[tuple[str, np.ndarray]]:
    """(path, array) of every leaf of `tree` in its state-dict form, sorted by path: the same for the
    params brax returns, `_host_arrays` of them and what `brax_checkpoint.load` restores."""
    state = serialization.to_state_dict(tree)
    if isinstance(tree, (tuple, list)):
        state = {str(i): serialization.to_state_dict(t) for i, t in enumerate(tree)}
    flat = jax.tree_util.tree_flatten_with_path(state)[0]
    leaves = [("/".join(str(getattr(k, "key", getattr(k, "idx", k))) for k in path), np.asarray(leaf))
              for path, leaf in flat]
    return sorted(leaves, key=lambda item: item[0])


def params_digest(tree: Any) -> str:
    """sha256 (hex) of a parameter tree: every leaf's path, dtype, shape and bytes, in path order."""
    digest = hashlib.sha256()
    for path, leaf in _canonical_leaves(tree):
        digest.update(f"{path}|{leaf.dtype.str}|{leaf.shape}|".encode())
        digest.update(np.ascontiguousarray(leaf).tobytes())
    return digest.hexdigest()


def non_finite_leaves(tree: Any) -> list[str]:
    """Paths of the floating-point leaves of `tree` that hold NaN or inf."""
    return [path for path, leaf in _canonical_leaves(tree)
            if np.issubdtype(leaf.dtype, np.floating) and not np.all(np.isfinite(leaf))]


def check_finite_params(params: Any, what: str) -> None:
    """Raises NonFiniteParametersError naming `what` and the bad leaves unless every parameter is finite."""
    bad = non_finite_leaves(params)
    if bad:
        shown = ", ".join(bad[:4]) + (f" and {len(bad) - 4} more" if len(bad) > 4 else "")
        raise NonFiniteParametersError(f"{what}: non-finite parameters (NaN or inf in {shown}); training diverged")


def brax_network_config(metadata: CheckpointMetadata) -> Any:
    """brax's network config (ConfigDict) of the networks `metadata` describes."""
    cfg = presets.PPOConfig.from_dict(metadata.ppo_config)
    return brax_checkpoint.network_config(
        observation_size=metadata.observation_size,
        action_size=metadata.action_size,
        normalize_observations=cfg.normalize_observations,
        network_factory=cfg.network_factory())


def _pytree_checkpointer() -> ocp.Checkpointer:
    """orbax's PyTreeCheckpointer, process-local in a multi-process run (`_ProcessLocalOrbax`)."""
    if jax.process_count() == 1:
        return ocp.PyTreeCheckpointer()
    return _ProcessLocalOrbax.PyTreeCheckpointer()


def save_checkpoint(path: str | os.PathLike, params: Params,
                    metadata: CheckpointMetadata,
                    optimizer_state: Sequence[np.ndarray] | None = None,
                    optimizer_treedef: str = "") -> pathlib.Path:
    """Writes one checkpoint directory at `path` (replacing one already there).

    Args:
      path: the checkpoint directory to create.
      params: (normalizer_params, policy_params, value_params).
      metadata: the run metadata (its hashes are filled in here).
      optimizer_state: the leaves of brax's optimizer state (host arrays), or None for none.
      optimizer_treedef: their tree structure, `str(jax.tree.structure(state))`.

    Returns:
      `path` as an absolute Path.

    Raises:
      NonFiniteParametersError: a parameter is NaN or inf (nothing is written).
    """
    path = pathlib.Path(path).resolve()  # orbax needs absolute paths
    host = _host_arrays(params)
    check_finite_params(host, f"refusing to save checkpoint {path}")
    leaves = None if optimizer_state is None else [np.asarray(x) for x in optimizer_state]
    metadata = dataclasses.replace(
        metadata, format_version=FORMAT_VERSION, params_sha256=params_digest(host),
        optimizer_sha256="" if leaves is None else params_digest(leaves),
        optimizer_treedef="" if leaves is None else optimizer_treedef)
    text = metadata.to_json()
    network_config = brax_network_config(metadata)
    if not path.exists():  # a save killed between its two renames left the previous copy aside: put it back
        for previous in path.parent.glob(f"{_STAGING_PREFIX}{path.name}-old-*"):
            previous.rename(path)
            break
    for stale in path.parent.glob(f"{_STAGING_PREFIX}{path.name}-*"):  # of a killed save (one writer: run_lock)
        shutil.rmtree(stale, ignore_errors=True)
    staging = path.parent / f"{_STAGING_PREFIX}{path.name}-{os.getpid()}"
    with _process_local():
        brax_checkpoint.save(staging, metadata.step, host, network_config, NETWORK_CONFIG_FILE)
    written = staging / f"{metadata.step:012d}"
    if leaves is not None:
        _pytree_checkpointer().save(written / OPTIMIZER_DIR, {f"{i:05d}": x for i, x in enumerate(leaves)},
                                    force=True)
    (written / METADATA_FILE).write_text(text)
    old = path.parent / f"{_STAGING_PREFIX}{path.name}-old-{os.getpid()}"
    if path.exists():
        path.rename(old)
    written.rename(path)
    shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(staging, ignore_errors=True)
    return path


def save_step(run_dir: str | os.PathLike, params: Params,
              metadata: CheckpointMetadata, keep: int = 3,
              optimizer_state: Sequence[np.ndarray] | None = None,
              optimizer_treedef: str = "") -> pathlib.Path:
    """Saves `<run_dir>/checkpoints/<metadata.step>/` and keeps the last `keep`.

    Args:
      run_dir: the run directory.
      params: (normalizer_params, policy_params, value_params).
      metadata: the run metadata (its `step` names the directory).
      keep: number of most recent checkpoints to keep (>= 1).
      optimizer_state, optimizer_treedef: see `save_checkpoint`.

    Returns:
      The new checkpoint directory.
    """
    if keep < 1:
        raise ValueError(f"keep must be >= 1 checkpoint, got {keep}")
    root = pathlib.Path(run_dir) / CHECKPOINTS_DIR
    root.mkdir(parents=True, exist_ok=True)
    for stale in root.glob(f"{_STAGING_PREFIX}*"):
        shutil.rmtree(stale, ignore_errors=True)
    path = save_checkpoint(root / str(metadata.step), params, metadata, optimizer_state, optimizer_treedef)
    for old in list_checkpoints(run_dir)[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
    _LOG.info("saved checkpoint %s", path)
    return path


def save_snapshot(run_dir: str | os.PathLike, params: Params, metadata: CheckpointMetadata) -> pathlib.Path:
    """Saves `<run_dir>/snapshots/<metadata.step>/`: the policy at that step, loadable as a `policy/` is (no
    optimizer state, so not a point to resume from), kept for the run's life. Returns its directory."""
    path = save_checkpoint(pathlib.Path(run_dir) / SNAPSHOTS_DIR / str(metadata.step), params, metadata)
    _LOG.info("saved policy snapshot %s", path)
    return path


def list_snapshots(run_dir: str | os.PathLike) -> tuple[pathlib.Path, ...]:
    """A run's complete policy snapshots (`save_snapshot`), oldest first."""
    return list_checkpoints(run_dir, SNAPSHOTS_DIR)


def list_checkpoints(run_dir: str | os.PathLike, kind: str = CHECKPOINTS_DIR) -> tuple[pathlib.Path, ...]:
    """Complete checkpoints of a run (those under `kind`: CHECKPOINTS_DIR or SNAPSHOTS_DIR), oldest (smallest
    step) first."""
    root = pathlib.Path(run_dir) / kind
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
    with _restoring("checkpoint", path), _process_local():
        params = brax_checkpoint.load(path)
    if len(params) != 3:
        raise ValueError(f"checkpoint {path} holds {len(params)} parameter sets; "
                         "expected (normalizer, policy, value)")
    params = tuple(params)
    if metadata.params_sha256:
        got = params_digest(params)
        if got != metadata.params_sha256:
            raise ValueError(f"checkpoint {path} is corrupt: its parameters' sha256 {got[:16]}... differs from "
                             f"the {metadata.params_sha256[:16]}... recorded when it was saved")
    else:
        _LOG.info("checkpoint %s predates parameter hashes (format %d): its parameters load unverified", path,
                  metadata.format_version)
    check_finite_params(params, f"checkpoint {path}")
    return params, metadata


def load_optimizer_state(path: str | os.PathLike, metadata: CheckpointMetadata) -> list[np.ndarray] | None:
    """The optimizer-state leaves of the training checkpoint at `path` (verified against
    `metadata.optimizer_sha256`), or None when it holds none.

    Raises:
      ValueError: the optimizer state is missing, unreadable or corrupt.
    """
    if not metadata.optimizer_sha256:
        return None
    path = pathlib.Path(path).resolve() / OPTIMIZER_DIR
    with _restoring("optimizer state", path):
        checkpointer = _pytree_checkpointer()
        item = checkpointer.metadata(path).item_metadata
        restore_args = jax.tree.map(lambda _: ocp.RestoreArgs(restore_type=np.ndarray), item)
        tree = checkpointer.restore(path, ocp.args.PyTreeRestore(restore_args=restore_args), item=None)
        leaves = [np.asarray(tree[name]) for name in sorted(tree)]
    if params_digest(leaves) != metadata.optimizer_sha256:
        raise ValueError(f"optimizer state {path} is corrupt: its sha256 differs from the one recorded when "
                         "it was saved")
    return leaves


def set_aside(path: str | os.PathLike) -> pathlib.Path:
    """Renames an unloadable `checkpoints/<step>/` to `checkpoints/broken-<step>-<unix time>/` (kept for
    inspection, no longer listed); returns the new path."""
    path = pathlib.Path(path)
    target = path.with_name(f"{BROKEN_PREFIX}{path.name}-{int(time.time())}")
    path.rename(target)
    return target


@contextlib.contextmanager
def run_lock(run_dir: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Holds `<run_dir>/.lock` (an exclusive `fcntl.flock`) while a process trains into `run_dir`.

    The kernel drops the lock when the process ends, however it ends (SIGKILL included), so no stale
    lock outlives a killed run. Where `fcntl` is missing (Windows) nothing is locked. A lock on a
    network filesystem holds only as far as that filesystem implements `flock`.

    Raises:
      ValueError: another process holds the lock (its pid, as it wrote it, is named).
    """
    try:
        import fcntl  # pylint: disable=import-outside-toplevel
    except ImportError:  # not POSIX
        yield pathlib.Path(run_dir) / LOCK_FILE
        return
    path = pathlib.Path(run_dir) / LOCK_FILE
    with open(path, "a+", encoding="utf-8") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "unknown"
            raise ValueError(f"{run_dir} is in use: another process (pid {holder}) is training into it "
                             f"(lock {path}); wait for it to end or use another run directory") from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        try:
            yield path
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
