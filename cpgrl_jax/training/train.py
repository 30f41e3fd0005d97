"""Brax PPO training with checkpoints, resume, CSV metrics and a progress line.

`train` runs `brax.training.agents.ppo.train.train` unchanged, plugged in
through its callbacks:

* `wrap_env_fn=wrap_for_training` (`autoreset.py`): brax's training wrappers, but
  the auto-reset calls the env's own `reset` with a fresh key, so per-episode
  randomisation (commands, CPG initial states, terrain) is redrawn every episode,
  and resets only the envs that are done;
* `policy_params_fn`: a checkpoint `<run_dir>/checkpoints/<step>/` at brax's reports
  (after each of the `ppo_cfg.num_evals - 1` training intervals) as the `cadence`
  says (`training.cadence`: every report, the default, or on a wall-clock interval),
  and always at the run's last report and where a time limit stops the call;
* brax's evaluator runs only where the cadence asks for it (every report by default;
  a share of the wall time otherwise), `cadence.evaluations_on_request`;
* `progress_fn`: a row of `<run_dir>/metrics.csv` and the progress line after
  every report (`eval/...` columns where it evaluated); the same row goes to each of
  `loggers` (`training.loggers`: TensorBoard, wandb).

A killed run loses at most the work since its last checkpoint: call `train`
again with `resume=True` (same `run_dir`, same config; `num_timesteps` may grow).
A resume refuses a config that differs from the checkpoint's (the differing fields
named) unless `allow_config_change=True`, which the metadata then records; it
falls back to the newest checkpoint that loads intact (hash and finiteness
checked, `checkpoint.load_checkpoint`) when the latest does not, and restores
brax's optimizer state (Adam's moments, the adaptive learning rate) besides the
parameters (`_BraxStateHook`). One process at a time trains into a run directory
(`checkpoint.run_lock`).

Devices and processes: brax pmaps the training over every local device and, after
`jax.distributed.initialize`, over every process; `num_envs` is split evenly
over `jax.device_count()` devices. Every process runs `train` with the same
arguments; only process 0 writes (checkpoints, metrics.csv, policy/, progress
line). On resume every process reads the latest checkpoint of `run_dir`, which
must therefore be the same directory for all of them (a shared filesystem);
`train` checks that they all start from the same step.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import logging
import math
import os
import pathlib
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any
from unittest import mock

import jax
import numpy as np
from brax.envs.base import Env
from brax.training.agents.ppo import networks as ppo_networks
from brax.training.agents.ppo import train as ppo_train
from jax.experimental import multihost_utils

from cpgrl_jax import validation
from cpgrl_jax.training import checkpoint as ckpt
from cpgrl_jax.training import compat
from cpgrl_jax.training.autoreset import RESET_RNG_KEY, wrap_for_training
from cpgrl_jax.training.cadence import EVERY_REPORT, Cadence, Schedule, evaluations_on_request, snapshot_due
from cpgrl_jax.training import policy as policy_lib
from cpgrl_jax.training.presets import PPOConfig

METRICS_FILE = "metrics.csv"
_REWARD_KEY = "eval/episode_reward"
_EVAL_TIME_KEY = "eval/epoch_eval_time"  # brax: one evaluation's wall time, s
_DROPPED_METRICS = ("training/sps",)  # brax's value is off by num_resets_per_eval.
_TRAIN_EPISODE_PREFIX = "episode/"  # brax's training-episode logger (PPOConfig.log_training_metrics)
_TRAIN_EPISODE_RENAMES = {"sum_reward": "episode_reward", "length": "avg_episode_length"}
_FIRST_COLUMNS = ("step", "wall_time_s", "steps_per_s")
RESUMABLE_PPO_FIELDS = frozenset({"num_timesteps", "num_evals", "num_eval_envs", "deterministic_eval",
                                  "log_training_metrics"})
"""PPOConfig fields a resume may change without `allow_config_change`: how long the run goes and how it is
evaluated and logged, not what it trains."""
OPTIMIZER_FIELDS = ("learning_rate", "learning_rate_schedule", "max_grad_norm")
"""PPOConfig fields that build brax's optimizer: a resume that changes one (allowed on purpose) starts the
optimizer state afresh instead of restoring the checkpoint's."""

_LOG = logging.getLogger(__name__)
__all__ = ["OPTIMIZER_FIELDS", "RESET_RNG_KEY", "RESUMABLE_PPO_FIELDS", "TrainResult", "brax_kwargs",
           "config_differences", "is_training_episode_report", "train", "wrap_for_training"]


# --------------------------------------------------------------------------
# Metrics file and progress line.
# --------------------------------------------------------------------------


class _MetricsCsv:
    """`metrics.csv`, rewritten atomically after every row."""

    def __init__(self, path: pathlib.Path, keep_before_step: float):
        self.path = path
        self.rows: list[dict[str, Any]] = []
        if keep_before_step > 0 and path.is_file():
            with path.open(newline="") as f:
                self.rows = [r for r in csv.DictReader(f)
                             if float(r["step"]) < keep_before_step]

    def append(self, row: Mapping[str, Any]) -> None:
        self.rows.append(dict(row))
        names = {k for r in self.rows for k in r} - set(_FIRST_COLUMNS)
        columns = list(_FIRST_COLUMNS) + sorted(names)
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, columns, restval="")
            writer.writeheader()
            writer.writerows(self.rows)
        os.replace(tmp, self.path)


