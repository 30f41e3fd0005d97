"""training.cadence: evaluations within a share of the wall time, checkpoints on a wall-clock interval, the time
limit (a fake clock drives `Schedule`); the evaluator built and run on request; `train` under a cadence; the
scripts' flags and compilation cache."""

import csv
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.training import acting

from cpgrl_jax.training import checkpoint as ckpt
from cpgrl_jax.training import compat
from cpgrl_jax.training.cadence import EVERY_REPORT, Cadence, Schedule, evaluations_on_request, snapshot_due
from cpgrl_jax.training.train import train, wrap_for_training
from experiments import common, quickstart, train_flat, train_gap
from toy_env import TINY, PointMass

NEVER = 1e9  # s: a checkpoint interval no test reaches


def _simulate(cadence, *, reports, epoch_s=(3.0, 3.0), eval_s=(50.0, 4.0), ckpt_s=1.0, setup_s=30.0,
              time_limit_s=None, eval_epochs=1.0):
    """brax's loop against a fake clock: setup, [initial evaluation], then per report an epoch, the report's
    checkpoint and evaluation. epoch_s, eval_s: (the first, later ones); the first ones hold the compilation.

    Returns (evaluations as (report, end time), checkpoint end times, the report a time limit stopped at or
    None, the end time, the schedule); report 0 is the initial evaluation.
    """
    schedule = Schedule(cadence, t0=0.0, time_limit_s=time_limit_s, eval_epochs=eval_epochs)
    now, evals, ckpts = setup_s, [], []

    def evaluate(report):
        nonlocal now
        seconds = eval_s[0] if not evals else eval_s[1]
        now += seconds
        schedule.evaluated(seconds)
        evals.append((report, now))

    if schedule.evaluate_next:
        evaluate(0)
    schedule.training_starts(now)
    for k in range(1, reports + 1):
        now += epoch_s[0] if k == 1 else epoch_s[1]
        decision = schedule.report(now, last=k == reports)
        if decision.checkpoint:
            schedule.checkpointed(now, now + ckpt_s)
            now += ckpt_s
            ckpts.append(now)
        if decision.evaluate:
            evaluate(k)
        if decision.stop:
            return evals, ckpts, k, now, schedule
    return evals, ckpts, None, now, schedule


