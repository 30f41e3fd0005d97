"""Throughput of the CPG envs against bare ``mjx.step`` of the same model, and of PPO training, on JAX's default device.

    python -m benchmarks.run                    # flat + gap; GPU: 1024 4096 8192 16384 envs, PPO 4096 8192
    python -m benchmarks.run --envs gap --num_envs 4096 --steps 200 --no_ppo --out results/bench
    python -m benchmarks.run --timestep 0.002 --substeps 5      # coarser physics, same 100 Hz policy
    python -m benchmarks.run --integrator implicitfast --jacobian sparse   # other MuJoCo options
    python -m benchmarks.run --trunk_contact mjx   # trunk-terrain contact pairs in MJX (the design before)
    XLA_FLAGS=--xla_gpu_triton_gemm_any=true python -m benchmarks.run      # XLA options (recorded in the table)

For each env (``flat``, ``gap``) and num_envs, one row:

* our env loop: ``steps`` policy steps of the jitted, vmapped ``env.step`` (CPG, IK, PD, physics,
  observation, reward, fall checks; zero actions) in one ``lax.scan``: env steps/s (policy steps
  of ``timestep * substeps`` s, 100 Hz by default), physics steps/s (x substeps) and compile_s
  (first call minus a timed call; a persistent compilation cache, as under pytest, shortens it);
* bare ``mjx.step`` of the model the env steps, with constant torques, same substeps, as a
  closed-over constant (a traced mjx.Model argument is ~1000x slower, NOTES.md 1). For the gap
  env it is env 0's reset model with its collision-window boxes placed (``_physics_model``, the
  default ``collision_window``), fixed, while our loop moves every env's boxes each step.
  ours_over_bare and overhead_pct = (1 - ratio) * 100;
* peak device memory of the process so far (cumulative over rows; None where the backend has
  no memory stats, e.g. CPU).

PPO table (``--ppo_envs``, skip with ``--no_ppo``): brax PPO through ``training.train.brax_kwargs``
(``wrap_for_training`` with ``--reset_capacity``, the ``isaacgym`` preset scaled to num_envs) for ``--ppo_iterations`` updates,
no evaluations: seconds from launch to the first update done (compile included) and steady
samples/s between the first and the last update. Where the time goes: rollout_samples_per_s times
the acting half of an update alone (brax's ``generate_unroll`` of a freshly initialised policy
through the same wrapper, auto-resets included, ``unroll_length`` steps of every env), and
rollout_share_pct = samples_per_s / rollout_samples_per_s is the share of training time spent
acting; the rest is the learner (GAE, the minibatch SGD epochs, the normaliser update, the host round trip of
each report), learner_ms_per_update; host_ms_per_report is the part of it outside brax's compiled update (the host's
loop between reports, while the device waits). ppo_over_env_loop_pct: PPO's samples/s over the env loop's steps/s of
the same row (where ``--num_envs`` measured it). ``--profile DIR`` traces each row's steady updates with
``jax.profiler`` (``benchmarks.profile`` summarises the trace into ``profile.md``; device_busy_pct: the share of the
traced time in which a GPU kernel ran). To see where the learner's time goes, one row per ``--ppo_variants`` item
(PPOConfig overrides; the differences between rows are the parts' costs) and ``--updates_per_report`` (brax waits on
the host once per report: 1 is its cost per update, more amortise it)::

    python -m benchmarks.run --envs flat --num_envs 8192 --ppo_envs 8192 --ppo_variants '' \
        'num_updates_per_batch=1' 'normalize_observations=false' --updates_per_report 4

Rows that fail (e.g. out of memory) keep an ``error`` field and the command then exits with status 1;
bench.json and bench.md in ``--out`` are rewritten after every row, so a killed run keeps what it measured.
Impossible sizes (a count below 1) end with one ``error:`` line and status 2 before anything runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import os
import pathlib
import re
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from benchmarks import profile
from cpgrl_jax.envs import scene
from cpgrl_jax.envs.base import TRUNK_CONTACT_MODES, CpgEnv
from cpgrl_jax.robots import ROBOTS
from cpgrl_jax.training import compat, presets
from cpgrl_jax.training.autoreset import DEFAULT_RESET_CAPACITY, wrap_for_training

ENVS = ("flat", "gap")
ENV_COLUMNS = ("env", "num_envs", "env_steps_per_s", "physics_steps_per_s", "bare_physics_steps_per_s",
               "ours_over_bare", "overhead_pct", "compile_s", "peak_memory_gb")
PPO_COLUMNS = ("env", "num_envs", "variant", "samples_per_s", "rollout_samples_per_s", "rollout_share_pct",
               "learner_ms_per_update", "host_ms_per_report", "ppo_over_env_loop_pct", "device_busy_pct",
               "s_to_first_iteration", "iterations")
_LABELS = {"peak_memory_gb": "peak_memory_gb (process so far)"}
_HOLD_TORQUE = (0.0, 3.0, -6.0)
"""Per-leg constant torques of the bare baseline (N m), roughly those of standing."""


def make_env(name: str, robot: str, physics: scene.PhysicsConfig, trunk_contact: str = "terrain") -> CpgEnv:
    """The default flat or gap env with ``physics`` (the CPG integrates at the physics timestep) and
    ``trunk_contact`` (``TerminationConfig``: "mjx" gives the trunk MJX contact pairs)."""
    from cpgrl_jax import envs  # pylint: disable=import-outside-toplevel

    return envs.make(name, robot=robot, physics=physics, cpg={"dt": physics.timestep},
                     termination={"trunk_contact": trunk_contact})


def _timed(fn: Callable, *args) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return out, time.perf_counter() - t0


def _compile_and_run(fn: Callable, x) -> tuple[float, float]:
    """(compile_s, run_s): a first call (compile + run) and a timed second call of ``fn``."""
    x, t_first = _timed(fn, x)
    _, t_run = _timed(fn, x)
    return max(t_first - t_run, 0.0), t_run


def bench_env(env: CpgEnv, state, steps: int) -> dict[str, float]:
    """Env steps/s of ``steps`` zero-action policy steps of the batched ``state`` under one jitted scan."""
    num_envs = state.obs.shape[0]
    action = jnp.zeros((num_envs, env.action_size))

    @jax.jit
    def run(state):
        def body(s, _):
            return jax.vmap(env.step)(s, action), ()
        return jax.lax.scan(body, state, None, length=steps)[0]

    compile_s, run_s = _compile_and_run(run, state)
    return {"compile_s": compile_s, "env_steps_per_s": num_envs * steps / run_s}


def bench_bare_mjx(env: CpgEnv, state, steps: int) -> dict[str, float]:
    """Env steps/s of bare mjx.step with constant torques, ``substeps`` per env step, from ``state``.

    The model is the env's physics model of env 0 (its gap boxes placed), built once unbatched and
    closed over as a constant, as the env holds its own (a traced mjx.Model argument makes MJX
    orders of magnitude slower, NOTES.md 1).
    """
    num_envs = state.obs.shape[0]
    model = env._physics_model(jax.tree.map(lambda x: x[0], state.info))  # pylint: disable=protected-access
    hold = jnp.asarray(env.robot.tiled(_HOLD_TORQUE))

    @jax.jit
    def run(data):
        def body(d, _):
            return jax.vmap(lambda x: mjx.step(model, x.replace(ctrl=hold)))(d), ()
        return jax.lax.scan(body, data, None, length=steps * env.config.physics.substeps)[0]

    compile_s, run_s = _compile_and_run(run, state.pipeline_state)
    return {"compile_s": compile_s, "env_steps_per_s": num_envs * steps / run_s}


def peak_memory_gb() -> float | None:
    """Peak device memory in use by this process so far (GB), or None without memory stats."""
    peak = (jax.devices()[0].memory_stats() or {}).get("peak_bytes_in_use")
    return None if peak is None else peak / 1e9


def _error(err: Exception) -> str:
    return f"{type(err).__name__}: {err}"[:500]


def env_row(name: str, env: CpgEnv, num_envs: int, steps: int) -> dict[str, Any]:
    """One throughput row; a failure keeps what was measured and records ``error``."""
    substeps = env.config.physics.substeps
    row: dict[str, Any] = {"env": name, "num_envs": num_envs}
    try:
        state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
        ours = bench_env(env, state, steps)
        row.update(env_steps_per_s=ours["env_steps_per_s"], physics_steps_per_s=ours["env_steps_per_s"] * substeps,
                   compile_s=ours["compile_s"])
        bare = bench_bare_mjx(env, state, steps)
        ratio = ours["env_steps_per_s"] / bare["env_steps_per_s"]
        row.update(bare_physics_steps_per_s=bare["env_steps_per_s"] * substeps, ours_over_bare=ratio,
                   overhead_pct=(1.0 - ratio) * 100.0, bare_compile_s=bare["compile_s"])
    except Exception as err:  # pylint: disable=broad-except  (e.g. out of memory at the largest size)
        row["error"] = _error(err)
    row["peak_memory_gb"] = peak_memory_gb()
    return row


def ppo_config(num_envs: int, overrides: dict[str, Any] | None = None, **fields: Any) -> presets.PPOConfig:
    """The ``isaacgym`` preset scaled to ``num_envs`` with a variant's PPOConfig ``overrides`` (and ``fields``)."""
    return presets.scale_to_num_envs("isaacgym", num_envs, **{**(overrides or {}), **fields})


