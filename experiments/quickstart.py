"""The whole pipeline at laptop-CPU size: train a Go1 trot policy briefly, evaluate it, plot, report;
then the same evaluation of the shipped Go1 trot policy (``cpgrl_jax.pretrained``) and a clip of it.

    python -m experiments.quickstart            # ~6 minutes on a 2-core CPU, ~1.5 once JAX's cache holds its programs
    python -m experiments.quickstart --num_timesteps 2e6 --out runs/quickstart_long

Writes into --out (default runs/quickstart): the run (checkpoints/, policy/, metrics.csv),
eval.csv/.md (--eval_episodes of --eval_seconds at 0.5 and 1.0 m/s), speed_tracking.png, gait_diagram.png,
cpg_states.png, eval_shipped.csv/.md (the shipped policy, the same evaluation), shipped_go1_trot.mp4 (.gif
without ffmpeg; none where no OpenGL context can be had, and report.md says how to get one) and report.md. The
tiny policy is far from converged at this size: the point is that every stage runs; the shipped one (4096 envs,
4.0e7 samples on a GPU) shows what a trained policy does. Full-size training is
``python -m experiments.train_flat --num_envs 4096`` on a GPU.

Repeating the command continues the run in --out (it resumes); other arguments with the same
--out are refused (the differing fields named): use another --out. Bad input ends with one
``error: ...`` line and exit status 2.
"""

import os
import sys

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # before anything imports mujoco: headless offscreen rendering for the clip

# pylint: disable=wrong-import-position
import argparse
import pathlib

from cpgrl_jax.cpg import COUPLINGS
from cpgrl_jax.robots import ROBOTS
from experiments import common

SHIPPED = "go1_trot"
"""The shipped policy the report shows beside the tiny one."""

SPEEDS = (0.5, 1.0)
"""Commanded speeds of both evaluations (m/s)."""


