"""TensorBoard and wandb loggers beside metrics.csv (cpgrl_jax.training.loggers, --tensorboard / --wandb)."""

import csv
import math
import struct
import sys
import types

import pytest

from cpgrl_jax.training import loggers as loggers_lib
from cpgrl_jax.training.train import train
from experiments import common, train_flat, train_gap
from toy_env import TINY, PointMass


def read_scalars(log_dir) -> dict[str, list[tuple[int, float]]]:
    """tag -> [(step, value)] from the TensorBoard event files in ``log_dir`` (TFRecord framing, Event protos)."""
    from tensorboardX.proto import event_pb2

    scalars: dict[str, list[tuple[int, float]]] = {}
    for path in sorted(log_dir.glob("events.out.tfevents.*")):
        data, i = path.read_bytes(), 0
        while i < len(data):
            (length,) = struct.unpack("<Q", data[i:i + 8])
            event = event_pb2.Event.FromString(data[i + 12:i + 12 + length])
            i += 12 + length + 4
            for value in event.summary.value:
                scalars.setdefault(value.tag, []).append((event.step, value.simple_value))
    return scalars


def test_training_writes_the_csv_columns_to_tensorboard(tmp_path):
    run_dir = tmp_path / "run"
    logs = loggers_lib.make_loggers(run_dir, tensorboard=True)
    try:
        train(PointMass(), TINY, run_dir, env_name="point_mass", progress=False, loggers=logs)
    finally:
        loggers_lib.close_all(logs)
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    scalars = read_scalars(run_dir / loggers_lib.TENSORBOARD_DIR)
    assert set(scalars) == set(rows[0]) - {"step"}  # the same names as metrics.csv
    for name in ("eval/episode_reward", "wall_time_s", "training/policy_loss"):
        assert [s for s, _ in scalars[name]] == [int(float(r["step"])) for r in rows if r[name] != ""]
        for (_, value), row in zip(scalars[name], [r for r in rows if r[name] != ""]):
            assert math.isclose(value, float(row[name]), rel_tol=1e-6, abs_tol=1e-6)


def test_tensorboard_flag_of_the_training_scripts(tmp_path):
    for module in (train_flat, train_gap):
        assert module.parse_args(["--tensorboard"]).tensorboard and not module.parse_args([]).tensorboard
    args = train_flat.parse_args(["--tensorboard"])
    with common.scalar_loggers(args, tmp_path, {"env": {}}) as logs:
        assert [type(lg).__name__ for lg in logs] == ["TensorBoardLogger"]
        logs[0].write(10, {"step": 10, "eval/episode_reward": 1.5})
    assert read_scalars(tmp_path / "tensorboard") == {"eval/episode_reward": [(10, 1.5)]}
    with common.scalar_loggers(train_flat.parse_args([]), tmp_path / "none", {}) as logs:
        assert logs == []


def test_wandb_logger_logs_rows_and_needs_wandb(tmp_path, monkeypatch):
    calls = []

    class FakeRun:
        def log(self, values, step):
            calls.append(("log", values, step))

        def finish(self):
            calls.append(("finish",))

    fake = types.SimpleNamespace(init=lambda **kw: calls.append(("init", kw)) or FakeRun())
    monkeypatch.setitem(sys.modules, "wandb", fake)
    logs = loggers_lib.make_loggers(tmp_path / "run", wandb=True, wandb_project="p", config={"a": 1})
    logs[0].write(5, {"step": 5, "eval/episode_reward": 2.0, "steps_per_s": float("nan"), "note": "text"})
    loggers_lib.close_all(logs)
    assert calls[0][0] == "init" and calls[0][1]["project"] == "p" and calls[0][1]["config"] == {"a": 1}
    assert calls[1:] == [("log", {"eval/episode_reward": 2.0}, 5), ("finish",)]
    monkeypatch.setitem(sys.modules, "wandb", None)  # not installed: import fails
    with pytest.raises(ValueError, match="pip install wandb"):
        loggers_lib.make_loggers(tmp_path / "run", wandb=True)
