"""The variant names of ``experiments.transition_ablation``: which setup, switches, ideas, viability level, seed and
policy snapshot a name stands for.

    authors | deeptransition[_without_<switch>[+<switch>...]]          (the published policy, evaluated only)
    without_<switch>[+<switch>...]                                      (the authors' setup, switches turned back)
    with_<idea>[+<idea>...][_without_<switch>[+<switch>...]]            (ideas of ours added)
    ... then [_viability_<level>] [_seed_<n>] [@<samples>]             (sweep level, PPO seed, a kept snapshot)

Switches are ``setups.GAP_SWITCHES``, ideas ``setups.GAP_IDEAS``, levels ``rewards.WEIGHT_LEVELS``.
"""

from __future__ import annotations

from cpgrl_jax import rewards, setups

DEEPTRANSITION = "deeptransition"
"""Variant name of the authors' published policy (evaluated only, in the authors' setup); ``deeptransition_without_
<switch>[+<switch>...]`` evaluates it with those of the setup's env choices turned back to ours (which part of the
setup does their policy need?)."""

WITHOUT = "without_"
WITH = "with_"
"""Variant-name prefix of the authors' setup with ideas of ours added: ``with_<idea>[+<idea>...]``
(``setups.GAP_IDEAS``, ``train_gap --with``)."""

ENV_SWITCHES = ("contacts", "passive_joints", "randomization", "ik_links", "reset_phases", "episode")
"""Switches of the authors' setup that leave the published policy's observation and action as it expects them."""

VIABILITY = "_viability_"
"""Variant-name suffix of the viability sweep: ``<variant>_viability_<level>`` trains it with the progress weight at
that Table 4 share of the setup's (``train_gap --viability``)."""


AT = "@"
"""Variant-name suffix, after any other: ``<variant>@<samples>`` is the policy snapshot its run kept at that step
(``--snapshot_samples``), scored with ``--evaluate``."""

def split_step(name: str) -> tuple[str, int | None]:
    """(variant without the ``@<samples>`` suffix, the snapshot's step or None) of a variant name.

    Raises:
      ValueError: a step that is not a non-negative integer.
    """
    base, sep, step = name.rpartition(AT)
    if not sep:
        return name, None
    if not step.isdigit():
        raise ValueError(f"variant {name!r}: after {AT} comes the sample count of a policy snapshot, got {step!r}")
    return base, int(step)


SEED = "_seed_"
"""Variant-name suffix, after any other: ``<variant>_seed_<n>`` trains it with PPO seed n (default ``--seed``), in its
own run directory, so that seeds of one variant train side by side."""


def split_seed(name: str) -> tuple[str, str | None]:
    """(variant without the suffix and any ``@<samples>``, its seed or None) of a variant name.

    Raises:
      ValueError: a seed that is not a non-negative integer (or a bad ``@<samples>`` suffix).
    """
    name = split_step(name)[0]
    base, sep, seed = name.rpartition(SEED)
    if not sep:
        return name, None
    if not seed.isdigit():
        raise ValueError(f"variant {name!r}: the seed must be a non-negative integer, got {seed!r}")
    return base, seed


def split_viability(name: str) -> tuple[str, str]:
    """(variant without the suffix and any seed suffix, viability level) of a variant name; the level is "high"
    (the setup's own weight) without a ``_viability_<level>`` suffix.

    Raises:
      ValueError: an unknown level or a bad seed.
    """
    name = split_seed(name)[0]
    base, sep, level = name.rpartition(VIABILITY)
    if not sep:
        return name, rewards.DEFAULT_LEVELS["viability"]
    if level not in rewards.WEIGHT_LEVELS:
        raise ValueError(f"variant {name!r}: viability level must be one of {rewards.WEIGHT_LEVELS}, got {level!r}")
    return base, level


def split_ideas(name: str) -> tuple[str, str]:
    """(``with_<idea>[+<idea>...]`` part, the rest: "" or ``without_<switch>[+<switch>...]``) of a variant name
    without its viability suffix; ("", name) for a variant that adds no idea. ``with_smooth_actions_without_reward``
    is the setup with ``smooth_actions`` added and the ``reward`` switch turned back to ours: the ablation of a setup
    that needs an idea of ours."""
    if not name.startswith(WITH):
        return "", name
    ideas, sep, switches = name.partition("_" + WITHOUT)
    return ideas, (WITHOUT + switches) if sep else ""


def variant_ideas(name: str) -> list[str]:
    """The ideas of ours a ``with_<idea>[+<idea>...][_without_<switch>...][_viability_<level>]`` variant adds to the
    authors' setup ([] for any other variant).

    Raises:
      ValueError: an unknown idea or viability level.
    """
    name = split_ideas(split_viability(name)[0])[0]
    if not name:
        return []
    ideas = name[len(WITH):].split("+")
    for idea in ideas:
        if idea not in setups.GAP_IDEAS:
            raise ValueError(f"unknown idea {idea!r} in variant {name!r}; ideas: {sorted(setups.GAP_IDEAS)}")
    return ideas


def variant_switches(name: str) -> list[str]:
    """The switches turned back to ours of a variant ("authors", "without_<switch>[+<switch>...]",
    "with_<idea>[+<idea>...]_without_<switch>[+<switch>...]", each with an optional ``_viability_<level>`` suffix, or
    the published policy's "deeptransition[_without_<switch>...]").

    Raises:
      ValueError: an unknown variant or switch name, or a switch the published policy cannot run without.
    """
    if is_published(name) and (split_seed(name)[1] is not None or split_step(name)[1] is not None):
        raise ValueError(f"the published policy ({DEEPTRANSITION}) is only evaluated: it has no seed or snapshots")
    name, level = split_viability(name)
    if is_published(name) and level != rewards.DEFAULT_LEVELS["viability"]:
        raise ValueError(f"the published policy ({DEEPTRANSITION}) is only evaluated: it has no viability level")
    if variant_ideas(name):
        name = split_ideas(name)[1]
        if not name:
            return []
    if name in ("authors", DEEPTRANSITION):
        return []
    if name.startswith(DEEPTRANSITION + "_"):
        switches = variant_switches(name[len(DEEPTRANSITION) + 1:])
        wrong = sorted(set(switches) - set(ENV_SWITCHES))
        if wrong:
            raise ValueError(f"variant {name!r}: the published policy needs the setup's {wrong}; it runs without "
                             f"{ENV_SWITCHES} only")
        return switches
    if not name.startswith(WITHOUT):
        raise ValueError(f"unknown variant {name!r}: use authors, {DEEPTRANSITION}, without_<switch> with a switch "
                         f"of {sorted(setups.GAP_SWITCHES)} or with_<idea> with an idea of {sorted(setups.GAP_IDEAS)}")
    switches = name[len(WITHOUT):].split("+")
    for s in switches:
        if s not in setups.GAP_SWITCHES:
            raise ValueError(f"unknown switch {s!r} in variant {name!r}; switches: {sorted(setups.GAP_SWITCHES)}")
    return switches


def is_published(variant: str) -> bool:
    """Whether the variant runs the authors' published policy (no training)."""
    return split_step(variant)[0].split("_")[0] == DEEPTRANSITION
