"""The compiled kernels (model/_jit.py) against their Python twins.

Each kernel does its twin's floating-point operations in the same order,
so the results are compared bit for bit (``np.array_equal``), on random
data and on the closed loop's own inputs.
"""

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
from vision.contours import contour_at
from vision.rendering import _ROTATION_BC, project_ground_polygon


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
