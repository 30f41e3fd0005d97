"""Rendered videos of rollouts: replay a Trajectory's ``qpos`` with MuJoCo's offscreen renderer.

Rendering needs an OpenGL context. Headless machines need ``MUJOCO_GL=egl`` (GPU or Mesa EGL)
or ``MUJOCO_GL=osmesa`` (software) in the environment *before* Python imports ``mujoco``;
without one, :func:`render_frames` raises :class:`RenderingUnavailable` saying so.

MP4 needs an ffmpeg binary (on ``PATH``, or the one the ``imageio-ffmpeg`` package ships);
``.gif`` files are written with Pillow through imageio and need nothing else.
"""

from __future__ import annotations

import dataclasses
import pathlib
import shutil

import mujoco
import numpy as np

from cpgrl_jax import validation
from cpgrl_jax.analysis.rollout import Trajectory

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
                     extent: float = 4.0) -> None:
    """Adds thin lines across the floor every ``spacing`` m of x around ``center_x`` (visual only)."""
    first = np.ceil((center_x - extent) / spacing) * spacing
    for x in np.arange(first, center_x + extent, spacing):
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                            np.array([0.006, extent, 0.0005]), np.array([x, center_y, 0.0005]),
                            np.eye(3).ravel(), np.array([1.0, 1.0, 1.0, 0.6], dtype=np.float32))
        scene.ngeom += 1


def qpos_sequence(traj: Trajectory, episode: int = 0) -> np.ndarray:
    """(T, nq) generalized positions of one episode of a rollout."""
    qpos = np.asarray(traj.qpos)
    if qpos.ndim != 3:
        raise ValueError(f"traj.qpos must be (T, N, nq), got shape {qpos.shape}")
    if not 0 <= episode < qpos.shape[1]:
        raise ValueError(f"episode must be in [0, {qpos.shape[1]}), got {episode}")
    return qpos[:, episode]


def render_frames(model: mujoco.MjModel, qpos: np.ndarray, config: VideoConfig | None = None,
                  dt: float = 0.01) -> np.ndarray:
    """Renders a qpos sequence.

    Args:
      model: the MuJoCo model the qpos belong to (e.g. ``env.mj_model``).
      qpos: (T, nq) generalized positions sampled every ``dt`` s.
      config: frame size, rate and camera.
      dt: sample period (s).

    Returns:
      (F, height, width, 3) uint8 frames, F = ceil(T / stride).

    Raises:
      RenderingUnavailable: no OpenGL context (see the module docstring).
    """
    config = config or VideoConfig()
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must be (T, {model.nq}) for this model, got {qpos.shape}")
    data = mujoco.MjData(model)
    frames = []
    with make_renderer(model, config) as renderer:
        for q in qpos[::config.stride(dt)]:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=_camera(config.camera, q[:3]))
            if config.floor_marks > 0.0:
                _add_floor_marks(renderer.scene, q[0], q[1], config.floor_marks)
            frames.append(renderer.render().copy())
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
                   config: VideoConfig | None = None) -> pathlib.Path:
    """Renders one episode of a rollout to ``path`` (.mp4 or .gif).

    Args:
      model: the env's ``mj_model`` (terrain moved per episode, as in gap envs, is not replayed).
      traj: rollout record with ``qpos`` (T, N, nq).
      path: output file.
      episode: which of the N episodes.
      config: frame size, rate and camera.

    Returns:
      The written path.

    Raises:
      RenderingUnavailable: no OpenGL context or no MP4 encoder (the message says what to set).
    """
    config = config or VideoConfig()
    frames = render_frames(model, qpos_sequence(traj, episode), config, traj.dt)
    return write_video(path, frames, 1.0 / (config.stride(traj.dt) * traj.dt))  # real time
