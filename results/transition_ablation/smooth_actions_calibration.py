"""What the smooth_actions penalties (cpgrl_jax.setups.GAP_IDEAS) charge the authors' published policy on their
course, with its mean action and with its training noise (std 1 on the raw action), in their setup, A1.

usage: python results/transition_ablation/smooth_actions_calibration.py NUM_ENVS STEPS
(16 600 gave smooth_actions_calibration.txt and the numbers in cpgrl_jax/setups.py: 2-core CPU, about 70 s)
"""

import sys
import time

import jax
import numpy as np

from cpgrl_jax import setups
from cpgrl_jax.envs.gap import GapEnv
from cpgrl_jax.training import mlp_policy

TERMS = ("reward/progress", "reward/action_rate", "reward/action_bound", "reward/power", "reward/orientation")


def main(num_envs: int, steps: int) -> None:
    cfg, _ = setups.extend(setups.authors_gap_config(), {}, ["smooth_actions"])
    env = GapEnv(cfg)
    policy = mlp_policy.deeptransition_policy()
    reset, step = jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))

    @jax.jit
    def act(obs, key, noise):
        mean = jax.vmap(policy)(obs, jax.random.split(key, obs.shape[0]))
        return mean + noise * jax.random.normal(key, mean.shape)

    for noise in (0.0, 1.0):
        state = reset(jax.random.split(jax.random.PRNGKey(0), num_envs))
        key = jax.random.PRNGKey(1)
        sums, alive, live_steps, saturated = dict.fromkeys(TERMS, 0.0), np.ones(num_envs, bool), 0, 0.0
        t0 = time.time()
        for _ in range(steps):
            key, k = jax.random.split(key)
            action = act(state.obs, k, noise)
            state = step(state, action)
            alive &= np.asarray(state.done) == 0  # an env stops counting at its first fall
            for name in TERMS:
                sums[name] += float(np.asarray(state.metrics[name])[alive].sum())
            applied = np.clip(cfg.ranges.action_scale * np.asarray(action), -1.0, 1.0)
            saturated += float((np.abs(applied) >= 0.99)[alive].mean()) if alive.any() else 0.0
            live_steps += int(alive.sum())
        print(f"noise std {noise}: {live_steps} live env-steps of {num_envs * steps}, {time.time() - t0:.0f} s; "
              f"saturated {saturated / steps:.3f}")
        for name in TERMS:
            print(f"  {name}: {sums[name] / max(live_steps, 1):+.5f} per step")


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]))
