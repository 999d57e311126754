"""The compiled kernels (model/_jit.py) against their Python twins.

Each kernel does its twin's floating-point operations in the same order,
so the results are compared bit for bit (``np.array_equal``), on random
data and on the closed loop's own inputs.
"""

import math

import cv2
import numpy as np
import pytest
from conftest import random_polygon
from pydrake.math import RigidTransform, RollPitchYaw

from diagrams.scenarios import CoastlineTrackingScenario
from model.clipping import (
    clip_polygon_to_box,
    clip_polygon_to_half_space,
    fast_clip_polygon_to_box,
    fast_clip_polygon_to_half_space,
)
from model.fast_polygon import numpy_sum
from vision.contours import CoastlineConfig, contour_at
from vision.outline import (
    Outline,
    approximated_points,
    contour_outline,
    largest_contour,
)
from vision.projection import _boundary_box, _inset_polygon, project_ground_polygon
from vision.rendering import _ROTATION_BC
from vision.resampling import nearest_outline_point
from vision.sample_frames import noisy_renderer, target_frames
from vision.segmentation import (
    SegmentationConfig,
    _compiled_pixels,
    _opencv_scored_mask,
    segment_region,
)


def _assert_same_bits(fast, slow):
    assert fast.shape == slow.shape
    assert fast.dtype == np.float64
    assert np.array_equal(fast, slow)


def _wavy_polygon(rng, M):
    """A non-convex closed polygon of M vertices that crosses a box's sides
    many times (a star with random radii, widely spread)."""
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, M))
    radii = rng.uniform(0.1, 2.0, M)
    return np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)


def test_the_box_clip_is_its_twins_to_the_bit(rng):
    lower, upper = np.array([-0.5, -0.4]), np.array([0.6, 0.3])
    polygons = [random_polygon(rng, N, scale=s) for N in (3, 8, 40) for s in (0.2, 1)]
    polygons += [_wavy_polygon(rng, M) for M in (5, 60, 600) for _ in range(5)]
    polygons += [
        np.zeros((0, 2)),  # empty
        np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]]),  # inside
        np.array([[2.0, 2.0], [3.0, 2.0], [2.0, 3.0]]),  # outside
        np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]),  # a corner cut off
        np.array([[-0.5, -0.4], [0.6, -0.4], [0.6, 0.3]]),  # on the sides
    ]
    cut = 0
    for points in polygons:
        fast = fast_clip_polygon_to_box(points, lower, upper)
        slow = clip_polygon_to_box(points, lower, upper)
        _assert_same_bits(fast, slow)
        cut += fast.shape != points.shape
    assert cut >= 15  # most polygons were cut, some were not


@pytest.mark.parametrize("D", [2, 3])
def test_the_half_space_clip_is_its_twins_to_the_bit(rng, D):
    for M in (3, 10, 200):
        for _ in range(10):
            points = rng.normal(0.0, 1.0, (M, D))
            distance = points @ rng.normal(0.0, 1.0, D) + rng.normal(0.0, 0.5)
            fast = fast_clip_polygon_to_half_space(points, distance)
            _assert_same_bits(fast, clip_polygon_to_half_space(points, distance))
    inside = np.ones((4, D))
    assert fast_clip_polygon_to_half_space(inside, np.ones(4)) is inside
    empty = fast_clip_polygon_to_half_space(inside, -np.ones(4))
    assert empty.shape == (0, D)


def _checked_projection(intrinsics, X_WC, p_WP, near, margin):
    """project_ground_polygon with the checked numpy clips."""
    p_CP = X_WC.inverse().multiply(np.asarray(p_WP, dtype=float).T).T
    p_CP = clip_polygon_to_half_space(p_CP, p_CP[:, 2] - near)
    if p_CP.shape[0] == 0:
        return np.zeros((0, 2))
    uv = intrinsics.normalized_to_pixel(p_CP[:, :2] / p_CP[:, 2:3])
    lower = (-margin, -margin)
    upper = (intrinsics.width + margin, intrinsics.height + margin)
    return clip_polygon_to_box(uv, lower, upper)


