"""Rendered videos of rollouts: replay a Trajectory's ``qpos`` with MuJoCo's offscreen renderer.

Rendering needs an OpenGL context. Headless machines need ``MUJOCO_GL=egl`` (GPU or Mesa EGL)
or ``MUJOCO_GL=osmesa`` (software) in the environment *before* Python imports ``mujoco``;
without one, :func:`render_frames` raises :class:`RenderingUnavailable` saying so.

MP4 needs an ffmpeg binary (on ``PATH``, or the one the ``imageio-ffmpeg`` package ships);
``.gif`` files are written with Pillow through imageio and need nothing else.

Gap courses: the gap env's MJX model holds only a small window of platform boxes, moved every policy
step (``GapEnv.box_window``), so replaying ``qpos`` into ``env.mj_model`` alone shows no course.
``render_frames(..., course=layout, hide_geoms=env.box_geoms)`` draws every platform of the episode's
course (``terrain.gaps.GapLayout``, one course or one per sample) as a box in each frame, and hides the
window boxes; the gaps show as the drop to the floor plane at the gap depth. ``captions`` writes one
line of text per sample into the frames (Pillow).
"""

from __future__ import annotations

import dataclasses
import pathlib
import shutil
from collections.abc import Sequence

import mujoco
import numpy as np

from cpgrl_jax import validation
from cpgrl_jax.analysis.rollout import Trajectory
from cpgrl_jax.terrain import gaps as gap_terrain

PLATFORM_RGBA = (0.55, 0.62, 0.72, 1.0)
"""Colour of the drawn gap-course platforms (the gap bottoms are the scene's darker floor plane)."""

PLATFORM_HALF_WIDTH = 0.5
"""Half-width (y) of the drawn platforms (m); the env's collision boxes are wider, a robot never leaves this."""

_HIDDEN_Z = -1.0e3  # hidden geoms are moved this far below the scene (under the floor plane)

GL_HINT = ("set MUJOCO_GL=egl (GPU or Mesa EGL) or MUJOCO_GL=osmesa (software rendering) in the "
           "environment before Python starts")


class RenderingUnavailable(RuntimeError):
    """No OpenGL context (or no video encoder) could be had for offscreen rendering."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class CameraConfig:
    """A free camera that follows the base.

    Attributes:
      distance: distance from the look-at point (m).
      azimuth: horizontal angle (deg); 90 looks along +y, i.e. at the robot's left side.
      elevation: vertical angle (deg), negative looks down.
      track: follow the base's x, y (the look-at height stays ``lookat_height``).
      lookat_height: look-at height (m).
    """

    distance: float = 1.4
    azimuth: float = 120.0
    elevation: float = -20.0
    track: bool = True
    lookat_height: float = 0.2

    def __post_init__(self):
        validation.require_finite(self, "CameraConfig")
        if self.distance <= 0.0:
            raise ValueError(f"CameraConfig.distance must be positive (m), got {self.distance}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class VideoConfig:
    """Frame size and rate.

    Attributes:
      width: frame width (px); at most the model's ``visual.global.offwidth``.
      height: frame height (px); at most ``visual.global.offheight``.
      fps: target frames per second; frames are every ``round(1 / (fps * dt))``-th sample and
        the video plays in real time at ``1 / (stride * dt)`` frames per second.
      camera: camera placement.
      floor_marks: spacing of drawn lines across the floor (m), so that motion shows under a
        tracking camera on an untextured plane; 0 draws none.
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    floor_marks: float = 0.5

    def __post_init__(self):
        validation.require_finite(self, "VideoConfig")
        if self.width < 1 or self.height < 1 or self.fps <= 0.0:
            raise ValueError(f"width, height must be >= 1 px and fps > 0, got {self.width}, {self.height}, {self.fps}")
        if self.floor_marks < 0.0:
            raise ValueError(f"floor_marks must be >= 0 (m), got {self.floor_marks}")

    def stride(self, dt: float) -> int:
        """Samples per frame at sample period ``dt`` (s)."""
        return max(1, int(round(1.0 / (self.fps * dt))))


def make_renderer(model: mujoco.MjModel, config: VideoConfig) -> mujoco.Renderer:
    """An offscreen renderer, or :class:`RenderingUnavailable` with the MUJOCO_GL hint."""
    if config.width > model.vis.global_.offwidth or config.height > model.vis.global_.offheight:
        raise ValueError(f"frame {config.width}x{config.height} exceeds the model's offscreen buffer "
                         f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}; lower width/height")
    try:
        return mujoco.Renderer(model, config.height, config.width)
    except Exception as err:  # mujoco raises FatalError, AttributeError, ImportError... by backend
        raise RenderingUnavailable(f"no OpenGL context for offscreen rendering ({type(err).__name__}: {err}); "
                                   f"{GL_HINT}") from err


