"""Consecutive-gap course geometry as pure, vectorised JAX functions.

The course is a 1-D step profile along world x and is infinite in y:

    x: runup_start -- run-up -- [gap 0] -- landing -- [gap 1] ... [gap G-1] -- final -- course_end

Platforms (run-up, landings, final platform) have their top surface at z = 0. Gaps are the OPEN
intervals ``(gap_start, gap_start + gap_width)``; their bottom is at z = -gap_depth, so a point
exactly on an edge is on the platform. Behind ``runup_start`` and beyond ``course_end`` there is no
platform either: the ground there is also at z = -gap_depth (the same floor as the gap bottoms), so
height queries, rays and the MJX boxes of ``mjcf_boxes`` describe one and the same world.

All query functions take ONE (unbatched) ``GapLayout`` and broadcast over the leading dims of the
query points; use ``jax.vmap`` over layouts for a batch of environments.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from cpgrl_jax.validation import Range, as_range, require_count

MAX_GAP_WIDTH = 1.0
"""Widest gap a course may hold (m): 2.7 body lengths of the Go1 (0.376 m), about three times the widest gap the
study's robot crossed (0.30 m, 83% of the A1's body); a wider one is a typo (1.5 for 0.15) rather than a task."""


def _require_positive(name: str, value: float) -> None:
    """Raises ValueError unless value is a finite number > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}") from err
    if not 0.0 < number < float("inf"):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GapCourseConfig:
    """Static description of the random gap courses.

    Attributes:
      num_gaps: number of consecutive gaps G per course (static array size).
      gap_width_range: (low, high) m, gap widths are uniform in this range.
      landing_length_range: (low, high) m, length of each landing between two consecutive gaps.
      start_platform_length: m, flat run-up before the first gap; it begins at ``runup_start``.
      final_platform_length: m, flat platform after the last gap; the course ends after it.
      gap_depth: m, depth of the gap bottoms (and of the floor off the course) below the top z = 0.
      runup_start: m, world x where the run-up begins (the robot starts at x = 0 by convention).
      repeat_unit: None (random courses), or a fixed course: ((gap width, platform after it) m, ...)
        repeated from the first gap on for ``num_gaps`` gaps (the last gap is followed by the final
        platform); the width and landing ranges are then unused (``authors_course``).
      group_size: None (every landing from ``landing_length_range``), or random courses in groups of this many
        gaps, the platform after each group's last gap drawn from ``group_spacing_range`` instead (the authors'
        course has groups of 6 gaps with 3.3 m of flat ground between: ``grouped_random_course``).
      group_spacing_range: (low, high) m, flat ground between two groups (used with ``group_size``).
      fixed_course: None, or a fixed course as in ``repeat_unit`` that random courses share their episodes with:
        each draw of ``sample_layout`` is this course with probability ``fixed_course_share``, else a random one
        (``mixed_courses``). The config stays a random one for evaluations (``repeat_unit`` None).
      fixed_course_share: probability in (0, 1) of ``fixed_course`` per draw (used with ``fixed_course``).
    """

    num_gaps: int = 8
    gap_width_range: Range = (0.10, 0.35)
    landing_length_range: Range = (0.15, 1.0)
    start_platform_length: float = 1.5
    final_platform_length: float = 3.0
    gap_depth: float = 0.7
    runup_start: float = -0.5
    repeat_unit: Optional[Tuple[Tuple[float, float], ...]] = None
    group_size: Optional[int] = None
    group_spacing_range: Range = (2.0, 4.0)
    fixed_course: Optional[Tuple[Tuple[float, float], ...]] = None
    fixed_course_share: float = 0.0

    def __post_init__(self):
        require_count("num_gaps", self.num_gaps)
        if self.group_size is not None:
            require_count("group_size", self.group_size)
            if self.repeat_unit is not None:
                raise ValueError("group_size shapes random courses: a fixed course (repeat_unit) has no groups")
        spacing = as_range("group_spacing_range", self.group_spacing_range, low_bound=0.0, open_low=True)
        object.__setattr__(self, "group_spacing_range", spacing)
        if self.repeat_unit is not None:
            object.__setattr__(self, "repeat_unit", _course_unit("repeat_unit", self.repeat_unit))
        if self.fixed_course is not None:
            if self.repeat_unit is not None:
                raise ValueError("fixed_course mixes a fixed course into random ones: this config is fixed already "
                                 "(repeat_unit)")
            object.__setattr__(self, "fixed_course", _course_unit("fixed_course", self.fixed_course))
        share = self.fixed_course_share
        if not isinstance(share, (int, float)) or not 0.0 <= share < 1.0:
            raise ValueError(f"fixed_course_share must be a number in [0, 1), got {share!r}")
        if (share > 0.0) != (self.fixed_course is not None):
            raise ValueError(f"fixed_course and fixed_course_share > 0 go together, got fixed_course "
                             f"{self.fixed_course!r} with fixed_course_share {share!r}")
        widths = as_range("gap_width_range", self.gap_width_range, low_bound=0.0, high_bound=MAX_GAP_WIDTH)
        landings = as_range("landing_length_range", self.landing_length_range, low_bound=0.0, open_low=True)
        object.__setattr__(self, "gap_width_range", widths)
        object.__setattr__(self, "landing_length_range", landings)
        _require_positive("start_platform_length", self.start_platform_length)
        _require_positive("final_platform_length", self.final_platform_length)
        _require_positive("gap_depth", self.gap_depth)
        start = self.runup_start
        if not isinstance(start, (int, float)) or not abs(start) < float("inf"):
            raise ValueError(f"runup_start must be a finite number (m), got {self.runup_start!r}")

    def long_landings(self) -> np.ndarray:
        """(G-1,) bool: which landings are the flat ground between two groups (all False without groups)."""
        index = np.arange(1, self.num_gaps)
        return index % self.group_size == 0 if self.group_size else np.zeros(self.num_gaps - 1, bool)

    @property
    def first_gap_x(self) -> float:
        """World x (m) of the first gap's near edge."""
        return self.runup_start + self.start_platform_length

    def repeated_course(self) -> tuple[np.ndarray, np.ndarray]:
        """(widths (G,), landings (G-1,)) m of the fixed ``repeat_unit`` course."""
        if self.repeat_unit is None:
            raise ValueError("this course config is random (repeat_unit is None)")
        return _repeat(self.repeat_unit, self.num_gaps)


