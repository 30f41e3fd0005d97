"""Sampling uncertainty of the evaluations' shares (success over episodes, gait shares over windows)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

Z_95 = 1.959963984540054
"""Two-sided 95% quantile of the standard normal."""


def wilson_interval(successes, trials, z: float = Z_95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial share: the p with |successes / trials - p| <= z sqrt(p (1 - p) / trials).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or all successes (0 of 64 gives
    0-5.7% at 95%), which the evaluations' 64-256 episodes per row often are.

    Args:
      successes: count(s) of successes, 0 <= successes <= trials (any shape).
      trials: count(s) of trials, > 0 (broadcast with ``successes``).
      z: normal quantile of the interval (default 95% two-sided).

    Returns:
      (low, high) arrays of the shares' bounds, in [0, 1].

    Raises:
      ValueError: trials not positive, successes outside [0, trials], or z not positive.
    """
    k, n = np.broadcast_arrays(np.asarray(successes, float), np.asarray(trials, float))
    if not np.all(n > 0):
        raise ValueError(f"trials must be positive, got {trials!r}")
    if not np.all((k >= 0) & (k <= n)):
        raise ValueError(f"successes must lie in [0, trials], got {successes!r} of {trials!r}")
    if not z > 0:
        raise ValueError(f"z must be positive, got {z!r}")
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    low = np.where(k == 0, 0.0, np.clip(centre - half, 0.0, 1.0))  # exact at the ends, not off by rounding
    return low, np.where(k == n, 1.0, np.clip(centre + half, 0.0, 1.0))


def resample_weights(key: jax.Array, resamples: int, units: int) -> jax.Array:
    """(resamples, units) float32: how often each unit is drawn in each bootstrap resample of ``units`` units with
    replacement (a statistic over units takes these as weights)."""
    picks = jax.random.randint(key, (resamples, units), 0, units)
    return jax.vmap(lambda p: jnp.bincount(p, length=units))(picks).astype(jnp.float32)


@functools.partial(jax.jit, static_argnames=("resamples", "level"))
def bootstrap_share_interval(hits, totals, key: jax.Array, resamples: int = 1000,
                             level: float = 0.95) -> tuple[jax.Array, jax.Array]:
    """Percentile bootstrap interval of pooled shares sum(hits) / sum(totals), resampling whole units (episodes).

    A gait share pools windows, but the windows of one episode are not independent of each other (a policy that
    leaps at one of its crossings tends to leap at all of them): resampling episodes, not windows, keeps that.

    Args:
      hits: (N, K) per unit, the count of each of K kinds of event.
      totals: (N,) per unit, the count the shares are of (each kind's hits <= totals).
      key: PRNG key of the resamples.
      resamples: number of bootstrap resamples (static).
      level: coverage of the interval (static), in (0, 1).

    Returns:
      (low, high): (K,) percentiles (1 - level) / 2 and (1 + level) / 2 of the resampled shares, leaving out
      resamples with no total; NaN where sum(totals) is 0.

    Raises:
      ValueError: resamples below 1, level outside (0, 1), or hits not (N, K) over totals (N,).
    """
    if resamples < 1 or not 0.0 < level < 1.0:
        raise ValueError(f"resamples must be >= 1 and level in (0, 1), got {resamples!r} and {level!r}")
    if jnp.ndim(hits) != 2 or jnp.ndim(totals) != 1 or jnp.shape(hits)[0] != jnp.shape(totals)[0]:
        raise ValueError(f"hits must be (N, K) and totals (N,), got {jnp.shape(hits)} and {jnp.shape(totals)}")
    hits, totals = jnp.asarray(hits, jnp.float32), jnp.asarray(totals, jnp.float32)
    weights = resample_weights(key, resamples, totals.shape[0])  # (B, N)
    denominator = (weights @ totals)[:, None]
    shares = jnp.where(denominator > 0, (weights @ hits) / jnp.where(denominator > 0, denominator, 1.0), jnp.nan)
    low, high = jnp.nanpercentile(shares, jnp.array([50.0 * (1.0 - level), 50.0 * (1.0 + level)]), axis=0)
    none = jnp.sum(totals) <= 0
    return jnp.where(none, jnp.nan, low), jnp.where(none, jnp.nan, high)
