"""Trained policies shipped with the package: ``load("a1_gap_heightmap") -> (policy, env)``.

Each entry is a copy of a policy committed under ``results/`` (the best of its kind there), stored as
package data in ``cpgrl_jax/pretrained/policies/<name>.orbax/`` in the checkpoint format that
``cpgrl_jax.training.load_policy`` reads, with the env config it was trained with in its metadata.
``load`` rebuilds that env (``cpgrl_jax.envs.from_checkpoint``, which checks that the policy fits it)
and returns the policy's mode as an ``(obs, key) -> action`` function::

    from cpgrl_jax import pretrained
    policy, env = pretrained.load("go1_trot")
    state = env.reset(jax.random.PRNGKey(0), {"command": 0.8})
    state = env.step(state, policy(state.obs, jax.random.PRNGKey(1)))

Every script that takes ``--policy PATH`` also takes one of these names (``resolve``).
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import Any

POLICY_DIR = pathlib.Path(__file__).resolve().parent / "policies"
"""Where the shipped checkpoints lie (package data)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class PretrainedPolicy:
    """One shipped policy and where its numbers come from.

    Attributes:
      name: registry name (the folder under ``policies/``).
      task: env name it was trained on ("flat" or "gap", ``cpgrl_jax.envs.ENV_NAMES``).
      robot: "go1" or "a1".
      description: what it does, in a few words.
      samples: environment steps it was trained on, all training phases together; None where not published.
      score: what it was measured at, with the measurement.
      source: the ``results/`` folder it was copied from (its README has the commands and the full tables).
    """

    name: str
    task: str
    robot: str
    description: str
    samples: int | None
    score: str
    source: str

    @property
    def path(self) -> pathlib.Path:
        """The checkpoint directory in the installed package (``<name>.orbax``: not an importable name, so
        setuptools ships it as data)."""
        return POLICY_DIR / f"{self.name}.orbax"


_ENTRIES = (
    PretrainedPolicy(
        name="go1_trot", task="flat", robot="go1",
        description="flat ground, trot coupling (strength 5), commands 0.3-1.0 m/s",
        samples=40_108_032,
        score="trots at 0.3-1.0 m/s, lateral DCM offset 0.017-0.028 m (flat_gait_transition, 2-core CPU); "
              "no training-evaluation episode fell",
        source="results/flat_go1_c5_h200/trot/policy"),
    PretrainedPolicy(
        name="go1_walk", task="flat", robot="go1",
        description="flat ground, walk coupling (strength 5), commands 0.3-1.0 m/s",
        samples=40_108_032,
        score="walks at 0.3-0.5 m/s (\"other\" above), lateral DCM offset 0.048-0.087 m (flat_gait_transition, "
              "2-core CPU); no training-evaluation episode fell",
        source="results/flat_go1_c5_h200/walk/policy"),
    PretrainedPolicy(
        name="a1_trot", task="flat", robot="a1",
        description="flat ground, trot coupling (strength 5), commands 0.3-1.0 m/s; trained on a 2-core CPU (64 envs)",
        samples=8_002_560,
        score="mean speed 0.32 / 0.50 / 0.69 / 0.89 / 1.00 m/s at commands 0.3 / 0.5 / 0.7 / 0.9 / 1.0, no falls in 16 "
              "episodes per speed, footfalls trot at 0.7-1.0 m/s (\"other\" below: FR / HL / HR 0.66 / 0.59 / 0.93 "
              "cycles after FL at 0.3), CoT 0.64-0.50 (flat_gait_transition, 2-core CPU)",
        source="results/flat_a1_cpu_trot_c5/policy"),
    PretrainedPolicy(
        name="a1_gap_heightmap", task="gap", robot="a1",
        description="consecutive gaps 0.10-0.35 m, 60-point height map, viability high",
        samples=255_098_880,
        score="crossed all 8 gaps in 84.0 / 98.0 / 99.6 / 99.6% of 256 courses at 0.10 / 0.15 / 0.25 / 0.30 m "
              "(gap_study, H100; 88.3 / 98.0 / 100 / 96.5% on the 2-core CPU)",
        source="results/gap_a1_heightmap_ft_h100/policy_72M"),
    PretrainedPolicy(
        name="a1_gap_features", task="gap", robot="a1",
        description="consecutive gaps 0.10-0.35 m, explicit gap features, viability high",
        samples=159_645_696,
        score="crossed all 8 gaps in 99.2 / 99.2 / 99.2 / 97.7% of 256 courses at 0.10 / 0.15 / 0.25 / 0.30 m "
              "(gap_study, H100; 98.8 / 99.6 / 99.6 / 97.3% on the 2-core CPU)",
        source="results/gap_a1_features_ft_h100/policy_25M"),
    PretrainedPolicy(
        name="go1_gap_heightmap", task="gap", robot="go1",
        description="consecutive gaps 0.10-0.35 m, 60-point height map, viability high (seed 1)",
        samples=125_632_512,
        score="crossed all 8 gaps in 100 / 100 / 96.9 / 85.9% of 256 courses at 0.10 / 0.15 / 0.25 / 0.30 m "
              "(gap_study, H100; 99.2 / 100 / 96.5 / 90.6% on the 2-core CPU)",
        source="results/gap_go1_heightmap_ft_h100/seed1/full_range/policy"),
    PretrainedPolicy(
        name="deeptransition_a1", task="gap", robot="a1",
        description="the study authors' published gap policy (MiladShafiee/DeepTransition, MIT) in their setup "
                    "(setups.authors_gap_config: their 128 observations, course and CPG ranges); leaps (all four feet "
                    "airborne) before the gaps; value network untrained (their critic is not published); samples from "
                    "their training log (3000 updates of 48,576, setups.authors_training_log)",
        samples=145_728_000,
        score="crossed all 12 gaps of their course in 99.2 / 100% of 256 episodes at 1.0 / 1.243 m/s, flight before "
              "83-85% of the crossings (transition_ablation, NVIDIA H200)",
        source="results/deeptransition_policy/policy"),
    PretrainedPolicy(
        name="a1_gap_authors", task="gap", robot="a1",
        description="ours, trained in the authors' setup (train_gap --setup authors) at their run's size: 3000 PPO "
                    "updates of 2048 envs x 24 steps; leaps (all four feet airborne) before the gaps, as theirs does",
        samples=147_603_456,
        score="crossed all 12 gaps of their course in 100 / 100% of 256 episodes at 1.0 / 1.3 m/s, flight before "
              "75-81% of the crossings and 0-0.1% away (transition_ablation, 2-core CPU); trained on an NVIDIA H200",
        source="results/transition_ablation/authors_2048_3000/train_authors/policy"),
    PretrainedPolicy(
        name="a1_gap_smooth", task="gap", robot="a1",
        description="ours, the authors' setup plus penalties on bang-bang CPG inputs (train_gap --setup authors "
                    "--with smooth_actions), 3000 PPO updates of 2048 envs x 24 steps; its oscillators trot away "
                    "from the gaps and all four feet leave the ground at every crossing; fails on random courses",
        samples=147_603_456,
        score="crossed all 12 gaps of their course in 100 / 100% of 256 episodes at 1.0 / 1.3 m/s, oscillators in "
              "trot phases in 91.3 / 92.7% of the windows away, flight at 100 / 99.6% of the crossings and 0 / 0.1% "
              "away, 5.3-5.7% of the steps saturated (transition_ablation, 2-core CPU); 0% on random 0.25-0.30 m "
              "courses (64 episodes); trained on an NVIDIA H100 then H200",
        source="results/transition_ablation/single_ideas_3000/train_with_smooth_actions/policy"),
)

