"""Is the walk -> trot crossover in the robot's physics? Walk and trot driven open loop, no policy (issue 52).

For each gait (the coupled CPG of the flat study) and each passive-joint model, a grid of constant CPG inputs
(``analysis.open_loop``) runs on flat ground; per speed bin the cheapest viable episode's cost of transport (motors
only, the passive joints' part beside it) is that gait's envelope, and the speeds where the cheaper gait changes
are the crossovers. Trained policies are judged against it: a pair whose order differs from the envelopes' learned
the difference.

Examples:
  python -m experiments.open_loop_energetics --out runs/open_loop_go1           # Go1, walk + trot, urdf + mjcf
  python -m experiments.open_loop_energetics --robot a1 --passive_joints urdf --episodes 4 --out runs/open_loop_a1
  python -m experiments.open_loop_energetics --quick --out /tmp/q                 # CPU smoke sizes

Writes into --out: sweep.csv (every episode), envelope.csv/.md (per gait, joint model and speed bin), crossovers in
report.md and summary.json, cot_envelope.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import pathlib
import sys
import time

import jax
import numpy as np
from matplotlib.figure import Figure

from cpgrl_jax.analysis import open_loop
from cpgrl_jax.cpg.oscillator import CPGParams
from cpgrl_jax.envs import scene
from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig
from cpgrl_jax.robots import ROBOTS
from experiments import common

_LOG = logging.getLogger("open_loop_energetics")

GAITS = ("walk", "trot")
QUICK = open_loop.OpenLoopConfig(amplitudes=(-1.0, 1.0), frequencies=(-1.0, 1.0), seconds=1.0, warmup_s=0.5,
                                 episodes=1, speed_bins=(0.0, 0.5, 1.0, 3.0))
"""CPU smoke sizes (tests/test_open_loop.py runs the same shapes, so the two share one compiled rollout)."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="go1", choices=sorted(ROBOTS))
    parser.add_argument("--gaits", nargs="+", default=list(GAITS), choices=GAITS)
    parser.add_argument("--coupling_strength", type=float, default=5.0,
                        help="the CPG's coupling strength (the flat study's policies use 5)")
    parser.add_argument("--passive_joints", nargs="+", default=["urdf", "mjcf"], choices=scene.PASSIVE_JOINT_SOURCES,
                        help="joint models compared (PhysicsConfig.passive_joints)")
    defaults = open_loop.OpenLoopConfig()
    parser.add_argument("--amplitudes", type=float, nargs="+", default=list(defaults.amplitudes),
                        help="amplitude actions in [-1, 1]")
    parser.add_argument("--frequencies", type=float, nargs="+", default=list(defaults.frequencies),
                        help="frequency actions in [-1, 1]")
    parser.add_argument("--seconds", type=float, default=defaults.seconds, help="episode length (s)")
    parser.add_argument("--warmup_s", type=float, default=defaults.warmup_s, help="left-out start (s)")
    parser.add_argument("--episodes", type=int, default=defaults.episodes, help="episodes per grid point")
    parser.add_argument("--speed_bins", type=float, nargs="+", default=list(defaults.speed_bins),
                        help="speed bin edges (m/s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="CPU smoke sizes (overrides the grid and lengths)")
    parser.add_argument("--out", default="runs/open_loop_energetics")
    return parser.parse_args(argv)


def config_from_args(args: argparse.Namespace) -> open_loop.OpenLoopConfig:
    if args.quick:
        return QUICK
    return open_loop.OpenLoopConfig(amplitudes=tuple(args.amplitudes), frequencies=tuple(args.frequencies),
                                    seconds=args.seconds, warmup_s=args.warmup_s, episodes=args.episodes,
                                    speed_bins=tuple(args.speed_bins))


def make_env(robot: str, gait: str, coupling_strength: float, passive_joints: str) -> FlatEnv:
    return FlatEnv(FlatEnvConfig(robot=robot, cpg=CPGParams(gait=gait, coupling_strength=coupling_strength),
                                 physics=scene.PhysicsConfig(passive_joints=passive_joints)))


def episode_rows(result: dict[str, np.ndarray], gait: str, joints: str) -> list[dict]:
    """One row per episode of a sweep."""
    rows = []
    points, episodes = result["speed"].shape
    for p in range(points):
        for e in range(episodes):
            rows.append({"gait": gait, "passive_joints": joints, "amplitude": float(result["amplitude"][p]),
                         "frequency": float(result["frequency"][p]), "mu": float(result["mu"][p]),
                         "omega": float(result["omega"][p]), "episode": e, "speed": float(result["speed"][p, e]),
                         "cot": float(result["cot"][p, e]), "passive_cot": float(result["passive_cot"][p, e]),
                         "duty": float(result["duty"][p, e]),
                         "fell": bool(result["fell"][p, e]), "off_course": bool(result["off_course"][p, e]),
                         "viable": bool(result["viable"][p, e])})
    return rows


def envelope_rows(result: dict[str, np.ndarray], bins: list[dict], gait: str, joints: str) -> list[dict]:
    """``open_loop.envelope``'s ``bins`` of one sweep, each with the inputs and the passive CoT of its cheapest
    episode."""
    rows = []
    episodes = result["speed"].shape[1]
    for b in bins:
        point, episode = divmod(b["index"], episodes) if b["index"] >= 0 else (None, None)
        pick = lambda name, *at: float(result[name][at]) if point is not None else float("nan")  # noqa: E731
        rows.append({"gait": gait, "passive_joints": joints, "speed_low": b["low"], "speed_high": b["high"],
                     "viable_episodes": b["viable"], "min_cot": b["min_cot"], "speed": b["speed_at_min"],
                     "passive_cot": pick("passive_cot", point, episode), "duty": pick("duty", point, episode),
                     "mu": pick("mu", point), "omega": pick("omega", point)})
    return rows


def plot_envelopes(envelopes: list[dict], episodes: list[dict], joint_models: list[str], out: pathlib.Path) -> None:
    fig = Figure(figsize=(5.5 * len(joint_models), 4.2))
    colors = {"walk": "tab:blue", "trot": "tab:orange"}
    for i, joints in enumerate(joint_models):
        ax = fig.add_subplot(1, len(joint_models), i + 1)
        for gait, color in colors.items():
            pts = [r for r in episodes if r["gait"] == gait and r["passive_joints"] == joints and r["viable"]]
            if pts:
                ax.scatter([r["speed"] for r in pts], [r["cot"] for r in pts], s=8, alpha=0.25, color=color)
            env = [r for r in envelopes if r["gait"] == gait and r["passive_joints"] == joints]
            ax.plot([r["speed"] for r in env], [r["min_cot"] for r in env], "o-", color=color, label=f"{gait} envelope")
        ax.set(xlabel="forward speed (m/s)", ylabel="cost of transport (motors)", title=f"passive joints: {joints}")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(out / "cot_envelope.png", dpi=120)


def write_report(out: pathlib.Path, args: argparse.Namespace, cfg: open_loop.OpenLoopConfig, envelopes: list[dict],
                 crossings: dict[str, list[dict]], seconds: float) -> None:
    lines = [f"# Open-loop energetics: {args.robot}, coupling strength {args.coupling_strength:g}", "",
             f"Command: `python -m experiments.open_loop_energetics {' '.join(sys.argv[1:])}`", "",
             f"{len(cfg.amplitudes)} amplitudes x {len(cfg.frequencies)} frequencies x {cfg.episodes} episodes per "
             f"gait and joint model, {cfg.seconds:g} s each, measured after {cfg.warmup_s:g} s; viable: no fall, yaw "
             f"within {cfg.max_heading_rad:g} rad, faster than {cfg.min_speed:g} m/s. {seconds:.0f} s on "
             f"{jax.devices()[0].device_kind}.", ""]
    for joints, speeds in crossings.items():
        text = ", ".join(f"{c['speed']:.2f} m/s ({c['below']} cheaper below, {c['above']} above)"
                         for c in speeds) if speeds else "none"
        lines.append(f"- passive joints {joints}: the cheaper gait changes at {text}")
    lines += ["", "| gait | joints | speed bin (m/s) | viable episodes | min CoT | at speed | passive CoT | duty | mu | "
              "omega |", "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['gait']} | {r['passive_joints']} | {r['speed_low']:.2f}-{r['speed_high']:.2f} | "
              f"{r['viable_episodes']} | {r['min_cot']:.3f} | {r['speed']:.3f} | {r['passive_cot']:.3f} | "
              f"{r['duty']:.2f} | {r['mu']:.2f} | {r['omega']:.1f} |" for r in envelopes]
    (out / "report.md").write_text("\n".join(lines) + "\n")


def run(args: argparse.Namespace) -> dict:
    cfg = config_from_args(args)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    episodes, envelopes, crossings = [], [], {}
    for joints in args.passive_joints:
        per_gait = {}
        for gait in args.gaits:
            env = make_env(args.robot, gait, args.coupling_strength, joints)
            result = open_loop.sweep(env, cfg, jax.random.PRNGKey(args.seed))
            episodes += episode_rows(result, gait, joints)
            per_gait[gait] = open_loop.envelope(result["speed"], result["cot"], result["viable"], cfg.speed_bins)
            envelopes += envelope_rows(result, per_gait[gait], gait, joints)
            _LOG.info("%s, %s joints: %d of %d episodes viable", gait, joints, int(result["viable"].sum()),
                      result["viable"].size)
        if set(GAITS) <= set(per_gait):
            crossings[joints] = open_loop.crossovers(per_gait["walk"], per_gait["trot"])
    common.write_rows(episodes, out, "sweep", "every open-loop episode")
    common.write_rows(envelopes, out, "envelope", "cheapest viable episode per gait, joint model and speed bin")
    plot_envelopes(envelopes, episodes, list(args.passive_joints), out)
    seconds = time.monotonic() - t0
    write_report(out, args, cfg, envelopes, crossings, seconds)
    summary = {"config": dataclasses.asdict(cfg), "robot": args.robot, "coupling_strength": args.coupling_strength,
               "envelopes": envelopes, "crossovers": crossings, "seconds": seconds}
    common.write_json(summary, out / "summary.json")
    return summary


def main(argv=None) -> int:
    args = parse_args(argv)
    common.setup()
    try:
        summary = run(args)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    print((pathlib.Path(args.out) / "report.md").read_text())
    return 0 if summary["envelopes"] else 1


if __name__ == "__main__":
    sys.exit(main())
