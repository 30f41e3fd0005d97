"""Fixed-CPG ablation (Supplementary Method 5): the trot policy closed loop vs three frozen CPG inputs.

A trot policy runs at 2.2 m/s; at three random moments its output (mu, omega) is frozen and the CPG
runs open loop with it. Reports distance travelled and falls against the closed loop, with CPG
amplitude/phase plots (Supplementary Fig. 5) and the policy outputs (Supplementary Fig. 4-a).

Examples:
  python -m experiments.fixed_cpg --trot_policy runs/flat_go1_trot/policy --out runs/fixed_cpg
  python -m experiments.fixed_cpg --train --num_envs 4096 --out runs/fixed_cpg
  python -m experiments.fixed_cpg --quick --trot_policy P --out /tmp/q

Writes into --out: ablation.csv/.md, cpg_states_<case>.png and cpg_inputs_<case>.png per case,
base_x.png, report.md, summary.json (and, with --video, <case>.mp4 where rendering works);
<case> is closed_loop, case1, case2, case3.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import pathlib
import sys

import jax
import numpy as np
from matplotlib.figure import Figure

from cpgrl_jax.analysis import ablation
from cpgrl_jax.viz import plots
from experiments import common, study_policies

_LOG = logging.getLogger("fixed_cpg")

QUICK = ablation.AblationConfig(speed=2.2, seconds=1.5, earliest_s=0.3, latest_s=1.0, episodes=2)
"""CPU smoke sizes (tests/test_ablation.py runs the same shapes, so the two share one compiled rollout)."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    study_policies.add_policy_args(parser, ("trot",))
    parser.add_argument("--speed", type=float, default=None, help="commanded speed, m/s (default 2.2)")
    parser.add_argument("--seconds", type=float, default=None, help="run duration, s (default 10)")
    parser.add_argument("--episodes", type=int, default=None, help="runs per case (default 1)")
    parser.add_argument("--freeze_s", type=float, nargs="+", default=None,
                        help="freeze moments, s (default: three random ones in [1, 5] s)")
    parser.add_argument("--video", action="store_true", help="also render each case to MP4 (needs MUJOCO_GL)")
    return parser.parse_args(argv)


def config_from_args(args: argparse.Namespace) -> ablation.AblationConfig:
    cfg = QUICK if args.quick else ablation.AblationConfig()
    updates = {k: v for k, v in (("speed", args.speed), ("seconds", args.seconds), ("episodes", args.episodes))
               if v is not None}
    if args.freeze_s:
        updates["num_freezes"] = len(args.freeze_s)
    return dataclasses.replace(cfg, **updates)


def case_name(c: int) -> str:
    """File-name stem of case c: closed_loop, case1, case2, ..."""
    return "closed_loop" if c == 0 else f"case{c}"


def plot_cases(result: ablation.AblationResult, out: pathlib.Path) -> None:
    """CPG states and policy outputs of the first episode of every case: the freeze moment dashed red,
    the fall (if that episode fell) dotted black; the rollout goes on after a fall, so is drawn on."""
    for c, label in enumerate(result.labels):
        traj = result.case(c)
        t = np.arange(traj.cpg_r.shape[0]) * traj.dt
        name = case_name(c)
        figures = {
            f"cpg_states_{name}.png": plots.plot_cpg_states(t, traj.cpg_r, traj.cpg_theta,
                                                            out / f"cpg_states_{name}.png", stance=traj.contact),
            f"cpg_inputs_{name}.png": plots.plot_cpg_commands(t, np.asarray(traj.omega) / (2 * np.pi), traj.mu, None,
                                                              out / f"cpg_inputs_{name}.png"),
        }
        marks, notes = [], []
        if result.freeze_step[c] < ablation.NEVER:
            marks.append((result.freeze_step[c] * traj.dt, dict(color="tab:red", ls="--")))
            notes.append("dashed: freeze")
        if result.fell[c, 0]:
            marks.append((float(result.fall_time_s[c, 0]), dict(color="black", ls=":")))
            notes.append("dotted: fall")
        if marks:
            for file_name, fig in figures.items():
                _mark_times(fig, marks, f"{label} ({', '.join(notes)})", out / file_name)
    plot_base_x(result, out / "base_x.png")


def _mark_times(fig: Figure, marks: list[tuple[float, dict]], title: str, path: pathlib.Path) -> None:
    """Draws a vertical line at each time (s, with its line style) on every axis of ``fig``, titles it
    and writes it again."""
    for ax in fig.axes:
        for t, style in marks:
            ax.axvline(t, lw=1.0, **style)
    fig.suptitle(title)
    fig.savefig(path, dpi=120, format="png")


