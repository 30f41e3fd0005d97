"""Named setups: the authors' training choices, each one switch, and all of them at once.

``"ours"`` is every config's default. ``"authors"`` is what the study's authors ran for the gap task
(MiladShafiee/DeepTransition: ``legged_gym/envs/base/{quadruped.py, quadruped_config.py, CPG.py}``,
``utils/terrain.py``, ``rsl_rl/modules/actor_critic.py``; read there, the code being the authority):
``authors_gap_config`` and the PPO preset ``"authors"``. ``GAP_SWITCHES`` names each of its choices with the function
that turns that one choice back to our default, so an ablation is one flag (``revert``):

================  =====================================================  =============================================
switch            authors                                                ours (the default)
================  =====================================================  =============================================
action_noise      Gaussian of fixed std 1 on the raw action, x 0.25      learned std ("normal"), no scaling
                  before the clip ("fixed_normal", ``action_scale``)
cpg_ranges        mu in [1, 16], r -> sqrt(mu) in [1, 4]; stride         mu in [1, 2], stride 0.18 m (r - 1); the
                  0.01 m (r - 1) (<= 0.03 m), r clipped; h 0.30 m        robot's h
ik_links          IK and foot y with 0.0838 / 0.213 / 0.213 m            the robot's links (A1 0.085 / 0.2 / 0.2 m)
reset_phases      uncoupled oscillators reset to a trot                  uniformly random phases
reward            their scales x dt (``rewards.authors_gap_reward_       r2 at Table 4 high / low / low, clipped at 0
                  weights``), not clipped
observation       their 128 values (``observations.AUTHORS_LAYOUT``)     ours (``envs.gap`` docstring)
course            their fixed course repeated (``terrain.gaps.           random courses, width curriculum
                  authors_course``), no curriculum
randomization     friction U(0.2, 1.5) averaged with 1.0, base mass      none
                  +U(-1, 6) kg, per episode
episode           20 s; fall = base contact or base z < 0.19 m           10 s; base < 0.15 m above the ground,
                                                                         |roll|, |pitch| > 0.8 rad, trunk contact
passive_joints    the URDF's: no joint damping, friction loss or         the MJCF's (2 / 0.2 / 0.01): our default
                  armature                                               until the URDF's became it (both setups)
contacts          foot contacts of time constant 5 ms (PhysX's are       MuJoCo's default 20 ms
                  rigid)
ppo               rsl_rl's value loss 1.0 (brax 2.0), value clip 0.2,    brax's 0.5, no value clip, normaliser,
                  no obs normaliser, torch's initial weights             lecun-uniform weights
================  =====================================================  =============================================

The contacts and passive joints are no choice of the authors but of their simulator and URDF: their policy, run in
ours, crossed their course in 99.6% of 256 episodes in this setup, 3.1% with MuJoCo's default contacts and 0% with
the MJCF's passive joints (results/deeptransition_policy/setup_parts), which is why every env now simulates the
URDF's joints by default (``scene.PhysicsConfig.passive_joints``) and ``without_passive_joints`` turns the MJCF's
back on.

Commands: both draw the observed forward command per episode, the authors' U(1.0, 1.243) m/s (their progress cap
is a fixed 1.2 m/s, part of the reward switch); the authors resample it every 5 s, we do not. Not matched: their
shins (calf boxes) collide with the terrain, ours do not (feet only); PhysX's contact model and its joint speed
limit (21 rad/s in their URDF); their trunk inertia (URDF) vs ours (MuJoCo Menagerie).

``GAP_IDEAS`` holds choices that are neither theirs nor our default, each added on top of their setup by one name
(``extend``, ``train_gap --with``): ideas of ours for when their setup shows no transition.

For the flat task the authors' PyBullet code is not public: ``"authors"`` there is the noise model only
(``authors_flat_overrides``).
"""

from __future__ import annotations

