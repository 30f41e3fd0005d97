"""Gap-course terrain: geometry, exteroception (height map, rays, gap features) and MJX boxes."""

from cpgrl_jax.terrain.gaps import (
    GapCourseConfig,
    GapLayout,
    box_corners,
    box_touches_course,
    fixed_layout,
    gaps_crossed,
    in_gap,
    next_gap_features,
    off_course,
    on_platform,
    sample_layout,
    terrain_height,
)
from cpgrl_jax.terrain.heightmap import (
    HeightmapConfig,
    LidarConfig,
    grid_points,
    lidar_distances,
    ray_pitches,
    sample_heightmap,
)
from cpgrl_jax.terrain.mjcf_boxes import (
    PARK_DISTANCE,
    box_pos_size,
    platform_window,
    parked_boxes,
    platforms,
)

__all__ = [
    "GapCourseConfig",
    "GapLayout",
    "HeightmapConfig",
    "LidarConfig",
    "PARK_DISTANCE",
    "box_corners",
    "box_pos_size",
    "box_touches_course",
    "fixed_layout",
    "gaps_crossed",
    "grid_points",
    "in_gap",
    "lidar_distances",
    "next_gap_features",
    "off_course",
    "on_platform",
    "parked_boxes",
    "platform_window",
    "platforms",
    "ray_pitches",
    "sample_heightmap",
    "sample_layout",
    "terrain_height",
]