def test_the_cameras_projection_of_the_coast_is_the_checked_clips(rng):
    scenario = CoastlineTrackingScenario()
    intrinsics = scenario.camera.intrinsics
    visible = 0
    for k in range(60):
        t = 0.5 * k
        p_WP = contour_at(scenario.coastline, t)[0]
        rpy = RollPitchYaw(*rng.normal(0.0, [0.2, 0.2, 1.5]))
        # From high over the coast to low over its edge; some frames with
        # vertices behind the near plane (a steep tilt at 0.3 m).
        height = 0.3 if k % 10 == 0 else rng.uniform(3.0, 30.0)
        if k % 10 == 0:
            rpy = RollPitchYaw(1.4, 0.0, 0.0)
        X_WB = RigidTransform(rpy, [rng.uniform(-80.0, 80.0), rng.normal(0, 8), height])
        X_WC = RigidTransform(
            X_WB.rotation().multiply(_ROTATION_BC), X_WB.translation()
        )
        fast = project_ground_polygon(intrinsics, X_WC, p_WP, 0.05, margin=4.0)
        slow = _checked_projection(intrinsics, X_WC, p_WP, 0.05, 4.0)
        _assert_same_bits(fast, slow)
        visible += fast.shape[0] >= 3
    assert visible >= 30


