"""Walk vs trot across speeds: where the walk -> trot transition pays off (CoT, lateral DCM offset, push).

For walk and trot policies on flat ground (one or more per gait, one per training seed), at every commanded speed:
  * unpushed runs: cost of transport from the motors' work (the joints' passive dissipation beside it), lateral
    / longitudinal DCM offset, fall rate, observed gait;
  * the lateral push test (Supplementary Method 4): 50 runs of 7 s per force, a 0.7 s push at a random moment,
    fall below 0.15 m; survival rate vs force on a grid, and the largest force survived found by bisection to
    --push_resolution (2.5 N).
Across seeds: each measure's mean and 95% interval (Student t) per gait and speed, the speed at which the two
gaits' mean cost of transport crosses, and whether the seed intervals separate on either side of it. The report
says, from the data, from which speed on trot beats walk in each measure.

Examples:
  python -m experiments.flat_gait_transition --walk_policy runs/walk_s0/policy runs/walk_s1/policy \
      runs/walk_s2/policy --trot_policy runs/trot_s0/policy runs/trot_s1/policy runs/trot_s2/policy \
      --out runs/gait_transition
  python -m experiments.flat_gait_transition --train --train_seeds 3 --num_envs 4096 --out runs/gait_transition
  python -m experiments.flat_gait_transition --walk_policy go1_walk --trot_policy go1_trot \
      --eval_passive_joints mjcf --out runs/gait_transition_mjcf   # the MJCF's passive joints
  python -m experiments.flat_gait_transition --quick --walk_policy P --trot_policy P --out /tmp/q
  python -m experiments.flat_gait_transition --gaits walk --walk_policy P   # one gait, no comparison

Writes into --out: per_speed.csv/.md (one row per gait, seed and speed), across_seeds.csv/.md (one row per gait
and speed: mean and interval of each measure), push_survival.csv/.md, gait_transition.png (the three measures
over speed), gait_<gait>_<speed>.png, report.md and summary.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import logging
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax import validation
from cpgrl_jax.analysis import cot as cot_lib
from cpgrl_jax.analysis import dcm, gait, push
from cpgrl_jax.analysis.rollout import Trajectory, episode_summary
from cpgrl_jax.envs.scene import PASSIVE_JOINT_SOURCES
from cpgrl_jax.robots.spec import LEG_NAMES
from cpgrl_jax.viz import plots
from experiments import common, study_policies

_LOG = logging.getLogger("flat_gait_transition")

GAITS = ("walk", "trot")
"""The two gaits compared."""
STUDY_GAITS = (*GAITS, "none")
"""Couplings a policy can be studied with: "none" is the uncoupled CPG, whose gait is the policy's own."""
DEFAULT_SPEEDS = tuple(round(0.2 * i, 1) for i in range(1, 12))  # 0.2 .. 2.2 m/s


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyConfig:
    """Sizes of the study.

    Attributes:
      speeds: commanded speeds (m/s).
      episodes: unpushed runs per speed and gait.
      warmup_s: start-up time left out of every average (s).
      push: push-test settings (its ``seconds`` is also the unpushed runs' duration).
      diagram_speeds: speeds whose gait diagrams are drawn (m/s).
      diagram_s: length of the gait diagrams (s).
    """

    speeds: tuple[float, ...] = DEFAULT_SPEEDS
    episodes: int = 50
    warmup_s: float = 1.0
    push: push.PushTestConfig = dataclasses.field(default_factory=push.PushTestConfig)
    diagram_speeds: tuple[float, ...] = (0.6, 1.6)
    diagram_s: float = 2.0

    def __post_init__(self):
        if not self.speeds or min(self.speeds) < 0.0 or self.episodes < 1:
            raise ValueError(f"need speeds >= 0 (m/s) and episodes >= 1, got {self.speeds}, {self.episodes}")
        if not 0.0 <= self.warmup_s < self.push.seconds:
            raise ValueError(f"warmup_s must be in [0, {self.push.seconds}) s, got {self.warmup_s}")