class _Progress:
    """Progress line (tqdm when available and enabled) plus an INFO log line."""

    def __init__(self, enabled: bool, total: int, initial: int):
        self._total = total
        self._bar = None
        if enabled:
            try:
                import tqdm  # pylint: disable=import-outside-toplevel
            except ImportError:
                _LOG.warning("tqdm is not installed; progress goes to the log only")
            else:
                self._bar = tqdm.tqdm(
                    total=total, initial=initial, unit="step", unit_scale=True,
                    dynamic_ncols=True,
                    bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]")

    def update(self, step: int, steps_per_s: float, reward: float) -> None:
        eta = math.nan
        if steps_per_s > 0:
            eta = max(self._total - step, 0) / steps_per_s
        eta_text = "?" if math.isnan(eta) else _format_seconds(eta)
        reward_text = f"reward {reward:.4g}, " if math.isfinite(reward) else ""  # none: no evaluation here
        text = f"{steps_per_s:,.0f} steps/s, {reward_text}ETA {eta_text}"
        _LOG.info("step %d/%d: %s", step, self._total, text)
        if self._bar is not None:
            self._bar.n = min(step, self._total)
            self._bar.set_postfix_str(text, refresh=False)
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _format_seconds(seconds: float) -> str:
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours:d}:{minutes:02d}:{secs:02d}"


# --------------------------------------------------------------------------
# Training session.
# --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainResult:
    """What `train` produced.

    Attributes:
      run_dir: the run directory.
      policy_path: `<run_dir>/policy/`, the final policy (`load_policy` reads it).
      checkpoint_paths: the kept `<run_dir>/checkpoints/<step>/`, oldest first.
      metrics_path: `<run_dir>/metrics.csv`.
      final_metrics: the last metrics row (step, wall_time_s, steps_per_s,
        'eval/...' and 'training/...' values).
      num_samples: samples trained in total, resumed segments included.
      start_step: samples already trained when this call started (0 if fresh).
      wall_time_s: wall time of this call, s.
      total_wall_time_s: training wall time over all segments, s (earlier calls
        counted up to the checkpoint this call resumed from).
      resumed_from: checkpoint this call resumed from, or None.
      initialized_from: policy/checkpoint whose parameters a fresh run started
        from (`train`'s `init_from`), or None.
      make_policy: brax's `make_policy(params, deterministic)`.
      params: final (normalizer_params, policy_params, value_params).
      complete: False when `time_limit_s` stopped the call before
        `num_timesteps` (the policy is then the last checkpoint's; resume to go on).
      first_interval_s: wall time from the start of this call to its first
        report (setup, compilation, the step-0 evaluation if the cadence has one
        and one training interval), s; None when the call reached none. What
        another call of this kind needs at least: the time limit is checked only
        at reports.
      optimizer_restored: this call resumed with the checkpoint's optimizer
        state (Adam's moments, the adaptive learning rate) instead of a fresh one.
    """

    run_dir: pathlib.Path
    policy_path: pathlib.Path
    checkpoint_paths: tuple[pathlib.Path, ...]
    metrics_path: pathlib.Path
    final_metrics: Mapping[str, float]
    num_samples: int
    start_step: int
    wall_time_s: float
    total_wall_time_s: float
    resumed_from: pathlib.Path | None
    initialized_from: pathlib.Path | None = None
    make_policy: Callable[..., Any] = dataclasses.field(repr=False,
                                                        compare=False)
    params: ckpt.Params = dataclasses.field(repr=False, compare=False)
    complete: bool = True
    first_interval_s: float | None = None
    optimizer_restored: bool = False


def is_training_episode_report(metrics: Mapping[str, Any]) -> bool:
    """Whether a brax `progress_fn` call is the training-episode logger's (not an evaluation)."""
    return any(k.startswith(_TRAIN_EPISODE_PREFIX) for k in metrics)


class _TimeLimitReached(Exception):
    """Raised from brax's `policy_params_fn` to end a call at its time limit."""


def _drop_brax_episode_log(record: logging.LogRecord) -> bool:
    """Root-logger filter: brax's training-episode logger prints every report as a block of
    INFO lines; metrics.csv holds the same numbers (train/ columns)."""
    return not (record.funcName == "log_metrics"
                and record.pathname.endswith(os.path.join("brax", "training", "logger.py")))


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Start:
    """Where a call starts: from scratch or from a checkpoint."""

    step: int = 0
    wall_time_s: float = 0.0
    params: ckpt.Params | None = None
    path: pathlib.Path | None = None
    init_path: pathlib.Path | None = None
    optimizer_state: list[np.ndarray] | None = None  # leaves to restore, see _BraxStateHook
    optimizer_treedef: str = ""
    config_changes: tuple[Mapping[str, Any], ...] = ()


