"""Offscreen rendering of rollouts; skips cleanly where no OpenGL context can be had.

MUJOCO_GL is read when ``mujoco`` is imported, so the end-to-end test renders in a subprocess
with MUJOCO_GL=egl (unless the environment already names a backend).
"""

import dataclasses
import os
import pathlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from cpgrl_jax.analysis.rollout import Trajectory
from cpgrl_jax.envs import scene
from cpgrl_jax.envs.flat import FlatEnvConfig
from cpgrl_jax.robots import get_robot
from cpgrl_jax.viz import video

REPO = pathlib.Path(__file__).resolve().parents[1]
SKIP_CODE = 77


def _model():
    return scene.flat_scene(get_robot("go1"), FlatEnvConfig().physics)


def fake_trajectory(model, steps: int = 20) -> Trajectory:
    """A (T, 1) Trajectory whose base slides 0.2 m forward; every other field is zero."""
    qpos = np.tile(model.qpos0, (steps, 1))
    qpos[:, 2] = 0.3
    qpos[:, 0] = np.linspace(0.0, 0.2, steps)
    fields = {f.name: np.zeros((steps, 1)) for f in dataclasses.fields(Trajectory) if f.name not in ("dt", "mass")}
    return Trajectory(**{**fields, "qpos": qpos[:, None]}, dt=0.01, mass=1.0)


_FRAMES_SCRIPT = textwrap.dedent(f"""
    import sys
    sys.path.insert(0, {str(REPO)!r})
    from tests.test_video import _model, fake_trajectory
    from cpgrl_jax.viz import video
    model = _model()
    qpos = video.qpos_sequence(fake_trajectory(model))
    try:
        frames = video.render_frames(model, qpos, video.VideoConfig(width=64, height=48, fps=50), dt=0.01)
    except video.RenderingUnavailable as err:
        print("unavailable:", err)
        sys.exit({SKIP_CODE})
    print(frames.shape, frames.dtype, float(frames.std()))
""")


def test_render_frames_or_a_clear_error():
    # In a fresh process with the environment's own MUJOCO_GL (often none: GLFW without a display): in the test
    # worker's process, earlier tests' GL state once turned that clear error into a crash of the worker.
    out = subprocess.run([sys.executable, "-c", _FRAMES_SCRIPT], capture_output=True, text=True, timeout=120,
                         cwd=REPO)
    if out.returncode == SKIP_CODE:
        assert "MUJOCO_GL=egl" in out.stdout and "osmesa" in out.stdout, out.stdout
        pytest.skip(f"offscreen rendering unavailable here: {out.stdout.strip()}")
    assert out.returncode == 0, out.stderr[-2000:]
    last = out.stdout.strip().splitlines()[-1]  # shape, dtype, std of the frames
    assert last.startswith("(10, 48, 64, 3) uint8") and float(last.split()[-1]) > 0, last


def test_bad_inputs_are_value_errors(tmp_path):
    model = _model()
    with pytest.raises(ValueError, match="exceeds"):
        video.make_renderer(model, video.VideoConfig(width=4000, height=48))
    with pytest.raises(ValueError, match="qpos must be"):
        video.render_frames(model, np.zeros((3, 5)))
    with pytest.raises(ValueError, match=".mp4 or .gif"):
        video.write_video(tmp_path / "a.avi", np.zeros((2, 8, 8, 3), np.uint8), 10)
    with pytest.raises(ValueError, match="episode"):
        video.qpos_sequence(fake_trajectory(model), episode=3)


def test_mp4_without_ffmpeg_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setattr(video, "_ffmpeg", lambda: None)
    with pytest.raises(video.RenderingUnavailable, match="ffmpeg"):
        video.write_video(tmp_path / "a.mp4", np.zeros((2, 8, 8, 3), np.uint8), 10)


def test_gif_is_written(tmp_path):
    import imageio.v3 as iio

    frames = np.random.default_rng(0).integers(0, 255, (3, 8, 8, 3), dtype=np.uint8)
    path = video.write_video(tmp_path / "a.gif", frames, 10)
    assert iio.imread(path).shape[0] == 3


_SCRIPT = textwrap.dedent(f"""
    import sys
    sys.path.insert(0, {str(REPO)!r})
    try:
        import mujoco  # selects the MUJOCO_GL backend
    except Exception as err:  # e.g. OSError: a backend library missing
        print(err)
        sys.exit({SKIP_CODE})
    from tests.test_video import _model, fake_trajectory
    from cpgrl_jax.viz import video
    model = _model()
    suffix = ".mp4" if video._ffmpeg() else ".gif"
    try:
        path = video.render_rollout(model, fake_trajectory(model), sys.argv[1] + suffix,
                                    config=video.VideoConfig(width=64, height=48, fps=50))
    except video.RenderingUnavailable as err:
        print(err)
        sys.exit({SKIP_CODE})
    print(path)
""")


def test_render_rollout_writes_a_video_file(tmp_path):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-c", _SCRIPT, str(tmp_path / "clip")], capture_output=True, text=True,
                         env=env, timeout=120, cwd=REPO)
    if out.returncode == SKIP_CODE:
        pytest.skip(f"offscreen rendering unavailable with MUJOCO_GL={env['MUJOCO_GL']}: {out.stdout.strip()}")
    assert out.returncode == 0, out.stderr[-2000:]
    path = pathlib.Path(out.stdout.strip().splitlines()[-1])
    assert path.exists() and path.stat().st_size > 0
