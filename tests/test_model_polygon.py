"""The polygon state, its gradient and g(x~; s) against their definitions."""

import numpy as np
import pytest
from conftest import random_polygon
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.symbolic import Evaluate, Expression, Jacobian, Variable

from model.interaction import stacked_interaction_matrix
from model.polygon import (
    MIN_AREA,
    TAN_DENOMINATOR_TOLERANCE,
    area_centroid,
    area_tolerance,
    exact_feature_interaction_matrix_by_chain_rule,
    feature_interaction_matrix,
    is_simple_polygon,
    paper_feature_interaction_matrix,
    polygon_state,
    polygon_state_gradient,
    signed_area,
)

Z = 2.5


def _central_difference(f, s, h=1e-6):
    flat = s.reshape(-1)
    columns = []
    for i in range(flat.size):
        plus, minus = flat.copy(), flat.copy()
        plus[i] += h
        minus[i] -= h
        columns.append((f(plus.reshape(s.shape)) - f(minus.reshape(s.shape))) / (2 * h))
    return np.stack(columns, axis=-1)


def test_square_by_hand():
    s = np.array([[0.1, 0.1], [0.1, -0.1], [-0.1, -0.1], [-0.1, 0.1]])
    # E1 = 0.2 - 0, E2 = 0 -> tan(a) = 0; area 0.04, clockwise in (x, y).
    np.testing.assert_allclose(polygon_state(s), [0, 0, np.log(0.04), 0], atol=1e-15)
    assert signed_area(s) == pytest.approx(-0.04)
    np.testing.assert_allclose(area_centroid(s), [0, 0], atol=1e-15)


@pytest.mark.parametrize("N", [3, 4, 5, 8])
@pytest.mark.parametrize("clockwise", [False, True])
def test_gradient_and_g_match_symbolic_jacobian(rng, N, clockwise):
    s = random_polygon(rng, N, clockwise)
    variables = np.array([Variable(f"s{i}") for i in range(2 * N)])
    s_sym = np.array([Expression(v) for v in variables]).reshape(N, 2)
    env = dict(zip(variables, s.reshape(-1), strict=True))
    # Drake's symbolic arithmetic leaves numpy's floating-point flags set
    # (a NaN branch of d|x|/dx); nothing here is evaluated at it.
    with np.errstate(invalid="ignore"):
        state_sym = polygon_state(s_sym)
        gradient_sym = Evaluate(Jacobian(state_sym, variables), env)
    np.testing.assert_allclose(polygon_state_gradient(s), gradient_sym, atol=1e-10)
    np.testing.assert_allclose(
        polygon_state(s), Evaluate(state_sym, env).reshape(-1), atol=1e-12
    )
    g_sym = gradient_sym @ stacked_interaction_matrix(s, Z)
    np.testing.assert_allclose(feature_interaction_matrix(s, Z), g_sym, atol=1e-10)


@pytest.mark.parametrize("N", [3, 7, 16, 64])
@pytest.mark.parametrize("clockwise", [False, True])
def test_gradient_and_g_match_finite_differences(rng, N, clockwise):
    s = random_polygon(rng, N, clockwise)
    numeric = _central_difference(polygon_state, s)
    np.testing.assert_allclose(polygon_state_gradient(s), numeric, atol=1e-6)
    g = feature_interaction_matrix(s, Z)
    np.testing.assert_allclose(
        g, exact_feature_interaction_matrix_by_chain_rule(s, Z), atol=1e-10
    )
    # g predicts the state's change along a small camera motion.
    nu = rng.normal(size=6) * 0.2
    h = 1e-6
    L = stacked_interaction_matrix(s, Z)
    ds = (L @ nu).reshape(s.shape)
    x_dot = (polygon_state(s + h * ds) - polygon_state(s - h * ds)) / (2 * h)
    np.testing.assert_allclose(g @ nu, x_dot, atol=1e-6)


def test_functions_are_scalar_generic_on_autodiff(rng):
    s = random_polygon(rng, 6)
    s_ad = InitializeAutoDiff(s.reshape(-1)).reshape(6, 2)
    state = polygon_state(s_ad)
    assert isinstance(state[0], AutoDiffXd)
    np.testing.assert_allclose(ExtractGradient(state), polygon_state_gradient(s))
    g = feature_interaction_matrix(s_ad, Z)
    values = np.vectorize(lambda a: a.value())(g)
    np.testing.assert_allclose(values, feature_interaction_matrix(s, Z))


def test_cyclic_shift_and_reversal(rng):
    s = random_polygon(rng, 9)
    state = polygon_state(s)
    for k in range(1, 9):
        shifted = np.roll(s, k, axis=0)
        # Centroid and area do not depend on where the list starts.
        np.testing.assert_allclose(polygon_state(shifted)[:3], state[:3])
        # Keeping the same two reference vertices first keeps tan(a).
        back = np.roll(shifted, -k, axis=0)
        np.testing.assert_allclose(polygon_state(back), state)
    # Reversal with the reference pair first, swapped: v1, v0, v8, ..., v2.
    reversed_s = np.roll(s[::-1], 2, axis=0)
    np.testing.assert_array_equal(reversed_s[:2], s[[1, 0]])
    np.testing.assert_allclose(polygon_state(reversed_s), state)
    assert signed_area(reversed_s) == pytest.approx(-signed_area(s))
    # Choosing other reference vertices changes the angle feature.
    assert polygon_state(np.roll(s, 3, axis=0))[3] != pytest.approx(state[3])


