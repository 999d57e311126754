"""The region's outline: from a binary mask to a closed polygon.

:func:`largest_contour` takes the largest outer contour of the mask
(``cv2.findContours``, ``RETR_EXTERNAL``): the centres of the region's
boundary pixels. Two outlines are made of it:

- **Sub-pixel** (:func:`subpixel_outline`, the default): each boundary
  pixel's edge point is where the segmentation score crosses its threshold
  between that pixel and its neighbour outside, along the axis closest to
  the contour's normal, by linear interpolation of the two pixels' scores
  (the edge crossings of marching squares). The image's anti-aliasing
  puts the edge between pixels, so the outline moves continuously with
  the scene: a shift of a hundredth of a pixel moves it by about that,
  where a pixel outline jumps by a pixel here and there, and its vertex
  choices with it. One edge point is kept every ``outline_spacing``
  rows (where the edge runs up the image) or columns (across it), and the
  ends of each stretch along the image border.
- **Pixel** (:func:`region_outline`, :func:`contour_outline`): the
  contour's ``cv2.approxPolyDP`` vertices, moved out by ``0.5 max(|n_x|,
  |n_y|)`` mask pixels (a miter offset), which removes the half-pixel bias
  of pixel centres.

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
    "subpixel_outline",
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


@njit
def _block_score(pixels, i, j, d, plus, minus):
    """The mean of ``pixels[..., plus] - pixels[..., minus]`` over the
    ``d x d`` block of mask pixel ``(row i, column j)``."""
    total = 0
    for y in range(d * i, d * i + d):
        for x in range(d * j, d * j + d):
            total += np.int32(pixels[y, x, plus]) - np.int32(pixels[y, x, minus])
    return total / (d * d)


@njit
def _subpixel_points(contour, pixels, d, plus, minus, level, height, width, spacing):
    """The sub-pixel edge points of a ``(K, 2)`` int32 ``CHAIN_APPROX_SIMPLE``
    contour in an ``(height, width)`` mask of ``pixels`` at ``1/d``
    resolution, in continuous pixels of the full image (see
    :func:`subpixel_outline`)."""
    K = contour.shape[0]
    # Every boundary pixel: the compressed runs are rows, columns and
    # diagonals, one pixel a step.
    count = 0
    for k in range(K):
        a, b = contour[k], contour[(k + 1) % K]
        count += max(max(abs(b[0] - a[0]), abs(b[1] - a[1])), 1)
    dense = np.empty((count, 2), np.int64)
    n = 0
    for k in range(K):
        a, b = contour[k], contour[(k + 1) % K]
        steps = max(max(abs(b[0] - a[0]), abs(b[1] - a[1])), 1)
        sx, sy = np.sign(b[0] - a[0]), np.sign(b[1] - a[1])
        for i in range(steps):
            dense[n, 0], dense[n, 1] = a[0] + sx * i, a[1] + sy * i
            n += 1
    twice_area = 0
    for k in range(count):
        p, q = dense[k], dense[(k + 1) % count]
        twice_area += p[0] * q[1] - q[0] * p[1]
    orientation = 1 if twice_area >= 0 else -1
    points = np.empty((count, 2))
    keep = np.zeros(count, np.bool_)
    border = np.zeros(count, np.bool_)
    for k in range(count):
        x, y = dense[k, 0], dense[k, 1]
        before, after = dense[k - 1], dense[(k + 1) % count]
        # The outward normal of a positive-area outline is (t_y, -t_x).
        nx = orientation * (after[1] - before[1])
        ny = -orientation * (after[0] - before[0])
        sx, sy = 0, 0
        if abs(nx) >= abs(ny) and nx != 0:
            sx = 1 if nx > 0 else -1
        elif ny != 0:
            sy = 1 if ny > 0 else -1
        t = 0.0
        if sx != 0 or sy != 0:
            qx, qy = x + sx, y + sy
            if qx < 0 or qy < 0 or qx >= width or qy >= height:
                border[k] = True
            else:
                inside = _block_score(pixels, y, x, d, plus, minus)
                outside = _block_score(pixels, qy, qx, d, plus, minus)
                t = 0.5
                if inside > outside:
                    t = min(max((inside - level) / (inside - outside), 0.0), 1.0)
        if border[k]:
            # On the image border: on its lines, a corner on both.
            ex = x + 1.0 if x == width - 1 else x + 0.5
            ey = y + 1.0 if y == height - 1 else y + 0.5
            points[k, 0] = 0.0 if x == 0 else d * ex
            points[k, 1] = 0.0 if y == 0 else d * ey
            continue
        points[k, 0] = d * (x + 0.5 + t * sx)
        points[k, 1] = d * (y + 0.5 + t * sy)
        keep[k] = (y % spacing == 0) if sx != 0 else (x % spacing == 0)
    # Of the border, the image's corners and the ends of each stretch.
    for k in range(count):
        if border[k]:
            x, y = dense[k, 0], dense[k, 1]
            corner = (x == 0 or x == width - 1) and (y == 0 or y == height - 1)
            keep[k] = corner or not (border[k - 1] and border[(k + 1) % count])
    kept = 0
    for k in range(count):
        kept += keep[k]
    if kept < 3:
        return points
    out = np.empty((kept, 2))
    n = 0
    for k in range(count):
        if keep[k]:
            out[n] = points[k]
            n += 1
    return out


def subpixel_outline(contour, image, segmentation, shape):
    """A contour's sub-pixel outline (see the module's docstring).

    Args:
        contour: ``(K, 1, 2)`` int32 contour of :func:`largest_contour` in
            the whole mask.
        image: the ``(h, w, 3|4)`` uint8 image the mask was segmented from.
        segmentation: its ``vision.segmentation.SegmentationConfig``.
        shape: ``(h, w)`` of the whole mask.

    Returns:
        As :func:`region_outline`: ``(outline, touches)`` or None.
    """
    height, width = shape
    x, y, w, h = cv2.boundingRect(contour)
    touches = x == 0 or y == 0 or x + w == width or y + h == height
    points = _subpixel_points(
        np.ascontiguousarray(contour[:, 0, :]),
        image,
        int(segmentation.downsample),
        int(segmentation.channel_plus),
        int(segmentation.channel_minus),
        # The mask's integer test score > threshold, continued.
        float(segmentation.threshold) + 0.5,
        height,
        width,
        int(segmentation.outline_spacing),
    )
    if points.shape[0] < 3:
        return None
    return points, touches
