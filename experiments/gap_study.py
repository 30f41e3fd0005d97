"""Gap-crossing study: the r2 reward-weight sweep (Supplementary Table 4) and the observation variants.

The question: does trot -> pronk switching appear in front of gaps under a high viability weight, and
how do crossing success and gaits change from zero to high weights? For every setting (observation
variant x r2 weight levels) one gap policy is evaluated on the same fixed courses
(``cpgrl_jax.analysis.gaps``: every (width, v_max, course) episode in one batched rollout):
success, gaps crossed, mean speed, peak foot force, cost of transport (``analysis.cot``), the
all-four-feet-airborne fraction near vs away from gaps, and the gait class (``analysis.gait``,
debounced contacts) of short windows ending at each gap crossing vs windows far from every gap, the
gait of the CPG phases in the same windows (``gait.classify_phases``), the share of them with an
all-four-feet flight event, and the smoothness of the CPG inputs (``analysis.smoothness``).
The report answers the question from these numbers.

Settings are named ``obs=heightmap,v=high,f=low,p=low`` (omitted keys take the train_gap
defaults: obs=heightmap, v=high, f=low, p=low; ``v=zero`` alone is a setting) or by their slug
``heightmap_vhigh_flow_plow``. Default: viability zero/low/medium/high (heightmap, force and power
low), then the observations blind/features/heightmap/lidar at the default weights (7 settings).

Policies: ``--policy SLUG=PATH`` (repeatable) evaluates a train_gap checkpoint as that setting (the
env is rebuilt from its metadata, curriculum off; its observation and weights must match the slug);
``--train`` trains every setting without a policy into ``<out>/train_<slug>/`` (reward r2, width
curriculum, the training arguments of train_gap; ``--resume`` continues or reuses those runs,
``--time_limit`` bounds the whole command; a stop exits with status 3). Without --settings the study covers the default
settings with --train and the --policy settings without it.

Examples:
  python -m experiments.gap_study --train --num_envs 4096 --resume --out results/gap_study
  python -m experiments.gap_study --settings v=zero v=high \\
      --policy heightmap_vzero_flow_plow=runs/gap_go1_heightmap_vzero_flow_plow/policy \\
      --policy heightmap_vhigh_flow_plow=runs/gap_go1_heightmap_vhigh_flow_plow/policy
  python -m experiments.gap_study --quick --train --out /tmp/gap_quick   # CPU smoke run, a few minutes

Writes into --out (default results/gap_study): gap_study.csv/.md (one row per setting x width x
speed, success with its Wilson 95% interval ``success_low`` / ``success_high``, the CPG-input smoothness
``action_saturation`` and ``action_jump`` and the gait change at the gaps ``phase_shift`` with its 95% interval,
``gaps.phase_shift``), gap_gaits.csv/.md (one
row per setting x width x speed x near_gaps/away: airborne fraction, gait shares, and the windows'
footfalls pooled: mean duty factor, each leg's touchdown phase after FL, its consistency across windows
and the windows it rests on, ``gaps.pooled_footfalls``; then the share of windows with a flight event,
``flight``, and the gait shares of the CPG phases, ``cpg_<gait>``), gap_falls.csv/.md
(falls per reached gap by the landing after it, ``gaps.fall_hazard_table``), gap_summary.csv/.md (one row per setting,
pooled), success_vs_width.png, gait_shares.png, per setting course_cpg_<slug>.png,
course_footfalls_<slug>.png and course_orientation_<slug>.png (one example course, ``example_course``), report.md
and summary.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import pathlib
import re
import shlex
import sys
import time
from typing import Any, Sequence

import jax
import numpy as np

from cpgrl_jax import rewards, validation
from cpgrl_jax.analysis import gaps, smoothness
from cpgrl_jax.analysis.gait import GAITS
from cpgrl_jax.analysis.stats import bootstrap_share_interval
from cpgrl_jax.envs.gap import OBSERVATIONS, GapEnv, GapEnvConfig
from cpgrl_jax.robots.spec import LEG_NAMES
from cpgrl_jax.training import presets
from cpgrl_jax.training.train import TrainResult
from cpgrl_jax.viz import plots
from experiments import common, study_policies, train_gap

_LOG = logging.getLogger("gap_study")

TERMS = rewards.GAP_TERMS
_KEYS = {"obs": "obs", "v": "viability", "viability": "viability", "f": "force", "force": "force", "p": "power",
         "power": "power"}
_SLUG = re.compile(r"^(?P<obs>[a-z_]+)_v(?P<viability>[a-z]+)_f(?P<force>[a-z]+)_p(?P<power>[a-z]+)$")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Setting:
    """One study setting: exteroception and r2 weight levels (Supplementary Table 4).

    Attributes:
      obs: observation variant, one of ``envs.gap.OBSERVATIONS``.
      viability, force, power: levels of alpha_1, alpha_2, alpha_3, each one of ``rewards.WEIGHT_LEVELS``.
    """

    obs: str = train_gap.DEFAULT_OBS
    viability: str = rewards.DEFAULT_LEVELS["viability"]
    force: str = rewards.DEFAULT_LEVELS["force"]
    power: str = rewards.DEFAULT_LEVELS["power"]

    def __post_init__(self):
        if self.obs not in OBSERVATIONS:
            raise ValueError(f"unknown observation {self.obs!r}; choose from {OBSERVATIONS}")
        for term in TERMS:
            if getattr(self, term) not in rewards.WEIGHT_LEVELS:
                raise ValueError(f"unknown {term} level {getattr(self, term)!r}; choose from {rewards.WEIGHT_LEVELS}")

    @property
    def slug(self) -> str:
        """Short name, e.g. ``heightmap_vhigh_flow_plow`` (as in train_gap's run directories)."""
        return f"{self.obs}_v{self.viability}_f{self.force}_p{self.power}"

    @property
    def name(self) -> str:
        """Long name, e.g. ``obs=heightmap,v=high,f=low,p=low``."""
        return f"obs={self.obs},v={self.viability},f={self.force},p={self.power}"

    @classmethod
    def parse(cls, text: str) -> "Setting":
        """A setting from its slug or from ``key=value`` pairs (keys obs, v, f, p), e.g. ``obs=lidar,v=low``."""
        match = _SLUG.match(text)
        if match:
            return cls(**match.groupdict())
        if "=" not in text:
            raise ValueError(f"unknown setting {text!r}: use a slug like heightmap_vhigh_flow_plow or key=value "
                             "pairs like obs=heightmap,v=high,f=low,p=low")
        fields: dict[str, str] = {}
        for pair in text.split(","):
            key, _, value = pair.partition("=")
            if key.strip() not in _KEYS or not value:
                raise ValueError(f"bad setting {text!r}: {pair!r} is not one of obs=, v=, f=, p=")
            fields[_KEYS[key.strip()]] = value.strip()
        return cls(**fields)


DEFAULT_SETTINGS: tuple[Setting, ...] = tuple(dict.fromkeys(
    [Setting(viability=level) for level in rewards.WEIGHT_LEVELS]
    + [Setting(obs=obs) for obs in ("blind", "features", "heightmap", "lidar")]))
"""Viability zero..high (heightmap, force/power low), then the observation variants at the default weights."""

QUICK_SETTINGS: tuple[Setting, ...] = (Setting(viability="zero"), Setting(viability="high"))
"""--quick: the two ends of the viability sweep."""


def setting_of(cfg: GapEnvConfig) -> Setting | None:
    """The setting an env config was built with, None if its r2 weights are not levels of Table 4."""
    weights = {"viability": cfg.rewards.progress, "force": cfg.rewards.force, "power": cfg.rewards.power}
    levels = {}
    for term, value in weights.items():
        match = [lvl for lvl, w in rewards.GAP_LEVEL_WEIGHTS[term].items() if math.isclose(w, value, abs_tol=1e-12)]
        if not match:
            return None
        levels[term] = match[0]
    return Setting(obs=cfg.observation, **levels)


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyConfig:
    """Sizes and thresholds of the study.

    Attributes:
      evaluation: widths, courses per (width, speed), rollout length, warm-up, near-gap distance, seed.
      speeds: v_max values (m/s); None: the top of each policy's training speed range.
      gaits: gait windows around gaps.
      switch_margin: "trot -> pronk switching" needs trot as the main gait away from gaps and a pronk
        share at gap crossings at least this much above the pronk share away (fraction of windows).
    """

    evaluation: gaps.GapEvalConfig = dataclasses.field(default_factory=gaps.GapEvalConfig)
    speeds: tuple[float, ...] | None = None
    gaits: gaps.GapGaitConfig = dataclasses.field(default_factory=gaps.GapGaitConfig)
    switch_margin: float = 0.1

    def __post_init__(self):
        if not 0.0 < self.gaits.window_s < self.evaluation.seconds:
            raise ValueError(f"the gait window ({self.gaits.window_s} s) must be shorter than the episodes "
                             f"({self.evaluation.seconds} s)")
        if self.speeds is not None and (not self.speeds or min(self.speeds) <= 0.0):
            raise ValueError(f"speeds must be positive (m/s), got {self.speeds}")
        if not 0.0 <= self.switch_margin <= 1.0:
            raise ValueError(f"switch_margin must be in [0, 1], got {self.switch_margin}")


QUICK = StudyConfig(evaluation=gaps.GapEvalConfig(widths=(0.15, 0.30), courses=2, seconds=1.5, warmup_s=0.3),
                    gaits=gaps.GapGaitConfig(window_s=0.3))
"""CPU smoke sizes: 2 widths x 2 courses, 1.5 s episodes."""


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--settings", nargs="+", default=None, metavar="SETTING",
                        help="settings to study (slugs or obs=..,v=..,f=..,p=..); default: see above")
    parser.add_argument("--policy", action="append", default=[], metavar="SLUG=PATH",
                        help="trained gap policy (train_gap's <run>/policy) of a setting; repeatable")
    parser.add_argument("--train", action="store_true", help="train every setting without --policy")
    parser.add_argument("--quick", action="store_true",
                        help="tiny sizes everywhere (CPU smoke run of a few minutes; numbers meaningless)")
    common.add_training_args(parser, default_preset="isaacgym", task_defaults=train_gap.GAP_PPO_DEFAULTS)
    train_gap.add_env_args(parser)
    parser.add_argument("--eval_courses", type=int, default=None, help="courses per (width, speed) (default 256)")
    parser.add_argument("--eval_widths", type=float, nargs="+", default=None,
                        help="gap widths, m (default 0.15 0.25 0.30)")
    parser.add_argument("--eval_speeds", type=float, nargs="+", default=None,
                        help="v_max values, m/s (default: the top of each policy's training range)")
    parser.add_argument("--eval_seconds", type=float, default=None, help="episode duration, s (default 12)")
    parser.add_argument("--gait_window", type=float, default=None, metavar="S",
                        help=f"gait window length, s (default {gaps.GapGaitConfig().window_s:g}; "
                             f"--quick {QUICK.gaits.window_s:g})")
    parser.add_argument("--debounce", type=int, default=None, metavar="STEPS",
                        help="debounce radius of the windows' footfalls: stance and flight runs of up to 2 x STEPS "
                             f"samples are removed (default {gaps.GapGaitConfig().debounce}; 0: raw contacts)")
    parser.set_defaults(out="results/gap_study")
    return parser.parse_args(argv)


