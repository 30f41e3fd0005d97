"""Smoothness of the CPG inputs a policy chooses: saturation and step-to-step jumps of its actions.

A policy drives the CPG through actions in [-1, 1] per component (``cpg.pattern.split_action``: mu, omega and
x_off per leg). Two numbers say how smooth that drive is: the share of steps at which a component sits at its
bound (|a| >= ``saturation``: bang-bang control) and the mean absolute change between consecutive steps.
Both are taken over live steps only (a change needs both steps live), after clipping the actions to
[-1, 1] as the env does (``pattern.clip_action``), so a Gaussian policy's raw samples are measured as applied.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax.numpy as jnp

from cpgrl_jax.cpg.pattern import clip_action


@dataclasses.dataclass(frozen=True, kw_only=True)
class SmoothnessConfig:
    """Threshold of :func:`action_smoothness`.

    Attributes:
      saturation: an action component counts as saturated at a step when its |a| (after clipping) is at least
        this, in (0, 1].
    """

    saturation: float = 0.99

    def __post_init__(self):
        if not 0.0 < self.saturation <= 1.0:
            raise ValueError(f"saturation must be in (0, 1] (a fraction of the action bound), got {self.saturation}")


class ActionSmoothness(NamedTuple):
    """Saturation and step-to-step change of actions (a pytree); NaN where no step (pair of steps) counts.

    Attributes:
      saturated: (A,) share of the live steps with |a| >= ``saturation``, per action component.
      jump: (A,) mean |a_t - a_{t-1}| over the pairs of consecutive live steps, per component.
      saturated_all: () the same share over every component and live step.
      jump_all: () mean |a_t - a_{t-1}| over every component and pair of live steps.
    """

    saturated: jnp.ndarray
    jump: jnp.ndarray
    saturated_all: jnp.ndarray
    jump_all: jnp.ndarray


def _masked_mean(x: jnp.ndarray, mask: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Mean over all axes but the last of ``x`` (..., A) where ``mask`` (...) holds, per component and overall."""
    weight = jnp.broadcast_to(mask[..., None], x.shape).astype(jnp.float32)
    count = jnp.sum(weight.reshape(-1, x.shape[-1]), axis=0)
    total = jnp.sum((x * weight).reshape(-1, x.shape[-1]), axis=0)
    per = jnp.where(count > 0, total / jnp.maximum(count, 1.0), jnp.nan)
    overall = jnp.where(jnp.sum(count) > 0, jnp.sum(total) / jnp.maximum(jnp.sum(count), 1.0), jnp.nan)
    return per, overall


def action_smoothness(actions, live, cfg: SmoothnessConfig = SmoothnessConfig()) -> ActionSmoothness:
    """Saturation share and mean step-to-step change of time-major actions, pooled over the live steps.

    Args:
      actions: (T, ..., A) policy actions (any real numbers; clipped to [-1, 1] here), time first, then any
        batch axes (episodes), the action components last.
      live: (T, ...) bool, the steps that count (e.g. a rollout's live mask: before the episode ended).
      cfg: saturation threshold.

    Returns:
      ActionSmoothness: per component (A,) and overall (), pooled over time and the batch axes.
    """
    actions, live = jnp.asarray(actions, jnp.float32), jnp.asarray(live, bool)
    if actions.ndim < 2 or live.shape != actions.shape[:-1]:
        raise ValueError(f"actions must be (T, ..., A) and live (T, ...) of the same leading shape, got "
                         f"{actions.shape} and {live.shape}")
    a = clip_action(actions)
    saturated, saturated_all = _masked_mean((jnp.abs(a) >= cfg.saturation).astype(jnp.float32), live)
    jump, jump_all = _masked_mean(jnp.abs(jnp.diff(a, axis=0)), live[1:] & live[:-1])
    return ActionSmoothness(saturated=saturated, jump=jump, saturated_all=saturated_all, jump_all=jump_all)
