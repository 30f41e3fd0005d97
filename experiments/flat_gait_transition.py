"""Walk vs trot across speeds: where the walk -> trot transition pays off (CoT, lateral DCM offset, push).

For a walk and a trot policy on flat ground, at every commanded speed:
  * unpushed runs: cost of transport, lateral / longitudinal DCM offset, fall rate, observed gait;
  * the lateral push test (Supplementary Method 4): survival rate vs force, largest force survived.
The report says, from the data, from which speed on trot beats walk in each measure.

Examples:
  python -m experiments.flat_gait_transition --walk_policy runs/flat_go1_walk/policy \\
      --trot_policy runs/flat_go1_trot/policy --out runs/gait_transition
  python -m experiments.flat_gait_transition --train --num_envs 4096 --out runs/gait_transition
  python -m experiments.flat_gait_transition --quick --walk_policy P --trot_policy P --out /tmp/q
  python -m experiments.flat_gait_transition --gaits walk --walk_policy P   # one gait, no comparison

Writes into --out: per_speed.csv/.md (one row per gait and speed), push_survival.csv/.md,
dcm_and_push.png, cot.png, gait_<gait>_<speed>.png, report.md and summary.json.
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

from cpgrl_jax.analysis import cot as cot_lib
from cpgrl_jax.analysis import dcm, gait, push
from cpgrl_jax.analysis.rollout import Trajectory, episode_summary
from cpgrl_jax.robots.spec import LEG_NAMES
from cpgrl_jax.viz import plots
from experiments import common, study_policies

_LOG = logging.getLogger("flat_gait_transition")

GAITS = ("walk", "trot")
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
                                             recovery_s=0.5, chunk_size=8))
"""CPU smoke sizes: unpushed and pushed batches are both 8 episodes, so they share one compile."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    study_policies.add_policy_args(parser, GAITS)
    parser.add_argument("--gaits", nargs="+", choices=GAITS, default=list(GAITS),
                        help="gaits to study (default both; with one, its rows and figures without the comparison)")
    parser.add_argument("--speeds", type=float, nargs="+", default=None, help="commanded speeds, m/s")
    parser.add_argument("--episodes", type=int, default=None, help="unpushed runs per speed and gait (default 50)")
    parser.add_argument("--trials", type=int, default=None, help="pushed runs per speed and force (default 50)")
    parser.add_argument("--max_force", type=float, default=None, help="largest push tested, N (default 150)")
    parser.add_argument("--force_levels", type=int, default=None, help="force levels 0..max_force (default 16)")
    parser.add_argument("--seconds", type=float, default=None, help="run duration, s (default 7)")
    parser.add_argument("--chunk_size", type=int, default=None, help="episodes per compiled rollout call")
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


def cost_of_transport(traj: Trajectory, warmup_s: float, min_speed: float = 0.05) -> np.ndarray:
    """(N,) CoT of each episode after the warm-up; NaN for episodes that fell or did not move
    forward (mean speed below ``min_speed`` m/s, where the CoT is meaningless)."""
    keep = _after(traj, warmup_s)[:, 0]
    power, vx = np.asarray(traj.power)[keep], np.asarray(traj.base_lin_vel[..., 0])[keep]
    values = np.asarray(cot_lib.cost_of_transport(power, vx, traj.mass))
    return np.where(np.asarray(traj.alive[-1]) & (vx.mean(axis=0) >= min_speed), values, np.nan)


def observed_gaits(traj: Trajectory, warmup_s: float) -> tuple[np.ndarray, gait.GaitFeatures]:
    """(N,) gait class index (``gait.GAITS``) and the N episodes' footfall features after the warm-up."""
    contacts = np.asarray(traj.contact)[_after(traj, warmup_s)[:, 0]].swapaxes(0, 1)
    classes = jax.vmap(functools.partial(gait.classify_gait, dt=traj.dt))(contacts)
    features = jax.vmap(functools.partial(gait.gait_features, dt=traj.dt))(contacts)
    return np.asarray(classes), jax.tree.map(np.asarray, features)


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


def speed_rows(gait_name: str, traj: Trajectory, sweep: push.PushSweepResult, cfg: StudyConfig) -> list[dict]:
    """One table row per speed for one gait."""
    summary = jax.tree.map(np.asarray, episode_summary(traj, cfg.warmup_s))
    offsets, flight = dcm_offsets(traj, cfg.warmup_s)
    cot = cost_of_transport(traj, cfg.warmup_s)
    classes, features = observed_gaits(traj, cfg.warmup_s)
    rows = []
    for i, speed in enumerate(cfg.speeds):
        sl = slice(i * cfg.episodes, (i + 1) * cfg.episodes)
        standing = ~summary["fell"][sl]
        rows.append({
            "gait": gait_name, "speed": float(speed),
            "mean_speed": _nanmean(np.where(standing, summary["mean_speed"][sl], np.nan)),
            "fall_rate": float(np.mean(summary["fell"][sl])), "cot": _nanmean(cot[sl]),
            "dcm_lateral_m": _nanmean(np.where(standing, offsets.lateral[sl], np.nan)),
            "dcm_longitudinal_m": _nanmean(np.where(standing, offsets.longitudinal[sl], np.nan)),
            "flight_fraction": float(np.mean(flight[sl])),
            "max_push_N": float(sweep.max_force[i]), "observed_gait": _majority(classes[sl]),
            "duty_factor": float(np.mean(features.duty_factor[sl])),
            **touchdown_columns(jax.tree.map(lambda x: x[sl], features)), "episodes": cfg.episodes,
        })
    return rows