def _course_unit(name: str, unit) -> Tuple[Tuple[float, float], ...]:
    """``unit`` as ((gap width, platform after it) m, ...), validated; ValueError names field ``name``."""
    try:
        pairs = tuple((float(w), float(p)) for w, p in unit)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be ((gap width, platform length) m, ...), got {unit!r}") from err
    if not pairs or not all(0.0 < v < 100.0 for pair in pairs for v in pair):
        raise ValueError(f"{name} must hold at least one pair of lengths in (0, 100) m, got {pairs!r}")
    return pairs


def _repeat(unit: Tuple[Tuple[float, float], ...], num_gaps: int) -> tuple[np.ndarray, np.ndarray]:
    """(widths (G,), landings (G-1,)) m of ``unit`` repeated from the first gap on for ``num_gaps`` gaps."""
    reps = -(-num_gaps // len(unit))
    tiled = np.tile(np.asarray(unit, np.float32), (reps, 1))
    return tiled[:num_gaps, 0], tiled[:num_gaps - 1, 1]


AUTHORS_COURSE_UNIT: Tuple[Tuple[float, float], ...] = (
    (0.30, 0.10), (0.30, 0.10), (0.30, 0.10), (0.40, 0.15), (0.40, 0.15), (0.40, 3.30))
"""One group of the authors' gap course as their simulator builds it (m): (gap, platform after it).

Their height field (DeepTransition ``utils/terrain.py``, 0.05 m pixels, 6 m per sub-terrain) lowers 5, 5, 5, 7, 7,
7 pixels by 0.7 m with 3, 3, 3, 4, 4 pixels between (the "0.25 / 0.35 m gaps, 0.15 / 0.20 m landings" of a pixel
count), then 67 pixels of flat ground. Isaac Gym's ``convert_heightfield_to_trimesh`` (slope threshold 0.75) moves
each low vertex next to a high one onto it to make the walls vertical, so in the mesh the robot touches, and in
the heights the policy measures (the lowest of neighbouring samples), every gap is one pixel wider and every
platform one pixel shorter: gaps 0.30 / 0.40 m, landings 0.10 / 0.15 m, 3.30 m to the next group."""

AUTHORS_FIRST_GAP = 2.7872
"""Distance (m) from the authors' start position to the first gap edge: the robot starts 1.3872 m before the
centre of a 6 m sub-terrain (x = 1.6128 m), whose first gap opens at 4.40 m."""


def authors_course(num_gaps: int = 30, final_platform_length: float = 3.0) -> GapCourseConfig:
    """The authors' course (``AUTHORS_COURSE_UNIT`` repeated), the robot at x = 0 and the first gap 2.79 m ahead.

    30 gaps (5 groups, 30 m) outlast the authors' 20 s episodes at their 1.2 m/s progress cap.
    """
    runup_start = -0.5
    return GapCourseConfig(num_gaps=num_gaps, repeat_unit=AUTHORS_COURSE_UNIT, runup_start=runup_start,
                           start_platform_length=AUTHORS_FIRST_GAP - runup_start,
                           final_platform_length=final_platform_length, gap_depth=0.7)



def grouped_random_course(num_gaps: int = 12, group_size: int = 3, gap_width_range: Range = (0.20, 0.40),
                          landing_length_range: Range = (0.10, 1.0), group_spacing_range: Range = (2.0, 4.0),
                          final_platform_length: float = 3.0) -> GapCourseConfig:
    """Random courses shaped like the authors' (``authors_course``: the same run-up, groups of gaps with flat ground
    between them), a new course every episode.

    The authors' policy, trained on their one fixed course, crosses it but falls at the first gaps of random courses
    (results/deeptransition_policy); our random courses (``GapCourseConfig()``) have no stretch of flat ground longer
    than 1 m, where a gait other than the one at the gaps could pay. The defaults: 12 gaps (as many as the authors'
    20 s reach) of 0.20-0.40 m (their 0.30 / 0.40 m and our evaluations' 0.25 / 0.30 m), in groups of 3 with landings
    of 0.10-1.0 m (theirs 0.10 / 0.15 m, ours 0.15-1.0 m), 2-4 m of flat ground between groups (theirs 3.3 m).
    """
    runup_start = -0.5
    return GapCourseConfig(num_gaps=num_gaps, group_size=group_size, gap_width_range=gap_width_range,
                           landing_length_range=landing_length_range, group_spacing_range=group_spacing_range,
                           runup_start=runup_start, start_platform_length=AUTHORS_FIRST_GAP - runup_start,
                           final_platform_length=final_platform_length, gap_depth=0.7)

@struct.dataclass
class GapLayout:
    """One concrete course (a pytree; stack it with vmap for a batch of environments).

    Attributes:
      gap_start: (G,) m, world x of each gap's near edge, increasing.
      gap_width: (G,) m, width of each gap (far edge = gap_start + gap_width).
      gap_depth: () m, depth of the gap bottoms below the platform top z = 0.
      runup_start: () m, world x where the run-up platform begins.
      course_end: () m, world x where the final platform ends.
    """

    gap_start: jax.Array
    gap_width: jax.Array
    gap_depth: jax.Array
    runup_start: jax.Array
    course_end: jax.Array

    @property
    def gap_end(self) -> jax.Array:
        """(G,) m, world x of each gap's far edge."""
        return self.gap_start + self.gap_width

    @property
    def num_gaps(self) -> int:
        """Static number of gaps G."""
        return self.gap_start.shape[-1]


def _build_layout(widths: jax.Array, landings: jax.Array, cfg: GapCourseConfig) -> GapLayout:
    """Assembles a layout from widths (G,) and landings between consecutive gaps (G-1,)."""
    steps = widths[:-1] + landings
    offsets = jnp.concatenate([jnp.zeros((1,), widths.dtype), jnp.cumsum(steps)])
    gap_start = cfg.first_gap_x + offsets
    course_end = gap_start[-1] + widths[-1] + cfg.final_platform_length
    return GapLayout(
        gap_start=gap_start,
        gap_width=widths,
        gap_depth=jnp.asarray(cfg.gap_depth, widths.dtype),
        runup_start=jnp.asarray(cfg.runup_start, widths.dtype),
        course_end=course_end,
    )


def sample_layout(
    key: jax.Array, cfg: GapCourseConfig, width_range: Optional[jax.Array] = None
) -> GapLayout:
    """Samples a random course (jittable, vmappable over keys and width_range).

    Args:
      key: PRNG key.
      cfg: static course description.
      width_range: optional (2,) m [low, high] overriding ``cfg.gap_width_range``; may be traced,
        so a curriculum can widen the gaps without recompiling. Not validated (traced).

    Returns:
      A ``GapLayout`` with G = cfg.num_gaps gaps; widths ~ U(width_range), landings ~
      U(cfg.landing_length_range) (those between groups ~ U(cfg.group_spacing_range)), run-up and final
      platform from cfg, or with probability ``cfg.fixed_course_share`` the course ``cfg.fixed_course``; the
      fixed course of ``cfg.repeat_unit`` (key and width_range unused) if it has one.
    """
    if cfg.repeat_unit is not None:
        widths, landings = cfg.repeated_course()
        return _build_layout(jnp.asarray(widths), jnp.asarray(landings), cfg)
    if width_range is None:
        width_range = cfg.gap_width_range
    width_range = jnp.asarray(width_range, jnp.float32)
    if cfg.fixed_course is not None:  # split only here: configs without one keep their draws
        key, key_fixed = jax.random.split(key)
    key_w, key_l = jax.random.split(key)
    u_w = jax.random.uniform(key_w, (cfg.num_gaps,), jnp.float32)
    widths = width_range[0] + (width_range[1] - width_range[0]) * u_w
    u_l = jax.random.uniform(key_l, (cfg.num_gaps - 1,), jnp.float32)
    low, high = (jnp.where(cfg.long_landings(), group, short)
                 for group, short in zip(cfg.group_spacing_range, cfg.landing_length_range))
    landings = low + (high - low) * u_l
    if cfg.fixed_course is not None:
        fixed = jax.random.bernoulli(key_fixed, cfg.fixed_course_share)
        fixed_widths, fixed_landings = _repeat(cfg.fixed_course, cfg.num_gaps)
        widths = jnp.where(fixed, fixed_widths, widths)
        landings = jnp.where(fixed, fixed_landings, landings)
    return _build_layout(widths, landings, cfg)


def fixed_layout(widths, landings, cfg: GapCourseConfig) -> GapLayout:
    """Builds a deterministic evaluation course.

    Args:
      widths: (G,) m gap widths, or a scalar repeated for cfg.num_gaps gaps. G may differ from
        cfg.num_gaps (layouts batched together must share G).
      landings: (G-1,) m lengths of the landings between consecutive gaps, or a scalar.
      cfg: run-up, final platform, depth and run-up start.

    Returns:
      The ``GapLayout``.

    Raises:
      ValueError: if the shapes do not match.
    """
    widths = jnp.asarray(widths, jnp.float32)
    if widths.ndim == 0:
        widths = jnp.full((cfg.num_gaps,), widths)
    if widths.ndim != 1 or widths.shape[0] < 1:
        raise ValueError(f"widths must be a scalar or a (G,) array with G >= 1, got {widths.shape}")
    num_gaps = widths.shape[0]
    landings = jnp.asarray(landings, jnp.float32)
    if landings.ndim == 0:
        landings = jnp.full((num_gaps - 1,), landings)
    if landings.shape != (num_gaps - 1,):
        raise ValueError(
            f"landings must be a scalar or a ({num_gaps - 1},) array (one per pair of consecutive "
            f"gaps), got shape {landings.shape}"
        )
    return _build_layout(widths, landings, cfg)


def in_gap(layout: GapLayout, x: jax.Array) -> jax.Array:
    """Whether x lies strictly inside one of the gaps (edges belong to the platforms).

    Args:
      layout: one course.
      x: (...) m world x.

    Returns:
      (...) bool.
    """
    x = jnp.asarray(x)[..., None]
    inside = (x > layout.gap_start) & (x < layout.gap_end)
    return jnp.any(inside, axis=-1)


def off_course(layout: GapLayout, x: jax.Array) -> jax.Array:
    """Whether x lies behind the run-up or beyond the final platform (no ground at z = 0).

    Args:
      layout: one course.
      x: (...) m world x.

    Returns:
      (...) bool.
    """
    x = jnp.asarray(x)
    return (x < layout.runup_start) | (x > layout.course_end)


def on_platform(layout: GapLayout, x: jax.Array) -> jax.Array:
    """Whether the ground at x is a platform top (z = 0), edges included.

    Args:
      layout: one course.
      x: (...) m world x.

    Returns:
      (...) bool.
    """
    return ~(in_gap(layout, x) | off_course(layout, x))


def terrain_height(layout: GapLayout, xy: jax.Array) -> jax.Array:
    """Ground height under world points (the course is infinite in y).

    Args:
      layout: one course.
      xy: (..., 2) m world x, y.

    Returns:
      (...) m: 0 on platforms (edges included), -gap_depth inside gaps and off the course.
    """
    x = jnp.asarray(xy)[..., 0]
    return jnp.where(on_platform(layout, x), 0.0, -layout.gap_depth)


def box_corners(center: jax.Array, rotation: jax.Array, half_sizes: jax.Array) -> jax.Array:
    """(8, 3) world corners (m) of a box: center (3,) m, rotation (3, 3) body-to-world, half_sizes (3,) m."""
    signs = jnp.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)])
    return center + (signs * half_sizes) @ rotation.T


