"""Faults and bad input (docs/RELIABILITY.md): SIGKILL and resume, corrupt and NaN checkpoints, changed-config
resumes, time-limited sweeps, the run lock, evaluation names, and every bad input that must end in one ``error:``
line with exit status 2. Training runs on the tiny pure-JAX env of toy_env.py (no MJX compile)."""

import csv
import dataclasses
import json
import os
import pathlib
import random
import shutil
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax.training import checkpoint as ckpt
from cpgrl_jax.training import presets
from cpgrl_jax.training.train import _BraxStateHook, train
from toy_env import TINY, PointMass

REPO = pathlib.Path(__file__).resolve().parents[1]
RUN = dataclasses.replace(TINY, learning_rate_schedule="ADAPTIVE_KL", log_training_metrics=False)
"""TINY with the adaptive learning rate: 80 samples per update, 2 intervals of 4 updates (320 samples). Without
brax's training-episode host callback, whose programs the persistent compilation cache cannot hold."""
ENV_CONFIG = {"dt": PointMass.dt, "bounds": [-2.5, 2.5]}


@pytest.fixture(autouse=True)
def same_jax_cache(monkeypatch):
    """Scripts call common.setup(), which points JAX at $CPGRL_JAX_CACHE: keep the tests' cache."""
    monkeypatch.setenv("CPGRL_JAX_CACHE", jax.config.jax_compilation_cache_dir)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _steps(run_dir):
    return [int(float(r["step"])) for r in _rows(run_dir / "metrics.csv")]


def _leaves(params):
    return [np.asarray(x) for x in jax.tree.leaves(params)]


def _adam_count(path):
    """The step count of Adam (optax's ScaleByAdamState.count) in a training checkpoint's optimizer state."""
    meta = ckpt.load_metadata(path)
    leaves = ckpt.load_optimizer_state(path, meta)
    counts = {int(x) for x in leaves if x.shape == () and x.dtype.kind in "iu"}
    assert len(counts) == 1, counts  # inject_hyperparams' count and Adam's count agree
    return counts.pop()


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("toy") / "run"
    return train(PointMass(), RUN, run_dir, env_name="point_mass", env_config=ENV_CONFIG, progress=False,
                 keep_checkpoints=5)


def _copy(result, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(result.run_dir, run_dir)
    return run_dir


# ---------------------------------------------------------------- SIGKILL and resume

WORKER = r"""
import dataclasses, importlib, json, os, pathlib, sys, time
sys.path.insert(0, os.path.join(os.getcwd(), "tests"))
import jax
jax.config.update("jax_compilation_cache_dir", os.environ["CPGRL_JAX_CACHE"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # each worker reads every program back
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
from toy_env import PointMass, TINY
from cpgrl_jax.training import checkpoint as ckpt
T = importlib.import_module("cpgrl_jax.training.train")
run_dir, overrides, pause, slow = pathlib.Path(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3], float(sys.argv[4])
counts = {}

def reached(name):  # the moment the parent kills this process at: it waits here for the SIGKILL
    counts[name] = counts.get(name, 0) + 1
    if pause == f"{name}:{counts[name]}":
        (run_dir.parent / "paused").write_text(pause)
        time.sleep(600)

save = ckpt.brax_checkpoint.save
def params_saved(*a, **k):  # the parameters are staged; no optimizer state, metadata or rename yet
    save(*a, **k); reached("params")
ckpt.brax_checkpoint.save = params_saved
make_checkpointer = ckpt._pytree_checkpointer
def checkpointer():
    c = make_checkpointer(); inner = c.save
    def optimizer_saved(*a, **k):  # parameters and optimizer state staged; no metadata or rename yet
        inner(*a, **k); reached("optimizer")
    c.save = optimizer_saved
    return c
ckpt._pytree_checkpointer = checkpointer
rename = pathlib.Path.rename
def renaming(self, target):  # a complete staged checkpoint, about to be renamed into place
    if pathlib.Path(target).name.isdigit():
        reached("rename")
    return rename(self, target)
pathlib.Path.rename = renaming
replace = os.replace
def replacing(src, dst, *a, **k):  # metrics.csv's new version written beside it, about to replace it
    if str(src).endswith("metrics.csv.tmp"):
        reached("csv")
    return replace(src, dst, *a, **k)
os.replace = replacing
progress = T._Session.on_progress
def on_progress(self, step, metrics):
    progress(self, step, metrics)
    (run_dir.parent / "started").touch()
    time.sleep(slow)  # longer intervals, so that a kill at a random time lands anywhere in them
T._Session.on_progress = on_progress

cfg = dataclasses.replace(TINY, **overrides)
result = T.train(PointMass(), cfg, run_dir, resume=True, progress=False, env_name="point_mass",
                 env_config={"dt": PointMass.dt}, keep_checkpoints=10)
print("RESULT " + json.dumps({"num_samples": result.num_samples, "start_step": result.start_step,
                              "optimizer_restored": result.optimizer_restored}))
"""
SAME = {"learning_rate_schedule": "ADAPTIVE_KL", "log_training_metrics": False}  # RUN, as TINY overrides
KILL_RUN = {**SAME, "num_timesteps": 3200, "num_evals": 11}
"""10 intervals of 320 samples (4 updates each: the epoch that RUN compiles, read from the persistent cache): enough
that every moment of the chain below comes before the end, however far its random kills let a call go."""
KILL_STEPS = list(range(0, 3201, 320))


def _worker(run_dir: pathlib.Path, pause: str = "", kill_after: float | None = None, slow: float = 0.0,
            overrides: dict | None = None):
    """Runs WORKER (train, resume=True) into ``run_dir``; SIGKILLs it when it reaches ``pause`` ("params:2": the
    second time it has staged a checkpoint's parameters) or ``kill_after`` s after its first metrics row. Returns
    (exit status, output): -9 when killed, 0 when it finished first."""
    for name in ("paused", "started"):
        (run_dir.parent / name).unlink(missing_ok=True)
    log = run_dir.parent / "worker.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([sys.executable, "-c", WORKER, str(run_dir), json.dumps(overrides or KILL_RUN), pause,
                                 str(slow)],
                                cwd=REPO, stdout=out, stderr=subprocess.STDOUT, env=dict(os.environ))
        if pause or kill_after is not None:
            marker = run_dir.parent / ("paused" if pause else "started")
            deadline = time.monotonic() + 300
            while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)
            if proc.poll() is None:
                time.sleep(kill_after or 0.0)
                os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=300)
    text = log.read_text()
    assert proc.returncode in (0, -signal.SIGKILL), text[-3000:]
    return proc.returncode, text


