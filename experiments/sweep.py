"""Run a grid of training configurations one after another and collect their results in one table.

Every run is a call of ``experiments.train_flat.main`` or ``experiments.train_gap.main`` with a built argument
list, into its own directory ``<out>/<run name>/``. Arguments this script does not know (``--num_envs``,
``--num_timesteps``, ``--eval_episodes``, ``--preset``, ...) are passed on unchanged to every run.

Examples:
  python -m experiments.sweep --task flat --gaits walk trot --seeds 0 1 --out runs/sweep_flat --dry_run
  python -m experiments.sweep --task flat --gaits walk trot --seeds 0 1 --out runs/sweep_flat --num_envs 4096
  python -m experiments.sweep --task gap --viability zero low medium high --force low --power low \\
      --obs blind features heightmap lidar --out runs/sweep_gap --resume

Resume: with ``--resume`` finished runs (those holding ``sweep_done.json``) are skipped and unfinished ones
continue from their latest checkpoint, so the same command can be repeated until the sweep is done. Without
``--resume`` the sweep refuses to start when a planned run directory is not empty. A run is done only when its
script exited 0 (trained to the end and evaluated); ``--time_limit SECONDS`` covers the whole sweep: each run is
given what is left of it, a run it stops is not done, the sweep stops there (later runs not started) and exits
with status 3 (``common.EXIT_INCOMPLETE``); repeat the command with ``--resume`` to go on.

Writes into --out: one directory per run (see train_flat / train_gap), ``sweep_plan.json`` (the runs and their
argument lists) and ``sweep.csv`` / ``sweep.md``: one row per row of each run's evaluation table (``eval.csv``
for flat runs, ``gap_eval.csv`` for gap runs), with the run's grid values and ``train_summary.json`` in front.
Multi-host: pass --coordinator/--num_processes/--process_id (forwarded to every run); only process 0 writes.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import json
import logging
import pathlib
import shlex
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from cpgrl_jax import rewards, validation
from cpgrl_jax.cpg import COUPLINGS
from cpgrl_jax.envs.gap import OBSERVATIONS
from cpgrl_jax.robots import ROBOTS
from experiments import common

_LOG = logging.getLogger("sweep")

DONE_FILE = "sweep_done.json"
SUMMARY_FILE = "train_summary.json"
EVAL_TABLES = {"flat": "eval.csv", "gap": "gap_eval.csv"}
MODULES = {"flat": "experiments.train_flat", "gap": "experiments.train_gap"}
_SUMMARY_METRICS = ("eval/episode_reward", "eval/episode_reward_std")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlannedRun:
    """One run of the sweep.

    Attributes:
      name: directory name under --out, built from the grid values.
      grid: grid axis -> value of this run (the sweep table's first columns).
      argv: argument list for the task script's ``main`` (``--resume`` added when resuming).
      run_dir: ``<out>/<name>``.
    """

    name: str
    grid: dict[str, Any]
    argv: tuple[str, ...]
    run_dir: pathlib.Path

    def status(self) -> str:
        """'done' (finished), 'partial' (has files, not finished) or 'new'.

        Done needs ``sweep_done.json`` and no ``train_summary.json`` (of the run or of its whole-range phase)
        that says the training is incomplete (a done file an older sweep wrote after a --time_limit stop).
        """
        summaries = [self.run_dir / SUMMARY_FILE, self.run_dir / "full_range" / SUMMARY_FILE]
        if (self.run_dir / DONE_FILE).is_file() and all(_complete(p) for p in summaries):
            return "done"
        if self.run_dir.is_dir() and any(self.run_dir.iterdir()):
            return "partial"
        return "new"


def _complete(summary: pathlib.Path) -> bool:
    """False when the train_summary.json at ``summary`` exists and says the run is incomplete (or is unreadable)."""
    if not summary.is_file():
        return True
    try:
        return bool(json.loads(summary.read_text()).get("complete", True))
    except (OSError, ValueError):
        return False


def parse_args(argv: Sequence[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    """Sweep arguments and the remaining ones, which go to every run."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                     allow_abbrev=False)  # so a forwarded --seed is not read as --seeds
    parser.add_argument("--task", required=True, choices=sorted(MODULES), help="which training script to sweep")
    parser.add_argument("--out", required=True, help="sweep directory (one sub-directory per run)")
    parser.add_argument("--robots", nargs="+", default=["go1"], choices=sorted(ROBOTS), help="robots")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--gaits", nargs="+", default=["trot"], choices=COUPLINGS, help="flat: CPG couplings")
    for term, default in (("viability", "high"), ("force", "low"), ("power", "low")):
        parser.add_argument(f"--{term}", nargs="+", default=[default], choices=rewards.WEIGHT_LEVELS,
                            help=f"gap: r2 {term} weight levels (default {default})")
    parser.add_argument("--obs", nargs="+", default=["heightmap"], choices=OBSERVATIONS,
                        help="gap: observations")
    parser.add_argument("--resume", action="store_true", help="skip finished runs, continue unfinished ones")
    parser.add_argument("--dry_run", action="store_true", help="print the planned runs and exit")
    parser.add_argument("--time_limit", type=float, default=None, metavar="SECONDS",
                        help="wall time for the whole sweep: each run gets what is left of it (its own --time_limit); "
                             f"the sweep stops at the first run it stops, with exit status {common.EXIT_INCOMPLETE}")
    parser.add_argument("--coordinator", default=None, help="multi-host: ADDR:PORT of process 0 (forwarded)")
    parser.add_argument("--num_processes", type=int, default=None, help="multi-host: processes (forwarded)")
    parser.add_argument("--process_id", type=int, default=None, help="multi-host: this rank (forwarded)")
    args, passthrough = parser.parse_known_args(argv)
    if args.time_limit is not None:
        validation.require_float("--time_limit", args.time_limit, low=0.0, open_low=True)
    for reserved in ("--out", "--seed", "--robot", "--gait", "--obs", "--resume", "--time_limit"):
        if any(a == reserved or a.startswith(reserved + "=") for a in passthrough):
            raise ValueError(f"{reserved} is set by the sweep for every run; use the sweep's own grid "
                             "arguments (--robots, --seeds, --gaits, --obs, ...) instead.")
    return args, passthrough


def plan_runs(args: argparse.Namespace, passthrough: Sequence[str]) -> list[PlannedRun]:
    """The grid of runs, in the order they are trained (seeds innermost).

    Args:
      args: parsed sweep arguments.
      passthrough: arguments passed on unchanged to every run.

    Returns:
      One PlannedRun per grid point.
    """
    out = pathlib.Path(args.out)
    if args.task == "flat":
        axes = {"robot": args.robots, "gait": args.gaits, "seed": args.seeds}
        naming = lambda g: f"{g['robot']}_{g['gait']}_seed{g['seed']}"  # noqa: E731
        flags = lambda g: ["--robot", g["robot"], "--gait", g["gait"], "--seed", str(g["seed"])]  # noqa: E731
    else:
        axes = {"robot": args.robots, "obs": args.obs, "viability": args.viability, "force": args.force,
                "power": args.power, "seed": args.seeds}
        naming = lambda g: (f"{g['robot']}_{g['obs']}_v{g['viability']}_f{g['force']}_p{g['power']}"  # noqa: E731
                            f"_seed{g['seed']}")
        flags = lambda g: ["--robot", g["robot"], "--obs", g["obs"], "--viability", g["viability"],  # noqa: E731
                           "--force", g["force"], "--power", g["power"], "--seed", str(g["seed"])]
    distributed = []
    for name in ("coordinator", "num_processes", "process_id"):
        if getattr(args, name) is not None:
            distributed += [f"--{name}", str(getattr(args, name))]
    runs = []
    for values in itertools.product(*axes.values()):
        grid = dict(zip(axes, values))
        name = naming(grid)
        run_dir = out / name
        argv = [*flags(grid), "--out", str(run_dir), *distributed, *passthrough]
        runs.append(PlannedRun(name=name, grid=grid, argv=tuple(argv), run_dir=run_dir))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ValueError(f"the grid repeats a configuration (runs {sorted(n for n in set(names) if names.count(n) > 1)}"
                         "); list every grid value once.")
    return runs


def _read_csv(path: pathlib.Path) -> list[dict[str, Any]]:
    with path.open(newline="") as f:
        return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _number(text: str) -> Any:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return text
    return int(value) if value.is_integer() and "." not in text and "e" not in text.lower() else value


def collect(task: str, runs: Sequence[PlannedRun]) -> list[dict[str, Any]]:
    """One row per evaluation row of every run (one row with empty eval columns if a run has none).

    Args:
      task: 'flat' or 'gap' (selects the evaluation table's file name).
      runs: the planned runs.

    Returns:
      Rows with columns run, status, the grid values, num_samples, train_wall_time_s, final training metrics,
      then the evaluation table's columns; every row has every column ('' where a run has no value).
    """
    rows = []
    for run in runs:
        head: dict[str, Any] = {"run": run.name, "status": run.status(), **run.grid}
        summary_path = run.run_dir / SUMMARY_FILE
        if summary_path.is_file():
            summary = json.loads(summary_path.read_text())
            head["num_samples"] = summary.get("num_samples", "")
            head["train_wall_time_s"] = summary.get("total_wall_time_s", "")
            final = summary.get("final_metrics", {})
            for key in _SUMMARY_METRICS:
                head[f"final_{key.split('/')[-1]}"] = final.get(key, "")
        eval_path = run.run_dir / EVAL_TABLES[task]
        eval_rows = _read_csv(eval_path) if eval_path.is_file() else []
        clash = set(head) & {k for r in eval_rows for k in r}
        rows += [{**head, **{(f"eval_{k}" if k in clash else k): v for k, v in r.items()}}
                 for r in eval_rows] or [head]
    columns = list(dict.fromkeys(k for r in rows for k in r))
    return [{k: r.get(k, "") for k in columns} for r in rows]


def _main_fn(task: str) -> Callable[[Sequence[str]], int]:
    if task == "flat":
        from experiments import train_flat  # pylint: disable=import-outside-toplevel

        return train_flat.main
    from experiments import train_gap  # pylint: disable=import-outside-toplevel

    return train_gap.main


def _command(task: str, argv: Sequence[str]) -> str:
    return shlex.join(["python", "-m", MODULES[task], *argv])


def run_sweep(args: argparse.Namespace, runs: Sequence[PlannedRun]) -> int:
    """Trains the runs that are not done, then writes the sweep table.

    Returns 0 if every run is done, common.EXIT_INCOMPLETE when --time_limit stopped the sweep (no run failed
    before), else 1.
    """
    t_start = time.monotonic()
    out = pathlib.Path(args.out)
    used = [r for r in runs if r.status() != "new"]
    if used and not args.resume:
        raise ValueError(f"{len(used)} planned run director{'y' if len(used) == 1 else 'ies'} already hold files "
                         f"(e.g. {used[0].run_dir}); pass --resume to continue the sweep, or use another --out.")
    main_fn = _main_fn(args.task)
    if common.is_main_process():
        out.mkdir(parents=True, exist_ok=True)
        common.write_json({"task": args.task, "runs": [{"name": r.name, "grid": r.grid, "argv": list(r.argv)}
                                                      for r in runs]}, out / "sweep_plan.json")
    failed, stopped = [], False
    for index, run in enumerate(runs, 1):
        if run.status() == "done":
            _LOG.info("[%d/%d] %s: done, skipped", index, len(runs), run.name)
            continue
        argv = [*run.argv, *(["--resume"] if args.resume else [])]
        if args.time_limit is not None:
            left = args.time_limit - (time.monotonic() - t_start)
            if left <= 0:
                _LOG.info("--time_limit reached: %s and the runs after it are not started", run.name)
                stopped = True
                break
            argv += ["--time_limit", repr(left)]
        _LOG.info("[%d/%d] %s: %s", index, len(runs), run.name, _command(args.task, argv))
        t0 = time.monotonic()
        try:
            rc = main_fn(argv)
        except Exception:  # pylint: disable=broad-exception-caught
            _LOG.error("run %s raised:\n%s", run.name, traceback.format_exc())
            rc = -1
        if rc == common.EXIT_INCOMPLETE:  # --time_limit stopped it: not done, and the sweep's time is up
            _LOG.info("run %s stopped at the time limit (not done); rerun the sweep with --resume to go on", run.name)
            stopped = True
            break
        if rc:
            _LOG.error("run %s failed (exit status %s); continuing with the next run", run.name, rc)
            failed.append(run.name)
        elif common.is_main_process():
            common.write_json({"argv": argv, "wall_time_s": time.monotonic() - t0}, run.run_dir / DONE_FILE)
    if common.is_main_process():
        rows = collect(args.task, runs)
        path = common.write_rows(rows, out, "sweep", f"sweep over {len(runs)} {args.task} runs")
        _LOG.info("sweep table: %s and %s", path.with_suffix(".csv"), path)
    if failed:
        _LOG.error("%d run(s) failed: %s", len(failed), ", ".join(failed))
        return 1
    return common.EXIT_INCOMPLETE if stopped else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    try:
        args, passthrough = parse_args(argv)
        runs = plan_runs(args, passthrough)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    if args.dry_run:
        print(f"{len(runs)} {args.task} runs into {args.out}:")
        for index, run in enumerate(runs, 1):
            print(f"[{index}/{len(runs)}] {run.status():7s} {run.name}")
            print(f"    {_command(args.task, [*run.argv, *(['--resume'] if args.resume else [])])}")
        return 0
    try:
        common.init_distributed(args)  # once for all runs (train_flat's own call then does nothing).
        common.setup()
        return run_sweep(args, runs)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)


if __name__ == "__main__":
    sys.exit(main())
