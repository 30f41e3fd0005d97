"""Sampling uncertainty of the evaluations' shares (success over episodes, gait shares over windows)."""

from __future__ import annotations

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