def study_config_from_args(args: argparse.Namespace) -> StudyConfig:
    """The default (or --quick) sizes with the command-line overrides applied."""
    cfg = QUICK if args.quick else StudyConfig()
    overrides = {name: value for name, value in (("courses", args.eval_courses), ("seconds", args.eval_seconds),
                                                 ("widths", args.eval_widths and tuple(args.eval_widths)))
                 if value is not None}
    gait_overrides = {name: value for name, value in (("window_s", args.gait_window), ("debounce", args.debounce))
                      if value is not None}
    gait_cfg = dataclasses.replace(cfg.gaits, **gait_overrides)
    return dataclasses.replace(cfg, evaluation=dataclasses.replace(cfg.evaluation, **overrides), gaits=gait_cfg,
                               speeds=tuple(args.eval_speeds) if args.eval_speeds else None)


def plan_settings(args: argparse.Namespace) -> tuple[list[Setting], dict[Setting, pathlib.Path]]:
    """The settings of the study (in order) and the given policy path of each that has one.

    Raises:
      ValueError: an unknown setting, a malformed or repeated --policy, or nothing to study.
    """
    given: dict[Setting, pathlib.Path] = {}
    for item in args.policy:
        slug, sep, path = item.partition("=")
        if not sep or not path:
            raise ValueError(f"bad --policy {item!r}: expected SLUG=PATH, e.g. "
                             "heightmap_vhigh_flow_plow=runs/gap_go1_heightmap_vhigh_flow_plow/policy")
        setting = Setting.parse(slug)
        if setting in given:
            raise ValueError(f"--policy given twice for setting {setting.slug}")
        given[setting] = pathlib.Path(path)
    if args.settings:
        base = [Setting.parse(text) for text in args.settings]
    elif args.train:
        base = list(QUICK_SETTINGS if args.quick else DEFAULT_SETTINGS)
    else:
        base = []
    settings = list(dict.fromkeys(base + list(given)))
    if not settings:
        raise ValueError("nothing to study: give --policy SLUG=PATH or --train")
    missing = [s.slug for s in settings if s not in given]
    if missing and not args.train:
        raise ValueError(f"no policy for setting(s) {', '.join(missing)}: give --policy SLUG=PATH or --train")
    return settings, given


