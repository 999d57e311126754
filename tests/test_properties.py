"""Property tests: any input gives a finite output or a clear error.

For the model's public functions and the extractor's ``process``: an input
either gives finite values (the float barriers: finite or ``+inf``, their
documented value outside the constraint set) or raises ``ValueError`` or
``TypeError`` with a message, never a NaN, another exception type or a
floating-point warning (overflow, division by zero and invalid operations
are errors here; underflow to zero is not).
"""

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from model import barriers, moments, polygon
from model._validation import MAX_NORMALIZED_COORDINATE
from model.camera import CameraIntrinsics
from model.interaction import point_interaction_matrix, stacked_interaction_matrix
from vision.rendering import GRASS_RGB, TARGET_RGB
from vision.tracking import ContourFeatureTracker, ExtractorConfig

SETTINGS = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)

# Anything a float can be, weighted towards the model's range.
any_float = st.one_of(
    st.floats(-2.0, 2.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e155, -1e155, 1e3, math.nan, math.inf]),
)
points = st.integers(0, 9).flatmap(
    lambda n: st.lists(st.tuples(any_float, any_float), min_size=n, max_size=n)
)


def _call(function, *args):
    """The function's result, with every floating-point warning an error;
    None if it raised ``ValueError`` or ``TypeError`` with a message."""
    with warnings.catch_warnings(), np.errstate(all="raise", under="ignore"):
        warnings.simplefilter("error")
        try:
            return function(*args)
        except (ValueError, TypeError) as error:
            assert str(error), f"{type(error).__name__} without a message"
            return None


def _finite(value):
    return np.all(np.isfinite(np.asarray(value, dtype=float)))


POLYGON_FUNCTIONS = [
    polygon.signed_area,
    polygon.polygon_area,
    polygon.area_centroid,
    polygon.angle_terms,
    polygon.polygon_state,
    polygon.polygon_state_gradient,
    polygon.area_tolerance,
    polygon.is_simple_polygon,
    moments.polygon_moments,
    stacked_interaction_matrix,
]


@pytest.mark.parametrize("function", POLYGON_FUNCTIONS, ids=lambda f: f.__name__)
@SETTINGS
@given(s=points)
def test_polygon_functions_give_finite_values_or_a_clear_error(function, s):
    result = _call(function, np.array(s, dtype=float).reshape(-1, 2))
    if result is not None:
        assert _finite(result), result


@pytest.mark.parametrize(
    "function",
    [
        polygon.feature_interaction_matrix,
        polygon.paper_feature_interaction_matrix,
        polygon.exact_feature_interaction_matrix_by_chain_rule,
    ],
    ids=lambda f: f.__name__,
)
@SETTINGS
@given(s=points, Z=any_float)
def test_interaction_matrices_give_finite_values_or_a_clear_error(function, s, Z):
    result = _call(function, np.array(s, dtype=float).reshape(-1, 2), Z)
    if result is not None:
        assert _finite(result), result


@SETTINGS
@given(x=any_float, y=any_float, Z=any_float)
def test_point_interaction_matrix_is_finite_or_refused(x, y, Z):
    # It checks the depth only: the coordinates of one point are the
    # caller's (stacked_interaction_matrix checks them).
    result = _call(point_interaction_matrix, x, y, Z)
    if result is not None and all(abs(v) <= MAX_NORMALIZED_COORDINATE for v in (x, y)):
        assert _finite(result)


@SETTINGS
@given(s=points, depth=any_float, area=any_float)
def test_moment_features_give_finite_values_or_a_clear_error(s, depth, area):
    result = _call(
        moments.moment_features, np.array(s, dtype=float).reshape(-1, 2), depth, area
    )
    if result is not None:
        assert _finite(result), result


def test_complex_and_non_numeric_points_are_refused():
    for bad in (
        np.array([[0, 0], [1, 0], [0, 1j]]),
        [["a", "b"]] * 3,
        [[True] * 2] * 3,
    ):
        assert _call(polygon.polygon_state, bad) is None
    assert _call(moments.moment_features, [[0, 0], [1, 0], [0, 1]], 1.0, 1j) is None


# The barriers take states of the model's range: a centroid within
# MAX_NORMALIZED_COORDINATE, a log-area within +-300 (exp(x~_3) and the
# curvature's square of it stay floats), and NaN or inf in any component.
state_component = st.one_of(
    st.floats(-3.0, 3.0),
    st.floats(-MAX_NORMALIZED_COORDINATE, MAX_NORMALIZED_COORDINATE),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)
