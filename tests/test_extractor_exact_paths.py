"""The extractor's scalar fast paths equal their slow paths bit for bit.

The per-frame steps on a few points (the window polygon's walk, the
polygon's simplicity test, the motion map and the uniform motion) run on
Python floats with numpy's arithmetic, operation for operation, so they
give the slow paths' (tests/slow_paths.py, model/) numbers exactly, not
only to the 1e-12 of tests/test_extractor_fast_paths.py.
"""

import copy
import math
import pickle

import cv2
import numpy as np
import pytest
from conftest import (
    WINDOW_LOWER,
    WINDOW_UPPER,
    clipped_random_regions,
    random_polygon,
)
from pydrake.math import RigidTransform, RollPitchYaw
from slow_paths import reference_window_in_view, reference_window_polygon

from model.camera import CameraIntrinsics
from model.clipped_region import vertex_motion_map
from model.fast_motion_map import fast_vertex_motion_map
from model.fast_polygon import (
    _is_clearly_simple,
    fast_area_and_centroid,
    fast_point_flow,
)
from model.interaction import stacked_interaction_matrix
from model.polygon import _crossing_edges
from vision.contours import CoastlineConfig, contour_at
from vision.frame_outline import _all_close
from vision.outline import Outline, largest_contour
from vision.sample_frames import noisy_renderer, target_frames
from vision.segmentation import SegmentationConfig, segment_region
from vision.target_motion import centroid_response, uniform_material_motion
from vision.tracking import ContourFeatureTracker, ExtractorConfig
from vision.window_polygon import _interp, _shared_budget, window_polygon

WINDOW = ExtractorConfig(level_window_inset=[0.5, 0.3])


