"""Which of the authors' training choices makes the trot -> pronk transition emerge at gaps? (issue 51)

Trains the gap task in the authors' setup (``--setup authors``, A1) and, for each switch named, the same setup with
that one choice turned back to ours (``train_gap --without SWITCH``; the switches are ``cpgrl_jax.setups``'s), then
scores every policy, and the authors' own published policy (variant ``deeptransition``), on the authors' course
(its first 12 gaps, 20 s) and on random courses of 0.25 and 0.30 m gaps, at 1.0 and 1.3 m/s (the same courses for
every variant, whatever it trained on; ``--eval_on grouped`` adds random courses shaped like theirs):

* success (with its Wilson 95% interval over the episodes), gaps crossed, falls, cost of transport;
* gaits in 0.4 s windows ending at gap crossings vs windows away from gaps, by the footfall classifier and by the
  CPG phases (``gait.classify_phases``), and all-four-feet flights of at least 50 ms near vs away;
* the CPG inputs' smoothness (share of steps with |a| >= 0.99, mean |a_t - a_t-1|).

Variants ``with_<idea>[+<idea>]`` add ideas of ours to the authors' setup instead (``train_gap --with``;
``setups.GAP_IDEAS``: ``grouped_courses``, random courses shaped like theirs; ``mixed_courses``, their course in half
the episodes and those in the other half; ``smooth_actions``, penalties on bang-bang CPG inputs), for when no switch
of theirs shows the transition; ``with_<idea>_without_<switch>[+<switch>]`` keeps the idea and turns switches back
(the ablation of a setup that needs an idea of ours). Any trained variant takes a ``_viability_<level>`` suffix (the
viability sweep) and then a ``_seed_<n>`` suffix (another PPO seed). Training keeps the policy every
``--snapshot_samples`` (500 updates by default) in ``train_<variant>/snapshots/<samples>/``; with ``--evaluate``,
``<variant>@<samples>`` scores that snapshot (the gait along training: a gait can come and go). Policies act with
their mean action, as in the authors' play script; ``--sampled`` scores them acting with sampled actions, as in
training.

``transition`` (the issue's bar, computed per variant over both courses and speeds): trot in at least half of the
windows away from gaps (either classifier), pronk or a flight in at least 30% of the windows at crossings of gaps of
at least 0.30 m (``GapGaitConfig.wide_gap``) and at least three times as often as away, at most 20% of the steps
saturated. The verdicts give the trot away and the leap at wide crossings with a 95% interval over the episodes
their windows come from (bootstrap: one episode's windows are not independent), as ``<column>_low`` / ``_high``.

Examples:
  python -m experiments.transition_ablation --variants authors without_action_noise --out runs/abl \\
      --resume --time_limit 540      # the authors' 2048 envs x 3000 updates (1.47e8 samples) per variant
  python -m experiments.transition_ablation --variants deeptransition authors without_action_noise \\
      --evaluate --out results/transition_ablation
  python -m experiments.transition_ablation --variants authors_viability_zero authors_viability_low \\
      authors_viability_medium --out runs/abl --resume   # the viability sweep (authors = high)
  python -m experiments.transition_ablation --variants with_grouped_courses with_smooth_actions --out runs/abl --resume
  python -m experiments.transition_ablation --variants with_smooth_actions_without_reward \
      with_smooth_actions_viability_low --out runs/abl --resume
  python -m experiments.transition_ablation --evaluate --variants with_mixed_courses+smooth_actions@128679936 \
      with_mixed_courses+smooth_actions --out runs/abl    # a snapshot its run kept (snapshots/128679936/: 2618
      # updates) beside its final policy
  python -m experiments.transition_ablation --quick --variants authors deeptransition --out /tmp/ablation

Training is resumable: repeat the command with --resume until every variant is trained (``--time_limit`` ends a
call cleanly at a checkpoint, and the command exits with status 3 while a variant is left to train); the evaluation
runs once all variants are trained, or with --evaluate, which never trains and scores the finished runs (with
--unfinished also the policies that unfinished runs' last calls saved), and writes
ablation.csv/.md, gaits.csv/.md, verdicts.csv/.md (the issue's bar per variant, and ``phase_shift_<course>``: how
far the legs' touchdown phases at crossings lie from those away, ``gaps.phase_shift``), course plots per variant
and report.md into --out. Each variant's score is kept in
evaluations/<variant>.json and reused while its policy, the evaluation settings and the code stay the same
(--rescore scores again).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import logging
import math
import pathlib
import shlex
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from cpgrl_jax import setups
from cpgrl_jax.training import presets
from experiments import common
from experiments.ablation_variants import (DEEPTRANSITION, VIABILITY, WITHOUT, is_published, split_seed,
                                           split_step, split_viability, variant_ideas, variant_switches)

_LOG = logging.getLogger("transition_ablation")

QUICK_PPO = ["--num_envs", "16", "--num_timesteps", "3072", "--num_evals", "2", "--episode_length", "100",
             "--ppo", "batch_size=4",
             "num_minibatches=4", "unroll_length=8", "num_eval_envs=4", "policy_hidden_layer_sizes=32",
             "value_hidden_layer_sizes=32"]
"""--quick training sizes (CPU smoke test; the policies learn nothing)."""
QUICK_SNAPSHOTS = "1536"
"""--quick runs' snapshot interval: one snapshot at the first of their two reports."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Bar:
    """The issue's bar for "the transition emerges" (fractions): the gait part (``verdict``) and the courses the
    policy must still cross (``course_verdict``), success at every scored speed."""

    trot_away: float = 0.5
    pronk_near: float = 0.3  # of the crossings of gaps >= GapGaitConfig.wide_gap (0.30 m): the 0.30-0.35 m ones
    ratio: float = 3.0
    max_saturation: float = 0.2
    authors_success: float = 0.9
    random_success: tuple[tuple[float, float], ...] = ((0.25, 0.9), (0.30, 0.7))  # (gap width m, least success)