def box_touches_course(layout: GapLayout, center: jax.Array, rotation: jax.Array,
                       half_sizes: jax.Array) -> jax.Array:
    """Whether a box (e.g. the trunk) touches or penetrates the course's platforms.

    The course is uniform in y, so this is exact up to its two tests: a box corner below the
    terrain under it (``terrain_height``), or a platform's top edge (x of a gap edge, the run-up
    start or the course end, z = 0, at the box centre's y) inside the box; the second catches an
    edge that pokes into a face between the corners. Platforms are boxes of depth
    ``layout.gap_depth``, so the only other way to intersect, a box passing through a platform's
    side far below its top, needs the box deeper than any fall limit.

    Args:
      layout: one course.
      center: (3,) m box centre (world).
      rotation: (3, 3) box-to-world rotation.
      half_sizes: (3,) m half-sizes along the box axes.

    Returns:
      () bool.
    """
    corners = box_corners(center, rotation, half_sizes)
    below = jnp.any(corners[:, 2] < terrain_height(layout, corners[:, :2]))
    edges_x = jnp.concatenate([layout.gap_start, layout.gap_end, layout.runup_start[None], layout.course_end[None]])
    edges = jnp.stack([edges_x, jnp.full_like(edges_x, center[1]), jnp.zeros_like(edges_x)], axis=-1)
    local = (edges - center) @ rotation  # world -> box frame
    inside = jnp.any(jnp.all(jnp.abs(local) < half_sizes, axis=-1))
    return below | inside


