"""Scaling out: training on several devices and processes, and the sweep runner.

Multi-device and multi-process runs need XLA flags or `jax.distributed` set up
before JAX starts, so they run in subprocesses: two forced host CPU devices
(`--xla_force_host_platform_device_count=2`), and two real `jax.distributed`
processes on localhost (gloo CPU collectives, JAX's default on CPU), each with
one CPU device, driven by tests/_distributed_worker.py.
"""

import csv
import json
import os
import pathlib
import shutil
import socket
import subprocess
import sys
import textwrap

import jax
import pytest

from cpgrl_jax.training import checkpoint as ckpt
from cpgrl_jax.training.train import _check_devices  # pylint: disable=protected-access
from experiments import sweep
from toy_env import TINY

REPO = pathlib.Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"
WORKER = TESTS / "_distributed_worker.py"


def _env(**extra):
    path = [str(REPO), str(TESTS)] + os.environ.get("PYTHONPATH", "").split(os.pathsep)
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=os.pathsep.join(p for p in path if p))
    env.pop("XLA_FLAGS", None)
    env.update(extra)
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _files(path: pathlib.Path) -> list[str]:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*") if p.is_file())


# ---------------------------------------------------------------- devices


def test_num_envs_must_divide_over_devices(monkeypatch):
    monkeypatch.setattr(jax, "local_device_count", lambda: 3)
    with pytest.raises(ValueError, match=r"num_envs \(8\) must be a multiple of the number of devices \(3 = 3 "
                                         r"local x 1 process"):
        _check_devices(TINY)
    monkeypatch.setattr(jax, "local_device_count", lambda: 4)
    _check_devices(TINY)


