"""Policies for the study scripts: load ``--<gait>_policy PATH``, or train it with ``--train``.

Shared by ``flat_gait_transition`` and ``fixed_cpg``. Training uses the flat env (reward r1,
Supplementary Method 2) with the gait's CPG coupling (strength ``--train_coupling_strength``) and
``cpgrl_jax.training.train``, into ``<out>/train_<gait>/`` (``--resume`` continues an interrupted run
there).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import pathlib
from typing import Any

from cpgrl_jax import setups, validation
from cpgrl_jax.analysis.rollout import Policy
from cpgrl_jax.cpg import CPGParams
from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig
from cpgrl_jax.training import presets
from experiments import common

_LOG = logging.getLogger("study_policies")

TRAIN_COUPLING_STRENGTH = 5.0
"""Coupling strength that --train gives every gait: strong enough to hold the walk's phase offsets against
the per-leg frequencies the policy sets (README, 'Walk vs trot'); CPG.md's default is 1."""

QUICK_PPO = {"num_envs": 8, "num_timesteps": 400, "num_evals": 2, "num_eval_envs": 8, "episode_length": 100}
"""A tiny PPO run (one update, compiled on CPU in about two minutes): --quick --train."""


def add_policy_args(parser: argparse.ArgumentParser, gaits: tuple[str, ...], seeds: bool = False) -> None:
    """--<gait>_policy for each gait, --train, --train_speed, --quick and the training arguments; with ``seeds``
    each --<gait>_policy takes one policy per training seed and --train_seeds says how many --train trains."""
    for gait in gaits:
        parser.add_argument(f"--{gait}_policy", default=None, metavar="PATH", nargs="+" if seeds else None,
                            help=f"saved {gait} polic{'ies, one per training seed' if seeds else 'y'} (<run>/policy/ "
                                 f"of train_flat, or a shipped policy's name such as go1_{gait} where one exists); "
                                 "or use --train")
    parser.add_argument("--train", action="store_true",
                        help="train every gait whose policy is not given (flat env), into <out>/train_<gait>/")
    if seeds:
        parser.add_argument("--train_seeds", type=int, default=1,
                            help="with --train: seeds per gait, --seed, --seed + 1, ... (into "
                                 "<out>/train_<gait>_seed<S>/ when more than one)")
    parser.add_argument("--train_speed", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="commanded speed range for --train (m/s; default: the script's speeds)")
    parser.add_argument("--train_coupling_strength", type=float, default=TRAIN_COUPLING_STRENGTH,
                        help=f"CPG coupling strength for --train, every gait (default {TRAIN_COUPLING_STRENGTH:g}: "
                             "with CPG.md's 1 the walk-coupled policy trotted; README 'Walk vs trot')")
    parser.add_argument("--quick", action="store_true",
                        help="tiny sizes everywhere (CPU smoke run of a few minutes; numbers meaningless)")
    common.add_training_args(parser, default_preset="isaacgym")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GaitPolicy:
    """A loaded policy and the env (with its gait's CPG coupling) it is evaluated in.

    Attributes:
      gait: CPG coupling name.
      env: flat env; keep this object for all rollouts of the policy (compiled code is cached per env).
      policy: inference function (obs, key) -> action; likewise keep this object.
      path: checkpoint directory.
      metadata: checkpoint metadata.
    """

    gait: str
    env: FlatEnv
    policy: Policy
    path: pathlib.Path
    metadata: Any


def _ppo_config(args: argparse.Namespace) -> presets.PPOConfig:
    if args.quick:
        return presets.scale_to_num_envs(common.preset_name(args), QUICK_PPO["num_envs"], seed=args.seed,
                                         **({k: v for k, v in QUICK_PPO.items() if k != "num_envs"}
                                            | common.ppo_overrides(args)))
    return common.ppo_config_from_args(args)


