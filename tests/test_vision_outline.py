"""The outline: orientation, arc lengths, area and centroid; the layout rule."""

import ast
import pathlib

import numpy as np
import pytest

from model.polygon import area_centroid, signed_area
from vision.outline import Outline
from vision.resampling import polygon_from_outline

# An L-shaped hexagon, turning with positive signed area: area 3, area
# centroid (5/6, 5/6) (two unit squares and a 1 x 1 corner).
L_SHAPE = np.array(
    [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]]
)


def test_outline_area_centroid_and_arc_lengths():
    outline = Outline(L_SHAPE)
    assert outline.area == pytest.approx(3.0)
    np.testing.assert_allclose(outline.centroid, [5.0 / 6.0, 5.0 / 6.0])
    np.testing.assert_allclose(outline.centroid, area_centroid(L_SHAPE))
    assert outline.perimeter == pytest.approx(8.0)
    np.testing.assert_allclose(
        outline.at([0.0, 1.0, 2.5, 8.0]),
        [[0.0, 0.0], [1.0, 0.0], [2.0, 0.5], [0.0, 0.0]],
    )


def test_a_clockwise_outline_is_reversed_about_its_first_vertex():
    clockwise = L_SHAPE[::-1]
    outline = Outline(clockwise)
    assert outline.area == pytest.approx(3.0)
    assert signed_area(outline.points) > 0
    np.testing.assert_array_equal(outline.points[0], clockwise[0])
    np.testing.assert_array_equal(outline.points[1:], clockwise[:0:-1])


@pytest.mark.parametrize(
    "points, match",
    [
        ([[0.0, 0.0], [1.0, 0.0]], "at least 3"),
        ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], "degenerate"),
        ([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]], "non-finite"),
    ],
)
def test_bad_outlines_raise(points, match):
    with pytest.raises(ValueError, match=match):
        Outline(points)


def test_resampled_polygon_turns_positively_about_the_anchor():
    vertices, anchor = polygon_from_outline(L_SHAPE, 8)
    assert vertices.shape == (8, 2)
    assert signed_area(vertices) > 0
    # The reference rule's anchor: the ray from the centroid along +x
    # leaves the region at x = 2.
    np.testing.assert_allclose(anchor, [2.0, 5.0 / 6.0])
    # Vertices 0 and 1 at arc lengths anchor -/+ P / (2N) = -/+ 0.5.
    np.testing.assert_allclose(vertices[:2], [[2.0, 1.0 / 3.0], [5.0 / 3.0, 1.0]])


def _imported_packages(path: pathlib.Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield node.module.split(".")[0]


def test_vision_imports_only_the_model_and_libraries():
    root = pathlib.Path(__file__).resolve().parents[1] / "vision"
    allowed = {"model", "vision", "numpy", "scipy", "cv2", "pydrake"}
    allowed |= {"copy", "dataclasses", "functools", "math", "pathlib"}
    for path in sorted(root.glob("*.py")):
        assert set(_imported_packages(path)) <= allowed, path.name
    for path in sorted(root.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module.startswith("pydrake"):
                assert not node.module.startswith("pydrake.systems.framework")
