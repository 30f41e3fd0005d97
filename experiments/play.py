"""Play a policy: roll it out once and render a clip (or open MuJoCo's viewer).

Examples:
  python -m experiments.play --policy go1_trot --speed 0.8
  python -m experiments.play --policy a1_gap_heightmap --terrain gaps --width 0.30
  python -m experiments.play --policy runs/flat_go1_trot/policy --seconds 10 --out trot.mp4
  python -m experiments.play --policy go1_gap_heightmap --terrain gaps --viewer   # needs a display

--policy takes a shipped policy's name (``cpgrl_jax.pretrained.POLICIES``, README's table: e.g. go1_trot,
a1_gap_heightmap, deeptransition_a1, a1_gap_authors, a1_gap_smooth) or a checkpoint directory. The env is the one the
policy was trained in (``cpgrl_jax.envs.from_checkpoint``); --terrain must be its task's (flat policies cannot see gaps, gap
policies need their exteroception) and defaults to it. On gaps every gap of the course is --width wide, the landings are
drawn from the training range with --seed, and --speed sets v_max (the progress cap the policy observes); on flat
ground --speed is the commanded forward speed.

Writes --out (default runs/play/<policy>_<terrain>.mp4, a .gif where no ffmpeg is installed) and prints what
happened: distance, mean speed, gaps crossed, a fall. The caption of every frame shows the command, the measured
speed, the gait of the last second's footfalls (``analysis.gait``) and, on gaps, the gaps crossed. Rendering is
offscreen: on a machine without a display MUJOCO_GL=egl is set unless MUJOCO_GL is already set.
"""

from __future__ import annotations

import os
import sys

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and "--viewer" not in sys.argv:
    os.environ["MUJOCO_GL"] = "egl"  # before anything imports mujoco: headless offscreen rendering

# pylint: disable=wrong-import-position
import argparse
import logging
import pathlib
import time
from typing import Any

import numpy as np

from experiments import common

_LOG = logging.getLogger("play")

TERRAINS = {"flat": "flat", "gaps": "gap"}
"""--terrain choices -> env names."""

GAIT_WINDOW_S = 1.5
"""Footfalls of the last this many seconds give the caption's gait."""

FLAT_CAMERA = {"distance": 1.6, "azimuth": 120.0, "elevation": -20.0}
GAP_CAMERA = {"distance": 2.2, "azimuth": 60.0, "elevation": -20.0, "lookat_height": 0.1}
"""Gaps: from behind and to the side, so the gaps ahead and the legs over them show."""