SNAPSHOT_UPDATES = 500
"""PPO updates between a training run's policy snapshots, by default (6 in the authors' 3000)."""


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", nargs="+", default=["authors", *(WITHOUT + s for s in setups.GAP_SWITCHES)],
                        help=f"authors, {DEEPTRANSITION}, without_<switch>[+<switch>] and with_<idea>[+<idea>] "
                             "(ideas of ours on top of the authors' setup), the trained ones with an "
                             f"optional {VIABILITY}<level> (the viability sweep; default: authors and every switch)")
    parser.add_argument("--out", default="runs/transition_ablation", help="output directory")
    parser.add_argument("--robot", default="a1", help="robot (the authors' A1)")
    parser.add_argument("--num_envs", type=int, default=None,
                        help=f"training envs (default: the authors' {presets.AUTHORS_NUM_ENVS})")
    parser.add_argument("--num_timesteps", default=None,
                        help=f"training samples per variant (default: the authors' {presets.AUTHORS_ITERATIONS} "
                             "updates of num_envs x 24 samples)")
    parser.add_argument("--num_evals", default="40", help="progress reports per training run (where a --time_limit "
                        "can stop it; evaluations follow --eval_share)")
    parser.add_argument("--seed", default="0")
    parser.add_argument("--snapshot_samples", default=None, metavar="SAMPLES",
                        help=f"keep each run's policy every this many samples (default: every {SNAPSHOT_UPDATES} "
                             "updates; 0: none), to score as <variant>@<samples>")
    parser.add_argument("--resume", action="store_true", help="continue the runs in --out")
    parser.add_argument("--time_limit", type=float, default=None, metavar="SECONDS",
                        help="stop training at the last checkpoint that fits (rerun with --resume)")
    parser.add_argument("--evaluate", action="store_true",
                        help="only evaluate, never train: the variants whose training is complete (default: train "
                             "what is left, evaluate once all are)")
    parser.add_argument("--unfinished", action="store_true",
                        help="with --evaluate: also score unfinished runs, at the policy their last call saved")
    parser.add_argument("--train_only", action="store_true",
                        help="train, never evaluate (e.g. one process per variant on one GPU)")
    parser.add_argument("--eval_courses", type=int, default=256, help="episodes per (course, width, speed)")
    parser.add_argument("--eval_speeds", type=float, nargs="+", default=[1.0, 1.3], help="m/s")
    parser.add_argument("--eval_widths", type=float, nargs="+", default=[0.25, 0.30], help="random courses, m")
    parser.add_argument("--eval_on", nargs="+", default=["authors", "random"], choices=tuple(EVAL_COURSES),
                        help="courses to score every variant on (default authors random): " + "; ".join(
                            f"{name}: {text}" for name, text in EVAL_COURSES.items()))
    parser.add_argument("--sampled", action="store_true",
                        help="with --evaluate: act with actions sampled from the policy's distribution (as in "
                             "training) instead of its mean (the authors' play script; the default)")
    parser.add_argument("--rescore", action="store_true",
                        help="score again every variant, also those whose saved score (evaluations/<variant>.json) "
                             "matches its policy, these evaluation settings and the code")
    parser.add_argument("--quick", action="store_true", help="CPU smoke sizes (meaningless numbers)")
    args = parser.parse_args(argv)
    if args.train_only and args.evaluate:
        parser.error("--train_only and --evaluate exclude each other")
    if args.unfinished and not args.evaluate:
        parser.error("--unfinished scores runs that are not done training: it needs --evaluate")
    if args.sampled and not args.evaluate:
        parser.error("--sampled sets how policies act when scored: it needs --evaluate")
    for name in args.variants:
        try:
            variant_switches(name)
            if split_step(name)[1] is not None and not args.evaluate:
                parser.error(f"{name} is a policy snapshot, scored only: it needs --evaluate")
        except ValueError as err:
            parser.error(str(err))
        if args.sampled and is_published(name):
            parser.error(f"{name} is published as its mean action only: --sampled scores trained variants")
    return args


