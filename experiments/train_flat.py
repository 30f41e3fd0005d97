"""Train a flat-terrain CPG-RL policy (blind, velocity command, reward r1), then evaluate it.

Examples:
  python -m experiments.train_flat --gait trot --speed 0.5 2.2 --num_envs 4096
  python -m experiments.train_flat --gait walk --coupling_strength 5 --speed 0.3 1.0 --num_envs 4096
  python -m experiments.train_flat --robot a1 --out runs/a1_trot --resume
  python -m experiments.train_flat --setup authors --gait trot --speed 0.3 2.2 --num_envs 4096

Writes into --out: checkpoints/, policy/, metrics.csv, and (unless --eval_episodes 0)
eval.csv / eval.md (mean speed vs command, fall rate) and eval_speed.png.
"""

from __future__ import annotations

import argparse
import logging
import pathlib
import sys

from cpgrl_jax import setups, validation
from cpgrl_jax.cpg import COUPLINGS, CPGParams
from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig
from experiments import common

_LOG = logging.getLogger("train_flat")

DEFAULT_SPEEDS = {"walk": (0.3, 1.0), "trot": (0.5, 2.2)}
EVAL_SPEEDS = {"walk": (0.3, 0.6, 0.9), "trot": (0.5, 1.0, 1.5, 2.0)}
EVAL_WARMUP_S = 1.0
"""Start-up time the evaluation's mean speed leaves out (s): --eval_seconds must be longer."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_training_args(parser, default_preset="isaacgym")
    parser.add_argument("--gait", default="trot", choices=COUPLINGS, help="CPG phase coupling")
    parser.add_argument("--coupling_strength", type=float, default=1.0,
                        help="CPG coupling weight w_ij (CPG.md default 1; larger holds the gait's phase offsets "
                             "against per-leg frequency differences)")
    parser.add_argument("--speed", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="commanded speed range, m/s (default: walk 0.3-1.0, trot and others 0.5-2.2)")
    parser.add_argument("--eval_episodes", type=int, default=256, help="episodes per evaluation speed (0: skip)")
    parser.add_argument("--eval_speeds", type=float, nargs="+", default=None, help="m/s")
    parser.add_argument("--eval_seconds", type=float, default=10.0)
    args = parser.parse_args(argv)
    if args.setup == "authors":  # the noise model of the authors' gap code (their flat PyBullet code is not public)
        args.ppo_task_defaults = setups.authors_flat_overrides()[1]
    return args


def env_config_from_args(args: argparse.Namespace) -> FlatEnvConfig:
    """The env of the arguments; also checks the evaluation's (refused before training, not after it)."""
    if args.eval_episodes > 0:
        validation.require_float("--eval_seconds", args.eval_seconds, low=EVAL_WARMUP_S, open_low=True)
        for speed in args.eval_speeds or ():
            validation.require_float("--eval_speeds", speed, low=0.0)
    speed = tuple(args.speed) if args.speed else DEFAULT_SPEEDS.get(args.gait, DEFAULT_SPEEDS["trot"])
    cpg = CPGParams(gait=args.gait, coupling_strength=args.coupling_strength)
    return FlatEnvConfig(robot=args.robot, cpg=cpg, command_range=speed,
                         episode_length=common.episode_length(args),
                         **(setups.authors_flat_overrides()[0] if args.setup == "authors" else {}))


def evaluate(env: FlatEnv, policy_path: pathlib.Path, speeds, episodes: int, seconds: float, out: pathlib.Path,
             seed: int = 1) -> list[dict]:
    """Evaluates a saved policy at fixed commanded speeds; writes eval.csv/md and a plot."""
    import jax

    from cpgrl_jax.analysis.evaluate import evaluate_speeds
    from cpgrl_jax.training.policy import load_policy
    from cpgrl_jax.viz import plots

    policy, _ = load_policy(policy_path)
    rows, _ = evaluate_speeds(env, policy, tuple(speeds), episodes, seconds,
                              jax.random.PRNGKey(seed), warmup_s=EVAL_WARMUP_S)
    common.write_rows(rows, out, "eval", f"{env.config.robot} {env.config.cpg.gait}: speed tracking and falls")
    plots.plot_speed_tracking([r["command"] for r in rows], [r["mean_speed"] for r in rows],
                              [r["fall_rate"] for r in rows], out / "eval_speed.png")
    for r in rows:
        _LOG.info("command %.2f m/s: mean speed %.3f m/s (%+.1f%%), falls %.1f%%", r["command"], r["mean_speed"],
                  100 * r["speed_error"], 100 * r["fall_rate"])
    return rows


def main(argv=None) -> int:
    args = parse_args(argv)
    configs = common.training_setup(args, env_config_from_args)
    if configs is None:
        return 2
    env_cfg, ppo_cfg = configs
    out = pathlib.Path(args.out or f"runs/flat_{args.robot}_{args.gait}")
    env = FlatEnv(env_cfg)
    try:
        result = common.train_and_summarize(args, env, env_cfg, ppo_cfg, out)
    except common.USAGE_ERRORS as err:  # e.g. a used --out, an incompatible --resume or --init_from
        return common.usage_error(err)
    if result is not None and args.eval_episodes > 0:
        speeds = args.eval_speeds or EVAL_SPEEDS.get(args.gait, EVAL_SPEEDS["trot"])
        evaluate(env, result.policy_path, speeds, args.eval_episodes, args.eval_seconds, out)
    return common.finished_status(result)


if __name__ == "__main__":
    sys.exit(main())
