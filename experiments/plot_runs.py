"""Plot training metrics of several runs against samples, from their metrics.csv files.

Examples:
  python -m experiments.plot_runs runs/gap_a runs/gap_b --out runs/compare.png
  python -m experiments.plot_runs runs/abl/train_authors --authors_log --x updates \\
      --metrics train/episode_reward train/avg_episode_length training/learning_rate --out curve.png
  python -m experiments.plot_runs runs/a runs/b --labels "entropy 0.01" "entropy 0.001" \\
      --metrics training/policy_dist_mean_std eval/episode_gaps_crossed eval/episode_fall --out fig.png

Each run directory is one written by train_flat / train_gap / gap_study (its ``metrics.csv``: a row per
report). Empty cells (training metrics of the row at step 0) are left out of the curves.
"""

from __future__ import annotations

import argparse
import csv
import math
import pathlib
import sys

from experiments import common

DEFAULT_METRICS = ("eval/episode_reward", "eval/avg_episode_length", "eval/episode_fall",
                   "training/policy_dist_mean_std", "training/kl_mean", "training/learning_rate")
"""Columns plotted without --metrics (every training run writes them)."""


AUTHORS_LABEL = "authors' run (their log)"
AUTHORS_METRICS = ("train/episode_reward", "train/avg_episode_length", "training/learning_rate",
                   "training/policy_dist_mean_std")
"""metrics.csv columns the authors' log has (``setups.AUTHORS_LOG_COLUMNS``); NaN in their curve for the others."""


def authors_run(metrics, x: str) -> dict[str, list[float]]:
    """The authors' training log as a run of ``plot_training_curves`` (``step`` in samples, or updates)."""
    from cpgrl_jax import setups  # pylint: disable=import-outside-toplevel

    log = setups.authors_training_log()
    steps = log["updates"] if x == "updates" else log["step"]
    nan = [math.nan] * len(steps)
    return {"step": list(steps), **{name: list(log[name]) if name in log else nan for name in metrics}}


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="run directories (each with a metrics.csv)")
    parser.add_argument("--labels", nargs="+", default=None, help="legend labels, one per run (default: run names)")
    parser.add_argument("--metrics", nargs="+", default=list(DEFAULT_METRICS), help="metrics.csv columns")
    parser.add_argument("--x", default="samples", choices=("samples", "updates"),
                        help="horizontal axis: samples, or PPO updates (each run's from its checkpoint's PPO config)")
    parser.add_argument("--authors_log", action="store_true",
                        help="add the study authors' published training run (cpgrl_jax.setups.authors_training_log: "
                             + ", ".join(AUTHORS_METRICS) + ")")
    parser.add_argument("--out", required=True, help="output PNG path")
    return parser.parse_args(argv)


def samples_per_update(run_dir: pathlib.Path) -> int:
    """Samples per PPO update of a training run, from its final policy's or newest checkpoint's PPO config.

    Raises:
      FileNotFoundError: the run has neither.
    """
    from cpgrl_jax.training import checkpoint, presets  # pylint: disable=import-outside-toplevel

    run_dir = pathlib.Path(run_dir)
    path = run_dir / checkpoint.POLICY_DIR
    if not path.is_dir():
        path = checkpoint.latest_checkpoint(run_dir)
    if path is None:
        raise FileNotFoundError(f"{run_dir} has no policy/ or checkpoint to read its PPO config from (needed by --x "
                                "updates)")
    return presets.PPOConfig.from_dict(checkpoint.load_metadata(path).ppo_config).samples_per_update


def read_metrics(run_dir: pathlib.Path) -> dict[str, list[float]]:
    """Column name -> values of ``run_dir/metrics.csv`` (empty cells as NaN).

    Raises:
      FileNotFoundError: no metrics.csv. ValueError: an empty file or a non-numeric cell.
    """
    path = pathlib.Path(run_dir) / "metrics.csv"
    if not path.is_file():
        raise FileNotFoundError(f"no metrics.csv in {run_dir}")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows")
    try:
        return {name: [float(r[name]) if r[name] not in ("", None) else math.nan for r in rows] for name in rows[0]}
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from err


def main(argv=None) -> int:
    args = parse_args(argv)
    from cpgrl_jax.viz.plots import plot_training_curves

    labels = args.labels or [pathlib.Path(r).name for r in args.runs]
    try:
        if len(labels) != len(args.runs):
            raise ValueError(f"--labels gives {len(labels)} labels for {len(args.runs)} runs")
        if len(set(labels)) != len(labels):
            raise ValueError(f"labels must differ, got {labels} (pass --labels)")
        runs = {label: read_metrics(pathlib.Path(run)) for label, run in zip(labels, args.runs)}
        if args.x == "updates":
            for label, run in zip(labels, args.runs):
                per_update = samples_per_update(pathlib.Path(run))
                runs[label]["step"] = [step / per_update for step in runs[label]["step"]]
        if args.authors_log:
            runs[AUTHORS_LABEL] = authors_run(args.metrics, args.x)
        plot_training_curves(runs, args.metrics, args.out,
                             x_label="PPO updates" if args.x == "updates" else "samples (millions)",
                             x_scale=1.0 if args.x == "updates" else 1e6)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