# ----- policies ----------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, kw_only=True)
class SettingPolicy:
    """A gap policy and the env (from its checkpoint, curriculum off) it is evaluated in.

    Attributes:
      setting: the study setting it stands for.
      env: gap env; keep this object for its rollouts (compiled code is cached per env).
      policy: inference function (obs, key) -> action.
      path: checkpoint directory.
    """

    setting: Setting
    env: GapEnv
    policy: gaps.Policy
    path: pathlib.Path


def load_setting_policy(setting: Setting, path: pathlib.Path) -> SettingPolicy:
    """Loads a train_gap checkpoint (or a shipped policy's name) and rebuilds its env (like eval_gap).

    Raises:
      FileNotFoundError: no checkpoint at ``path``.
      ValueError: not a gap policy, trained with another observation or weight levels, or sizes that
        do not fit the env.
    """
    from cpgrl_jax import envs, pretrained  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training.policy import load_policy  # pylint: disable=import-outside-toplevel

    path = pretrained.resolve(path)
    fn, meta = load_policy(path)
    env = envs.from_checkpoint(path, metadata=meta, task="gap", curriculum={"enabled": False})
    env_cfg = env.config
    trained = setting_of(env_cfg)
    if env_cfg.observation != setting.obs or trained not in (None, setting):
        found = trained.slug if trained else f"obs={env_cfg.observation} with other weights"
        raise ValueError(f"--policy {setting.slug}={path}: that checkpoint was trained as {found}")
    if trained is None:
        _LOG.warning("%s was trained with r2 weights %s, not levels of Table 4; reported as %s", path,
                     env_cfg.rewards, setting.slug)
    return SettingPolicy(setting=setting, env=env, policy=fn, path=pathlib.Path(path))


def ppo_config(args: argparse.Namespace) -> presets.PPOConfig:
    """The training preset with the command-line sizes, or study_policies.QUICK_PPO with --quick."""
    if not args.quick:
        return common.ppo_config_from_args(args)
    sizes = dict(study_policies.QUICK_PPO)
    return presets.scale_to_num_envs(common.preset_name(args), sizes.pop("num_envs"), seed=args.seed,
                                     **{**sizes, **common.ppo_overrides(args)})


def train_setting(args: argparse.Namespace, setting: Setting, run_dir: pathlib.Path,
                  time_left_s: float | None) -> TrainResult | None:
    """Trains one setting (``train_gap.train``); its TrainResult, or None if stopped by the time limit."""
    episode_length = study_policies.QUICK_PPO["episode_length"] if args.quick else common.episode_length(args)
    run_args = argparse.Namespace(**{**vars(args), "obs": setting.obs, "viability": setting.viability,
                                     "force": setting.force, "power": setting.power,
                                     "episode_length": episode_length, "time_limit": time_left_s})
    env_cfg = train_gap.env_config_from_args(run_args)
    _LOG.info("training %s into %s", setting.slug, run_dir)
    try:
        result = train_gap.train(run_args, env_cfg, ppo_config(run_args), run_dir)
    except ValueError as err:
        hint = "" if args.resume else " (pass --resume to reuse or continue the runs in --out)"
        raise ValueError(f"training {setting.slug}: {err}{hint}") from err
    return result


# ----- evaluation ----------------------------------------------------------------------------------
def _share(part: float, whole: float) -> float:
    return float(part) / float(whole) if whole else math.nan


def _head(setting: Setting) -> dict[str, Any]:
    return {"setting": setting.slug, "obs": setting.obs, **{t: getattr(setting, t) for t in TERMS}}


FOOTFALL_LEGS = ("FR", "HL", "HR")
"""Legs whose touchdown phase after FL the gap_gaits rows report (FL is 0 by definition)."""


CPG_GAIT_COLUMNS = tuple(f"cpg_{g}" for g in GAITS)
"""gap_gaits columns: the share of the windows of each gait of the CPG phases (``gait.classify_phases``)."""