def plot_base_x(result: ablation.AblationResult, path: pathlib.Path) -> Figure:
    """Forward position vs time of every case (first episode); dots: freeze moments, crosses: falls."""
    fig = Figure(figsize=(8, 4), layout="constrained")
    ax = fig.add_subplot()
    for c, label in enumerate(result.labels):
        traj = result.case(c)
        t = np.arange(traj.base_pos.shape[0]) * traj.dt
        x = np.asarray(traj.base_pos[:, 0])
        (line,) = ax.plot(t, x, label=label)
        if result.freeze_step[c] < ablation.NEVER:
            k = int(result.freeze_step[c])
            ax.plot(t[k], x[k], "o", color=line.get_color())
        if result.fell[c, 0]:
            k = int(round(result.fall_time_s[c, 0] / traj.dt)) - 1
            ax.plot(t[k], x[k], "x", color=line.get_color(), ms=10)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("base x (m)")
    ax.legend()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, format="png")
    return fig


def render_cases(result: ablation.AblationResult, env, out: pathlib.Path) -> list[str]:
    """MP4 of every case (first episode); logs and skips when rendering is unavailable."""
    from cpgrl_jax.viz import video  # pylint: disable=import-outside-toplevel

    written = []
    for c in range(len(result.labels)):
        try:
            path = video.render_rollout(env.mj_model, result.trajectory, out / f"{case_name(c)}.mp4",
                                        episode=c * result.distance.shape[1])
        except video.RenderingUnavailable as err:
            _LOG.warning("no video: %s", err)
            return written
        written.append(str(path))
    return written


def write_report(out: pathlib.Path, rows: list[dict], cfg: ablation.AblationConfig, policy: str) -> None:
    closed = rows[0]
    lines = ["# Fixed-CPG ablation (Supplementary Method 5)", "",
             f"Trot policy `{policy}` at {cfg.speed:g} m/s for {cfg.seconds:g} s, {cfg.episodes} run(s) per case. "
             "Each frozen case holds the policy output (mu, omega) of its freeze moment from then on; "
             "it shares the closed loop's start and noise, so the runs agree up to the freeze.", "",
             f"- closed loop: {closed['distance_m']:.2f} m travelled, fall rate {closed['fall_rate']:.0%}."]
    for r in rows[1:]:
        fall = f"fell at {r['first_fall_s']:.2f} s" if r["fall_rate"] > 0 else "did not fall"
        lines.append(f"- {r['case']}: {r['distance_m']:.2f} m in total, {r['distance_after_freeze_m']:.2f} m after "
                     f"the freeze vs {r['closed_loop_same_window_m']:.2f} m closed loop over the same window; "
                     f"{fall} (fall rate {r['fall_rate']:.0%}).")
    lines += ["", "Figures: `cpg_states_<case>.png` (amplitude r and phase θ, stance shaded), "
              "`cpg_inputs_<case>.png` (policy output as frequency and amplitude), `base_x.png`.", "",
              (out / "ablation.md").read_text()]
    (out / "report.md").write_text("\n".join(lines) + "\n")


def run(args: argparse.Namespace) -> dict:
    cfg = config_from_args(args)
    out = pathlib.Path(args.out or "runs/fixed_cpg")
    out.mkdir(parents=True, exist_ok=True)
    speed = tuple(args.train_speed) if args.train_speed else (0.5, cfg.speed)
    gp = study_policies.gait_policy(args, "trot", out, speed)
    freeze_steps = None if not args.freeze_s else np.round(np.asarray(args.freeze_s) / gp.env.dt).astype(int)
    result = ablation.fixed_cpg_ablation(gp.env, gp.policy, cfg, jax.random.PRNGKey(args.seed), freeze_steps)
    rows = ablation.ablation_rows(result)
    for r in rows:
        _LOG.info("%s: %.2f m, fall rate %.0f%%", r["case"], r["distance_m"], 100 * r["fall_rate"])
    common.write_rows(rows, out, "ablation", f"Closed loop vs frozen CPG inputs at {cfg.speed:g} m/s")
    plot_cases(result, out)
    videos = render_cases(result, gp.env, out) if args.video else []
    write_report(out, rows, cfg, str(gp.path))
    summary = {"policy": str(gp.path), "rows": rows, "videos": videos, "config": dataclasses.asdict(cfg),
               "frozen_action": np.asarray(result.frozen_action[:, 0]).tolist()}
    common.write_json(summary, out / "summary.json")
    return summary


def main(argv=None) -> int:
    args = parse_args(argv)
    common.setup()
    try:
        run(args)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    return 0


if __name__ == "__main__":
    sys.exit(main())
