"""Train a gap-crossing CPG-RL policy (uncoupled CPG + foot offsets, reward r2), then evaluate it.

Examples:
  python -m experiments.train_gap --num_envs 4096
  python -m experiments.train_gap --setup authors --robot a1 --num_envs 8192 --num_timesteps 1e8
  python -m experiments.train_gap --setup authors --without action_noise --robot a1 --num_envs 8192
  python -m experiments.train_gap --setup authors --with grouped_courses smooth_actions
  python -m experiments.train_gap --obs features --viability high --force medium --power low
  python -m experiments.train_gap --robot a1 --obs lidar --out runs/gap_a1_lidar --resume
  python -m experiments.train_gap --num_envs 4096 --robot a1 --num_timesteps 1.83e8 --full_range_timesteps 7.2e7

Writes into --out: checkpoints/, policy/, metrics.csv, train_summary.json, the same for the whole-range
phase in full_range/ (with --full_range_timesteps) and (unless --eval_courses 0) gap_eval.csv /
gap_eval.md of the last phase's policy (crossing success vs gap width, see eval_gap).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import pathlib
import sys
import time

import jax

from cpgrl_jax import rewards, setups, validation
from cpgrl_jax.analysis.gaps import GapEvalConfig
from cpgrl_jax.envs.gap import OBSERVATIONS, GapCurriculumConfig, GapEnv, GapEnvConfig
from cpgrl_jax.terrain.gaps import GapCourseConfig
from cpgrl_jax.training.presets import PPOConfig
from experiments import common

_LOG = logging.getLogger("train_gap")


DEFAULT_OBS: str = GapEnvConfig.observation  # the field's default
"""Exteroception of a default run."""

GAP_PPO_DEFAULTS: dict[str, object] = {"distribution": "normal"}
"""PPOConfig fields of gap runs in place of the preset's. distribution "normal": with brax's tanh Gaussian
the adaptive learning rate collapsed (A1 heightmap, H200, 1e7 samples: KL 1.97 per minibatch, learning
rate down to 1.8e-5, every eval episode a fall); with the Gaussian of rsl_rl it stays near the target
(benchmarks/NOTES.md 9)."""

FULL_RANGE_DIR = "full_range"
"""Subdirectory of a run's second phase (--full_range_timesteps). The curriculum keeps most courses narrow, so
its policies crossed wide gaps less often than narrow ones; trained on after it with every width of the range
(curriculum off), the A1 heightmap policy went from 58.6% (scored on a CPU) to 99.6% success at 0.30 m in 7.2e7
samples, the features policy from 47.7% to 97.7% in 2.5e7 (results/gap_a1_heightmap_ft_h100, results/gap_a1_features_ft_h100)."""

def add_env_args(parser: argparse.ArgumentParser) -> None:
    """Gap env and curriculum arguments besides --obs and the weight levels: --power_mode, --signed_reward,
    --speed, --widths, --no_curriculum, --curriculum_steps, --full_range_timesteps."""
    parser.add_argument("--power_mode", default="mechanical", choices=rewards.POWER_MODES)
    parser.add_argument("--signed_reward", action="store_true",
                        help="do not clip r2 at 0 from below (GapRewardWeights.only_positive)")
    parser.add_argument("--speed", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="v_max range of the progress cap, m/s (default %g %g)" % GapEnvConfig.speed_range)
    parser.add_argument("--widths", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="training gap width range, m (default %g %g)" % GapCourseConfig.gap_width_range)
    parser.add_argument("--no_curriculum", action="store_true", help="draw every course from the full width range")
    defaults = GapCurriculumConfig()
    parser.add_argument("--curriculum_steps", type=float, nargs=2, default=(defaults.step_up, defaults.step_down),
                        metavar=("UP", "DOWN"),
                        help="width-scale change after a crossed / failed course (default %(default)s: the scale "
                             "rises while more than DOWN / (UP + DOWN) of the courses are crossed)")
    parser.add_argument("--full_range_timesteps", type=float, default=0.0, metavar="SAMPLES",
                        help="after the curriculum run, train this many more samples with every course drawn from "
                             f"the whole width range, starting from its policy, into <out>/{FULL_RANGE_DIR} "
                             "(default 0: none)")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_training_args(parser, default_preset="isaacgym", task_defaults=GAP_PPO_DEFAULTS)
    parser.add_argument("--obs", default=DEFAULT_OBS, choices=OBSERVATIONS, help="exteroceptive observation")
    for term, default in rewards.DEFAULT_LEVELS.items():
        parser.add_argument(f"--{term}", default=default, choices=rewards.WEIGHT_LEVELS,
                            help=f"r2 {term} weight level (Supplementary Table 4, default {default})" +
                            ("; with --setup authors, their progress weight x 0 / 0.1 / 0.5 / 1 (the viability "
                             "sweep at their scale)" if term == "viability" else ""))
    add_env_args(parser)
    parser.add_argument("--without", nargs="+", default=[], choices=sorted(setups.GAP_SWITCHES), metavar="SWITCH",
                        help="with --setup authors: turn these of its choices back to ours, one ablation each "
                             f"(cpgrl_jax.setups; choices: {', '.join(setups.GAP_SWITCHES)})")
    parser.add_argument("--with", dest="ideas", nargs="+", default=[], choices=sorted(setups.GAP_IDEAS),
                        metavar="IDEA", help="with --setup authors: add these ideas of ours to it (cpgrl_jax.setups."
                                             f"GAP_IDEAS; choices: {', '.join(setups.GAP_IDEAS)})")
    parser.add_argument("--eval_courses", type=int, default=64, help="courses per evaluation width (0: skip)")
    evals = GapEvalConfig()
    parser.add_argument("--eval_widths", type=float, nargs="+", default=list(evals.widths), help="m")
    parser.add_argument("--eval_speeds", type=float, nargs="+", default=list(evals.speeds), help="m/s")
    parser.add_argument("--eval_seconds", type=float, default=evals.seconds)
    args = parser.parse_args(argv)
    if args.setup == "authors":
        try:
            common.fixed_by_setup(parser, args, SETUP_FIXED_FLAGS)
        except ValueError as err:
            parser.error(str(err))
        env_cfg, ppo_overrides = setup_configs(args)
        args.default_preset, args.ppo_task_defaults = "authors", ppo_overrides
        args.episode_length = env_cfg.episode_length
    elif args.without:
        parser.error("--without turns choices of a named setup back to ours: it needs --setup authors")
    elif args.ideas:
        parser.error("--with adds ideas to the authors' setup: it needs --setup authors")
    return args


SETUP_FIXED_FLAGS = ("obs", "force", "power", "power_mode", "signed_reward", "speed", "widths",
                     "no_curriculum", "curriculum_steps", "full_range_timesteps")
"""Env flags that --setup authors fixes (an error if given)."""


def setup_configs(args: argparse.Namespace) -> tuple[GapEnvConfig, dict]:
    """(env config, PPOConfig overrides) of --setup authors on --robot: the --without switches reverted, the --with
    ideas added, the progress weight at the --viability share of the setup's (``rewards.with_viability_share``) and
    --episode_length (if given) replacing the setup's."""
    env_cfg, ppo = setups.revert(setups.authors_gap_config(robot=args.robot), setups.authors_ppo_overrides(),
                                 args.without)
    env_cfg, ppo = setups.extend(env_cfg, ppo, args.ideas)
    env_cfg = dataclasses.replace(env_cfg, rewards=rewards.with_viability_share(env_cfg.rewards, args.viability))
    if args.episode_length is not None:
        env_cfg = dataclasses.replace(env_cfg, episode_length=args.episode_length)
    return env_cfg, ppo