# ----- training -----------------------------------------------------------------------------------------------
def run_dir(out: pathlib.Path, variant: str) -> pathlib.Path:
    """A trained variant's run directory (that of the run a ``<variant>@<samples>`` snapshot comes from)."""
    return out / f"train_{split_step(variant)[0]}"


def train_summary(out: pathlib.Path, variant: str) -> dict[str, Any]:
    """The variant's train_summary.json ({} before its first call ends)."""
    path = run_dir(out, variant) / "train_summary.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def trained(out: pathlib.Path, variant: str) -> bool:
    """Whether the variant's run finished (its train_summary.json says complete); for ``<variant>@<samples>``,
    whether that snapshot is there."""
    if split_step(variant)[1] is not None:
        return policy_path(out, variant).is_dir()
    return bool(train_summary(out, variant).get("complete"))


def scorable(out: pathlib.Path, variant: str, unfinished: bool) -> bool:
    """Whether ``--evaluate`` scores the variant: the published policy, a finished run or, with ``unfinished``, a run
    with a saved policy."""
    return (is_published(variant) or trained(out, variant)
            or (unfinished and (run_dir(out, variant) / "policy").is_dir()))


def train_variant(args: argparse.Namespace, variant: str, time_left: float | None) -> bool:
    """One ``train_gap --setup authors [--without ...]`` run into ``run_dir`` (no evaluation there); False where
    ``time_left`` stopped it at a checkpoint before its samples were done (resume to go on)."""
    from experiments import train_gap  # pylint: disable=import-outside-toplevel

    switches = variant_switches(variant)
    argv = ["--setup", "authors", "--robot", args.robot, "--out", str(run_dir(pathlib.Path(args.out), variant)),
            "--seed", split_seed(variant)[1] or args.seed, "--eval_courses", "0",
            "--viability", split_viability(variant)[1]]
    argv += ["--without", *switches] if switches else []
    ideas = variant_ideas(variant)
    argv += ["--with", *ideas] if ideas else []
    if args.quick:
        argv += QUICK_PPO + ["--snapshot_samples", args.snapshot_samples or QUICK_SNAPSHOTS]
    else:
        num_envs = args.num_envs if args.num_envs is not None else presets.AUTHORS_NUM_ENVS
        per_update = num_envs * presets.PRESETS["authors"].unroll_length
        samples = args.num_timesteps or str(presets.AUTHORS_ITERATIONS * per_update)
        snapshots = args.snapshot_samples or str(SNAPSHOT_UPDATES * per_update)
        argv += ["--num_envs", str(num_envs), "--num_timesteps", samples, "--num_evals", args.num_evals,
                 "--snapshot_samples", snapshots]
    argv += ["--resume"] if args.resume or args.quick else []
    argv += ["--time_limit", f"{time_left:.0f}"] if time_left is not None else []
    _LOG.info("train_gap %s", shlex.join(argv))
    status = train_gap.main(argv)
    if status == common.EXIT_INCOMPLETE:
        return False
    if status != 0:
        raise ValueError(f"training {variant} failed (train_gap exit status {status})")
    return True


