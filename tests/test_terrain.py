"""Tests of the gap terrain against hand-computed geometry."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from cpgrl_jax.terrain import (
    GapCourseConfig,
    HeightmapConfig,
    LidarConfig,
    PARK_DISTANCE,
    box_corners,
    box_pos_size,
    box_touches_course,
    fixed_layout,
    gaps_crossed,
    grid_points,
    in_gap,
    lidar_distances,
    next_gap_features,
    parked_boxes,
    platform_window,
    platforms,
    sample_heightmap,
    sample_layout,
    terrain_height,
)
from cpgrl_jax.terrain.gaps import AUTHORS_COURSE_UNIT, authors_course, grouped_random_course

CFG = GapCourseConfig()
DEPTH = 0.7
# Hand layout: run-up [-0.5, 1.0], gap (1.0, 1.25), landing [1.25, 1.4], gap (1.4, 1.75),
# final platform [1.75, 4.75]; the authors' public course (0.25 and 0.35 m gaps, 0.15 m landing).
TWO_GAPS = fixed_layout(jnp.array([0.25, 0.35]), 0.15, CFG)
# Three gaps: (1.0, 1.25), (1.4, 1.75), (2.25, 2.55); platforms [-0.5, 1], [1.25, 1.4],
# [1.75, 2.25], [2.55, 5.55].
THREE_GAPS = fixed_layout(jnp.array([0.25, 0.35, 0.30]), jnp.array([0.15, 0.50]), CFG)
ATOL = 1e-5


def _hand_height(x):
    """Reference height of TWO_GAPS written out by hand."""
    if x < -0.5 or x > 4.75 or 1.0 < x < 1.25 or 1.4 < x < 1.75:
        return -DEPTH
    return 0.0


# ----------------------------------------------------------------------------- layout and height


def test_fixed_layout_fields():
    np.testing.assert_allclose(TWO_GAPS.gap_start, [1.0, 1.4], atol=ATOL)
    np.testing.assert_allclose(TWO_GAPS.gap_end, [1.25, 1.75], atol=ATOL)
    np.testing.assert_allclose(TWO_GAPS.course_end, 4.75, atol=ATOL)
    np.testing.assert_allclose(THREE_GAPS.gap_start, [1.0, 1.4, 2.25], atol=ATOL)
    assert fixed_layout(0.3, 0.2, CFG).gap_start.shape == (CFG.num_gaps,)


@pytest.mark.parametrize(
    "x, expected",
    [
        (0.0, 0.0),  # robot start on the run-up
        (-0.5, 0.0),  # back edge of the run-up
        (-0.51, -DEPTH),  # behind the course
        (1.0, 0.0),  # near edge of gap 0 exactly
        (1.001, -DEPTH),
        (1.1, -DEPTH),
        (1.249, -DEPTH),
        (1.25, 0.0),  # far edge exactly
        (1.3, 0.0),  # landing
        (1.5, -DEPTH),  # inside gap 1
        (1.75, 0.0),
        (3.0, 0.0),  # final platform
        (4.75, 0.0),
        (5.0, -DEPTH),  # beyond the course
    ],
)
def test_terrain_height_points(x, expected):
    height = terrain_height(TWO_GAPS, jnp.array([x, 0.37]))
    assert height.shape == ()
    np.testing.assert_allclose(height, expected, atol=ATOL)
    assert bool(in_gap(TWO_GAPS, x)) == (1.0 < x < 1.25 or 1.4 < x < 1.75)


def test_terrain_height_batch_shape_and_values():
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1.0, 5.5, size=(6, 7))
    ys = rng.uniform(-3.0, 3.0, size=(6, 7))
    heights = jax.jit(terrain_height)(TWO_GAPS, jnp.stack([xs, ys], axis=-1))
    assert heights.shape == (6, 7)
    expected = np.vectorize(_hand_height)(xs)
    np.testing.assert_allclose(heights, expected, atol=ATOL)


def test_terrain_height_vmapped_over_layouts():
    # Second course: gaps (1.0, 1.3) and (1.8, 2.5), course end 5.5.
    other = fixed_layout(jnp.array([0.3, 0.7]), 0.5, CFG)
    layouts = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), TWO_GAPS, other)
    points = jnp.array([[1.27, 0.0], [2.4, 0.0]])
    heights = jax.vmap(terrain_height, in_axes=(0, None))(layouts, points)
    np.testing.assert_allclose(heights, [[0.0, 0.0], [-DEPTH, -DEPTH]], atol=ATOL)


# ----------------------------------------------------------------------------- features


@pytest.mark.parametrize(
    "x, edge, width, landing",
    [
        (0.0, 1.0, 0.25, 1.25),  # on the run-up
        (-1.5, 2.0, 0.25, 2.0),  # far behind: both distances clipped at 2 m
        (1.0, 0.0, 0.25, 0.25),  # on the near edge
        (1.1, 0.0, 0.25, 0.15),  # over gap 0: it is still the next gap
        (1.25, 0.15, 0.35, 0.5),  # far edge of gap 0: gap 0 is crossed
        (1.3, 0.1, 0.35, 0.45),  # on the landing
        (1.5, 0.0, 0.35, 0.25),  # over gap 1
        (1.75, 2.0, 0.0, 2.0),  # all gaps crossed
        (3.0, 2.0, 0.0, 2.0),
    ],
)
def test_next_gap_features_hand_values(x, edge, width, landing):
    got = next_gap_features(TWO_GAPS, jnp.asarray(x))
    np.testing.assert_allclose(got, (edge, width, landing), atol=ATOL)


def test_next_gap_features_feet_batch():
    feet_x = jnp.array([1.2, 1.05, 0.9, 0.8])
    edge, width, landing = jax.jit(next_gap_features)(TWO_GAPS, feet_x)
    assert edge.shape == width.shape == landing.shape == (4,)
    np.testing.assert_allclose(edge, [0.0, 0.0, 0.1, 0.2], atol=ATOL)
    np.testing.assert_allclose(width, [0.25] * 4, atol=ATOL)
    np.testing.assert_allclose(landing, [0.05, 0.2, 0.35, 0.45], atol=ATOL)


def test_gaps_crossed():
    xs = jnp.array([-1.0, 0.0, 1.1, 1.25, 1.3, 1.5, 1.75, 10.0])
    np.testing.assert_array_equal(gaps_crossed(TWO_GAPS, xs), [0, 0, 0, 1, 1, 1, 2, 2])
    assert gaps_crossed(TWO_GAPS, xs).dtype == jnp.int32


# ----------------------------------------------------------------------------- sampling


def test_sample_layout_vmap_over_keys():
    keys = jax.random.split(jax.random.PRNGKey(0), 16)
    layouts = jax.jit(jax.vmap(lambda k: sample_layout(k, CFG)))(keys)
    widths = np.asarray(layouts.gap_width)
    assert widths.shape == (16, CFG.num_gaps)
    assert np.all((widths >= 0.10) & (widths <= 0.35))
    assert len({tuple(np.round(w, 6)) for w in widths}) == 16
    landings = np.asarray(layouts.gap_start[:, 1:] - layouts.gap_end[:, :-1])
    assert np.all((landings >= 0.15 - ATOL) & (landings <= 1.0 + ATOL))
    np.testing.assert_allclose(layouts.gap_start[:, 0], 1.0, atol=ATOL)
    np.testing.assert_allclose(layouts.course_end, layouts.gap_end[:, -1] + 3.0, atol=ATOL)
    np.testing.assert_allclose(layouts.gap_depth, DEPTH)


def test_sample_layout_traced_width_range():
    traces = []

    @jax.jit
    def sample(key, width_range):
        traces.append(1)
        return sample_layout(key, CFG, width_range)

    key = jax.random.PRNGKey(1)
    fixed = sample(key, jnp.array([0.3, 0.3]))
    np.testing.assert_allclose(fixed.gap_width, 0.3, atol=ATOL)
    wide = sample(key, jnp.array([0.35, 0.40]))
    assert np.all((np.asarray(wide.gap_width) >= 0.35) & (np.asarray(wide.gap_width) <= 0.40))
    assert len(traces) == 1  # a curriculum step does not recompile
    per_env = jax.vmap(sample_layout, in_axes=(0, None, 0))(
        jax.random.split(key, 2), CFG, jnp.array([[0.1, 0.1], [0.2, 0.2]])
    )
    np.testing.assert_allclose(per_env.gap_width[:, 0], [0.1, 0.2], atol=ATOL)


def test_grouped_random_course_groups_and_ranges():
    cfg = grouped_random_course()
    np.testing.assert_array_equal(np.flatnonzero(cfg.long_landings()), [2, 5, 8])  # after gaps 3, 6 and 9
    assert not GapCourseConfig().long_landings().any()
    layouts = jax.jit(jax.vmap(lambda k: sample_layout(k, cfg)))(jax.random.split(jax.random.PRNGKey(3), 64))
    widths = np.asarray(layouts.gap_width)
    landings = np.asarray(layouts.gap_start[:, 1:] - layouts.gap_end[:, :-1])
    assert np.all((widths >= 0.20) & (widths <= 0.40))
    long, short = landings[:, [2, 5, 8]], np.delete(landings, [2, 5, 8], axis=1)
    assert np.all((long >= 2.0 - ATOL) & (long <= 4.0 + ATOL))
    assert np.all((short >= 0.10 - ATOL) & (short <= 1.0 + ATOL))
    assert long.std() > 0.3 and short.std() > 0.15  # drawn, not fixed
    np.testing.assert_allclose(layouts.gap_start[:, 0], 2.7872, atol=ATOL)  # the authors' run-up
    with pytest.raises(ValueError, match="group_size"):
        GapCourseConfig(group_size=0)
    with pytest.raises(ValueError, match="no groups"):
        dataclasses.replace(authors_course(), group_size=3)
    with pytest.raises(ValueError, match="group_spacing_range"):
        GapCourseConfig(group_size=3, group_spacing_range=(4.0, 2.0))


def test_fixed_course_share_mixes_a_fixed_course_into_random_ones():
    random = grouped_random_course()
    mixed = dataclasses.replace(random, fixed_course=AUTHORS_COURSE_UNIT, fixed_course_share=0.25)
    keys = jax.random.split(jax.random.PRNGKey(5), 400)
    layouts = jax.jit(jax.vmap(lambda k: sample_layout(k, mixed)))(keys)
    authors = sample_layout(keys[0], dataclasses.replace(authors_course(num_gaps=12), final_platform_length=3.0))
    starts, widths = np.asarray(layouts.gap_start), np.asarray(layouts.gap_width)
    is_fixed = np.all(np.abs(starts - np.asarray(authors.gap_start)) < ATOL, axis=1)
    assert 0.25 - 3 * math.sqrt(0.25 * 0.75 / 400) < is_fixed.mean() < 0.25 + 3 * math.sqrt(0.25 * 0.75 / 400)
    np.testing.assert_allclose(widths[is_fixed], np.broadcast_to(authors.gap_width, widths[is_fixed].shape),
                               atol=ATOL)  # the fixed draws are the authors' 12 gaps, exactly
    others = np.asarray(layouts.gap_start[~is_fixed, 1:] - layouts.gap_end[~is_fixed, :-1])
    assert np.all((others[:, [2, 5, 8]] >= 2.0 - ATOL) & (others[:, [2, 5, 8]] <= 4.0 + ATOL))  # random, grouped
    assert widths[~is_fixed].std() > 0.04
    # a config without one draws as before (the extra key is split only where there is a fixed course)
    key_w, key_l = jax.random.split(keys[1])
    plain = sample_layout(keys[1], random)
    np.testing.assert_allclose(plain.gap_width, 0.20 + 0.20 * jax.random.uniform(key_w, (12,)), atol=ATOL)
    assert mixed.repeat_unit is None  # evaluations treat it as random courses
    for bad, match in ((dict(fixed_course=AUTHORS_COURSE_UNIT), "go together"),
                       (dict(fixed_course_share=0.5), "go together"),
                       (dict(fixed_course=AUTHORS_COURSE_UNIT, fixed_course_share=1.0), r"\[0, 1\)"),
                       (dict(fixed_course=((0.3, -1.0),), fixed_course_share=0.5), "fixed_course must hold")):
        with pytest.raises(ValueError, match=match):
            dataclasses.replace(random, **bad)
    with pytest.raises(ValueError, match="fixed already"):
        dataclasses.replace(authors_course(), fixed_course=AUTHORS_COURSE_UNIT, fixed_course_share=0.5)


# ----------------------------------------------------------------------------- height map


def test_grid_points_shapes_and_corners():
    default, centered = HeightmapConfig(), HeightmapConfig.centered()
    points = grid_points(default)
    assert points.shape == (60, 2) and grid_points(centered).shape == (187, 2)
    np.testing.assert_allclose(points[0], [0.13, -0.23], atol=ATOL)
    np.testing.assert_allclose(points[1], [0.13, -0.115], atol=ATOL)  # x-major ordering
    np.testing.assert_allclose(points[-1], [0.67, 0.23], atol=ATOL)
    np.testing.assert_allclose(grid_points(centered)[93], [0.0, 0.0], atol=ATOL)  # base centre
    base = jnp.array([0.0, 0.0, 0.3])
    assert sample_heightmap(TWO_GAPS, base, 0.0, centered).shape == (187,)


# Grid rows ix = 0..11 sit at 0.13 + 0.54 ix / 11 m ahead of the base.
P, G = -0.3, -1.0  # platform (-base_z) and gap (-depth - base_z) readings at base_z = 0.3


def test_heightmap_before_gap():
    # Base 0.2 m before gap 0: rows at world x = 0.93 + 0.0491 ix; (1.0, 1.25) holds rows 2-6,
    # the landing rows 7-9, gap 1 rows 10-11.
    heights = sample_heightmap(TWO_GAPS, jnp.array([0.8, 0.0, 0.3]), 0.0, HeightmapConfig())
    expected_rows = [P, P, G, G, G, G, G, P, P, P, G, G]
    np.testing.assert_allclose(heights.reshape(12, 5), np.repeat(expected_rows, 5).reshape(12, 5))


def test_heightmap_yaw_rotation():
    cfg = HeightmapConfig()
    # Facing backwards from the run-up: the grid lies on [0.13, 0.67], all platform.
    back = sample_heightmap(TWO_GAPS, jnp.array([0.8, 0.0, 0.3]), jnp.pi, cfg)
    np.testing.assert_allclose(back, P, atol=ATOL)
    # On the final platform at x = 2.0: ahead is flat, behind (yaw = pi) rows 3-9 see gap 1.
    ahead = sample_heightmap(TWO_GAPS, jnp.array([2.0, 0.0, 0.3]), 0.0, cfg)
    np.testing.assert_allclose(ahead, P, atol=ATOL)
    behind = sample_heightmap(TWO_GAPS, jnp.array([2.0, 0.0, 0.3]), jnp.pi, cfg)
    expected_rows = [P, P, P, G, G, G, G, G, G, G, P, P]
    np.testing.assert_allclose(behind.reshape(12, 5), np.repeat(expected_rows, 5).reshape(12, 5))
    # Facing +y (yaw = pi/2): world x = 0.8 - y, so only the column y = -0.23 (x = 1.03) is a gap.
    left = sample_heightmap(TWO_GAPS, jnp.array([0.8, 0.0, 0.3]), jnp.pi / 2, cfg)
    np.testing.assert_allclose(left.reshape(12, 5), np.tile([G, P, P, P, P], (12, 1)), atol=ATOL)


def test_heightmap_clip_and_vmap():
    cfg = dataclasses.replace(HeightmapConfig(), clip_range=(-1.2, 1.0))
    high = sample_heightmap(TWO_GAPS, jnp.array([0.8, 0.0, 1.0]), 0.0, cfg)
    expected = [-1.0, -1.0] + [-1.2] * 5 + [-1.0] * 3 + [-1.2] * 2  # platform -1, gap -1.7 clipped
    np.testing.assert_allclose(high.reshape(12, 5)[:, 0], expected)
    bases = jnp.array([[0.8, 0.0, 0.3], [2.0, 1.0, 0.3]])
    batch = jax.jit(jax.vmap(sample_heightmap, in_axes=(None, 0, 0, None)), static_argnums=3)(
        TWO_GAPS, bases, jnp.array([0.0, 0.0]), HeightmapConfig()
    )
    assert batch.shape == (2, 60)
    np.testing.assert_allclose(batch[1], P, atol=ATOL)


# ----------------------------------------------------------------------------- lidar


def _one_ray(pitch_deg):
    return LidarConfig(num_rays=1, origin_offset=(0.0, 0.0, 0.0), pitch_range_deg=(pitch_deg,) * 2)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_lidar_flat_ground_45_degrees(yaw):
    h = 0.3
    dist = lidar_distances(TWO_GAPS, jnp.array([0.0, 0.0, h]), yaw, _one_ray(45.0))
    np.testing.assert_allclose(dist, [h * math.sqrt(2.0)], atol=ATOL)


def test_lidar_hits_far_wall_of_gap():
    # From x = 0.9, z = 0.3 at 45 deg, z = 0 is reached at x = 1.2, inside gap (1.0, 1.25); the far
    # wall x = 1.25 is met at z = -0.05, after 0.35 m of horizontal travel.
    dist = lidar_distances(TWO_GAPS, jnp.array([0.9, 0.0, 0.3]), 0.0, _one_ray(45.0))
    np.testing.assert_allclose(dist, [0.35 * math.sqrt(2.0)], atol=ATOL)


def test_lidar_hits_gap_bottom():
    # From above the near edge (x = 1.0, z = 0.3) at 80 deg: z = -0.7 is reached at
    # x = 1.0 + 1.0 / tan(80 deg) = 1.176 < 1.25, so the ray ends on the gap bottom.
    dist = lidar_distances(TWO_GAPS, jnp.array([1.0, 0.0, 0.3]), 0.0, _one_ray(80.0))
    np.testing.assert_allclose(dist, [1.0 / math.sin(math.radians(80.0))], atol=ATOL)


def test_lidar_backwards_hits_near_wall_and_off_course_floor():
    # Facing -x from the landing (x = 1.35): z = 0 at x = 1.05 is in gap 0; near wall x = 1.0.
    wall = lidar_distances(TWO_GAPS, jnp.array([1.35, 0.0, 0.3]), jnp.pi, _one_ray(45.0))
    np.testing.assert_allclose(wall, [0.35 * math.sqrt(2.0)], atol=ATOL)
    # Facing -x from x = -0.3: passes over the run-up end (z = 0.1 at x = -0.5), floor at x = -1.3.
    floor = lidar_distances(TWO_GAPS, jnp.array([-0.3, 0.0, 0.3]), jnp.pi, _one_ray(45.0))
    np.testing.assert_allclose(floor, [math.sqrt(2.0)], atol=ATOL)


def test_lidar_max_range_and_default_fan():
    far = lidar_distances(TWO_GAPS, jnp.array([0.0, 0.0, 1.0]), 0.0, _one_ray(10.0))
    np.testing.assert_allclose(far, [2.0])  # 1 / sin(10 deg) = 5.76 m, clipped
    flat = lidar_distances(TWO_GAPS, jnp.array([0.0, 0.0, 1.0]), 0.0, _one_ray(0.0))
    np.testing.assert_allclose(flat, [2.0])  # horizontal ray never hits
    cfg = LidarConfig()
    bases = jnp.array([[2.0, 0.0, 0.3], [0.9, 0.0, 0.3]])
    dist = jax.jit(jax.vmap(lidar_distances, in_axes=(None, 0, None, None)), static_argnums=3)(
        TWO_GAPS, bases, 0.0, cfg
    )
    assert dist.shape == (2, 11)
    pitches = np.deg2rad(np.linspace(10.0, 80.0, 11))
    # From x = 2.25 (head of the first base) every ray lands on the final platform [1.75, 4.75].
    np.testing.assert_allclose(dist[0], np.minimum(0.3 / np.sin(pitches), 2.0), atol=ATOL)
    assert np.all(np.asarray(dist) > 0.0) and np.all(np.asarray(dist) <= 2.0)


# ----------------------------------------------------------------------------- MJX boxes


@pytest.mark.parametrize(
    "x, expected_centers, expected_halves",
    [
        (1.3, [0.25, 1.325, 2.0], [0.75, 0.075, 0.25]),  # on landing 1
        (1.6, [0.25, 1.325, 2.0], [0.75, 0.075, 0.25]),  # over gap 1
        (2.4, [1.325, 2.0, 4.05], [0.075, 0.25, 1.5]),  # over gap 2
        (0.0, [0.25, 1.325, 2.0], [0.75, 0.075, 0.25]),  # start
        (8.0, [1.325, 2.0, 4.05], [0.075, 0.25, 1.5]),  # beyond the course
    ],
)
def test_platform_window(x, expected_centers, expected_halves):
    centers, halves = jax.jit(platform_window, static_argnums=2)(THREE_GAPS, jnp.asarray(x), 3)
    np.testing.assert_allclose(centers, expected_centers, atol=ATOL)
    np.testing.assert_allclose(halves, expected_halves, atol=ATOL)


def test_platform_window_under_robot_and_parking():
    centers, halves = platform_window(THREE_GAPS, jnp.asarray(1.3), 1)
    np.testing.assert_allclose((centers, halves), ([1.325], [0.075]), atol=ATOL)
    starts, ends = platforms(THREE_GAPS)
    np.testing.assert_allclose(starts, [-0.5, 1.25, 1.75, 2.55], atol=ATOL)
    np.testing.assert_allclose(ends, [1.0, 1.4, 2.25, 5.55], atol=ATOL)
    centers, halves = platform_window(THREE_GAPS, jnp.asarray(1.3), 6)
    assert centers.shape == halves.shape == (6,)
    np.testing.assert_allclose(centers[:4], [0.25, 1.325, 2.0, 4.05], atol=ATOL)
    assert np.all(np.asarray(centers[4:]) >= 5.55 + PARK_DISTANCE - ATOL)
    assert len(set(np.round(np.asarray(centers), 4))) == 6  # no coincident boxes


def test_window_boxes_collide_in_mjx_like_the_terrain():
    # A 5 cm ball whose centre is 4 cm above z = 0 touches a window box only over a platform.
    k = 3
    ball = '<body name="ball"><freejoint/><geom type="sphere" size="0.05"/></body>'
    pos, size = parked_boxes(k, depth=DEPTH, half_width=5.0)
    boxes = "".join(f'<geom name="platform_{i}" type="box" pos="{" ".join(map(str, p))}" size="{" ".join(map(str, s))}"/>'
                    for i, (p, s) in enumerate(zip(pos, size)))
    xml = f"<mujoco><worldbody>{boxes}{ball}</worldbody></mujoco>"
    model = mujoco.MjModel.from_xml_string(xml)
    box_ids = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"platform_{i}") for i in range(k)]
    )
    mjx_model = mjx.put_model(model)

    def min_box_distance(x):
        centers, halves = platform_window(THREE_GAPS, x, k)
        pos, size = box_pos_size(centers, halves, depth=THREE_GAPS.gap_depth)
        m = mjx_model.replace(
            geom_pos=mjx_model.geom_pos.at[box_ids].set(pos),
            geom_size=mjx_model.geom_size.at[box_ids].set(size),
        )
        d = mjx.make_data(m)
        d = mjx.collision(m, mjx.kinematics(m, d.replace(qpos=d.qpos.at[0].set(x).at[2].set(0.04))))
        contact = d._impl.contact
        is_box = jnp.isin(contact.geom, box_ids).any(axis=-1)
        return jnp.min(jnp.where(is_box, contact.dist, jnp.inf)), pos[:, 2] + size[:, 2]

    xs = jnp.array([1.3, 1.1, 0.5, 1.6, 2.0, 2.4])
    dist, tops = jax.jit(jax.vmap(min_box_distance))(xs)
    np.testing.assert_allclose(tops, 0.0, atol=ATOL)  # box tops at z = 0
    touching = np.asarray(dist) < 0.0
    on_ground = np.asarray(terrain_height(THREE_GAPS, jnp.stack([xs, 0 * xs], -1))) == 0.0
    np.testing.assert_array_equal(touching, on_ground)
    np.testing.assert_allclose(np.asarray(dist)[touching], -0.01, atol=1e-4)


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "cls, kwargs, field",
    [
        (GapCourseConfig, dict(num_gaps=0), "num_gaps"),
        (GapCourseConfig, dict(num_gaps=2.0), "num_gaps"),
        (GapCourseConfig, dict(gap_width_range=(0.3, 0.1)), "gap_width_range"),
        (GapCourseConfig, dict(gap_width_range=(-0.1, 0.1)), "gap_width_range"),
        (GapCourseConfig, dict(landing_length_range=(0.0, 1.0)), "landing_length_range"),
        (GapCourseConfig, dict(landing_length_range=(0.2,)), "landing_length_range"),
        (GapCourseConfig, dict(start_platform_length=0.0), "start_platform_length"),
        (GapCourseConfig, dict(final_platform_length=-1.0), "final_platform_length"),
        (GapCourseConfig, dict(gap_depth=float("nan")), "gap_depth"),
        (GapCourseConfig, dict(runup_start=float("inf")), "runup_start"),
        (HeightmapConfig, dict(num_x=0), "num_x"),
        (HeightmapConfig, dict(num_y=-1), "num_y"),
        (HeightmapConfig, dict(x_range=(0.6, 0.1)), "x_range"),
        (HeightmapConfig, dict(clip_range=(1.0, 1.0)), "clip_range"),
        (LidarConfig, dict(num_rays=0), "num_rays"),
        (LidarConfig, dict(origin_offset=(0.25, 0.0)), "origin_offset"),
        (LidarConfig, dict(pitch_range_deg=(-10.0, 80.0)), "pitch_range_deg"),
        (LidarConfig, dict(pitch_range_deg=(10.0, 100.0)), "pitch_range_deg"),
        (LidarConfig, dict(max_range=0.0), "max_range"),
    ],
)
def test_invalid_configs_raise(cls, kwargs, field):
    with pytest.raises(ValueError, match=field):
        cls(**kwargs)


def test_invalid_calls_raise():
    with pytest.raises(ValueError, match="landings"):
        fixed_layout(jnp.array([0.2, 0.3]), jnp.array([0.1, 0.1]), CFG)
    with pytest.raises(ValueError, match="k must"):
        platform_window(TWO_GAPS, jnp.asarray(0.0), 0)
    with pytest.raises(ValueError, match="k must"):
        parked_boxes(0, depth=DEPTH, half_width=5.0)
    with pytest.raises(ValueError, match="depth and half_width"):
        parked_boxes(2, depth=0.0, half_width=5.0)


def test_configs_are_frozen_hashable_tuples():
    cfg = GapCourseConfig(gap_width_range=[0.1, 0.2])
    assert cfg.gap_width_range == (0.1, 0.2)
    assert hash(cfg) == hash(GapCourseConfig(gap_width_range=(0.1, 0.2)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.num_gaps = 3
    with pytest.raises(TypeError):
        GapCourseConfig(8)  # keyword-only
    assert hash(HeightmapConfig.centered()) and hash(LidarConfig())


# ----------------------------------------------------------------------------- trunk box vs the course


def _rot_y(pitch):
    c, s = np.cos(pitch), np.sin(pitch)
    return jnp.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], jnp.float32)


def test_box_corners_by_hand():
    half = jnp.array([0.2, 0.1, 0.05])
    corners = np.asarray(box_corners(jnp.array([1.0, 2.0, 3.0]), jnp.eye(3), half))
    assert corners.shape == (8, 3)
    np.testing.assert_allclose(corners.min(axis=0), [0.8, 1.9, 2.95], atol=1e-6)
    np.testing.assert_allclose(corners.max(axis=0), [1.2, 2.1, 3.05], atol=1e-6)
    yaw90 = jnp.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # box x axis -> world y
    turned = np.asarray(box_corners(jnp.zeros(3), yaw90, half))
    np.testing.assert_allclose(turned.max(axis=0), [0.1, 0.2, 0.05], atol=1e-6)
    pitched = np.asarray(box_corners(jnp.zeros(3), _rot_y(0.5), half))  # lowest corner by hand
    assert pitched[:, 2].min() == pytest.approx(-(0.2 * np.sin(0.5) + 0.05 * np.cos(0.5)), abs=1e-6)


def test_box_touches_course_by_hand():
    """TWO_GAPS: gaps (1.0, 1.25) and (1.4, 1.75), platform tops at z = 0."""
    half = jnp.array([0.2, 0.1, 0.05])  # 0.4 m long, 0.1 m high

    def touches(x, z, pitch=0.0, half=half):
        return bool(box_touches_course(TWO_GAPS, jnp.array([x, 0.0, z]), _rot_y(pitch), half))

    assert not touches(0.5, 0.06)  # 1 cm above the run-up
    assert touches(0.5, 0.04)  # bottom 1 cm into it
    assert not touches(0.5, 0.30, 0.6)  # pitched, high above the run-up
    assert touches(1.125, -0.02)  # low over gap 0 (0.25 m), longer than it: both ends in the platforms
    assert not touches(1.575, -0.1, half=jnp.array([0.1, 0.1, 0.05]))  # a 0.2 m box fits inside gap 1 (0.35 m)
    # Nose-down across gap 0's near edge: the corners over the run-up are above its top, the others
    # over the gap, but the edge (x = 1.0, z = 0) pokes into the bottom face: the edge test's case.
    center, rotation = jnp.array([1.04, 0.0, -0.02]), _rot_y(0.6)
    corners = np.asarray(box_corners(center, rotation, half))
    over_runup = corners[:, 0] <= 1.0
    assert np.all(corners[over_runup, 2] >= 0.0) and np.all(corners[~over_runup, 0] < 1.25)
    assert bool(box_touches_course(TWO_GAPS, center, rotation, half))
    # Batched over envs (vmap), as the env uses it.
    centers = jnp.array([[0.5, 0.0, 0.06], [0.5, 0.0, 0.04]])
    out = jax.vmap(lambda c: box_touches_course(TWO_GAPS, c, jnp.eye(3), half))(centers)
    np.testing.assert_array_equal(np.asarray(out), [False, True])
