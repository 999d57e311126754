"""The clipped-region model: vertex kinds, the motion map, its dynamics."""

import numpy as np
import pytest
from conftest import random_polygon

from model.clipped_region import (
    VertexKind,
    clipped_feature_interaction_matrix,
    clipped_vertex_velocities,
    vertex_motion_map,
)
from model.fast_increments import euler_step_jacobians, state_increments
from model.fast_prediction import vertex_rollout
from model.polygon import (
    feature_interaction_matrix,
    polygon_state,
    polygon_state_gradient,
)
from model.prediction import euler_step

Z = 12.0


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _window_polygon():
    """A sea region cut by a window: an arc of 3 samples from the bottom
    crossing up to the top one, then two window corners."""
    kinds = [
        VertexKind.EDGE_X,  # bottom crossing
        VertexKind.ARC_ROW,
        VertexKind.ARC_ROW,
        VertexKind.ARC_ROW,
        VertexKind.EDGE_X,  # top crossing
        VertexKind.CORNER,
        VertexKind.CORNER,
    ]
    tangent = _unit([0.2, -1.0])  # the waterline, walked from bottom to top
    s = np.array(
        [[0.1, 0.6], [0.07, 0.3], [0.04, 0.0], [0.01, -0.3], [-0.02, -0.6]]
        + [[-1.0, -0.6], [-1.0, 0.6]]
    )
    tangents = np.zeros((7, 2))
    tangents[:5] = tangent
    return s, np.array(kinds), tangents


def test_material_vertices_give_the_papers_model(rng):
    for N in (3, 5, 8):
        s = random_polygon(rng, N)
        K = vertex_motion_map(np.zeros(N), np.zeros((N, 2)))
        np.testing.assert_array_equal(K, np.eye(2 * N))
        np.testing.assert_allclose(
            clipped_feature_interaction_matrix(s, Z, K),
            feature_interaction_matrix(s, Z),
            atol=1e-12,
        )


def test_crossings_slide_along_their_edge_and_corners_stay(rng):
    s, kinds, tangents = _window_polygon()
    K = vertex_motion_map(kinds, tangents)
    for _ in range(5):
        nu = rng.normal(0, 1, 6)
        ds_dt = rng.normal(0, 0.1, s.shape)
        v = clipped_vertex_velocities(s, Z, nu, K, ds_dt)
        w = clipped_vertex_velocities(s, Z, nu, np.eye(14), ds_dt)
        for i in (0, 4):  # horizontal edges: y is fixed
            assert abs(v[i, 1]) < 1e-12
            # Moved along the contour's tangent from the material motion.
            d = v[i] - w[i]
            assert abs(d[0] * tangents[i, 1] - d[1] * tangents[i, 0]) < 1e-12
        np.testing.assert_array_equal(v[5:], 0.0)


def test_row_samples_of_a_straight_arc_interpolate_its_ends():
    """Under an affine flow (a level camera, wx = wy = 0) a straight arc
    stays straight: its samples at equally spaced rows move as the
    interpolation of its ends' velocities, whatever the material motion
    along it."""
    s, kinds, tangents = _window_polygon()
    K = vertex_motion_map(kinds, tangents)
    for nu in np.eye(6)[[0, 1, 2, 5]]:
        v = clipped_vertex_velocities(s, Z, nu, K)
        for k, f in ((1, 0.25), (2, 0.5), (3, 0.75)):
            np.testing.assert_allclose(v[k], (1 - f) * v[0] + f * v[4], atol=1e-12)


def test_bad_kinds_and_tangents_are_named():
    with pytest.raises(ValueError, match="kinds"):
        vertex_motion_map([0, 7, 0], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="kinds"):
        vertex_motion_map([0, 0.5, 0], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="tangents"):
        vertex_motion_map([2, 1, 2], np.full((3, 2), np.nan))
    triangle = np.array([[0.1, 0.0], [0.0, 0.1], [-0.1, -0.1]])
    with pytest.raises(ValueError, match="motion_map"):
        euler_step(triangle, np.zeros(4), np.zeros(6), Z, 0.05, motion_map=np.eye(4))