def _check_intact(run_dir):
    """What a kill may leave: listed checkpoints that all load intact, metrics rows without repeats."""
    for path in ckpt.list_checkpoints(run_dir):
        params, meta = ckpt.load_checkpoint(path)
        assert ckpt.load_optimizer_state(path, meta) is not None and meta.step == int(path.name)
    if (run_dir / "metrics.csv").exists():
        steps = _steps(run_dir)
        assert steps == sorted(set(steps)), steps


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="POSIX signals")
def test_sigkill_at_chosen_and_random_moments_then_resume(toy_run, tmp_path):
    """A training process is SIGKILLed at six moments (four inside a checkpoint or metrics write, two at random
    times); each time the run resumes from its last complete checkpoint and ends with every metrics row once, the
    full sample count and Adam's full step count. Its first interval is toy_run's (same seed and epochs)."""
    run_dir = tmp_path / "run"
    rng = random.Random(os.environ.get("PYTEST_XDIST_WORKER", "") + str(time.time_ns()))
    moments = ["params:2", "optimizer:1", rng.uniform(0.0, 1.2), "rename:2", "csv:2", rng.uniform(0.0, 0.8)]
    for moment in moments:
        if isinstance(moment, str):
            rc, _ = _worker(run_dir, pause=moment, slow=0.05)
        else:
            rc, _ = _worker(run_dir, kill_after=moment, slow=0.2)
        assert rc == -signal.SIGKILL, (moment, rc, ckpt.latest_checkpoint(run_dir))
        _check_intact(run_dir)
        if moment == "params:2":  # the first call's checkpoint 320 is an uninterrupted run's, bit for bit
            assert [p.name for p in ckpt.list_checkpoints(run_dir)] == ["320"]
            for a, b in zip(_leaves(ckpt.load_checkpoint(run_dir / "checkpoints" / "320")[0]),
                            _leaves(ckpt.load_checkpoint(toy_run.run_dir / "checkpoints" / "320")[0])):
                np.testing.assert_array_equal(a, b)
    done = train(PointMass(), dataclasses.replace(TINY, **KILL_RUN), run_dir, resume=True, progress=False,
                 env_name="point_mass", env_config={"dt": PointMass.dt}, keep_checkpoints=10)
    assert done.num_samples == 3200 and done.optimizer_restored and done.start_step < 3200
    assert _steps(run_dir) == KILL_STEPS  # no row lost, none repeated
    assert [p.name for p in ckpt.list_checkpoints(run_dir)] == [str(s) for s in KILL_STEPS[1:]]
    assert ckpt.load_checkpoint(run_dir / "policy")[1].step == 3200
    updates = 3200 // RUN.samples_per_update * RUN.num_minibatches * RUN.num_updates_per_batch
    assert _adam_count(run_dir / "checkpoints" / "3200") == updates  # the optimizer went on across every resume
    assert not list((run_dir / "checkpoints").glob(".staging-*"))


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="POSIX signals")
def test_a_kill_before_the_first_checkpoint_reproduces_the_uninterrupted_run(toy_run, tmp_path):
    """Killed inside its first checkpoint write, the run restarts from scratch with the same seed: on the CPU its
    final parameters are the uninterrupted run's, bit for bit. (From a later checkpoint they cannot be: brax draws
    each epoch's PRNG key from a local variable of its loop, so a resumed segment is reseeded; the difference is
    measured in docs/RELIABILITY.md.)"""
    run_dir = tmp_path / "run"
    rc, _ = _worker(run_dir, pause="params:1", overrides=SAME)
    assert rc == -signal.SIGKILL and ckpt.latest_checkpoint(run_dir) is None
    again = train(PointMass(), RUN, run_dir, resume=True, progress=False, env_name="point_mass", env_config=ENV_CONFIG)
    assert again.start_step == 0 and again.resumed_from is None
    for a, b in zip(_leaves(ckpt.load_checkpoint(run_dir / "policy")[0]), _leaves(toy_run.params)):
        np.testing.assert_array_equal(a, b)
    assert _steps(run_dir) == [0, 320, 640]


# ---------------------------------------------------------------- optimizer state


