"""The training auto-reset: persistent info keys, redraws, and the partial (gathered) reset."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State

from cpgrl_jax.training.autoreset import wrap_for_training
from toy_env import PointMass


class Counter(Env):
    """Episodes of fixed length; `level` counts finished episodes, `draw` is redrawn at reset.

    obs = [level, draw]: the first observation of an episode shows the carried level.
    """

    persistent_info_keys = ("level",)

    def reset(self, rng, overrides=None):
        level = jnp.zeros(()) if overrides is None else overrides["level"]
        info = {"level": level, "draw": jax.random.uniform(rng)}
        return State(pipeline_state=None, obs=jnp.stack([level, info["draw"]]), reward=jnp.zeros(()),
                     done=jnp.zeros(()), metrics={}, info=info)

    def step(self, state, action):
        level = state.info["level"] + 1.0
        return state.replace(obs=jnp.stack([level, state.info["draw"]]), info={**state.info, "level": level})

    @property
    def observation_size(self):
        return 2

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
    np.testing.assert_array_equal(state.obs[:, 0], 3.0)  # the fresh reset saw the carried level
    np.testing.assert_array_equal(state.obs[:, 1], state.info["draw"])


def _run_push(capacity, pushed, steps=80, num_envs=8):
    """PointMass envs, those in `pushed` driven off the track (they fall and are reset)."""
    env = wrap_for_training(PointMass(), episode_length=1000, reset_capacity=capacity)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(2), num_envs))
    push = jnp.zeros((num_envs, 2)).at[jnp.asarray(pushed)].set(jnp.array([1.0, -1.0]))
    step = jax.jit(env.step)
    states = []
    for _ in range(steps):
        state = step(state, push)
        states.append(state)
    return states


@pytest.mark.parametrize("pushed", [[3], [1, 6], [0, 2, 5, 7]])
def test_partial_reset_matches_whole_batch_reset(pushed):
    """capacity 2 of 8 envs: 1 or 2 done envs take the gathered path, 4 the whole-batch path."""
    partial, whole = _run_push(0.25, pushed), _run_push(1.0, pushed)
    peak = max(int(np.asarray(s.done).sum()) for s in partial)
    assert (peak > 2) == (len(pushed) == 4)  # the path each case is meant to take
    resets = 0
    for a, b in zip(partial, whole):
        resets += int(np.asarray(a.done).sum())
        for x, y in zip(jax.tree.leaves((a.obs, a.info, a.done, a.reward)), jax.tree.leaves((b.obs, b.info, b.done, b.reward))):
            np.testing.assert_array_equal(x, y)
    assert resets >= len(pushed)  # every pushed env fell at least once
    last = partial[-1]
    untouched = [i for i in range(8) if i not in pushed]
    np.testing.assert_array_equal(np.asarray(last.info["steps"])[untouched], 80)


def test_bad_reset_capacity_raises():
    with pytest.raises(ValueError, match="reset_capacity"):
        wrap_for_training(PointMass(), reset_capacity=0.0)


def test_scatter_reset_equals_masked_merge_and_ignores_padding():
    from cpgrl_jax.training.autoreset import merge_reset, scatter_reset

    n = 6
    def state(v):
        return State(pipeline_state={"q": v * jnp.ones((n, 3))}, obs=v * jnp.ones((n, 2)), reward=jnp.zeros(n),
                     done=jnp.zeros(n), metrics={}, info={"steps": jnp.arange(n) * 1.0, "draw": v * jnp.ones(n),
                                                          "shared": jnp.ones(2)})
    stepped, fresh = state(1.0), state(7.0)
    done = jnp.array([False, True, False, False, True, False])
    want = merge_reset(done, fresh, stepped)
    index = jnp.array([1, 4, n, n])  # two done envs, two padding slots
    fresh_k = jax.tree.map(lambda x: x[jnp.minimum(index, n - 1)] if x.ndim and x.shape[0] == n else x, fresh)
    got = scatter_reset(index, fresh_k, stepped)
    for x, y in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(got.obs[:, 0], [1, 7, 1, 1, 7, 1])
    np.testing.assert_array_equal(got.info["steps"], np.arange(n))  # transition key: stepped value kept
