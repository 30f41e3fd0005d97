"""Command-line pieces shared by the training and study scripts."""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import json
import logging
import os
import pathlib
import sys
from typing import Any, Callable, Mapping, Sequence

from cpgrl_jax import validation
from cpgrl_jax.envs.scene import PASSIVE_JOINT_SOURCES
from cpgrl_jax.robots import ROBOTS
from cpgrl_jax.setups import SETUPS
from cpgrl_jax.training import presets
from cpgrl_jax.training.cadence import Cadence

DEFAULT_EPISODE_LENGTH = 1000
"""Policy steps per episode of ``--setup ours`` (10 s at 100 Hz)."""

SHUTDOWN_TIMEOUT_S = 3600
"""How long a finished process of a multi-host run waits at exit for the others (JAX's default: 300 s)."""

USAGE_ERRORS = (ValueError, FileNotFoundError)
"""What bad input raises (unknown names, impossible ranges, wrong shapes, a missing or corrupt checkpoint, a used
--out): the scripts print it as one ``error: ...`` line (``usage_error``) and exit with status 2."""


EXIT_INCOMPLETE = 3
"""Exit status of a training script that --time_limit stopped before the run was done (its checkpoints hold
the work so far; repeat the command with --resume to go on). Never 0: a batch job or a sweep that reads the
status must not take the run for finished."""


def usage_error(err: Exception) -> int:
    """Prints ``err`` to stderr as ``error: ...``; returns the exit status 2."""
    print(f"error: {err}", file=sys.stderr)
    return 2


CACHE_ENV = "CPGRL_JAX_CACHE"
"""Environment variable naming JAX's persistent compilation cache directory (default ``~/.cache/cpgrl_jax``)."""

CACHE_MIN_COMPILE_S = 0.0
"""Compilations shorter than this (s) are not written to the cache (JAX's ``persistent_cache_min_compile_time``): 0,
every one. At 1 s the ~95 small ones of a flat training launch were compiled again at every launch, 7.9 s of a warm
launch on a 2-core CPU (``benchmarks/NOTES.md`` 17)."""


def cache_dir() -> pathlib.Path:
    """JAX's persistent compilation cache of the scripts: ``$CPGRL_JAX_CACHE``, else ``~/.cache/cpgrl_jax``."""
    return pathlib.Path(os.environ.get(CACHE_ENV) or pathlib.Path.home() / ".cache" / "cpgrl_jax")