class _BraxStateHook:
    """brax's optimizer state between training epochs: read after each epoch, set before the first.

    brax's `ppo.train` keeps its `TrainingState` (optimizer state, parameters, normaliser) inside the
    training loop and hands callbacks the parameters only; `restore_params` restores those, never the
    optimizer state. Its loop passes the state through the module function `_strip_weak_type` before and
    after every epoch (`training_epoch_with_timing`), so `train` swaps that function for this object
    while brax runs: it records the state after each epoch (the checkpoint's `policy_params_fn` comes
    next, before the next epoch donates the arrays) and, when resuming, replaces the optimizer state
    entering the first epoch with the checkpoint's (replicated over the devices as brax's own).
    This reaches into a private name of brax 0.14.2: `available()` says whether this brax has it;
    without it training runs as before, with the optimizer state neither saved nor restored.
    """

    def __init__(self, restore: list[np.ndarray] | None = None, treedef: str = ""):
        self._original = getattr(ppo_train, "_strip_weak_type", None)
        self._restore, self._treedef = restore, treedef
        self.restored = False  # the checkpoint's optimizer state went into the first epoch
        self._latest: Any = None  # TrainingState after the latest epoch (device arrays, one copy per device)

    @staticmethod
    def available() -> bool:
        return callable(getattr(ppo_train, "_strip_weak_type", None)) and hasattr(ppo_train, "TrainingState")

    def __call__(self, tree: Any) -> Any:
        out = self._original(tree)
        if not (isinstance(out, tuple) and out and isinstance(out[0], ppo_train.TrainingState)):
            return out
        if len(out) == 3:  # (training_state, env_state, metrics) after an epoch
            self._latest = out[0]
        elif len(out) == 2 and self._restore is not None and not self.restored:  # into the first epoch
            self.restored = True
            out = self._original((self._with_restored(out[0]), out[1]))
        return out

    def _with_restored(self, state: Any) -> Any:
        target = state.optimizer_state
        leaves, treedef = jax.tree.flatten(target)
        want = [(tuple(x.shape[1:]), np.dtype(x.dtype)) for x in leaves]
        got = [(tuple(x.shape), np.dtype(x.dtype)) for x in self._restore]
        if str(treedef) != self._treedef or want != got:
            _LOG.warning("the checkpoint's optimizer state does not fit this run's optimizer (another brax or "
                         "optax version?); Adam's moments and the learning rate start afresh")
            return state
        devices = jax.local_devices()[:leaves[0].shape[0]]
        restored = jax.device_put_replicated(jax.tree.unflatten(treedef, self._restore), devices)
        return state.replace(optimizer_state=restored)

    def optimizer_state(self) -> tuple[list[np.ndarray], str] | None:
        """(host leaves of the latest epoch's optimizer state, their tree structure), or None before one."""
        if self._latest is None:
            return None
        leaves, treedef = jax.tree.flatten(self._latest.optimizer_state)
        return [np.asarray(x[0]) for x in leaves], str(treedef)  # copy 0: brax's _unpmap

    @contextlib.contextmanager
    def installed(self) -> Iterator[_BraxStateHook]:
        if not self.available():
            _LOG.warning("brax.training.agents.ppo.train has no _strip_weak_type/TrainingState: the optimizer "
                         "state is neither saved nor restored (resumes restart Adam and the learning rate)")
            yield self
            return
        with mock.patch.object(ppo_train, "_strip_weak_type", self):
            yield self


