"""benchmarks/walltime.py: README's commands at a budget, and a table row from a child's timing record."""

import pytest

from benchmarks import walltime


def test_commands_are_readmes_at_the_budget(tmp_path):
    flat = walltime.command_argv("flat", tmp_path, None, None, ["--eval_episodes", "0"])
    assert flat[:1] == ["experiments.train_flat"] and flat[-2:] == ["--eval_episodes", "0"]
    assert "--num_timesteps 4e+07" in " ".join(flat) and "--num_envs 4096" in " ".join(flat)
    gap = " ".join(walltime.command_argv("gap", tmp_path, 64, 2.55e6, []))
    assert "--num_timesteps 1.83e+06 --full_range_timesteps 7.2e+05" in gap and "--num_envs 64" in gap
    assert walltime.command_argv("quickstart", tmp_path, None, None, []) == [
        "experiments.quickstart", "--out", str(tmp_path)]


def test_a_row_from_a_timing_record():
    # Launch at 0 s; one train call 10-110 s, 100-sample updates, reports every 10 s from 40 s (the first one
    # after 4 updates), an evaluation of 3 s and two saves of 1 s inside the call, one save after it.
    record = {"exit": 0, "child_end": 130.0, "cache_hits": 7,
              "compiles": [["jit(_fun)", 20.0], ["jit(generate_eval_unroll)", 5.0]],
              "eval_inits": [[44.0, 1.0]], "evals": [[45.0, 2.0]], "ckpts": [[60.0, 1.0], [100.0, 1.0], [120.0, 1.0]],
              "reports": [[40.0 + 10 * i, 400 + 200 * i, 0] for i in range(7)],
              "train_calls": [{"start": 10.0, "end": 110.0, "samples_per_update": 100, "start_step": 0}]}
    row = walltime.summarize(record, t_launch=0.0, t_exit=131.0)
    assert row["first_report_s"] == 40.0 and row["total_s"] == 131.0 and row["post_train_s"] == 20.0
    assert row["steady_samples_per_s"] == pytest.approx(1200 / 60.0)
    # the evaluation (with its construction) and the save at 60 s left out; the one at 100 s follows the last report
    assert row["train_samples_per_s"] == pytest.approx(1200 / (60.0 - 3.0 - 1.0))
    assert row["first_update_s"] == pytest.approx(40.0 - 300 / (1200 / 56.0))
    assert (row["eval_s"], row["evals"], row["ckpt_s"], row["ckpts"]) == (3.0, 1, 2.0, 2)
    assert row["share_pct"] == pytest.approx(5.0)
    assert (row["compile_s"], row["compiles"], row["cache_hits"], row["eval_compiles"]) == (25.0, 2, 7, 1)
    failed = walltime.summarize({"exit": 1, "train_calls": [], "compiles": [], "cache_hits": 0}, 0.0, 5.0)
    assert failed == {"exit": 1, "total_s": 5.0, "compile_s": 0, "compiles": 0, "cache_hits": 0, "eval_compiles": 0}