def study_gait(gp: study_policies.GaitPolicy, cfg: StudyConfig, key: jax.Array, out: pathlib.Path):
    """Unpushed runs, push sweep and gait diagrams of one gait; returns (rows, survival rows)."""
    k_runs, k_push = jax.random.split(key)
    traj = unpushed_runs(gp, cfg, k_runs)
    sweep = push.push_sweep(gp.env, gp.policy, cfg.speeds, cfg.push, k_push)
    rows = speed_rows(gp.gait, traj, sweep, cfg)
    for r in rows:
        _LOG.info("%s %.2f m/s: speed %.2f, falls %.0f%%, CoT %.3f, lateral DCM %.4f m, max push %.0f N (%s)",
                  gp.gait, r["speed"], r["mean_speed"], 100 * r["fall_rate"], r["cot"], r["dcm_lateral_m"],
                  r["max_push_N"], r["observed_gait"])
    draw_diagrams(gp.gait, traj, cfg, out)
    survival = [{"gait": gp.gait, **row} for row in push.survival_rows(sweep)]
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


MEASURES = (("cot", True, "cost of transport"), ("dcm_lateral_m", True, "lateral DCM offset"),
            ("max_push_N", False, "largest lateral push survived"))
"""(row key, lower is better, name) of the three measures compared."""


def compare(rows: list[dict], speeds: tuple[float, ...]) -> dict[str, dict]:
    """For each measure: the speeds where trot beats walk, those where walk beats trot (ties in neither),
    and the transition speed."""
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
                       "trot_better_everywhere": bool(np.all(better))}
    return result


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


def write_report(out: pathlib.Path, rows: list[dict], comparison: dict, cfg: StudyConfig, policies: dict) -> None:
    lines = ["# Walk vs trot on flat ground", "",
             "Policies: " + ", ".join(f"{g} `{path}`" for g, path in policies.items()) + ".",
             f"Unpushed runs: {cfg.episodes} per speed and gait, {cfg.push.seconds:g} s each, first "
             f"{cfg.warmup_s:g} s left out. Push test: {cfg.push.duration_s:g} s lateral push (±y, random) at a "
             f"random moment, forces {cfg.push.forces[0]:g}-{cfg.push.forces[-1]:g} N in {len(cfg.push.forces)} "
             f"levels, {cfg.push.trials} runs per level; fall = base below {cfg.push.fall_height:g} m; max push = "
             f"largest level survived by >= {cfg.push.survival_threshold:.0%} of the runs.", "",
             "## Where trot pays off (computed from the data)", ""]
    lines += [f"- **{c['name']}** ({'lower' if c['lower_is_better'] else 'higher'} is better): {_sentence(c)}."
              for c in comparison.values()] or [f"Only {', '.join(policies)} studied (`--gaits`): no comparison."]
    walk = ", ".join(f"{leg} {phase:g}" for leg, phase in zip(LEG_NAMES, gait.WALK_PHASES) if leg != "FL")
    lines += ["", f"Touchdown phases (`phase_<leg>`) are in cycles after FL's: a walk has {walk}, a trot FR 0.5, "
              "HL 0.5, HR 0; `phase_coherence` below 0.8 means the footfalls do not repeat stride to stride."]
    lines += ["", "Figures: `dcm_and_push.png`, `cot.png`, `gait_<gait>_<speed>.png`; tables: `per_speed.md`, "
              "`push_survival.md`.", ""]
    lines.append((out / "per_speed.md").read_text())
    (out / "report.md").write_text("\n".join(lines) + "\n")


def plot_all(out: pathlib.Path, rows: list[dict], speeds: tuple[float, ...]) -> None:
    gaits = [g for g in GAITS if any(r["gait"] == g for r in rows)]

    def series(key):
        return {g: [r[key] for r in rows if r["gait"] == g] for g in gaits}

    plots.plot_dcm_and_push(speeds, series("dcm_lateral_m"), series("max_push_N"), out / "dcm_and_push.png")
    plots.plot_cot(speeds, series("cot"), out / "cot.png")


def run(args: argparse.Namespace) -> dict:
    cfg = study_config_from_args(args)
    out = pathlib.Path(args.out or "runs/flat_gait_transition")
    out.mkdir(parents=True, exist_ok=True)
    speed = tuple(args.train_speed) if args.train_speed else (min(cfg.speeds), max(cfg.speeds))
    key = jax.random.PRNGKey(args.seed)
    rows, survival, policies = [], [], {}
    gaits = [g for g in GAITS if g in args.gaits]
    for gait_name, k in zip(GAITS, jax.random.split(key, len(GAITS))):  # a gait's key whatever --gaits
        if gait_name not in gaits:
            continue
        gp = study_policies.gait_policy(args, gait_name, out, speed)
        policies[gait_name] = str(gp.path)
        gait_rows, gait_survival = study_gait(gp, cfg, k, out)
        rows += gait_rows
        survival += gait_survival
    common.write_rows(rows, out, "per_speed", "Walk and trot policies per commanded speed")
    common.write_rows(survival, out, "push_survival", "Lateral push survival rate per speed and force")
    plot_all(out, rows, cfg.speeds)
    comparison = compare(rows, cfg.speeds) if len(gaits) == len(GAITS) else {}
    write_report(out, rows, comparison, cfg, policies)
    summary = {"policies": policies, "comparison": comparison, "config": dataclasses.asdict(cfg)}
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