def test_state_hook_puts_the_checkpoint_state_into_the_first_epoch():
    import optax
    from brax.training import types
    from brax.training.agents.ppo import train as ppo_train

    params = {"w": jnp.ones((2, 3))}
    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.inject_hyperparams(optax.adam)(learning_rate=1e-3))
    state = opt.init(params)
    _, state = opt.update({"w": jnp.full((2, 3), 0.5)}, state)
    saved_leaves, treedef = jax.tree.flatten(state)
    fresh = ppo_train.TrainingState(optimizer_state=opt.init(params), params=params, normalizer_params={},
                                    env_steps=types.UInt64(hi=0, lo=0))
    fresh = jax.device_put_replicated(fresh, jax.local_devices()[:1])
    hook = _BraxStateHook([np.asarray(x) for x in saved_leaves], str(treedef))
    with hook.installed():
        training_state, _ = ppo_train._strip_weak_type((fresh, {"obs": jnp.zeros((1, 2))}))
        ppo_train._strip_weak_type((training_state, {}, {}))  # after the epoch: recorded
    assert hook.restored
    for got, want in zip(jax.tree.leaves(training_state.optimizer_state), saved_leaves):
        np.testing.assert_array_equal(np.asarray(got)[0], np.asarray(want))
    leaves, text = hook.optimizer_state()
    assert text == str(treedef) and all(np.array_equal(a, b) for a, b in zip(leaves, saved_leaves))
    assert ppo_train._strip_weak_type is not hook  # uninstalled
    mismatch = _BraxStateHook([np.zeros(3)], "PyTreeDef(*)")
    with mismatch.installed():
        kept, _ = ppo_train._strip_weak_type((fresh, {}))
    np.testing.assert_array_equal(jax.tree.leaves(kept.optimizer_state)[1], jax.tree.leaves(fresh.optimizer_state)[1])


# ---------------------------------------------------------------- changed config


def test_resume_refuses_a_changed_config_naming_the_fields(toy_run, tmp_path):
    run_dir = _copy(toy_run, tmp_path)
    more = dataclasses.replace(RUN, num_timesteps=1280)
    for ppo, env_config, fields in [
            (dataclasses.replace(more, learning_rate=1e-3), ENV_CONFIG, ["ppo_config.learning_rate: checkpoint 0.003"]),
            (dataclasses.replace(more, entropy_cost=0.01, seed=2), ENV_CONFIG,
             ["ppo_config.entropy_cost", "ppo_config.seed"]),
            (more, {**ENV_CONFIG, "bounds": [-3.0, 3.0]},
             ["env_config.bounds: checkpoint [-2.5, 2.5] vs run [-3.0, 3.0]"])]:
        with pytest.raises(ValueError, match="allow_config_change") as info:
            train(PointMass(), ppo, run_dir, resume=True, env_name="point_mass", env_config=env_config, progress=False)
        assert all(f in str(info.value) for f in fields), str(info.value)
    assert [p.name for p in ckpt.list_checkpoints(run_dir)] == ["320", "640"]  # refused before training
    # On purpose: goes on, and every later checkpoint records the change (here on the policy: nothing left to train).
    done = train(PointMass(), RUN, run_dir, resume=True, env_name="point_mass", progress=False,
                 env_config={**ENV_CONFIG, "bounds": [-3.0, 3.0]}, allow_config_change=True)
    meta = ckpt.load_metadata(done.policy_path)
    assert meta.config_changes == ({"step": 640, "changes": {
        "env_config.bounds": {"checkpoint": [-2.5, 2.5], "run": [-3.0, 3.0]}}},)
    assert meta.env_config["bounds"] == [-3.0, 3.0]


def test_a_resume_may_lengthen_the_run_and_change_its_evaluations():
    meta = ckpt.CheckpointMetadata(step=320, wall_time_s=1.0, observation_size=(4,), action_size=2,
                                   ppo_config=RUN.to_dict(), env_config=ENV_CONFIG)
    from cpgrl_jax.training.train import config_differences

    longer = dataclasses.replace(RUN, num_timesteps=10**6, num_evals=11, num_eval_envs=16, deterministic_eval=False,
                                 log_training_metrics=False)
    assert config_differences(meta, longer, ENV_CONFIG) == {}
    assert config_differences(meta, RUN, {**ENV_CONFIG, "new_field": 1}) == {}  # a field added to a config since
    assert set(config_differences(meta, dataclasses.replace(RUN, max_grad_norm=None), ENV_CONFIG)) == {
        "ppo_config.max_grad_norm"}


def test_train_flat_resume_with_another_gait_is_one_error_line(tmp_path, capsys):
    """README's 'repeat the command' habit with a typo: refused before anything is compiled."""
    from experiments import common, train_flat

    out = tmp_path / "run"
    args = train_flat.parse_args(["--num_envs", "8", "--num_timesteps", "400", "--out", str(out)])
    env_cfg, ppo_cfg = train_flat.env_config_from_args(args), common.ppo_config_from_args(args)
    _save_tiny_checkpoint(out / "checkpoints" / "192", "flat", (PROPRIO + 8 + 1,), 8, dataclasses.asdict(env_cfg),
                          ppo_cfg, step=192)
    rc = train_flat.main(["--num_envs", "8", "--num_timesteps", "400", "--out", str(out), "--resume",
                          "--gait", "walk", "--ppo", "learning_rate=3e-4"])
    err = _one_error_line(capsys)
    assert rc == 2 and "env_config.cpg.gait: checkpoint 'trot' vs run 'walk'" in err
    assert "ppo_config.learning_rate: checkpoint 0.001 vs run 0.0003" in err and "--allow_config_change" in err