def env_config_from_args(args: argparse.Namespace) -> GapEnvConfig:
    """The env of --setup: for ours, --robot, --obs, --episode_length, the weight levels and ``add_env_args``'s
    arguments; for authors, ``setup_configs``."""
    if args.setup == "authors":
        return setup_configs(args)[0]
    cfg = GapEnvConfig(robot=args.robot, observation=args.obs, episode_length=common.episode_length(args),
                       rewards=rewards.gap_reward_weights(args.viability, args.force, args.power,
                                                          power_mode=args.power_mode,
                                                          only_positive=not args.signed_reward),
                       curriculum=GapCurriculumConfig(enabled=not args.no_curriculum,
                                                      step_up=args.curriculum_steps[0],
                                                      step_down=args.curriculum_steps[1]))
    if args.speed:
        cfg = dataclasses.replace(cfg, speed_range=tuple(args.speed))
    if args.widths:
        cfg = dataclasses.replace(cfg, course=dataclasses.replace(cfg.course, gap_width_range=tuple(args.widths)))
    return cfg


def default_out(args: argparse.Namespace) -> pathlib.Path:
    if args.setup == "authors":
        viability = "" if args.viability == rewards.DEFAULT_LEVELS["viability"] else f"_viability_{args.viability}"
        return pathlib.Path(f"runs/gap_{args.robot}_authors" + "".join(f"_without_{s}" for s in args.without)
                            + "".join(f"_with_{i}" for i in args.ideas) + viability)
    return pathlib.Path(f"runs/gap_{args.robot}_{args.obs}_v{args.viability}_f{args.force}_p{args.power}")