# ----- evaluation ---------------------------------------------------------------------------------------------
def policy_path(out: pathlib.Path, variant: str) -> pathlib.Path:
    """The policy a variant scores: the authors' published weights (a file), its run's ``policy/`` directory or, for
    ``<variant>@<samples>``, its snapshot ``snapshots/<samples>/``."""
    from cpgrl_jax.training import checkpoint, mlp_policy  # pylint: disable=import-outside-toplevel

    if is_published(variant):
        return mlp_policy.DEEPTRANSITION_POLICY
    step = split_step(variant)[1]
    return run_dir(out, variant) / (checkpoint.POLICY_DIR if step is None else f"{checkpoint.SNAPSHOTS_DIR}/{step}")


EVAL_COURSES = {
    "authors": "the authors' course, 12 gaps, 20 s",
    "random": "our random courses (8 gaps, landings 0.15-1.0 m) of each --eval_widths width, 12 s",
    "grouped": "random courses shaped like the authors' (grouped_courses': groups of 3 gaps, 2-4 m between) of each "
               "--eval_widths width, 20 s",
}
"""The courses a variant is scored on, the same for every variant whatever it trained on."""


def eval_course_config(course: str):
    """The ``GapCourseConfig`` of an ``EVAL_COURSES`` name (random ones take their widths from the evaluation)."""
    from cpgrl_jax.analysis.gaps import eval_course  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.terrain import gaps

    if course not in EVAL_COURSES:
        raise ValueError(f"course must be one of {sorted(EVAL_COURSES)}, got {course!r}")
    if course == "grouped":
        return gaps.grouped_random_course()
    return eval_course(gaps.GapCourseConfig(), course)


def load_variant(out: pathlib.Path, variant: str, course: str, sampled: bool = False):
    """(env, policy, policy path) of a variant, its env set to evaluate on ``course`` (``EVAL_COURSES``) with its
    curriculum off and, as in the authors' play script, friction still drawn but the base mass nominal; the policy
    acts with its mean or, ``sampled``, with draws from its action distribution (a trained variant's only)."""
    from cpgrl_jax import envs  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training import mlp_policy
    from cpgrl_jax.training.policy import load_policy

    overrides = {"curriculum": {"enabled": False}, "course": eval_course_config(course),
                 "randomization": {"added_mass_range": None}}
    path = policy_path(out, variant)
    if is_published(variant):
        env_cfg, _ = setups.revert(setups.authors_gap_config(), {}, variant_switches(variant))
        return envs.make("gap", env_cfg, **overrides), mlp_policy.deeptransition_policy(path), str(path)
    policy, meta = load_policy(path, deterministic=not sampled)
    return envs.from_checkpoint(path, metadata=meta, task="gap", **overrides), policy, str(path)


