"""Polygon clipping: half-spaces and boxes against areas known in closed form."""

import numpy as np
import pytest

from model.clipping import clip_polygon_to_box, clip_polygon_to_half_space
from model.polygon import signed_area

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])


def test_half_space_cuts_a_square_and_keeps_its_orientation():
    clipped = clip_polygon_to_half_space(SQUARE, 1.5 - SQUARE[:, 0])
    assert signed_area(clipped) == pytest.approx(3.0)
    np.testing.assert_allclose(
        clipped, [[0.0, 0.0], [1.5, 0.0], [1.5, 2.0], [0.0, 2.0]]
    )
    # Reversed input, reversed output: the orientation is the input's.
    reversed_clip = clip_polygon_to_half_space(SQUARE[::-1], 1.5 - SQUARE[::-1, 0])
    assert signed_area(reversed_clip) == pytest.approx(-3.0)


def test_inside_and_outside_half_spaces():
    inside = clip_polygon_to_half_space(SQUARE, SQUARE[:, 0] + 1.0)
    np.testing.assert_array_equal(inside, SQUARE)
    outside = clip_polygon_to_half_space(SQUARE, SQUARE[:, 0] - 5.0)
    assert outside.shape == (0, 2)
    empty = clip_polygon_to_half_space(np.zeros((0, 3)), np.zeros(0))
    assert empty.shape == (0, 3)


def test_a_vertex_on_the_boundary_counts_as_inside():
    triangle = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    clipped = clip_polygon_to_half_space(triangle, 1.0 - triangle[:, 0])
    assert signed_area(clipped) == pytest.approx(0.5)
    assert np.all(clipped[:, 0] <= 1.0)
    assert any(np.array_equal(p, [1.0, 1.0]) for p in clipped)


def test_three_dimensional_points_clip_to_a_near_plane():
    # A tilted quadrilateral crossing z = 1: the part with z >= 1 remains.
    quad = np.array(
        [[0.0, 0.0, 0.0], [1.0, 0.0, 2.0], [1.0, 1.0, 2.0], [0.0, 1.0, 0.0]]
    )
    clipped = clip_polygon_to_half_space(quad, quad[:, 2] - 1.0)
    assert clipped.shape == (4, 3)
    np.testing.assert_allclose(clipped[:, 2].min(), 1.0)
    assert signed_area(clipped[:, :2]) == pytest.approx(0.5)


def test_box_clips_a_triangle_and_a_box_inside_it():
    triangle = np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]])
    boxed = clip_polygon_to_box(triangle, (0.0, 0.0), (1.0, 1.0))
    # The unit box lies inside the triangle (x + y <= 2 there).
    assert signed_area(boxed) == pytest.approx(1.0)
    corner = clip_polygon_to_box(triangle, (0.5, 0.5), (2.0, 2.0))
    # The box [0.5, 2]^2 cut by x + y <= 2: a triangle of legs 1.
    assert signed_area(corner) == pytest.approx(0.5)
    assert clip_polygon_to_box(SQUARE, (5.0, 5.0), (6.0, 6.0)).shape == (0, 2)


def test_mismatched_shapes_raise():
    with pytest.raises(ValueError, match="signed_distance"):
        clip_polygon_to_half_space(SQUARE, np.zeros(3))
    with pytest.raises(ValueError, match="points"):
        clip_polygon_to_half_space(np.zeros(4), np.zeros(4))
