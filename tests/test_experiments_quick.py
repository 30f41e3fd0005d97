"""The study scripts' --quick modes write their tables, figures and reports (tiny untrained policy)."""

import csv
import dataclasses
import json
import math
import pathlib
import subprocess
import sys
import types

import jax
import numpy as np
import pytest

from experiments import fixed_cpg, flat_gait_transition, gap_study, study_policies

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
    # Two "seeds" of the walk (the same policy twice: identical rows, a zero-width interval), one of the trot.
    argv = ["--quick", "--walk_policy", p, p, "--trot_policy", p, "--out", str(tmp_path)]
    assert flat_gait_transition.main(argv) == 0
    for name in ("per_speed.csv", "per_speed.md", "across_seeds.csv", "across_seeds.md", "push_survival.csv",
                 "push_survival.md", "gait_transition.png", "gait_walk_0.5.png", "gait_trot_0.5.png", "report.md",
                 "summary.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = _rows(tmp_path / "per_speed.csv")
    assert [(r["gait"], int(r["seed"]), float(r["speed"])) for r in rows] == [
        ("walk", 0, 0.5), ("walk", 0, 1.0), ("walk", 1, 0.5), ("walk", 1, 1.0), ("trot", 0, 0.5), ("trot", 0, 1.0)]
    assert {"cot", "cot_passive", "dcm_lateral_m", "max_push_N", "max_push_bracket_N", "observed_gait", "fall_rate",
            "phase_FR", "phase_HL", "phase_HR", "phase_coherence"} <= set(rows[0])
    for r in rows:
        assert all(0.0 <= float(r[k]) < 1.0 for k in ("phase_FR", "phase_HL", "phase_HR"))
        assert 0.0 <= float(r["phase_coherence"]) <= 1.0
        assert float(r["max_push_bracket_N"]) <= 10.0 or float(r["max_push_bracket_N"]) == float("inf")
    for key in ("cot", "dcm_lateral_m", "max_push_N"):  # the same policy, the same key: the same numbers
        assert [r[key] for r in rows[:2]] == [r[key] for r in rows[2:4]]
    seeds = _rows(tmp_path / "across_seeds.csv")
    assert [(r["gait"], int(r["seeds"])) for r in seeds] == [("walk", 2), ("walk", 2), ("trot", 1), ("trot", 1)]
    assert seeds[0]["cot_low"] == seeds[0]["cot"] == seeds[0]["cot_high"] == rows[0]["cot"]
    assert seeds[2]["cot_low"] == "nan"  # one seed: no interval
    survival = _rows(tmp_path / "push_survival.csv")
    assert sum(r["stage"] == "grid" for r in survival) == 3 * 2 * 2  # policies x speeds x forces
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["comparison"]) == {"cot", "dcm_lateral_m", "max_push_N"}
    assert set(summary["verdict"]) == {"v_star", "cot_walk_cheaper_below", "cot_trot_cheaper_above",
                                       "push_differs_at"}
    report = (tmp_path / "report.md").read_text()
    assert "cost of transport" in report and "lateral DCM offset" in report and "push" in report


@pytest.mark.slow
def test_flat_gait_transition_one_gait(tiny_policy_path, tmp_path):
    # The uncoupled CPG ("none"): its rows show the gait it chose, footfalls and CPG phase lags.
    argv = ["--quick", "--gaits", "none", "--none_policy", str(tiny_policy_path), "--out", str(tmp_path)]
    assert flat_gait_transition.main(argv) == 0
    rows = _rows(tmp_path / "per_speed.csv")
    assert {r["gait"] for r in rows} == {"none"}
    for r in rows:
        assert all(0.0 <= float(r[f"cpg_lag_{leg}"]) < 1.0 for leg in ("FR", "HL", "HR"))
        assert 0.0 <= float(r["cpg_lag_coherence"]) <= 1.0
    assert json.loads((tmp_path / "summary.json").read_text())["comparison"] == {}
    assert "no comparison" in (tmp_path / "report.md").read_text()
    assert json.loads((tmp_path / "summary.json").read_text())["verdict"] is None
    assert (tmp_path / "gait_transition.png").stat().st_size > 0 and (tmp_path / "gait_none_0.5.png").exists()
    assert not (tmp_path / "gait_trot_0.5.png").exists()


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


def test_flat_gait_transition_compare_names_each_gaits_speeds():
    speeds = (0.3, 0.5, 1.0)
    measures = {"walk": ([1.8, 1.2, 1.1], [0.06, 0.08, 0.10], [25.0, 25.0, 20.0]),
                "trot": ([1.0, 1.0, 1.2], [0.01, 0.02, 0.03], [30.0, 25.0, 40.0])}
    rows = [{"gait": g, "speed": v, "cot": cot[i], "dcm_lateral_m": dcm[i], "max_push_N": push[i]}
            for g, (cot, dcm, push) in measures.items() for i, v in enumerate(speeds)]
    c = flat_gait_transition.compare(rows, speeds)
    assert (c["cot"]["trot_better_at"], c["cot"]["walk_better_at"]) == ([0.3, 0.5], [1.0])
    assert c["cot"]["trot_better_from"] is None
    assert flat_gait_transition._sentence(c["cot"]) == ("no single crossover: trot better at [0.3, 0.5] m/s; "
                                                        "walk better at [1.0] m/s")
    assert flat_gait_transition._sentence(c["dcm_lateral_m"]) == "trot beats walk at every speed tested"
    # The 25 N tie at 0.5 m/s is neither gait's; trot wins from 1.0 m/s on.
    assert (c["max_push_N"]["trot_better_at"], c["max_push_N"]["walk_better_at"]) == ([0.3, 1.0], [])
    assert flat_gait_transition._sentence(c["max_push_N"]).startswith("trot beats walk from 1.0 m/s on")