def study_config(args: argparse.Namespace, course: str):
    from cpgrl_jax.analysis import gaps  # pylint: disable=import-outside-toplevel
    from experiments import gap_study

    authors = course == "authors"
    courses = 2 if args.quick else args.eval_courses
    seconds = (2.0 if args.quick else (20.0 if course in ("authors", "grouped") else gaps.GapEvalConfig.seconds))
    evaluation = gaps.GapEvalConfig(widths=() if authors else tuple(args.eval_widths), speeds=tuple(args.eval_speeds),
                                    courses=courses, seconds=seconds, warmup_s=0.3 if args.quick else 1.0)
    gaits = gaps.GapGaitConfig(window_s=0.3) if args.quick else gaps.GapGaitConfig()
    return gap_study.StudyConfig(evaluation=evaluation, speeds=tuple(args.eval_speeds), gaits=gaits)


LEAP_COLUMNS, TROT_COLUMNS = ("pronk", "cpg_pronk", "flight"), ("trot", "cpg_trot")
"""A gait row's shares that count as a leap (footfall pronk, CPG-phase pronk, flight event) and as a trot."""


def _largest(row: dict[str, Any], columns: Sequence[str]) -> str | None:
    """The column of ``row`` with the largest finite share of ``columns``; None if none is finite."""
    finite = [k for k in columns if np.isfinite(row[k])]
    return max(finite, key=lambda k: row[k]) if finite else None


def _pronk_or_flight(row: dict[str, Any]) -> float:
    """The larger of the footfall pronk, CPG-phase pronk and flight-event shares of a gait row."""
    column = _largest(row, LEAP_COLUMNS)
    return row[column] if column else math.nan


def _with_interval(name: str, row: dict[str, Any], columns: Sequence[str]) -> dict[str, float]:
    """``name`` and, where ``row`` has them, ``name_low`` / ``name_high``: the largest share of ``columns`` and the
    95% interval of that same share."""
    column = _largest(row, columns)
    if column is None:
        return {name: math.nan, f"{name}_low": math.nan, f"{name}_high": math.nan}
    return {name: row[column], f"{name}_low": row.get(f"{column}_low", math.nan),
            f"{name}_high": row.get(f"{column}_high", math.nan)}


def verdict(near: dict[str, Any], near_wide: dict[str, Any], away: dict[str, Any], saturation: float,
            bar: Bar) -> dict[str, Any]:
    """The transition columns of one variant's pooled gait rows: at all crossings (``near``, reported), at the
    crossings of wide gaps (``near_wide``, which the pronk part of the bar counts) and away; the trot away and the
    leap at wide crossings with the 95% interval over episodes of the share they are (``_low`` / ``_high``), where
    the rows have one."""
    trot, wide = _with_interval("trot_away", away, TROT_COLUMNS), _with_interval("pronk_or_flight_near_wide",
                                                                                 near_wide, LEAP_COLUMNS)
    p_near, p_wide, p_away, t_away = (_pronk_or_flight(near), wide["pronk_or_flight_near_wide"],
                                      _pronk_or_flight(away), trot["trot_away"])
    ok = (t_away >= bar.trot_away and p_wide >= bar.pronk_near and p_wide >= bar.ratio * p_away
          and saturation <= bar.max_saturation)
    return {**trot, "pronk_or_flight_near": p_near, **wide, "pronk_or_flight_away": p_away, "transition": bool(ok)}


