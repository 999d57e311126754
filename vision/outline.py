"""The region's outline: from a binary mask to a closed polygon.

:func:`region_outline` takes the largest outer contour of the mask
(``cv2.findContours``, ``RETR_EXTERNAL``). Contour points are the centres
of the region's boundary pixels, inside the true edge by half a pixel along
the axis closest to the edge normal; each is moved out by ``0.5 max(|n_x|,
|n_y|)`` mask pixels (a miter offset), which removes that bias.

:class:`Outline` holds a closed outline, oriented to positive signed area,
with its area, and its arc lengths and area centroid computed on first use
(model/polygon.py's, by their float fast paths in model/fast_polygon.py).
"""

import cv2
import numpy as np

from model._jit import njit
from model.fast_polygon import (
    fast_area_centroid,
    fast_area_terms,
    fast_centroid_of_terms,
    fast_offset_polygon,
)

__all__ = [
    "Outline",
    "approximated_points",
    "contour_outline",
    "largest_contour",
    "region_outline",
]


# Outline's attributes made on first use: the points closed (K + 1, 2),
# each segment's vector (K, 2), the arc length at each closed point (K + 1,),
# the perimeter, and each segment's squared length, at least 1e-300 (K,).
_ARC_ATTRIBUTES = ("closed", "segment", "cumulative", "perimeter", "squared")


@njit
def _arc_arrays(points):
    """The closed points, each segment's vector, the arc length at each
    closed point (a running sum of the segments' ``np.hypot``) and each
    segment's squared length (at least 1e-300) of ``(K, 2)`` points,
    compiled with the numpy forms' operations
    (tests/test_compiled_kernels.py)."""
    K = points.shape[0]
    closed = np.empty((K + 1, 2))
    closed[:K] = points
    closed[K] = points[0]
    segment = np.empty((K, 2))
    cumulative = np.empty(K + 1)
    squared = np.empty(K)
    cumulative[0] = 0.0
    total = 0.0
    for k in range(K):
        dx = closed[k + 1, 0] - closed[k, 0]
        dy = closed[k + 1, 1] - closed[k, 1]
        segment[k, 0], segment[k, 1] = dx, dy
        total += np.hypot(dx, dy)
        cumulative[k + 1] = total
        length = dx * dx + dy * dy
        squared[k] = length if length >= 1e-300 else 1e-300
    return closed, segment, cumulative, squared


class Outline:
    """A closed outline with its arc lengths, area and area centroid.

    Args:
        points: ``(K, 2)`` vertices, K >= 3, oriented to positive signed
            area here (reversed about the first vertex if needed).

    Raises:
        ValueError: for fewer than 3 vertices, a non-finite coordinate or a
            degenerate outline (area not above ``model.polygon.MIN_AREA``).
    """

    def __init__(self, points):
        points = np.asarray(points, dtype=float)
        area, terms = fast_area_terms(points)
        if area < 0:
            points = np.concatenate([points[:1], points[:0:-1]])
            area = -area
            self.centroid = fast_area_centroid(points)
        elif terms is None:
            fast_area_centroid(points)  # raises: degenerate
        else:
            self._terms = terms  # the centroid's, made on first use
        self.points = points
        self.area = area

    def __getattr__(self, name):
        # The centroid and the arc-length arrays, made on first use (a
        # window-cut region's polygon, vision/window_polygon.py, needs only
        # the points); then plain attributes.
        if name == "centroid" and "_terms" in self.__dict__:
            self.centroid = fast_centroid_of_terms(self.__dict__.pop("_terms"))
            return self.centroid
        points = self.__dict__.get("points")
        if name not in _ARC_ATTRIBUTES or points is None:
            raise AttributeError(
                f"'{type(self).__name__}' object has no attribute '{name}'"
            )
        self.closed, self.segment, self.cumulative, self.squared = _arc_arrays(points)
        self.perimeter = float(self.cumulative[-1])
        return self.__dict__[name]

    @property
    def start(self) -> np.ndarray:
        """``(K, 2)`` the start of each segment (the points)."""
        return self.closed[:-1]

    def at(self, arcs):
        """The ``(..., 2)`` points at arc lengths ``arcs`` (modulo P)."""
        arcs = np.mod(arcs, self.perimeter)
        out = np.empty((*np.shape(arcs), 2))
        out[..., 0] = np.interp(arcs, self.cumulative, self.closed[:, 0])
        out[..., 1] = np.interp(arcs, self.cumulative, self.closed[:, 1])
        return out


def largest_contour(mask):
    """The mask's largest outer contour (``cv2.findContours``,
    ``RETR_EXTERNAL``, by ``cv2.contourArea``), or None for none.

    Args:
        mask: a binary ``(h, w)`` uint8 mask (nonzero inside).

    Returns:
        The ``(K, 1, 2)`` int32 contour in mask pixels, or None.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    if len(contours) == 1:  # the usual case: no area to compare
        return contours[0]
    return max(contours, key=cv2.contourArea)


def approximated_points(contour, approximation: float = 1.0):
    """A contour's vertices as continuous pixel coordinates, straightened
    and with positive signed area.

    Args:
        contour: ``(K, 1, 2)`` int32 contour of :func:`largest_contour`.
        approximation: as :func:`region_outline`.

    Returns:
        ``(K', 2)`` pixel centres of the ``cv2.approxPolyDP`` vertices
        (all of them for ``approximation`` 0), or None for fewer than 3.
    """
    if approximation > 0:
        contour = cv2.approxPolyDP(contour, approximation, closed=True)
    if contour.shape[0] < 3:
        return None
    points = contour[:, 0, :].astype(float) + 0.5
    if cv2.contourArea(contour, oriented=True) < 0:
        points = points[::-1]
    return points


def contour_outline(contour, shape, downsample: int = 1, approximation: float = 1.0):
    """A contour's outline, corrected to the region's true edge.

    Args:
        contour: ``(K, 1, 2)`` int32 contour of :func:`largest_contour`.
        shape: ``(h, w)`` of the mask it was found in.
        downsample, approximation: as :func:`region_outline`.

    Returns:
        As :func:`region_outline`.
    """
    height, width = shape
    x, y, w, h = cv2.boundingRect(contour)
    touches = x == 0 or y == 0 or x + w == width or y + h == height
    points = approximated_points(contour, approximation)
    if points is None:
        return None
    # Every edge moves out by its pixel centres' bias, 0.5 max(|n_x|, |n_y|).
    return fast_offset_polygon(points, -1.0, None, float(downsample)), touches


def region_outline(mask, downsample: int = 1, approximation: float = 1.0):
    """The largest region's outline, corrected to its true edge.

    :func:`largest_contour` then :func:`contour_outline`.

    Args:
        mask: a binary ``(h, w)`` uint8 mask (nonzero inside).
        downsample: the mask's resolution divisor: outline points are
            returned in pixels of the full image.
        approximation: ``cv2.approxPolyDP`` tolerance, which straightens
            the pixel staircase so that arc lengths are those of the edge
            (0 for none) [mask px].

    Returns:
        ``None`` if no region of 3 vertices or more is found, else
        ``(outline, touches)``: ``(K, 2)`` continuous pixel coordinates
        with positive signed area, and whether the region touches the
        image border.
    """
    contour = largest_contour(mask)
    if contour is None:
        return None
    return contour_outline(contour, mask.shape, downsample, approximation)
