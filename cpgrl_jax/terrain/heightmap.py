"""Exteroception on the gap course: a height map on a grid and LiDAR-like ray distances.

Both are pure JAX functions of one ``GapLayout`` and the base pose; vmap them over environments.
Only the base yaw is used (the sensors are mounted in the yaw frame, as in the authors' code), so
body roll and pitch do not tilt the grid or the rays.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Tuple

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax.terrain.gaps import GapLayout, on_platform, terrain_height
from cpgrl_jax.validation import Range, as_range, require_count


def _yaw_rotate(points: jax.Array, yaw: jax.Array) -> jax.Array:
    """Rotates (..., 2) planar points by yaw (rad) about z."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    x, y = points[..., 0], points[..., 1]
    return jnp.stack([c * x - s * y, s * x + c * y], axis=-1)


@dataclasses.dataclass(frozen=True, kw_only=True)
class HeightmapConfig:
    """Height-map grid in the base yaw frame (x forward, y left).

    The default is the authors' 12 x 5 grid ahead of the base; ``HeightmapConfig.centered()`` gives
    a 17 x 11 grid centred on the base.

    Attributes:
      x_range: (low, high) m, forward extent of the grid.
      num_x: number of grid points along x.
      y_range: (low, high) m, lateral extent of the grid.
      num_y: number of grid points along y.
      clip_range: (low, high) m, clip for the heights relative to the base z.
    """

    x_range: Range = (0.13, 0.67)
    num_x: int = 12
    y_range: Range = (-0.23, 0.23)
    num_y: int = 5
    clip_range: Range = (-1.5, 1.0)

    def __post_init__(self):
        require_count("num_x", self.num_x)
        require_count("num_y", self.num_y)
        object.__setattr__(self, "x_range", as_range("x_range", self.x_range))
        object.__setattr__(self, "y_range", as_range("y_range", self.y_range))
        clip = as_range("clip_range", self.clip_range)
        if clip[0] == clip[1]:
            raise ValueError(f"clip_range must have low < high, got {self.clip_range!r}")
        object.__setattr__(self, "clip_range", clip)

    @classmethod
    def centered(cls, **overrides) -> "HeightmapConfig":
        """A 17 x 11 grid over +-0.8 m (x) and +-0.5 m (y) centred on the base."""
        fields = dict(x_range=(-0.8, 0.8), num_x=17, y_range=(-0.5, 0.5), num_y=11)
        fields.update(overrides)
        return cls(**fields)

    @property
    def num_points(self) -> int:
        """P = num_x * num_y."""
        return self.num_x * self.num_y


def grid_points(cfg: HeightmapConfig) -> jax.Array:
    """Grid points in the base yaw frame.

    Args:
      cfg: grid description.

    Returns:
      (P, 2) m (x forward, y left), x-major: point p = ix * num_y + iy.
    """
    xs = np.linspace(*cfg.x_range, cfg.num_x)
    ys = np.linspace(*cfg.y_range, cfg.num_y)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return jnp.asarray(np.stack([gx.ravel(), gy.ravel()], axis=-1), jnp.float32)


AUTHORS_GRID_X: tuple[float, ...] = (0.13, 0.18, 0.23, 0.28, 0.32, 0.37, 0.43, 0.48, 0.52, 0.57, 0.62, 0.67)
AUTHORS_GRID_Y: tuple[float, ...] = (-0.23, -0.15, 0.0, 0.15, 0.23)
"""The authors' height-map points (m, base yaw frame; DeepTransition ``measured_points_x/y``), x-major."""


def authors_grid_points() -> jax.Array:
    """(60, 2) m, the authors' grid points, x-major (their ``torch.meshgrid(x, y)`` then ``flatten``)."""
    gx, gy = np.meshgrid(np.asarray(AUTHORS_GRID_X), np.asarray(AUTHORS_GRID_Y), indexing="ij")
    return jnp.asarray(np.stack([gx.ravel(), gy.ravel()], axis=-1), jnp.float32)


def heights_at(layout: GapLayout, base_pos: jax.Array, base_yaw: jax.Array, points: jax.Array) -> jax.Array:
    """(P,) m world terrain height at ``points`` (P, 2) of the base yaw frame, moved to the base xy."""
    base_pos = jnp.asarray(base_pos, jnp.float32)
    return terrain_height(layout, base_pos[:2] + _yaw_rotate(points, base_yaw))


def sample_heightmap(
    layout: GapLayout, base_pos: jax.Array, base_yaw: jax.Array, cfg: HeightmapConfig
) -> jax.Array:
    """Terrain heights at the grid points, relative to the base height.

    Args:
      layout: one course.
      base_pos: (3,) m world base position.
      base_yaw: () rad base yaw.
      cfg: grid description.

    Returns:
      (P,) m, terrain_height - base_z at the grid points rotated by yaw and moved to the base xy,
      clipped to cfg.clip_range (flat ground under a base at 0.3 m reads -0.3).
    """
    heights = heights_at(layout, base_pos, base_yaw, grid_points(cfg)) - jnp.asarray(base_pos, jnp.float32)[2]
    return jnp.clip(heights, *cfg.clip_range)