@pytest.mark.slow
def test_training_runs_on_two_devices(tmp_path):
    script = textwrap.dedent(f"""
        import dataclasses, json, math, sys
        import jax, numpy as np
        from toy_env import TINY, PointMass
        from cpgrl_jax.training.train import train
        assert jax.device_count() == 2, jax.devices()
        try:
            train(PointMass(), dataclasses.replace(TINY, num_envs=3, batch_size=3, num_eval_envs=3),
                  {str(tmp_path / "bad")!r}, progress=False)
        except ValueError as err:
            bad = str(err)
        result = train(PointMass(), TINY, {str(tmp_path / "run")!r}, progress=False)
        finite = all(bool(np.all(np.isfinite(np.asarray(x)))) for x in jax.tree.leaves(result.params))
        print("RESULT " + json.dumps({{"bad": bad, "num_samples": result.num_samples, "finite": finite,
                                      "reward": result.final_metrics["eval/episode_reward"]}}))
        """)
    out = subprocess.run([sys.executable, "-c", script], env=_env(
        XLA_FLAGS="--xla_force_host_platform_device_count=2"), cwd=REPO, capture_output=True, text=True,
        timeout=150, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(next(line for line in out.stdout.splitlines() if line.startswith("RESULT "))[7:])
    assert "multiple of the number of devices (2 = 2 local x 1 process(es))" in result["bad"]
    assert result["num_samples"] == TINY.num_timesteps and result["finite"]
    assert result["reward"] == result["reward"]  # not NaN
    assert [p.name for p in ckpt.list_checkpoints(tmp_path / "run")] == ["320", "640"]


# ---------------------------------------------------------------- processes


def _two_processes(run_dirs, *extra, timeout=150):
    """Runs the worker as processes 0 and 1 of one jax.distributed job; returns their parsed last lines."""
    coordinator = f"127.0.0.1:{_free_port()}"
    procs = [subprocess.Popen(
        [sys.executable, str(WORKER), "--coordinator", coordinator, "--num_processes", "2", "--process_id",
         str(i), "--run_dir", str(run_dirs[i]), "--hang_dump_s", str(timeout - 10), *extra],
        env=_env(), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
    outs = []
    try:
        for proc in procs:
            stdout, stderr = proc.communicate(timeout=timeout)
            outs.append((proc.returncode, stdout, stderr))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
    results = []
    for i, (rc, stdout, stderr) in enumerate(outs):
        lines = [line for line in stdout.splitlines() if line.startswith(("RESULT ", "ERROR "))]
        assert lines, f"process {i} (exit {rc}) printed no result:\n{stdout[-2000:]}\n{stderr[-4000:]}"
        kind, _, text = lines[-1].partition(" ")
        results.append((rc, kind, json.loads(text) if kind == "RESULT" else text))
    return results


@pytest.mark.slow
def test_two_process_distributed_training(tmp_path):
    dirs = [tmp_path / "host0", tmp_path / "host1"]  # separate dirs: as two hosts without a shared disk.
    results = _two_processes(dirs)
    for i, (rc, kind, res) in enumerate(results):
        assert (rc, kind) == (0, "RESULT"), res
        assert res["process_index"] == i and res["process_count"] == 2 and res["device_count"] == 2
        assert res["num_samples"] == TINY.num_timesteps and res["params_finite"]
    assert results[0][2]["policy_param_sum"] == pytest.approx(results[1][2]["policy_param_sum"], rel=1e-6)
    assert [p.name for p in ckpt.list_checkpoints(dirs[0])] == ["320", "640"]
    assert (dirs[0] / "policy" / ckpt.METADATA_FILE).is_file() and (dirs[0] / "metrics.csv").is_file()
    with open(dirs[0] / "metrics.csv", newline="") as f:
        assert [int(r["step"]) for r in csv.DictReader(f)] == [0, 320, 640]
    assert _files(dirs[1]) == []  # process 1 writes nothing

    # Resume: process 1 does not see process 0's checkpoints -> every process refuses.
    cfg_more = ["--resume", "--num_timesteps", "1280"]
    for rc, kind, text in _two_processes(dirs, *cfg_more):
        assert (rc, kind) == (2, "ERROR") and "resume" in text and "[640, 0]" in text, text
    # With the checkpoints copied to "host 1", both resume from step 640.
    shutil.copytree(dirs[0] / ckpt.CHECKPOINTS_DIR, dirs[1] / ckpt.CHECKPOINTS_DIR)
    before = _files(dirs[1])
    for rc, kind, res in _two_processes(dirs, *cfg_more):
        assert (rc, kind) == (0, "RESULT"), res
        assert res["start_step"] == 640 and res["num_samples"] == 1280
        assert pathlib.Path(res["resumed_from"]).name == "640"
    assert [p.name for p in ckpt.list_checkpoints(dirs[0])] == ["320", "640", "1280"]
    assert _files(dirs[1]) == before  # still nothing new from process 1


# ---------------------------------------------------------------- sweep


def test_sweep_dry_run_plans_the_gap_grid(tmp_path, capsys):
    argv = ["--task", "gap", "--viability", "zero", "low", "medium", "high", "--force", "low", "high",
            "--power", "low", "--obs", "blind", "features", "heightmap", "lidar", "--out", str(tmp_path),
            "--dry_run", "--num_envs", "4096", "--eval_courses", "8"]
    assert sweep.main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"32 gap runs into {tmp_path}")
    name = "go1_lidar_vmedium_fhigh_plow_seed0"
    assert f"new     {name}" in out
    assert (f"python -m experiments.train_gap --robot go1 --obs lidar --viability medium --force high --power low "
            f"--seed 0 --out {tmp_path / name} --num_envs 4096 --eval_courses 8") in out
    assert not any(tmp_path.iterdir())  # a dry run writes nothing


def test_sweep_plan_forwards_arguments_and_resume(tmp_path):
    args, rest = sweep.parse_args(["--task", "flat", "--gaits", "walk", "trot", "--seeds", "0", "1", "--out",
                                   str(tmp_path), "--coordinator", "10.0.0.1:1234", "--num_processes", "2",
                                   "--process_id", "1", "--num_envs", "8"])
    runs = sweep.plan_runs(args, rest)
    assert [r.name for r in runs] == ["go1_walk_seed0", "go1_walk_seed1", "go1_trot_seed0", "go1_trot_seed1"]
    assert runs[1].argv == ("--robot", "go1", "--gait", "walk", "--seed", "1", "--out", str(tmp_path / runs[1].name),
                            "--coordinator", "10.0.0.1:1234", "--num_processes", "2", "--process_id", "1",
                            "--num_envs", "8")
    for bad in (["--seed", "3"], ["--robot=a1"], ["--gait", "walk"]):
        with pytest.raises(ValueError, match="set by the sweep"):
            sweep.parse_args(["--task", "flat", "--out", str(tmp_path), *bad])
    with pytest.raises(ValueError, match="repeats"):
        sweep.plan_runs(*sweep.parse_args(["--task", "flat", "--gaits", "walk", "walk", "--out", str(tmp_path)]))
    (tmp_path / runs[0].name).mkdir(parents=True)
    (tmp_path / runs[0].name / "metrics.csv").write_text("step\n")
    assert runs[0].status() == "partial" and runs[1].status() == "new"
    args_no_resume, _ = sweep.parse_args(["--task", "flat", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="--resume"):
        sweep.run_sweep(args_no_resume, runs)


def test_sweep_collects_tables(tmp_path):
    args, rest = sweep.parse_args(["--task", "flat", "--gaits", "walk", "trot", "--out", str(tmp_path)])
    runs = sweep.plan_runs(args, rest)
    walk = runs[0].run_dir
    walk.mkdir(parents=True)
    (walk / sweep.DONE_FILE).write_text("{}")
    (walk / sweep.SUMMARY_FILE).write_text(json.dumps({
        "num_samples": 576, "total_wall_time_s": 12.5, "final_metrics": {"eval/episode_reward": 0.25}}))
    (walk / "eval.csv").write_text("command,mean_speed,fall_rate\n0.3,0.29,0.0\n0.6,0.55,0.5\n")
    rows = sweep.collect("flat", runs)
    assert [(r["run"], r["status"], r["command"]) for r in rows] == [
        ("go1_walk_seed0", "done", 0.3), ("go1_walk_seed0", "done", 0.6), ("go1_trot_seed0", "new", "")]
    assert rows[0]["num_samples"] == 576 and rows[1]["final_episode_reward"] == 0.25
    assert rows[2]["num_samples"] == "" and set(rows[2]) == set(rows[0])


@pytest.mark.slow
def test_flat_sweep_trains_two_runs_and_resumes(tmp_path, monkeypatch):
    monkeypatch.setenv("CPGRL_JAX_CACHE", jax.config.jax_compilation_cache_dir)  # keep the tests' cache
    out = tmp_path / "sweep"
    # Two seeds of one gait: the second run compiles the same programs, read from the persistent cache.
    argv = ["--task", "flat", "--gaits", "trot", "--seeds", "0", "1", "--out", str(out), "--num_envs", "8",
            "--num_timesteps", "400", "--num_evals", "2", "--episode_length", "50", "--eval_episodes", "2",
            "--eval_speeds", "0.5", "--eval_seconds", "1.5",  # > the 1 s warm-up
            "--final_eval"]  # brax's evaluation at the end: the table's final_episode_reward
    assert sweep.main(argv) == 0
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["run"], r["gait"], r["seed"], r["status"]) for r in rows] == [("go1_trot_seed0", "trot", "0", "done"),
                                                                             ("go1_trot_seed1", "trot", "1", "done")]
    for row in rows:
        assert int(row["num_samples"]) >= 400 and float(row["command"]) == 0.5
        assert float(row["fall_rate"]) >= 0 and float(row["final_episode_reward"]) == float(row["final_episode_reward"])
    assert (out / "sweep.md").read_text().startswith("## sweep over 2 flat runs")
    assert sweep.main(argv) == 2  # used run dirs without --resume
    done = (out / "go1_trot_seed0" / sweep.DONE_FILE).stat().st_mtime_ns
    assert sweep.main([*argv, "--resume"]) == 0  # both done: skipped, table rewritten
    assert (out / "go1_trot_seed0" / sweep.DONE_FILE).stat().st_mtime_ns == done