# ---------------------------------------------------------------- corruption


def test_flipped_bytes_never_load_as_other_parameters(toy_run, tmp_path):
    """8 flipped bits in any file of a checkpoint: the load fails with an error naming the checkpoint, or (a file
    orbax does not read for the values) returns exactly the saved parameters."""
    source = toy_run.policy_path
    want = _leaves(ckpt.load_checkpoint(source)[0])
    files = sorted(p.relative_to(source) for p in source.rglob("*") if p.is_file() and p.name != ckpt.METADATA_FILE)
    data = [f for f in files if f.parent == pathlib.Path("d")]  # the values orbax reads (ocdbt's merged data)
    assert data, files
    rng = random.Random(0)
    outcomes = []
    for trial, name in enumerate(files + data * 3):
        copy = tmp_path / f"c{trial}"
        shutil.copytree(source, copy)
        raw = bytearray((copy / name).read_bytes())
        for _ in range(8):
            i = rng.randrange(len(raw))
            raw[i] ^= 1 << rng.randrange(8)
        (copy / name).write_bytes(bytes(raw))
        try:
            got = _leaves(ckpt.load_checkpoint(copy)[0])
        except ValueError as err:
            assert str(copy) in str(err)
            outcomes.append("refused")
        else:
            assert all(np.array_equal(a, b) for a, b in zip(got, want)), name
            outcomes.append("intact")
    assert outcomes.count("refused") >= len(data) * 3  # every flip in the values is caught
    tampered = tmp_path / "tampered"
    shutil.copytree(source, tampered)
    meta = json.loads((tampered / ckpt.METADATA_FILE).read_text())
    meta["params_sha256"] = "0" * 64
    (tampered / ckpt.METADATA_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="is corrupt: its parameters' sha256"):
        ckpt.load_checkpoint(tampered)


def test_a_truncated_latest_checkpoint_falls_back_to_the_previous_one_and_resumes_its_optimizer(toy_run, tmp_path,
                                                                                                   caplog):
    run_dir = _copy(toy_run, tmp_path)
    latest = run_dir / "checkpoints" / "640"
    for data in (latest / "d").iterdir():  # the parameter values orbax reads (ocdbt's merged data files)
        data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    result = train(PointMass(), RUN, run_dir, resume=True, env_name="point_mass", env_config=ENV_CONFIG,
                   progress=False, keep_checkpoints=5)
    assert result.resumed_from.name == "320" and result.num_samples == 640 and result.optimizer_restored
    assert "cannot be resumed from" in caplog.text and "newest intact checkpoint" in caplog.text
    # The resume restored the optimizer: Adam's step count went on from the checkpoint's 16 (a fresh optimizer
    # would end at 16, not 32); the adaptive learning rate is a leaf of the same state
    # (test_state_hook_puts_the_checkpoint_state_into_the_first_epoch).
    assert _adam_count(run_dir / "checkpoints" / "320") == 16
    assert _adam_count(run_dir / "checkpoints" / "640") == _adam_count(toy_run.run_dir / "checkpoints" / "640") == 32
    assert [p.name for p in ckpt.list_checkpoints(run_dir)] == ["320", "640"]  # 640 trained again
    assert len(list((run_dir / "checkpoints").glob(ckpt.BROKEN_PREFIX + "640-*"))) == 1  # kept aside
    assert _steps(run_dir) == [0, 320, 640]
    for path in ckpt.list_checkpoints(run_dir):  # all broken: an error, not a fresh start
        shutil.rmtree(path / "d")
    with pytest.raises(ValueError, match="no checkpoint of .* loads intact"):
        train(PointMass(), RUN, run_dir, resume=True, env_name="point_mass", env_config=ENV_CONFIG, progress=False)


