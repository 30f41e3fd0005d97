"""The training auto-reset keeps an env's persistent info keys (curriculum state) across episodes."""

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

from cpgrl_jax.training.train import wrap_for_training


class Counter(Env):
    """Episodes of fixed length; `level` counts finished episodes, `draw` is redrawn at reset."""

    persistent_info_keys = ("level",)

    def reset(self, rng):
        info = {"level": jnp.zeros(()), "draw": jax.random.uniform(rng)}
        return State(pipeline_state=None, obs=jnp.zeros(1), reward=jnp.zeros(()), done=jnp.zeros(()),
                     metrics={}, info=info)

    def step(self, state, action):
        return state.replace(info={**state.info, "level": state.info["level"] + 1.0})

    @property
    def observation_size(self):
        return 1

    @property
    def action_size(self):
        return 1

    @property
    def backend(self):
        return "none"


def test_persistent_keys_survive_reset_and_others_are_redrawn():
    env = wrap_for_training(Counter(), episode_length=3)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), 4))
    first_draw = np.asarray(state.info["draw"])
    step = jax.jit(env.step)
    for _ in range(3):
        state = step(state, jnp.zeros((4, 1)))
    np.testing.assert_array_equal(state.done, 1.0)
    np.testing.assert_array_equal(state.info["level"], 3.0)  # carried over, not reset to 0
    assert np.all(np.asarray(state.info["draw"]) != first_draw)  # redrawn by the fresh reset