@pytest.mark.parametrize("g_form", ["exact", "paper"])
def test_step_with_a_motion_map_and_its_jacobians(rng, g_form):
    s, kinds, tangents = _window_polygon()
    K = vertex_motion_map(kinds, tangents)
    x = polygon_state(s)
    nu = rng.normal(0, 0.4, 6)
    ds_dt = rng.normal(0, 0.1, s.shape)
    dt, h = 0.05, 1e-6
    jac = euler_step_jacobians(s, nu, Z, dt, ds_dt, g_form, K)
    s_next, x_next = euler_step(s, x, nu, Z, dt, ds_dt, g_form, K)
    np.testing.assert_allclose(jac.s_next[0], s_next, atol=1e-15)
    np.testing.assert_allclose(x + jac.x_increment[0], x_next, atol=1e-13)
    # The vertices step by K (L nu + ds_dt); the exact x~ by the chain rule.
    v = clipped_vertex_velocities(s, Z, nu, K, ds_dt)
    np.testing.assert_allclose(s_next, s + dt * v, atol=1e-15)
    if g_form == "exact":
        np.testing.assert_allclose(
            x_next - x, dt * polygon_state_gradient(s) @ v.reshape(-1), atol=1e-14
        )
    for i in range(s.size):
        e = np.zeros(s.size)
        e[i] = h
        plus = euler_step(s + e.reshape(s.shape), x, nu, Z, dt, ds_dt, g_form, K)
        minus = euler_step(s - e.reshape(s.shape), x, nu, Z, dt, ds_dt, g_form, K)
        np.testing.assert_allclose(
            jac.ds_ds[0, :, i], (plus[0] - minus[0]).reshape(-1) / (2 * h), atol=1e-8
        )
        np.testing.assert_allclose(
            jac.dx_ds[0, :, i], (plus[1] - minus[1]) / (2 * h), atol=1e-7
        )
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        plus = euler_step(s, x, nu + e, Z, dt, ds_dt, g_form, K)
        minus = euler_step(s, x, nu - e, Z, dt, ds_dt, g_form, K)
        np.testing.assert_allclose(
            jac.dx_dnu[0, :, i], (plus[1] - minus[1]) / (2 * h), atol=1e-7
        )
    # The fast rollout and the increments agree with the stepwise model.
    nus = rng.normal(0, 0.3, (6, 6))
    fast = vertex_rollout(s, nus, Z, dt, ds_dt, K)
    state, states = x, [x]
    points = s
    for k in range(6):
        points, state = euler_step(points, state, nus[k], Z, dt, ds_dt, g_form, K)
        np.testing.assert_allclose(fast[k + 1], points, atol=1e-14)
        states.append(state)
    increments = state_increments(fast, nus, Z, dt, ds_dt, g_form, K)
    np.testing.assert_allclose(
        x + np.cumsum(increments, axis=0), np.array(states)[1:], atol=1e-12
    )


def test_row_samples_follow_the_rows_between_their_crossings(rng):
    """An arc from a horizontal edge's crossing to a vertical edge's: the
    samples' rows follow the interpolation of the crossings' rows, and
    they slide along the contour's tangent from the material motion."""
    row, corner = VertexKind.ARC_ROW, VertexKind.CORNER
    kinds = np.array([VertexKind.EDGE_X, row, row, VertexKind.EDGE_Y, corner, corner])
    s = np.array(
        [[0.2, 0.6], [0.35, 0.3], [0.55, 0.0], [0.9, -0.3], [0.9, 0.6], [0.9, 0.6]]
    )
    tangents = np.zeros((6, 2))
    directions = ([0.4, -1.0], [0.6, -1.0], [1.0, -0.8], [1.0, -0.6])
    tangents[:4] = [_unit(d) for d in directions]
    K = vertex_motion_map(kinds, tangents)
    for _ in range(5):
        nu = rng.normal(0, 1, 6)
        v = clipped_vertex_velocities(s, Z, nu, K)
        w = clipped_vertex_velocities(s, Z, nu, np.eye(12))
        assert abs(v[0, 1]) < 1e-12 and abs(v[3, 0]) < 1e-12
        for k, f in ((1, 1 / 3), (2, 2 / 3)):
            assert v[k, 1] == pytest.approx((1 - f) * v[0, 1] + f * v[3, 1], abs=1e-12)
            d = v[k] - w[k]
            assert abs(d[0] * tangents[k, 1] - d[1] * tangents[k, 0]) < 1e-12