def course_verdict(rows: Sequence[dict[str, Any]], bar: Bar) -> dict[str, Any]:
    """The course part of the bar from one variant's ablation rows: the least success over the speeds on the
    authors' course (``success_authors``) and on random courses of each bar width (``success_random_<width>``), and
    ``courses`` (all of them met; None where one of them was not scored)."""
    def least(course: str, width: float | None = None) -> float:
        values = [float(r["success"]) for r in rows if r["course"] == course
                  and (width is None or abs(float(r["width"]) - width) < 1e-6)]
        return min(values) if values else math.nan

    out = {"success_authors": least("authors")}
    needs = [(out["success_authors"], bar.authors_success)]
    for width, need in bar.random_success:
        out[f"success_random_{width:g}"] = value = least("random", width)
        needs.append((value, need))
    out["courses"] = None if any(math.isnan(v) for v, _ in needs) else all(v >= need for v, need in needs)
    return out


def evaluate_variant(args: argparse.Namespace, variant: str, out: pathlib.Path, bar: Bar):
    """Both courses of one variant: (ablation rows, gait rows, verdict row; per course the latter has
    ``phase_shift_<course>`` and ``leap_wide_<course>``, the leap share at its crossings of gaps >= ``wide_gap``)."""
    from experiments import gap_study  # pylint: disable=import-outside-toplevel

    rows, gait_rows, summaries, per_course, paths = [], [], [], {}, []
    for course in args.eval_on:
        env, policy, path = load_variant(out, variant, course, args.sampled)
        cfg = study_config(args, course)
        head = {"variant": variant, "course": course}
        study_rows, g_rows, _, summary, trace = gap_study.evaluate_policy(env, policy, head, cfg)
        gap_study.plot_course(out, f"{variant}_{course}", trace, summary["example_course"])
        for r, near, away in zip(study_rows, g_rows[0::2], g_rows[1::2]):  # per block: near, then away
            rows.append({**{k: r[k] for k in ("variant", "course", "width", "speed", "courses", "success",
                                              "success_low", "success_high", "gaps_crossed", "fall_rate",
                                              "mean_speed", "cot", "action_saturation", "action_jump")},
                         "trot_near": near["trot"], "trot_away": away["trot"], "pronk_near": near["pronk"],
                         "pronk_away": away["pronk"], "cpg_trot_near": near["cpg_trot"],
                         "cpg_trot_away": away["cpg_trot"], "cpg_pronk_near": near["cpg_pronk"],
                         "cpg_pronk_away": away["cpg_pronk"], "flight_near": near["flight"],
                         "flight_away": away["flight"], **{k: r[k] for k in gap_study.PHASE_SHIFT_COLUMNS},
                         "windows_near": near["windows"], "windows_away": away["windows"]})
        gait_rows += g_rows
        summaries.append(summary)
        paths.append(path)
        per_course[f"phase_shift_{course}"] = summary["phase_shift"]
        per_course.update(_with_interval(f"leap_wide_{course}", summary["near_wide"], LEAP_COLUMNS))  # NaN: no gap
        # >= wide_gap on that course
    saturation = float(np.nanmean([s["action_saturation"] for s in summaries]))
    near, away, near_wide = (_pool([s["episode_counts"][side] for s in summaries])
                             for side in ("near_gaps", "away", "near_wide_gaps"))
    switches = " ".join(variant_switches(variant))
    verdict_row = {"variant": variant, "switches_off": f"(published policy) {switches}".strip()
                   if is_published(variant) else switches, "ideas_added": " ".join(variant_ideas(variant)),
                   "viability": split_viability(variant)[1],
                   "samples": "" if is_published(variant) else split_step(variant)[1] or train_summary(
                       out, variant).get("num_samples", ""),
                   "actions": "sampled" if args.sampled else "mean",
                   **verdict(near, near_wide, away, saturation, bar), "action_saturation": saturation, **per_course,
                   "policy": paths[0]}
    return rows, gait_rows, verdict_row