def gait_row(head: dict[str, Any], where: str, counts: np.ndarray, airborne: int, samples: int,
             footfalls: tuple, cpg_counts: np.ndarray, flights: int) -> dict[str, Any]:
    """One gap_gaits row: airborne fraction of ``samples``, window count, share of each gait, and from
    ``footfalls`` = ``gaps.pooled_footfalls(...)`` the pooled duty factor and touchdown phases, with the windows
    each phase rests on (``phase_windows_<leg>``); then the share of the same windows with an all-four-feet flight
    event (``flight``, from ``flights`` of them) and of each gait of their CPG phases (``cpg_<gait>``, from
    ``cpg_counts``)."""
    windows = int(np.sum(counts))
    phase, consistency, duty, counted = (np.asarray(x) for x in footfalls)
    row = {**head, "where": where, "samples": int(samples), "airborne": _share(airborne, samples),
           "windows": windows, **{g: _share(c, windows) for g, c in zip(GAITS, counts)}, "duty": float(duty)}
    for leg in FOOTFALL_LEGS:
        i = LEG_NAMES.index(leg)
        row[f"phase_{leg}"] = float(phase[i]) if consistency[i] > 0 else math.nan
        row[f"consistency_{leg}"] = float(consistency[i])
        row[f"phase_windows_{leg}"] = int(counted[i])
    row["flight"] = _share(flights, windows)
    row.update({col: _share(c, windows) for col, c in zip(CPG_GAIT_COLUMNS, cpg_counts)})
    return row


SHARE_COLUMNS = ("trot", "pronk", "cpg_trot", "cpg_pronk", "flight")
"""The gait shares of a pooled gap_gaits row that get a 95% interval over episodes (``<share>_low`` / ``_high``)."""


def episode_counts(classes, valid, cpg_classes, flights) -> dict[str, np.ndarray]:
    """Per episode (N,): its valid windows (``windows``) and, of them, those of each ``SHARE_COLUMNS`` kind
    (footfall and CPG-phase trot / pronk, flight events); arguments (N, K) as in ``gaps.GapGaits``."""
    valid = np.asarray(valid)
    of = lambda mask: np.sum(np.asarray(mask) & valid, axis=1)  # noqa: E731
    return {"windows": np.sum(valid, axis=1), "trot": of(np.asarray(classes) == GAITS.index("trot")),
            "pronk": of(np.asarray(classes) == GAITS.index("pronk")),
            "cpg_trot": of(np.asarray(cpg_classes) == GAITS.index("trot")),
            "cpg_pronk": of(np.asarray(cpg_classes) == GAITS.index("pronk")), "flight": of(flights)}


def share_intervals(counts: dict[str, np.ndarray]) -> dict[str, float]:
    """``<share>_low`` / ``<share>_high`` of each ``SHARE_COLUMNS`` share of ``episode_counts``' windows, a 95%
    bootstrap interval over the episodes (``stats.bootstrap_share_interval``, a fixed key: the same counts, the
    same interval); NaN without windows."""
    hits = np.stack([counts[k] for k in SHARE_COLUMNS], axis=1)
    low, high = (np.asarray(x) for x in bootstrap_share_interval(hits, counts["windows"], jax.random.PRNGKey(0)))
    return {f"{k}_{end}": float(v[i]) for i, k in enumerate(SHARE_COLUMNS) for end, v in (("low", low),
                                                                                           ("high", high))}


def gait_tables(head: dict[str, Any], g: gaps.GapGaits, blocks, wide_gap: float = gaps.GapGaitConfig.wide_gap
                ) -> tuple[list[dict], dict[str, dict], dict[str, dict[str, np.ndarray]]]:
    """gap_gaits rows per (width, speed) block and near/away; the rows pooled over all blocks, with a third
    pooled row, ``near_wide_gaps``: the crossings of gaps at least ``wide_gap`` wide (m; its airborne share is not
    split by width, so NaN over 0 samples), each with ``share_intervals``; and per pooled row its
    ``episode_counts`` (to pool with other evaluations)."""
    wide = g.near_valid & (g.near_width >= wide_gap - 1e-6)
    sides = {"near_gaps": (g.near_class, g.near_valid, g.near_features, g.airborne_near, g.samples_near,
                           g.near_phase_class, g.near_flight),
             "away": (g.away_class, g.away_valid, g.away_features, g.airborne_away, g.samples_away,
                      g.away_phase_class, g.away_flight)}

    def rows(sl: slice, extra: dict, sides: dict) -> dict[str, dict]:
        return {where: gait_row({**head, **extra}, where, np.asarray(gaps.gait_counts(cls[sl], valid[sl])),
                                int(np.sum(air[sl])), int(np.sum(num[sl])),
                                gaps.pooled_footfalls(jax.tree.map(lambda x: x[sl], feats), valid[sl]),
                                np.asarray(gaps.gait_counts(cpg[sl], valid[sl])), int(np.sum(fly[sl] & valid[sl])))
                for where, (cls, valid, feats, air, num, cpg, fly) in sides.items()}

    table = [row for width, speed, sl in blocks for row in rows(sl, {"width": width, "speed": speed}, sides).values()]
    zeros = np.zeros_like(g.samples_near)
    wide_side = (g.near_class, wide, g.near_features, zeros, zeros, g.near_phase_class, g.near_flight)
    every = {**sides, "near_wide_gaps": wide_side}
    pooled = rows(slice(None), {}, every)
    counts = {where: episode_counts(cls, valid, cpg, fly) for where, (cls, valid, _, _, _, cpg, fly) in every.items()}
    for where, row in pooled.items():
        row.update(share_intervals(counts[where]))
    return table, pooled, counts


PHASE_SHIFT_COLUMNS = ("phase_shift", "phase_shift_low", "phase_shift_high")
"""gap_study and gap_summary columns: the mean over FR, HL, HR of the circular distance (cycles) between their
touchdown phases after FL at gap crossings and away, and its 95% bootstrap interval over episodes
(``gaps.phase_shift``)."""