class _Session:
    """State shared by brax's callbacks during one `train` call."""

    def __init__(self, *, run_dir, cfg, start, env_name, env_config,
                 action_size, progress, keep, keep_rows_before,
                 time_limit_s=None, hook=None, loggers=(), cadence=EVERY_REPORT, planned_steps=0,
                 eval_epochs=1.0):
        self.run_dir, self.cfg, self.start = run_dir, cfg, start
        self.hook = hook or _BraxStateHook()
        self.env_name, self.env_config = env_name, env_config
        self.action_size, self.keep = action_size, keep
        self.t0 = time.monotonic()
        self.time_limit_s = time_limit_s
        self.schedule = Schedule(cadence, self.t0, time_limit_s, eval_epochs=eval_epochs)
        self.last_snapshot = start.step  # cadence.snapshot_due's `last` until this call keeps one
        self.planned_steps = planned_steps  # brax's num_timesteps of this call: its last report's step
        self.stop_params: ckpt.Params | None = None  # set when the time limit ends this call
        self.last_step = start.step
        self.last_report: tuple[int, float] | None = None
        self.train_metrics: dict[str, float] = {}  # latest training-episode means, merged into rows
        self.csv = _MetricsCsv(run_dir / METRICS_FILE, keep_rows_before)
        self.progress = _Progress(progress, cfg.num_timesteps, start.step)
        self.loggers = tuple(loggers)  # training.loggers.ScalarLogger: each gets every metrics.csv row

    def wall_time(self) -> float:
        return self.start.wall_time_s + time.monotonic() - self.t0

    def metadata(self, step: int, params: ckpt.Params) -> ckpt.CheckpointMetadata:
        obs_size = jax.tree.map(lambda x: tuple(x.shape), params[0].mean)
        return ckpt.CheckpointMetadata(
            step=step, wall_time_s=self.wall_time(), observation_size=obs_size,
            action_size=self.action_size, ppo_config=self.cfg.to_dict(),
            env_name=self.env_name, env_config=self.env_config,
            config_changes=self.start.config_changes)

    def on_params(self, step: int, make_policy: Any, params: ckpt.Params) -> None:
        """brax `policy_params_fn`: a report; checkpoints (and sets up the evaluation after it) as the schedule says.

        Every report checks that the parameters are finite, whether it checkpoints or not.
        """
        del make_policy
        if jax.process_index() != 0:  # not the writer.
            return
        if step == 0:  # nothing new: brax's call after its initial evaluation.
            self.schedule.training_starts(time.monotonic())
            return
        self.last_step = self.start.step + int(step)
        decision = self.schedule.report(time.monotonic(), last=int(step) >= self.planned_steps)
        try:
            if decision.checkpoint:
                t_save = time.monotonic()
                self._save(params)
                self.schedule.checkpointed(t_save, time.monotonic())
            else:
                ckpt.check_finite_params(params, f"parameters at step {self.last_step}")
            if snapshot_due(self.last_step, self.last_snapshot, self.schedule.cadence.snapshot_samples):
                ckpt.save_snapshot(self.run_dir, params, self.metadata(self.last_step, params))
                self.last_snapshot = self.last_step
        except ckpt.NonFiniteParametersError as err:
            latest = ckpt.latest_checkpoint(self.run_dir)
            raise ckpt.NonFiniteParametersError(
                f"training diverged by step {self.last_step}: {err}. Nothing was saved for this step; "
                + (f"the latest checkpoint ({latest}) holds finite parameters and a resume continues from it "
                   "(e.g. with a lower learning_rate, allowed on purpose)" if latest else
                   "no checkpoint was saved before it")) from None
        if decision.stop:
            _LOG.info("time limit: another training interval (~%.0f s) would end after %.0f s; stopping "
                      "at step %d (resume to go on)", self.schedule.epoch_s, self.time_limit_s, self.last_step)
            self.stop_params = params  # on_progress, which brax calls next, stops after writing the row

    def _save(self, params: ckpt.Params) -> None:
        optimizer = self.hook.optimizer_state()
        ckpt.save_step(self.run_dir, params, self.metadata(self.last_step, params), keep=self.keep,
                       optimizer_state=None if optimizer is None else optimizer[0],
                       optimizer_treedef="" if optimizer is None else optimizer[1])

    def on_progress(self, step: int, metrics: Mapping[str, Any]) -> None:
        """brax `progress_fn`: one metrics row and a progress update.

        brax also calls it (inside training, through a host callback) with the means of the
        training envs' last finished episodes; those are kept as ``train/...`` columns of the next
        row, named as the evaluation's (``train/episode_<metric>`` is an episode sum).
        """
        if jax.process_index() != 0:
            return
        if is_training_episode_report(metrics):
            self.train_metrics = {}
            for key, value in metrics.items():
                name = key[len(_TRAIN_EPISODE_PREFIX):]
                if key.startswith(_TRAIN_EPISODE_PREFIX) and name != "sps":
                    name = _TRAIN_EPISODE_RENAMES.get(name, f"episode_{name}")
                    self.train_metrics[f"train/{name}"] = float(value)
            return
        step = self.start.step + int(step)
        wall = self.wall_time()
        rate = math.nan
        if self.last_report is not None and wall > self.last_report[1]:
            rate = (step - self.last_report[0]) / (wall - self.last_report[1])
        self.last_report = (step, wall)
        row = {"step": step, "wall_time_s": wall, "steps_per_s": rate}
        row.update({k: float(v) for k, v in metrics.items()
                    if k not in _DROPPED_METRICS})
        row.update(self.train_metrics)
        self.csv.append(row)
        for logger in self.loggers:
            logger.write(step, row)
        self.progress.update(step, rate, row.get(_REWARD_KEY, math.nan))
        if self.stop_params is not None:
            raise _TimeLimitReached


def _check_devices(cfg: PPOConfig) -> None:
    """Raises ValueError unless num_envs splits evenly over all devices."""
    devices = jax.local_device_count() * jax.process_count()
    if cfg.num_envs % devices:
        raise ValueError(
            f"num_envs ({cfg.num_envs}) must be a multiple of the number of "
            f"devices ({devices} = {jax.local_device_count()} local x "
            f"{jax.process_count()} process(es)); brax gives each device "
            "num_envs / devices environments. Pick num_envs divisible by "
            f"{devices}.")


def _check_episode_length(cfg: PPOConfig, *envs: Env | None) -> None:
    """Raises ValueError when an env's own ``config.episode_length`` (its curriculum counts episodes by it)
    differs from the one brax truncates episodes at."""
    for env in envs:
        own = getattr(getattr(env, "config", None), "episode_length", None)
        if own is not None and own != cfg.episode_length:
            raise ValueError(f"the env's config.episode_length ({own}) differs from the PPO config's "
                             f"episode_length ({cfg.episode_length}), at which brax truncates its episodes; "
                             "set both to the same number of policy steps")