QUICK = StudyConfig(speeds=(0.5, 1.0), episodes=4, warmup_s=0.5, diagram_speeds=(0.5,), diagram_s=1.0,
                    push=push.PushTestConfig(forces=(0.0, 40.0), trials=2, seconds=2.0, earliest_start_s=0.5,
                                             recovery_s=0.5, resolution=10.0, chunk_size=8))
"""CPU smoke sizes: unpushed and pushed batches are both 8 episodes, so they share one compile."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    study_policies.add_policy_args(parser, STUDY_GAITS, seeds=True)
    parser.add_argument("--gaits", nargs="+", choices=STUDY_GAITS, default=list(GAITS),
                        help="couplings to study (default walk and trot, compared; none: an uncoupled policy, whose "
                             "footfalls and CPG phase lags per speed show the gait it chose)")
    parser.add_argument("--speeds", type=float, nargs="+", default=None, help="commanded speeds, m/s")
    parser.add_argument("--episodes", type=int, default=None, help="unpushed runs per speed and gait (default 50)")
    parser.add_argument("--trials", type=int, default=None, help="pushed runs per speed and force (default 50)")
    parser.add_argument("--max_force", type=float, default=None, help="largest push tested, N (default 150)")
    parser.add_argument("--force_levels", type=int, default=None, help="force levels 0..max_force (default 16)")
    parser.add_argument("--seconds", type=float, default=None, help="run duration, s (default 7)")
    parser.add_argument("--push_resolution", type=float, default=None,
                        help="bisect the largest push survived down to this bracket, N (default 2.5; 0: the grid's)")
    parser.add_argument("--chunk_size", type=int, default=None, help="episodes per compiled rollout call")
    parser.add_argument("--eval_passive_joints", default=None, choices=PASSIVE_JOINT_SOURCES,
                        help="evaluate every policy with these passive joint terms (default: each checkpoint's)")
    return parser.parse_args(argv)


def study_config_from_args(args: argparse.Namespace) -> StudyConfig:
    """The default (or --quick) sizes with the command-line overrides applied."""
    cfg = QUICK if args.quick else StudyConfig()
    push_cfg = cfg.push
    if args.max_force is not None or args.force_levels is not None:
        top = args.max_force if args.max_force is not None else push_cfg.forces[-1]
        levels = args.force_levels if args.force_levels is not None else len(push_cfg.forces)
        if levels < 2:
            raise ValueError(f"--force_levels must be >= 2, got {levels}")
        push_cfg = dataclasses.replace(push_cfg, forces=tuple(float(f) for f in np.linspace(0.0, top, levels)))
    for name, value in (("trials", args.trials), ("seconds", args.seconds), ("chunk_size", args.chunk_size)):
        if value is not None:
            push_cfg = dataclasses.replace(push_cfg, **{name: value})
    if args.push_resolution is not None:
        validation.require_float("--push_resolution", args.push_resolution, low=0.0)
        push_cfg = dataclasses.replace(push_cfg, resolution=args.push_resolution or None)
    updates = {"push": push_cfg}
    if args.speeds:
        updates["speeds"] = tuple(args.speeds)
        updates["diagram_speeds"] = tuple(sorted({args.speeds[0], args.speeds[-1]}))
    if args.episodes is not None:
        updates["episodes"] = args.episodes
    return dataclasses.replace(cfg, **updates)


# ----- per-episode measures of unpushed runs -----------------------------------------------------
def _after(traj: Trajectory, warmup_s: float) -> np.ndarray:
    """(T, 1) bool, samples at or after the warm-up."""
    return (np.arange(traj.alive.shape[0]) * traj.dt >= warmup_s)[:, None]


def dcm_offsets(traj: Trajectory, warmup_s: float) -> tuple[dcm.DcmOffsetSummary, np.ndarray]:
    """Per-episode DCM offset in the heading frame, over alive stance samples after the warm-up.

    CoM = whole-robot CoM (``com_pos``), its velocity by central finite differences over ``dt``,
    omega0 from the CoM height above the (flat) ground, CoP from the foot positions and normal
    forces (flight samples masked). The offset is rotated by -yaw into the base heading frame.

    Returns:
      (DcmOffsetSummary with (N,) lateral mean |gamma_y| and longitudinal mean gamma_x (m),
      (N,) flight fraction: alive samples after the warm-up without a CoP).
    """
    com = np.asarray(traj.com_pos)
    vel = np.gradient(com[..., :2], traj.dt, axis=0)
    xi = dcm.dcm(com[..., :2], vel, dcm.lipm_omega0(np.maximum(com[..., 2], 1e-3)))
    cop, valid = dcm.center_of_pressure(traj.foot_pos, traj.foot_force)
    gamma = np.asarray(dcm.dcm_offset(xi, cop))
    yaw = np.asarray(traj.rpy[..., 2])
    c, s = np.cos(yaw), np.sin(yaw)
    heading = np.stack([c * gamma[..., 0] + s * gamma[..., 1], -s * gamma[..., 0] + c * gamma[..., 1]], axis=-1)
    considered = np.asarray(traj.alive) & _after(traj, warmup_s)
    valid = np.asarray(valid)
    flight = 1.0 - (valid & considered).sum(axis=0) / np.maximum(considered.sum(axis=0), 1)
    return dcm.summarize_dcm_offset(heading, valid & considered), flight


def cost_of_transport(traj: Trajectory, warmup_s: float, min_speed: float = 0.05,
                      passive: bool = False) -> np.ndarray:
    """(N,) CoT of each episode after the warm-up, from the motors' mechanical power sum |tau dq| (``passive``:
    from the power the joints' passive damping and friction dissipate instead); NaN for episodes that fell or
    did not move forward (mean speed below ``min_speed`` m/s, where the CoT is meaningless)."""
    keep = _after(traj, warmup_s)[:, 0]
    power = np.asarray(traj.passive_power if passive else traj.power)[keep]
    vx = np.asarray(traj.base_lin_vel[..., 0])[keep]
    values = np.asarray(cot_lib.cost_of_transport(power, vx, traj.mass))
    return np.where(np.asarray(traj.alive[-1]) & (vx.mean(axis=0) >= min_speed), values, np.nan)


def observed_gaits(traj: Trajectory, warmup_s: float) -> tuple[np.ndarray, gait.GaitFeatures]:
    """(N,) gait class index (``gait.GAITS``) and the N episodes' footfall features after the warm-up."""
    contacts = np.asarray(traj.contact)[_after(traj, warmup_s)[:, 0]].swapaxes(0, 1)
    classes = jax.vmap(functools.partial(gait.classify_gait, dt=traj.dt))(contacts)
    features = jax.vmap(functools.partial(gait.gait_features, dt=traj.dt))(contacts)
    return np.asarray(classes), jax.tree.map(np.asarray, features)