def train(args: argparse.Namespace, env_cfg: GapEnvConfig, ppo_cfg: PPOConfig, out: pathlib.Path):
    """Trains into ``out`` (``common.train_and_summarize``), then, with --full_range_timesteps, trains on from its
    policy with the curriculum off into ``out/FULL_RANGE_DIR`` (about the same checkpoint interval; --resume
    continues whichever phase is unfinished; --time_limit covers both). brax's evaluations draw every course from
    the whole width range. Returns the last phase's TrainResult, or None when a phase is unfinished (or on other
    processes).

    Raises:
      ValueError: --full_range_timesteps < 0, > 0 without the curriculum or in a multi-process run; and
        train_and_summarize's errors.
    """
    extra = int(validation.require_float("--full_range_timesteps", args.full_range_timesteps))
    if extra < 0 or (extra and not env_cfg.curriculum.enabled):
        raise ValueError(f"--full_range_timesteps must be >= 0 and follows a curriculum run, got {extra} with the "
                         f"curriculum {'on' if env_cfg.curriculum.enabled else 'off'} (without the curriculum, "
                         "add the samples to --num_timesteps)")
    if extra and jax.process_count() > 1:
        raise ValueError("--full_range_timesteps needs a single-process run; in a multi-host run, train the second "
                         f"phase as its own command: --init_from <out>/policy --no_curriculum --out <out>/{FULL_RANGE_DIR}")
    t_start = time.monotonic()
    env = GapEnv(env_cfg)
    full_cfg = env_cfg.without_curriculum()
    full_env = GapEnv(full_cfg) if env_cfg.curriculum.enabled else env  # evaluates phase 1, trains phase 2
    result = common.train_and_summarize(args, env, env_cfg, ppo_cfg, out, eval_env=full_env)
    if result is None or not extra:
        return result
    time_left = common.time_for_next_call(args.time_limit, time.monotonic() - t_start, result.first_interval_s)
    if time_left == 0:
        _LOG.info("too little of --time_limit left for the whole-range phase (its first interval takes about as "
                  "long as the first phase's); rerun with --resume to go on")
        return None
    evals = max(2, round(ppo_cfg.num_evals * extra / ppo_cfg.num_timesteps))
    phase_args = argparse.Namespace(**{**vars(args), "init_from": str(result.policy_path), "time_limit": time_left})
    return common.train_and_summarize(phase_args, full_env, full_cfg,
                                      dataclasses.replace(ppo_cfg, num_timesteps=extra, num_evals=evals),
                                      out / FULL_RANGE_DIR)


def main(argv=None) -> int:
    args = parse_args(argv)
    configs = common.training_setup(args, env_config_from_args)
    if configs is None:
        return 2
    env_cfg, ppo_cfg = configs
    out = pathlib.Path(args.out) if args.out else default_out(args)
    try:
        if args.eval_courses > 0:  # the evaluation's arguments, refused before training rather than after it
            GapEvalConfig(widths=tuple(args.eval_widths), speeds=tuple(args.eval_speeds), courses=args.eval_courses,
                          seconds=args.eval_seconds)
        result = train(args, env_cfg, ppo_cfg, out)
    except common.USAGE_ERRORS as err:  # e.g. a used --out, an incompatible --resume or --init_from
        return common.usage_error(err)
    if result is not None and args.eval_courses > 0:
        from experiments import eval_gap

        rc = eval_gap.main(["--policy", str(result.policy_path), "--out", str(out), "--name", "gap_eval",
                            "--courses", str(args.eval_courses),
                            "--seconds", str(args.eval_seconds), "--widths", *map(str, args.eval_widths),
                            "--speeds", *map(str, args.eval_speeds)])
        if rc == 0 and args.setup == "authors":
            rc = eval_gap.main(["--policy", str(result.policy_path), "--out", str(out), "--name", "gap_eval_authors",
                                "--course", "authors", "--courses", str(args.eval_courses),
                                "--speeds", *map(str, args.eval_speeds)])
        if rc:  # e.g. out/gap_eval.* holds an evaluation with other arguments
            return rc
    return common.finished_status(result)


if __name__ == "__main__":
    sys.exit(main())