def _check_same_start(start: _Start, run_dir: pathlib.Path) -> None:
    """Raises ValueError (on every process) unless all resume from one step."""
    if jax.process_count() == 1:
        return
    high, low = divmod(start.step, 2**31)  # int32 halves: x64 may be off.
    got = multihost_utils.process_allgather(np.array([high, low], np.int32))
    steps = [int(h) * 2**31 + int(lo) for h, lo in np.asarray(got).reshape(-1, 2)]
    if len(set(steps)) > 1:
        raise ValueError(
            f"the processes would resume {run_dir} from different steps "
            f"(per process: {steps}); every process must see the same run_dir "
            "(a shared filesystem, or copy process 0's checkpoints/ to every "
            "host before resuming).")


def _shape(size: Any) -> Any:
    """An observation size (int, shape or dict of shapes) as tuples of ints, for comparing."""
    if isinstance(size, Mapping):
        return {k: _shape(v) for k, v in size.items()}
    return tuple(int(n) for n in np.atleast_1d(size))


def _check_compatible(meta: ckpt.CheckpointMetadata, cfg: PPOConfig,
                      env_name: str, action_size: int, observation_size: Any,
                      path, verb: str = "resume from") -> None:
    """Raises ValueError if the checkpoint's networks/env differ from the run's."""
    saved = PPOConfig.from_dict(meta.ppo_config)
    fields = ("policy_hidden_layer_sizes", "value_hidden_layer_sizes",
              "activation", "distribution", "normalize_observations",
              "policy_obs_key", "value_obs_key")
    diffs = [f"{f}: checkpoint {getattr(saved, f)!r} vs run {getattr(cfg, f)!r}"
             for f in fields if getattr(saved, f) != getattr(cfg, f)]
    if meta.action_size != action_size:
        diffs.append(f"action_size: checkpoint {meta.action_size} vs env "
                     f"{action_size}")
    if observation_size is not None and _shape(meta.observation_size) != _shape(observation_size):
        diffs.append(f"observation_size: checkpoint {_shape(meta.observation_size)} vs env "
                     f"{_shape(observation_size)}")
    if env_name and meta.env_name and env_name != meta.env_name:
        diffs.append(f"env_name: checkpoint {meta.env_name!r} vs run {env_name!r}")
    if diffs:
        raise ValueError(f"cannot {verb} {path}: " + "; ".join(diffs))


def _leaf_differences(saved: Any, current: Any, where: str) -> dict[str, tuple[Any, Any]]:
    """Paths (``where.key...``) whose JSON values differ; keys only one side has are left out."""
    if isinstance(saved, Mapping) and isinstance(current, Mapping):
        out: dict[str, tuple[Any, Any]] = {}
        for key in sorted(set(saved) & set(current)):
            out.update(_leaf_differences(saved[key], current[key], f"{where}.{key}"))
        return out
    return {} if saved == current else {where: (saved, current)}


def config_differences(meta: ckpt.CheckpointMetadata, cfg: PPOConfig,
                       env_config: Mapping[str, Any]) -> dict[str, tuple[Any, Any]]:
    """The config fields a resume of `meta`'s checkpoint under (`cfg`, `env_config`) would change.

    Returns:
      ``{"ppo_config.<field>" or "env_config.<path>": (checkpoint value, run value)}`` (JSON forms), leaving
      out RESUMABLE_PPO_FIELDS and fields that only one side knows (a field added to a config class since
      the checkpoint was written, or an env_config the caller did not give).
    """
    saved_ppo = {k: v for k, v in ckpt.to_jsonable(meta.ppo_config).items() if k not in RESUMABLE_PPO_FIELDS}
    diffs = _leaf_differences(saved_ppo, ckpt.to_jsonable(cfg.to_dict()), "ppo_config")
    diffs.update(_leaf_differences(ckpt.to_jsonable(meta.env_config), ckpt.to_jsonable(env_config), "env_config"))
    return diffs


def _accepted_changes(meta: ckpt.CheckpointMetadata, cfg: PPOConfig, env_config: Mapping[str, Any],
                      allow_config_change: bool, path: pathlib.Path) -> tuple[Mapping[str, Any], ...]:
    """The checkpoint's config_changes, plus this resume's when it changes the config on purpose.

    Raises:
      ValueError: the config differs and `allow_config_change` is False (the fields named).
    """
    if not env_config:
        _LOG.warning("no env_config given: the env config of %s is not compared with this run's", path)
    diffs = config_differences(meta, cfg, env_config)
    if not diffs:
        return tuple(meta.config_changes)
    text = "; ".join(f"{name}: checkpoint {old!r} vs run {new!r}" for name, (old, new) in diffs.items())
    if not allow_config_change:
        raise ValueError(f"cannot resume {path} (step {meta.step}) under another config: {text}. Repeat the "
                         "run's own command, or pass --allow_config_change (allow_config_change=True) to go on "
                         "under the new config on purpose (recorded in the checkpoint metadata)")
    _LOG.warning("resuming %s under a changed config on purpose (recorded in its metadata): %s", path, text)
    change = {"step": meta.step, "changes": {k: {"checkpoint": old, "run": new} for k, (old, new) in diffs.items()}}
    return (*meta.config_changes, change)


