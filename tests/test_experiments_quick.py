"""The study scripts' --quick modes write their tables, figures and reports (tiny untrained policy)."""

import csv
import json
import pathlib
import subprocess
import sys
import types

import jax
import pytest

from experiments import fixed_cpg, flat_gait_transition, study_policies

REPO = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def same_jax_cache(monkeypatch):
    """The scripts call common.setup(), which points JAX at $CPGRL_JAX_CACHE: keep the tests' cache."""
    monkeypatch.setenv("CPGRL_JAX_CACHE", jax.config.jax_compilation_cache_dir)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_flat_gait_transition_quick_writes_everything(tiny_policy_path, tmp_path):
    p = str(tiny_policy_path)
    assert flat_gait_transition.main(["--quick", "--walk_policy", p, "--trot_policy", p, "--out", str(tmp_path)]) == 0
    for name in ("per_speed.csv", "per_speed.md", "push_survival.csv", "push_survival.md", "dcm_and_push.png",
                 "cot.png", "gait_walk_0.5.png", "gait_trot_0.5.png", "report.md", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = _rows(tmp_path / "per_speed.csv")
    assert [(r["gait"], float(r["speed"])) for r in rows] == [("walk", 0.5), ("walk", 1.0), ("trot", 0.5),
                                                             ("trot", 1.0)]
    assert {"cot", "dcm_lateral_m", "max_push_N", "observed_gait", "fall_rate"} <= set(rows[0])
    assert len(_rows(tmp_path / "push_survival.csv")) == 2 * 2 * 2  # gaits x speeds x forces
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["comparison"]) == {"cot", "dcm_lateral_m", "max_push_N"}
    report = (tmp_path / "report.md").read_text()
    assert "cost of transport" in report and "lateral DCM offset" in report and "push" in report


@pytest.mark.slow
def test_fixed_cpg_quick_writes_everything(tiny_policy_path, tmp_path):
    assert fixed_cpg.main(["--quick", "--trot_policy", str(tiny_policy_path), "--out", str(tmp_path)]) == 0
    names = ["ablation.csv", "ablation.md", "base_x.png", "report.md", "summary.json"]
    names += [f"cpg_{kind}_{case}.png" for kind in ("states", "inputs")
              for case in ("closed_loop", "case1", "case2", "case3")]
    for name in names:
        assert (tmp_path / name).stat().st_size > 0, name
    rows = _rows(tmp_path / "ablation.csv")
    assert rows[0]["case"] == "closed loop" and len(rows) == 4
    assert all(r["case"].startswith("frozen at") for r in rows[1:])


def test_flat_gait_transition_trend_logic():
    speeds = (0.2, 0.4, 0.6, 0.8)
    better = flat_gait_transition.trot_better([1.0, 1.0, 1.0, float("nan")], [2.0, 0.5, 0.9, 3.0], True)
    assert better.tolist() == [False, True, True, True]  # a walk that fell everywhere loses
    assert flat_gait_transition.transition_speed(speeds, better) == 0.4
    assert flat_gait_transition.transition_speed(speeds, [True, False, True, False]) is None
    assert flat_gait_transition.transition_speed(speeds, [True] * 4) == 0.2
    assert flat_gait_transition.trot_better([10.0], [float("nan")], False).tolist() == [False]


def test_missing_policy_without_train_is_a_usage_error(tmp_path, capsys):
    assert fixed_cpg.main(["--quick", "--out", str(tmp_path)]) == 2
    assert "--trot_policy" in capsys.readouterr().err


def test_train_flag_trains_the_missing_gait_on_the_flat_env(tiny_policy_path, tmp_path, monkeypatch):
    import cpgrl_jax.training

    calls = []

    def fake_train(env, ppo_cfg, run_dir, **kwargs):
        calls.append((env, ppo_cfg, run_dir, kwargs))
        return types.SimpleNamespace(policy_path=tiny_policy_path)

    monkeypatch.setattr(cpgrl_jax.training, "train", fake_train)
    args = flat_gait_transition.parse_args(["--quick", "--train", "--out", str(tmp_path)])
    gp = study_policies.gait_policy(args, "walk", tmp_path, (0.2, 2.2))
    (env, ppo_cfg, run_dir, kwargs), = calls
    assert env.config.cpg.gait == "walk" and env.config.command_range == (0.2, 2.2)
    assert ppo_cfg.num_envs == 8 and run_dir == tmp_path / "train_walk" and kwargs["env_name"] == "flat"
    assert gp.env.config.cpg.gait == "walk" and gp.path == tiny_policy_path


@pytest.mark.parametrize("module", ["experiments.flat_gait_transition", "experiments.fixed_cpg"])
def test_scripts_run_as_modules(module):
    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120,
                         check=True, cwd=REPO)
    assert "--quick" in out.stdout and "--train" in out.stdout
