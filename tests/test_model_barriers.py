"""Barrier functions: zero at the goal, unbounded at the boundary."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff
from pydrake.symbolic import Evaluate, Expression, Variable

from model.barriers import (
    StateBarrierParams,
    bump,
    bump_and_derivative,
    constraint_L1,
    constraint_L1_and_gradient,
    constraint_L2,
    constraint_L2_and_gradient,
    input_barrier,
    input_barrier_and_gradient,
    state_barrier,
    state_barrier_and_gradient,
)

PARAMS = StateBarrierParams()
X_DESIRED = np.array([0.0, 0.0, np.log(1.0), 0.1])


def _finite_difference(f, x, h=1e-7):
    x = np.asarray(x, dtype=float)
    grad = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        grad[i] = (f(x + e) - f(x - e)) / (2 * h)
    return grad


def test_bump_shape():
    value, _ = bump_and_derivative(np.array([-0.1, 0.0, 0.5, 1.0, 3.0]))
    np.testing.assert_allclose(value[[0, 1, 3, 4]], [0, 0, 1, 1])
    assert 0 < value[2] < 1
    # The generic form agrees with the vectorised one.
    assert bump(0.5) == pytest.approx(value[2])


def test_state_barrier_is_zero_at_goal_and_nonnegative(rng):
    value, gradient = state_barrier_and_gradient(X_DESIRED[None], X_DESIRED, PARAMS)
    assert value[0] == 0.0
    np.testing.assert_array_equal(gradient, 0.0)
    x_min, x_max, y_min, y_max = PARAMS.fov_bounds
    a_min, a_max = PARAMS.area_bounds
    samples = np.column_stack(
        [
            rng.uniform(x_min, x_max, 5000),
            rng.uniform(y_min, y_max, 5000),
            np.log(rng.uniform(a_min, a_max, 5000)),
            rng.normal(size=5000),
        ]
    )
    values, gradients = state_barrier_and_gradient(samples, X_DESIRED, PARAMS)
    assert np.all(values >= 0.0)
    # Positive within the margins, where the constraints bind.
    L1, _ = constraint_L1_and_gradient(samples[:, :2], PARAMS)
    L2, _ = constraint_L2_and_gradient(samples[:, 2], PARAMS)
    near = (L1 < 0.999) | (L2 < 0.999)
    assert near.sum() > 100
    assert np.all(values[near] > 0.0)
    assert np.all(np.isfinite(gradients))


@pytest.mark.parametrize("edge", ["x_min", "x_max", "y_min", "y_max"])
def test_L1_barrier_grows_without_bound_at_each_edge(edge):
    x_min, x_max, y_min, y_max = PARAMS.fov_bounds
    values = []
    for eps in [1e-1, 1e-2, 1e-4]:
        x = X_DESIRED.copy()
        x[:2] = {
            "x_min": (x_min + eps, 0),
            "x_max": (x_max - eps, 0),
            "y_min": (0, y_min + eps),
            "y_max": (0, y_max - eps),
        }[edge]
        values.append(state_barrier_and_gradient(x[None], X_DESIRED, PARAMS)[0][0])
    assert values[0] < values[1] < values[2]
    # b = 1 / L grows like (gamma / d)^2 near an edge.
    assert values[2] > 1e6
    beyond = X_DESIRED.copy()
    beyond[0] = x_max + 0.01
    assert np.isinf(state_barrier_and_gradient(beyond[None], X_DESIRED, PARAMS)[0][0])


@pytest.mark.parametrize("area_bound", [0, 1])
def test_L2_barrier_grows_without_bound_at_area_bounds(area_bound):
    bound = PARAMS.area_bounds[area_bound]
    sign = 1 if area_bound == 0 else -1
    values = []
    for eps in [3e-2, 3e-3, 3e-4]:
        x = X_DESIRED.copy()
        x[2] = np.log(bound + sign * eps)
        values.append(state_barrier_and_gradient(x[None], X_DESIRED, PARAMS)[0][0])
    assert values[0] < values[1] < values[2]
    assert values[2] > 1e4


def test_gradients_match_finite_differences(rng):
    for _ in range(20):
        # States inside the margins, where the gradients are not zero.
        x = np.array(
            [
                rng.uniform(1.1, 1.35),
                rng.uniform(-0.8, 0.8),
                np.log(rng.uniform(0.07, 0.14)),
                rng.normal(),
            ]
        )
        _, gradient = state_barrier_and_gradient(x[None], X_DESIRED, PARAMS)
        numeric = _finite_difference(
            lambda z: state_barrier_and_gradient(z[None], X_DESIRED, PARAMS)[0][0], x
        )
        np.testing.assert_allclose(gradient[0], numeric, rtol=1e-5, atol=1e-6)
        assert np.all(np.isfinite(gradient))
    nu_max = np.array([1.0, 1.0, 0.5, 0.8])
    nu = rng.uniform(-0.9, 0.9, 4) * nu_max
    value, gradient = input_barrier_and_gradient(nu[None], nu_max)
    numeric = _finite_difference(lambda z: input_barrier(z, nu_max), nu)
    np.testing.assert_allclose(gradient[0], numeric, rtol=1e-6)
    assert value[0] == pytest.approx(input_barrier(nu, nu_max))


def test_input_barrier_zero_at_rest_unbounded_at_limits():
    nu_max = np.array([2.0, 1.0])
    assert input_barrier(np.zeros(2), nu_max) == 0.0
    assert input_barrier(np.array([1.999999, 0.0]), nu_max) > 1e5
    values, _ = input_barrier_and_gradient(np.array([[2.0, 0.0], [0.1, -0.1]]), nu_max)
    assert np.isinf(values[0]) and 0 < values[1] < 1


def test_generic_barriers_on_autodiff_and_symbolic():
    x = np.array([1.2, 0.1, np.log(0.08), 0.3])
    x_ad = InitializeAutoDiff(x).reshape(-1)
    value = state_barrier(x_ad, X_DESIRED, PARAMS)
    assert isinstance(value, AutoDiffXd)
    float_value, float_gradient = state_barrier_and_gradient(x[None], X_DESIRED, PARAMS)
    assert value.value() == pytest.approx(float_value[0])
    np.testing.assert_allclose(value.derivatives(), float_gradient[0], rtol=1e-9)
    xbar, ybar = Variable("xbar"), Variable("ybar")
    expression = constraint_L1(Expression(xbar), Expression(ybar), PARAMS)
    symbolic = Evaluate(np.array([expression]), {xbar: 1.2, ybar: 0.1})[0, 0]
    assert symbolic == pytest.approx(constraint_L1(1.2, 0.1, PARAMS))
    sigma_bar = Variable("sigma_bar")
    expression = constraint_L2(Expression(sigma_bar), PARAMS)
    symbolic = Evaluate(np.array([expression]), {sigma_bar: np.log(0.08)})[0, 0]
    assert symbolic == pytest.approx(constraint_L2(np.log(0.08), PARAMS))


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("gamma", {"gamma": (0.0, 0.3)}),
        ("delta", {"delta": -1.0}),
        ("area_bounds", {"area_bounds": (1.0, 0.5)}),
        ("fov_bounds", {"fov_bounds": (1.0, -1.0, -1.0, 1.0)}),
    ],
)
def test_bad_params_are_rejected(field, kwargs):
    with pytest.raises(ValueError, match=field):
        StateBarrierParams(**kwargs)


def test_infeasible_desired_state_is_rejected():
    bad = X_DESIRED.copy()
    bad[0] = 10.0
    with pytest.raises(ValueError, match="x_desired"):
        state_barrier_and_gradient(X_DESIRED[None], bad, PARAMS)


def test_a_non_finite_state_is_outside_the_barriers():
    """The float barriers promise inf outside the constraint set: a NaN or
    infinite component is outside, with a zero gradient."""
    params = StateBarrierParams()
    x_des = np.array([0.0, 0.0, np.log(0.5), 0.0])
    states = np.array(
        [
            [np.nan, 0.0, np.log(0.5), 0.0],
            [0.0, 0.0, np.log(0.5), np.nan],
            [0.0, 0.0, np.inf, 0.0],
            [0.0, 0.0, np.log(0.5), 0.1],
        ]
    )
    value, gradient = state_barrier_and_gradient(states, x_des, params)
    np.testing.assert_array_equal(value[:3], np.inf)
    assert np.isfinite(value[3])
    np.testing.assert_array_equal(gradient[:3], 0.0)
    assert state_barrier(states[1], x_des, params) == np.inf
    assert bump(np.nan) == 0.0 and bump(np.inf) == 1.0
    assert input_barrier(np.full(6, np.nan), np.ones(6)) == np.inf
    with pytest.raises(ValueError, match="x_desired must be finite"):
        state_barrier_and_gradient(states, [0.0, 0.0, np.log(0.5), np.nan], params)
