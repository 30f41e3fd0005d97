"""Scalar loggers beside ``metrics.csv``: TensorBoard event files and Weights & Biases runs.

``training.train(..., loggers=[...])`` hands every row it appends to ``metrics.csv`` to each logger, under the
same names (``wall_time_s``, ``steps_per_s``, ``eval/episode_reward``, ``training/kl_mean``, ``train/...``),
at the row's ``step`` (environment samples). The CSV stays the record; these are views of it.

    loggers = make_loggers(run_dir, tensorboard=True)
    try:
        train(env, cfg, run_dir, loggers=loggers)
    finally:
        close_all(loggers)

TensorBoard files go to ``<run_dir>/tensorboard/`` (``tensorboard --logdir runs``), written with
``tensorboardX`` (a dependency of brax). wandb is optional: ``pip install wandb``; without network access set
``WANDB_MODE=offline``.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Iterable, Mapping
from typing import Any, Protocol

TENSORBOARD_DIR = "tensorboard"
"""Subdirectory of a run directory that holds its TensorBoard event files."""

STEP_KEY = "step"
"""The metrics.csv column that is the x axis (environment samples), not a scalar of its own."""


class ScalarLogger(Protocol):
    """Receives metrics rows (``write``) and is closed once at the end (``close``)."""

    def write(self, step: int, scalars: Mapping[str, Any]) -> None:
        """Logs one row: ``scalars`` name -> number at ``step`` (samples)."""

    def close(self) -> None:
        """Flushes and releases the logger."""


def _numbers(scalars: Mapping[str, Any]) -> dict[str, float]:
    """The row's numeric entries as floats, the step column left out (NaN kept: brax's first rate is NaN)."""
    out = {}
    for name, value in scalars.items():
        if name == STEP_KEY:
            continue
        try:
            out[name] = float(value)
        except (TypeError, ValueError):
            continue
    return out


class TensorBoardLogger:
    """TensorBoard event files through ``tensorboardX.SummaryWriter``, one scalar per metrics.csv column."""

    def __init__(self, log_dir: str | os.PathLike):
        from tensorboardX import SummaryWriter  # pylint: disable=import-outside-toplevel

        self.log_dir = pathlib.Path(log_dir)
        self._writer = SummaryWriter(logdir=str(self.log_dir))

    def write(self, step: int, scalars: Mapping[str, Any]) -> None:
        for name, value in _numbers(scalars).items():
            self._writer.add_scalar(name, value, global_step=int(step))
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()


class WandbLogger:
    """A Weights & Biases run (``wandb.init`` in the run directory), one ``log`` call per metrics.csv row.

    Raises:
      ValueError: wandb is not installed (the message says how to install it).
    """

    def __init__(self, run_dir: str | os.PathLike, *, project: str = "cpgrl-jax", name: str | None = None,
                 config: Mapping[str, Any] | None = None):
        try:
            import wandb  # pylint: disable=import-outside-toplevel
        except ImportError:
            raise ValueError("--wandb needs the wandb package: pip install wandb (set WANDB_MODE=offline "
                             "without network access)") from None
        run_dir = pathlib.Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        self._run = wandb.init(project=project, name=name or run_dir.name, dir=str(run_dir),
                               config=dict(config or {}))

    def write(self, step: int, scalars: Mapping[str, Any]) -> None:
        values = {k: v for k, v in _numbers(scalars).items() if not math.isnan(v)}
        self._run.log(values, step=int(step))

    def close(self) -> None:
        self._run.finish()


def make_loggers(run_dir: str | os.PathLike, *, tensorboard: bool = False, wandb: bool = False,
                 wandb_project: str = "cpgrl-jax", config: Mapping[str, Any] | None = None) -> list[ScalarLogger]:
    """The loggers a training command asked for (none by default: metrics.csv only).

    Args:
      run_dir: the run directory (TensorBoard files go to ``run_dir/tensorboard``).
      tensorboard: write TensorBoard event files.
      wandb: log to a wandb run (ValueError if wandb is not installed).
      wandb_project: the wandb project.
      config: the run's configuration, recorded by wandb.
    """
    loggers: list[ScalarLogger] = []
    if tensorboard:
        loggers.append(TensorBoardLogger(pathlib.Path(run_dir) / TENSORBOARD_DIR))
    if wandb:
        try:
            loggers.append(WandbLogger(run_dir, project=wandb_project, config=config))
        except Exception:
            close_all(loggers)
            raise
    return loggers


def close_all(loggers: Iterable[ScalarLogger]) -> None:
    """Closes every logger."""
    for logger in loggers:
        logger.close()


__all__ = ["STEP_KEY", "TENSORBOARD_DIR", "ScalarLogger", "TensorBoardLogger", "WandbLogger", "close_all",
           "make_loggers"]