def evaluation_key(args: argparse.Namespace, out: pathlib.Path, variant: str) -> str:
    """sha256 of what a variant's score depends on: its policy's files, the evaluation settings per course and the
    code that scores it (the package's and the experiments' sources: any edit there scores again)."""
    import cpgrl_jax  # pylint: disable=import-outside-toplevel

    path = policy_path(out, variant)
    files = [path] if path.is_file() else sorted(f for f in path.rglob("*") if f.is_file()
                                                  and f.name != "_CHECKPOINT_METADATA")  # that one holds a time
    code = pathlib.Path(cpgrl_jax.__file__).parent, pathlib.Path(__file__).parent
    digest = hashlib.sha256(f"{variant}|{args.quick}|{args.sampled}".encode())
    for f in files + sorted(f for root in code for f in root.rglob("*.py")):
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    for course in args.eval_on:
        digest.update(f"{course}|{study_config(args, course)!r}".encode())
    return digest.hexdigest()


def scored_variant(args: argparse.Namespace, variant: str, out: pathlib.Path, bar: Bar):
    """:func:`evaluate_variant`, its result kept in ``out/evaluations/<variant>.json`` and reused while the policy,
    the evaluation settings and the code are the same (``--rescore`` scores again): an evaluation of several
    variants that stops loses only the variant it was scoring, and a variant added later costs only its own score."""
    path = out / "evaluations" / f"{variant}.json"
    key = evaluation_key(args, out, variant)
    if path.is_file() and not args.rescore:
        saved = json.loads(path.read_text())
        if saved.get("key") == key:
            _LOG.info("%s: reusing its score in %s (same policy, settings and code; --rescore scores again)", variant,
                      path)
            return saved["rows"], saved["gait_rows"], saved["verdict"]
    rows, gait_rows, verdict_row = evaluate_variant(args, variant, out, bar)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"key": key, "rows": rows, "gait_rows": gait_rows, "verdict": verdict_row},
                              default=_json_value))
    tmp.replace(path)
    return rows, gait_rows, verdict_row


def _json_value(value: Any) -> Any:
    """numpy scalars as Python numbers (NaN stays NaN, which json writes and reads back)."""
    return value.item() if isinstance(value, np.generic) else str(value)


def _pool(counts: list[dict[str, np.ndarray]]) -> dict[str, float]:
    """The gait shares of the windows of every episode of several evaluations (``gap_study.episode_counts``, e.g.
    both courses'), with their 95% intervals over those episodes (``gap_study.share_intervals``)."""
    from experiments import gap_study  # pylint: disable=import-outside-toplevel

    pooled = {k: np.concatenate([c[k] for c in counts]) for k in counts[0]}
    windows = int(np.sum(pooled["windows"]))
    return {"windows": windows, **{k: float(np.sum(pooled[k])) / windows if windows else math.nan
                                   for k in gap_study.SHARE_COLUMNS}, **gap_study.share_intervals(pooled)}


def write_report(out: pathlib.Path, command: str, verdicts: list[dict], bar: Bar, quick: bool,
                 sampled: bool = False) -> None:
    from cpgrl_jax.analysis import gaps  # pylint: disable=import-outside-toplevel
    from experiments import gap_study

    shown = [v for v in verdicts if v["transition"]]
    whole = [v["variant"] for v in shown if v.get("courses")]
    answer = ("Variants meeting the gait bar: " + ", ".join(v["variant"] for v in shown) + "; of them, also the "
              "courses: " + (", ".join(whole) if whole else "none") + ".") if shown else \
        "No variant meets the gait bar."
    text = ["# Trot -> pronk at gaps: the authors' setup and its ablation", "", f"Command: `{command}`",
            f"Device: {gap_study.device_line()}", "",
            "Actions: " + ("**sampled** from each policy's action distribution, as in training." if sampled else
                           "each policy's mean (as the authors' play script acts)."), ""]
    if quick:
        text += ["**--quick run: tiny, untrained policies; the numbers below are meaningless.**", ""]
    text += [f"Bar (per variant, windows pooled over both courses and speeds): trot in >= {bar.trot_away:.0%} of "
             f"the windows away from gaps (footfalls or CPG phases), pronk or an all-four-feet flight >= 50 ms in >= "
             f"{bar.pronk_near:.0%} of the windows ending at crossings of gaps >= {gaps.GapGaitConfig.wide_gap:g} m "
             f"and >= {bar.ratio:g}x as often as away, "
             f"<= {bar.max_saturation:.0%} of the steps saturated (`transition`); and, at every speed, all gaps of "
             f"the authors' course in >= {bar.authors_success:.0%} of the episodes and of random courses in "
             + ", ".join(f">= {need:.0%} at {width:g} m" for width, need in bar.random_success)
             + " (`courses`).", "", "`_low` / `_high` columns: 95% intervals, of a row's success over its episodes "
             "(Wilson) and of a gait share over the episodes its windows come from (bootstrap).", "", answer, "",
             *((out / f"{name}.md").read_text() for name in ("verdicts", "ablation"))]
    (out / "report.md").write_text("\n".join(text) + "\n")


