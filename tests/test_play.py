"""experiments.play: a shipped gap policy's clip, rendered headless on the CPU, with the gaps drawn.

MUJOCO_GL is read when ``mujoco`` is imported, so the rendering runs in one subprocess with MUJOCO_GL=egl (unless
the environment names a backend), as in test_video; it skips where no OpenGL context can be had.
"""

import json
import os
import pathlib
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from experiments import play

REPO = pathlib.Path(__file__).resolve().parents[1]
SKIP_CODE = 77

_SCRIPT = textwrap.dedent(f"""
    import sys
    sys.path.insert(0, {str(REPO)!r})
    try:
        import mujoco  # selects the MUJOCO_GL backend
    except Exception as err:
        print(err)
        sys.exit({SKIP_CODE})
    import numpy as np
    from cpgrl_jax.envs import scene
    from cpgrl_jax.robots import get_robot
    from cpgrl_jax.terrain.gaps import GapLayout
    from cpgrl_jax.viz import video
    from experiments import play

    out = sys.argv[1]
    # A top-down view of one 0.30 m gap at x = 0 (the robot out of sight): drawn course vs none.
    model = scene.gap_scene(get_robot("a1"), scene.PhysicsConfig())
    qpos = np.array(model.qpos0)[None]
    qpos[0, :3] = (10.0, 0.0, 0.3)
    layout = GapLayout(gap_start=np.array([-0.15]), gap_width=np.array([0.3]), gap_depth=np.array(0.7),
                       runup_start=np.array(-3.0), course_end=np.array(3.0))
    camera = video.CameraConfig(track=False, distance=1.2, azimuth=90.0, elevation=-89.9, lookat_height=0.0)
    config = video.VideoConfig(width=64, height=48, fps=100, camera=camera, floor_marks=0.0)
    try:
        with_course = video.render_frames(model, qpos, config, course=layout)[0]
    except video.RenderingUnavailable as err:
        print(err)
        sys.exit({SKIP_CODE})
    without = video.render_frames(model, qpos, config)[0]
    np.save(out + "_topdown.npy", np.stack([with_course, without]))
    sys.exit(play.main(["--policy", "a1_gap_heightmap", "--terrain", "gaps", "--width", "0.30", "--seconds", "1.2",
                        "--size", "96x64", "--fps", "20", "--out", out + ".gif"]))
""")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("play") / "clip"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "CPGRL_JAX_CACHE": jax.config.jax_compilation_cache_dir}
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, str(out)], capture_output=True, text=True, env=env,
                          timeout=600, cwd=REPO)
    if proc.returncode == SKIP_CODE:
        pytest.skip(f"offscreen rendering unavailable with MUJOCO_GL={env['MUJOCO_GL']}: {proc.stdout.strip()}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.mark.slow
def test_the_gap_is_visible(rendered):
    with_course, without = np.load(f"{rendered}_topdown.npy").astype(float).mean(axis=-1)  # (48, 64) brightness
    columns = with_course.mean(axis=0)
    gap, platforms = columns[28:36].mean(), np.r_[columns[:16], columns[-16:]].mean()
    # The 0.30 m gap (8 of 64 columns at this distance) shows the floor 0.7 m down between two platform tops.
    assert abs(gap - platforms) > 0.25 * platforms
    assert np.ptp(columns[:24]) < 0.05 * platforms and np.ptp(columns[-24:]) < 0.05 * platforms  # even tops
    flat = without.mean(axis=0)  # no course drawn: the floor plane alone, no such stripe
    assert abs(flat[28:36].mean() - np.r_[flat[:16], flat[-16:]].mean()) < 0.1 * platforms


@pytest.mark.slow
def test_play_writes_a_clip_of_the_gap_policy(rendered):
    import imageio.v3 as iio

    frames = iio.imread(f"{rendered}.gif")
    assert frames.ndim == 4 and frames.shape[1:3] == (64, 96) and len(frames) >= 10
    assert frames.std() > 10  # not blank
    steps = np.abs(np.diff(frames.astype(int), axis=0)).mean(axis=(1, 2, 3))
    assert (steps > 0).mean() > 0.8  # the robot moves: consecutive frames differ
    summary = json.loads(pathlib.Path(f"{rendered}.json").read_text())
    assert summary["gaps"] == 8 and summary["width_m"] == pytest.approx(0.30) and not summary["fell"]
    assert summary["distance_m"] > 0.8  # 1.2 s at v_max 1.3 m/s


def test_play_refuses_the_other_tasks_terrain(capsys):
    assert play.main(["--policy", "go1_trot", "--terrain", "gaps"]) == 2
    assert "go1_trot is a flat policy: it cannot play on --terrain gaps" in capsys.readouterr().err
    assert play.main(["--policy", "go1_trot", "--size", "big"]) == 2
    assert "--size must be WIDTHxHEIGHT" in capsys.readouterr().err
    assert play.main(["--policy", "nothing_here"]) == 2
    assert "nothing_here" in capsys.readouterr().err


def test_play_refuses_a_width_for_the_authors_fixed_course(capsys):
    assert play.main(["--policy", "deeptransition_a1", "--width", "0.3", "--seconds", "0.1"]) == 2
    assert "fixed course (the authors')" in capsys.readouterr().err