@dataclasses.dataclass(frozen=True, kw_only=True)
class LidarConfig:
    """Fan of rays in the sagittal (x-z) plane of the base yaw frame.

    Attributes:
      num_rays: number of rays R.
      origin_offset: (3,) m ray origin from the base in the yaw frame (forward, left, up).
      pitch_range_deg: (low, high) deg below horizontal, rays evenly spaced (0 = horizontal,
        90 = straight down).
      max_range: m, distance returned when nothing is hit closer.
    """

    num_rays: int = 11
    origin_offset: Tuple[float, float, float] = (0.25, 0.0, 0.0)
    pitch_range_deg: Range = (10.0, 80.0)
    max_range: float = 2.0

    def __post_init__(self):
        require_count("num_rays", self.num_rays)
        try:
            offset = tuple(float(v) for v in self.origin_offset)
        except (TypeError, ValueError):
            offset = ()
        if len(offset) != 3:
            raise ValueError(f"origin_offset must be 3 numbers (m), got {self.origin_offset!r}")
        object.__setattr__(self, "origin_offset", offset)
        pitch = as_range("pitch_range_deg", self.pitch_range_deg, low_bound=0.0, high_bound=90.0)
        object.__setattr__(self, "pitch_range_deg", pitch)
        if not 0.0 < float(self.max_range) < math.inf:
            raise ValueError(f"max_range must be a finite number > 0, got {self.max_range!r}")


def ray_pitches(cfg: LidarConfig) -> jax.Array:
    """(R,) rad ray angles below horizontal, evenly spaced over cfg.pitch_range_deg."""
    return jnp.asarray(np.deg2rad(np.linspace(*cfg.pitch_range_deg, cfg.num_rays)), jnp.float32)


def _safe_time(distance: jax.Array, rate: jax.Array) -> jax.Array:
    """distance / rate where the ray moves towards the surface (t > 0), else +inf."""
    moving = jnp.abs(rate) > 1e-9
    t = distance / jnp.where(moving, rate, 1.0)
    return jnp.where(moving & (t > 0.0), t, jnp.inf)


def _ray_hits(layout: GapLayout, origin_x, origin_z, rate_x, rate_z) -> jax.Array:
    """First-hit times (R,) of rays x(t) = ox + t*rate_x, z(t) = oz + t*rate_z (|dir| = 1)."""
    depth = layout.gap_depth
    # Platform tops z = 0 (edges included).
    t_top = _safe_time(-origin_z, rate_z)
    t_top = jnp.where(on_platform(layout, origin_x + t_top * rate_x), t_top, jnp.inf)
    # Floor z = -depth, exposed inside gaps and off the course.
    t_floor = _safe_time(-depth - origin_z, rate_z)
    t_floor = jnp.where(~on_platform(layout, origin_x + t_floor * rate_x), t_floor, jnp.inf)
    # Vertical walls at every platform end, spanning z in [-depth, 0].
    walls = jnp.concatenate(
        [layout.runup_start[None], layout.gap_start, layout.gap_end, layout.course_end[None]]
    )
    t_wall = _safe_time(walls[None, :] - origin_x, rate_x[:, None])
    z_wall = origin_z + t_wall * rate_z[:, None]
    tol = 1e-6
    t_wall = jnp.where((z_wall >= -depth - tol) & (z_wall <= tol), t_wall, jnp.inf)
    return jnp.minimum(jnp.minimum(t_top, t_floor), jnp.min(t_wall, axis=-1))


def lidar_distances(
    layout: GapLayout, base_pos: jax.Array, base_yaw: jax.Array, cfg: LidarConfig
) -> jax.Array:
    """Analytic ray-terrain distances of a sagittal fan of rays.

    The terrain is a step profile in world x, so each ray is intersected in closed form with the
    platform tops (z = 0), the floor (z = -depth, inside gaps and off the course) and the vertical
    walls at every platform end; the nearest genuine hit wins.

    Args:
      layout: one course.
      base_pos: (3,) m world base position.
      base_yaw: () rad base yaw.
      cfg: ray fan description.

    Returns:
      (R,) m distance from the ray origin to the first hit, clipped to cfg.max_range.
    """
    base_pos = jnp.asarray(base_pos, jnp.float32)
    offset = jnp.asarray(cfg.origin_offset, jnp.float32)
    origin_xy = base_pos[:2] + _yaw_rotate(offset[:2], base_yaw)
    origin_z = base_pos[2] + offset[2]
    pitch = ray_pitches(cfg)
    rate_x = jnp.cos(pitch) * jnp.cos(base_yaw)
    rate_z = -jnp.sin(pitch)
    hits = _ray_hits(layout, origin_xy[0], origin_z, rate_x, rate_z)
    return jnp.minimum(hits, cfg.max_range)