def _camera(config: CameraConfig, base_pos: np.ndarray) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = config.distance, config.azimuth, config.elevation
    x, y = (base_pos[0], base_pos[1]) if config.track else (0.0, 0.0)
    cam.lookat[:] = (x, y, config.lookat_height)
    return cam


def _add_floor_marks(scene: mujoco.MjvScene, center_x: float, center_y: float, spacing: float,
                     extent: float = 4.0, platforms: np.ndarray | None = None) -> None:
    """Adds thin lines across the floor every ``spacing`` m of x around ``center_x`` (visual only); with
    ``platforms`` ((P, 2) start/end x of a gap course's platforms) only on the platforms, as wide as they are."""
    half_y = PLATFORM_HALF_WIDTH if platforms is not None else extent
    first = np.ceil((center_x - extent) / spacing) * spacing
    for x in np.arange(first, center_x + extent, spacing):
        if scene.ngeom >= scene.maxgeom:
            return
        if platforms is not None and not np.any((platforms[:, 0] <= x) & (x <= platforms[:, 1])):
            continue
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                            np.array([0.006, half_y, 0.0005]), np.array([x, center_y, 0.0005]),
                            np.eye(3).ravel(), np.array([1.0, 1.0, 1.0, 0.6], dtype=np.float32))
        scene.ngeom += 1


def course_platforms(layout: gap_terrain.GapLayout) -> np.ndarray:
    """(P, 2) world x where each platform of one course begins and ends (m): the run-up, the landings, the final one."""
    gap_start = np.asarray(layout.gap_start, np.float64)
    if gap_start.ndim != 1:
        raise ValueError(f"course_platforms takes one course, got gap_start of shape {gap_start.shape}")
    gap_end = gap_start + np.asarray(layout.gap_width, np.float64)
    starts = np.concatenate([[float(layout.runup_start)], gap_end])
    ends = np.concatenate([gap_start, [float(layout.course_end)]])
    return np.stack([starts, ends], axis=-1)


def _course_frames(course, num_samples: int) -> list[tuple[np.ndarray, float]] | None:
    """Per sample: (platforms (P, 2), gap depth) of ``course`` (one GapLayout, or one per sample)."""
    if course is None:
        return None
    if np.ndim(course.gap_start) == 1:
        one = (course_platforms(course), float(course.gap_depth))
        return [one] * num_samples
    if np.shape(course.gap_start)[0] != num_samples:
        raise ValueError(f"course has {np.shape(course.gap_start)[0]} layouts for {num_samples} samples")
    return [(course_platforms(_layout_at(course, t)), float(np.asarray(course.gap_depth)[t]))
            for t in range(num_samples)]


def _layout_at(layout: gap_terrain.GapLayout, t: int) -> gap_terrain.GapLayout:
    """Sample ``t`` of a per-sample (T, ...) layout, as numpy."""
    return gap_terrain.GapLayout(**{f.name: np.asarray(getattr(layout, f.name))[t]
                                    for f in dataclasses.fields(layout)})


def add_platforms(scene: mujoco.MjvScene, platforms: np.ndarray, depth: float, center_y: float,
                  half_width: float = PLATFORM_HALF_WIDTH) -> None:
    """Adds the course's platforms as boxes with tops at z = 0 reaching down to the floor at -depth (visual only)."""
    for start, end in platforms:
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                            np.array([0.5 * (end - start), half_width, 0.5 * depth]),
                            np.array([0.5 * (start + end), center_y, -0.5 * depth]),
                            np.eye(3).ravel(), np.array(PLATFORM_RGBA, dtype=np.float32))
        scene.ngeom += 1


def _hide(scene: mujoco.MjvScene, geom_ids: frozenset[int]) -> None:
    """Moves the scene's copies of the model geoms ``geom_ids`` out of sight (below the floor)."""
    if not geom_ids:
        return
    for i in range(scene.ngeom):
        g = scene.geoms[i]
        if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid in geom_ids:
            g.pos[2] = _HIDDEN_Z


