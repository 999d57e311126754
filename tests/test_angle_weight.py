"""The angle-error weighting of tan(a) (MpcConfig.angle_error = "angle")."""

import math

import numpy as np
import pytest
from conftest import random_polygon

from control.config import MpcConfig
from control.mpc import VisualServoMpc
from model.cost import angle_weight_scale
from model.polygon import angle_terms, polygon_state

TEST_R4 = [0.5, 0.5, 0.5, 0.5]


def _rotated(s, angle):
    """The polygon turned by ``angle`` about its vertex mean."""
    mean = s.mean(axis=0)
    c, d = math.cos(angle), math.sin(angle)
    return (s - mean) @ np.array([[c, d], [-d, c]]) + mean


@pytest.mark.parametrize("turn_deg", [-80.0, -45.0, -10.0, 3.0, 30.0, 70.0, 85.0])
def test_scaled_tangent_error_costs_the_turn_it_measures(rng, turn_deg):
    # Measured, not derived: turning a polygon by theta about its vertex
    # mean turns a by theta; the scaled tan(a) error must then cost
    # (theta / cos^2 a_d)^2, the paper's weight on the angle at the goal.
    s = random_polygon(rng, 8, center=(0.1, -0.2))
    E1, E2 = angle_terms(s)
    if abs(math.atan2(E2, E1)) > math.radians(60):
        s = _rotated(s, -math.atan2(E2, E1))
    tan_d = polygon_state(s)[3]
    tan_a = polygon_state(_rotated(s, math.radians(turn_deg)))[3]
    cos2_d = 1.0 / (1.0 + tan_d**2)
    c = angle_weight_scale(tan_a, tan_d)
    turn = math.radians(turn_deg)
    expected = min(1.0, (turn / (cos2_d * (tan_a - tan_d))) ** 2)
    assert c == pytest.approx(expected, rel=1e-9)
    assert 0.0 < c <= 1.0


def test_the_scale_is_one_at_the_goal_and_falls_towards_the_singularity():
    assert angle_weight_scale(-1.124, -1.124) == 1.0
    # Near the goal, on the side where tan(a) is steeper, a little below 1.
    assert 0.9 < angle_weight_scale(-1.2, -1.124) < 1.0
    scales = [angle_weight_scale(t, -1.124) for t in (3.0, 10.0, 30.0, 300.0)]
    assert all(a > b for a, b in zip(scales, scales[1:], strict=False))
    assert scales[-1] < 1e-4
    # tan(a) and -tan(a) far out are the same direction, +-90 degrees.
    assert angle_weight_scale(1e6, 0.0) == pytest.approx(
        angle_weight_scale(-1e6, 0.0), rel=1e-6
    )


def _mpc(angle_error):
    return VisualServoMpc(MpcConfig(R=TEST_R4, angle_error=angle_error))


def test_the_weighting_leaves_the_cost_at_the_goal_angle_unchanged(rng):
    s = random_polygon(rng, 6, center=(0.2, -0.1))
    x = polygon_state(s)
    goal = x + [0.05, -0.05, 0.1, 0.0]
    U = rng.uniform(-0.2, 0.2, (10, 4))
    J_tangent, g_tangent = _mpc("tangent").cost_and_gradient(U, s, 2.0, goal)
    J_angle, g_angle = _mpc("angle").cost_and_gradient(U, s, 2.0, goal)
    assert J_angle == J_tangent
    np.testing.assert_array_equal(g_angle, g_tangent)


def test_far_from_the_goal_angle_the_weighted_cost_is_smaller_and_exact(rng):
    s = random_polygon(rng, 6, center=(0.2, -0.1))
    x = polygon_state(s)
    goal = x + [0.05, -0.05, 0.1, 0.0]
    goal[3] = 0.1
    E1, E2 = angle_terms(s)
    # Turned to a = 70 degrees, 3 of tan(a) from the goal's or more.
    s = _rotated(s, math.radians(70.0) - math.atan2(E2, E1))
    assert abs(polygon_state(s)[3] - goal[3]) > 2.0
    mpc = _mpc("angle")
    U = rng.uniform(-0.2, 0.2, (10, 4))
    J, gradient = mpc.cost_and_gradient(U, s, 2.0, goal)
    assert J < _mpc("tangent").cost_and_gradient(U, s, 2.0, goal)[0]
    # The gradient is that of the cost it reports (finite differences) and
    # the Gauss-Newton path weighs the same way.
    h = 1e-6
    numeric = np.zeros_like(U)
    for index in np.ndindex(U.shape):
        e = np.zeros_like(U)
        e[index] = h
        plus = mpc.cost_and_gradient(U + e, s, 2.0, goal)[0]
        minus = mpc.cost_and_gradient(U - e, s, 2.0, goal)[0]
        numeric[index] = (plus - minus) / (2 * h)
    scale = np.abs(numeric).max()
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-6 * scale)
    J_gn, gradient_gn, _ = mpc.gauss_newton(U, s, 2.0, goal)
    assert J_gn == pytest.approx(J, rel=1e-12)
    np.testing.assert_allclose(gradient_gn, gradient.reshape(-1), rtol=1e-9)


def test_an_unknown_angle_error_is_refused():
    with pytest.raises(ValueError, match="angle_error.*'degrees'"):
        MpcConfig(angle_error="degrees")