def test_paper_matrix_differs_in_row_three_only(rng):
    s = random_polygon(rng, 8)
    exact = feature_interaction_matrix(s, Z)
    paper = paper_feature_interaction_matrix(s, Z)
    np.testing.assert_array_equal(np.delete(paper, 2, axis=0), np.delete(exact, 2, 0))
    np.testing.assert_array_equal(paper[2, [0, 1, 2, 5]], exact[2, [0, 1, 2, 5]])
    # The printed entries are 18 A times the exact ones (A the signed area):
    # for this polygon, about 18 * 0.2 = 3.6 times too large.
    ratio = paper[2, 3:5] / exact[2, 3:5]
    np.testing.assert_allclose(ratio, 18 * signed_area(s), rtol=1e-12)
    assert abs(ratio[0] - 1.0) > 0.5


@pytest.mark.parametrize(
    "s, message",
    [
        (np.zeros((2, 2)), "at least 3"),
        (np.array([[0, 0], [1, np.nan], [0, 1.0]]), "non-finite"),
        (np.array([[0, 0], [1, 1], [2, 2.0]]), "degenerate"),
        (np.array([[0, 0], [1, np.inf], [0, 1.0]]), "non-finite"),
    ],
)
def test_bad_polygons_are_rejected(s, message):
    with pytest.raises(ValueError, match=message):
        polygon_state(s)
    with pytest.raises(ValueError, match=message):
        feature_interaction_matrix(s, Z)


def test_singular_angle_is_rejected():
    # x_1 + x_2 - 2 xbar = 0: vertices 0 and 1 symmetric about the centroid.
    s = np.array([[0.1, 0.2], [-0.1, 0.2], [-0.1, -0.2], [0.1, -0.2]])
    with pytest.raises(ValueError, match="TAN_DENOMINATOR_TOLERANCE"):
        polygon_state(s)
    with pytest.raises(ValueError, match="singular"):
        feature_interaction_matrix(s, Z)
    # Just beyond the tolerance, it is accepted.
    s[0, 0] += 2.5 * TAN_DENOMINATOR_TOLERANCE
    assert np.isfinite(polygon_state(s)).all()


def test_tiny_polygon_is_degenerate():
    s = np.array([[0.0, 0.0], [1e-6, 0.0], [0.0, 1e-6]])
    assert abs(signed_area(s)) < MIN_AREA
    with pytest.raises(ValueError, match="MIN_AREA"):
        polygon_state(s)


@pytest.mark.parametrize("Z_bad", [0.0, -2.0, np.nan])
def test_bad_depth_is_rejected(rng, Z_bad):
    with pytest.raises(ValueError, match="Z"):
        feature_interaction_matrix(random_polygon(rng, 5), Z_bad)


def test_collinear_points_far_out_are_degenerate():
    # Rounding of the shoelace sum at |s| = 1e3 left an area above MIN_AREA.
    s = np.array([[1e3, 1e3], [2e3, 2e3], [3e3, 3e3 + 1e-9]])
    assert abs(signed_area(s)) > MIN_AREA
    assert area_tolerance(s) == pytest.approx(MIN_AREA * 9e6)
    with pytest.raises(ValueError, match="degenerate"):
        polygon_state(s)
    # At unit scale the tolerance is MIN_AREA itself.
    assert area_tolerance(random_polygon(np.random.default_rng(0), 5)) == MIN_AREA


@pytest.mark.parametrize(
    "s, error, message",
    [
        (np.array([[0, 0], [1, 0], [0, 1j]]), TypeError, "complex"),
        ([["0", "0"], ["1", "0"], ["0", "1"]], TypeError, "real numbers"),
        (np.array([[0, 0], [1e155, 0], [0, 1e155]]), ValueError, "1e\\+155"),
    ],
)
def test_complex_text_and_huge_coordinates_are_refused(s, error, message):
    with pytest.raises(error, match=message):
        polygon_state(s)


def test_self_intersecting_polygons_are_degenerate(rng):
    bowtie = np.array([[0.2, 0.1], [0.2, -0.1], [-0.2, 0.15], [-0.2, -0.1]])
    assert not is_simple_polygon(bowtie)
    with pytest.raises(ValueError, match="not simple"):
        polygon_state(bowtie)
    with pytest.raises(ValueError, match="not simple"):
        polygon_state_gradient(bowtie)
    # A fold-back along one line and a vertex touching an edge meet too.
    folded = np.array([[0.0, 0.0], [0.2, 0.0], [0.1, 0.0], [0.1, 0.2]])
    touching = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.4], [0.2, 0.0], [0.0, 0.4]])
    assert not is_simple_polygon(folded) and not is_simple_polygon(touching)
    # Swapping two vertices of a convex polygon makes it cross itself.
    crossing = 0
    for _ in range(200):
        s = random_polygon(rng, 8)
        assert is_simple_polygon(s)
        i = rng.integers(2, 8)
        swapped = s.copy()
        swapped[[1, i]] = swapped[[i, 1]]
        if not is_simple_polygon(swapped):
            crossing += 1
            with pytest.raises(ValueError, match="not simple"):
                polygon_state(swapped)
    assert crossing > 100
