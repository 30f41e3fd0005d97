"""benchmarks/run.py: a tiny CPU run of the env table, PPO rows on a toy env, the fast pieces."""

import gzip
import inspect
import json
import math

import pytest

from benchmarks import run

_POSITIVE = ("env_steps_per_s", "physics_steps_per_s", "bare_physics_steps_per_s", "ours_over_bare", "compile_s",
             "bare_compile_s")


def test_fmt_and_error_column():
    assert [run._fmt(v) for v in (12345.6, 0.97812, 16384, None, math.nan, -12.34)] == \
        ["12,346", "0.978", "16,384", "-", "-", "-12.3"]
    lines = run.markdown_table([{"env": "flat", "num_envs": 4, "error": "OOM | x"}], ("env", "num_envs"))
    assert lines[0] == "| env | num_envs | error |" and lines[2] == "| flat | 4 | OOM / x |"


def test_markdown_names_the_physics_options_and_xla_flags(tmp_path):
    header = {"device": "cpu", "robot": "go1", "timestep": 0.001, "substeps": 10, "steps": 2, "jax": "x",
              "mujoco": "y", "physics": {"timestep": 0.001, "substeps": 10, "solver": "cg", "iterations": 2,
                                         "ls_iterations": 3, "integrator": "euler", "jacobian": "sparse"},
              "trunk_contact": "terrain", "xla_flags": "--xla_gpu_triton_gemm_any=true"}
    text = run.write_results(tmp_path, header, [{"env": "flat", "num_envs": 4}], [])
    assert "cg 2/3, euler, sparse Jacobian" in text and "XLA_FLAGS=--xla_gpu_triton_gemm_any=true" in text
    assert json.loads((tmp_path / "bench.json").read_text())["xla_flags"] == "--xla_gpu_triton_gemm_any=true"
    assert "XLA_FLAGS" not in run.write_results(tmp_path, {**header, "xla_flags": ""}, [], [])
    ppo = run.write_results(tmp_path, {**header, "reset_capacity": 0.5}, [], [{"env": "gap", "num_envs": 8}])
    assert "auto-reset capacity 0.5, 1 update(s) per report)" in ppo and "| gap | 8 |" in ppo


def test_ppo_row_records_errors():
    row = run.ppo_row("flat", None, 3, 2)  # 3 envs do not split into the preset's 4 minibatches
    assert row["env"] == "flat" and "ValueError" in row["error"]


def test_brax_kwargs_match_train():
    from brax.training.agents.ppo import train as ppo_train

    from cpgrl_jax.training import presets
    from cpgrl_jax.training.train import brax_kwargs, wrap_for_training

    cfg = presets.scale_to_num_envs("isaacgym", 8, num_timesteps=3 * 192, num_evals=4)
    kwargs = brax_kwargs(cfg, run_evals=False)
    assert set(kwargs) <= set(inspect.signature(ppo_train.train).parameters)
    assert (kwargs["num_timesteps"], kwargs["num_evals"], kwargs["seed"]) == (576, 4, 0)
    assert kwargs["wrap_env_fn"] is wrap_for_training and kwargs["run_evals"] is False
    with pytest.raises(ValueError, match="nothing to train"):
        brax_kwargs(cfg, start_step=576)


def test_ppo_row_measures_training_throughput():
    from toy_env import PointMass

    # The same brax PPO path as the MJX envs (brax_kwargs, isaacgym preset scaled to num_envs), on the
    # point-mass toy env so that the test compiles in seconds; the CLI test below covers the env rows.
    row = run.ppo_row("toy", PointMass(), 8, 3, reset_capacity=0.25)
    assert "error" not in row, row
    assert math.isfinite(row["samples_per_s"]) and row["samples_per_s"] > 0
    assert row["s_to_first_iteration"] > 0 and row["iterations"] == 3 and row["samples_per_update"] > 0
    assert math.isfinite(row["rollout_samples_per_s"]) and row["rollout_samples_per_s"] > 0
    assert row["rollout_share_pct"] == pytest.approx(100 * row["samples_per_s"] / row["rollout_samples_per_s"])


@pytest.mark.slow
def test_bench_cpu_tiny(tmp_path):
    argv = ["--num_envs", "4", "--steps", "2", "--no_ppo", "--integrator", "implicitfast", "--trunk_contact", "mjx",
            "--out", str(tmp_path)]
    assert run.main(argv) == 0
    data = json.loads((tmp_path / "bench.json").read_text())
    assert data["device"] and data["command"].endswith(" ".join(argv[:-1]) + f" {tmp_path}")
    assert (data["timestep"], data["substeps"]) == (0.001, 10)
    assert data["physics"]["integrator"] == "implicitfast" and data["physics"]["solver"] == "newton"
    assert [(r["env"], r["num_envs"]) for r in data["rows"]] == [("flat", 4), ("gap", 4)]
    assert data["ppo_rows"] == [] and data["trunk_contact"] == "mjx"
    for row in data["rows"]:
        assert "error" not in row, row
        assert all(math.isfinite(row[k]) and row[k] > 0 for k in _POSITIVE), row
        assert math.isfinite(row["overhead_pct"])
        assert row["peak_memory_gb"] is None or row["peak_memory_gb"] > 0
    md = (tmp_path / "bench.md").read_text()
    assert "## Env throughput" in md and "implicitfast" in md and "## PPO training throughput" not in md
    assert "trunk contact: mjx" in md
    assert md.count("| flat | 4 |") == 1 and md.count("| gap | 4 |") == 1