def test_no_event_loop_tracebacks_after_a_failed_restore(toy_run, tmp_path):
    copy = tmp_path / "policy"
    shutil.copytree(toy_run.policy_path, copy)
    manifest = copy / "manifest.ocdbt"
    manifest.write_bytes(manifest.read_bytes()[:40] + b"\xff" * 30 + manifest.read_bytes()[70:])
    script = ("import sys; from cpgrl_jax.training import checkpoint as c\n"
              "for _ in range(5):\n"
              "    try: c.load_checkpoint(sys.argv[1])\n"
              "    except ValueError as e: print('error:', str(e)[:60])\n")
    out = subprocess.run([sys.executable, "-c", script, str(copy)], cwd=REPO, capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 0 and out.stdout.count("error:") == 5, out.stderr[-2000:]
    assert "Event loop is closed" not in out.stderr and "Traceback" not in out.stderr, out.stderr[-2000:]



def test_asyncio_does_not_log_a_reported_restore_error_again(caplog):
    import asyncio
    import gc

    ckpt._quiet_closed_loop_errors()
    reported = ValueError("DATA_LOSS: Error decoding manifest (a test)")
    assert "could not be restored" in str(ckpt._restore_error("checkpoint", pathlib.Path("x"), reported))
    loop = asyncio.new_event_loop()
    for exc in (reported, ValueError("another error")):  # futures whose exception nobody retrieves
        future = loop.create_future()
        future.set_exception(exc)
        del future
        gc.collect()
    loop.close()
    logged = [r.exc_info[1] for r in caplog.records if r.name == "asyncio" and r.exc_info]
    assert [str(e) for e in logged] == ["another error"]  # every other error still reaches the log


def test_asyncio_echoes_of_a_failing_restore_are_dropped_from_its_start(tmp_path, caplog):
    import asyncio
    import gc

    broken, intact = tmp_path / "broken", tmp_path / "intact"

    def echo(exc):  # a concurrent read's future whose exception nobody retrieves, collected at once
        loop = asyncio.new_event_loop()
        future = loop.create_future()
        future.set_exception(exc)
        del future
        gc.collect()
        loop.close()

    sibling = ValueError(f'DATA_LOSS: Error reading "2.params.hidden_1.kernel" at local file "{broken.resolve()}/"')
    with pytest.raises(ValueError, match="could not be restored"):
        with ckpt._restoring("checkpoint", broken):
            echo(sibling)  # logged before the restore's own error is raised
            raise ValueError("DATA_LOSS: Error decoding manifest")
    echo(ValueError(f"a later read of {broken.resolve()}/d/x failed"))  # after it, still its echo
    with ckpt._restoring("checkpoint", intact):
        pass  # a restore that succeeds leaves nothing dropped
    echo(ValueError(f"reading {intact.resolve()}/d/x failed"))
    logged = [str(r.exc_info[1]) for r in caplog.records if r.name == "asyncio" and r.exc_info]
    assert logged == [f"reading {intact.resolve()}/d/x failed"]


# ---------------------------------------------------------------- NaN


class _DivergingPointMass(PointMass):
    """PointMass whose reward turns NaN from its 4th step on: the loss, the gradients and then every parameter."""

    def step(self, state, action):
        state = super().step(state, action)
        steps = state.info.get("n", jnp.zeros(())) + 1
        reward = jnp.where(steps > 3, jnp.nan, state.reward)
        return state.replace(reward=reward, info={**state.info, "n": steps})

    def reset(self, rng):
        state = super().reset(rng)
        return state.replace(info={**state.info, "n": jnp.zeros(())})


def test_a_diverged_run_saves_nothing_non_finite(tmp_path):
    with pytest.raises(ckpt.NonFiniteParametersError, match="training diverged by step 320.*no checkpoint"):
        train(_DivergingPointMass(), TINY, tmp_path / "run", env_name="point_mass", progress=False)
    assert ckpt.latest_checkpoint(tmp_path / "run") is None and not (tmp_path / "run" / "policy").exists()


def test_resume_never_promotes_non_finite_parameters(toy_run, tmp_path, monkeypatch):
    run_dir = _copy(toy_run, tmp_path)
    shutil.rmtree(run_dir / "policy")
    params, meta = ckpt.load_checkpoint(run_dir / "checkpoints" / "640")
    nan = jax.tree.map(lambda x: np.full_like(x, np.nan) if np.issubdtype(np.asarray(x).dtype, np.floating) else x,
                       params)
    with monkeypatch.context() as m:  # how an older version wrote them
        m.setattr(ckpt, "check_finite_params", lambda *a: None)
        for step in ("320", "640"):
            ckpt.save_checkpoint(run_dir / "checkpoints" / step, nan, dataclasses.replace(meta, step=int(step)))
    with pytest.raises(ValueError, match="non-finite parameters"):
        ckpt.load_checkpoint(run_dir / "checkpoints" / "640")
    with pytest.raises(ValueError, match="no checkpoint of .* loads intact"):
        train(PointMass(), RUN, run_dir, resume=True, env_name="point_mass", env_config=ENV_CONFIG, progress=False)
    assert not (run_dir / "policy").exists()


def test_check_finite_params_names_the_leaves():
    good = ({"mean": np.zeros(3)}, {"params": {"w": np.ones((2, 2))}}, {})
    ckpt.check_finite_params(good, "x")
    bad = ({"mean": np.zeros(3)}, {"params": {"w": np.array([[1.0, np.inf]])}}, {"b": np.array([np.nan])})
    with pytest.raises(ckpt.NonFiniteParametersError,
                       match=r"x: non-finite parameters \(NaN or inf in 1/params/w, 2/b\)"):
        ckpt.check_finite_params(bad, "x")


# ---------------------------------------------------------------- the run lock


def test_a_second_process_cannot_train_into_a_used_run_directory(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    script = ("import sys, time; from cpgrl_jax.training import checkpoint as c\n"
              "with c.run_lock(sys.argv[1]): print('locked', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", script, str(run_dir)], cwd=REPO, stdout=subprocess.PIPE,
                              text=True)
    try:
        for line in holder.stdout:  # after what imports print
            if line.strip() == "locked":
                break
        with pytest.raises(ValueError, match=rf"is in use: another process \(pid {holder.pid}\)"):
            train(PointMass(), TINY, run_dir, progress=False)
    finally:
        holder.kill()
        holder.wait()
    with ckpt.run_lock(run_dir):  # the kernel dropped the killed holder's lock
        pass


# ---------------------------------------------------------------- time limits and sweeps


class _ToyFlat(PointMass):
    """PointMass standing in for the flat env in train_flat.main (no MJX compile)."""

    env_name = "flat"


TOY_CLI = ["--num_envs", "8", "--num_timesteps", "640", "--num_evals", "3", "--episode_length", "20", "--eval_episodes",
           "0", "--ppo", "batch_size=8", "num_minibatches=2", "unroll_length=5", "num_updates_per_batch=2",
           "learning_rate=3e-3", "learning_rate_schedule=ADAPTIVE_KL", "entropy_cost=1e-3", "activation=tanh",
           "policy_hidden_layer_sizes=16,16", "value_hidden_layer_sizes=16,16"]
"""RUN from the command line: the same compiled programs (persistent cache)."""


def test_a_time_limited_sweep_never_marks_an_unfinished_run_done(tmp_path, monkeypatch, capsys):
    """The sweep gives each run what is left of its --time_limit; train_flat, stopped by it, exits 3; the sweep then
    stops (exit 3) without marking the run done, and --resume finishes it."""
    from cpgrl_jax.training.cadence import Schedule
    from experiments import common, sweep, train_flat

    monkeypatch.setattr(train_flat, "FlatEnv", lambda cfg: _ToyFlat())
    out = tmp_path / "sweep"
    argv = ["--task", "flat", "--seeds", "0", "1", "--out", str(out), *TOY_CLI]
    with monkeypatch.context() as m:  # every interval seems longer than the sweep's hour: stop at a checkpoint
        m.setattr(Schedule, "_past_limit", lambda self, now, evaluate: True)
        assert sweep.main([*argv, "--time_limit", "3600"]) == common.EXIT_INCOMPLETE
    assert json.loads((out / "go1_trot_seed0" / "train_summary.json").read_text())["complete"] is False
    rows = _rows(out / "sweep.csv")
    assert [(r["run"], r["status"]) for r in rows] == [("go1_trot_seed0", "partial"), ("go1_trot_seed1", "new")]
    assert int(rows[0]["num_samples"]) == 320  # of 640
    assert not (out / "go1_trot_seed0" / sweep.DONE_FILE).exists()
    # An older sweep's done file after a stop does not make the run done either.
    (out / "go1_trot_seed0" / sweep.DONE_FILE).write_text("{}")
    assert sweep.plan_runs(*sweep.parse_args(argv))[0].status() == "partial"
    (out / "go1_trot_seed0" / sweep.DONE_FILE).unlink()
    assert sweep.main([*argv, "--resume"]) == 0
    rows = _rows(out / "sweep.csv")
    assert [r["status"] for r in rows] == ["done", "done"]
    assert int(rows[0]["num_samples"]) == int(rows[1]["num_samples"]) == 640
    assert sweep.main([*argv, "--resume", "--time_limit", "nan"]) == 2
    assert "--time_limit must be a finite number" in capsys.readouterr().err


# ---------------------------------------------------------------- evaluation names


def test_gap_evaluation_names_say_what_was_evaluated(tmp_path):
    from cpgrl_jax.analysis.gaps import GapEvalConfig
    from experiments import eval_gap

    levels = {"viability": None, "force": None, "power": None}
    default = GapEvalConfig()
    assert eval_gap.table_name(default, levels, False, (1.3,)) == "gap_eval_default"
    # README's two commands: the widths it names are the defaults; the second one's are not.
    readme_1 = GapEvalConfig(widths=(0.15, 0.25, 0.30))
    readme_2 = GapEvalConfig(widths=(0.10,))
    assert eval_gap.table_name(readme_1, levels, False, (1.3,)) == "gap_eval_default"
    assert eval_gap.table_name(readme_2, {**levels, "viability": "medium"}, False, (1.3,)) == "gap_eval_w0.1_vmedium"
    other = GapEvalConfig(widths=(0.2,), speeds=(1.0, 1.3), courses=64, seconds=10.0, seed=3)
    assert eval_gap.table_name(other, levels, True, (1.3,)) == "gap_eval_w0.2_v1-1.3_c64_s10_seed3_sampled"
    args = {"widths": [0.1], "courses": 256}
    eval_gap.check_not_another(tmp_path, "gap_eval_w0.1", args)  # nothing there yet
    (tmp_path / "gap_eval_w0.1.json").write_text(json.dumps({"arguments": args}))
    eval_gap.check_not_another(tmp_path, "gap_eval_w0.1", args)  # the same evaluation again: rewritten
    with pytest.raises(ValueError, match=r"holds another evaluation \(courses differ"):
        eval_gap.check_not_another(tmp_path, "gap_eval_w0.1", {**args, "courses": 64})
    (tmp_path / "gap_eval.csv").write_text("width\n0.1\n")
    with pytest.raises(ValueError, match="records no arguments"):
        eval_gap.check_not_another(tmp_path, "gap_eval", args)


# ---------------------------------------------------------------- bad input: one error line, exit 2

from cpgrl_jax.observations import PROPRIO_SIZE as PROPRIO  # noqa: E402


def _save_tiny_checkpoint(path, env_name, obs_size, action_size, env_config, ppo_cfg=None, step=0, nan=False):
    """An untrained PPO policy (32x32 MLPs unless ``ppo_cfg``) saved as a checkpoint, without training."""
    from brax.training.acme import running_statistics, specs

    from cpgrl_jax.training import policy as policy_lib

    cfg = ppo_cfg or presets.scale_to_num_envs("isaacgym", 8, num_timesteps=192, num_evals=2, num_eval_envs=8,
                                               episode_length=100, policy_hidden_layer_sizes=(32, 32),
                                               value_hidden_layer_sizes=(32, 32))
    meta = ckpt.CheckpointMetadata(step=step, wall_time_s=0.0, observation_size=obs_size, action_size=action_size,
                                   ppo_config=cfg.to_dict(), env_name=env_name, env_config=env_config)
    network = policy_lib.make_ppo_network(meta)
    k_policy, k_value = jax.random.split(jax.random.PRNGKey(0))
    params = (running_statistics.init_state(specs.Array(obs_size, jnp.float32)),
              network.policy_network.init(k_policy), network.value_network.init(k_value))
    if nan:
        params = (params[0], jax.tree.map(lambda x: jnp.full_like(x, jnp.nan), params[1]), params[2])
        finite = ckpt.check_finite_params
        ckpt.check_finite_params = lambda *a: None
        try:
            return ckpt.save_checkpoint(path, params, meta)
        finally:
            ckpt.check_finite_params = finite
    return ckpt.save_checkpoint(path, params, meta)


@pytest.fixture(scope="module")
def gap_policy(tmp_path_factory):
    from cpgrl_jax import rewards

    config = {"robot": "go1", "observation": "heightmap",
              "rewards": dataclasses.asdict(rewards.gap_reward_weights("high", "low", "low"))}
    root = tmp_path_factory.mktemp("gap_policies")
    good = _save_tiny_checkpoint(root / "good" / "policy", "gap", (PROPRIO + 12 + 1 + 60,), 12, config)
    nan = _save_tiny_checkpoint(root / "nan" / "policy", "gap", (PROPRIO + 12 + 1 + 60,), 12, config, nan=True)
    return good, nan


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and "Traceback" not in err, err[-3000:]
    return lines[0]


TRAIN_FLAT_BAD = [
    (["--coupling_strength", "nan"], "coupling strength must be a finite number >= 0, got nan"),
    (["--coupling_strength", "inf"], "coupling strength must be a finite number >= 0, got inf"),
    (["--speed", "nan", "1.0"], "FlatEnvConfig.command_range[0] must be a finite number"),
    (["--time_limit", "nan"], "--time_limit must be a finite number"),
    (["--time_limit", "0"], "--time_limit must satisfy 0 <"),
    (["--ppo", "learning_rate=inf"], "PPOConfig.learning_rate must be a finite number"),
    (["--ppo", "learning_rate=4.2"], "learning_rate must be in (0, 1]"),
    (["--ppo", "entropy_cost=nan"], "PPOConfig.entropy_cost must be a finite number"),
    (["--num_timesteps", "inf"], "--num_timesteps must be a finite number"),
    (["--num_timesteps", "nan"], "--num_timesteps must be a finite number, got nan"),
    (["--num_timesteps", "0"], "--num_timesteps must satisfy 1 <="),
    (["--num_timesteps", "1.5"], "--num_timesteps must be a whole number"),
    (["--seed", "12345678901234567890"], "seed must be an int >= 0 and <= 4294967295"),
    (["--seed", "-1"], "seed must be an int >= 0"),
    (["--eval_seconds", "1"], "--eval_seconds must satisfy 1 <"),
    (["--eval_seconds", "nan"], "--eval_seconds must be a finite number"),
    (["--num_envs", "30"], "multiple of num_minibatches"),
    (["--num_envs", "0"], "positive multiple"),
]


@pytest.mark.parametrize("argv, message", TRAIN_FLAT_BAD, ids=[" ".join(a) for a, _ in TRAIN_FLAT_BAD])
def test_train_flat_bad_input(argv, message, tmp_path, capsys):
    from experiments import train_flat

    assert train_flat.main([*argv, "--out", str(tmp_path / "run")]) == 2
    assert message in _one_error_line(capsys)
    assert not (tmp_path / "run").exists()


TRAIN_GAP_BAD = [
    (["--full_range_timesteps", "inf"], "--full_range_timesteps must be a finite number"),
    (["--full_range_timesteps", "nan"], "--full_range_timesteps must be a finite number"),
    (["--widths", "0.1", "1.5"], "gap_width_range must satisfy 0 <= low <= high <= 1"),
    (["--widths", "nan", "0.2"], "gap_width_range must be a (low, high) pair of finite numbers"),
    (["--eval_widths", "1.5"], "widths must be gap widths in (0, 1] m"),
    (["--eval_seconds", "nan"], "GapEvalConfig.seconds must be a finite number"),
    (["--speed", "1.0", "inf"], "speed_range[1] must be a finite number"),
    (["--curriculum_steps", "nan", "0.1"], "GapEnvConfig.curriculum.step_up must be a finite number"),
]


@pytest.mark.parametrize("argv, message", TRAIN_GAP_BAD, ids=[" ".join(a) for a, _ in TRAIN_GAP_BAD])
def test_train_gap_bad_input(argv, message, tmp_path, capsys):
    from experiments import train_gap

    assert train_gap.main([*argv, "--out", str(tmp_path / "run")]) == 2
    assert message in _one_error_line(capsys)
    assert not (tmp_path / "run").exists()


EVAL_GAP_BAD = [
    (["--seconds", "nan"], "GapEvalConfig.seconds must be a finite number"),
    (["--seconds", "inf"], "GapEvalConfig.seconds must be a finite number"),
    (["--widths", "1.5"], "widths must be gap widths in (0, 1] m"),
    (["--speeds", "nan"], "GapEvalConfig.speeds[0] must be a finite number"),
    (["--seed", "12345678901234567890"], "seed must be an int >= 0 and <= 4294967295"),
    (["--courses", "0"], "courses must be >= 1"),
    (["--name", "../x"], "--name must be a plain file name"),
]


@pytest.mark.parametrize("argv, message", EVAL_GAP_BAD, ids=[" ".join(a) for a, _ in EVAL_GAP_BAD])
def test_eval_gap_bad_input(argv, message, gap_policy, tmp_path, capsys):
    from experiments import eval_gap

    assert eval_gap.main(["--policy", str(gap_policy[0]), "--out", str(tmp_path), *argv]) == 2
    assert message in _one_error_line(capsys)
    assert not list(tmp_path.iterdir())


def test_eval_gap_refuses_a_non_finite_policy(gap_policy, tmp_path, capsys):
    """An all-NaN policy is refused at loading, instead of being scored ('falls 0%')."""
    from experiments import eval_gap

    assert eval_gap.main(["--policy", str(gap_policy[1]), "--out", str(tmp_path)]) == 2
    assert "non-finite parameters" in _one_error_line(capsys)


QUICKSTART_BAD = [
    (["--num_envs", "30"], "must be a positive multiple of num_minibatches (4)"),
    (["--num_envs", "0"], "must be a positive multiple"),
    (["--num_timesteps", "inf"], "--num_timesteps must be a finite number"),
    (["--num_timesteps", "nan"], "--num_timesteps must be a finite number"),
    (["--seed", "12345678901234567890"], "seed must be an int >= 0"),
]


@pytest.mark.parametrize("argv, message", QUICKSTART_BAD, ids=[" ".join(a) for a, _ in QUICKSTART_BAD])
def test_quickstart_bad_input(argv, message, tmp_path, capsys):
    from experiments import quickstart

    assert quickstart.main([*argv, "--out", str(tmp_path / "qs")]) == 2
    assert message in _one_error_line(capsys)


@pytest.mark.parametrize("module, argv, message", [
    ("benchmarks.run", ["--num_envs", "-4"], "--num_envs must be >= 1, got -4"),
    ("benchmarks.run", ["--steps", "0"], "--steps must be >= 1, got 0"),
    ("experiments.sweep", ["--task", "flat", "--robots", "go2", "--dry_run", "--out", "x"],
     "argument --robots: invalid choice: 'go2'"),
])
def test_argparse_bad_input(module, argv, message, capsys):
    import importlib

    with pytest.raises(SystemExit) as info:
        importlib.import_module(module).main(argv)
    assert info.value.code == 2 and message in _one_error_line(capsys)


def test_every_float_rule_of_the_configs():
    from cpgrl_jax import validation
    from cpgrl_jax.analysis.gaps import GapEvalConfig
    from cpgrl_jax.cpg import CPGParams
    from cpgrl_jax.envs.flat import FlatEnvConfig
    from cpgrl_jax.terrain.gaps import GapCourseConfig

    for value in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="finite"):
            validation.require_float("x", value)
        with pytest.raises(ValueError, match="finite|must be >= 0"):
            FlatEnvConfig(cpg=CPGParams(coupling_strength=value))
        with pytest.raises(ValueError, match="finite"):
            presets.make_ppo_config("isaacgym", desired_kl=value)
        with pytest.raises(ValueError, match="finite"):
            GapEvalConfig(seconds=value)
    with pytest.raises(ValueError, match="must be a number"):
        validation.require_float("x", True)
    assert validation.require_float("x", 2, low=1, high=2) == 2.0
    with pytest.raises(ValueError, match="x must satisfy 1 < x <= 2, got 1"):
        validation.require_float("x", 1, low=1, high=2, open_low=True)
    with pytest.raises(ValueError, match="gap_width_range must satisfy 0 <= low <= high <= 1"):
        GapCourseConfig(gap_width_range=(0.1, 1.5))
    assert validation.count_from_float("n", 5e7) == 50_000_000
    validation.require_finite({"a": (1.0, 2), "b": None, "c": "nan"})  # strings are not numbers
    with pytest.raises(ValueError, match=r"cfg\.a\[1\] must be a finite number"):
        validation.require_finite({"a": (1.0, float("nan"))}, "cfg")