def train_gait(args: argparse.Namespace, gait: str, run_dir: pathlib.Path, speed: tuple[float, float]) -> pathlib.Path:
    """Trains a flat-terrain policy for ``gait``; returns its policy directory."""
    from cpgrl_jax.training import train  # pylint: disable=import-outside-toplevel

    episode_length = QUICK_PPO["episode_length"] if args.quick else common.episode_length(args)
    cpg = CPGParams(gait=gait, coupling_strength=args.train_coupling_strength)
    env_fields, ppo_fields = setups.authors_flat_overrides() if args.setup == "authors" else ({}, {})
    env_cfg = common.with_physics_args(args, FlatEnvConfig(robot=args.robot, cpg=cpg, command_range=tuple(speed),
                                                           episode_length=episode_length, **env_fields))
    _LOG.info("training a %s policy at %.2f-%.2f m/s into %s", gait, speed[0], speed[1], run_dir)
    ppo_cfg = dataclasses.replace(_ppo_config(args), **ppo_fields)
    with common.scalar_loggers(args, run_dir, {"env": dataclasses.asdict(env_cfg), "ppo": ppo_cfg.to_dict()}) as loggers:
        result = train(FlatEnv(env_cfg), ppo_cfg, run_dir, resume=args.resume, env_name=FlatEnv.env_name,
                       env_config=dataclasses.asdict(env_cfg), progress=not args.quick,
                       init_from=common.policy_path(args.init_from), loggers=loggers,
                       cadence=common.cadence_from_args(args))
    return result.policy_path


def gait_policy(args: argparse.Namespace, gait: str, out: pathlib.Path, speed: tuple[float, float]) -> GaitPolicy:
    """Loads ``--<gait>_policy`` or, with --train, trains it first.

    Args:
      args: parsed arguments of :func:`add_policy_args`.
      gait: CPG coupling the policy drives (the env is built with it).
      out: the script's output directory (training goes to ``out/train_<gait>``).
      speed: (low, high) command range for training (m/s).

    Raises:
      ValueError: no policy path and no --train, or a policy whose sizes do not fit the env.
    """
    path = getattr(args, f"{gait}_policy")
    if path is None:
        if not args.train:
            raise ValueError(f"give --{gait}_policy PATH or --train")
        path = train_gait(args, gait, out / f"train_{gait}", speed)
    return load_gait_policy(path, gait, args.robot)


def gait_policies(args: argparse.Namespace, gait: str, out: pathlib.Path,
                  speed: tuple[float, float]) -> list[GaitPolicy]:
    """The policies of ``--<gait>_policy P1 P2 ...`` (one per training seed; ``add_policy_args(seeds=True)``) or,
    with --train, ``--train_seeds`` policies trained from seeds --seed, --seed + 1, ...

    Raises:
      ValueError: no policy path and no --train, a bad --train_seeds, or a policy that does not fit the env.
    """
    paths = getattr(args, f"{gait}_policy")
    if paths is None:
        if not args.train:
            raise ValueError(f"give --{gait}_policy PATH [PATH ...] or --train")
        validation.require_count("--train_seeds", args.train_seeds)
        if args.train_seeds == 1:
            paths = [train_gait(args, gait, out / f"train_{gait}", speed)]
        else:
            paths = [train_gait(argparse.Namespace(**{**vars(args), "seed": seed}), gait,
                                out / f"train_{gait}_seed{seed}", speed)
                     for seed in range(args.seed, args.seed + args.train_seeds)]
    passive = getattr(args, "eval_passive_joints", None)
    overrides = {"physics": {"passive_joints": passive}} if passive else {}
    return [load_gait_policy(path, gait, args.robot, **overrides) for path in paths]


def load_gait_policy(path: str | pathlib.Path, gait: str, robot: str, **overrides: Any) -> GaitPolicy:
    """A saved (or shipped) policy in its checkpoint's flat env with ``gait``'s coupling (``robot`` for checkpoints
    that record none) and the config ``overrides`` of ``envs.from_checkpoint`` (e.g. ``physics={...}``)."""
    from cpgrl_jax import envs, pretrained  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training.policy import load_policy  # pylint: disable=import-outside-toplevel

    path = pretrained.resolve(path)
    policy, metadata = load_policy(path)
    trained_gait = (metadata.env_config or {}).get("cpg", {}).get("gait")
    if trained_gait not in (None, gait):
        _LOG.warning("%s was trained with the %s coupling; evaluating it as %s", path, trained_gait, gait)
    robot = {} if (metadata.env_config or {}).get("robot") else {"robot": robot}
    env = envs.from_checkpoint(path, metadata=metadata, task="flat", cpg={"gait": gait}, **robot, **overrides)
    return GaitPolicy(gait=gait, env=env, policy=policy, path=path, metadata=metadata)