def _load_latest_intact(run_dir: pathlib.Path) -> tuple[pathlib.Path, ckpt.Params, ckpt.CheckpointMetadata,
                                                          list[np.ndarray] | None]:
    """(path, params, metadata, optimizer-state leaves or None) of the newest checkpoint of `run_dir` that loads
    intact (`ckpt.load_checkpoint`: readable, hash and finiteness checked; `ckpt.load_optimizer_state`); newer
    ones that do not are set aside (`ckpt.set_aside`, single-process runs) with a warning.

    Raises:
      ValueError: no checkpoint of `run_dir` loads.
    """
    errors = []
    for path in reversed(ckpt.list_checkpoints(run_dir)):
        try:
            params, meta = ckpt.load_checkpoint(path)
            optimizer = ckpt.load_optimizer_state(path, meta)  # damaged, it makes the checkpoint unusable too
        except ValueError as err:
            errors.append(f"{path.name}: {err}")
            where = ""
            if jax.process_count() == 1 and jax.process_index() == 0:
                where = f"; moved to {ckpt.set_aside(path)}"
            _LOG.warning("checkpoint %s cannot be resumed from (%s)%s; trying the one before it", path, err, where)
            continue
        if errors:
            _LOG.warning("resuming from %s, the newest intact checkpoint: the training after step %d is redone",
                         path, meta.step)
        return path, params, meta, optimizer
    raise ValueError(f"no checkpoint of {run_dir} loads intact: " + " | ".join(errors))


def _resume_point(run_dir: pathlib.Path, cfg: PPOConfig, resume: bool,
                  env_name: str, action_size: int, observation_size: Any = None,
                  init_from: str | os.PathLike | None = None, env_config: Mapping[str, Any] | None = None,
                  allow_config_change: bool = False) -> _Start:
    path = ckpt.latest_checkpoint(run_dir)
    if not resume and path is not None:
        raise ValueError(f"{run_dir} already holds checkpoints (latest {path}); "
                         "pass resume=True to continue that run, or use a new "
                         "run_dir.")
    if path is None:
        if resume:
            _LOG.warning("resume=True but %s has no checkpoint; starting %s", run_dir,
                         f"from {init_from}" if init_from else "from scratch")
        if init_from is None:
            return _Start()
        init_path = pathlib.Path(init_from).resolve()
        params, meta = ckpt.load_checkpoint(init_path)
        _check_compatible(meta, cfg, env_name, action_size, observation_size, init_path,
                          verb="initialize from")
        _LOG.info("initializing from %s (trained %d samples); this run counts from 0",
                  init_path, meta.step)
        return _Start(params=params, init_path=init_path)
    if init_from is not None:
        _LOG.info("%s holds checkpoints: resuming them, not initializing from %s",
                  run_dir, init_from)
    path, params, meta, optimizer = _load_latest_intact(run_dir)
    _check_compatible(meta, cfg, env_name, action_size, observation_size, path)
    changes = _accepted_changes(meta, cfg, env_config or {}, allow_config_change, path)
    if optimizer is not None and len(changes) > len(meta.config_changes):
        changed = {k.split(".", 1)[1] for k in changes[-1]["changes"] if k.startswith("ppo_config.")}
        if changed & set(OPTIMIZER_FIELDS):
            _LOG.warning("%s changed: the optimizer state starts afresh",
                         ", ".join(sorted(changed & set(OPTIMIZER_FIELDS))))
            optimizer = None
    if not meta.optimizer_sha256:
        _LOG.warning("%s holds no optimizer state to restore: Adam's moments and the learning rate start afresh",
                     path)
    _LOG.info("resuming from %s (step %d)", path, meta.step)
    return _Start(step=meta.step, wall_time_s=meta.wall_time_s, params=params, path=path,
                  optimizer_state=optimizer, optimizer_treedef=meta.optimizer_treedef, config_changes=changes)


def _plan(cfg: PPOConfig, start_step: int) -> tuple[int, int] | None:
    """brax (num_timesteps, num_evals) that finish the run from `start_step`.

    Keeps the checkpoint interval of a fresh run (brax's epoch of
    ceil(T / (intervals * S)) updates of S samples) and shortens the epochs so
    the run ends at the first multiple of S at or after `cfg.num_timesteps`.
    Returns None when nothing is left to train.
    """
    per_update = cfg.samples_per_update
    intervals = max(cfg.num_evals - 1, 1)
    interval = math.ceil(cfg.num_timesteps / (intervals * per_update)) * per_update
    remaining = cfg.num_timesteps - start_step
    if remaining <= 0:
        return None
    epochs = math.ceil(remaining / interval)
    updates_per_epoch = math.ceil(remaining / (epochs * per_update))
    return epochs * updates_per_epoch * per_update, epochs + 1


def _eval_epochs(cfg: PPOConfig, plan: tuple[int, int] | None) -> float:
    """An evaluation's sequential env steps (episode_length) over a training epoch's (unroll_length x the
    epoch's updates) in the `plan` of `_plan`; 1 without one."""
    if plan is None:
        return 1.0
    updates = plan[0] // max(plan[1] - 1, 1) // cfg.samples_per_update
    return cfg.episode_length / (cfg.unroll_length * max(updates, 1))