def _assert_same_polygon(fast, slow):
    assert (fast is None) == (slow is None)
    if fast is None:
        return
    for name in ("vertices", "kinds", "tangents"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_window_polygon_equals_its_loop_form_bit_for_bit_on_coast_frames():
    config = CoastlineConfig(seed=1)
    renderer = noisy_renderer()
    tracker = ContourFeatureTracker(WINDOW)
    lower, upper = tracker._window
    for k in range(8):
        t = k / 10.0
        roll, pitch = 0.08 * math.sin(t), 0.06 * math.cos(0.7 * t)
        X_WB = RigidTransform(RollPitchYaw(roll, pitch, 0.3 * t), [t, 0.3 * t, 15.0])
        image = renderer.render(X_WB, contour_at(config, t)[0], t)
        status, outline, cut = tracker.outliner.find(image, roll, pitch)
        assert status.has_features and cut
        for N in (4, 6, 8, 12):
            _assert_same_polygon(
                window_polygon(outline.points, lower, upper, N),
                reference_window_polygon(outline.points, lower, upper, N),
            )


def test_window_polygon_equals_its_loop_form_bit_for_bit_on_random_regions(rng):
    lower, upper = WINDOW_LOWER, WINDOW_UPPER
    found = 0
    for clipped in clipped_random_regions(rng, 400):
        for N in (3, 4, 6, 8, 12, 20):
            fast = window_polygon(clipped, lower, upper, N)
            _assert_same_polygon(
                fast, reference_window_polygon(clipped, lower, upper, N)
            )
            found += fast is not None
    assert found > 300


def test_scalar_interpolation_is_numpys(rng):
    # Knots with repeats (zero-length segments), arcs at, between and
    # beyond them.
    cumulative = np.cumsum(np.concatenate([[0.0], rng.choice([0.0, 0.3, 1.1], 12)]))
    xs, ys = rng.normal(size=13), rng.normal(size=13)
    arcs = np.concatenate(
        [cumulative, rng.uniform(-1.0, cumulative[-1] + 1.0, 200), [-0.0, -5.0]]
    )
    for arc in arcs.tolist():
        point = _interp(arc, cumulative.tolist(), xs.tolist(), ys.tolist())
        expected = (np.interp(arc, cumulative, xs), np.interp(arc, cumulative, ys))
        assert point == expected, arc
    # Infinite values, where numpy's interpolation from the knot below gives
    # NaN and it tries the knot above.
    xs[3:5], ys[4:6] = [np.inf, np.inf], [-np.inf, 2.0]
    for arc in arcs.tolist():
        point = _interp(arc, cumulative.tolist(), xs.tolist(), ys.tolist())
        expected = (np.interp(arc, cumulative, xs), np.interp(arc, cumulative, ys))
        np.testing.assert_array_equal(point, expected, err_msg=str(arc))


@pytest.mark.parametrize("arcs", [1, 2, 3, 7, 8, 11])
def test_shared_budget_is_numpys_largest_remainders(rng, arcs):
    for _ in range(200):
        lengths = rng.choice([0.25, 0.5, 1.0, 0.3], arcs) * rng.choice([1.0, 3.0])
        if rng.random() < 0.5:
            lengths = rng.uniform(0.0, 2.0, arcs)
        budget = int(rng.integers(0, 20))
        share = budget * lengths / max(float(np.sum(lengths)), 1e-12)
        counts = np.floor(share).astype(int)
        for n in np.argsort(-(share - counts))[: budget - int(np.sum(counts))]:
            counts[n] += 1
        assert _shared_budget(budget, lengths.tolist()) == counts.tolist()


def _kinds_and_tangents(rng):
    N = int(rng.integers(3, 14))
    kinds = rng.integers(0, 6, N) if rng.random() < 0.5 else rng.choice(5, N) + 1
    angle = rng.uniform(0.0, 2.0 * np.pi, N)
    tangents = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    if rng.random() < 0.3:
        tangents[0] = [1.0, 1e-3]  # a shallow crossing, capped
    return kinds, tangents


def test_motion_map_fast_path_equals_the_generic_one_bit_for_bit(rng):
    for _ in range(300):
        kinds, tangents = _kinds_and_tangents(rng)
        fast = fast_vertex_motion_map(kinds, tangents)
        assert fast.dtype == np.float64 and fast.flags.c_contiguous
        np.testing.assert_array_equal(fast, vertex_motion_map(kinds, tangents))


def test_uniform_motion_equals_the_mean_and_least_squares_bit_for_bit(rng):
    for _ in range(300):
        kinds, tangents = _kinds_and_tangents(rng)
        N = kinds.size
        K = vertex_motion_map(kinds, tangents)
        M = K.reshape(N, 2, N, 2).sum(axis=2).mean(axis=0)
        np.testing.assert_array_equal(centroid_response(K, N), M)
        velocity = rng.normal(0.0, 1.0, 2)
        np.testing.assert_array_equal(
            uniform_material_motion(velocity, K, N),
            np.tile(np.linalg.lstsq(M, velocity, rcond=0.1)[0], N),
        )


def reference_is_clearly_simple(points) -> bool:
    """``model.fast_polygon._is_clearly_simple`` as it was: each of the four
    orientation tests of a pair of edges on its own points."""
    N = len(points)
    for k in range(N):
        (ax, ay), (bx, by) = points[k], points[(k + 1) % N]
        cx, cy = points[(k + 2) % N]
        ux, uy, vx, vy = bx - ax, by - ay, cx - bx, cy - by
        if not ux * vy - uy * vx != 0:
            return False
    for i in range(N):
        for j in range(i + 2, N):
            if i == 0 and j == N - 1:
                continue
            i1, j1 = (i + 1) % N, (j + 1) % N
            signs = []
            for a, b, c in ((j, j1, i), (j, j1, i1), (i, i1, j), (i, i1, j1)):
                (ax, ay), (bx, by), (cx, cy) = points[a], points[b], points[c]
                d = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
                if not d != 0:
                    return False
                signs.append(d > 0)
            if signs[0] != signs[1] and signs[2] != signs[3]:
                return False
    return True


def test_simplicity_test_equals_its_first_form(rng):
    """Random and clockwise polygons, on a coarse grid (collinear points),
    with repeated vertices."""
    for k in range(3000):
        N = int(rng.integers(3, 16))
        if k % 2:
            s = rng.normal(size=(N, 2))
        else:
            s = random_polygon(rng, N, clockwise=bool(k % 3))
        if k % 5 == 0:
            s = np.round(4.0 * s) / 4.0
        if k % 7 == 0:
            s[int(rng.integers(N))] = s[0]
        simple = _is_clearly_simple(s.tolist())
        assert simple == reference_is_clearly_simple(s.tolist())
        assert not simple or _crossing_edges(s) is None


def test_outlines_lazy_arc_lengths_equal_the_eager_ones(rng):
    for _ in range(50):
        points = random_polygon(rng, int(rng.integers(3, 40)), scale=0.4)
        outline = Outline(points)
        closed = np.concatenate([outline.points, outline.points[:1]])
        segment = closed[1:] - closed[:-1]
        cumulative = np.concatenate(
            [[0.0], np.cumsum(np.hypot(segment[:, 0], segment[:, 1]))]
        )
        np.testing.assert_array_equal(outline.closed, closed)
        np.testing.assert_array_equal(outline.segment, segment)
        np.testing.assert_array_equal(outline.cumulative, cumulative)
        assert outline.perimeter == float(cumulative[-1])
        squared = np.maximum((segment * segment).sum(axis=1), 1e-300)
        np.testing.assert_array_equal(outline.squared, squared)
    assert not hasattr(outline, "length")
    for clone in (copy.deepcopy(Outline(points)), pickle.loads(pickle.dumps(outline))):
        np.testing.assert_array_equal(clone.cumulative, outline.cumulative)


def test_closeness_check_is_numpys_allclose_on_finite_arrays(rng):
    for _ in range(2000):
        b = rng.normal(size=(int(rng.integers(1, 30)), 2)) * rng.choice([1e-4, 1, 1e3])
        if rng.random() < 0.2:
            b[0] = 0.0
        # Differences about the tolerance 1e-8 + 1e-5 |b|, some exactly at it.
        a = b + rng.choice([-1.0, 1.0], b.shape) * (1e-8 + 1e-5 * np.abs(b)) * (
            rng.choice([0.0, 0.5, 1.0, 1.0 + 1e-9, 2.0], b.shape)
        )
        assert _all_close(a, b) == np.allclose(a, b)


def test_point_flow_of_a_twist_array_equals_that_of_its_numbers(rng):
    for n in (2, 8, 30):
        s = rng.normal(0.0, 0.3, (n, 2))
        nu = rng.normal(0.0, 1.0, 6)
        flow = fast_point_flow(s, 12.0, nu)
        np.testing.assert_array_equal(flow, fast_point_flow(s, 12.0, nu.tolist()))
        expected = (stacked_interaction_matrix(s, 12.0) @ nu).reshape(-1, 2)
        np.testing.assert_allclose(flow, expected, rtol=1e-12, atol=1e-15)


def test_segmentation_with_its_shared_kernel_equals_a_fresh_kernels():
    image = target_frames(1)[0][0]
    for size in (1, 3, 5):
        config = SegmentationConfig(opening_size=size)
        d = config.downsample
        size_d = (image.shape[1] // d, image.shape[0] // d)
        small = cv2.resize(image, size_d, interpolation=cv2.INTER_AREA)
        score = cv2.subtract(small[:, :, 2].copy(), small[:, :, 0].copy())
        _, mask = cv2.threshold(score, config.threshold, 255, cv2.THRESH_BINARY)
        if size > 1:
            kernel = np.ones((size, size), np.uint8)
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
        np.testing.assert_array_equal(segment_region(image, config), mask)
        np.testing.assert_array_equal(segment_region(image, config), mask)


def test_window_check_equals_its_first_form_over_many_attitudes(rng):
    tracker = ContourFeatureTracker(WINDOW)
    outcomes = set()
    attitudes = rng.uniform(-0.8, 0.8, (4000, 2)).tolist() + [[1.5, 0.0], [0, -1.6]]
    for roll, pitch in attitudes:
        fast = tracker.outliner.window_in_view(roll, pitch)
        slow = reference_window_in_view(
            CameraIntrinsics(), tracker._window, roll, pitch
        )
        assert fast == slow, (roll, pitch)
        outcomes.add(fast)
    assert outcomes == {True, False}


def test_reference_angle_check_equals_its_numpy_form(rng):
    tracker = ContourFeatureTracker()
    for _ in range(2000):
        vertices = random_polygon(rng, 8, scale=rng.uniform(0.01, 0.5))
        mean = np.sum(vertices, axis=0) / vertices.shape[0]
        E1 = vertices[0, 0] + vertices[1, 0] - 2.0 * mean[0]
        E2 = vertices[0, 1] + vertices[1, 1] - 2.0 * mean[1]
        expected = abs(math.atan2(E2, E1)) > tracker.config.max_reference_angle
        assert tracker._angle_too_large(vertices) == expected


def test_largest_contour_is_the_largest_by_area_of_one_or_many(rng):
    config = SegmentationConfig()
    masks = [segment_region(image, config) for image, _ in target_frames(2)]
    for _ in range(30):
        blobs = (rng.random((60, 90)) < 0.5).astype(np.uint8) * 255
        masks.append(cv2.morphologyEx(blobs, cv2.MORPH_OPEN, np.ones((3, 3))))
    masks.append(np.zeros((40, 60), np.uint8))
    counts = set()
    for mask in masks:
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        counts.add(min(len(contours), 2))
        found = largest_contour(mask)
        if not contours:
            assert found is None
            continue
        np.testing.assert_array_equal(found, max(contours, key=cv2.contourArea))
    assert counts == {0, 1, 2}


def test_outlines_lazy_centroid_equals_the_eager_one(rng):
    """Either orientation (a clockwise outline is reversed first)."""
    for k in range(200):
        points = random_polygon(rng, int(rng.integers(3, 40)), clockwise=k % 2 == 1)
        outline = Outline(points)
        # The area is the given outline's (negated if reversed), the centroid
        # the oriented outline's.
        assert outline.area == abs(fast_area_and_centroid(points)[0]) > 0
        _, centroid = fast_area_and_centroid(outline.points)
        np.testing.assert_array_equal(outline.centroid, centroid)
        np.testing.assert_array_equal(
            copy.deepcopy(Outline(points)).centroid, outline.centroid
        )
    with pytest.raises(ValueError, match="degenerate"):
        Outline([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