DEFAULT_WIDTH = 0.25
"""Gap width of a random course when --width is not given (m)."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True, help="shipped policy name or checkpoint directory")
    parser.add_argument("--terrain", choices=sorted(TERRAINS), default=None,
                        help="flat or gaps (default: the policy's task)")
    parser.add_argument("--speed", type=float, default=None,
                        help="m/s: the command on flat ground, v_max on gaps (default: the middle / top of the "
                             "policy's training range)")
    parser.add_argument("--width", type=float, default=None,
                        help=f"gap width, m (gaps only; default {DEFAULT_WIDTH}; a fixed course such as the authors' "
                             "has its own widths)")
    parser.add_argument("--seconds", type=float, default=None, help="rollout length, s (default 5 flat, 9 gaps)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the course's landings and the rollout")
    parser.add_argument("--out", default=None, help="clip path, .mp4 or .gif (default runs/play/NAME_TERRAIN.mp4)")
    parser.add_argument("--size", default="640x360", help="frame WIDTHxHEIGHT, px (at most 640x480)")
    parser.add_argument("--fps", type=float, default=25.0, help="frames per second")
    parser.add_argument("--viewer", action="store_true", help="replay in mujoco.viewer instead of writing a clip")
    return parser.parse_args(argv)


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size must be WIDTHxHEIGHT, e.g. 640x360, got {text!r}") from None
    return width, height


def _default_speed(env) -> float:
    if env.env_name == "gap":
        return float(env.config.speed_range[1])
    lo, hi = env.config.command_range
    return round(0.5 * (lo + hi), 2)


def load(args: argparse.Namespace):
    """(policy, env, path): the policy and the env it was trained in, for --terrain."""
    from cpgrl_jax import envs, pretrained  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.training.policy import load_policy  # pylint: disable=import-outside-toplevel

    path = pretrained.resolve(args.policy)
    policy, meta = load_policy(path)
    task = TERRAINS[args.terrain] if args.terrain else None
    if task and meta.env_name and task != meta.env_name:
        trained = {v: k for k, v in TERRAINS.items()}[meta.env_name]
        raise ValueError(f"{args.policy} is a {trained} policy: it cannot play on --terrain {args.terrain} (its "
                         f"observation is the {meta.env_name} env's); use --terrain {trained} or a "
                         f"{args.terrain} policy")
    overrides = {"curriculum": {"enabled": False}} if (task or meta.env_name) == "gap" else {}
    env = envs.from_checkpoint(path, metadata=meta, task=task, **overrides)
    return policy, env, path


def run_episode(env, policy, args: argparse.Namespace):
    """One rollout: (trajectory, course or None, command)."""
    import jax  # pylint: disable=import-outside-toplevel
    import jax.numpy as jnp  # pylint: disable=import-outside-toplevel

    from cpgrl_jax.analysis.gaps import eval_layouts  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.analysis.rollout import rollout  # pylint: disable=import-outside-toplevel

    speed = args.speed if args.speed is not None else _default_speed(env)
    if speed <= 0.0:
        raise ValueError(f"--speed must be positive (m/s), got {speed}")
    seconds = args.seconds if args.seconds is not None else (9.0 if env.env_name == "gap" else 5.0)
    if seconds <= 0.0:
        raise ValueError(f"--seconds must be positive, got {seconds}")
    key_course, key_run = jax.random.split(jax.random.PRNGKey(args.seed))
    overrides: dict[str, Any] = {"command": jnp.full((1,), speed, jnp.float32)}
    course = None
    if env.env_name == "gap":
        fixed = env.config.course.repeat_unit is not None
        if fixed and args.width is not None:
            raise ValueError(f"{args.policy} runs a fixed course (the authors'), whose gaps have their own widths: "
                             "leave out --width")
        width = DEFAULT_WIDTH if args.width is None else args.width
        if not 0.0 < width < 1.0:
            raise ValueError(f"--width must be in (0, 1) m, got {width}")
        course = eval_layouts(env.config.course, () if fixed else (width,), 1, key_course)  # batched over 1 course
        overrides["layout"] = course
        course = jax.tree.map(lambda x: np.asarray(x)[0], course)
    traj = rollout(env, policy, key_run, 1, int(round(seconds / env.dt)), overrides=overrides)
    return traj, course, speed


def _clip_end(alive: np.ndarray, dt: float) -> int:
    """Samples to show: all, or up to half a second after the episode ended (a fall or the finish)."""
    ended = np.flatnonzero(~alive)
    return len(alive) if not ended.size else min(len(alive), int(ended[0] + round(0.5 / dt)))


def episode_story(traj, course, speed: float, env) -> tuple[list[str], dict[str, Any]]:
    """Per-sample captions and the episode's numbers."""
    from cpgrl_jax.analysis import gait  # pylint: disable=import-outside-toplevel
    from cpgrl_jax.terrain.gaps import gaps_crossed  # pylint: disable=import-outside-toplevel

    dt = traj.dt
    alive = np.asarray(traj.alive[:, 0])
    x = np.asarray(traj.base_pos[:, 0, 0])
    vx = np.asarray(traj.base_lin_vel[:, 0, 0])
    contacts = np.asarray(traj.contact[:, 0])
    window = int(round(GAIT_WINDOW_S / dt))
    labels = ["-"] * len(x)
    if len(x) >= window:
        classes, _ = gait.classify_windows(contacts, dt, GAIT_WINDOW_S, hop_s=dt)
        for i, c in enumerate(np.asarray(classes)):
            labels[i + window - 1] = gait.GAITS[int(c)]
    crossed = np.asarray(gaps_crossed(course, x)) if course is not None else None
    smooth = np.convolve(vx, np.ones(25) / 25, mode="same")  # 0.25 s mean: the speed readout does not flicker
    what = "v_max" if course is not None else "command"
    captions = []
    for t in range(len(x)):
        line = f"{what} {speed:.2f} m/s   speed {smooth[t]:.2f} m/s   gait {labels[t]}"
        if crossed is not None:
            line += f"   gaps {int(crossed[t])}/{len(course.gap_start)}" + (
                f" of {float(course.gap_width[0]):.2f} m" if np.ptp(course.gap_width) < 1e-6 else "")
        if not alive[t]:
            line += "   (fell)" if t and not _finished(course, x[t]) else "   (done)"
        captions.append(f"t {t * dt:4.1f} s   {line}")
    end = int(alive.sum())
    numbers = {"seconds": len(x) * dt, "distance_m": float(x[max(end - 1, 0)] - x[0]),
               "mean_speed_m_s": float(vx[int(round(1.0 / dt)):max(end, int(round(1.0 / dt)) + 1)].mean()),
               "fell": bool(not alive.all() and not _finished(course, x[max(end - 1, 0)])),
               "gait": max(set(labels) - {"-"}, key=labels.count) if set(labels) - {"-"} else "-"}
    if crossed is not None:
        widths = sorted({round(float(w), 3) for w in course.gap_width})
        numbers.update(gaps_crossed=int(crossed[max(end - 1, 0)]), gaps=len(course.gap_start),
                       **({"width_m": widths[0]} if len(widths) == 1 else {"widths_m": widths}))
    return captions, numbers