def evaluate(args: argparse.Namespace, variants: list[str], command: str) -> list[dict]:
    out, bar = pathlib.Path(args.out), Bar()
    rows, gait_rows, verdicts = [], [], []
    for variant in variants:
        t0 = time.monotonic()
        r, g, v = scored_variant(args, variant, out, bar)
        v = {**v, **course_verdict(r, bar)}
        rows, gait_rows, verdicts = rows + r, gait_rows + g, verdicts + [v]
        _LOG.info("%s scored (%.0f s): transition %s (trot away %.2f, pronk/flight near %.2f, near wide gaps %.2f, "
                  "away %.2f, saturation %.2f)", variant, time.monotonic() - t0, v["transition"], v["trot_away"],
                  v["pronk_or_flight_near"], v["pronk_or_flight_near_wide"], v["pronk_or_flight_away"],
                  v["action_saturation"])
    common.write_rows(rows, out, "ablation", "Per variant, course, width (NaN: the authors' course) and speed")
    common.write_rows(gait_rows, out, "gaits", "Gait windows near gaps and away, per variant and block")
    common.write_rows(verdicts, out, "verdicts", "Does the transition emerge? (windows pooled per variant)")
    write_report(out, command, verdicts, bar, args.quick, args.sampled)
    common.write_json({"command": command, "verdicts": verdicts, "bar": dataclasses.asdict(bar)},
                      out / "summary.json")
    return verdicts


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    common.setup()
    command = shlex.join(["python", "-m", "experiments.transition_ablation", *argv])
    out = pathlib.Path(args.out)
    t0 = time.monotonic()
    try:
        for variant in [] if args.evaluate else args.variants:
            if is_published(variant) or trained(out, variant):
                continue
            left = None if args.time_limit is None else args.time_limit - (time.monotonic() - t0)
            if left is not None and left <= 0:
                break
            if not train_variant(args, variant, left):
                break  # the time limit stopped it: no time for the next
        missing = [v for v in args.variants if not is_published(v) and not trained(out, v)]
        if args.train_only:
            _LOG.info("trained: %s; not trained yet: %s", [v for v in args.variants if v not in missing], missing)
            return common.EXIT_INCOMPLETE if missing else 0
        if missing and not args.evaluate:
            _LOG.info("not trained yet: %s; rerun with --resume (or --evaluate for the trained ones)", missing)
            return common.EXIT_INCOMPLETE
        ready = [v for v in args.variants if scorable(out, v, args.unfinished)]
        if missing:
            _LOG.info("not done training: %s; %s", missing, "scoring the policies of their last calls"
                      if args.unfinished else "scoring the others (--unfinished scores these too)")
        if not ready:
            raise ValueError(f"no variant of {args.variants} has a policy to score in {out}")
        evaluate(args, ready, command)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    _LOG.info("report at %s", out / "report.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