import csv
import dataclasses
import pathlib
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from cpgrl_jax import rewards
from cpgrl_jax.cpg import oscillator, pattern
from cpgrl_jax.envs import randomize, scene
from cpgrl_jax.envs.base import TerminationConfig, authors_termination
from cpgrl_jax.envs.gap import GapCurriculumConfig, GapEnvConfig, gap_action_ranges
from cpgrl_jax.terrain import gaps

AUTHORS_TRAINING_LOG = pathlib.Path(__file__).resolve().parent / "data" / "deeptransition" / "training_log.csv"
"""The authors' published training run (``cpgrl_jax/data/deeptransition/README.md``), one row per PPO update."""

AUTHORS_SAMPLES_PER_ITERATION = 48_576
"""Samples per update of that run: 24 steps x 2024 envs, from its ``Perf/total_fps`` and iteration times."""

AUTHORS_LOG_COLUMNS = {"mean_reward": "train/episode_reward", "mean_episode_length": "train/avg_episode_length",
                       "learning_rate": "training/learning_rate", "mean_noise_std": "training/policy_dist_mean_std"}
"""rsl_rl's columns of that log -> ours in ``metrics.csv`` (training episodes' return and length, as both log them:
rsl_rl the last 100 finished episodes, brax's ``log_training_metrics`` likewise)."""

SETUPS: tuple[str, ...] = ("ours", "authors")
"""Named setups (``--setup``)."""

AUTHORS_SPEED_RANGE = (1.0, 1.243)
"""The authors' forward command range (m/s)."""

AUTHORS_EPISODE_LENGTH = 2000
"""The authors' episodes: 20 s at 100 Hz."""

PPOOverrides = dict[str, Any]
Switch = Callable[[GapEnvConfig, PPOOverrides], tuple[GapEnvConfig, PPOOverrides]]


def authors_gap_config(robot: str = "a1", **overrides: Any) -> GapEnvConfig:
    """The gap env as the authors trained it (every switch of GAP_SWITCHES on); ``overrides`` replace fields."""
    fields = dict(
        robot=robot,
        cpg=oscillator.CPGParams(gait="none", initial_phases=oscillator.AUTHORS_TROT_PHASES),
        ranges=pattern.authors_gap_ranges(),
        pattern=pattern.authors_gap_pattern(),
        physics=scene.authors_physics(),
        observation="heightmap",
        obs_layout="authors",
        rewards=rewards.authors_gap_reward_weights(),
        course=gaps.authors_course(),
        curriculum=GapCurriculumConfig(enabled=False),
        randomization=randomize.authors_randomization(),
        termination=authors_termination(),
        episode_length=AUTHORS_EPISODE_LENGTH,
        speed_range=AUTHORS_SPEED_RANGE,
        init_joint_noise=0.0,
    )
    fields.update(overrides)
    return GapEnvConfig(**fields)


def authors_training_log(path: str | pathlib.Path = AUTHORS_TRAINING_LOG) -> dict[str, np.ndarray]:
    """The authors' learning curve: column -> (3000,) values, one per PPO update, with ``updates`` (1, 2, ...),
    ``step`` (samples so far) and, beside rsl_rl's names, ours (``AUTHORS_LOG_COLUMNS``)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows")
    log = {name: np.array([float(r[name]) for r in rows]) for name in rows[0]}
    log["updates"] = log["iteration"] + 1.0
    log["step"] = log["updates"] * AUTHORS_SAMPLES_PER_ITERATION
    log.update({ours: log[theirs] for theirs, ours in AUTHORS_LOG_COLUMNS.items()})
    return log


def authors_ppo_overrides() -> PPOOverrides:
    """PPOConfig fields of the authors' setup on top of the "authors" preset (none: the preset is theirs)."""
    return {}


def authors_flat_overrides() -> tuple[dict[str, Any], PPOOverrides]:
    """(FlatEnvConfig fields, PPOConfig fields) of ``--setup authors`` on flat ground: the noise model only.

    The action is scaled by 0.25 before the clip and the policy is a Gaussian of fixed std 1 (the authors' gap
    code; their flat PyBullet code is not public).
    """
    return {"ranges": pattern.ActionRanges(action_scale=0.25)}, {"distribution": "fixed_normal", "fixed_std": 1.0}


