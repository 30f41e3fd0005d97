"""analysis.open_loop and experiments.open_loop_energetics: constant CPG inputs, no policy."""

import csv
import dataclasses
import math

import numpy as np
import pytest

from cpgrl_jax.analysis import open_loop
from cpgrl_jax.analysis.cot import GRAVITY
from cpgrl_jax.analysis.rollout import Trajectory


def _trajectory(steps=100, envs=3, dt=0.01, mass=2.0):
    """(T, N) record, every env at vx 1 m/s, 10 W motors, 1 W passive; env 1 yaws away, env 2 falls at the end."""
    fields = {f.name: np.zeros((steps, envs) + {"base_lin_vel": (3,), "rpy": (3,)}.get(f.name, ()))
              for f in dataclasses.fields(Trajectory) if f.name not in ("dt", "mass")}
    fields["base_lin_vel"][..., 0] = 1.0
    fields["power"][:], fields["passive_power"][:] = 10.0, 1.0
    fields["contact"] = np.zeros((steps, envs, 4), bool)
    fields["contact"][..., 0] = True
    fields["rpy"][:, 1, 2] = np.linspace(0.0, 1.0, steps)  # 1 rad of yaw over the episode
    alive = np.ones((steps, envs), bool)
    alive[-1, 2] = False
    fields["alive"] = alive
    return Trajectory(**fields, dt=dt, mass=mass)


def test_episode_measures_against_the_definitions():
    m = open_loop.episode_measures(_trajectory(), warmup_s=0.2, min_speed=0.05, max_heading_rad=0.35)
    np.testing.assert_allclose(m["speed"], 1.0)
    np.testing.assert_allclose(m["cot"], 10.0 / (2.0 * GRAVITY * 1.0), rtol=1e-6)
    np.testing.assert_allclose(m["passive_cot"], 1.0 / (2.0 * GRAVITY), rtol=1e-6)
    np.testing.assert_allclose(m["duty"], 0.25)  # foot 0 in contact throughout, the others never
    assert m["off_course"].tolist() == [False, True, False] and m["fell"].tolist() == [False, False, True]
    assert m["viable"].tolist() == [True, False, False]
    slow = open_loop.episode_measures(_trajectory(), warmup_s=0.2, min_speed=1.5, max_heading_rad=0.35)
    assert not slow["viable"].any()


def test_lateral_drift_is_off_course():
    traj = _trajectory()
    traj = traj.replace(base_lin_vel=traj.base_lin_vel.copy())
    traj.base_lin_vel[:, 0, 1] = 0.5  # half the forward speed sideways: 27 degrees off the x axis
    m = open_loop.episode_measures(traj, warmup_s=0.0, min_speed=0.05, max_heading_rad=0.35)
    assert m["off_course"][0]
    assert not open_loop.episode_measures(traj, 0.0, 0.05, 0.6)["off_course"][0]


def test_envelope_takes_the_cheapest_viable_episode_per_bin():
    speed = np.array([0.15, 0.25, 0.35, 0.45, 0.9])
    cot = np.array([2.0, 1.0, 0.5, 3.0, 1.0])
    viable = np.array([True, True, False, True, True])
    rows = open_loop.envelope(speed, cot, viable, (0.1, 0.3, 0.5, 0.7))
    assert [r["viable"] for r in rows] == [2, 1, 0]
    assert rows[0]["min_cot"] == 1.0 and rows[0]["speed_at_min"] == 0.25 and rows[0]["index"] == 1
    assert rows[1]["min_cot"] == 3.0 and rows[1]["index"] == 3  # the cheaper 0.35 m/s one is not viable
    assert math.isnan(rows[2]["min_cot"]) and rows[2]["index"] == -1
    with pytest.raises(ValueError, match="one shape"):
        open_loop.envelope(speed, cot[:2], viable, (0.0, 1.0))


def test_crossovers_where_the_cheaper_gait_changes():
    def bins(cots):
        return [{"low": 0.2 * i, "high": 0.2 * (i + 1), "min_cot": c} for i, c in enumerate(cots)]

    walk, trot = bins([1.0, 1.1, 1.5, 2.0]), bins([1.2, 1.3, 1.2, 1.0])
    (change,) = open_loop.crossovers(walk, trot)
    assert change["speed"] == pytest.approx(0.4) and (change["below"], change["above"]) == ("walk", "trot")
    (back,) = open_loop.crossovers(trot, walk)
    assert (back["below"], back["above"]) == ("trot", "walk")
    # a bin where one gait has no viable episode is skipped: the crossover lies between the bins both reach
    (gap,) = open_loop.crossovers(bins([1.0, math.nan, 2.0]), bins([1.2, 1.0, 1.0]))
    assert gap["speed"] == pytest.approx(0.3)
    assert open_loop.crossovers(trot, trot) == [] and open_loop.crossovers(bins([1.0, 1.0]), bins([2.0, 2.0])) == []


def test_config_validation_and_grid():
    cfg = open_loop.OpenLoopConfig(amplitudes=(0.0, 1.0), frequencies=(-1.0, 0.5, 1.0))
    grid = cfg.grid(12)
    assert grid.shape == (6, 12) and np.all(grid[:, 8:] == 0)
    assert grid[1].tolist()[:8] == [0.0] * 4 + [0.5] * 4 and grid[5].tolist()[:8] == [1.0] * 4 + [1.0] * 4
    for bad in ({"amplitudes": (1.5,)}, {"frequencies": ()}, {"warmup_s": 7.0}, {"episodes": 0},
                {"speed_bins": (1.0, 0.5)}, {"max_heading_rad": 0.0}):
        with pytest.raises(ValueError):
            open_loop.OpenLoopConfig(**bad)


def test_quick_sweep_writes_everything_and_a_trot_at_zero_frequency_stands(tmp_path):
    from experiments import open_loop_energetics as ole

    assert ole.main(["--quick", "--passive_joints", "urdf", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "sweep.csv") as f:
        rows = [{k: v if k in ("gait", "passive_joints") else v == "True" if v in ("True", "False") else float(v)
                 for k, v in r.items()} for r in csv.DictReader(f)]
    assert {(r["gait"], r["passive_joints"]) for r in rows} == {("walk", "urdf"), ("trot", "urdf")} and len(rows) == 8
    for r in rows:
        assert (r["mu"], r["omega"]) == ((1.0 if r["amplitude"] == -1.0 else 2.0),
                                         (0.0 if r["frequency"] == -1.0 else 40.0)), r
        assert r["viable"] == (not r["fell"] and not r["off_course"] and r["speed"] > 0.05), r
        assert math.isnan(r["cot"]) == (r["speed"] <= 0), r
    # frequency 0 freezes the oscillators at the trot's phases 0, pi, pi, 0, where every foot is on the ground:
    # the trot stands (the walk's phases lift its hind left foot, and it topples)
    stand = next(r for r in rows if r["gait"] == "trot" and r["amplitude"] == -1.0 and r["frequency"] == -1.0)
    assert not stand["fell"] and abs(stand["speed"]) < 0.1 and not stand["viable"], stand
    for name in ("envelope.csv", "envelope.md", "report.md", "summary.json", "cot_envelope.png"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_bad_grid_is_a_one_line_usage_error(tmp_path, capsys):
    from experiments import open_loop_energetics as ole

    assert ole.main(["--amplitudes", "1.5", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error:") and "amplitudes" in err[-1] and not (tmp_path / "sweep.csv").exists()
