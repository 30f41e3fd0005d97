"""Cost of the training auto-reset on the gap env (benchmarks/NOTES.md 12), on JAX's default device.

    python -m benchmarks.autoreset --num_envs 64 512

Per num_envs, env steps/s of a jitted scan through ``wrap_for_training``: (1) zero actions with no
resets (episode_length 1000) vs every env reset every step (episode_length 1); (2) random actions
(envs fall at different times) with the whole-batch reset (reset_capacity 1.0) vs the gathered one
(the default), alternating twice. Best of 3 timed scans each, compile excluded.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from cpgrl_jax.envs.gap import GapEnv, GapEnvConfig
from cpgrl_jax.robots import ROBOTS
from cpgrl_jax.training.autoreset import DEFAULT_RESET_CAPACITY, wrap_for_training


def steps_per_s(base: GapEnv, num_envs: int, steps: int, episode_length: int, capacity: float,
                random_actions: bool) -> tuple[float, float]:
    """(env steps/s, fraction of steps with a done env)."""
    env = wrap_for_training(base, episode_length=episode_length, reset_capacity=capacity)

    def run(state, key):
        def body(state, k):
            action = jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0)
            state = env.step(state, action if random_actions else jnp.zeros_like(action))
            return state, jnp.any(state.done > 0)
        return jax.lax.scan(body, state, jax.random.split(key, steps))

    run = jax.jit(run)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), num_envs))
    state, _ = run(state, jax.random.PRNGKey(1))
    jax.block_until_ready(state.obs)
    times = []
    for i in range(3):
        t = time.perf_counter()
        state, any_done = run(state, jax.random.PRNGKey(2 + i))
        jax.block_until_ready(state.obs)
        times.append(time.perf_counter() - t)
    return steps * num_envs / min(times), float(jnp.mean(any_done))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num_envs", type=int, nargs="+", default=[64])
    parser.add_argument("--steps", type=int, default=40, help="policy steps per timed scan")
    parser.add_argument("--robot", default="a1", choices=sorted(ROBOTS))
    args = parser.parse_args(argv)
    base = GapEnv(GapEnvConfig(robot=args.robot))
    print(f"device {jax.devices()[0].device_kind}, gap env ({args.robot})")
    for n in args.num_envs:
        for length in (1000, 1):
            rate, _ = steps_per_s(base, n, args.steps, length, 1.0, random_actions=False)
            print(f"{n} envs, zero actions, episode_length {length}: {rate:,.0f} env steps/s")
        for capacity in (1.0, DEFAULT_RESET_CAPACITY) * 2:
            rate, frac = steps_per_s(base, n, args.steps, 1000, capacity, random_actions=True)
            print(f"{n} envs, random actions, reset_capacity {capacity:g}: {rate:,.0f} env steps/s "
                  f"({frac:.0%} of steps with a done env)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