def test_seed_interval_is_students_t_over_the_finite_seeds():
    mean, low, high = flat_gait_transition.seed_interval([1.0, 2.0, 3.0, float("nan")])
    half = 4.302652729911275 * 1.0 / 3 ** 0.5  # t(0.975, 2) * sd / sqrt(n)
    assert mean == 2.0 and abs(low - (2.0 - half)) < 1e-9 and abs(high - (2.0 + half)) < 1e-9
    one = flat_gait_transition.seed_interval([5.0])
    assert one[0] == 5.0 and all(x != x for x in one[1:])
    assert all(x != x for x in flat_gait_transition.seed_interval([float("nan")]))


def test_cpg_lags_are_each_legs_phase_behind_fl():
    t = np.arange(300) * 0.01
    locked = 2 * np.pi * 2.0 * t[:, None] - 2 * np.pi * np.array([0.0, 0.5, 0.5, 0.0])  # a trot at 2 Hz
    drifting = locked + np.stack([np.zeros_like(t), 2 * np.pi * 0.7 * t, np.zeros_like(t), np.zeros_like(t)], -1)
    traj = types.SimpleNamespace(cpg_theta=np.stack([locked, drifting], axis=1), alive=np.ones((300, 2), bool),
                                 dt=0.01)
    lag, coherence = flat_gait_transition.cpg_lags(traj, warmup_s=0.5)
    np.testing.assert_allclose(np.minimum(lag[0], 1.0 - lag[0]), [0.0, 0.5, 0.5, 0.0], atol=1e-5)
    np.testing.assert_allclose(coherence[0], 1.0, atol=1e-5)
    assert coherence[1, 1] < 0.5 and coherence[1, 2] > 0.99  # FR's lag slides 0.7 cycles/s; HL's holds


def test_crossovers_are_interpolated_between_tested_speeds():
    speeds = (0.3, 0.5, 0.7, 0.9)
    walk, trot = [1.0, 1.0, 1.0, 1.0], [1.2, 1.1, 0.9, 1.05]  # trot cheaper only at 0.7
    found = flat_gait_transition.crossover_speeds(speeds, walk, trot)
    assert [c["to"] for c in found] == ["trot", "walk"]
    assert abs(found[0]["speed"] - 0.6) < 1e-9 and abs(found[1]["speed"] - (0.7 + 0.2 * 0.1 / 0.15)) < 1e-9
    assert flat_gait_transition.crossover_speeds(speeds, walk, [0.5] * 4) == []
    # higher is better (push): the trot overtaking the walk is a crossover "to trot"
    assert flat_gait_transition.crossover_speeds((0.3, 0.5), [30.0, 30.0], [20.0, 40.0], False)[0]["to"] == "trot"


def test_verdict_needs_the_seed_intervals_apart_on_both_sides_of_v_star():
    speeds = (0.3, 0.5, 0.7, 0.9, 1.1)
    walk = {"cot": [1.0, 1.1, 1.2, 1.3, 1.4], "dcm_lateral_m": [0.05] * 5, "max_push_N": [30.0] * 5}
    trot = {"cot": [1.3, 1.3, 1.2 - 1e-3, 1.1, 1.0], "dcm_lateral_m": [0.02] * 5,
            "max_push_N": [30.0, 31.0, 35.0, 40.0, 45.0]}

    def rows(half):  # every interval +-half around the mean
        return [{"gait": g, "speed": v, **{f"{m}{end}": x[m][i] + d for m in x
                                            for end, d in (("", 0.0), ("_low", -half[m]), ("_high", half[m]))},
                 "max_push_bracket_N": 2.5}
                for g, x in (("walk", walk), ("trot", trot)) for i, v in enumerate(speeds)]

    narrow = {"cot": 0.02, "dcm_lateral_m": 0.001, "max_push_N": 1.0}
    c = flat_gait_transition.compare(rows(narrow), speeds)
    verdict = flat_gait_transition.study_verdict(c, speeds)
    assert abs(verdict["v_star"] - 0.7) < 1e-2
    assert verdict["cot_walk_cheaper_below"] and verdict["cot_trot_cheaper_above"]  # 0.3 below, 1.1 above
    assert verdict["push_differs_at"] == [0.7, 0.9, 1.1]  # 31 vs 30 N at 0.5 m/s: within the 2.5 N bracket
    wide = {**narrow, "cot": 0.5}
    verdict = flat_gait_transition.study_verdict(flat_gait_transition.compare(rows(wide), speeds), speeds)
    assert verdict["cot_walk_cheaper_below"] is False and verdict["cot_trot_cheaper_above"] is False
    never_cheaper = [{**r, "cot": 2.0} if r["gait"] == "trot" else r for r in rows(narrow)]
    assert flat_gait_transition.study_verdict(flat_gait_transition.compare(never_cheaper, speeds), speeds) == {
        "v_star": None, "cot_walk_cheaper_below": None, "cot_trot_cheaper_above": None, "push_differs_at": None}


