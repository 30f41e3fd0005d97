"""Platform boxes for MJX collision: a small window of boxes that follows the robot.

A course has P = G + 1 platforms (run-up, G - 1 landings, final platform). Each is a box whose top
face is at z = 0 and whose bottom is at z = -gap_depth, standing on a floor plane at z = -gap_depth,
which matches ``gaps.terrain_height`` everywhere (off the course included). Box sizes and positions
are read by MJX at run time (``mjx.Model.geom_size`` and ``geom_pos`` of world-body geoms), so a
scene with K static box geoms can be re-shaped per environment and per step with
``model.replace(geom_pos=..., geom_size=...)`` under vmap. MJX reads ``geom_rbound`` only for
``max_geom_pairs`` culling. C MuJoCo also culls with the compiled ``geom_aabb``, ``geom_rbound``
and world-body BVH, so on the C side refresh those or disable midphase.
"""

from __future__ import annotations

from typing import Tuple

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax.terrain.gaps import GapLayout
from cpgrl_jax.validation import require_count

# Unused window slots are parked this far (m) beyond the course end, spaced by PARK_SPACING, so
# that they never touch the robot (coincident duplicate boxes would double the contacts).
PARK_DISTANCE = 100.0
PARK_SPACING = 10.0
PARK_HALF_LENGTH = 0.5


def platforms(layout: GapLayout) -> Tuple[jax.Array, jax.Array]:
    """All platforms of a course, ordered along x.

    Args:
      layout: one course with G gaps.

    Returns:
      starts: (G + 1,) m world x where each platform begins.
      ends: (G + 1,) m world x where each platform ends.
    """
    starts = jnp.concatenate([layout.runup_start[None], layout.gap_end])
    ends = jnp.concatenate([layout.gap_start, layout.course_end[None]])
    return starts, ends


def platform_window(
    layout: GapLayout, x: jax.Array, k: int = 3
) -> Tuple[jax.Array, jax.Array]:
    """The k platforms nearest to x (distance 0 for the platform under x), ordered along x.

    Args:
      layout: one course with G gaps.
      x: () m world x of the robot (e.g. base x).
      k: static number of window slots K.

    Returns:
      centers: (K,) m world x of each box centre.
      half_lengths: (K,) m half-length of each box along x.
      When K > G + 1 the spare slots are parked PARK_DISTANCE m beyond the course end.

    Raises:
      ValueError: if k < 1.
    """
    require_count("k", k)
    starts, ends = platforms(layout)
    distance = jnp.maximum(jnp.maximum(starts - x, x - ends), 0.0)
    num_real = min(k, starts.shape[0])
    _, index = jax.lax.top_k(-distance, num_real)
    index = jnp.sort(index)
    centers = 0.5 * (starts[index] + ends[index])
    half_lengths = 0.5 * (ends[index] - starts[index])
    num_parked = k - num_real
    parked = layout.course_end + PARK_DISTANCE + PARK_SPACING * jnp.arange(num_parked)
    centers = jnp.concatenate([centers, parked])
    half_lengths = jnp.concatenate([half_lengths, jnp.full((num_parked,), PARK_HALF_LENGTH)])
    return centers, half_lengths


def box_pos_size(
    centers: jax.Array,
    half_lengths: jax.Array,
    *,
    depth: jax.Array,
    half_width: float = 5.0,
    y_center: jax.Array = 0.0,
) -> Tuple[jax.Array, jax.Array]:
    """MuJoCo box geom positions and sizes for platform segments.

    Args:
      centers: (K,) m world x of the box centres.
      half_lengths: (K,) m half-lengths along x.
      depth: () m gap depth: boxes span z in [-depth, 0].
      half_width: m half-width of the boxes along y (the course is meant to be infinite in y).
      y_center: () m world y of the box centres (e.g. the robot's y).

    Returns:
      pos: (K, 3) m, for ``geom_pos`` of the window geoms.
      size: (K, 3) m half-extents, for ``geom_size`` of the window geoms.
    """
    centers = jnp.asarray(centers, jnp.float32)
    ones = jnp.ones_like(centers)
    pos = jnp.stack([centers, y_center * ones, -0.5 * depth * ones], axis=-1)
    size = jnp.stack(
        [jnp.asarray(half_lengths, jnp.float32), half_width * ones, 0.5 * depth * ones], axis=-1
    )
    return pos, size


def parked_boxes(k: int, *, depth: float, half_width: float) -> Tuple[np.ndarray, np.ndarray]:
    """Where the K window boxes of a scene start, before an env places them: parked at
    x = PARK_DISTANCE + PARK_SPACING i (m), tops at z = 0.

    Returns:
      pos: (K, 3) m box centres, size: (K, 3) m half-extents, for the scene's box geoms.

    Raises:
      ValueError: if k < 1 or depth or half_width is not > 0.
    """
    require_count("k", k)
    if not (depth > 0.0 and half_width > 0.0):
        raise ValueError(f"depth and half_width must be > 0 m, got {depth!r}, {half_width!r}")
    ones = np.ones(k)
    pos = np.stack([PARK_DISTANCE + PARK_SPACING * np.arange(k), 0.0 * ones, -0.5 * depth * ones], axis=-1)
    size = np.stack([PARK_HALF_LENGTH * ones, half_width * ones, 0.5 * depth * ones], axis=-1)
    return pos, size  # float64 for MjSpec (box_pos_size is the float32 JAX version the envs step with)