def _opencv_segmentation(image, segmentation, box=None):
    """segment_region by OpenCV alone: the crop, INTER_AREA, the saturated
    score, the threshold and the opening."""
    d = segmentation.downsample
    if box is not None:
        x0, y0, x1, y1 = box
        image = image[d * y0 : d * y1, d * x0 : d * x1]
    mask = _opencv_scored_mask(image, segmentation)
    if segmentation.opening_size > 1:
        kernel = np.ones((segmentation.opening_size,) * 2, np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    return mask


def _blotchy_image(rng, height=480, width=720):
    """An RGBA image whose blue-minus-red score crosses every threshold:
    smooth random blobs plus per-pixel noise."""
    coarse = rng.integers(0, 256, (height // 16 + 1, width // 16 + 1, 4), np.uint8)
    image = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_LINEAR)
    noise = rng.integers(-20, 21, image.shape)
    return np.clip(image.astype(int) + noise, 0, 255).astype(np.uint8)


def test_the_compiled_segmentation_is_opencvs_to_the_bit(rng):
    channel_pairs = [(2, 0), (0, 2), (0, 1), (1, 0), (1, 2), (2, 1)]
    masks = 0
    for k in range(24):
        image = _blotchy_image(rng)
        plus, minus = channel_pairs[k % len(channel_pairs)]
        segmentation = SegmentationConfig(
            channel_plus=plus,
            channel_minus=minus,
            threshold=int(rng.integers(0, 120)),
            opening_size=int(rng.choice([1, 3, 5])),
        )
        assert _compiled_pixels(image, segmentation) is not None
        whole = segment_region(image, segmentation)
        assert np.array_equal(whole, _opencv_segmentation(image, segmentation))
        x0, y0 = int(rng.integers(0, 300)), int(rng.integers(0, 200))
        box = (x0, y0, int(rng.integers(x0 + 1, 361)), int(rng.integers(y0 + 1, 241)))
        part = segment_region(image, segmentation, box)
        assert np.array_equal(part, _opencv_segmentation(image, segmentation, box))
        masks += 0 < np.count_nonzero(whole) < whole.size
    assert masks >= 20  # the masks are mixed, not all one value


def test_the_segmentation_falls_back_to_opencv_where_the_pass_does_not_apply(rng):
    image = _blotchy_image(rng, 121, 160)  # odd height
    rgb = np.ascontiguousarray(_blotchy_image(rng)[..., :3])
    strided = _blotchy_image(rng, 480, 1440)[:, ::2]
    for frame, downsample in ((image, 2), (rgb, 2), (strided, 2), (image, 3)):
        segmentation = SegmentationConfig(downsample=downsample)
        assert _compiled_pixels(frame, segmentation) is None
        mask = segment_region(frame, segmentation)
        assert np.array_equal(mask, _opencv_segmentation(frame, segmentation))


def test_the_compiled_segmentation_of_rendered_frames_is_opencvs():
    segmentation = SegmentationConfig()
    frames = [frame for frame, _ in target_frames(6)]
    frames += [image for image, _, _ in _coast_images(6)]
    for frame in frames:
        mask = segment_region(frame, segmentation)
        assert np.array_equal(mask, _opencv_segmentation(frame, segmentation))
        assert 0 < np.count_nonzero(mask) < mask.size


def _coast_images(count):
    """Rendered coastline frames from a drifting, rolling drone."""
    config = CoastlineConfig(seed=1)
    renderer = noisy_renderer()
    for k in range(count):
        t = k / 5.0
        X_WB = RigidTransform(RollPitchYaw(0.05 * t, 0.02, 0.3 * t), [t, 0.0, 15.0])
        yield renderer.render(X_WB, contour_at(config, t)[0], t), 0.0, 0.0


def _numpy_miter_outline(points, downsample):
    """contour_outline's miter offset in its numpy form."""
    points = points.copy()
    edge = np.concatenate([points[1:], points[:1]]) - points
    length = np.maximum(np.hypot(edge[:, 0], edge[:, 1]), 1e-12)
    normal = edge[:, ::-1] / length[:, None]
    normal[:, 1] = -normal[:, 1]
    nx, ny = normal[:, 0], normal[:, 1]
    delta = 0.5 * np.maximum(np.abs(nx), np.abs(ny))
    normal_in = np.concatenate([normal[-1:], normal[:-1]])
    delta_vertex = 0.5 * (delta + np.concatenate([delta[-1:], delta[:-1]]))
    denominator = np.maximum(1.0 + (nx * normal_in[:, 0] + ny * normal_in[:, 1]), 0.5)
    points += (delta_vertex / denominator)[:, None] * (normal + normal_in)
    return points * downsample


def test_the_outlines_miter_offset_is_the_numpy_forms_to_the_bit(rng):
    contours = []
    for frame in [f for f, _ in target_frames(4)] + [i for i, _, _ in _coast_images(4)]:
        contours.append(largest_contour(segment_region(frame, SegmentationConfig())))
    for _ in range(40):  # random staircases and spikes, repeated points too
        steps = rng.integers(-3, 4, (int(rng.integers(3, 200)), 2))
        contours.append(np.cumsum(steps, axis=0).astype(np.int32)[:, None, :])
    outlined = 0
    for contour in contours:
        for approximation in (0.0, 1.0):
            points = approximated_points(contour, approximation)
            result = contour_outline(contour, (240, 360), 2, approximation)
            if points is None:
                assert result is None
                continue
            outline, _ = result
            assert np.array_equal(outline, _numpy_miter_outline(points, 2))
            outlined += 1
    assert outlined >= 60


def test_the_motion_map_kernel_is_the_generic_maps_on_window_polygons(rng):
    """The compiled motion map on the window polygons of rendered frames
    (tests/test_extractor_exact_paths.py checks random kinds and tangents)."""
    from model.clipped_region import vertex_motion_map
    from model.fast_motion_map import fast_vertex_motion_map
    from vision.window_polygon import window_polygon

    lower, upper = np.array([-0.5, -0.4]), np.array([0.6, 0.3])
    maps = 0
    for _ in range(200):
        region = random_polygon(rng, int(rng.integers(5, 30)), scale=0.7)
        region = region + rng.uniform([-0.9, -0.7], [1.0, 0.7])
        clipped = fast_clip_polygon_to_box(region, lower, upper)
        polygon = (
            None if clipped.shape[0] < 3 else window_polygon(clipped, lower, upper, 8)
        )
        if polygon is None:
            continue
        fast = fast_vertex_motion_map(polygon.kinds, polygon.tangents)
        assert np.array_equal(fast, vertex_motion_map(polygon.kinds, polygon.tangents))
        maps += 1
    assert maps >= 20


def _numpy_inset(points, distance):
    """The camera's inset polygon in its numpy form."""
    following = np.concatenate((points[1:], points[:1]))
    edge = following - points
    length = np.maximum(np.hypot(edge[:, 0], edge[:, 1]), 1e-12)
    x, y = points.T
    turn = np.sign((x * following[:, 1]).sum() - (following[:, 0] * y).sum())
    normal = np.empty_like(edge)
    normal[:, 0] = -edge[:, 1]
    normal[:, 1] = edge[:, 0]
    normal = turn * normal / length[:, None]
    previous = np.concatenate((normal[-1:], normal[:-1]))
    scale = distance / np.maximum(1.0 + (normal * previous).sum(axis=1), 0.5)
    return points + scale[:, None] * (normal + previous)


def _numpy_boundary_box(uv, shape, margin):
    """The camera's boundary box in its numpy form."""
    height, width = shape
    low, high = -margin, (width + margin, height + margin)
    following = np.roll(uv, -1, axis=0)
    on_border = (
        ((uv[:, 0] <= low) & (following[:, 0] <= low))
        | ((uv[:, 0] >= high[0]) & (following[:, 0] >= high[0]))
        | ((uv[:, 1] <= low) & (following[:, 1] <= low))
        | ((uv[:, 1] >= high[1]) & (following[:, 1] >= high[1]))
    )
    inner = ~on_border
    if not inner.any():
        return None
    ends = np.concatenate([uv[inner], following[inner]])
    x0, y0 = np.floor(ends.min(axis=0)).astype(int) - 3
    x1, y1 = np.ceil(ends.max(axis=0)).astype(int) + 3 + 1
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, width), min(y1, height)
    if x0 == 0 and y0 == 0 and x1 == width and y1 == height:
        return None
    if x1 <= x0 or y1 <= y0:
        x1, y1 = x0, y0
    return (int(x0), int(y0)), (int(x1), int(y1))


def test_the_cameras_inset_and_boundary_box_are_the_numpy_forms(rng):
    shape, margin = (480, 720), 4.0
    lower, upper = (-margin, -margin), (720 + margin, 480 + margin)
    boxes = set()
    for k in range(300):
        M = int(rng.integers(3, 80))
        scale = rng.uniform(20.0, 900.0)
        uv = _wavy_polygon(rng, M) * scale + rng.uniform([0, 0], [720, 480])
        if k % 3 == 0:
            uv = uv[::-1].copy()  # clockwise
        uv = fast_clip_polygon_to_box(uv, lower, upper)
        if uv.shape[0] < 3:
            continue
        for distance in (0.5, 1.25):
            assert np.array_equal(
                _inset_polygon(uv, distance), _numpy_inset(uv, distance)
            )
        box = _boundary_box(uv, shape, margin)
        assert box == _numpy_boundary_box(uv, shape, margin)
        boxes.add("none" if box is None else "empty" if box[0] == box[1] else "box")
    assert boxes == {"none", "box"} or boxes == {"none", "box", "empty"}


def test_numpy_sum_is_numpys_reduction_to_the_bit(rng):
    for n in [*range(0, 140), 255, 256, 257, 1000, 4097]:
        for _ in range(5):
            values = rng.normal(0.0, 1.0, n) * 10.0 ** rng.integers(-6, 6, n)
            assert numpy_sum(values) == np.add.reduce(values)
    assert math.copysign(1.0, numpy_sum(np.array([-0.0, -0.0]))) == 1.0


def _numpy_arc_arrays(points):
    closed = np.concatenate([points, points[:1]])
    segment = closed[1:] - closed[:-1]
    cumulative = np.concatenate(
        [[0.0], np.cumsum(np.hypot(segment[:, 0], segment[:, 1]))]
    )
    squared = np.maximum(np.add.reduce(segment * segment, axis=1), 1e-300)
    return closed, segment, cumulative, squared


def _numpy_nearest_arc(outline, point):
    start, segment, cumulative = outline.start, outline.segment, outline.cumulative
    along = np.add.reduce((point - start) * segment, axis=1)
    t = np.clip(along / outline.squared, 0.0, 1.0)
    nearest = start + t[:, None] * segment - point
    i = int(np.argmin(np.add.reduce(nearest * nearest, axis=1)))
    return float(cumulative[i] + t[i] * (cumulative[i + 1] - cumulative[i]))


def _numpy_area_and_centroid(s):
    x, y = s[:, 0], s[:, 1]
    x_next = np.concatenate((x[1:], x[:1]))
    y_next = np.concatenate((y[1:], y[:1]))
    d = x * y_next - x_next * y
    A = 0.5 * np.add.reduce(d)
    scale = 6.0 * A
    centroid = np.array(
        [
            np.add.reduce((x + x_next) * d) / scale,
            np.add.reduce((y + y_next) * d) / scale,
        ]
    )
    return float(A), centroid


def test_the_outlines_arcs_nearest_points_and_centroid_are_numpys(rng):
    outlines = [random_polygon(rng, N, scale=0.4) for N in (3, 7, 8, 9, 30, 200)]
    outlines += [_wavy_polygon(rng, M) * 0.3 for M in (4, 16, 64, 129, 300)]
    outlines += [np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.0], [0.0, 0.1]])]
    for points in outlines:
        outline = Outline(points)
        arrays = (outline.closed, outline.segment, outline.cumulative, outline.squared)
        for fast, slow in zip(arrays, _numpy_arc_arrays(outline.points), strict=True):
            assert np.array_equal(fast, slow)
        assert outline.perimeter == float(_numpy_arc_arrays(outline.points)[2][-1])
        for point in rng.uniform(-0.6, 0.6, (20, 2)):
            expected = _numpy_nearest_arc(outline, point)
            assert nearest_outline_point(outline, point) == expected
        area, centroid = _numpy_area_and_centroid(outline.points)
        assert outline.area == abs(area)
        assert np.array_equal(outline.centroid, centroid)