def cpg_lags(traj: Trajectory, warmup_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Each leg's CPG phase behind FL's, (theta_FL - theta_leg) / 2 pi, per episode after the warm-up.

    Returns:
      ((N, 4) circular mean lag in [0, 1) cycles (FL's 0), (N, 4) mean resultant length: 1 when the lag holds
      still, as it does under a coupling).
    """
    theta = np.asarray(traj.cpg_theta)
    lag = (theta[..., :1] - theta) / (2.0 * np.pi)
    keep = np.asarray(traj.alive) & _after(traj, warmup_s)
    mean, resultant = gait.circular_mean(lag, keep[..., None], axis=0)
    return np.asarray(mean), np.asarray(resultant)


def touchdown_columns(features: gait.GaitFeatures) -> dict[str, float]:
    """Table columns of a group of episodes: ``phase_<leg>``, each leg's touchdown phase relative to
    FL (cycles; circular mean of the episodes' own means, episodes without a touchdown of that leg
    left out), and ``phase_coherence``, the mean over episodes of the least mean resultant length
    over those legs (1: every stride alike; a gait label needs >= 0.8)."""
    mean, _ = gait.circular_mean(features.phase, features.coherence > 0, axis=0)
    others = [i for i, leg in enumerate(LEG_NAMES) if leg != "FL"]
    columns = {f"phase_{LEG_NAMES[i]}": float(mean[i]) for i in others}
    columns["phase_coherence"] = float(np.mean(np.min(features.coherence[:, others], axis=-1)))
    return columns


def _nanmean(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")


def _majority(labels: np.ndarray) -> str:
    values, counts = np.unique(labels, return_counts=True)
    return gait.GAITS[int(values[np.argmax(counts)])]


# ----- one gait --------------------------------------------------------------------------------------
def unpushed_runs(gp: study_policies.GaitPolicy, cfg: StudyConfig, key: jax.Array) -> Trajectory:
    """``episodes`` unpushed runs per speed (speed-major), through the push test's compiled rollout."""
    commands = np.repeat(np.asarray(cfg.speeds, np.float32), cfg.episodes)
    return push.push_rollout(gp.env, gp.policy, key, commands, 0, jnp.zeros(3), cfg.push.num_steps(gp.env.dt),
                             duration_s=cfg.push.duration_s, chunk_size=cfg.push.chunk_size)


def speed_rows(gait_name: str, traj: Trajectory, sweep: push.PushSweepResult, cfg: StudyConfig,
               seed: int = 0) -> list[dict]:
    """One table row per speed for one policy of a gait (``seed``: its index among the gait's policies)."""
    summary = jax.tree.map(np.asarray, episode_summary(traj, cfg.warmup_s))
    offsets, flight = dcm_offsets(traj, cfg.warmup_s)
    cot = cost_of_transport(traj, cfg.warmup_s)
    cot_passive = cost_of_transport(traj, cfg.warmup_s, passive=True)
    classes, features = observed_gaits(traj, cfg.warmup_s)
    lags, lag_coherence = cpg_lags(traj, cfg.warmup_s)
    rows = []
    for i, speed in enumerate(cfg.speeds):
        sl = slice(i * cfg.episodes, (i + 1) * cfg.episodes)
        standing = ~summary["fell"][sl]
        rows.append({
            "gait": gait_name, "seed": seed, "speed": float(speed),
            "mean_speed": _nanmean(np.where(standing, summary["mean_speed"][sl], np.nan)),
            "fall_rate": float(np.mean(summary["fell"][sl])), "cot": _nanmean(cot[sl]),
            "cot_passive": _nanmean(cot_passive[sl]),
            "dcm_lateral_m": _nanmean(np.where(standing, offsets.lateral[sl], np.nan)),
            "dcm_longitudinal_m": _nanmean(np.where(standing, offsets.longitudinal[sl], np.nan)),
            "flight_fraction": float(np.mean(flight[sl])),
            "max_push_N": float(sweep.max_force[i]),
            "max_push_bracket_N": float(np.diff(sweep.max_force_bracket[i])[0]),
            "observed_gait": _majority(classes[sl]),
            "duty_factor": float(np.mean(features.duty_factor[sl])),
            **touchdown_columns(jax.tree.map(lambda x: x[sl], features)),
            **{f"cpg_lag_{leg}": float(gait.circular_mean(lags[sl, j], axis=0)[0])
               for j, leg in enumerate(LEG_NAMES) if leg != "FL"},
            "cpg_lag_coherence": float(np.mean(np.min(lag_coherence[sl, 1:], axis=-1))), "episodes": cfg.episodes,
        })
    return rows


def study_gait(gp: study_policies.GaitPolicy, cfg: StudyConfig, key: jax.Array, out: pathlib.Path, seed: int = 0):
    """Unpushed runs, push sweep and (for the first seed) gait diagrams of one policy of a gait; returns (rows,
    survival rows). Every seed of a gait gets the same ``key``: their runs differ only by the policy."""
    k_runs, k_push = jax.random.split(key)
    traj = unpushed_runs(gp, cfg, k_runs)
    sweep = push.push_sweep(gp.env, gp.policy, cfg.speeds, cfg.push, k_push)
    rows = speed_rows(gp.gait, traj, sweep, cfg, seed)
    for r in rows:
        _LOG.info("%s seed %d %.2f m/s: speed %.2f, falls %.0f%%, CoT %.3f (+%.3f passive), lateral DCM %.4f m, "
                  "max push %.1f N (+%.1f) (%s)", gp.gait, seed, r["speed"], r["mean_speed"], 100 * r["fall_rate"],
                  r["cot"], r["cot_passive"], r["dcm_lateral_m"], r["max_push_N"], r["max_push_bracket_N"],
                  r["observed_gait"])
    if seed == 0:
        draw_diagrams(gp.gait, traj, cfg, out)
    survival = [{"gait": gp.gait, "seed": seed, **row} for row in push.survival_rows(sweep)]
    return rows, survival


def draw_diagrams(gait_name: str, traj: Trajectory, cfg: StudyConfig, out: pathlib.Path) -> None:
    """Gait diagram of the first episode at each of ``diagram_speeds`` (nearest tested speed)."""
    t0 = int(round(cfg.warmup_s / traj.dt))
    t1 = min(traj.contact.shape[0], t0 + int(round(cfg.diagram_s / traj.dt)))
    for target in cfg.diagram_speeds:
        i = int(np.argmin(np.abs(np.asarray(cfg.speeds) - target)))
        contacts = np.asarray(traj.contact[t0:t1, i * cfg.episodes])
        plots.plot_gait_diagram(contacts, traj.dt, out / f"gait_{gait_name}_{cfg.speeds[i]:.1f}.png",
                                title=f"{gait_name} policy at {cfg.speeds[i]:.1f} m/s")


# ----- across seeds -------------------------------------------------------------------------------
SEED_MEASURES = ("cot", "cot_passive", "dcm_lateral_m", "max_push_N", "fall_rate", "mean_speed")
"""Per-seed row keys summarised across seeds (mean and 95% interval)."""


def seed_interval(values, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) of the mean of per-seed values: Student t interval at ``level`` over the finite values;
    NaN bounds with fewer than two of them (and a NaN mean with none)."""
    from scipy import stats  # pylint: disable=import-outside-toplevel

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    mean = float(np.mean(x))
    if x.size < 2:
        return mean, float("nan"), float("nan")
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * np.std(x, ddof=1) / np.sqrt(x.size))
    return mean, mean - half, mean + half


def across_seeds(rows: list[dict]) -> list[dict]:
    """One row per (gait, speed): ``seeds``, and per measure of ``SEED_MEASURES`` its ``<m>`` (mean over seeds),
    ``<m>_low`` and ``<m>_high`` (95% interval), plus the widest push bracket (``max_push_bracket_N``)."""
    out = []
    for g in dict.fromkeys(r["gait"] for r in rows):
        for v in dict.fromkeys(r["speed"] for r in rows if r["gait"] == g):
            group = [r for r in rows if r["gait"] == g and r["speed"] == v]
            row = {"gait": g, "speed": v, "seeds": len(group)}
            for m in SEED_MEASURES:
                row[m], row[f"{m}_low"], row[f"{m}_high"] = seed_interval([r[m] for r in group])
            row["max_push_bracket_N"] = float(np.nanmax([r["max_push_bracket_N"] for r in group]))
            out.append(row)
    return out


# ----- walk vs trot --------------------------------------------------------------------------------
def trot_better(walk, trot, lower_is_better: bool) -> np.ndarray:
    """(S,) bool, trot better than walk at each speed; a NaN (all runs fell) loses to a number."""
    walk, trot = np.asarray(walk, float), np.asarray(trot, float)
    better = trot < walk if lower_is_better else trot > walk
    return np.where(np.isnan(trot), False, np.where(np.isnan(walk), True, better))


def transition_speed(speeds, better) -> float | None:
    """Lowest speed from which trot is better at every tested speed above it, or None."""
    better = np.asarray(better, bool)
    if not better[-1]:
        return None
    first = len(better) - int(np.argmin(better[::-1])) if not better.all() else 0
    return float(np.asarray(speeds)[first])


def crossover_speeds(speeds, walk, trot, lower_is_better: bool = True) -> list[dict]:
    """Where the gaits' mean curves cross: each sign change of the trot's advantage between two tested speeds,
    linearly interpolated.

    Returns:
      [{"speed": m/s, "to": "trot" (walk better below, trot above) or "walk"}], slowest first.
    """
    speeds = np.asarray(speeds, float)
    gain = np.asarray(walk, float) - np.asarray(trot, float)  # > 0: trot better where lower is better
    gain = gain if lower_is_better else -gain
    found = []
    for i in range(len(speeds) - 1):
        a, b = gain[i], gain[i + 1]
        if np.isfinite(a) and np.isfinite(b) and np.sign(a) != np.sign(b) and a != 0.0:
            at = speeds[i] + (speeds[i + 1] - speeds[i]) * a / (a - b) if b != 0.0 else speeds[i + 1]
            found.append({"speed": float(at), "to": "trot" if b > a else "walk"})
    return found


def separated_speeds(speeds, walk_band, trot_band, lower_is_better: bool, margin: float = 0.0) -> dict:
    """Speeds where the two gaits' seed intervals do not overlap (and their means differ by more than
    ``margin``), by which gait is better there.

    Args:
      speeds: (S,) m/s.
      walk_band, trot_band: (mean, low, high) of each gait, each (S,); NaN bounds (one seed) never separate.
      lower_is_better: the measure's direction.
      margin: the least difference of the means that counts (e.g. the push test's resolution).

    Returns:
      {"walk_better": [m/s], "trot_better": [m/s]}.
    """
    (wm, wl, wh), (tm, tl, th) = (tuple(np.asarray(x, float) for x in band) for band in (walk_band, trot_band))
    apart = (np.abs(wm - tm) > margin) & ((wh < tl) | (th < wl))
    trot_wins = (th < wl) if lower_is_better else (tl > wh)
    return {"walk_better": [float(v) for v, a, t in zip(speeds, apart, trot_wins) if a and not t],
            "trot_better": [float(v) for v, a, t in zip(speeds, apart, trot_wins) if a and t]}


MEASURES = (("cot", True, "cost of transport"), ("dcm_lateral_m", True, "lateral DCM offset"),
            ("max_push_N", False, "largest lateral push survived"))
"""(row key, lower is better, name) of the three measures compared."""


def compare(rows: list[dict], speeds: tuple[float, ...]) -> dict[str, dict]:
    """For each measure, on the rows' values (across-seed means, or one seed's): the speeds where trot beats
    walk, those where walk beats trot (ties in neither), the transition speed and the mean curves' crossovers;
    with ``<m>_low``/``<m>_high`` in the rows also the speeds where the seed intervals separate."""
    by = {g: {r["speed"]: r for r in rows if r["gait"] == g} for g in GAITS}
    result = {}
    for key, lower, name in MEASURES:
        walk = [by["walk"][float(v)][key] for v in speeds]
        trot = [by["trot"][float(v)][key] for v in speeds]
        better = trot_better(walk, trot, lower)
        worse = trot_better(trot, walk, lower)  # the same rule with the gaits swapped: walk better
        result[key] = {"name": name, "lower_is_better": lower,
                       "trot_better_at": [float(v) for v, b in zip(speeds, better) if b],
                       "walk_better_at": [float(v) for v, w in zip(speeds, worse) if w],
                       "trot_better_from": transition_speed(speeds, better),
                       "trot_better_everywhere": bool(np.all(better)),
                       "crossovers": crossover_speeds(speeds, walk, trot, lower)}
        if f"{key}_low" in by["walk"][float(speeds[0])]:
            band = {g: tuple([by[g][float(v)][f"{key}{end}"] for v in speeds] for end in ("", "_low", "_high"))
                    for g in GAITS}
            brackets = [r.get("max_push_bracket_N", 0.0) for g in GAITS for r in by[g].values()]
            finite = [b for b in brackets if np.isfinite(b)]  # inf: a force survived at the top of the grid
            margin = max(finite, default=0.0) if key == "max_push_N" else 0.0
            result[key]["separated"] = separated_speeds(speeds, band["walk"], band["trot"], lower, margin)
    return result


def energetic_transition(comparison: dict) -> float | None:
    """v*: the first crossover of the mean cost of transport from walk-cheaper to trot-cheaper (m/s), or None."""
    ups = [c["speed"] for c in comparison.get("cot", {}).get("crossovers", []) if c["to"] == "trot"]
    return ups[0] if ups else None


def study_verdict(comparison: dict, speeds: tuple[float, ...]) -> dict:
    """The issue's two tests around v*: the CoT seed intervals separate below v* (walk cheaper) and above it (trot
    cheaper), the speeds next to v* left out; the push survived differs by more than its resolution, intervals
    apart, on at least one side."""
    v_star = energetic_transition(comparison)
    if v_star is None or "separated" not in comparison.get("cot", {}):
        return {"v_star": v_star, "cot_walk_cheaper_below": None, "cot_trot_cheaper_above": None,
                "push_differs_at": None}
    speeds = np.asarray(speeds, float)
    below = [float(v) for v in speeds[speeds < v_star][:-1]]  # away from v*: not the tested speed next to it
    above = [float(v) for v in speeds[speeds > v_star][1:]]
    sep = comparison["cot"]["separated"]
    push_sep = comparison["max_push_N"].get("separated", {"walk_better": [], "trot_better": []})
    return {"v_star": v_star,
            "cot_walk_cheaper_below": bool(below) and all(v in sep["walk_better"] for v in below),
            "cot_trot_cheaper_above": bool(above) and all(v in sep["trot_better"] for v in above),
            "push_differs_at": sorted(push_sep["walk_better"] + push_sep["trot_better"])}


def _sentence(c: dict) -> str:
    walk_too = f"; walk better at {c['walk_better_at']} m/s" if c["walk_better_at"] else ""
    if c["trot_better_from"] is not None:
        if c["trot_better_everywhere"]:
            return "trot beats walk at every speed tested"
        return (f"trot beats walk from {c['trot_better_from']:.1f} m/s on (and at every faster speed tested)"
                f"{walk_too}")
    if c["trot_better_at"]:
        return f"no single crossover: trot better at {c['trot_better_at']} m/s{walk_too}"
    return "trot never beats walk over the tested speeds"


def _crossover_sentence(c: dict) -> str:
    if not c["crossovers"]:
        return ""
    return " Mean curves cross at " + ", ".join(f"{x['speed']:.2f} m/s (to {x['to']})" for x in c["crossovers"]) + "."


def _separation_sentence(c: dict) -> str:
    if "separated" not in c:
        return ""
    sep = c["separated"]
    if not sep["walk_better"] and not sep["trot_better"]:
        return " The seed intervals overlap at every speed."
    parts = [f"{g} better at {sep[f'{g}_better']} m/s" for g in GAITS if sep[f"{g}_better"]]
    return " Seed intervals apart: " + "; ".join(parts) + "."


def write_report(out: pathlib.Path, comparison: dict, verdict: dict | None, cfg: StudyConfig,
                 policies: dict[str, list[str]]) -> None:
    push_cfg = cfg.push
    resolution = (f"then bisected to {push_cfg.resolution:g} N" if push_cfg.resolution else "the grid's level")
    lines = ["# Walk vs trot on flat ground", "",
             "Policies (one per training seed): " + "; ".join(f"{g} " + ", ".join(f"`{p}`" for p in paths)
                                                               for g, paths in policies.items()) + ".",
             f"Unpushed runs: {cfg.episodes} per speed, gait and seed, {push_cfg.seconds:g} s each, first "
             f"{cfg.warmup_s:g} s left out; CoT = mean motor power sum |tau dq| / (m g v) (`cot`), the joints' "
             f"passive dissipation beside it (`cot_passive`). Push test: {push_cfg.duration_s:g} s lateral push (±y, "
             f"random) at a random moment, {push_cfg.trials} runs per force, forces {push_cfg.forces[0]:g}-"
             f"{push_cfg.forces[-1]:g} N in {len(push_cfg.forces)} levels, {resolution}; fall = base below "
             f"{push_cfg.fall_height:g} m; max push = largest force survived by >= {push_cfg.survival_threshold:.0%} "
             "of the runs. Across seeds: mean and 95% Student t interval.", "",
             "## Where trot pays off (computed from the data)", ""]
    lines += [f"- **{c['name']}** ({'lower' if c['lower_is_better'] else 'higher'} is better): {_sentence(c)}."
              + _crossover_sentence(c) + _separation_sentence(c)
              for c in comparison.values()] or [f"Only {', '.join(policies)} studied (`--gaits`): no comparison."]
    if verdict and verdict["v_star"] is not None:
        lines += ["", f"Energetic transition v* = {verdict['v_star']:.2f} m/s. Seed intervals: walk cheaper at every "
                      f"speed below it (next to v* left out): {verdict['cot_walk_cheaper_below']}; trot cheaper at "
                      f"every speed above it: {verdict['cot_trot_cheaper_above']}. Push survived differs by more "
                      f"than the resolution at {verdict['push_differs_at']} m/s."]
    elif verdict:
        lines += ["", "No walk -> trot crossover of the mean cost of transport over the tested speeds."]
    walk = ", ".join(f"{leg} {phase:g}" for leg, phase in zip(LEG_NAMES, gait.WALK_PHASES) if leg != "FL")
    lines += ["", f"Touchdown phases (`phase_<leg>`) are in cycles after FL's: a walk has {walk}, a trot FR 0.5, "
              "HL 0.5, HR 0; `phase_coherence` below 0.8 means the footfalls do not repeat stride to stride. "
              "`cpg_lag_<leg>` is the leg's oscillator phase behind FL's (cycles), `cpg_lag_coherence` how still "
              "it holds (1: locked, as under a coupling; an uncoupled policy's own choice otherwise)."]
    lines += ["", "Figures: `gait_transition.png`, `gait_<gait>_<speed>.png`; tables: `across_seeds.md`, "
              "`per_speed.md`, `push_survival.md`.", ""]
    lines.append((out / "across_seeds.md").read_text())
    (out / "report.md").write_text("\n".join(lines) + "\n")


def plot_all(out: pathlib.Path, summary_rows: list[dict], speeds: tuple[float, ...], v_star: float | None) -> None:
    gaits = [g for g in STUDY_GAITS if any(r["gait"] == g for r in summary_rows)]
    bands = {name: {g: tuple([r[f"{name}{end}"] for r in summary_rows if r["gait"] == g]
                             for end in ("", "_low", "_high")) for g in gaits}
             for name, _, _ in plots.TRANSITION_PANELS}
    seeds = sorted({r["seeds"] for r in summary_rows})
    plots.plot_gait_transition(speeds, bands, out / "gait_transition.png", transition_speed=v_star,
                               title=f"walk vs trot, {'/'.join(map(str, seeds))} seed(s) per gait")


def run(args: argparse.Namespace) -> dict:
    cfg = study_config_from_args(args)
    out = pathlib.Path(args.out or "runs/flat_gait_transition")
    out.mkdir(parents=True, exist_ok=True)
    speed = tuple(args.train_speed) if args.train_speed else (min(cfg.speeds), max(cfg.speeds))
    key = jax.random.PRNGKey(args.seed)
    rows, survival, policies = [], [], {}
    gaits = [g for g in STUDY_GAITS if g in args.gaits]
    for gait_name, k in zip(STUDY_GAITS, jax.random.split(key, len(STUDY_GAITS))):  # a gait's key whatever --gaits
        if gait_name not in gaits:
            continue
        gps = study_policies.gait_policies(args, gait_name, out, speed)
        policies[gait_name] = [str(gp.path) for gp in gps]
        for seed, gp in enumerate(gps):
            seed_rows, seed_survival = study_gait(gp, cfg, k, out, seed)
            rows += seed_rows
            survival += seed_survival
    summary_rows = across_seeds(rows)
    common.write_rows(rows, out, "per_speed", "Walk and trot policies per seed and commanded speed")
    common.write_rows(summary_rows, out, "across_seeds",
                      "Walk and trot per commanded speed: mean and 95% interval over seeds")
    common.write_rows(survival, out, "push_survival", "Lateral push survival rate per seed, speed and force")
    comparison = compare(summary_rows, cfg.speeds) if set(GAITS) <= set(gaits) else {}
    verdict = study_verdict(comparison, cfg.speeds) if comparison else None
    plot_all(out, summary_rows, cfg.speeds, verdict["v_star"] if verdict else None)
    write_report(out, comparison, verdict, cfg, policies)
    summary = {"policies": policies, "comparison": comparison, "verdict": verdict,
               "config": dataclasses.asdict(cfg)}
    common.write_json(summary, out / "summary.json")
    return summary


def main(argv=None) -> int:
    args = parse_args(argv)
    common.setup()
    try:
        summary = run(args)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    for c in summary["comparison"].values():
        _LOG.info("%s: %s", c["name"], _sentence(c))
    return 0


if __name__ == "__main__":
    sys.exit(main())