def test_gait_policy_env_is_the_trained_one_with_the_studied_gait(tiny_policy_path, tmp_path):
    # envs.from_checkpoint: the stored config (robot, CPG, ...) with the gait's coupling.
    args = flat_gait_transition.parse_args(["--quick", "--walk_policy", str(tiny_policy_path), "--out", str(tmp_path)])
    gp, = study_policies.gait_policies(args, "walk", tmp_path, (0.2, 2.2))
    assert (gp.env.config.robot, gp.env.config.cpg.gait, gp.env.config.cpg.coupling_strength) == ("go1", "walk", 1.0)
    assert gp.path == tiny_policy_path and gp.env.env_name == "flat"
    assert gp.env.config.physics.passive_joints == "urdf"  # the tiny policy's config records the field
    args = flat_gait_transition.parse_args(["--quick", "--walk_policy", str(tiny_policy_path), "--eval_passive_joints",
                                            "mjcf", "--out", str(tmp_path)])
    gp, = study_policies.gait_policies(args, "walk", tmp_path, (0.2, 2.2))
    assert gp.env.config.physics.passive_joints == "mjcf" and float(gp.env.mj_model.dof_damping[-1]) == 2.0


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
    assert env.config.cpg.coupling_strength == study_policies.TRAIN_COUPLING_STRENGTH == 5.0
    assert ppo_cfg.num_envs == 8 and run_dir == tmp_path / "train_walk" and kwargs["env_name"] == "flat"
    assert gp.env.config.cpg.gait == "walk" and gp.path == tiny_policy_path
    args = flat_gait_transition.parse_args(["--quick", "--train", "--train_coupling_strength", "2", "--out", "x"])
    study_policies.gait_policy(args, "trot", tmp_path, (0.5, 1.0))
    assert calls[-1][0].config.cpg.coupling_strength == 2.0 and calls[-1][0].config.cpg.gait == "trot"
    # --train_seeds: one run per seed from --seed on, each in its own directory; --passive_joints reaches the env
    args = flat_gait_transition.parse_args(["--quick", "--train", "--train_seeds", "2", "--seed", "7",
                                            "--passive_joints", "mjcf", "--out", "x"])
    del calls[:]
    assert len(study_policies.gait_policies(args, "trot", tmp_path, (0.5, 1.0))) == 2
    assert [(c[1].seed, c[2].name) for c in calls] == [(7, "train_trot_seed7"), (8, "train_trot_seed8")]
    assert {c[0].config.physics.passive_joints for c in calls} == {"mjcf"}


@pytest.mark.slow
def test_quickstart_trains_evaluates_and_reports(tmp_path):
    """README's main command, at a tinier size: every stage runs and writes its file."""
    from experiments import quickstart

    assert quickstart.main(["--num_envs", "8", "--num_timesteps", "800", "--eval_episodes", "2", "--eval_seconds", "3",
                            "--out", str(tmp_path)]) == 0
    for name in ("metrics.csv", "eval.csv", "eval.md", "speed_tracking.png", "gait_diagram.png", "cpg_states.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert (tmp_path / "policy").is_dir()
    report = (tmp_path / "report.md").read_text()
    assert report.startswith("# cpgrl-jax quickstart report") and "trot coupling" in report and "8 envs" in report
    assert [float(r["command"]) for r in _rows(tmp_path / "eval.csv")] == [0.5, 1.0]
    shipped = _rows(tmp_path / "eval_shipped.csv")  # the shipped trot policy at the same speeds
    assert [float(r["command"]) for r in shipped] == [0.5, 1.0] and "shipped go1_trot" in report
    assert all(float(r["fall_rate"]) == 0.0 and abs(float(r["speed_error"])) < 0.15 for r in shipped)
    clips = list(tmp_path.glob("shipped_go1_trot.*"))  # rendered where an OpenGL context exists, else said why
    assert (clips and clips[0].stat().st_size > 0 and f"]({clips[0].name})" in report) or "No clip:" in report


@pytest.mark.parametrize("module", ["experiments.flat_gait_transition", "experiments.fixed_cpg",
                                    "experiments.gap_study"])
def test_scripts_run_as_modules(module):
    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120,
                         check=True, cwd=REPO)
    assert "--quick" in out.stdout and "--train" in out.stdout


# ----------------------------------------------------------------------------- gap study


@pytest.fixture(scope="module")
def tiny_gap_policy_path(tmp_path_factory):
    """An untrained gap policy (heightmap, v=zero, f=low, p=low; 32x32 MLPs), saved without training."""
    import jax.numpy as jnp
    from brax.training.acme import running_statistics, specs

    from cpgrl_jax import rewards
    from cpgrl_jax.observations import PROPRIO_SIZE
    from cpgrl_jax.training import checkpoint as ckpt
    from cpgrl_jax.training import policy as policy_lib
    from cpgrl_jax.training import presets

    obs_size, action_size = PROPRIO_SIZE + 12 + 1 + 60, 12  # proprioception, last action, v_max, 12 x 5 height map
    cfg = presets.scale_to_num_envs("isaacgym", 8, num_timesteps=192, num_evals=2, num_eval_envs=8,
                                    episode_length=100, policy_hidden_layer_sizes=(32, 32),
                                    value_hidden_layer_sizes=(32, 32))
    env_config = {"robot": "go1", "observation": "heightmap",
                  "rewards": dataclasses.asdict(rewards.gap_reward_weights("zero", "low", "low"))}
    meta = ckpt.CheckpointMetadata(step=0, wall_time_s=0.0, observation_size=(obs_size,), action_size=action_size,
                                   ppo_config=cfg.to_dict(), env_name="gap", env_config=env_config)
    network = policy_lib.make_ppo_network(meta)
    k_policy, k_value = jax.random.split(jax.random.PRNGKey(0))
    params = (running_statistics.init_state(specs.Array((obs_size,), jnp.float32)),
              network.policy_network.init(k_policy), network.value_network.init(k_value))
    return ckpt.save_checkpoint(tmp_path_factory.mktemp("tiny_gap_policy") / "policy", params, meta)