def test_cadence_fields_are_checked():
    for bad in ({"eval_share": 1.5}, {"eval_share": -0.1}, {"eval_share": math.nan}, {"checkpoint_s": -1.0},
                {"checkpoint_s": math.inf}, {"final_eval": 1}, {"initial_eval": "no"},
                {"snapshot_samples": -1}, {"snapshot_samples": 1.5}, {"snapshot_samples": True}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Cadence(**bad)


def test_snapshot_due_at_the_first_report_past_each_multiple():
    assert snapshot_due(320, 0, 300) and snapshot_due(640, 320, 300) and snapshot_due(1000, 0, 1000)
    assert not snapshot_due(999, 0, 1000) and not snapshot_due(5000, 0, 0)  # 0: no snapshots
    # a call stopped at 1280 after keeping 1000; resumed, its first report (1600) is in the same interval: none
    assert not snapshot_due(1600, 1280, 1000) and snapshot_due(2080, 1280, 1000)
    assert snapshot_due(1600, 0, 1000)  # what counting from 0 again would keep: a second snapshot of [1000, 2000)


def test_every_report_is_braxs_own_cadence():
    evals, ckpts, stop, _, _ = _simulate(EVERY_REPORT, reports=5)
    assert [k for k, _ in evals] == [0, 1, 2, 3, 4, 5] and len(ckpts) == 5 and stop is None
    without_final = dataclasses.replace(EVERY_REPORT, final_eval=False)  # a share of 1 evaluates the last one too
    assert [k for k, _ in _simulate(without_final, reports=5)[0]] == [0, 1, 2, 3, 4, 5]


def test_evaluations_stay_within_their_share_of_the_wall_time():
    # GPU-like: epochs of 3 s after a first one of 45 s, evaluations of 4 s after a first one of 50 s (the
    # compilations), an evaluation 3.8 epochs long. Within 5%, the first one waits until 5% of the wall time
    # covers its estimate, and later ones come as often as the share allows.
    evals, _, _, end, schedule = _simulate(Cadence(eval_share=0.05, checkpoint_s=NEVER), reports=1000,
                                           epoch_s=(45.0, 3.0), eval_epochs=3.8)
    spent = 0.0
    for i, (_, at) in enumerate(evals):
        spent += 50.0 if i == 0 else 4.0
        assert spent <= 0.05 * at + 1e-9
    assert schedule.eval_s == pytest.approx(spent) and schedule.evals == len(evals)
    assert 0.045 < spent / end <= 0.05  # the share is used, not just respected
    estimate = 45.0 + 2.8 * 3.0  # the compilation as long as the epoch's, the run 3.8 epochs
    started = evals[0][1] - 50.0
    assert estimate <= 0.05 * (started + estimate) and not estimate <= 0.05 * (started - 3.0 + estimate)


def test_a_short_run_evaluates_at_most_at_its_end():
    # README's flat command on a GPU: 39 reports of ~2.7 s after a first epoch of 60 s, evaluations of 54 s
    # (compilation included), then 4.4 s.
    size = {"reports": 39, "epoch_s": (60.0, 2.7), "eval_s": (54.0, 4.4), "eval_epochs": 3.8}
    plain = _simulate(Cadence(), **size)
    assert plain[0] == [] and plain[4].eval_s == 0.0
    assert [k for k, _ in _simulate(Cadence(final_eval=True), **size)[0]] == [39]
    assert [k for k, _ in _simulate(Cadence(initial_eval=True), reports=3)[0]] == [0]


def test_the_first_evaluation_is_estimated_from_the_epochs():
    schedule = Schedule(Cadence(eval_share=0.1, checkpoint_s=NEVER), t0=0.0, eval_epochs=2.0)
    assert schedule.eval_estimate_s() == math.inf
    schedule.training_starts(10.0)
    assert not schedule.report(30.0, last=False).evaluate  # one epoch of 20 s: 2 x 20 > 0.1 x (30 + 40)
    assert schedule.eval_estimate_s() == 40.0
    assert not schedule.report(35.0, last=False).evaluate  # 20 s of compilation + 2 epochs of 5 s
    assert schedule.eval_estimate_s() == 25.0
    schedule.report(300.0, last=False)
    assert schedule.report(305.0, last=False).evaluate  # 25 <= 0.1 x (305 + 25)
    schedule.evaluated(7.0)
    assert schedule.eval_estimate_s() == 7.0  # measured from now on
    assert not _simulate(Cadence(eval_share=0.0), reports=100)[0]
    assert Schedule(Cadence(), t0=0.0, eval_epochs=0.2).eval_epochs == 1.0  # never less than an epoch


def test_checkpoints_follow_the_wall_clock_interval():
    _, ckpts, _, end, schedule = _simulate(Cadence(eval_share=0.0, checkpoint_s=60.0), reports=100,
                                           epoch_s=(7.0, 7.0), ckpt_s=1.0, setup_s=10.0)
    gaps = np.diff([0.0, *ckpts[:-1]])
    assert np.all(gaps >= 60.0) and np.all(gaps < 60.0 + 7.0 + 1.0 + 1e-9)  # the first report past the interval
    assert ckpts[-1] == end  # the last report always saves
    assert schedule.checkpoints == len(ckpts) and schedule.checkpoint_s == pytest.approx(len(ckpts))
    assert len(_simulate(Cadence(eval_share=0.0, checkpoint_s=0.0), reports=10)[1]) == 10


def test_a_time_limit_stops_with_a_checkpoint_inside_the_limit():
    for cadence in (Cadence(checkpoint_s=60.0), Cadence(eval_share=0.2, checkpoint_s=NEVER), EVERY_REPORT):
        evals, ckpts, stop, end, _ = _simulate(cadence, reports=1000, epoch_s=(7.0, 7.0), ckpt_s=2.0,
                                               time_limit_s=500.0)
        final_eval = 4.0 if cadence.final_eval else 0.0  # the stop report's evaluation comes on top
        assert stop is not None and ckpts[-1] == end - final_eval
        assert end <= 500.0 + final_eval
        assert end - final_eval + 2.0 + 1.1 * 7.0 > 500.0  # the next report, with its save, would not fit
        assert (evals[-1][0] == stop) == cadence.final_eval
    # Near the limit an evaluation that does not fit gives way to one more epoch: a first evaluation of 50 s
    # (compilation) makes the estimate of the next one 50 s, due at 451 s, where only the epoch fits.
    evals, _, stop, end, _ = _simulate(Cadence(eval_share=0.2, checkpoint_s=NEVER), reports=1000,
                                       epoch_s=(7.0, 7.0), ckpt_s=2.0, time_limit_s=500.0)
    assert len(evals) == 1 and end > 490.0


def test_the_time_limit_leaves_the_setup_out_of_the_next_interval():
    # A Go1 call on the H100 (s since its start): the initial evaluation (64.7 s, compilation included) ended
    # at 98 s, the first report came at 207 s, later ones 38 s apart. An estimate of 207 s (from the call's
    # start) would stop that call at 207 s of its 430 s limit; the first epoch and the evaluation go on.
    schedule = Schedule(EVERY_REPORT, t0=0.0, time_limit_s=430.0)
    schedule.evaluated(64.7)
    schedule.training_starts(98.0)
    decision = schedule.report(207.0, last=False)
    assert not decision.stop and decision.checkpoint and decision.evaluate
    assert schedule.epoch_s == pytest.approx(109.0) and schedule.first_report == 207.0
    schedule.checkpointed(207.0, 208.0)
    schedule.evaluated(4.4)
    assert not schedule.report(245.0, last=False).stop
    assert schedule.epoch_s == pytest.approx(245.0 - 207.0 - 1.0 - 4.4)  # the epoch alone
    assert schedule.report(400.0, last=False).stop  # 400 + 2 x 1 s + 4.4 s + 1.1 x 150.6 s > 430 s
    assert not schedule.report(1e4, last=True).stop  # the run's last report never stops it


def test_the_evaluator_is_built_and_run_only_on_request():
    compat.install()
    env = wrap_for_training(PointMass(), episode_length=20)
    params = jax.tree.map(lambda x: x[0], compat.device_put_replicated({"w": 0.3 * jnp.ones((4, 2))},
                                                                        jax.local_devices()[:1]))

    def policy_fn(p):
        return lambda obs, key: (jnp.tanh(obs @ p["w"]), {})

    def build():
        return acting.Evaluator(env, policy_fn, num_eval_envs=8, episode_length=20, action_repeat=1,
                                key=jax.random.PRNGKey(3))

    schedule = Schedule(Cadence(), t0=0.0)
    times = iter([10.0, 12.5, 20.0, 21.0])
    with evaluations_on_request(schedule, clock=lambda: next(times)):
        evaluator = build()
        assert isinstance(evaluator, compat.PlacedEvaluator)
    assert acting.Evaluator is compat.PlacedEvaluator  # brax's name restored
    assert not hasattr(evaluator, "_eval_state_to_donate")  # nothing reset or compiled yet
    assert evaluator.run_evaluation(params, {"training/x": 1.0}) == {"training/x": 1.0}
    assert schedule.evals == 0
    schedule.evaluate_next = True
    got, want = evaluator.run_evaluation(params, {}), build().run_evaluation(params, {})
    for name in ("eval/episode_reward", "eval/episode_distance", "eval/avg_episode_length"):
        np.testing.assert_allclose(got[name], want[name], rtol=1e-6)  # brax's evaluator, the same numbers
    assert schedule.evals == 1 and schedule.eval_s == pytest.approx(2.5)
    evaluator.run_evaluation(params, {})
    assert evaluator._generate_eval_unroll._cache_size() == 1  # the second evaluation compiles nothing
    assert schedule.evals == 2 and schedule.latest_eval_s == pytest.approx(1.0)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_train_under_a_wall_clock_cadence_saves_at_the_end_and_at_a_stop(tmp_path):
    cadence = Cadence(eval_share=0.0, checkpoint_s=NEVER)
    result = train(PointMass(), TINY, tmp_path / "run", progress=False, env_name="point_mass", cadence=cadence)
    assert [p.name for p in result.checkpoint_paths] == ["640"] and result.num_samples == 640
    rows = _rows(result.metrics_path)
    assert [int(r["step"]) for r in rows] == [0, 320, 640]
    assert not any(k.startswith("eval/") for r in rows for k in r)  # no evaluation ran
    assert math.isfinite(float(rows[-1]["training/total_loss"])) and 0 < result.first_interval_s
    stopped = train(PointMass(), TINY, tmp_path / "stopped", progress=False, env_name="point_mass",
                    cadence=cadence, time_limit_s=1e-3)
    assert not stopped.complete and [p.name for p in stopped.checkpoint_paths] == ["320"]
    assert ckpt.load_checkpoint(stopped.policy_path)[1].step == 320
    rest = train(PointMass(), TINY, tmp_path / "stopped", resume=True, progress=False, env_name="point_mass",
                 cadence=Cadence(eval_share=0.0, checkpoint_s=NEVER, final_eval=True))
    assert rest.complete and rest.start_step == 320 and [p.name for p in rest.checkpoint_paths] == ["320", "640"]
    assert math.isfinite(rest.final_metrics["eval/episode_reward"])  # final_eval


def test_scripts_take_the_cadence_flags(tmp_path, capsys):
    args = train_flat.parse_args(["--eval_share", "0.1", "--checkpoint_minutes", "2.5", "--final_eval"])
    assert common.cadence_from_args(args) == Cadence(eval_share=0.1, checkpoint_s=150.0, final_eval=True)
    assert common.cadence_from_args(train_gap.parse_args([])) == Cadence()
    every = common.cadence_from_args(train_flat.parse_args(["--eval_share", "1", "--checkpoint_minutes", "0"]))
    assert every == dataclasses.replace(EVERY_REPORT, final_eval=False)  # brax's cadence (share 1: the last one too)
    for flag, value in (("--eval_share", "1.5"), ("--checkpoint_minutes", "-1")):
        assert train_flat.main([flag, value, "--out", str(tmp_path / "x")]) == 2
        assert f"error: {flag} must satisfy" in capsys.readouterr().err


class _SetupCalled(Exception):
    pass


@pytest.mark.parametrize("main", [train_flat.main, train_gap.main, quickstart.main])
def test_training_scripts_turn_on_the_compilation_cache(main, monkeypatch, tmp_path):
    def setup(*_):
        raise _SetupCalled

    monkeypatch.setattr(common, "setup", setup)
    with pytest.raises(_SetupCalled):
        main(["--out", str(tmp_path / "run")])


def test_setup_points_jax_at_the_cache_directory(monkeypatch, tmp_path):
    before = jax.config.jax_compilation_cache_dir
    try:
        monkeypatch.setenv(common.CACHE_ENV, str(tmp_path / "env_cache"))
        common.setup()
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "env_cache")
        assert jax.config.jax_persistent_cache_min_compile_time_secs == common.CACHE_MIN_COMPILE_S
        common.setup(tmp_path / "given")
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "given")
        monkeypatch.delenv(common.CACHE_ENV)
        assert str(common.cache_dir()).endswith(".cache/cpgrl_jax")
    finally:
        jax.config.update("jax_compilation_cache_dir", before)  # the tests' own cache (conftest)