def add_caption(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` (H, W, 3) uint8 with ``text`` (lines split at newlines) on a dark band at its bottom."""
    from PIL import Image, ImageDraw, ImageFont  # pylint: disable=import-outside-toplevel

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    size = max(10, frame.shape[0] // 28)
    font = ImageFont.load_default(size=size)
    lines = text.split("\n")
    band = (size + 4) * len(lines) + 6
    draw.rectangle([0, frame.shape[0] - band, frame.shape[1], frame.shape[0]], fill=(20, 20, 24))
    for i, line in enumerate(lines):
        draw.text((6, frame.shape[0] - band + 3 + i * (size + 4)), line, fill=(240, 240, 240), font=font)
    return np.asarray(image)


def qpos_sequence(traj: Trajectory, episode: int = 0) -> np.ndarray:
    """(T, nq) generalized positions of one episode of a rollout."""
    qpos = np.asarray(traj.qpos)
    if qpos.ndim != 3:
        raise ValueError(f"traj.qpos must be (T, N, nq), got shape {qpos.shape}")
    if not 0 <= episode < qpos.shape[1]:
        raise ValueError(f"episode must be in [0, {qpos.shape[1]}), got {episode}")
    return qpos[:, episode]


def render_frames(model: mujoco.MjModel, qpos: np.ndarray, config: VideoConfig | None = None,
                  dt: float = 0.01, course: gap_terrain.GapLayout | None = None,
                  hide_geoms: Sequence[int] = (), captions: Sequence[str] | None = None) -> np.ndarray:
    """Renders a qpos sequence.

    Args:
      model: the MuJoCo model the qpos belong to (e.g. ``env.mj_model``).
      qpos: (T, nq) generalized positions sampled every ``dt`` s.
      config: frame size, rate and camera.
      dt: sample period (s).
      course: a gap course to draw (``GapLayout`` of one course, or with a leading T axis, one per
        sample); None draws none.
      hide_geoms: ids of model geoms to leave out of the frames (e.g. a gap env's ``box_geoms``).
      captions: T lines of text (``\\n`` splits a line), one per sample, written into the frames.

    Returns:
      (F, height, width, 3) uint8 frames, F = ceil(T / stride).

    Raises:
      RenderingUnavailable: no OpenGL context (see the module docstring).
    """
    config = config or VideoConfig()
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must be (T, {model.nq}) for this model, got {qpos.shape}")
    if captions is not None and len(captions) != qpos.shape[0]:
        raise ValueError(f"captions must hold one line per sample ({qpos.shape[0]}), got {len(captions)}")
    courses = _course_frames(course, qpos.shape[0])
    hidden = frozenset(int(g) for g in hide_geoms)
    data = mujoco.MjData(model)
    frames = []
    with make_renderer(model, config) as renderer:
        for t in range(0, qpos.shape[0], config.stride(dt)):
            q = qpos[t]
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=_camera(config.camera, q[:3]))
            _hide(renderer.scene, hidden)
            platforms = None
            if courses is not None:
                platforms, depth = courses[t]
                add_platforms(renderer.scene, platforms, depth, q[1])
            if config.floor_marks > 0.0:
                _add_floor_marks(renderer.scene, q[0], q[1], config.floor_marks, platforms=platforms)
            frame = renderer.render().copy()
            frames.append(add_caption(frame, captions[t]) if captions is not None else frame)
    return np.stack(frames)


def _ffmpeg() -> str | None:
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg  # pylint: disable=import-outside-toplevel
    except ImportError:
        return None
    return imageio_ffmpeg.get_ffmpeg_exe()


def write_video(path, frames: np.ndarray, fps: float) -> pathlib.Path:
    """Writes frames to ``path``: ``.mp4`` with mediapy + ffmpeg, ``.gif`` with imageio (Pillow).

    Raises:
      RenderingUnavailable: an MP4 was asked for and no ffmpeg is installed.
    """
    path = pathlib.Path(path)
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.shape[0] < 1:
        raise ValueError(f"frames must be (F >= 1, H, W, 3), got {frames.shape}")
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        import imageio.v3 as iio  # pylint: disable=import-outside-toplevel

        iio.imwrite(path, frames, extension=".gif", duration=1000.0 / fps, loop=0)
    elif suffix == ".mp4":
        ffmpeg = _ffmpeg()
        if ffmpeg is None:
            raise RenderingUnavailable("writing MP4 needs ffmpeg: install it (apt-get install ffmpeg or "
                                       "pip install imageio-ffmpeg), or write a .gif")
        import mediapy  # pylint: disable=import-outside-toplevel

        mediapy.set_ffmpeg(ffmpeg)
        mediapy.write_video(path, frames, fps=fps)
    else:
        raise ValueError(f"video path must end in .mp4 or .gif, got {path.name!r}")
    return path


def render_rollout(model: mujoco.MjModel, traj: Trajectory, path, episode: int = 0,
                   config: VideoConfig | None = None, course: gap_terrain.GapLayout | None = None,
                   hide_geoms: Sequence[int] = (), captions: Sequence[str] | None = None) -> pathlib.Path:
    """Renders one episode of a rollout to ``path`` (.mp4 or .gif).

    Args:
      model: the env's ``mj_model``.
      traj: rollout record with ``qpos`` (T, N, nq).
      path: output file.
      episode: which of the N episodes.
      config: frame size, rate and camera.
      course, hide_geoms, captions: as in ``render_frames`` (for a gap env: the episode's layout and
        ``env.box_geoms``).

    Returns:
      The written path.

    Raises:
      RenderingUnavailable: no OpenGL context or no MP4 encoder (the message says what to set).
    """
    config = config or VideoConfig()
    frames = render_frames(model, qpos_sequence(traj, episode), config, traj.dt, course=course,
                           hide_geoms=hide_geoms, captions=captions)
    return write_video(path, frames, 1.0 / (config.stride(traj.dt) * traj.dt))  # real time