@pytest.mark.slow
@pytest.mark.xdist_group("gap_ppo")
def test_gap_study_quick_train_writes_everything(tiny_gap_policy_path, tmp_path):
    zero, high = "heightmap_vzero_flow_plow", "heightmap_vhigh_flow_plow"
    # --quick studies v=zero and v=high: v=zero uses the given policy, v=high is trained.
    assert gap_study.main(["--quick", "--train", "--policy", f"{zero}={tiny_gap_policy_path}",
                           "--out", str(tmp_path)]) == 0
    for name in ("gap_study.csv", "gap_study.md", "gap_gaits.csv", "gap_gaits.md", "gap_falls.csv", "gap_falls.md",
                 "gap_summary.csv", "gap_summary.md", "success_vs_width.png", "gait_shares.png", "report.md",
                 "summary.json", *(f"course_{kind}_{slug}.png" for kind in ("cpg", "footfalls", "orientation") for slug in (zero, high))):
        assert (tmp_path / name).stat().st_size > 0, name
    example = json.loads((tmp_path / "summary.json").read_text())["settings"][0]["example_course"]
    assert (example["width"], example["episode"]) == (0.3, 2)  # the first course of the widest width (2 per width)
    assert "example_course" not in _rows(tmp_path / "gap_summary.csv")[0]  # summary.json only
    assert (tmp_path / f"train_{high}" / "policy").is_dir() and not (tmp_path / f"train_{zero}").exists()
    rows = _rows(tmp_path / "gap_study.csv")
    assert [(r["setting"], float(r["width"])) for r in rows] == [(zero, 0.15), (zero, 0.3), (high, 0.15), (high, 0.3)]
    assert {"viability", "speed", "success", "gaps_crossed", "mean_speed", "peak_force", "cot",
            "airborne_near_gaps", "falls_near_gaps", "time_near_gaps", "fall_rate", "action_saturation",
            "action_jump", *gap_study.PHASE_SHIFT_COLUMNS} <= set(rows[0])
    assert all(0.0 <= float(r["action_saturation"]) <= 1.0 and 0.0 <= float(r["action_jump"]) <= 2.0 for r in rows)
    gait_rows = _rows(tmp_path / "gap_gaits.csv")
    assert [(r["setting"], float(r["width"]), r["where"]) for r in gait_rows] == [
        (s, w, where) for s in (zero, high) for w in (0.15, 0.3) for where in ("near_gaps", "away")]
    assert {"samples", "airborne", "windows", "walk", "trot", "pace", "bound", "pronk", "other", "flight",
            *(f"cpg_{g}" for g in ("walk", "trot", "pace", "bound", "pronk", "other"))} <= set(gait_rows[0])
    for r in gait_rows:  # the CPG-phase gait shares are of the same windows as the footfall ones
        assert int(r["windows"]) == 0 or sum(float(r[f"cpg_{g}"]) for g in gap_study.GAITS) == pytest.approx(1.0)
    assert {"flight_near", "flight_away", "cpg_pronk_near", "cpg_pronk_away", "action_saturation",
            *gap_study.PHASE_SHIFT_COLUMNS} <= set(_rows(tmp_path / "gap_summary.csv")[0])
    fall_rows = _rows(tmp_path / "gap_falls.csv")  # 5 landing bins and the final platform per block
    assert [(r["setting"], float(r["width"])) for r in fall_rows][::6] == [(zero, 0.15), (zero, 0.3), (high, 0.15),
                                                                          (high, 0.3)]
    assert len(fall_rows) == 24 and all(int(r["falls"]) <= int(r["reached"]) for r in fall_rows)
    assert [r["setting"] for r in _rows(tmp_path / "gap_summary.csv")] == [zero, high]
    report = (tmp_path / "report.md").read_text()
    assert "Trot -> pronk switching in front of gaps under high viability weight" in report
    assert "From zero -> high viability weight" in report and "Device:" in report and "--quick" in report
    assert json.loads((tmp_path / "summary.json").read_text())["policies"][zero] == str(tiny_gap_policy_path)


@pytest.mark.parametrize("argv, message", [
    (["--settings", "obs=radar"], "unknown observation"),
    (["--settings", "nonsense"], "unknown setting"),
    (["--policy", "heightmap_vhigh_flow_plow"], "SLUG=PATH"),
    (["--policy", "heightmap_vultra_flow_plow=x"], "unknown viability level"),
    (["--policy", "heightmap_vhigh_flow_plow=/nonexistent/policy"], "/nonexistent/policy"),
    (["--settings", "v=zero"], "give --policy SLUG=PATH or --train"),
    ([], "nothing to study"),
    (["--debounce", "-1", "--train"], "debounce"),
])
def test_gap_study_bad_input_is_a_usage_error(argv, message, tmp_path, capsys):
    assert gap_study.main(["--quick", "--out", str(tmp_path), *argv]) == 2
    assert message in capsys.readouterr().err


def test_gap_study_policy_of_another_setting_is_refused(tiny_gap_policy_path, tmp_path, capsys):
    assert gap_study.main(["--policy", f"heightmap_vhigh_flow_plow={tiny_gap_policy_path}", "--out",
                           str(tmp_path)]) == 2
    assert "trained as heightmap_vzero_flow_plow" in capsys.readouterr().err


def test_a_policy_of_the_other_task_is_refused(tiny_policy_path, tiny_gap_policy_path, tmp_path, capsys):
    from experiments import eval_gap

    assert eval_gap.main(["--policy", str(tiny_policy_path), "--out", str(tmp_path)]) == 2
    assert f"{tiny_policy_path} holds a 'flat' policy, not a 'gap' one" in capsys.readouterr().err
    assert gap_study.main(["--quick", "--policy", f"heightmap_vhigh_flow_plow={tiny_policy_path}", "--out",
                           str(tmp_path)]) == 2
    assert "holds a 'flat' policy" in capsys.readouterr().err
    assert fixed_cpg.main(["--quick", "--trot_policy", str(tiny_gap_policy_path), "--out", str(tmp_path)]) == 2
    assert f"{tiny_gap_policy_path} holds a 'gap' policy, not a 'flat' one" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_gap_study_gait_window_and_debounce_flags():
    from cpgrl_jax.analysis import gaps  # pylint: disable=import-outside-toplevel

    config = lambda argv: gap_study.study_config_from_args(gap_study.parse_args(argv)).gaits  # noqa: E731
    assert config([]) == gaps.GapGaitConfig() and config(["--quick"]) == gap_study.QUICK.gaits  # defaults unchanged
    assert (config([]).window_s, config([]).debounce) == (0.4, 1)
    assert config(["--gait_window", "0.8", "--debounce", "3"]) == gaps.GapGaitConfig(window_s=0.8, debounce=3)
    assert config(["--quick", "--debounce", "0"]) == dataclasses.replace(gap_study.QUICK.gaits, debounce=0)


