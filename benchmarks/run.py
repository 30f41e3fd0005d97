"""Throughput of the CPG env loop against bare ``mjx.step`` of the same model, on JAX's default device.

    python -m benchmarks.run                         # GPU: 1024 4096 8192 16384 envs; CPU: 16 64
    python -m benchmarks.run --num_envs 4096 --steps 200 --out results/bench

For each num_envs: compile time and env steps/s (100 Hz policy steps) / physics steps/s (1 kHz)
of (a) the full flat env step (CPG, IK, PD, observation, reward, fall checks) and (b) the same
model stepped by bare ``mjx.step`` with constant torques, same contacts and solver options,
10 substeps per step in a ``lax.scan``; the ratio (a)/(b) is our overhead. Also peak device
memory where the backend reports it. Output: a Markdown table (stdout and bench.md) and bench.json.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    jax.block_until_ready(out)
    return out, time.perf_counter() - t0


def bench_env(env, num_envs: int, steps: int) -> dict:
    """Env steps/s of ``steps`` policy steps of ``num_envs`` envs under one jitted scan."""
    reset = jax.jit(jax.vmap(env.reset))
    state, _ = _timed(reset, jax.random.split(jax.random.PRNGKey(0), num_envs))
    action = jnp.zeros((num_envs, env.action_size))

    @jax.jit
    def run(state):
        def body(s, _):
            return jax.vmap(env.step)(s, action), ()
        return jax.lax.scan(body, state, None, length=steps)[0]

    state, t_compile = _timed(run, state)
    state, t_run = _timed(run, state)
    return {"compile_s": t_compile, "env_steps_per_s": num_envs * steps / t_run}


def bench_bare_mjx(env, num_envs: int, steps: int) -> dict:
    """Bare mjx.step of the env's model with constant torques, same substeps.

    The model is a closed-over constant, as in the env (passing an mjx.Model as a traced jit
    argument makes MJX orders of magnitude slower), and the start states come from the
    jitted reset.
    """
    model = env.mjx_model
    substeps = env.config.physics.substeps
    data = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs)).pipeline_state
    hold = jnp.asarray(env.robot.tiled((0.0, 3.0, -6.0)))  # roughly the standing joint torques (N m)

    @jax.jit
    def run(data):
        def body(d, _):
            return jax.vmap(lambda x: mjx.step(model, x.replace(ctrl=hold)))(d), ()
        return jax.lax.scan(body, data, None, length=steps * substeps)[0]

    data, t_compile = _timed(run, data)
    data, t_run = _timed(run, data)
    return {"compile_s": t_compile, "env_steps_per_s": num_envs * steps / t_run}


def peak_memory_gb() -> float | None:
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use")
    return None if peak is None else peak / 1e9


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num_envs", type=int, nargs="+", default=None)
    parser.add_argument("--steps", type=int, default=100, help="policy steps per timed run")
    parser.add_argument("--robot", default="go1")
    parser.add_argument("--out", default="results/bench")
    args = parser.parse_args(argv)

    from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig

    platform = jax.devices()[0].platform
    sizes = args.num_envs or ([1024, 4096, 8192, 16384] if platform == "gpu" else [16, 64])
    env = FlatEnv(FlatEnvConfig(robot=args.robot))
    substeps = env.config.physics.substeps
    rows = []
    for n in sizes:
        ours = bench_env(env, n, args.steps)
        bare = bench_bare_mjx(env, n, args.steps)
        rows.append({
            "num_envs": n, "env_steps_per_s": ours["env_steps_per_s"],
            "physics_steps_per_s": ours["env_steps_per_s"] * substeps,
            "bare_mjx_physics_steps_per_s": bare["env_steps_per_s"] * substeps,
            "ours_over_bare": ours["env_steps_per_s"] / bare["env_steps_per_s"],
            "compile_s": ours["compile_s"], "peak_memory_gb": peak_memory_gb(),
        })
    device = jax.devices()[0].device_kind
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps({"device": device, "robot": args.robot, "rows": rows}, indent=2))
    fmt = lambda v: "-" if v is None else (f"{v:,.0f}" if isinstance(v, float) and v > 100 else f"{v:.3g}")  # noqa
    lines = [f"Flat env ({args.robot}, 1 ms physics, 10 substeps) on {device}", "",
             "| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(fmt(v) for v in r.values()) + " |" for r in rows]
    (out / "bench.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
