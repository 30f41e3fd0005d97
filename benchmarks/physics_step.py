"""Accuracy vs speed of physics settings: each against a 1 ms, 30/30-iteration reference.

    python -m benchmarks.physics_step                      # 1 s of trotting, 64 envs for the timing
    python -m benchmarks.physics_step --seconds 2 --num_envs 4096 --out results/physics_step

For each setting (the default 1 ms Newton 1/5 with Euler integration and MJX's automatic, here
dense, Jacobian; a 2 ms step with 5 substeps per 100 Hz policy step, CPG and PD at 500 Hz; CG
1/1; implicitfast integration; a sparse Jacobian; the reference) one Go1 flat-env rollout with
the mid-range action (zero policy output) from the same start: the largest base-position difference to the
reference over the rollout (x, y, z, m), and the env steps/s of a jitted batch of ``--num_envs``
envs on the default device. The 1 ms default stays the faithful setting (CPG.md); the rows
show what a coarser step would cost and buy. Output: Markdown (stdout and physics_step.md) and
physics_step.json in ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig
from cpgrl_jax.envs.scene import PhysicsConfig

SETTINGS: dict[str, PhysicsConfig] = {
    "reference: 1 ms, Newton 30/30": PhysicsConfig(iterations=30, ls_iterations=30),
    "default: 1 ms, Newton 1/5": PhysicsConfig(),
    "2 ms x 5 substeps, Newton 1/5": PhysicsConfig(timestep=0.002, substeps=5),
    "1 ms, CG 1/1": PhysicsConfig(solver="cg", iterations=1, ls_iterations=1),
    "1 ms, Newton 1/5, implicitfast": PhysicsConfig(integrator="implicitfast"),
    "1 ms, Newton 1/5, sparse Jacobian": PhysicsConfig(jacobian="sparse"),
}


def make_env(physics: PhysicsConfig) -> FlatEnv:
    """Go1 flat env with ``physics`` (the CPG integrates at the physics step), no start noise."""
    cfg = FlatEnvConfig(init_joint_noise=0.0)
    return FlatEnv(dataclasses.replace(cfg, physics=physics, cpg=dataclasses.replace(cfg.cpg, dt=physics.timestep)))


def base_positions(env: FlatEnv, steps: int) -> np.ndarray:
    """(steps, 3) base position after each policy step of one rollout with zero actions (m)."""
    @jax.jit
    def run(key):
        def body(s, _):
            s = env.step(s, jnp.zeros(env.action_size))
            return s, s.pipeline_state.qpos[:3]
        return jax.lax.scan(body, env.reset(key), None, length=steps)[1]

    return np.asarray(run(jax.random.PRNGKey(0)))


def env_steps_per_s(env: FlatEnv, num_envs: int, steps: int, repeats: int = 3) -> float:
    """Policy steps/s of ``num_envs`` envs stepped ``steps`` times under one jit: the median of ``repeats`` timed
    calls after the compiling one (single calls on a shared 2-core CPU vary by 20%)."""
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
    action = jnp.zeros((num_envs, env.action_size))

    @jax.jit
    def run(s):
        return jax.lax.scan(lambda s, _: (jax.vmap(env.step)(s, action), ()), s, None, length=steps)[0]

    jax.block_until_ready(run(state))
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(run(state))
        rates.append(num_envs * steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=1.0, help="rollout length for the accuracy (s)")
    parser.add_argument("--num_envs", type=int, default=64, help="batch for the timing")
    parser.add_argument("--timing_steps", type=int, default=20, help="policy steps per timed run")
    parser.add_argument("--out", default="results/physics_step")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.num_envs < 1 or args.timing_steps < 1:
        print("error: --seconds must be > 0, --num_envs and --timing_steps >= 1", file=sys.stderr)
        return 2
    rows, reference = [], None
    for name, physics in SETTINGS.items():
        env = make_env(physics)
        pos = base_positions(env, int(round(args.seconds / env.dt)))
        reference = pos if reference is None else reference
        err = np.max(np.abs(pos - reference), axis=0)
        rows.append({"setting": name, "max_dx_m": float(err[0]), "max_dy_m": float(err[1]), "max_dz_m": float(err[2]),
                     "finite": bool(np.isfinite(pos).all()),
                     "env_steps_per_s": env_steps_per_s(env, args.num_envs, args.timing_steps)})
        print(rows[-1], flush=True)
    device = jax.devices()[0].device_kind
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "physics_step.json").write_text(json.dumps({"device": device, "argv": sys.argv, "rows": rows}, indent=2))
    lines = [f"Physics settings vs the 1 ms 30/30 reference ({args.seconds:g} s rollout; timing: {args.num_envs} envs "
             f"on {device})", "", "| setting | max dx (m) | max dy (m) | max dz (m) | env steps/s |", "|---|---|---|---|---|"]
    lines += [f"| {r['setting']} | {r['max_dx_m']:.4f} | {r['max_dy_m']:.4f} | {r['max_dz_m']:.4f} | "
              f"{r['env_steps_per_s']:,.0f} |" for r in rows]
    (out / "physics_step.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