def gaps_crossed(layout: GapLayout, x: jax.Array) -> jax.Array:
    """Number of gaps whose far edge is at or behind x.

    Args:
      layout: one course.
      x: (...) m world x.

    Returns:
      (...) int32 in [0, G]. It is also the index of the next gap (G when none is left).
    """
    x = jnp.asarray(x)[..., None]
    return jnp.sum(layout.gap_end <= x, axis=-1).astype(jnp.int32)


def next_gap_features(
    layout: GapLayout, x: jax.Array, max_distance: float = 2.0
) -> Tuple[jax.Array, jax.Array, jax.Array]:
    """Explicit features of the next gap ahead of x.

    The next gap is the first one whose far edge lies strictly ahead of x. A gap that x is
    currently over therefore counts as the next gap: its near-edge distance is negative and is
    clipped to 0, while the landing distance stays positive. When every gap is crossed the
    distances read max_distance and the width 0.

    Args:
      layout: one course.
      x: (...) m world x (e.g. base x, or the (4,) feet x).
      max_distance: m, clip for both distances.

    Returns:
      edge_distance: (...) m, near edge - x, clipped to [0, max_distance].
      width: (...) m, width of that gap (0 if none is left).
      landing_distance: (...) m, far edge - x, clipped to [0, max_distance].
    """
    x = jnp.asarray(x, jnp.float32)
    index = gaps_crossed(layout, x)
    has_next = index < layout.num_gaps
    safe = jnp.minimum(index, layout.num_gaps - 1)
    start = layout.gap_start[safe]
    width = layout.gap_width[safe]
    edge_distance = jnp.where(has_next, jnp.clip(start - x, 0.0, max_distance), max_distance)
    landing_distance = jnp.where(
        has_next, jnp.clip(start + width - x, 0.0, max_distance), max_distance
    )
    return edge_distance, jnp.where(has_next, width, 0.0), landing_distance