_EVERY_KERNEL = """
import numpy as np
from conftest import random_polygon
from control.config import MpcConfig
from control.ocp import VisualServoOcp
from model.barriers import StateBarrierParams
from model.clipping import fast_clip_polygon_to_box, fast_clip_polygon_to_half_space
from model.fast_motion_map import fast_vertex_motion_map
from model.fast_polygon import fast_polygon_state, numpy_sum
from vision.outline import Outline, contour_outline
from vision.projection import _boundary_box, _inset_polygon
from vision.resampling import nearest_outline_point
from vision.segmentation import SegmentationConfig, segment_region

rng = np.random.default_rng(0)
s = random_polygon(rng, 12, scale=0.4)
box = fast_clip_polygon_to_box(s * 3.0, (-0.5, -0.4), (0.6, 0.3))
half = fast_clip_polygon_to_half_space(s, s[:, 0])
state = fast_polygon_state(s)
kinds = np.array([4, 2, 1, 1, 3, 4])
motion = fast_vertex_motion_map(kinds, np.tile([0.6, 0.8], (6, 1)))
outline = Outline(s)
arc = nearest_outline_point(outline, np.zeros(2))
total = numpy_sum(rng.normal(size=1000))
uv = s * 300.0 + 300.0
geometry = (_inset_polygon(uv, 0.5), _boundary_box(uv, (480, 720), 4.0))
image = rng.integers(0, 256, (480, 720, 4), dtype=np.uint8)
mask = segment_region(image, SegmentationConfig())
contour = np.array([[[0, 0]], [[9, 0]], [[9, 7]], [[0, 7]]], np.int32)
outlined = contour_outline(contour, (240, 360), 2)
ocp = VisualServoOcp(MpcConfig(actuation_time_constant=0.5), StateBarrierParams())
data = ocp.make_data(s, 2.0, state, motion_map=np.eye(24))
data.state = state
plan = ocp._rollouts_and_terms(np.full((1, 10, 4), 0.1), data)[0]
horizon = (plan.J, ocp._state_jacobian(plan, data).sum())
print(repr((box.sum(), half.sum(), state.sum(), motion.sum(), arc, total,
            geometry[0].sum(), mask.sum(), outlined[0].sum(), horizon)))
"""


def test_every_kernel_reloads_from_numbas_cache(tmp_path):
    """Each kernel compiled, cached and reloaded by a second process (a
    cached recursive kernel, for one, crashes on reload), with the same
    results."""
    import os
    import pathlib
    import subprocess
    import sys

    tests = pathlib.Path(__file__).parent
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env["PYTHONPATH"] = os.pathsep.join([str(tests.parent), str(tests)])
    runs = [
        subprocess.run(
            [sys.executable, "-c", _EVERY_KERNEL],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        for _ in range(2)
    ]
    for run in runs:
        assert run.returncode == 0, run.stderr[-2000:]
    assert runs[0].stdout == runs[1].stdout
    assert len(list(tmp_path.rglob("*.nbc"))) >= 10
