"""Training auto-reset that redraws every episode and resets only the envs that are done.

brax's `AutoResetWrapper` copies the state of the first reset back into a done env, so
per-episode draws (commands, CPG initial states, terrain) are never redrawn.
`RedrawAutoResetWrapper` calls the env's own `reset` with a fresh key per episode instead.

Cost. In a batch of thousands of envs some env ends nearly every policy step, and a reset of
the whole batch (an `mjx.forward` and an observation per env) then runs every step. So the done
envs are gathered (up to `reset_capacity` of the batch), only they are reset, and their fresh
states are scattered back; a step with more done envs than that (e.g. all episodes hitting the
time limit together) resets the whole batch, and a step with none resets nothing. On the 2-core
CPU the gain is within the noise (`benchmarks/NOTES.md` 12, `python -m benchmarks.autoreset`);
the GPU effect is not measured yet.

Persistent info. Keys that the env lists in `persistent_info_keys` (a curriculum level, the
course drawn in the terminal step) carry over from the terminal step into the next episode; an
env that lists any must accept them as `reset(rng, overrides)`, so that the first observation of
the new episode is computed from them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from brax import envs as brax_envs
from brax.envs.base import Env, State, Wrapper

RESET_RNG_KEY = "autoreset_rng"
"""`state.info` key (added by `wrap_for_training`) with one PRNG key per env,
shape (num_envs, 2); hidden from the env's own reset/step."""

TRANSITION_INFO_KEYS = ("steps", "truncation", "episode_done",
                        "episode_metrics", "time_out")
"""`state.info` keys that describe the step just taken and therefore keep the
stepped value when an env is reset (brax's bookkeeping and 'time_out'). Every
other info key is per-episode state, replaced by the fresh reset's value."""

DEFAULT_RESET_CAPACITY = 0.125
"""Fraction of the batch reset by the gathered (partial) path in one step."""

_RNG_SALT = 0x5EED


def _batched(leaf: jax.Array, num_envs: int) -> bool:
    return leaf.ndim > 0 and leaf.shape[0] == num_envs


def _apply_reset(fresh: State, stepped: State, keep: tuple[str, ...],
                 merge: Callable[[jax.Array, jax.Array], jax.Array]) -> State:
    """`stepped` with obs, pipeline_state and per-episode info merged leaf-wise from `fresh`."""
    def tree(name, new, old):
        try:
            return jax.tree.map(merge, new, old)
        except ValueError as err:
            raise ValueError(f"env.reset and env.step return different structures for "
                             f"{name}; they must match to auto-reset: {err}") from err

    info = dict(stepped.info)
    for key in stepped.info:
        if key in fresh.info and key not in TRANSITION_INFO_KEYS and key not in keep:
            info[key] = tree(f"info[{key!r}]", fresh.info[key], stepped.info[key])
    return stepped.replace(obs=tree("obs", fresh.obs, stepped.obs),
                           pipeline_state=tree("pipeline_state", fresh.pipeline_state, stepped.pipeline_state),
                           info=info)


def merge_reset(done: jax.Array, fresh: State, stepped: State, keep: tuple[str, ...] = ()) -> State:
    """`stepped` with the reset fields of `fresh` (a reset of the whole batch) where `done`.

    Args:
      done: (n,) bool.
      fresh, stepped: batched states of n envs.
      keep: info keys that keep the stepped value (persistent keys).
    """
    n = done.shape[0]

    def pick(new, old):
        if not _batched(old, n):
            return old
        mask = jnp.reshape(done, done.shape + (1,) * (old.ndim - 1))
        return jnp.where(mask, new, old).astype(old.dtype)

    return _apply_reset(fresh, stepped, keep, pick)


def scatter_reset(index: jax.Array, fresh: State, stepped: State, keep: tuple[str, ...] = ()) -> State:
    """`stepped` with env `index[k]` replaced by env k of `fresh` (a reset of len(index) envs).

    Args:
      index: (k,) int env indices; entries >= n (padding) are ignored.
      fresh: batched state of k envs; stepped: of n envs.
      keep: info keys that keep the stepped value (persistent keys).
    """
    n = stepped.done.shape[0]

    def put(new, old):
        if not _batched(old, n):
            return old
        return old.at[index].set(new.astype(old.dtype), mode="drop")

    return _apply_reset(fresh, stepped, keep, put)