def test_gap_study_example_course_is_the_first_of_the_widest_width_at_the_first_speed():
    from cpgrl_jax.analysis import gaps  # pylint: disable=import-outside-toplevel

    cfg = gaps.GapEvalConfig(widths=(0.1, 0.3, 0.2), speeds=(1.0, 1.3), courses=4)
    assert gap_study.example_course(cfg) == (0.3, 1.0, 8)  # blocks (0.1, 1.0), (0.1, 1.3), then (0.3, 1.0)


def test_course_plot_titles_name_the_course():
    random = gap_study.course_title("heightmap", {"width": 0.3, "speed": 1.3}, 8, False)
    assert random == "heightmap: 0.3 m gaps, v_max 1.3 m/s, 8 gaps crossed, did not fall"
    fixed = gap_study.course_title("authors", {"width": float("nan"), "speed": 1.0}, 1, True)
    assert fixed == "authors: the authors' course, v_max 1 m/s, 1 gap crossed, fell"


def test_gap_study_settings_names_and_plan():
    setting = gap_study.Setting.parse("obs=lidar,v=low")
    assert setting == gap_study.Setting.parse("lidar_vlow_flow_plow") and setting.force == "low"
    assert setting.name == "obs=lidar,v=low,f=low,p=low" and setting.slug == "lidar_vlow_flow_plow"
    assert [s.slug for s in gap_study.DEFAULT_SETTINGS] == [
        "heightmap_vzero_flow_plow", "heightmap_vlow_flow_plow", "heightmap_vmedium_flow_plow",
        "heightmap_vhigh_flow_plow", "blind_vhigh_flow_plow", "features_vhigh_flow_plow", "lidar_vhigh_flow_plow"]
    args = gap_study.parse_args(["--train", "--policy", "lidar_vzero_fhigh_plow=P", "--settings", "v=high"])
    settings, given = gap_study.plan_settings(args)
    assert [s.slug for s in settings] == ["heightmap_vhigh_flow_plow", "lidar_vzero_fhigh_plow"]
    assert given == {settings[1]: pathlib.Path("P")}


def _hand_made_gap_record(dt=0.01, steps=300):
    """One episode at 1 m/s over gaps [1.0, 1.2] and [2.2, 2.4] m: trot, but pronk in the 24 samples up to
    each gap crossing (t = 120 and 240), in the footfalls (4 samples of stance, 4 of flight) and the CPG phases
    (FR and HL half a cycle behind FL, HR with it; all four together in the pronk)."""
    import jax.numpy as jnp

    from cpgrl_jax.analysis.gaps import GapRecord
    from cpgrl_jax.terrain.gaps import GapCourseConfig, fixed_layout, gaps_crossed

    layout = fixed_layout(0.2, 1.0, GapCourseConfig(num_gaps=2))
    assert jnp.allclose(layout.gap_start, jnp.array([1.0, 2.2]))
    t = jnp.arange(steps)
    x = 0.01 * t + 0.005  # half a sample off the gap edges
    phase = (t % 8)[:, None] + jnp.array([0, 4, 4, 0])  # FL, FR, HL, HR: diagonals together
    trot = (phase % 8) < 4
    pronk = jnp.repeat(((t % 8) < 4)[:, None], 4, axis=1)
    at_gap = ((t >= 97) & (t <= 120)) | ((t >= 217) & (t <= 240))
    contact = jnp.where(at_gap[:, None], pronk, trot)
    theta_fl = 2 * jnp.pi * t[:, None] / 8
    behind = jnp.where(at_gap[:, None], 0.0, jnp.pi * jnp.array([0.0, 1.0, 1.0, 0.0]))
    ones = jnp.ones((steps, 1))
    record = GapRecord(base_x=x[:, None], forward_speed=ones, contact=contact[:, None], peak_foot_force=ones,
                       gaps_crossed=gaps_crossed(layout, x)[:, None], fall=jnp.zeros((steps, 1), bool),
                       live=jnp.ones((steps, 1), bool), power=ones,
                       cpg_phase=jnp.mod(theta_fl - behind, 2 * jnp.pi)[:, None])
    return record, jax.tree.map(lambda a: a[None], layout)


