"""Evaluate a saved gap policy: crossing success vs gap width (and v_max) over fixed courses.

Example:
  python -m experiments.eval_gap --policy runs/gap_go1_heightmap_vhigh_flow_plow/policy \
      --widths 0.15 0.25 0.30 --speeds 1.0 1.3 --courses 256

Rebuilds the env from the checkpoint's env_config (``cpgrl_jax.envs.from_checkpoint``, curriculum off), runs
every (width, speed, course) episode in one batched rollout (cpgrl_jax.analysis.gaps) and writes a table (success,
gaps crossed, mean speed, peak contact force, all-feet-airborne fraction near gaps, episode return of r2, fall rate)
into --out (default: the policy's run directory) as <name>.csv and <name>.md, with <name>.json recording the
arguments and the policy (path, step, parameter hash). The name says what was evaluated: gap_eval_ plus every
argument that differs from the defaults, e.g. gap_eval_default, gap_eval_w0.1_vmedium, gap_eval_c64_sampled,
gap_eval_authors (--course authors; --name sets it; train_gap names its run's own evaluation gap_eval). A table
whose .json records other arguments is never overwritten (exit 2); the same arguments again rewrite it.
--viability / --force / --power score the policy under other r2 weight levels (Supplementary
Table 4; the return column changes, the behaviour does not), e.g. a policy trained at one sweep
setting under another's reward.
"""

from __future__ import annotations

import argparse
import functools
import json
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
                             f"{AUTHORS_EVAL_GAPS} gaps; --widths unused; table gap_eval_authors)")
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
                             "its mode (the table's name ends in _sampled)")
    parser.add_argument("--name", default=None,
                        help="file name (no suffix) of the table; default: gap_eval_ plus the arguments that differ "
                             "from the defaults (table_name)")
    return parser.parse_args(argv)


def _default_out(policy_path: pathlib.Path) -> pathlib.Path:
    """The policy's run directory; for a shipped policy (inside the installed package) runs/eval_gap/<name>."""
    from cpgrl_jax import pretrained

    if policy_path.resolve().parent == pretrained.POLICY_DIR:
        return pathlib.Path("runs") / "eval_gap" / policy_path.stem
    return policy_path.resolve().parent
def _number(value: float) -> str:
    return f"{value:g}"


def table_name(cfg: GapEvalConfig, levels: dict[str, str | None], sampled: bool, default_speeds: tuple[float, ...],
               course: str = "random") -> str:
    """``gap_eval_`` plus each evaluation argument that differs from its default (``default`` when none does):
    ``authors`` for the authors' course, else ``w`` widths, ``v`` v_max speeds (default: the policy's
    ``default_speeds``), ``c`` courses, ``s`` seconds (default on the authors' course: theirs), ``seed``, the r2
    levels by their initials (``vmedium``, ``fhigh``, ``plow``) and ``sampled``."""
    base = GapEvalConfig()
    parts = []
    if course == "authors":
        parts.append("authors")
    elif cfg.widths != base.widths:
        parts.append("w" + "-".join(map(_number, cfg.widths)))
    if cfg.speeds != default_speeds:
        parts.append("v" + "-".join(map(_number, cfg.speeds)))
    if cfg.courses != base.courses:
        parts.append(f"c{cfg.courses}")
    if cfg.seconds != (AUTHORS_EVAL_SECONDS if course == "authors" else base.seconds):
        parts.append(f"s{_number(cfg.seconds)}")
    if cfg.seed != base.seed:
        parts.append(f"seed{cfg.seed}")
    parts += [f"{term[0]}{level}" for term, level in levels.items() if level is not None]
    if sampled:
        parts.append("sampled")
    return "gap_eval_" + ("_".join(parts) or "default")


def check_not_another(out: pathlib.Path, name: str, arguments: dict) -> None:
    """Raises ValueError when ``out/<name>.*`` already holds an evaluation with other arguments (its .json), or a
    table that records none."""
    record = out / f"{name}.json"
    if record.is_file():
        try:
            recorded = json.loads(record.read_text()).get("arguments")
        except (OSError, ValueError) as err:
            raise ValueError(f"{record} is unreadable ({err}); move it, or pass another --name") from err
        recorded = recorded or {}
        if recorded != arguments:
            diff = sorted(k for k in set(recorded) | set(arguments) if recorded.get(k) != arguments.get(k))
            raise ValueError(f"{out / name}.csv holds another evaluation ({', '.join(diff)} differ: "
                             f"{ {k: recorded.get(k) for k in diff} } there); pass another --name or --out")
    elif (out / f"{name}.csv").exists():
        raise ValueError(f"{out / name}.csv exists and records no arguments (an older evaluation); move it, or pass "
                         "another --name or --out")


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
        seconds = args.seconds if args.seconds is not None else (AUTHORS_EVAL_SECONDS if authors
                                                                 else GapEvalConfig.seconds)
        cfg = GapEvalConfig(widths=() if authors else tuple(args.widths), speeds=speeds, courses=args.courses,
                            seconds=seconds, seed=args.seed)
        name = args.name or table_name(cfg, levels, args.sampled, (env_cfg.speed_range[1],), args.course)
        if not name or "/" in name or name.startswith("."):
            raise ValueError(f"--name must be a plain file name, got {name!r}")
        arguments = {"course": args.course, "widths": list(cfg.widths), "speeds": list(cfg.speeds),
                     "courses": cfg.courses, "seconds": cfg.seconds, "seed": cfg.seed, "sampled": args.sampled,
                     **levels}
        out = pathlib.Path(args.out) if args.out else _default_out(policy_path)
        check_not_another(out, name, arguments)
    except (*common.USAGE_ERRORS, TypeError) as err:
        return common.usage_error(err)
    rows, _ = evaluate_gap_crossing(env, policy, cfg)
    actions = "sampled actions" if args.sampled else "the policy's mode"
    w = env_cfg.rewards
    title = (f"{env_cfg.robot} gaps ({env_cfg.observation}, {actions}): crossing success vs width; return under "
             f"r2 weights progress {w.progress:g}, force {w.force:g}, power {w.power:g}")
    path = common.write_rows(rows, out, name, title)
    common.write_json({"arguments": arguments, "policy": str(policy_path.resolve()), "policy_step": meta.step,
                       "policy_params_sha256": meta.params_sha256}, out / f"{name}.json")
    for r in rows:
        _LOG.info("width %.2f m, v_max %.2f m/s: success %.1f%% (95%%: %.1f-%.1f%%), %.2f gaps, %.2f m/s, peak %.0f N, "
                  "airborne %.2f, return %.3f, falls %.0f%% (%.0f%% of them at a gap, %.0f%% of the time there)",
                  r["width"], r["speed"], 100 * r["success"], 100 * r["success_low"], 100 * r["success_high"],
                  r["gaps_crossed"], r["mean_speed"], r["peak_force"],
                  r["airborne_near_gaps"], r["episode_return"], 100 * r["fall_rate"], 100 * r["falls_near_gaps"],
                  100 * r["time_near_gaps"])
    _LOG.info("table at %s", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