class RedrawAutoResetWrapper(Wrapper):
    """Resets done envs by calling `env.reset` with a fresh key per episode.

    A done env gets the obs, pipeline_state and per-episode info of a new `reset(key)`, while
    reward, done, metrics and the `TRANSITION_INFO_KEYS` stay those of the terminal step,
    exactly as brax's wrapper leaves them (so brax's episode metrics, truncation and evaluator
    work unchanged). See the module docstring for the partial reset and persistent keys.

    Wraps a batched env (brax's Episode + Vmap wrappers); `reset` takes keys of shape
    (num_envs, 2).
    """

    def __init__(self, env: Wrapper, reset_capacity: float = DEFAULT_RESET_CAPACITY):
        super().__init__(env)
        if not 0.0 < reset_capacity <= 1.0:
            raise ValueError(f"reset_capacity must be in (0, 1], got {reset_capacity}")
        self.reset_capacity = reset_capacity
        self._keep = tuple(getattr(env, "persistent_info_keys", ()))  # brax Wrapper delegates attributes
        inner = getattr(env, "env", None)
        # The env's own vmapped reset can take the persistent keys; brax's (domain-randomised)
        # vmap wrappers cannot, and a domain-randomised one also fixes the batch size.
        self._own_reset = type(inner) is brax_envs.training.VmapWrapper and inner.batch_size is None
        self._env_reset = inner.env.reset if self._own_reset else None  # the unbatched env's reset

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        salt = jax.vmap(jax.random.fold_in, in_axes=(0, None))(rng, _RNG_SALT)
        return state.replace(info={**state.info, RESET_RNG_KEY: salt})

    def _fresh(self, keys: jax.Array, stepped: State, index: jax.Array | None) -> State:
        """Reset states for `keys` (one per env of `index`, or of the whole batch)."""
        if not self._own_reset:
            return self.env.reset(keys)
        if not self._keep:
            return jax.vmap(self._env_reset)(keys)
        carried = {k: stepped.info[k] for k in self._keep}
        if index is not None:
            carried = jax.tree.map(lambda x: x[index], carried)
        return jax.vmap(self._env_reset)(keys, carried)

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        rng = info.pop(RESET_RNG_KEY)
        if "steps" in info:
            info["steps"] = jnp.where(state.done, jnp.zeros_like(info["steps"]),
                                      info["steps"])
        state = state.replace(done=jnp.zeros_like(state.done), info=info)
        stepped = self.env.step(state, action)
        keys = jax.vmap(jax.random.split)(rng)
        done = stepped.done.astype(bool)
        n = done.shape[0]
        capacity = max(1, math.ceil(self.reset_capacity * n)) if self._own_reset else n

        def reset_all():
            return merge_reset(done, self._fresh(keys[:, 1], stepped, None), stepped, self._keep)

        def reset_some():
            index = jnp.nonzero(done, size=capacity, fill_value=n)[0]
            safe = jnp.minimum(index, n - 1)
            return scatter_reset(index, self._fresh(keys[safe, 1], stepped, safe), stepped, self._keep)

        branches = [lambda: stepped, reset_all] if capacity >= n else [lambda: stepped, reset_some, reset_all]
        count = jnp.sum(done)
        branch = jnp.where(count == 0, 0, jnp.where(count <= capacity, 1, len(branches) - 1))
        out = jax.lax.switch(branch, branches)
        return out.replace(info={**out.info, RESET_RNG_KEY: keys[:, 0]})


def wrap_for_training(env: Env, episode_length: int = 1000,
                      action_repeat: int = 1,
                      randomization_fn: Callable[..., Any] | None = None,
                      reset_capacity: float = DEFAULT_RESET_CAPACITY) -> Wrapper:
    """brax's `envs.training.wrap` with `RedrawAutoResetWrapper` outermost.

    Pass as `wrap_env_fn` to brax's `ppo.train` (which `cpgrl_jax.training.train` does).

    Args:
      env: unbatched brax env.
      episode_length: policy steps before truncation.
      action_repeat: env steps per action.
      randomization_fn: brax domain-randomisation function (already vmapped by
        brax over the envs), or None.
      reset_capacity: fraction of the batch that one step resets by the gathered path.

    Returns:
      The batched, episodic, auto-resetting env.
    """
    wrapped = brax_envs.training.wrap(
        env, episode_length=episode_length, action_repeat=action_repeat,
        randomization_fn=randomization_fn)
    if not isinstance(wrapped, brax_envs.training.AutoResetWrapper):
        raise TypeError(f"brax.envs.training.wrap returned {type(wrapped)}; "
                        "expected an AutoResetWrapper outermost")
    return RedrawAutoResetWrapper(wrapped.env, reset_capacity)
