"""Domain randomisation drawn per episode and applied to the model each env instance steps.

The draws live in ``State.info["randomization"]`` (drawn by ``CpgEnv.reset``), and ``CpgEnv`` writes them into
the MJX model of every step (``apply``), like the gap env's collision window. So they work with our own
auto-reset (a fresh draw every episode), the gap curriculum and evaluation overrides, where brax's
``randomization_fn`` (a batch of models fixed for the whole run) would replace our reset
(``training/autoreset.py``).

The authors' gap code (DeepTransition ``quadruped_config.py``, ``domain_rand``) draws, per env: the friction of
the robot's shapes U(0.2, 1.5), combined by PhysX with the terrain's 1.0 (PhysX's default combine mode, the
average), and a mass U(-1, 6) kg added to the base (``authors_randomization``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from mujoco import mjx

from cpgrl_jax.validation import Range, as_range

FRICTION_COMBINES: tuple[str, ...] = ("average", "robot")
"""How the drawn robot friction f meets the terrain's: "average" (f + terrain) / 2 (PhysX's default), "robot" f."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class RandomizationConfig:
    """What is drawn per episode (None: not randomised, the MJCF's value).

    Attributes:
      friction_range: (low, high) robot (foot) friction coefficient, uniform.
      terrain_friction: friction coefficient of the terrain that the drawn one is combined with.
      friction_combine: one of FRICTION_COMBINES; the result is the sliding friction of every
        foot-terrain contact pair.
      added_mass_range: (low, high) mass added to the trunk (kg), uniform; the trunk's inertia
        is scaled by the same factor as its mass.
    """

    friction_range: Range | None = None
    terrain_friction: float = 1.0
    friction_combine: str = "average"
    added_mass_range: Range | None = None

    def __post_init__(self):
        if self.friction_range is not None:
            object.__setattr__(self, "friction_range",
                               as_range("friction_range", self.friction_range, low_bound=0.0, high_bound=10.0))
        if self.added_mass_range is not None:
            object.__setattr__(self, "added_mass_range",
                               as_range("added_mass_range", self.added_mass_range, low_bound=-5.0, high_bound=50.0))
        if not 0.0 <= self.terrain_friction <= 10.0:
            raise ValueError(f"terrain_friction must be in [0, 10], got {self.terrain_friction!r}")
        if self.friction_combine not in FRICTION_COMBINES:
            raise ValueError(f"friction_combine must be one of {FRICTION_COMBINES}, got {self.friction_combine!r}")

    @property
    def enabled(self) -> bool:
        """Whether anything is drawn."""
        return self.friction_range is not None or self.added_mass_range is not None


def authors_randomization() -> RandomizationConfig:
    """Friction U(0.2, 1.5) averaged with the terrain's 1.0, added base mass U(-1, 6) kg (the authors' gap code)."""
    return RandomizationConfig(friction_range=(0.2, 1.5), terrain_friction=1.0, friction_combine="average",
                               added_mass_range=(-1.0, 6.0))


def sample(key: jax.Array, cfg: RandomizationConfig) -> dict[str, jax.Array]:
    """One episode's draws: {"friction": () contact friction, "added_mass": () kg}; {} when nothing is randomised."""
    if not cfg.enabled:
        return {}
    k_friction, k_mass = jax.random.split(key)
    out = {}
    if cfg.friction_range is not None:
        f = jax.random.uniform(k_friction, (), minval=cfg.friction_range[0], maxval=cfg.friction_range[1])
        out["friction"] = 0.5 * (f + cfg.terrain_friction) if cfg.friction_combine == "average" else f
    if cfg.added_mass_range is not None:
        out["added_mass"] = jax.random.uniform(k_mass, (), minval=cfg.added_mass_range[0],
                                               maxval=cfg.added_mass_range[1])
    return out


def apply(model: mjx.Model, draws: dict[str, Any], trunk_body: int) -> mjx.Model:
    """``model`` with one episode's draws written in.

    Args:
      model: the MJX model of the step (terrain already placed).
      draws: ``sample``'s dict (a subset of its keys).
      trunk_body: body id of the trunk.

    Returns:
      The model: every contact pair's sliding friction set to ``draws["friction"]``; the trunk's
      mass increased by ``draws["added_mass"]`` and its inertia scaled by the same factor.
    """
    changes = {}
    if "friction" in draws:
        changes["pair_friction"] = model.pair_friction.at[:, 0:2].set(draws["friction"])
    if "added_mass" in draws:
        mass = model.body_mass[trunk_body]
        scale = jnp.maximum(mass + draws["added_mass"], 0.1 * mass) / mass
        changes["body_mass"] = model.body_mass.at[trunk_body].multiply(scale)
        changes["body_inertia"] = model.body_inertia.at[trunk_body].multiply(scale)
    return model.replace(**changes) if changes else model