def _finished(course, x: float) -> bool:
    """Whether the base is past the last gap (the gap env ends a successful episode at its finish line)."""
    return course is not None and float(x) > float(course.gap_start[-1] + course.gap_width[-1])


def _default_out(args: argparse.Namespace, env) -> pathlib.Path:
    from cpgrl_jax.viz import video  # pylint: disable=import-outside-toplevel

    name = pathlib.Path(str(args.policy).rstrip("/")).name
    if name == "policy":  # RUN/policy: name the clip after the run
        name = pathlib.Path(str(args.policy).rstrip("/")).parent.name
    terrain = "gaps" if env.env_name == "gap" else "flat"
    suffix = ".mp4" if video._ffmpeg() else ".gif"  # pylint: disable=protected-access
    return pathlib.Path("runs") / "play" / f"{name}_{terrain}{suffix}"


def view(env, traj, course, captions) -> None:
    """Replays the rollout in ``mujoco.viewer`` (real time, looping) until the window is closed."""
    import mujoco  # pylint: disable=import-outside-toplevel
    import mujoco.viewer  # pylint: disable=import-outside-toplevel

    from cpgrl_jax.viz import video  # pylint: disable=import-outside-toplevel

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ValueError("--viewer needs a display (DISPLAY is not set); without --viewer, play writes a clip")
    model = env.mj_model
    data = mujoco.MjData(model)
    qpos = video.qpos_sequence(traj)
    platforms = video.course_platforms(course) if course is not None else None
    with mujoco.viewer.launch_passive(model, data) as viewer:
        t = 0
        while viewer.is_running():
            start = time.monotonic()
            data.qpos[:] = qpos[t]
            mujoco.mj_forward(model, data)
            with viewer.lock():
                viewer.user_scn.ngeom = 0
                if platforms is not None:
                    video.add_platforms(viewer.user_scn, platforms, float(course.gap_depth), qpos[t][1])
            viewer.sync()
            t = (t + 1) % len(qpos)
            if t == 0:
                _LOG.info("%s", captions[-1])
            time.sleep(max(0.0, traj.dt - (time.monotonic() - start)))


def main(argv=None) -> int:
    args = parse_args(argv)
    common.setup()
    try:
        width, height = _size(args.size)
        policy, env, path = load(args)
        traj, course, speed = run_episode(env, policy, args)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    captions, numbers = episode_story(traj, course, speed, env)
    name = pathlib.Path(str(args.policy).rstrip("/")).name
    for i, line in enumerate(captions):
        captions[i] = f"{name}\n{line}"
    summary = ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in numbers.items())
    _LOG.info("%s (%s): %s", name, path, summary)
    if args.viewer:
        try:
            view(env, traj, course, captions)
        except common.USAGE_ERRORS as err:
            return common.usage_error(err)
        return 0

    import jax  # pylint: disable=import-outside-toplevel

    from cpgrl_jax.viz import video  # pylint: disable=import-outside-toplevel

    camera = GAP_CAMERA if env.env_name == "gap" else FLAT_CAMERA
    out = pathlib.Path(args.out) if args.out else _default_out(args, env)
    try:
        config = video.VideoConfig(width=width, height=height, fps=args.fps, camera=video.CameraConfig(**camera))
        end = _clip_end(np.asarray(traj.alive[:, 0]), traj.dt)
        clip = jax.tree.map(lambda x: x[:end], traj)
        hide = getattr(env, "box_geoms", ())
        video.render_rollout(env.mj_model, clip, out, config=config, course=course, hide_geoms=hide,
                             captions=captions[:end])
    except (ValueError, video.RenderingUnavailable) as err:
        return common.usage_error(err)
    common.write_json({"policy": str(args.policy), "path": str(path), "clip": str(out), **numbers},
                      out.with_suffix(".json"))
    print(f"clip written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