def test_gap_gaits_windows_near_and_away_from_gaps():
    import numpy as np

    from cpgrl_jax.analysis import gaps
    from cpgrl_jax.analysis.gait import GAITS

    record, layouts = _hand_made_gap_record()
    eval_cfg = gaps.GapEvalConfig(widths=(0.2,), speeds=(1.0,), courses=1, seconds=3.0, warmup_s=0.3, near_gap=0.3)
    gait_cfg = gaps.GapGaitConfig(window_s=0.24, hop_s=0.1, away_distance=0.2)
    g = jax.tree.map(np.asarray, gaps.gap_gaits(record, layouts, eval_cfg, gait_cfg, dt=0.01))
    assert g.near_valid.tolist() == [[True, True]]
    assert [GAITS[c] for c in g.near_class[0]] == ["pronk", "pronk"]
    # Away windows (starts every 10 samples, base > 0.2 m from both gaps, after 0.3 s): before the first gap
    # (x < 0.8 m), on the landing (1.4-2.0 m) and on the final platform (> 2.6 m).
    starts = np.arange(g.away_valid.shape[1]) * 10
    assert starts[g.away_valid[0]].tolist() == [30, 40, 50, 140, 150, 160, 170, 260, 270]
    assert {GAITS[c] for c in g.away_class[0][g.away_valid[0]]} == {"trot"}
    assert [GAITS[c] for c in g.near_phase_class[0]] == ["pronk", "pronk"]
    assert {GAITS[c] for c in g.away_phase_class[0][g.away_valid[0]]} == {"trot"}
    # The pronk's flights last 40 ms: no flight event at the default 50 ms, one in each crossing window at 40 ms.
    assert not g.near_flight.any() and not g.away_flight.any()  # of every candidate window, valid or not
    short = gaps.gap_gaits(record, layouts, eval_cfg, dataclasses.replace(gait_cfg, min_flight_s=0.04), dt=0.01)
    assert np.asarray(short.near_flight).tolist() == [[True, True]]
    assert not np.asarray(short.away_flight & short.away_valid).any()
    with pytest.raises(ValueError, match="cpg_phase"):
        gaps.gap_gaits(record.replace(cpg_phase=None), layouts, eval_cfg, gait_cfg, dt=0.01)
    x, t = np.asarray(record.base_x[:, 0]), np.arange(300)
    near = ((x >= 0.7) & (x <= 1.5)) | ((x >= 1.9) & (x <= 2.7))
    assert g.samples_near.tolist() == [near.sum()] and g.samples_away.tolist() == [(~near & (t >= 30)).sum()]
    assert g.airborne_away.tolist() == [0] and g.airborne_near.tolist() == [24]  # pronk flight: 3 x 4 per gap
    assert gaps.gait_counts(g.away_class, g.away_valid)[GAITS.index("trot")] == 9
    # Footfalls: the pronk windows have every leg in phase with FL, the trot windows FR and HL half a cycle
    # after FL and HR with it; every window repeats the same phases and has half its samples in stance.
    near_phase, near_consistency, near_duty, _ = (np.asarray(x) for x in gaps.pooled_footfalls(g.near_features,
                                                                                                 g.near_valid))
    away_phase, away_consistency, away_duty, _ = (np.asarray(x) for x in gaps.pooled_footfalls(g.away_features,
                                                                                                 g.away_valid))
    np.testing.assert_allclose(np.minimum(near_phase, 1 - near_phase), 0.0, atol=1e-5)
    np.testing.assert_allclose(away_phase, [0.0, 0.5, 0.5, 0.0], atol=1e-5)
    np.testing.assert_allclose(np.r_[near_consistency, away_consistency], 1.0, atol=1e-5)
    assert near_duty == pytest.approx(0.5, abs=0.05) and away_duty == pytest.approx(0.5, abs=0.05)
    rows, pooled, counts = gap_study.gait_tables(gap_study._head(gap_study.Setting()), g, gaps.eval_blocks(eval_cfg))
    assert [r["where"] for r in rows] == ["near_gaps", "away"] and pooled["near_gaps"]["pronk"] == 1.0
    assert (pooled["near_gaps"]["cpg_pronk"], pooled["away"]["cpg_trot"]) == (1.0, 1.0)
    assert pooled["away"]["cpg_other"] == 0.0
    assert pooled["near_gaps"]["flight"] == 0.0
    short_rows, _, _ = gap_study.gait_tables({}, jax.tree.map(np.asarray, short), gaps.eval_blocks(eval_cfg))
    assert [r["flight"] for r in short_rows] == [1.0, 0.0]
    # Crossings of wide gaps pooled apart: both gaps are 0.2 m, so none is at least 0.30 m wide; call the second
    # 0.35 m wide and give only its window a flight, and the wide row holds that one window.
    np.testing.assert_allclose(g.near_width, [[0.2, 0.2]])
    assert pooled["near_wide_gaps"]["windows"] == 0
    mixed = g.replace(near_width=np.array([[0.2, 0.35]]), near_flight=np.array([[False, True]]))
    _, mixed_pooled, mixed_counts = gap_study.gait_tables({}, mixed, gaps.eval_blocks(eval_cfg), wide_gap=0.30)
    assert (mixed_pooled["near_gaps"]["windows"], mixed_pooled["near_gaps"]["flight"]) == (2, 0.5)
    assert (mixed_pooled["near_wide_gaps"]["windows"], mixed_pooled["near_wide_gaps"]["flight"]) == (1, 1.0)
    _, all_wide, _ = gap_study.gait_tables({}, mixed, gaps.eval_blocks(eval_cfg), wide_gap=0.2)
    assert all_wide["near_wide_gaps"]["windows"] == 2
    # Per episode counts (one episode here) and the intervals over episodes: one episode, no spread.
    assert {k: v.tolist() for k, v in mixed_counts["near_gaps"].items()} == {
        "windows": [2], "trot": [0], "pronk": [2], "cpg_trot": [0], "cpg_pronk": [2], "flight": [1]}
    assert counts["away"]["windows"].tolist() == [9] and counts["near_wide_gaps"]["windows"].tolist() == [0]
    assert (mixed_pooled["near_gaps"]["flight_low"], mixed_pooled["near_gaps"]["flight_high"]) == (0.5, 0.5)
    assert pooled["away"]["cpg_trot_low"] == pooled["away"]["cpg_trot_high"] == 1.0
    assert math.isnan(pooled["near_wide_gaps"]["flight_low"])  # no window
    assert [pooled["away"][f"phase_{leg}"] for leg in ("FR", "HL", "HR")] == pytest.approx([0.5, 0.5, 0.0], abs=1e-5)
    assert "FR 0.50 / HL 0.50 / HR 0.00 cycles (consistency 1.00 / 1.00 / 1.00)" in gap_study.footfalls_text(
        pooled["away"])
    summary = gap_study.summarize(gap_study._head(gap_study.Setting()),
                                  [{"success": 1.0, "gaps_crossed": 2.0, "mean_speed": 1.0, "peak_force": 1.0,
                                    "cot": 1.0, "action_saturation": 0.25, "action_jump": 0.1}], pooled, margin=0.1)
    assert summary["trot_to_pronk"] and summary["main_gait_away"] == "trot" and summary["main_gait_near"] == "pronk"
    assert (summary["cpg_pronk_near"], summary["cpg_trot_away"], summary["flight_near"]) == (1.0, 1.0, 0.0)
    assert (summary["action_saturation"], summary["action_jump"]) == (0.25, 0.1)