def phase_shift_columns(g: gaps.GapGaits, episodes: slice) -> dict[str, float]:
    """``PHASE_SHIFT_COLUMNS`` of the ``episodes`` of ``g`` (a fixed bootstrap key: the same record, the same
    interval)."""
    part = lambda x: x[episodes]  # noqa: E731
    _, mean, low, high = gaps.phase_shift(jax.tree.map(part, g.near_features), part(g.near_valid),
                                          jax.tree.map(part, g.away_features), part(g.away_valid),
                                          jax.random.PRNGKey(0))
    return dict(zip(PHASE_SHIFT_COLUMNS, (float(mean), float(low), float(high))))


def example_course(eval_cfg: gaps.GapEvalConfig) -> tuple[float, float, int]:
    """(width, v_max, episode) of the course the study plots: the first course of the widest width at the first
    v_max (all gaps of that width, the evaluation's first landing draw)."""
    width, speed, block = max(gaps.eval_blocks(eval_cfg), key=lambda b: b[0])  # the first of the widest
    return width, speed, block.start


def evaluate_setting(sp: SettingPolicy, cfg: StudyConfig
                     ) -> tuple[list[dict], list[dict], list[dict], dict[str, Any], gaps.CourseTrace]:
    """All courses of one setting in one batched rollout; returns (gap_study, gap_gaits, gap_falls rows, summary,
    the trace of the ``example_course``)."""
    return evaluate_policy(sp.env, sp.policy, _head(sp.setting), cfg)


def evaluate_policy(env: GapEnv, policy: gaps.Policy, head: dict[str, Any], cfg: StudyConfig
                    ) -> tuple[list[dict], list[dict], list[dict], dict[str, Any], gaps.CourseTrace]:
    """``evaluate_setting`` for any policy and env (its curriculum off), with ``head`` (the label columns) in front
    of every row."""
    eval_cfg = dataclasses.replace(cfg.evaluation, speeds=cfg.speeds or (env.config.speed_range[1],))
    rows, record = gaps.evaluate_gap_crossing(env, policy, eval_cfg)
    layouts, _ = gaps.eval_courses(env.config.course, eval_cfg)
    cot = np.asarray(gaps.block_cost_of_transport(record, eval_cfg, env.mass, env.dt))
    gait = jax.tree.map(np.asarray, gaps.gap_gaits(record, layouts, eval_cfg, cfg.gaits, env.dt))
    keys = ("width", "speed", "courses", "success", "success_low", "success_high", "gaps_crossed", "mean_speed",
            "peak_force")
    study_rows = [{**head, **{k: r[k] for k in keys}, "cot": float(c), "airborne_near_gaps": r["airborne_near_gaps"],
                   "falls_near_gaps": r["falls_near_gaps"], "time_near_gaps": r["time_near_gaps"],
                   **{k: r[k] for k in gaps.ORIENTATION_COLUMNS},
                   "fall_rate": r["fall_rate"], **{k: r[k] for k in gaps.SMOOTHNESS_COLUMNS}}
                  for r, c in zip(rows, cot)]
    blocks = gaps.eval_blocks(eval_cfg)
    gait_rows, pooled, counts = gait_tables(head, gait, blocks, cfg.gaits.wide_gap)
    for r, (_, _, episodes) in zip(study_rows, blocks):
        r.update(phase_shift_columns(gait, episodes))
    fall_rows = [{**head, **r} for r in gaps.fall_hazard_table(record, layouts, eval_cfg,
                                                              env.config.course.landing_length_range)]
    summary = {**summarize(head, study_rows, pooled, cfg.switch_margin), **phase_shift_columns(gait, slice(None)),
               "episode_counts": counts}
    width, speed, episode = example_course(eval_cfg)
    trace = gaps.course_trace(record, layouts, episode, env.dt)
    summary["example_course"] = {"width": width, "speed": speed, "episode": episode,
                                 "gaps_crossed": trace.gaps_crossed, "fell": trace.fell}
    return study_rows, gait_rows, fall_rows, summary, trace


def main_gait(row: dict[str, Any]) -> str | None:
    """The most frequent gait label of a gait row; None when "other" (no regular gait) is at least as
    frequent as every regular gait, or the row has no window."""
    shares = {g: row[g] for g in GAITS if np.isfinite(row[g]) and row[g] > 0.0}
    best = max(shares, key=lambda g: (shares[g], g != "other")) if shares else None
    return None if best == "other" else best


def pronk_switch(near: dict[str, Any], away: dict[str, Any], margin: float) -> bool:
    """Trot is the main gait away from gaps and the pronk share at gap crossings exceeds it there by ``margin``."""
    return main_gait(away) == "trot" and bool(np.isfinite(near["pronk"])) and \
        near["pronk"] - np.nan_to_num(away["pronk"]) >= margin


def summarize(head: dict[str, Any], study_rows: list[dict], pooled: dict[str, dict], margin: float) -> dict[str, Any]:
    """One gap_summary row (``head`` in front): means over the widths and speeds, gaits pooled over all windows;
    ``near``, ``away`` and ``near_wide`` are ``gait_tables``' pooled rows."""
    near, away = pooled["near_gaps"], pooled["away"]

    def mean(key: str) -> float:
        values = np.asarray([r[key] for r in study_rows], dtype=float)
        return float(np.mean(values[np.isfinite(values)])) if np.isfinite(values).any() else math.nan

    return {**head, "success": mean("success"), "gaps_crossed": mean("gaps_crossed"),
            "mean_speed": mean("mean_speed"), "peak_force": mean("peak_force"), "cot": mean("cot"),
            "airborne_near": near["airborne"], "airborne_away": away["airborne"],
            "windows_near": near["windows"], "windows_away": away["windows"],
            "pronk_near": near["pronk"], "pronk_away": away["pronk"], "trot_near": near["trot"],
            "trot_away": away["trot"], "main_gait_near": main_gait(near) or "-",
            "main_gait_away": main_gait(away) or "-", "trot_to_pronk": pronk_switch(near, away, margin),
            "flight_near": near["flight"], "flight_away": away["flight"],
            **{f"{col}_{side}": row[col] for col in ("cpg_trot", "cpg_pronk", "cpg_other")
               for side, row in (("near", near), ("away", away))},
            **{k: mean(k) for k in gaps.SMOOTHNESS_COLUMNS}, "near": near, "away": away,
            "near_wide": pooled["near_wide_gaps"]}