def setup(cache: str | os.PathLike | None = None) -> None:
    """Logging to stderr and JAX's persistent compilation cache (``cache``, else ``cache_dir()``).

    A second launch of the same command reads its compiled programs from the cache instead of compiling them
    (the cache key holds the program, the JAX version and the device kind, so a directory copied to a machine
    with the same kind of device serves it too). In a multi-process run (after ``init_distributed``) only
    process 0 logs at INFO; the others log warnings only.
    """
    import jax

    level = logging.INFO if is_main_process() else logging.WARNING
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    for noisy in ("absl", "jax._src", "orbax", "etils"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    path = pathlib.Path(cache) if cache is not None else cache_dir()
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", CACHE_MIN_COMPILE_S)
    logging.getLogger("cpgrl_jax").info("JAX compilation cache: %s ($%s)", path, CACHE_ENV)


def add_training_args(parser: argparse.ArgumentParser, default_preset: str,
                      task_defaults: Mapping[str, Any] | None = None) -> None:
    """Arguments common to train_flat and train_gap.

    ``task_defaults``: PPOConfig fields the task trains with in place of the preset's (train_gap's
    GAP_PPO_DEFAULTS); --distribution and --ppo override them.
    """
    task_defaults = dict(task_defaults or {})
    parser.set_defaults(ppo_task_defaults=task_defaults, default_preset=default_preset)
    parser.add_argument("--robot", default="go1", choices=sorted(ROBOTS), help="robot (mjcf/<robot>/)")
    parser.add_argument("--setup", default="ours", choices=SETUPS,
                        help="named setup (cpgrl_jax.setups): ours (every config's default) or authors (the "
                             "study authors' training choices, with the 'authors' PPO preset)")
    parser.add_argument("--passive_joints", default=None, choices=PASSIVE_JOINT_SOURCES,
                        help="the leg joints' passive damping, friction and armature: the robot's URDF's (default: "
                             "A1 none, Go1 0.01 N m s/rad and 0.2 N m) or the MJCF's (2 / 0.2 N m / 0.01 kg m^2)")
    parser.add_argument("--preset", default=None, choices=sorted(presets.PRESETS),
                        help=f"PPO hyperparameters: Supplementary Table 2 (pybullet) or 3 (isaacgym), or the "
                             f"authors' rsl_rl run of Table 3 (authors); default {default_preset}, with --setup "
                             f"authors: authors" + (f"; this task changes {task_defaults}" if task_defaults else ""))
    parser.add_argument("--distribution", default=None, choices=presets.DISTRIBUTIONS,
                        help="policy distribution (default: "
                             + task_defaults.get("distribution", "the preset's, tanh_normal")
                             + "; see PPOConfig.distribution)")
    parser.add_argument("--num_envs", type=int, default=None, help="parallel environments (default: the preset's)")
    parser.add_argument("--num_timesteps", type=float, default=None, help="training samples (default: the preset's)")
    parser.add_argument("--num_evals", type=int, default=None, help="checkpoints/progress reports (default: preset's)")
    parser.add_argument("--episode_length", type=int, default=None,
                        help=f"policy steps per episode (100 Hz; default {DEFAULT_EPISODE_LENGTH}, the setup's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ppo", nargs="+", default=[], metavar="FIELD=VALUE",
                        help="other PPOConfig fields, e.g. --ppo entropy_cost=0.003 learning_rate=3e-4 "
                             "(presets.parse_overrides; the fields above have their own flags)")
    parser.add_argument("--out", default=None, help="run directory (default: runs/<task>_<robot>_...)")
    parser.add_argument("--resume", action="store_true", help="continue from the latest checkpoint in --out")
    parser.add_argument("--allow_config_change", action="store_true",
                        help="with --resume: go on although this command's env or PPO config differs from the "
                             "checkpoint's (refused otherwise, naming the fields); recorded in the metadata")
    parser.add_argument("--init_from", default=None, metavar="POLICY",
                        help="start a new run from this policy's (a checkpoint's, or a shipped policy's name) "
                             "parameters, e.g. to fine-tune "
                             "it under other reward weights; needs the same networks, --obs and action size; "
                             "samples count from 0")
    default = Cadence()
    parser.add_argument("--eval_share", type=float, default=default.eval_share, metavar="FRACTION",
                        help="most share of the training wall time spent in brax's evaluations, compilation "
                             "included (default %(default)s; 1: an evaluation at every report and at step 0, "
                             "brax's cadence; training.cadence)")
    parser.add_argument("--checkpoint_minutes", type=float, default=default.checkpoint_s / 60.0, metavar="MINUTES",
                        help="wall time between checkpoints (default %(default)g; 0: at every report); the last "
                             "report and a --time_limit stop always save one")
    parser.add_argument("--snapshot_samples", type=float, default=0, metavar="SAMPLES",
                        help="keep the policy every this many samples in <out>/snapshots/<step>/ (never deleted; to "
                             "score the run along its training); default 0: none")
    parser.add_argument("--final_eval", action="store_true",
                        help="also run brax's evaluation at the end of training (the script evaluates the final "
                             "policy itself)")
    parser.add_argument("--time_limit", type=float, default=None, metavar="SECONDS",
                        help="stop at the last checkpoint that leaves another interval inside this wall time "
                             f"(e.g. a batch-job limit) with exit status {EXIT_INCOMPLETE}; rerun with --resume "
                             "to go on")
    parser.add_argument("--tensorboard", action="store_true",
                        help="also write TensorBoard event files to <out>/tensorboard (same scalars as metrics.csv)")
    parser.add_argument("--wandb", action="store_true",
                        help="also log to Weights & Biases (needs pip install wandb; WANDB_MODE=offline without network)")
    parser.add_argument("--wandb_project", default="cpgrl-jax", help="wandb project for --wandb")
    parser.add_argument("--coordinator", default=None, help="ADDR:PORT of process 0 for multi-host training")
    parser.add_argument("--num_processes", type=int, default=None, help="processes (hosts) in a multi-host run")
    parser.add_argument("--process_id", type=int, default=None, help="this process's rank in a multi-host run")


def init_distributed(args: argparse.Namespace) -> None:
    """Calls ``jax.distributed.initialize`` when --coordinator (or JAX's own env variables) asks for it.

    Must run before any other JAX call. Brax PPO then spreads ``num_envs`` over every device of
    every process; only process 0 writes logs and checkpoints. A second call in the same process (e.g.
    the next run of a sweep) does nothing.
    """
    import jax

    if args.coordinator is None and args.num_processes is None:
        return
    if jax.distributed.is_initialized():
        return
    if args.coordinator is None or args.num_processes is None or args.process_id is None:
        raise ValueError("multi-host training needs all of --coordinator, --num_processes and --process_id")
    if not 0 <= args.process_id < args.num_processes:
        raise ValueError(f"--process_id must be in [0, {args.num_processes}), got {args.process_id}")
    # Process 0 evaluates and writes after training while the others wait in the shutdown barrier at exit:
    # give it an hour (JAX's default is 5 minutes).
    jax.distributed.initialize(coordinator_address=args.coordinator, num_processes=args.num_processes,
                               process_id=args.process_id, shutdown_timeout_seconds=SHUTDOWN_TIMEOUT_S)


def is_main_process() -> bool:
    """True unless this is a non-zero process of a ``jax.distributed`` run (the one that writes outputs).

    Does not initialise a JAX backend when ``jax.distributed`` was not initialised, so it is safe to call
    before ``init_distributed``.
    """
    import jax

    return not jax.distributed.is_initialized() or jax.process_index() == 0


def cadence_from_args(args: argparse.Namespace) -> Cadence:
    """The training cadence of --eval_share, --checkpoint_minutes, --final_eval and --snapshot_samples
    (``training.cadence``); --eval_share 1 evaluates at every report, the untrained policy's included (brax's
    cadence)."""
    minutes = validation.require_float("--checkpoint_minutes", args.checkpoint_minutes, low=0.0)
    share = validation.require_float("--eval_share", args.eval_share, low=0.0, high=1.0)
    snapshots = validation.count_from_float("--snapshot_samples", args.snapshot_samples, least=0)
    return Cadence(eval_share=share, checkpoint_s=60.0 * minutes, initial_eval=share >= 1.0,
                   final_eval=args.final_eval, snapshot_samples=snapshots)


OWN_FLAGS = frozenset({"seed", "episode_length", "distribution", "num_timesteps", "num_evals", "num_envs"})
"""PPOConfig fields set by their own flags of ``add_training_args``, not through --ppo."""


def ppo_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """PPOConfig fields replacing the preset's: the task's defaults, then --distribution and --ppo
    (``presets.parse_overrides``). ValueError for a --ppo field in OWN_FLAGS."""
    parsed = presets.parse_overrides(args.ppo)
    own_flag = sorted(set(parsed) & OWN_FLAGS)
    if own_flag:
        raise ValueError(f"--ppo {', '.join(own_flag)}: use the --{own_flag[0]} flag instead")
    overrides = dict(args.ppo_task_defaults)
    if args.distribution is not None:
        overrides["distribution"] = args.distribution
    return {**overrides, **parsed}


def preset_name(args: argparse.Namespace) -> str:
    """--preset, else the script's default (``add_training_args``' default_preset, or a setup's)."""
    return args.preset or args.default_preset


def episode_length(args: argparse.Namespace, setup_default: int = DEFAULT_EPISODE_LENGTH) -> int:
    """--episode_length, else the setup's episode length."""
    return args.episode_length if args.episode_length is not None else setup_default


def ppo_config_from_args(args: argparse.Namespace) -> presets.PPOConfig:
    """The preset with ``ppo_overrides`` and --num_envs/--num_timesteps/--num_evals/--seed/--episode_length
    applied (batches rescaled to --num_envs unless --ppo sets batch_size)."""
    overrides = ppo_overrides(args)
    overrides.update(seed=args.seed, episode_length=episode_length(args))
    if args.num_timesteps is not None:
        overrides["num_timesteps"] = validation.count_from_float("--num_timesteps", args.num_timesteps)
    if args.num_evals is not None:
        overrides["num_evals"] = args.num_evals
    if args.num_envs is not None:
        return presets.scale_to_num_envs(preset_name(args), args.num_envs, **overrides)
    return presets.make_ppo_config(preset_name(args), **overrides)


def fixed_by_setup(parser: argparse.ArgumentParser, args: argparse.Namespace, names: Sequence[str]) -> None:
    """Raises ValueError naming the first of ``names`` (argument dests) given a non-default value: flags that
    a named setup fixes."""
    for name in names:
        if getattr(args, name) != parser.get_default(name):
            raise ValueError(f"--{name} is fixed by --setup {args.setup}; leave it out (or use --setup ours)")


def training_setup(args: argparse.Namespace, env_config_from_args: Callable[[argparse.Namespace], Any]):
    """``init_distributed``, ``setup`` and the (env config, PPO config) of a training script.

    Returns None after printing the error when an argument is invalid (the script exits with 2).
    """
    try:
        if args.time_limit is not None:
            validation.require_float("--time_limit", args.time_limit, low=0.0, open_low=True)
        cadence_from_args(args)  # refused before any JAX work
        init_distributed(args)
        setup()
        return with_physics_args(args, env_config_from_args(args)), ppo_config_from_args(args)
    except USAGE_ERRORS as err:
        usage_error(err)
        return None


def with_physics_args(args: argparse.Namespace, env_config: Any) -> Any:
    """``env_config`` with --passive_joints applied (unchanged without it)."""
    if getattr(args, "passive_joints", None) is None:
        return env_config
    physics = dataclasses.replace(env_config.physics, passive_joints=args.passive_joints)
    return dataclasses.replace(env_config, physics=physics)


def finished_status(result: Any) -> int:
    """A training script's exit status from ``train_and_summarize``'s (or a whole task's) result: 0 when the run
    is done (or on a process that does not write), EXIT_INCOMPLETE when --time_limit stopped it (None on the
    process that writes)."""
    return 0 if result is not None or not is_main_process() else EXIT_INCOMPLETE


def train_and_summarize(args: argparse.Namespace, env: Any, env_config: Any,
                        ppo_cfg: presets.PPOConfig, out: pathlib.Path, eval_env: Any = None):
    """Trains (``training.train``; brax evaluates in ``eval_env``, ``env`` if None), logs the totals and writes
    ``train_summary.json``.

    Returns the TrainResult on the process that writes outputs when the run is complete (so the
    caller evaluates it), else None (another process of a multi-host run, or --time_limit hit:
    ``finished_status`` tells them apart).
    """
    import dataclasses

    from cpgrl_jax.training.train import train

    log = logging.getLogger(f"train_{env.env_name}")
    with scalar_loggers(args, out, {"env": dataclasses.asdict(env_config), "ppo": ppo_cfg.to_dict()}) as loggers:
        result = train(env, ppo_cfg, out, eval_env=eval_env, resume=args.resume, env_name=env.env_name,
                       env_config=dataclasses.asdict(env_config), time_limit_s=args.time_limit,
                       init_from=policy_path(args.init_from), loggers=loggers,
                       allow_config_change=getattr(args, "allow_config_change", False),
                       cadence=cadence_from_args(args))
    log.info("trained %d samples in %.1f s (this call %.1f s); policy at %s", result.num_samples,
             result.total_wall_time_s, result.wall_time_s, result.policy_path)
    if not is_main_process():  # multi-host: process 0 writes the summary and evaluates.
        return None
    summary = {"num_samples": result.num_samples, "total_wall_time_s": result.total_wall_time_s,
               "complete": result.complete, "final_metrics": dict(result.final_metrics)}
    if args.init_from:
        summary["init_from"] = str(args.init_from)
    write_json(summary, out / "train_summary.json")
    if not result.complete:
        log.info("stopped at the time limit after %d of %d samples; rerun with --resume to go on",
                 result.num_samples, ppo_cfg.num_timesteps)
        return None
    return result


def policy_path(name_or_path: str | None) -> pathlib.Path | None:
    """A --policy / --init_from argument as a checkpoint directory: a shipped policy's name
    (``cpgrl_jax.pretrained``) or a path; None stays None."""
    if name_or_path is None:
        return None
    from cpgrl_jax import pretrained

    return pretrained.resolve(name_or_path)


@contextlib.contextmanager
def scalar_loggers(args: argparse.Namespace, out: pathlib.Path, config: Mapping[str, Any]):
    """The TensorBoard / wandb loggers that --tensorboard / --wandb ask for (none on processes that do not write),
    closed on exit (``cpgrl_jax.training.loggers``)."""
    from cpgrl_jax.training.loggers import close_all, make_loggers

    wanted = getattr(args, "tensorboard", False), getattr(args, "wandb", False)
    loggers = []
    if any(wanted) and is_main_process():
        loggers = make_loggers(out, tensorboard=wanted[0], wandb=wanted[1],
                               wandb_project=getattr(args, "wandb_project", "cpgrl-jax"), config=config)
    try:
        yield loggers
    finally:
        close_all(loggers)


def time_for_next_call(time_limit: float | None, elapsed: float, first_interval_s: float | None) -> float | None:
    """Seconds of ``time_limit`` left for another training call (None: no limit), or 0 when they would not cover it.

    The training loop checks its limit only after an interval, so a call started with less time than its first
    interval (setup, compilation, the first evaluation, one interval) overruns the limit; the call before it
    measured that cost (``TrainResult.first_interval_s``; None when there was none or it trained nothing).
    """
    if time_limit is None:
        return None
    left = time_limit - elapsed
    return left if left > 0 and left >= (first_interval_s or 0.0) else 0.0


def write_rows(rows: Sequence[dict], out_dir: pathlib.Path, name: str, title: str) -> pathlib.Path:
    """Writes rows as ``<name>.csv`` and a Markdown table ``<name>.md``; returns the .md path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    with open(out_dir / f"{name}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    fmt = lambda v: f"{v:.3f}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = [f"## {title}", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(fmt(r[k]) for k in keys) + " |" for r in rows]
    path = out_dir / f"{name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def write_json(obj: Any, path: pathlib.Path) -> None:
    path.write_text(json.dumps(obj, indent=2, default=str) + "\n")