def test_benchmark_rows_that_fail_make_the_command_fail(tmp_path, monkeypatch):
    from benchmarks import run

    monkeypatch.setattr(run, "make_env", lambda *a, **k: None)
    monkeypatch.setattr(run, "env_row", lambda name, env, n, steps: {"env": name, "num_envs": n,
                                                                      "error": "MLIRError: boom"})
    assert run.main(["--envs", "flat", "--num_envs", "4", "--no_ppo", "--out", str(tmp_path)]) == 1
    assert json.loads((tmp_path / "bench.json").read_text())["rows"][0]["error"] == "MLIRError: boom"  # still written


def test_gap_study_stopped_by_its_time_limit_is_not_done(tmp_path, monkeypatch, capsys):
    from experiments import common, gap_study

    monkeypatch.setattr(gap_study, "train_setting", lambda *a, **k: None)  # what train_gap.train gives when stopped
    argv = ["--quick", "--train", "--settings", "v=high", "--out", str(tmp_path)]
    assert gap_study.main([*argv, "--time_limit", "100"]) == common.EXIT_INCOMPLETE
    assert not (tmp_path / "report.md").exists()
    assert gap_study.main([*argv, "--time_limit", "nan"]) == 2
    assert "--time_limit must be a finite number" in _one_error_line(capsys)