def _result(session: _Session, make_policy, params, t_call: float
            ) -> TrainResult:
    """Saves the final policy and assembles the result."""
    run_dir = session.run_dir
    policy_path = run_dir / ckpt.POLICY_DIR
    if jax.process_index() == 0:
        ckpt.save_checkpoint(policy_path,
                             params, session.metadata(session.last_step, params))
    rows = session.csv.rows
    final = {k: float(v) for k, v in rows[-1].items() if v != ""} if rows else {}
    first = session.schedule.first_report
    return TrainResult(
        run_dir=run_dir, policy_path=policy_path,
        checkpoint_paths=ckpt.list_checkpoints(run_dir),
        metrics_path=session.csv.path, final_metrics=final,
        num_samples=session.last_step, start_step=session.start.step,
        wall_time_s=time.monotonic() - t_call,
        total_wall_time_s=session.wall_time(), resumed_from=session.start.path,
        initialized_from=session.start.init_path, make_policy=make_policy, params=params,
        first_interval_s=None if first is None else first - t_call, optimizer_restored=session.hook.restored)


def brax_kwargs(ppo_cfg: PPOConfig, start_step: int = 0,
                **extra: Any) -> dict[str, Any]:
    """Keyword arguments (all but `environment`) of brax's `ppo.train` as `train` passes them.

    `ppo_cfg.to_brax_kwargs()` with the `num_timesteps`/`num_evals` that finish
    the run from `start_step` (`_plan`), the segment's seed and
    `wrap_env_fn=wrap_for_training`, then `extra` (callbacks, `eval_env`,
    `restore_params`, `run_evals`, ...).

    Raises:
      ValueError: nothing is left to train after `start_step` samples.
    """
    plan = _plan(ppo_cfg, start_step)
    if plan is None:
        raise ValueError(f"nothing to train: start_step {start_step} >= "
                         f"num_timesteps {ppo_cfg.num_timesteps}")
    kwargs = ppo_cfg.to_brax_kwargs()
    # brax's training-episode logger reports every `training_metrics_steps` samples (of this
    # process); twice per checkpoint interval leaves a fresh report before each evaluation row.
    interval = plan[0] // max(plan[1] - 1, 1)
    kwargs.update(
        training_metrics_steps=max(interval // (2 * jax.process_count()), 1),
        num_timesteps=plan[0], num_evals=plan[1],
        seed=hash((ppo_cfg.seed, start_step)) % (2**31 - 1) if start_step
        else ppo_cfg.seed,
        wrap_env_fn=wrap_for_training)
    kwargs.update(extra)
    return kwargs


def train(env: Env, ppo_cfg: PPOConfig, run_dir: str | os.PathLike, *,
          eval_env: Env | None = None, resume: bool = False,
          env_name: str = "", env_config: Any = None, progress: bool = True,
          keep_checkpoints: int = 3,
          randomization_fn: Callable[..., Any] | None = None,
          time_limit_s: float | None = None,
          init_from: str | os.PathLike | None = None,
          allow_config_change: bool = False, loggers: Sequence[Any] = (),
          cadence: Cadence = EVERY_REPORT) -> TrainResult:
    """Trains a PPO policy on `env` with brax, checkpointing into `run_dir`.

    Resuming (`resume=True`) restores the normaliser, policy and value params of
    the newest intact checkpoint through brax's `restore_params`, and its
    optimizer state (Adam's moments and step count, the 'ADAPTIVE_KL' learning
    rate) through `_BraxStateHook`, and trains the remaining
    `ppo_cfg.num_timesteps - step` samples (same checkpoint interval). It refuses
    a config other than the checkpoint's (every PPOConfig field but
    RESUMABLE_PPO_FIELDS, every env_config field) unless `allow_config_change`.
    What a resume does not restore: the environments start fresh episodes (a
    curriculum's per-env level included) and the PRNG stream is reseeded from
    (seed, step), because brax draws each epoch's key from a local variable of its
    training loop. A resumed run is therefore close to, not bit-identical with, an
    uninterrupted one (docs/RELIABILITY.md measures how close). With no
    checkpoint in `run_dir`, `resume=True` starts from scratch, so the same
    command can be repeated until the run is done.

    Args:
      env: unbatched brax env (reset(rng) -> State, step(state, action)).
      ppo_cfg: hyperparameters (see `presets`).
      run_dir: directory for checkpoints/, policy/ and metrics.csv.
      eval_env: env for brax's evaluations; `env` if None.
      resume: continue from the latest checkpoint in `run_dir`.
      env_name: registry name stored in the checkpoint metadata.
      env_config: env config (dataclass or mapping) stored in the metadata.
      progress: show a progress line (tqdm) besides the INFO log lines.
      keep_checkpoints: number of most recent checkpoints kept.
      randomization_fn: brax domain-randomisation function, or None.
      time_limit_s: stop this call, with a checkpoint, at the last report after which
        another training interval (as long as the previous one, plus the evaluation and
        checkpoints it would hold; `cadence.Schedule`) would end past this many seconds;
        the result then has `complete=False` and `policy/` holds that checkpoint.
        Single-process runs only. None: no limit.
      init_from: a `policy/` or checkpoint directory of a compatible run (same
        networks, observation and action sizes, env_name) whose normaliser,
        policy and value params a fresh run starts from (fine-tuning, e.g. under
        other reward weights); its sample count is not carried over, and its
        optimizer state is not restored. Ignored when `run_dir` already holds
        checkpoints and `resume` continues them.
      allow_config_change: let a resume go on under a config that differs from
        the checkpoint's; the change is recorded in the metadata's
        `config_changes` (and logged). A change of OPTIMIZER_FIELDS starts the
        optimizer state afresh.
      loggers: `training.loggers.ScalarLogger`s that get every metrics.csv row (same names, at its
        step) on the process that writes; the caller closes them.
      cadence: when brax's evaluator runs and checkpoints are saved (`training.cadence`); the
        default, EVERY_REPORT, is brax's own (an evaluation and a checkpoint at every report, and
        an evaluation at step 0). The training scripts pass `Cadence()`: evaluations within 3% of
        the wall time, a checkpoint every 5 minutes and at the end.

    Returns:
      TrainResult with paths, final metrics, sample count and wall times.

    Raises:
      ValueError: bad device count, an env whose config.episode_length is not
        ppo_cfg's, incompatible checkpoint (to resume or to initialize from), a
        resume under another config, no intact checkpoint to resume, a run_dir
        another process trains into, non-finite parameters (training diverged:
        `checkpoint.NonFiniteParametersError`, nothing saved for that step), or
        an env_config that cannot be stored as JSON.
      FileNotFoundError: no checkpoint at `init_from`.
    """
    t_call = time.monotonic()
    compat.install()
    _check_devices(ppo_cfg)
    _check_episode_length(ppo_cfg, env, eval_env)
    if time_limit_s is not None:
        validation.require_float("time_limit_s", time_limit_s, low=0.0, open_low=True)
        if jax.process_count() > 1:
            raise ValueError(f"time_limit_s needs a single-process run, got {jax.process_count()} processes")
    run_dir = pathlib.Path(run_dir).resolve()  # orbax needs absolute paths
    run_dir.mkdir(parents=True, exist_ok=True)
    env_config = ckpt.to_jsonable(env_config or {}, "env_config")
    with contextlib.ExitStack() as stack:
        if jax.process_index() == 0:  # the writer; the other processes of a multi-host run only read
            stack.enter_context(ckpt.run_lock(run_dir))
        return _train_locked(env, ppo_cfg, run_dir, eval_env=eval_env, resume=resume, env_name=env_name,
                             env_config=env_config, progress=progress, keep_checkpoints=keep_checkpoints,
                             randomization_fn=randomization_fn, time_limit_s=time_limit_s, init_from=init_from,
                             allow_config_change=allow_config_change, loggers=loggers, t_call=t_call,
                             cadence=cadence)


def _train_locked(env: Env, ppo_cfg: PPOConfig, run_dir: pathlib.Path, *, eval_env, resume, env_name,
                  env_config, progress, keep_checkpoints, randomization_fn, time_limit_s, init_from,
                  allow_config_change, loggers, t_call, cadence) -> TrainResult:
    """`train` once `run_dir` is locked."""
    action_size = int(env.action_size)
    start = _resume_point(run_dir, ppo_cfg, resume, env_name, action_size,
                          env.observation_size, init_from, env_config, allow_config_change)
    _check_same_start(start, run_dir)
    hook = _BraxStateHook(start.optimizer_state, start.optimizer_treedef)
    plan = _plan(ppo_cfg, start.step)
    session = _Session(run_dir=run_dir, cfg=ppo_cfg, start=start,
                       env_name=env_name, env_config=env_config,
                       action_size=action_size,
                       progress=progress and bool(plan) and jax.process_index() == 0,
                       keep=keep_checkpoints,
                       keep_rows_before=start.step if plan else math.inf,
                       time_limit_s=time_limit_s, hook=hook, loggers=loggers, cadence=cadence,
                       planned_steps=plan[0] if plan else 0, eval_epochs=_eval_epochs(ppo_cfg, plan))
    if plan is None:
        _LOG.info("%s already holds %d >= %d samples; nothing to train", run_dir,
                  start.step, ppo_cfg.num_timesteps)
        session.progress.close()
        network = policy_lib.make_ppo_network(ckpt.load_metadata(start.path))
        return _result(session, ppo_networks.make_inference_fn(network),
                       start.params, t_call)
    kwargs = brax_kwargs(
        ppo_cfg, start.step, randomization_fn=randomization_fn,
        eval_env=eval_env, restore_params=start.params,
        progress_fn=session.on_progress, policy_params_fn=session.on_params)
    logging.getLogger().addFilter(_drop_brax_episode_log)
    try:
        with hook.installed(), evaluations_on_request(session.schedule):
            make_policy, params, _ = ppo_train.train(environment=env, **kwargs)
    except _TimeLimitReached:
        latest = ckpt.list_checkpoints(run_dir)[-1]
        network = policy_lib.make_ppo_network(ckpt.load_metadata(latest))
        result = _result(session, ppo_networks.make_inference_fn(network), session.stop_params, t_call)
        return dataclasses.replace(result, complete=False)
    finally:
        logging.getLogger().removeFilter(_drop_brax_episode_log)
        session.progress.close()
    if start.optimizer_state is not None and not hook.restored and hook.available():
        _LOG.warning("the optimizer state of %s was not restored (brax's loop changed?)", start.path)
    # brax calls policy_params_fn on process 0 only; brax trains exactly plan[0].
    session.last_step = start.step + plan[0]
    return _result(session, make_policy, params, t_call)
