"""Evaluate a saved gap policy: crossing success vs gap width (and v_max) over fixed courses.

Example:
  python -m experiments.eval_gap --policy runs/gap_go1_heightmap_vhigh_flow_plow/policy \
      --widths 0.15 0.25 0.30 --speeds 1.0 1.3 --courses 256

Rebuilds the env from the checkpoint's env_config (``cpgrl_jax.envs.from_checkpoint``, curriculum off), runs every (width, speed,
course) episode in one batched rollout (cpgrl_jax.analysis.gaps) and writes gap_eval.csv and
gap_eval.md (success, gaps crossed, mean speed, peak contact force, all-feet-airborne fraction
near gaps, episode return of r2, fall rate) into --out (default: the policy's run directory).
--viability / --force / --power score the policy under other r2 weight levels (Supplementary
Table 4; the return column changes, the behaviour does not), e.g. a policy trained at one sweep
setting under another's reward.
"""

from __future__ import annotations

import argparse
import functools
import logging
import pathlib
import sys

from cpgrl_jax.analysis.gaps import (AUTHORS_EVAL_GAPS, EVAL_COURSES, GapEvalConfig, eval_course,
                                     evaluate_gap_crossing)
from cpgrl_jax.rewards import GAP_TERMS, WEIGHT_LEVELS, with_levels
from experiments import common

_LOG = logging.getLogger("eval_gap")

AUTHORS_EVAL_SECONDS = 20.0
"""Episode length on the authors' course: theirs (20 s)."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True,
                        help="policy directory (RUN/policy or a checkpoint) or a shipped policy's name (cpgrl_jax.pretrained)")
    defaults = GapEvalConfig()
    parser.add_argument("--widths", type=float, nargs="+", default=list(defaults.widths), help="gap widths, m")
    parser.add_argument("--speeds", type=float, nargs="+", default=None,
                        help="v_max values, m/s (default: the top of the training speed range)")
    parser.add_argument("--courses", type=int, default=defaults.courses, help="fixed courses per (width, speed)")
    parser.add_argument("--course", default="random", choices=EVAL_COURSES,
                        help="random courses of each --widths width, or the authors' course (its first "
                             f"{AUTHORS_EVAL_GAPS} gaps; --widths unused; table gap_eval_authors_course)")
    parser.add_argument("--seconds", type=float, default=None,
                        help=f"episode duration, s (default {defaults.seconds:g}; {AUTHORS_EVAL_SECONDS:g} on the "
                             "authors' course)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="output directory (default: the policy's run directory)")
    for term in GAP_TERMS:
        parser.add_argument(f"--{term}", default=None, choices=WEIGHT_LEVELS,
                            help=f"r2 {term} level of the return column (default: the policy's own)")
    parser.add_argument("--sampled", action="store_true",
                        help="act with samples of the policy distribution (its training-time behaviour) instead of "
                             "its mode; the table is then gap_eval_sampled.csv/.md")
    return parser.parse_args(argv)


def _default_out(policy_path: pathlib.Path) -> pathlib.Path:
    """The policy's run directory; for a shipped policy (inside the installed package) runs/eval_gap/<name>."""
    from cpgrl_jax import pretrained

    if policy_path.resolve().parent == pretrained.POLICY_DIR:
        return pathlib.Path("runs") / "eval_gap" / policy_path.stem
    return policy_path.resolve().parent


def main(argv=None) -> int:
    args = parse_args(argv)
    common.setup()
    from cpgrl_jax import envs, pretrained
    from cpgrl_jax.training.policy import load_policy

    policy_path = pretrained.resolve(args.policy)
    try:
        policy, meta = load_policy(policy_path, deterministic=not args.sampled)
        levels = {t: getattr(args, t) for t in GAP_TERMS}
        env = envs.from_checkpoint(policy_path, metadata=meta, task="gap", curriculum={"enabled": False},
                                   course=functools.partial(eval_course, course=args.course),
                                   rewards=functools.partial(with_levels, **levels))
        env_cfg = env.config
        speeds = tuple(args.speeds) if args.speeds else (env_cfg.speed_range[1],)
        authors = args.course == "authors"
        seconds = args.seconds or (AUTHORS_EVAL_SECONDS if authors else GapEvalConfig.seconds)
        cfg = GapEvalConfig(widths=() if authors else tuple(args.widths), speeds=speeds, courses=args.courses,
                            seconds=seconds, seed=args.seed)
    except (*common.USAGE_ERRORS, TypeError) as err:
        return common.usage_error(err)
    rows, _ = evaluate_gap_crossing(env, policy, cfg)
    out = pathlib.Path(args.out) if args.out else _default_out(policy_path)
    actions = "sampled actions" if args.sampled else "the policy's mode"
    w = env_cfg.rewards
    title = (f"{env_cfg.robot} gaps ({env_cfg.observation}, {actions}): crossing success vs width; return under "
             f"r2 weights progress {w.progress:g}, force {w.force:g}, power {w.power:g}")
    name = "gap_eval" + ("_authors_course" if authors else "") + ("_sampled" if args.sampled else "")
    path = common.write_rows(rows, out, name, title)
    for r in rows:
        _LOG.info("width %.2f m, v_max %.2f m/s: success %.1f%%, %.2f gaps, %.2f m/s, peak %.0f N, airborne %.2f, "
                  "return %.3f, falls %.0f%% (%.0f%% of them at a gap, %.0f%% of the time there)",
                  r["width"], r["speed"], 100 * r["success"], r["gaps_crossed"], r["mean_speed"], r["peak_force"],
                  r["airborne_near_gaps"], r["episode_return"], 100 * r["fall_rate"], 100 * r["falls_near_gaps"],
                  100 * r["time_near_gaps"])
    _LOG.info("table at %s", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
