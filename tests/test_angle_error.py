"""The orientation error as an angle (MpcConfig.angle_error = "angle")."""

import math

import numpy as np
import pytest
from conftest import random_polygon

from control.config import MpcConfig
from control.mpc import VisualServoMpc
from model.cost import angle_residual
from model.polygon import angle_terms, polygon_state

TEST_R4 = [0.5, 0.5, 0.5, 0.5]


def _rotated(s, angle):
    """The polygon turned by ``angle`` about its vertex mean."""
    mean = s.mean(axis=0)
    c, d = math.cos(angle), math.sin(angle)
    return (s - mean) @ np.array([[c, d], [-d, c]]) + mean


def _level(s):
    """The polygon turned so that its angle a is 0."""
    E1, E2 = angle_terms(s)
    return _rotated(s, -math.atan2(E2, E1))


@pytest.mark.parametrize("goal_deg", [-48.0, 0.0, 35.0])
@pytest.mark.parametrize("turn_deg", [-89.0, -60.0, -10.0, 3.0, 30.0, 80.0, 89.5])
def test_the_residual_is_the_turn_measured_on_the_polygon(rng, goal_deg, turn_deg):
    # Measured, not derived: turning a polygon by theta about its vertex
    # mean turns a by theta, whatever tan(a) does (it passes +-inf beyond
    # 90 degrees from a = 0); the residual is theta in units of tan(a)'s
    # slope at the goal.
    goal = _rotated(_level(random_polygon(rng, 8)), math.radians(goal_deg))
    tan_goal = polygon_state(goal)[3]
    turned = _rotated(goal, math.radians(turn_deg))
    residual, _ = angle_residual(polygon_state(turned)[3], tan_goal)
    expected = math.radians(turn_deg) * (1.0 + tan_goal**2)
    assert residual == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_the_residual_matches_the_tangent_error_at_the_goal_and_its_slope():
    tan_goal = -1.124
    # First order at the goal: the paper's tan(a) error.
    for step in (1e-4, -1e-4):
        residual, _ = angle_residual(tan_goal + step, tan_goal)
        assert residual == pytest.approx(step, rel=1e-3)
    # Its slope, against central differences, on both sides of a = 90 deg.
    tan_a = np.array([-50.0, -3.0, -1.124, 0.0, 2.0, 40.0])
    h = 1e-6 * (1.0 + np.abs(tan_a))
    plus, _ = angle_residual(tan_a + h, tan_goal)
    minus, _ = angle_residual(tan_a - h, tan_goal)
    _, slope = angle_residual(tan_a, tan_goal)
    np.testing.assert_allclose(slope, (plus - minus) / (2 * h), rtol=1e-6)
    # Continuous through the singularity of tan(a), and bounded.
    above, _ = angle_residual(1e9, tan_goal)
    below, _ = angle_residual(-1e9, tan_goal)
    assert above == pytest.approx(below, abs=1e-6)
    far, _ = angle_residual(np.linspace(-1e3, 1e3, 2001), tan_goal)
    assert np.all(np.abs(far) <= 0.5 * math.pi * (1.0 + tan_goal**2))


def _mpc(angle_error):
    return VisualServoMpc(MpcConfig(R=TEST_R4, angle_error=angle_error))


def test_near_the_goal_angle_the_cost_is_the_papers(rng):
    s = random_polygon(rng, 6, center=(0.2, -0.1))
    goal = polygon_state(s) + [0.05, -0.05, 0.1, 0.0]
    U = rng.uniform(-0.05, 0.05, (10, 4))
    J_tangent, g_tangent = _mpc("tangent").cost_and_gradient(U, s, 2.0, goal)
    J_angle, g_angle = _mpc("angle").cost_and_gradient(U, s, 2.0, goal)
    assert J_angle == pytest.approx(J_tangent, rel=1e-3)
    np.testing.assert_allclose(g_angle, g_tangent, rtol=0.05, atol=1e-3)


def test_far_from_the_goal_angle_the_gradients_are_the_costs(rng):
    # At a = 80 degrees against a goal of -48: the shorter way to the goal
    # (52 degrees) is on through 90 degrees, which a cost quadratic in
    # tan(a) cannot see: it turns back the 128 degrees.
    s = _rotated(_level(random_polygon(rng, 6, center=(0.2, -0.1))), 1.4)
    goal = polygon_state(s) + [0.05, -0.05, 0.1, 0.0]
    goal[3] = math.tan(math.radians(-48.0))
    mpc = _mpc("angle")
    U = rng.uniform(-0.2, 0.2, (10, 4))
    J, gradient = mpc.cost_and_gradient(U, s, 2.0, goal)
    J_tangent, gradient_tangent = _mpc("tangent").cost_and_gradient(U, s, 2.0, goal)
    assert J < J_tangent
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
    J_gn, gradient_gn, H = mpc.gauss_newton(U, s, 2.0, goal)
    assert J_gn == pytest.approx(J, rel=1e-12)
    np.testing.assert_allclose(gradient_gn, gradient.reshape(-1), rtol=1e-9)
    assert np.linalg.eigvalsh(H).min() > 0
    # The image turns against the camera (da/dt = -wz): the angle's cost
    # asks for wz < 0, a up through 90 degrees; the tangent's for wz > 0.
    assert gradient[0, 3] > 0 > gradient_tangent[0, 3]


def test_an_unknown_angle_error_is_refused():
    with pytest.raises(ValueError, match="angle_error.*'degrees'"):
        MpcConfig(angle_error="degrees")