POLICIES: dict[str, PretrainedPolicy] = {p.name: p for p in _ENTRIES}
"""Name -> shipped policy, in the README table's order."""


def info(name: str) -> PretrainedPolicy:
    """The registry entry of ``name``.

    Raises:
      ValueError: unknown name (the message lists the known ones).
    """
    try:
        return POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown pretrained policy {name!r}; choose one of {sorted(POLICIES)} "
                         "or give a policy directory") from None


def resolve(name_or_path: str | os.PathLike) -> pathlib.Path:
    """The checkpoint directory of a shipped policy's name, or ``name_or_path`` itself as a path.

    A string that names an existing path is that path (a local ``runs/.../policy`` wins over a name);
    otherwise a registry name gives its package-data folder. Anything else comes back as a Path, and
    loading it raises FileNotFoundError naming it.
    """
    path = pathlib.Path(name_or_path)
    if path.exists() or str(name_or_path) not in POLICIES:
        return path
    return POLICIES[str(name_or_path)].path


def load(name: str, deterministic: bool = True, **env_overrides: Any):
    """Loads a shipped policy and the env it was trained in.

    Args:
      name: a key of ``POLICIES`` (or a checkpoint directory, as ``resolve`` reads it).
      deterministic: True: the mode of the action distribution; False: samples.
      **env_overrides: config fields to change in the rebuilt env (``cpgrl_jax.envs.make``'s
        overrides), e.g. ``curriculum={"enabled": False}`` or ``obs_noise=0.0``. Gap envs come with
        the curriculum off (every course from the whole width range) unless an override says otherwise.

    Returns:
      (policy, env): ``policy(obs, key) -> action`` (a ``jax.tree_util.Partial``, see
      ``training.policy.load_policy``) and the brax env (``FlatEnv`` or ``GapEnv``).

    Raises:
      ValueError: unknown name, or a policy that does not fit its env (``training.policy.check_fits``).
      FileNotFoundError: the checkpoint is missing (a broken install).
    """
    from cpgrl_jax import envs  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training.policy import load_policy  # pylint: disable=import-outside-toplevel

    path = resolve(name)
    if not path.exists():
        info(str(name))  # raises for an unknown name
    policy, metadata = load_policy(path, deterministic=deterministic)
    if metadata.env_name == "gap":
        env_overrides.setdefault("curriculum", {"enabled": False})
    return policy, envs.from_checkpoint(path, metadata=metadata, **env_overrides)


__all__ = ["POLICIES", "POLICY_DIR", "PretrainedPolicy", "info", "load", "resolve"]