CLIP_SPEED = 1.0
CLIP_SECONDS = 4.0
"""The clip: the first of the shipped policy's evaluation episodes at this speed (m/s), this long (s)."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="go1", choices=sorted(ROBOTS))
    parser.add_argument("--gait", default="trot", choices=COUPLINGS)
    parser.add_argument("--num_envs", type=int, default=32)
    parser.add_argument("--num_timesteps", type=float, default=6e4)
    parser.add_argument("--out", default="runs/quickstart")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval_episodes", type=int, default=8, help="evaluation episodes per speed, both policies")
    parser.add_argument("--eval_seconds", type=float, default=5.0, help="evaluation episode length, s")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    common.setup()
    from cpgrl_jax import validation
    from cpgrl_jax.cpg import CPGParams
    from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig
    from cpgrl_jax.training import presets
    from cpgrl_jax.training.cadence import Cadence
    from cpgrl_jax.training.train import train

    out = pathlib.Path(args.out)
    try:
        env_cfg = FlatEnvConfig(robot=args.robot, cpg=CPGParams(gait=args.gait), command_range=(0.5, 1.5),
                                episode_length=400)
        ppo_cfg = presets.scale_to_num_envs(
            "isaacgym", args.num_envs, num_timesteps=validation.count_from_float("--num_timesteps", args.num_timesteps),
            num_evals=3, num_eval_envs=args.num_envs, episode_length=400, seed=args.seed,
            policy_hidden_layer_sizes=(128, 128), value_hidden_layer_sizes=(128, 128))
        env = FlatEnv(env_cfg)
        result = train(env, ppo_cfg, out, resume=True, env_name=env.env_name, env_config=env_cfg, cadence=Cadence())
    except common.USAGE_ERRORS as err:  # e.g. --num_envs 30 (not a multiple of 4), a changed config in a used --out
        return common.usage_error(err)
    report(args, result, env, out)
    return 0


def report(args: argparse.Namespace, result, env, out: pathlib.Path) -> None:
    """Evaluates the trained policy at 0.5 and 1.0 m/s and writes the tables, plots and report.md."""
    import jax
    import numpy as np

    from cpgrl_jax import pretrained
    from cpgrl_jax.analysis.evaluate import evaluate_speeds
    from cpgrl_jax.training.policy import load_policy
    from cpgrl_jax.viz import plots

    policy, _ = load_policy(result.policy_path)
    rows, traj = evaluate_speeds(env, policy, SPEEDS, episodes_per_speed=args.eval_episodes,
                                 seconds=args.eval_seconds, key=jax.random.PRNGKey(args.seed + 1))
    table = common.write_rows(rows, out, "eval", "speed tracking")
    plots.plot_speed_tracking([r["command"] for r in rows], [r["mean_speed"] for r in rows],
                              [r["fall_rate"] for r in rows], out / "speed_tracking.png")
    contacts = np.asarray(traj.contact[:, -1])
    t = np.arange(contacts.shape[0]) * traj.dt
    plots.plot_gait_diagram(contacts, traj.dt, out / "gait_diagram.png", title=f"{args.gait} policy, 1.0 m/s")
    plots.plot_cpg_states(t, np.asarray(traj.cpg_r[:, -1]), np.asarray(traj.cpg_theta[:, -1]),
                          out / "cpg_states.png", stance=contacts)
    shipped_table, clip_line = shipped_policy(out, args)
    lines = [
        "# cpgrl-jax quickstart report", "",
        f"Robot {args.robot}, {args.gait} coupling, {result.num_samples} training samples in "
        f"{result.total_wall_time_s:.0f} s ({args.num_envs} envs, device {jax.devices()[0].platform}).", "",
        table.read_text(), "",
        "![speed tracking](speed_tracking.png)", "", "![gait diagram](gait_diagram.png)", "",
        "![CPG states](cpg_states.png)", "",
        f"## A trained policy: the shipped `{SHIPPED}`", "",
        f"{pretrained.info(SHIPPED).description}; {pretrained.info(SHIPPED).samples:,} samples on a GPU "
        f"(`{pretrained.info(SHIPPED).source}`). The same evaluation:", "",
        shipped_table.read_text(), "", clip_line, "",
    ]
    (out / "report.md").write_text("\n".join(lines))
    print(f"report written to {out / 'report.md'}")


def shipped_policy(out: pathlib.Path, args: argparse.Namespace) -> tuple[pathlib.Path, str]:
    """Evaluates the shipped trot policy at SPEEDS and renders a clip of it; (table path, the report's clip line)."""
    import jax

    from cpgrl_jax import pretrained
    from cpgrl_jax.analysis.evaluate import evaluate_speeds
    from cpgrl_jax.viz import video
    from experiments import play

    policy, env = pretrained.load(SHIPPED)
    rows, traj = evaluate_speeds(env, policy, SPEEDS, episodes_per_speed=args.eval_episodes,
                                 seconds=args.eval_seconds, key=jax.random.PRNGKey(args.seed + 1))
    table = common.write_rows(rows, out, "eval_shipped", f"shipped {SHIPPED}: speed tracking")
    first = SPEEDS.index(CLIP_SPEED) * args.eval_episodes  # the first episode at CLIP_SPEED, its first CLIP_SECONDS
    one = jax.tree.map(lambda x: x[:int(round(CLIP_SECONDS / traj.dt)), first:first + 1], traj)
    captions, _ = play.episode_story(one, None, CLIP_SPEED, env)
    path = out / f"shipped_{SHIPPED}{'.mp4' if video._ffmpeg() else '.gif'}"  # pylint: disable=protected-access
    config = video.VideoConfig(width=480, height=270, fps=25.0, camera=video.CameraConfig(**play.FLAT_CAMERA))
    try:
        video.render_rollout(env.mj_model, one, path, config=config,
                             captions=[f"{SHIPPED}\n{c}" for c in captions])
    except video.RenderingUnavailable as err:
        return table, f"No clip: {err}"
    return table, f"![{SHIPPED} at {CLIP_SPEED} m/s]({path.name})"


if __name__ == "__main__":
    sys.exit(main())