def test_pooled_footfalls_weights_windows_and_skips_legs_without_touchdowns():
    import jax.numpy as jnp
    import numpy as np

    from cpgrl_jax.analysis import gaps
    from cpgrl_jax.analysis.gait import GaitFeatures

    # Three windows: FR at 0.4 and 0.6 cycles (circular mean 0.5, resultant cos(0.2 pi)); HL never touched
    # down (coherence 0); the third window is not valid, so its phases and duty do not count.
    phase = jnp.array([[0.0, 0.4, 0.0, 0.1], [0.0, 0.6, 0.0, 0.1], [0.0, 0.0, 0.3, 0.7]])
    coherence = jnp.array([[1.0, 1.0, 0.0, 1.0], [1.0, 1.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]])
    duty = jnp.array([[0.4] * 4, [0.6] * 4, [0.9] * 4])
    feats = GaitFeatures(duty_factor=duty, stride_period=jnp.full(3, 0.25), phase=phase, coherence=coherence,
                         n_strides=jnp.ones(3, jnp.int32))
    p, c, d, n = (np.asarray(x) for x in gaps.pooled_footfalls(feats, jnp.array([True, True, False])))
    np.testing.assert_array_equal(n, [2, 2, 0, 2])  # HL touched down in no valid window
    np.testing.assert_allclose(p[[1, 3]], [0.5, 0.1], atol=1e-5)
    np.testing.assert_allclose(c, [1.0, np.cos(0.2 * np.pi), 0.0, 1.0], atol=1e-5)
    assert d == pytest.approx(0.5)
    assert np.isnan(np.asarray(gaps.pooled_footfalls(feats, jnp.zeros(3, bool))[2]))
    row = gap_study.gait_row({}, "away", np.ones(6), 1, 2, gaps.pooled_footfalls(feats, jnp.array([True, True, False])),
                             np.array([0, 3, 0, 0, 1, 2]), 3)
    assert np.isnan(row["phase_HL"]) and row["consistency_HL"] == 0.0 and row["phase_FR"] == pytest.approx(0.5)
    assert row["flight"] == 0.5 and (row["cpg_trot"], row["cpg_pronk"], row["cpg_other"]) == (0.5, 1 / 6, 1 / 3)
    assert (row["phase_windows_FR"], row["phase_windows_HL"], row["phase_windows_HR"]) == (2, 0, 2)


GAIT_PHASES = {"walk": (0.0, 0.5, 0.75, 0.25), "trot": (0.0, 0.5, 0.5, 0.0), "pace": (0.0, 0.5, 0.0, 0.5),
               "bound": (0.0, 0.0, 0.5, 0.5), "pronk": (0.0, 0.0, 0.0, 0.0)}
"""Touchdown phases after FL (FL, FR, HL, HR; cycles) of the canonical gaits."""


def _features(phases, coherence=1.0):
    """GaitFeatures of (N, K, 4) touchdown phases."""
    import jax.numpy as jnp

    from cpgrl_jax.analysis.gait import GaitFeatures

    phase = jnp.asarray(phases, jnp.float32)
    lead = phase.shape[:2]
    return GaitFeatures(duty_factor=jnp.full(phase.shape, 0.5), stride_period=jnp.full(lead, 0.3), phase=phase,
                        coherence=jnp.broadcast_to(jnp.asarray(coherence, jnp.float32), phase.shape),
                        n_strides=jnp.ones(lead, jnp.int32))


@pytest.mark.parametrize("near_gait, away_gait, expected", [
    ("pronk", "trot", 1 / 3), ("pace", "trot", 1 / 3), ("bound", "trot", 1 / 3), ("walk", "trot", 1 / 6),
    ("bound", "pace", 1 / 3), ("walk", "pronk", 1 / 3), ("trot", "trot", 0.0)])
def test_phase_shift_between_canonical_gaits(near_gait, away_gait, expected):
    import jax
    import numpy as np

    from cpgrl_jax.analysis import gaps

    near = _features(np.tile(GAIT_PHASES[near_gait], (6, 3, 1)))
    away = _features(np.tile(GAIT_PHASES[away_gait], (6, 5, 1)))
    shift, mean, low, high = (np.asarray(x) for x in gaps.phase_shift(
        near, np.ones((6, 3), bool), away, np.ones((6, 5), bool), jax.random.PRNGKey(0), resamples=64))
    per_leg = [abs((a - b + 0.5) % 1.0 - 0.5) for a, b in zip(GAIT_PHASES[near_gait], GAIT_PHASES[away_gait])]
    np.testing.assert_allclose(shift, per_leg, atol=1e-5)
    assert mean == pytest.approx(expected, abs=1e-5)
    assert low == pytest.approx(expected, abs=1e-5) and high == pytest.approx(expected, abs=1e-5)  # no spread


def test_phase_shift_wraps_pools_valid_windows_and_bootstraps_episodes():
    import jax
    import numpy as np

    from cpgrl_jax.analysis import gaps

    # Phases across the cycle's end: 0.95 and 0.05 are 0.1 apart, not 0.9.
    near = _features(np.tile([0.0, 0.95, 0.95, 0.95], (4, 2, 1)))
    away = _features(np.tile([0.0, 0.05, 0.05, 0.05], (4, 2, 1)))
    valid = np.ones((4, 2), bool)
    assert float(gaps.phase_shift(near, valid, away, valid, jax.random.PRNGKey(0), resamples=16)[1]) == \
        pytest.approx(0.1, abs=1e-5)
    # Invalid windows and windows where a leg has no touchdown (coherence 0) do not count; a leg without any
    # makes its shift and the mean NaN.
    phases = np.tile(GAIT_PHASES["trot"], (4, 2, 1))
    phases[:, 1] = GAIT_PHASES["pronk"]
    away = _features(phases)
    half = np.tile([True, False], (4, 1))
    _, mean, _, _ = gaps.phase_shift(_features(np.tile(GAIT_PHASES["pronk"], (4, 2, 1))), valid, away, half,
                                     jax.random.PRNGKey(0), resamples=16)
    assert float(mean) == pytest.approx(1 / 3, abs=1e-5)
    no_hr = np.ones((4, 2, 4))
    no_hr[..., 3] = 0.0
    shift, mean, low, high = gaps.phase_shift(_features(np.tile(GAIT_PHASES["pronk"], (4, 2, 1)), no_hr), valid,
                                              away, valid, jax.random.PRNGKey(0), resamples=16)
    assert np.isnan(float(shift[3])) and all(np.isnan(float(x)) for x in (mean, low, high))
    # Noisy episodes (pronk near, trot away, phases jittered by 0.05 cycles): the bootstrap over episodes
    # brackets the shift, and with the same gait near and away the interval sits close to 0.
    rng = np.random.default_rng(0)
    noisy = lambda gait, k: np.tile(GAIT_PHASES[gait], (32, k, 1)) + rng.normal(0, 0.05, (32, k, 4))  # noqa: E731
    n_valid, a_valid = np.ones((32, 2), bool), np.ones((32, 6), bool)
    mean, low, high = (float(x) for x in gaps.phase_shift(_features(noisy("pronk", 2)), n_valid,
                                                          _features(noisy("trot", 6)), a_valid,
                                                          jax.random.PRNGKey(1), resamples=500)[1:])
    assert low < mean < high and low < 1 / 3 < high and high - low < 0.05
    mean, low, high = (float(x) for x in gaps.phase_shift(_features(noisy("trot", 2)), n_valid,
                                                          _features(noisy("trot", 6)), a_valid,
                                                          jax.random.PRNGKey(1), resamples=500)[1:])
    assert 0.0 <= low <= mean < 0.03 and high < 0.04