# ----- the answer ----------------------------------------------------------------------------------
def _pct(x: float) -> str:
    return f"{100 * x:.0f}%" if np.isfinite(x) else "n/a"


def footfalls_text(row: dict[str, Any]) -> str:
    """'FR 0.50 / HL 0.50 / HR 0.00 cycles (consistency 1.00 / 1.00 / 1.00), duty 0.50' from a gap_gaits row."""
    def num(x: float) -> str:
        return f"{x:.2f}" if np.isfinite(x) else "n/a"

    phases = " / ".join(f"{leg} {num(row['phase_' + leg])}" for leg in FOOTFALL_LEGS)
    consistency = " / ".join(num(row["consistency_" + leg]) for leg in FOOTFALL_LEGS)
    return f"{phases} cycles (consistency {consistency}), duty {num(row['duty'])}"


def _mostly(gait: str) -> str:
    return "no regular gait" if gait == "-" else f"mostly {gait}"


def trend(values: Sequence[float], tol: float = 1e-9) -> str:
    """'rises', 'falls', 'stays flat', 'changes non-monotonically' or 'undetermined' (a NaN or < 2 values)."""
    v = np.asarray(values, dtype=float)
    if v.size < 2 or not np.all(np.isfinite(v)):
        return "undetermined"
    d = np.diff(v)
    if np.all(np.abs(d) <= tol):
        return "stays flat"
    if np.all(d >= -tol):
        return "rises"
    if np.all(d <= tol):
        return "falls"
    return "changes non-monotonically"


def viability_series(summaries: Sequence[dict]) -> list[dict]:
    """The summaries of the settings that differ only in the viability level (the largest such group,
    the train_gap defaults first on a tie), ordered zero -> high."""
    groups: dict[tuple, list[dict]] = {}
    for s in summaries:
        groups.setdefault((s["obs"], s["force"], s["power"]), []).append(s)
    default = (train_gap.DEFAULT_OBS, rewards.DEFAULT_LEVELS["force"], rewards.DEFAULT_LEVELS["power"])
    key = max(groups, key=lambda k: (len(groups[k]), k == default)) if groups else None
    series = groups.get(key, [])
    return sorted(series, key=lambda s: rewards.WEIGHT_LEVELS.index(s["viability"])) if len(series) > 1 else []


def answer(summaries: Sequence[dict], margin: float) -> list[str]:
    """Plain-language answers to the study's question, computed from the per-setting summaries."""
    lines = []
    high = [s for s in summaries if s["viability"] == "high"]
    if high:
        switching = [s["setting"] for s in high if s["trot_to_pronk"]]
        verdict = (f"yes, in {len(switching)} of {len(high)} high-viability setting(s) ({', '.join(switching)})"
                   if switching else f"no, in none of the {len(high)} high-viability setting(s)")
        lines.append(f"- **Trot -> pronk switching in front of gaps under high viability weight: {verdict}.** "
                     f"(Criterion: trot is the main gait in windows away from gaps, and the pronk share of the "
                     f"windows ending at gap crossings is at least {100 * margin:.0f} points above the pronk share "
                     "away from gaps.)")
        for s in high:
            lines.append(f"  - {s['setting']}: away from gaps {_mostly(s['main_gait_away'])} "
                         f"(trot {_pct(s['trot_away'])} of {s['windows_away']} windows), at gap crossings "
                         f"{_mostly(s['main_gait_near'])} (pronk {_pct(s['pronk_near'])} of {s['windows_near']} "
                         f"windows vs {_pct(s['pronk_away'])} away); all four feet airborne in "
                         f"{_pct(s['airborne_near'])} of the samples near gaps vs {_pct(s['airborne_away'])} away; "
                         f"touchdowns after FL {footfalls_text(s['near'])} at gap crossings vs "
                         f"{footfalls_text(s['away'])} away. From the CPG phases: pronk {_pct(s['cpg_pronk_near'])} "
                         f"of the windows at gap crossings vs {_pct(s['cpg_pronk_away'])} away, trot "
                         f"{_pct(s['cpg_trot_near'])} vs {_pct(s['cpg_trot_away'])}; an all-four-feet flight event in "
                         f"{_pct(s['flight_near'])} of the windows at gap crossings vs {_pct(s['flight_away'])} away.")
    else:
        lines.append("- **Trot -> pronk switching under high viability weight: not answered** (no v=high setting).")
    series = viability_series(summaries)
    if series:
        levels = " -> ".join(s["viability"] for s in series)
        group = f"obs={series[0]['obs']}, f={series[0]['force']}, p={series[0]['power']}"
        for key, name in (("success", "crossing success"), ("pronk_near", "pronk share at gap crossings"),
                          ("airborne_near", "all-feet-airborne fraction near gaps"),
                          ("cpg_pronk_near", "CPG-phase pronk share at gap crossings"),
                          ("flight_near", "share of gap-crossing windows with a flight event")):
            shown = np.round(100 * np.array([s[key] for s in series], dtype=float))  # the trend of what is printed
            numbers = ", ".join(f"{s['viability']} {_pct(s[key])}" for s in series)
            lines.append(f"- **From {levels} viability weight ({group}), {name} {trend(shown)}:** {numbers}.")
        switching = [s["viability"] for s in series if s["trot_to_pronk"]]
        lines.append("- Trot -> pronk switching appears at viability level(s) " + ", ".join(switching) + "."
                     if switching else "- Trot -> pronk switching appears at none of these viability levels.")
    else:
        lines.append("- **Zero -> high weights: not answered** (no two settings that differ only in the viability "
                     "level).")
    variants = [s for s in summaries if (s["viability"], s["force"], s["power"]) ==
                tuple(rewards.DEFAULT_LEVELS[t] for t in TERMS)]
    if len({s["obs"] for s in variants}) > 1:
        best = max(variants, key=lambda s: np.nan_to_num(s["success"], nan=-1.0))
        lines.append("- **Observation variants** (default weights): crossing success "
                     + ", ".join(f"{s['obs']} {_pct(s['success'])}" for s in variants)
                     + f"; highest: {best['obs']}.")
    return lines