def test_bad_physics_option_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        run.main(["--jacobian", "banded"])
    assert exit_info.value.code == 2 and "jacobian" in capsys.readouterr().err


def test_bad_reset_capacity_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        run.main(["--reset_capacity", "1.5"])
    assert exit_info.value.code == 2 and "reset_capacity" in capsys.readouterr().err


def test_physics_step_settings_keep_the_policy_rate():
    from benchmarks import physics_step

    for name, physics in physics_step.SETTINGS.items():
        assert physics.control_dt == pytest.approx(0.01), name  # every setting steps the policy at 100 Hz
    env = physics_step.make_env(physics_step.SETTINGS["2 ms x 5 substeps, Newton 1/5"])
    assert env.config.cpg.dt == env.config.physics.timestep == 0.002 and env.dt == pytest.approx(0.01)
    assert physics_step.main(["--seconds", "0"]) == 2


def test_ppo_variants_and_updates_per_report():
    from toy_env import PointMass

    # a variant of the preset (2 epochs instead of 5, no normaliser) and 2 updates per report: the row's updates,
    # its learner time and, given an env-loop row of the same size, the ratio to it
    row = run.ppo_row("toy", PointMass(), 8, 2, variant="num_updates_per_batch=2 normalize_observations=false",
                      updates_per_report=2)
    assert "error" not in row, row
    assert row["variant"] == "num_updates_per_batch=2 normalize_observations=false" and row["iterations"] == 2
    assert row["learner_ms_per_update"] == pytest.approx(1e3 * row["samples_per_update"] * (
        1 / row["samples_per_s"] - 1 / row["rollout_samples_per_s"]))
    loop = [{"env": "toy", "num_envs": 4, "env_steps_per_s": 1.0}, {"env": "toy", "num_envs": 8, "env_steps_per_s": 2.0}]
    assert run.with_env_loop_ratio(row, loop)["ppo_over_env_loop_pct"] == pytest.approx(50 * row["samples_per_s"])
    assert "ppo_over_env_loop_pct" not in run.with_env_loop_ratio(row, loop[:1])
    assert "must read FIELD=VALUE" in run.ppo_row("toy", PointMass(), 8, 2, variant="x")["error"]


def test_bad_ppo_variant_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        run.main(["--ppo_variants", "", "num_epochs=3"])
    assert exit_info.value.code == 2 and "unknown PPOConfig field 'num_epochs'" in capsys.readouterr().err


def test_profile_summary_of_a_synthetic_trace(tmp_path):
    from benchmarks import profile

    # two processes: a GPU whose kernels overlap (busy = the union of [0, 10], [5, 20], [30, 40] us = 30 of 40 us)
    # and a host thread with one event named twice
    events = [
        {"ph": "M", "name": "process_name", "pid": 1, "args": {"name": "/device:GPU:0"}},
        {"ph": "M", "name": "process_name", "pid": 2, "args": {"name": "/host:CPU"}},
        {"ph": "M", "name": "thread_name", "pid": 2, "tid": 7, "args": {"name": "python"}},
        {"ph": "X", "pid": 1, "tid": 0, "name": "fusion_a", "ts": 0, "dur": 10},
        {"ph": "X", "pid": 1, "tid": 0, "name": "fusion_b", "ts": 5, "dur": 15},
        {"ph": "X", "pid": 1, "tid": 0, "name": "fusion_a", "ts": 30, "dur": 10},
        {"ph": "X", "pid": 2, "tid": 7, "name": "step", "ts": 0, "dur": 4},
        {"ph": "X", "pid": 2, "tid": 7, "name": "step", "ts": 6, "dur": 4},
    ]
    assert profile.busy_us([(5, 20), (0, 10), (30, 40), (32, 35)]) == 30
    gpu, host = profile.summarise(events)
    assert gpu["process"] == "/device:GPU:0" and gpu["span_ms"] == pytest.approx(0.040)
    assert gpu["busy_ms"] == pytest.approx(0.030) and gpu["busy_pct"] == pytest.approx(75.0)
    assert gpu["top"][0] == {"thread": "0", "event": "fusion_a", "total_ms": pytest.approx(0.020), "count": 2}
    assert host["top"] == [{"thread": "python", "event": "step", "total_ms": pytest.approx(0.008), "count": 2}]
    path = tmp_path / "plugins/profile/run/perfetto_trace.json.gz"
    path.parent.mkdir(parents=True)
    with gzip.open(path, "wt") as f:
        json.dump({"traceEvents": events}, f)
    assert profile.find_trace(tmp_path) == path and profile.load_events(path) == events
    assert "### /device:GPU:0: busy 0.0 of 0.0 ms (75.0%)" in profile.markdown([gpu], "t")
    with pytest.raises(FileNotFoundError, match="no perfetto_trace"):
        profile.find_trace(tmp_path / "none")


def test_ppo_row_profile_and_host_time(tmp_path):
    from toy_env import PointMass

    # a traced row: the trace's summary next to it, and the host's time per report within the wall time per report
    row = run.ppo_row("toy", PointMass(), 8, 3, profile_dir=tmp_path / "trace")
    assert "error" not in row, row
    per_report = row["samples_per_update"] / row["samples_per_s"] * 1e3
    assert 0.0 <= row["host_ms_per_report"] < per_report
    assert "PPO, 8 envs, preset: 2 x 1 updates" in (tmp_path / "trace/profile.md").read_text()
    assert "device_busy_pct" not in row  # no GPU here
    assert run.slug("num_updates_per_batch=1 x") == "num_updates_per_batch_1_x"