# ----- the switches: each turns one of the authors' choices back to our default ---------------------------------
def _revert_action_noise(env: GapEnvConfig, ppo: PPOOverrides):
    return (dataclasses.replace(env, ranges=dataclasses.replace(env.ranges, action_scale=1.0)),
            {**ppo, "distribution": "normal"})


def _revert_cpg_ranges(env: GapEnvConfig, ppo: PPOOverrides):
    ours, kept = gap_action_ranges(), env.ranges
    ranges = dataclasses.replace(ours, action_scale=kept.action_scale)
    default = pattern.PatternParams()
    pat = dataclasses.replace(env.pattern, height=default.height, step_length=default.step_length,
                              ground_clearance=default.ground_clearance,
                              ground_penetration=default.ground_penetration, clip_amplitude=default.clip_amplitude)
    return dataclasses.replace(env, ranges=ranges, pattern=pat), ppo


def _revert_ik_links(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, pattern=dataclasses.replace(env.pattern, ik_links=None)), ppo


def _revert_reset_phases(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, cpg=dataclasses.replace(env.cpg, initial_phases=None)), ppo


def _revert_reward(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, rewards=rewards.gap_reward_weights()), ppo


def _revert_observation(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, obs_layout="ours"), ppo


def _revert_course(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, course=gaps.GapCourseConfig(), curriculum=GapCurriculumConfig()), ppo


def _revert_randomization(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, randomization=randomize.RandomizationConfig()), ppo


def _revert_episode(env: GapEnvConfig, ppo: PPOOverrides):
    length = GapEnvConfig.episode_length
    return (dataclasses.replace(env, termination=TerminationConfig(), episode_length=length),
            {**ppo, "episode_length": length})


def _revert_passive_joints(env: GapEnvConfig, ppo: PPOOverrides):
    physics = dataclasses.replace(env.physics, passive_joints="mjcf", joint_damping=None, joint_armature=None,
                                  joint_frictionloss=None)
    return dataclasses.replace(env, physics=physics), ppo


def _revert_contacts(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, physics=dataclasses.replace(env.physics, contact_timeconst=None)), ppo


def _revert_ppo(env: GapEnvConfig, ppo: PPOOverrides):
    return env, {**ppo, "vf_loss_coefficient": 0.5, "clipping_epsilon_value": None, "normalize_observations": True,
                 "kernel_init": "lecun_uniform"}


GAP_SWITCHES: dict[str, Switch] = {
    "action_noise": _revert_action_noise,
    "cpg_ranges": _revert_cpg_ranges,
    "ik_links": _revert_ik_links,
    "reset_phases": _revert_reset_phases,
    "reward": _revert_reward,
    "observation": _revert_observation,
    "course": _revert_course,
    "randomization": _revert_randomization,
    "episode": _revert_episode,
    "passive_joints": _revert_passive_joints,
    "contacts": _revert_contacts,
    "ppo": _revert_ppo,
}
"""The authors' gap choices (module docstring's table): name -> the function turning that choice back to ours."""


def revert(env: GapEnvConfig, ppo: PPOOverrides, switches: Iterable[str]) -> tuple[GapEnvConfig, PPOOverrides]:
    """The authors' setup ``(env, ppo)`` with ``switches`` turned back to our defaults.

    Raises:
      ValueError: an unknown switch name.
    """
    return _apply(GAP_SWITCHES, "switch", env, ppo, switches)


def _apply(table: dict[str, Switch], kind: str, env: GapEnvConfig, ppo: PPOOverrides,
           names: Iterable[str]) -> tuple[GapEnvConfig, PPOOverrides]:
    """``(env, ppo)`` through ``table[name]`` for each name in turn; ValueError names an unknown one."""
    for name in names:
        if name not in table:
            raise ValueError(f"unknown {kind} {name!r}; {kind}s: {sorted(table)}")
        env, ppo = table[name](env, ppo)
    return env, ppo


