"""Compatibility shims between brax 0.14.2 and jax >= 0.10.

brax 0.14.2 (`ppo/train.py`, `sac/train.py`, `apg/train.py` and
`brax.training.pmap.bcast_local_devices`) calls `jax.device_put_replicated`,
which jax removed in 0.10; training then fails with an `AttributeError`.
`install()` provides a replacement. The other helpers of `brax.training.pmap`
(`synchronize_hosts`, `assert_is_replicated`, `is_replicated`) only use
`jax.pmap`, `jax.lax.psum/pmin/pmax` and `jax.device_get`, which still exist, so
they work once `install()` has run (`bcast_local_devices` goes through the
replacement); `check_brax_pmap()` exercises all of them.

Since jax 0.10, `jax.pmap` is `jax.jit(shard_map(...))` over a 1-D mesh of the
first `n` devices with axis name equal to the pmap axis name, and its outputs are
`NamedSharding(mesh, PartitionSpec(axis))`. brax's pmap axis name is `'i'`. The
replacement places its stacked copies with exactly that sharding, so the first
call of the pmapped training epoch (fed by `device_put_replicated`) and the later
ones (fed by its own outputs) hit the same compiled executable. With any other
placement the training step compiles twice.

brax's `acting.Evaluator` makes its first (donated) eval state with a plain
`jax.jit(reset)`, so it lives on one device without a mesh, while every later
one is the evaluator's own output, placed on the parameters' mesh: the eval
unroll compiled twice (about 37 s more on an H100 per process, NOTES.md).
`install()` swaps in `PlacedEvaluator`, which moves that first state onto the
parameters' sharding before the first evaluation, so it compiles once.

Multi-host: the mesh is built over the *local* devices handed in (brax passes
`jax.local_devices()[:n]`), which is the host-local sharding that `jax.pmap`
expects from each process and rewraps into its global mesh without a copy
(read from jax's pmap source; not tested on several hosts).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from brax.training import acting
from jax.sharding import Mesh, NamedSharding, PartitionSpec

PMAP_AXIS_NAME = "i"
"""Axis name that brax uses for `jax.pmap` (`_PMAP_AXIS_NAME` in ppo/train.py)."""


def replicated_sharding(devices: Sequence[jax.Device]) -> NamedSharding:
    """Returns the sharding `jax.pmap` gives outputs mapped over `devices`.

    Args:
      devices: the devices of the leading (mapped) axis, in order.

    Returns:
      `NamedSharding` of a 1-D mesh over `devices` (axis 'i'), split on axis 0.
    """
    mesh = Mesh(np.asarray(devices, dtype=object), (PMAP_AXIS_NAME,))
    return NamedSharding(mesh, PartitionSpec(PMAP_AXIS_NAME))


@functools.lru_cache(maxsize=None)
def _replicator(devices: tuple[jax.Device, ...]) -> Any:
    """A jitted pytree -> stacked-copies function for `devices` (cached)."""
    n = len(devices)

    def copies(leaf):
        leaf = jnp.asarray(leaf)
        leaf = leaf.astype(leaf.dtype)  # strong type, as brax's _strip_weak_type
        return jnp.broadcast_to(leaf[None], (n,) + leaf.shape)

    def stack(tree):
        return jax.tree_util.tree_map(copies, tree)

    return jax.jit(stack, out_shardings=replicated_sharding(devices))


def device_put_replicated(x: Any, devices: Sequence[jax.Device]) -> Any:
    """Stacks one copy of every leaf of `x` per device along a new axis 0.

    Drop-in for the removed `jax.device_put_replicated`. The copies are made by a
    jitted broadcast whose output sharding is the pmap one, and weak types are
    stripped, so the arrays and their per-device shards (which brax's `_unpmap`
    hands to the evaluator) are typed exactly like `jax.pmap` outputs: the
    pmapped training epoch compiles once, and the evaluator sees the same
    parameter types at every call (`PlacedEvaluator` does the same for the
    evaluator's env state).

    Args:
      x: a pytree of arrays or scalars, each of shape `s`.
      devices: a non-empty sequence of local devices, length `n`.

    Returns:
      The same pytree with leaves of shape `(n, *s)`, copy `k` on `devices[k]`,
      sharded like `jax.pmap` outputs (see `replicated_sharding`).

    Raises:
      ValueError: if `devices` is empty.
    """
    devices = tuple(devices)
    if not devices:
        raise ValueError("device_put_replicated needs at least one device; got an "
                         "empty device list.")
    return _replicator(devices)(x)


class PlacedEvaluator(acting.Evaluator):
    """brax's `Evaluator`, with its first eval state placed like the later ones.

    The eval unroll's output (the next call's donated state) takes the sharding
    of the policy parameters; the first state, from a plain jitted reset, has
    none. When the parameters are fully replicated (one device, or copies on
    every device of their mesh), the first state is put on their sharding before
    the first evaluation, so every evaluation hits one compiled unroll.
    """

    _placed = False

    def run_evaluation(self, policy_params, training_metrics, aggregate_episodes=True):
        if not self._placed:
            self._placed = True
            leaf = jax.tree_util.tree_leaves(policy_params)[0]
            sharding = getattr(leaf, "sharding", None)
            if sharding is not None and sharding.is_fully_replicated:
                self._eval_state_to_donate = jax.device_put(self._eval_state_to_donate, sharding)
        return super().run_evaluation(policy_params, training_metrics, aggregate_episodes)


def install() -> bool:
    """Provides `jax.device_put_replicated` when this jax lacks it; one-compile evals.

    Also makes brax's trainers build `PlacedEvaluator`s (`acting.Evaluator`,
    which `ppo.train` looks up at call time). Idempotent; leaves
    `jax.device_put_replicated` alone on a jax that still has it.

    Returns:
      True if the replacement was installed by this call or an earlier one.
    """
    acting.Evaluator = PlacedEvaluator
    if getattr(jax, "device_put_replicated", None) is None:
        jax.device_put_replicated = device_put_replicated
    return jax.device_put_replicated is device_put_replicated


def check_brax_pmap(local_devices_to_use: int | None = None) -> None:
    """Runs every helper of `brax.training.pmap` once (after `install()`).

    Args:
      local_devices_to_use: devices to broadcast over; all local ones if None.

    Raises:
      RuntimeError: if a helper fails or returns a wrongly placed value.
    """
    from brax.training import pmap  # pylint: disable=import-outside-toplevel

    install()
    n = local_devices_to_use or jax.local_device_count()
    value = {"a": jnp.arange(3.0), "b": jnp.float32(2.0)}
    try:
        out = pmap.bcast_local_devices(value, n)
        pmap.assert_is_replicated(out)
        pmap.synchronize_hosts()
    except (AttributeError, AssertionError, TypeError) as err:
        raise RuntimeError(f"brax.training.pmap does not work with jax "
                           f"{jax.__version__}: {err!r}") from err
    if out["a"].shape != (n, 3) or out["a"].sharding != replicated_sharding(
        jax.local_devices()[:n]):
        raise RuntimeError(
            f'bcast_local_devices placed {out["a"].shape} with {out["a"].sharding}'
            f"; expected ({n}, 3) with the pmap output sharding.")