def bench_ppo(env: CpgEnv, num_envs: int, iterations: int,
              reset_capacity: float = DEFAULT_RESET_CAPACITY, overrides: dict[str, Any] | None = None,
              updates_per_report: int = 1, profile_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """Brax PPO, ``isaacgym`` preset scaled to ``num_envs`` (with PPOConfig ``overrides``), no evaluations.

    ``iterations`` reports of ``updates_per_report`` updates each: brax runs each report's updates as one
    compiled loop and then waits for its metrics on the host, so 1 times a host round trip per update and
    larger values show what that round trip costs. ``reset_capacity``: the auto-reset's gathered share of the
    batch (``training.autoreset``). ``log_training_metrics=true`` in ``overrides`` turns on the training-episode
    host callback (benchmarks/NOTES.md 14).

    Returns s_to_first_iteration (launch to the first progress_fn call: setup, compile and the first report's
    updates), samples_per_s = (step_K - step_1) / (t_K - t_1) over the progress_fn calls and host_ms_per_report,
    the mean time per report outside brax's timed ``training_epoch`` call (its ``training/walltime``): the host's
    loop between reports (parameter copies, callbacks), while the device waits. ``profile_dir``: a
    ``jax.profiler`` trace of the reports after the first (``benchmarks.profile`` reads it).
    """
    from brax.training.agents.ppo import train as ppo_train

    # the module, not the package's `train` (which is the function)
    from cpgrl_jax.training.train import brax_kwargs, is_training_episode_report

    compat.install()
    per_update = ppo_config(num_envs, overrides).samples_per_update
    cfg = ppo_config(num_envs, overrides, num_timesteps=iterations * updates_per_report * per_update,
                     num_evals=iterations + 1)
    marks: list[tuple[int, float, float]] = []
    tracing = False

    def on_progress(step, metrics):
        nonlocal tracing
        if is_training_episode_report(metrics):
            return
        marks.append((int(step), time.monotonic(), float(metrics.get("training/walltime", math.nan))))
        if profile_dir is not None and len(marks) == 1:
            jax.profiler.start_trace(str(profile_dir), create_perfetto_trace=True)
            tracing = True
        if tracing and len(marks) == iterations:
            jax.profiler.stop_trace()
            tracing = False

    t0 = time.monotonic()
    wrap = functools.partial(wrap_for_training, reset_capacity=reset_capacity)
    try:
        ppo_train.train(environment=env, **brax_kwargs(cfg, run_evals=False, wrap_env_fn=wrap,
                                                       progress_fn=on_progress))
    finally:
        if tracing:  # a failed row must not leave the profiler on for the next
            jax.profiler.stop_trace()
    (step_1, t_1, w_1), (step_k, t_k, w_k) = marks[0], marks[-1]
    return {"samples_per_s": (step_k - step_1) / (t_k - t_1), "s_to_first_iteration": t_1 - t0,
            "iterations": len(marks), "samples_per_update": cfg.samples_per_update,
            "host_ms_per_report": 1e3 * ((t_k - t_1) - (w_k - w_1)) / (len(marks) - 1)}


BRAX_UNROLL_FIELDS = ("truncation", "episode_metrics", "episode_done")  # brax ppo/train.py's training_step


def bench_rollout(env: CpgEnv, num_envs: int, reset_capacity: float = DEFAULT_RESET_CAPACITY,
                  repeats: int = 3, overrides: dict[str, Any] | None = None) -> float:
    """Samples/s of the acting half of a PPO update: a fresh policy of the ``isaacgym`` preset scaled to
    ``num_envs`` (with ``overrides``) unrolled ``unroll_length`` steps through ``wrap_for_training``; best of
    ``repeats``. As in brax's training step, the parameters are inputs and the trajectory, with the extra fields
    brax's step collects, is an output (a discarded one would let XLA drop what only feeds it)."""
    from brax.training import acting
    from brax.training.acme import running_statistics, specs
    from brax.training.agents.ppo import networks as ppo_networks

    cfg = ppo_config(num_envs, overrides)
    wrapped = wrap_for_training(env, episode_length=cfg.episode_length, reset_capacity=reset_capacity)
    nets = cfg.make_networks(env.observation_size, env.action_size)
    k_policy, k_reset, k_run = jax.random.split(jax.random.PRNGKey(0), 3)
    params = (running_statistics.init_state(specs.Array((env.observation_size,), jnp.float32)),
              nets.policy_network.init(k_policy))
    make_policy = ppo_networks.make_inference_fn(nets, compute_value=cfg.clipping_epsilon_value is not None)

    @jax.jit
    def unroll(params, state, key):
        return acting.generate_unroll(wrapped, state, make_policy(params, deterministic=False), key,
                                      cfg.unroll_length, extra_fields=BRAX_UNROLL_FIELDS)

    state = jax.jit(wrapped.reset)(jax.random.split(k_reset, num_envs))
    state, _ = jax.block_until_ready(unroll(params, state, k_run))
    times = []
    for key in jax.random.split(k_run, repeats):
        (state, _), t = _timed(unroll, params, state, key)
        times.append(t)
    return num_envs * cfg.unroll_length / min(times)


def ppo_row(name: str, env: CpgEnv, num_envs: int, iterations: int,
            reset_capacity: float = DEFAULT_RESET_CAPACITY, variant: str = "",
            updates_per_report: int = 1, profile_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """One PPO row; ``variant``: PPOConfig overrides as ``FIELD=VALUE`` items separated by spaces ("" for the
    preset itself). learner_ms_per_update is the update's time less its rollout's (GAE, the SGD epochs, the
    normaliser, the host round trip). ``profile_dir``: a trace of the steady updates there, its summary in
    ``profile_dir/profile.md`` and, where a GPU ran, device_busy_pct (the share of the traced time in which a
    kernel ran). A failure records ``error``."""
    row: dict[str, Any] = {"env": name, "num_envs": num_envs, "variant": variant or "preset",
                           "updates_per_report": updates_per_report}
    try:
        overrides = presets.parse_overrides(variant.split())
        row.update(bench_ppo(env, num_envs, iterations, reset_capacity, overrides, updates_per_report, profile_dir))
        if profile_dir is not None:
            summary = profile.summarise(profile.load_events(profile.find_trace(profile_dir)))
            title = f"{name} PPO, {num_envs} envs, {row['variant']}: {iterations - 1} x {updates_per_report} updates"
            (pathlib.Path(profile_dir) / "profile.md").write_text(profile.markdown(summary, title))
            gpus = [p["busy_pct"] for p in summary if p["process"].startswith("/device:GPU")]
            if gpus:
                row["device_busy_pct"] = gpus[0]
        row["rollout_samples_per_s"] = bench_rollout(env, num_envs, reset_capacity, overrides=overrides)
        row["rollout_share_pct"] = 100.0 * row["samples_per_s"] / row["rollout_samples_per_s"]
        row["learner_ms_per_update"] = 1e3 * row["samples_per_update"] * (
            1.0 / row["samples_per_s"] - 1.0 / row["rollout_samples_per_s"])
    except Exception as err:  # pylint: disable=broad-except
        row["error"] = _error(err)
    return row


def with_env_loop_ratio(ppo: dict[str, Any], env_rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``ppo`` with ppo_over_env_loop_pct: its samples/s over the env loop's policy steps/s of the same env and
    num_envs (the issue's measure: the env loop steps zero actions without a policy), where both were measured."""
    loop = [r.get("env_steps_per_s") for r in env_rows if (r["env"], r["num_envs"]) == (ppo["env"], ppo["num_envs"])]
    if loop and loop[0] and ppo.get("samples_per_s"):
        return {**ppo, "ppo_over_env_loop_pct": 100.0 * ppo["samples_per_s"] / loop[0]}
    return ppo


def slug(text: str) -> str:
    """``text`` as a file name: runs of characters other than letters, digits, '.', '_' and '-' become '_'."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "_"


def _fmt(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value).replace("|", "/").replace("\n", " ")
    if isinstance(value, int):
        return f"{value:,}"
    return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"


def markdown_table(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> list[str]:
    """Markdown lines of ``rows`` in ``columns`` (plus ``error`` when a row has one)."""
    if any("error" in r for r in rows):
        columns = (*columns, "error")
    lines = ["| " + " | ".join(_LABELS.get(c, c) for c in columns) + " |", "|" + "---|" * len(columns)]
    return lines + ["| " + " | ".join(_fmt(r.get(c)) for c in columns) + " |" for r in rows]


def write_results(out: pathlib.Path, header: dict[str, Any], rows: list, ppo_rows: list) -> str:
    """Writes bench.json and bench.md into ``out``; returns the Markdown."""
    (out / "bench.json").write_text(json.dumps({**header, "rows": rows, "ppo_rows": ppo_rows}, indent=2) + "\n")
    opts = header["physics"]
    physics = (f"{opts['timestep'] * 1e3:g} ms physics x {opts['substeps']} substeps, {opts['solver']} "
               f"{opts['iterations']}/{opts['ls_iterations']}, {opts['integrator']}, {opts['jacobian']} Jacobian, "
               f"trunk contact: {header['trunk_contact']}")
    lines = [f"## Env throughput on {header['device']} ({header['robot']}, {physics}, {header['steps']} policy "
             f"steps per timed run; jax {header['jax']}, mujoco {header['mujoco']}"
             f"{'; XLA_FLAGS=' + header['xla_flags'] if header.get('xla_flags') else ''})", "",
             *markdown_table(rows, ENV_COLUMNS)]
    if ppo_rows:
        lines += ["", f"## PPO training throughput on {header['device']} (isaacgym preset scaled to num_envs, "
                  f"no evaluations, auto-reset capacity {header.get('reset_capacity', DEFAULT_RESET_CAPACITY):g}, "
                  f"{header.get('updates_per_report', 1)} update(s) per report)", "",
                  *markdown_table(ppo_rows, PPO_COLUMNS)]
    text = "\n".join(lines) + "\n"
    (out / "bench.md").write_text(text)
    return text


def _log(message: str) -> None:
    print(f"[bench] {message}", flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", choices=ENVS, default=list(ENVS))
    parser.add_argument("--num_envs", type=int, nargs="+", default=None,
                        help="default: GPU 1024 4096 8192 16384, CPU 16 64")
    parser.add_argument("--steps", type=int, default=100, help="policy steps per timed run")
    parser.add_argument("--robot", default="go1", choices=sorted(ROBOTS))
    defaults = scene.PhysicsConfig()
    parser.add_argument("--timestep", type=float, default=defaults.timestep, help="physics timestep (s)")
    parser.add_argument("--substeps", type=int, default=defaults.substeps, help="physics steps per policy step")
    parser.add_argument("--solver", default=defaults.solver, help="newton or cg")
    parser.add_argument("--iterations", type=int, default=defaults.iterations, help="solver iterations")
    parser.add_argument("--ls_iterations", type=int, default=defaults.ls_iterations, help="line-search iterations")
    parser.add_argument("--integrator", default=defaults.integrator, help="euler or implicitfast")
    parser.add_argument("--jacobian", default=defaults.jacobian, help="auto, dense or sparse")
    parser.add_argument("--trunk_contact", default="terrain", choices=TRUNK_CONTACT_MODES,
                        help="trunk-terrain fall test; mjx: trunk contact pairs in MJX (TerminationConfig)")
    parser.add_argument("--ppo_envs", type=int, nargs="+", default=None, help="default: GPU 4096 8192, CPU 16")
    parser.add_argument("--ppo_iterations", type=int, default=5, help="PPO reports per PPO row (>= 2)")
    parser.add_argument("--updates_per_report", type=int, default=1,
                        help="PPO updates per report (brax waits on the host once per report)")
    parser.add_argument("--ppo_variants", nargs="+", default=[""], metavar="'FIELD=VALUE ...'",
                        help="PPO rows per env and size: one per quoted set of PPOConfig overrides ('' = the "
                             "preset), e.g. '' 'num_updates_per_batch=1' 'normalize_observations=false'")
    parser.add_argument("--reset_capacity", type=float, default=DEFAULT_RESET_CAPACITY,
                        help="auto-reset's gathered share of the batch in the PPO rows (1: whole-batch resets)")
    parser.add_argument("--profile", default=None, metavar="DIR",
                        help="trace each PPO row's steady updates with jax.profiler into DIR/<row> (profile.md "
                             "there summarises it; TensorBoard's profile plugin or ui.perfetto.dev open it). The "
                             "profiler's Python tracer slows the host: take rates from an untraced run")
    parser.add_argument("--no_ppo", action="store_true", help="skip the PPO table")
    parser.add_argument("--out", default="results/bench")
    args = parser.parse_args(argv)
    if args.ppo_iterations < 2:
        parser.error("--ppo_iterations must be >= 2 (the steady rate spans the first to the last update)")
    for flag, values in (("--num_envs", args.num_envs or ()), ("--ppo_envs", args.ppo_envs or ()),
                         ("--steps", (args.steps,)), ("--substeps", (args.substeps,)),
                         ("--updates_per_report", (args.updates_per_report,))):
        if any(v < 1 for v in values):
            parser.error(f"{flag} must be >= 1, got {' '.join(map(str, values))}")
    if not 0.0 < args.reset_capacity <= 1.0:
        parser.error(f"--reset_capacity must be in (0, 1], got {args.reset_capacity}")
    for variant in args.ppo_variants:
        try:
            presets.parse_overrides(variant.split())
        except ValueError as err:
            parser.error(f"--ppo_variants: {err}")

    device = jax.devices()[0]
    gpu = device.platform == "gpu"
    sizes = args.num_envs or ([1024, 4096, 8192, 16384] if gpu else [16, 64])
    ppo_sizes = [] if args.no_ppo else (args.ppo_envs or ([4096, 8192] if gpu else [16]))
    try:
        physics = scene.PhysicsConfig(timestep=args.timestep, substeps=args.substeps, solver=args.solver,
                                      iterations=args.iterations, ls_iterations=args.ls_iterations,
                                      integrator=args.integrator, jacobian=args.jacobian)
    except ValueError as err:
        parser.error(str(err))
    header = {"device": device.device_kind, "platform": device.platform, "jax": jax.__version__,
              "mujoco": mujoco.__version__, "command": shlex.join(["python", "-m", "benchmarks.run", *argv]),
              "robot": args.robot, "physics": dataclasses.asdict(physics), "timestep": args.timestep,
              "substeps": args.substeps, "steps": args.steps, "trunk_contact": args.trunk_contact,
              "reset_capacity": args.reset_capacity, "updates_per_report": args.updates_per_report,
              "xla_flags": os.environ.get("XLA_FLAGS", ""),
              "peak_memory_note": "peak device memory of the process so far (cumulative over rows)"}
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    ppo_rows: list[dict[str, Any]] = []
    envs = {name: make_env(name, args.robot, physics, args.trunk_contact) for name in args.envs}
    for name, env in envs.items():
        for n in sizes:
            _log(f"{name} env loop + bare mjx, {n} envs ...")
            rows.append(env_row(name, env, n, args.steps))
            _log(json.dumps(rows[-1]))
            write_results(out, header, rows, ppo_rows)
    for name, env in envs.items():
        for n in ppo_sizes:
            for variant in args.ppo_variants:
                _log(f"{name} PPO, {n} envs, {variant or 'preset'}, {args.ppo_iterations} x "
                     f"{args.updates_per_report} updates ...")
                trace = (None if args.profile is None else
                         pathlib.Path(args.profile) / f"{name}_{n}_{len(ppo_rows)}_{slug(variant or 'preset')}")
                row = ppo_row(name, env, n, args.ppo_iterations, args.reset_capacity, variant,
                              args.updates_per_report, trace)
                ppo_rows.append(with_env_loop_ratio(row, rows))
                _log(json.dumps(ppo_rows[-1]))
                write_results(out, header, rows, ppo_rows)
    print(write_results(out, header, rows, ppo_rows), flush=True)
    failed = [r for r in rows + ppo_rows if "error" in r]
    if failed:
        _log(f"{len(failed)} row(s) failed (their error column says why)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