log_area = st.one_of(
    st.floats(-5.0, 3.0),
    st.floats(-300.0, 300.0),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)
states = st.lists(
    st.tuples(state_component, state_component, log_area, state_component),
    min_size=1,
    max_size=5,
)
PARAMS = barriers.StateBarrierParams()
X_DESIRED = np.array([0.0, 0.0, math.log(0.5), 0.0])


@SETTINGS
@given(x=states)
def test_state_barriers_are_finite_or_inf_never_nan(x):
    x = np.array(x, dtype=float)
    for function in (barriers.state_barrier_and_gradient,):
        value, gradient = _call(function, x, X_DESIRED, PARAMS)
        assert not np.any(np.isnan(value)) and np.all(value > -np.inf)
        assert _finite(gradient)
    b, db = _call(barriers.barrier_sum_and_gradient, x, PARAMS)
    assert not np.any(np.isnan(b)) and _finite(db)
    assert _finite(_call(barriers.state_barrier_curvature, x, PARAMS))
    for row in x:
        value = _call(barriers.state_barrier, row, X_DESIRED, PARAMS)
        assert not np.isnan(value)
        if not np.all(np.isfinite(row)):
            assert value == np.inf


@SETTINGS
@given(
    nu=st.lists(
        st.one_of(st.floats(-10.0, 10.0), st.sampled_from([math.nan, math.inf])),
        min_size=6,
        max_size=6,
    ),
    nu_max=st.lists(st.floats(0.1, 10.0), min_size=6, max_size=6),
)
def test_input_barriers_are_finite_or_inf_never_nan(nu, nu_max):
    nu = np.array(nu)
    value, gradient = _call(barriers.input_barrier_and_gradient, nu, nu_max)
    assert not np.any(np.isnan(value)) and _finite(gradient)
    assert _finite(_call(barriers.input_barrier_hessian, nu, nu_max))
    if not np.all(np.isfinite(nu)):
        assert _call(barriers.input_barrier, nu, nu_max) == np.inf


@SETTINGS
@given(rho=st.one_of(st.floats(allow_nan=True), st.floats(-2.0, 2.0)))
def test_bump_is_a_finite_value_in_0_1(rho):
    for value in (
        _call(barriers.bump, rho),
        _call(barriers.bump_and_derivative, rho)[0],
    ):
        assert 0.0 <= float(value) <= 1.0


# A small camera keeps the extractor's examples fast.
SMALL = CameraIntrinsics(width=96, height=64, fx=60.0, fy=60.0, cx=48.0, cy=32.0)


@st.composite
def images(draw):
    """Noise, a target-coloured rectangle on grass, or both."""
    image = np.empty((SMALL.height, SMALL.width, 3), np.uint8)
    image[:] = GRASS_RGB
    x0, y0 = draw(st.integers(-20, SMALL.width)), draw(st.integers(-20, SMALL.height))
    w, h = draw(st.integers(0, 80)), draw(st.integers(0, 60))
    image[max(y0, 0) : max(y0 + h, 0), max(x0, 0) : max(x0 + w, 0)] = TARGET_RGB
    fraction = draw(st.sampled_from([0.0, 0.0, 0.2, 0.5, 1.0]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    noisy = rng.random(image.shape[:2]) < fraction
    image[noisy] = rng.integers(0, 256, (int(noisy.sum()), 3))
    return image


angle = st.one_of(
    st.floats(-0.5, 0.5), st.sampled_from([0.0, 1.5, math.nan, math.inf, 1e300])
)
altitude = st.one_of(
    st.floats(0.5, 50.0), st.sampled_from([0.0, -1.0, 1e-300, math.nan, math.inf])
)
time = st.one_of(st.floats(0.0, 100.0), st.sampled_from([math.nan, -math.inf, 1e300]))


@settings(max_examples=60, deadline=None)
@given(
    frames=st.lists(
        st.tuples(images(), angle, angle, altitude, time), min_size=1, max_size=3
    )
)
def test_extractor_frames_are_finite_or_refused(frames):
    tracker = ContourFeatureTracker(ExtractorConfig(num_vertices=6), SMALL)
    for image, roll, pitch, height, t in frames:
        frame = _call(tracker.process, image, roll, pitch, height, t)
        if frame is None:
            continue
        for value in (
            frame.vertices,
            frame.state,
            frame.depth,
            frame.target_motion,
            frame.time,
        ):
            assert _finite(value), frame
