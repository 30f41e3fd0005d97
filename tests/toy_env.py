"""A tiny pure-JAX brax env and PPO config for fast training tests on CPU.

Shared by test_training.py, test_scale.py and the multi-process worker
(_distributed_worker.py), which import it as a top-level module (tests/ on
sys.path).
"""

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from cpgrl_jax.training import presets


class PointMass(Env):
    """1-D point mass that must reach a target drawn anew every episode.

    obs (4,): [x (m), v (m/s), target (m), target - x (m)]; action (2,) in
    [-1, 1]: [force (m/s^2 / 2), damping]; falls (done) beyond |x| > 2.5 m.
    """

    dt = 0.05  # s per step

    def reset(self, rng: jax.Array) -> State:
        k_target, k_x = jax.random.split(rng)
        target = jax.random.uniform(k_target, (), minval=-1.0, maxval=1.0)
        x = jax.random.uniform(k_x, (), minval=-0.1, maxval=0.1)
        v = jnp.zeros(())
        zero = jnp.zeros(())
        return State(pipeline_state=None, obs=self._obs(x, v, target),
                     reward=zero, done=zero,
                     metrics={"distance": jnp.abs(target - x)},
                     info={"target": target, "x": x, "v": v})

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        v = info["v"] + self.dt * (2.0 * action[0] - (1.0 + action[1]) * info["v"])
        x = info["x"] + self.dt * v
        distance = jnp.abs(info["target"] - x)
        done = (jnp.abs(x) > 2.5).astype(jnp.float32)
        return state.replace(
            obs=self._obs(x, v, info["target"]), reward=-distance, done=done,
            metrics={**state.metrics, "distance": distance},
            info={**info, "x": x, "v": v})

    @staticmethod
    def _obs(x, v, target):
        return jnp.stack([x, v, target, target - x])

    @property
    def observation_size(self) -> int:
        return 4

    @property
    def action_size(self) -> int:
        return 2

    @property
    def backend(self) -> str:
        return "jax"


TINY = presets.PPOConfig(
    num_timesteps=640, num_envs=8, episode_length=20, unroll_length=5,
    batch_size=8, num_minibatches=2, num_updates_per_batch=2,
    learning_rate=3e-3, entropy_cost=1e-3, max_grad_norm=1.0,
    policy_hidden_layer_sizes=(16, 16), value_hidden_layer_sizes=(16, 16),
    activation="tanh", num_evals=3, num_eval_envs=8, log_training_metrics=True, seed=1)
"""80 samples per update, 2 intervals of 4 updates (320 samples); training-episode metrics logged."""