def test_main_gait_is_none_when_irregular_windows_dominate():
    import math

    row = {g: 0.0 for g in gap_study.GAITS}
    assert gap_study.main_gait({**row, "pace": 0.01, "other": 0.98}) is None  # not "mostly pace"
    assert gap_study.main_gait({**row, "trot": 0.5, "other": 0.5}) == "trot"
    assert gap_study.main_gait({**row, "trot": 0.6, "pronk": 0.3, "other": 0.1}) == "trot"
    assert gap_study.main_gait({**row, "walk": math.nan}) is None


def test_block_cost_of_transport_masks_warmup_and_dead_samples():
    import jax.numpy as jnp
    import numpy as np

    from cpgrl_jax.analysis import gaps

    t, courses = 10, 2
    cfg = gaps.GapEvalConfig(widths=(0.1, 0.2), speeds=(1.0,), courses=courses, seconds=0.1, warmup_s=0.02)
    speed = jnp.concatenate([jnp.full((t, courses), 2.0), jnp.zeros((t, courses))], axis=1)  # block 1 stands
    live = np.ones((t, 2 * courses), bool)
    live[5:, 0] = False
    power = np.full((t, 2 * courses), 100.0)
    power[:2] = 1e6  # warm-up, left out
    power[5:, 0] = 1e6  # after the episode ended, left out
    record = gaps.GapRecord(base_x=speed, forward_speed=speed, contact=jnp.ones((t, 2 * courses, 4), bool),
                            peak_foot_force=speed, gaps_crossed=jnp.zeros((t, 2 * courses), jnp.int32),
                            fall=jnp.zeros((t, 2 * courses), bool), live=jnp.asarray(live), power=jnp.asarray(power))
    cot = np.asarray(gaps.block_cost_of_transport(record, cfg, mass=10.0, dt=0.01))
    np.testing.assert_allclose(cot[0], 100.0 / (10.0 * 9.81 * 2.0), rtol=1e-3)
    assert np.isnan(cot[1])


def test_gap_study_answer_from_hand_made_summaries():
    def summary(viability, success, pronk_near, switch):
        return {"setting": f"heightmap_v{viability}_flow_plow", "obs": "heightmap", "viability": viability,
                "force": "low", "power": "low", "success": success, "pronk_near": pronk_near, "pronk_away": 0.0,
                "trot_away": 0.8, "airborne_near": 0.1, "airborne_away": 0.0, "windows_near": 10,
                "windows_away": 20, "main_gait_near": "pronk" if switch else "trot", "main_gait_away": "trot",
                "trot_to_pronk": switch, "near": footfalls([0.0, 0.0, 0.0]), "away": footfalls([0.5, 0.5, 0.0]),
                "cpg_pronk_near": pronk_near, "cpg_pronk_away": 0.0, "cpg_trot_near": 0.2, "cpg_trot_away": 0.9,
                "flight_near": 0.5 if switch else 0.0, "flight_away": 0.0}

    def footfalls(phases):
        return {"duty": 0.4, **{f"phase_{leg}": p for leg, p in zip(("FR", "HL", "HR"), phases)},
                **{f"consistency_{leg}": 0.9 for leg in ("FR", "HL", "HR")}}

    lines = gap_study.answer([summary("high", 0.9, 0.6, True), summary("zero", 0.1, 0.0, False)], margin=0.1)
    text = "\n".join(lines)
    assert "high viability weight: yes, in 1 of 1" in text
    assert ("touchdowns after FL FR 0.00 / HL 0.00 / HR 0.00 cycles (consistency 0.90 / 0.90 / 0.90), duty 0.40 "
            "at gap crossings vs FR 0.50 / HL 0.50 / HR 0.00 cycles") in text
    assert "From zero -> high viability weight (obs=heightmap, f=low, p=low), crossing success rises" in text
    assert "appears at viability level(s) high" in text
    assert ("From the CPG phases: pronk 60% of the windows at gap crossings vs 0% away, trot 20% vs 90%; an "
            "all-four-feet flight event in 50% of the windows at gap crossings vs 0% away.") in text
    assert "share of gap-crossing windows with a flight event rises:** zero 0%, high 50%." in text
    # Trends are those of the printed whole percents: 0.04% of pronk windows is "0%", as at zero.
    tiny = "\n".join(gap_study.answer([summary("zero", 0.0, 0.0, False), summary("high", 0.85, 0.0004, False)],
                                       margin=0.1))
    assert "pronk share at gap crossings stays flat:** zero 0%, high 0%." in tiny
    assert gap_study.trend([0.5, 0.2, 0.4]) == "changes non-monotonically" and gap_study.trend([1.0]) == "undetermined"
