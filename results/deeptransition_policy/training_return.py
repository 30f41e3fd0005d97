"""The authors' policy's episode return in our env of their setup, beside their training log's last return.

Their log's ``Train/mean_reward`` (79.8 at update 3000) is the mean return of training episodes: actions drawn
around the policy's mean with their fixed std 1 (times 0.25 before the clip), friction and base mass randomised,
commands U(1.0, 1.243) m/s. Here: the same in ``setups.authors_gap_config()`` (our reward switch), each env's
first episode (up to 2000 steps = 20 s), sampled and with the mean action.

    python results/deeptransition_policy/training_return.py [NUM_ENVS]
"""

import sys

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax import setups
from cpgrl_jax.envs.gap import GapEnv
from cpgrl_jax.training import mlp_policy


def first_episodes(num_envs: int, sampled: bool, seed: int = 0):
    env = GapEnv(setups.authors_gap_config())
    policy = mlp_policy.deeptransition_policy()
    steps = setups.AUTHORS_EPISODE_LENGTH

    @jax.jit
    def run(key):
        key, reset_key = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(reset_key, num_envs))

        def body(carry, k):
            state, ret, length, alive = carry
            mean = policy(state.obs, k)
            noise = jax.random.normal(k, mean.shape) if sampled else 0.0
            state = jax.vmap(env.step)(state, mean + noise)
            ret = ret + alive * state.reward
            length = length + alive
            alive = alive * (1.0 - state.done)
            return (state, ret, length, alive), None

        zeros = jnp.zeros(num_envs)
        (_, ret, length, alive), _ = jax.lax.scan(body, (state, zeros, zeros, jnp.ones(num_envs)),
                                                  jax.random.split(key, steps))
        return ret, length, alive

    return [np.asarray(x) for x in run(jax.random.PRNGKey(seed))]


def main() -> None:
    num_envs = int(sys.argv[1]) if len(sys.argv) > 1 else 32
    log = setups.authors_training_log()
    print(f"their log, last update: return {log['mean_reward'][-1]:.2f}, episode length "
          f"{log['mean_episode_length'][-1]:.0f} steps")
    for sampled in (True, False):
        ret, length, alive = first_episodes(num_envs, sampled)
        print(f"ours, {'sampled (std 1)' if sampled else 'mean action'}, {num_envs} episodes: return "
              f"{ret.mean():.2f} +- {ret.std(ddof=1) / np.sqrt(num_envs):.2f} (s.e.), length {length.mean():.0f} steps, "
              f"{(1 - alive).mean():.0%} ended before 20 s")


if __name__ == "__main__":
    main()