# ----- ideas of ours: each adds one choice that is neither the authors' nor our default (``--with``) ------------
SMOOTH_ACTION_RATE = -0.002
"""``smooth_actions``' weight per unit^2 of step-to-step change of the applied actions (sum over the 12 inputs).
The authors' policy on their course pays 0.0019 per step with its mean action and 0.0034 with its training noise,
2-4% of its progress reward (0.085 per step); a policy flipping 6 of its inputs end to end every step, as ours
with a learned std do, would pay 6 x 2^2 x 0.002 = 0.048."""

SMOOTH_ACTION_BOUND = -0.01
"""``smooth_actions``' weight per unit^2 of scaled raw action beyond the clip (sum over the inputs). The authors'
policy, 44% of whose inputs sit at a bound, pays 0.037-0.039 per step, 44-46% of its progress reward: the
pressure is on means pushed past the bounds (measured by ``results/transition_ablation/smooth_actions_
calibration.py``: 16 envs x 6 s on their course, A1, 2-core CPU)."""


def _with_grouped_courses(env: GapEnvConfig, ppo: PPOOverrides):
    return dataclasses.replace(env, course=gaps.grouped_random_course(),
                               curriculum=GapCurriculumConfig(enabled=False)), ppo


MIXED_COURSE_SHARE = 0.5
"""``mixed_courses``' share of episodes on the authors' course; the others get ``grouped_courses``' random ones."""


def _with_mixed_courses(env: GapEnvConfig, ppo: PPOOverrides):
    env, ppo = _with_grouped_courses(env, ppo)
    course = dataclasses.replace(env.course, fixed_course=gaps.AUTHORS_COURSE_UNIT,
                                 fixed_course_share=MIXED_COURSE_SHARE)
    return dataclasses.replace(env, course=course), ppo


def _with_smooth_actions(env: GapEnvConfig, ppo: PPOOverrides):
    weights = dataclasses.replace(env.rewards, action_rate=SMOOTH_ACTION_RATE, action_bound=SMOOTH_ACTION_BOUND)
    return dataclasses.replace(env, rewards=weights), ppo


GAP_IDEAS: dict[str, Switch] = {
    "grouped_courses": _with_grouped_courses,
    "mixed_courses": _with_mixed_courses,
    "smooth_actions": _with_smooth_actions,
}
"""Ideas of ours for when the authors' setup shows no transition (issue 51), each one switch on top of it:

* ``grouped_courses``: a new random course every episode shaped like theirs (``terrain.gaps.grouped_random_course``:
  groups of 3 gaps of 0.20-0.40 m, 2-4 m of flat ground between groups), no curriculum. Their policy, trained on
  one fixed course, crosses it but falls on any other; our random courses never leave 1 m of flat ground, where
  a gait other than the gaps' could pay.
* ``mixed_courses``: half the episodes on their course (12 gaps), half on ``grouped_courses``' random ones, drawn
  per episode (``GapCourseConfig.fixed_course``). Trained on their course alone, a policy crosses it and no other;
  on random ones alone, the random ones and not theirs (``results/transition_ablation``): both, from one run.
* ``smooth_actions``: penalties on the change of the applied CPG inputs between steps and on the part of the raw
  action the clip throws away (``rewards.action_rate``, ``rewards.action_bound_excess``): their noise model makes
  a policy push its means past the bounds, where the noise is clipped off, so 44% of its steps saturate."""


def extend(env: GapEnvConfig, ppo: PPOOverrides, ideas: Iterable[str]) -> tuple[GapEnvConfig, PPOOverrides]:
    """``(env, ppo)`` with the ``ideas`` (``GAP_IDEAS``) added.

    Raises:
      ValueError: an unknown idea name.
    """
    return _apply(GAP_IDEAS, "idea", env, ppo, ideas)