# ----- outputs ----------------------------------------------------------------------------------
def plot_all(out: pathlib.Path, study_rows: list[dict], summaries: list[dict]) -> None:
    """success_vs_width.png and gait_shares.png."""
    curves: dict[str, list[tuple[float, float]]] = {}
    multi_speed = len({r["speed"] for r in study_rows}) > 1
    for r in study_rows:
        label = f"{r['setting']} @ {r['speed']:g} m/s" if multi_speed else r["setting"]
        curves.setdefault(label, []).append((r["width"], r["success"]))
    widths = [w for w, _ in next(iter(curves.values()))]
    plots.plot_gap_success(widths, {k: [s for _, s in v] for k, v in curves.items()}, out / "success_vs_width.png",
                           title="Gap crossing success per setting")
    names = [s["setting"] for s in summaries]
    plots.plot_gait_shares(names, GAITS, [[s["near"][g] for g in GAITS] for s in summaries],
                           [[s["away"][g] for g in GAITS] for s in summaries],
                           [s["airborne_near"] for s in summaries], [s["airborne_away"] for s in summaries],
                           out / "gait_shares.png")


def course_title(slug: str, example: dict[str, Any], gaps_crossed: int, fell: bool) -> str:
    """The course plots' title: the example's gap width (NaN for the authors' fixed course), v_max, the outcome."""
    course = "the authors' course" if math.isnan(example["width"]) else f"{example['width']:g} m gaps"
    return (f"{slug}: {course}, v_max {example['speed']:g} m/s, {gaps_crossed} gap{'' if gaps_crossed == 1 else 's'} "
            f"crossed, {'fell' if fell else 'did not fall'}")


def plot_course(out: pathlib.Path, slug: str, trace: gaps.CourseTrace, example: dict[str, Any]) -> None:
    """course_cpg_<slug>.png (CPG inputs per leg, shaded while that foot is over a gap; Supplementary Fig. 8),
    course_footfalls_<slug>.png (stance bars) and course_orientation_<slug>.png (body roll and pitch; Supplementary
    Fig. 7), both shaded while the base is over a gap, of one example course."""
    if trace.t.size < 2:
        _LOG.warning("%s: the example course ended after %d step(s); no course plots", slug, trace.t.size)
        return
    title = course_title(slug, example, trace.gaps_crossed, trace.fell)
    plots.plot_cpg_commands(trace.t, trace.cpg_freq, trace.cpg_amp, trace.foot_offset, out / f"course_cpg_{slug}.png",
                            shade=trace.feet_over_gap, title=title)
    plots.plot_gait_diagram(trace.contact, trace.dt, out / f"course_footfalls_{slug}.png",
                            title=title, shade=trace.base_over_gap)
    if trace.roll_pitch is not None:
        plots.plot_orientation(trace.t, trace.roll_pitch[:, 0], trace.roll_pitch[:, 1],
                               out / f"course_orientation_{slug}.png", shade=trace.base_over_gap, title=title)


def device_line() -> str:
    devices = jax.devices()
    return f"{len(devices)} x {devices[0].platform} ({devices[0].device_kind})"


def write_report(out: pathlib.Path, command: str, cfg: StudyConfig, policies: dict[str, str],
                 lines: list[str], quick: bool) -> None:
    e, g = cfg.evaluation, cfg.gaits
    widths = ", ".join(f"{w:g}" for w in e.widths)
    text = ["# Gap crossing: reward-weight sweep and observation variants", "",
            f"Command: `{command}`", f"Device: {device_line()}", ""]
    if quick:
        text += ["**--quick run: tiny, barely trained policies; the numbers below are meaningless.**", ""]
    text += ["Policies: " + ", ".join(f"{k} `{v}`" for k, v in policies.items()) + ".",
             f"Evaluation: {e.courses} fixed courses per (width, v_max), widths {widths} "
             f"m, v_max {'from --eval_speeds' if cfg.speeds else 'the top of each training range'}, "
             f"{e.seconds:g} s per episode, seed {e.seed}. Near gaps: base within {e.near_gap:g} m of a gap; "
             f"away: farther, after the first {e.warmup_s:g} s. Gait windows: {g.window_s:g} s ending where the "
             f"base crosses each gap, vs windows every {g.hop_s:g} s with the base farther than "
             f"{g.away_distance:g} m from every gap (debounced contacts: stance and flight runs of up to "
             f"{2 * g.debounce} samples removed; gait.classify_gait). Footfalls "
             "(gap_gaits `phase_<leg>`, `consistency_<leg>`, `phase_windows_<leg>`, `duty`): each leg's touchdown "
             "phase after FL in cycles, circular mean over the windows in which it touched down inside an FL stride "
             "(a trot has FR 0.5, HL 0.5, HR 0; a pronk all 0), its consistency across them (mean resultant length, "
             "1 = the same every window), how many windows that was, mean duty factor. The same windows' gait from "
             "the CPG phases (gap_gaits `cpg_<gait>`, gait.classify_phases: each leg's circular mean phase lag behind "
             f"FL within {g.phases.phase_tol:g} cycles of a gait's, phase locking at least {g.phases.min_locking:g}; "
             "no complete stride needed) and the share of them holding an all-four-feet flight of at least "
             f"{1000 * g.min_flight_s:g} ms (`flight`). CPG-input smoothness (gap_study `action_saturation`, "
             "`action_jump`): the share of live steps and action components with |a| >= "
             f"{smoothness.SmoothnessConfig().saturation:g} and the mean |a_t - a_(t-1)|. Gait change at the gaps "
             "(gap_study and gap_summary `phase_shift`, `phase_shift_low`, `phase_shift_high`; gaps.phase_shift): "
             "the mean over FR, HL, HR of the circular distance (cycles, 0 to 0.5) between the touchdown phases after "
             "FL pooled at crossings and away (trot away, pronk near: 1/3; one gait throughout: 0), with a 95% "
             "interval from resampling the episodes.", "",
             "## Answer (computed from the tables)", "", *lines, "",
             "## Figures", "",
             "- `success_vs_width.png`: crossing success (% of courses) vs gap width (m), one curve per setting.",
             "- `gait_shares.png`: left, the share of each gait among the windows ending at gap crossings (left bar) "
             "and away from gaps (right bar, hatched) per setting; right, the share of samples with all four feet "
             "airborne near vs away from gaps.",
             f"- `course_cpg_<setting>.png`, `course_footfalls_<setting>.png`, `course_orientation_<setting>.png`: one "
             f"course per setting, the first of the widest width ({max(e.widths):g} m) at the first v_max: the CPG "
             "inputs per leg (frequency, amplitude mu, foot offset x_off; shaded while that foot is over a gap, as "
             "Supplementary Fig. 8), the stance bars per leg and the body roll and pitch (Supplementary Fig. 7; both "
             "shaded while the base is over a gap), until the episode ended.", "",
             *((out / f"{name}.md").read_text() for name in ("gap_summary", "gap_study", "gap_gaits", "gap_falls"))]
    (out / "report.md").write_text("\n".join(text) + "\n")


def run(args: argparse.Namespace, command: str) -> dict | None:
    """The whole study; returns the summary, or None if training stopped at --time_limit."""
    t0 = time.monotonic()
    if args.setup != "ours":
        raise ValueError("gap_study sweeps the settings of our setup; the authors' setup and its switches are "
                         "experiments.transition_ablation's")
    if args.time_limit is not None:
        validation.require_float("--time_limit", args.time_limit, low=0.0, open_low=True)
    if any(getattr(args, k) is not None for k in ("coordinator", "num_processes", "process_id")):
        raise ValueError("gap_study trains on one host; train multi-host with experiments.train_gap or sweep, "
                         "then pass --policy SLUG=PATH")
    cfg = study_config_from_args(args)
    settings, given = plan_settings(args)
    out = pathlib.Path(args.out)
    loaded = {s: load_setting_policy(s, path) for s, path in given.items()}  # fail fast on bad checkpoints
    first_interval_s = None  # of the last training call: what the next one needs at least
    for setting in settings:
        if setting in loaded:
            continue
        left = common.time_for_next_call(args.time_limit, time.monotonic() - t0, first_interval_s)
        result = train_setting(args, setting, out / f"train_{setting.slug}", left) if left != 0 else None
        if result is None:
            _LOG.warning("stopped at --time_limit before %s finished training; rerun the same command with --resume "
                         "to go on (nothing evaluated yet)", setting.slug)
            return None
        first_interval_s = result.first_interval_s
        loaded[setting] = load_setting_policy(setting, result.policy_path)
    study_rows, gait_rows, fall_rows, summaries = [], [], [], []
    for setting in settings:
        sp = loaded[setting]
        rows, g_rows, f_rows, summary, trace = evaluate_setting(sp, cfg)
        plot_course(out, setting.slug, trace, summary["example_course"])
        study_rows += rows
        gait_rows += g_rows
        fall_rows += f_rows
        summaries.append(summary)
        for r in rows:
            _LOG.info("%s width %.2f m, v_max %.2f m/s: success %.0f%%, %.2f gaps, CoT %.2f", setting.slug, r["width"],
                      r["speed"], 100 * r["success"], r["gaps_crossed"], r["cot"])
    kept_apart = ("near", "away", "near_wide", "example_course", "episode_counts")  # not columns of the summary
    table = [{k: v for k, v in s.items() if k not in kept_apart} for s in summaries]
    common.write_rows(study_rows, out, "gap_study", "Gap crossing per setting, width and v_max")
    common.write_rows(gait_rows, out, "gap_gaits", "Gaits near gaps (windows ending at gap crossings) and away "
                                                   "from gaps: airborne fraction and gait shares")
    common.write_rows(fall_rows, out, "gap_falls", "Falls per reached gap by the length (m) of the landing after "
                                                   "it (last row of each block: the final platform)")
    common.write_rows(table, out, "gap_summary", "Per setting, over all widths and speeds")
    plot_all(out, study_rows, summaries)
    lines = answer(summaries, cfg.switch_margin)
    policies = {sp.setting.slug: str(sp.path) for sp in (loaded[s] for s in settings)}
    write_report(out, command, cfg, policies, lines, args.quick)
    summary = {"command": command, "device": device_line(), "policies": policies, "settings": summaries,
               "answer": lines, "config": dataclasses.asdict(cfg)}
    common.write_json(summary, out / "summary.json")
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; see the module docstring. Bad input exits with status 2, a --time_limit stop with 3."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    common.setup()
    try:
        summary = run(args, shlex.join(["python", "-m", "experiments.gap_study", *argv]))
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    if summary is None:  # --time_limit stopped the training: nothing evaluated, not done
        return common.EXIT_INCOMPLETE
    for line in summary["answer"]:
        _LOG.info("%s", line)
    _LOG.info("report at %s", pathlib.Path(args.out) / "report.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
