"""The polygon of a region a fixed window cuts: corners, crossings, arcs.

When the level window cuts the tracked region (the coastline's sea), the
polygon is built so that each vertex's motion is known
(``model.clipped_region``): the window's corners inside the region
(``CORNER``), the points where the contour crosses the window's edges
(``EDGE_X`` on a horizontal edge, ``EDGE_Y`` on a vertical one) and, on
each contour arc between two crossings, samples where the arc meets rows
(``ARC_ROW``) or columns (``ARC_COLUMN``) equally spaced between its
crossings': rows for an arc that runs more up the image than across it.
For a coast that crosses the window from top to bottom these are the
waterline's points at fixed rows: neither the coast's along-shore shape
nor the outline's pixel staircase slides them, and each moves exactly as
a crossing of that row does. The vertex budget left, ``N`` minus the
corners and crossings, is shared among the arcs in proportion to their
lengths (largest remainders). Every crossing and sample carries the
contour's unit tangent there, oriented along the polygon's order,
measured as the secant over ``tangent_length`` of arc on each side.

The reference vertices (the polygon's first two, which define
``tan(a)``) are the first two samples of the longest arc in the
polygon's order: off the arc's middle, so that the arc's tilt (the
camera's yaw against the coast) turns ``a``, and on the contour, so that
``x_1 + x_2 - 2 xbar`` stays clear of zero while the window's corners
hold the vertex mean away from it.
"""

import dataclasses
import math

import numpy as np

from model.clipped_region import VertexKind

__all__ = ["WindowPolygon", "window_polygon"]

# A clipped vertex within this distance of a window edge is on it
# [normalized].
_ON_EDGE = 1e-9

# VertexKind codes as ints.
_ARC_ROW, _EDGE_X, _EDGE_Y = (
    int(VertexKind.ARC_ROW),
    int(VertexKind.EDGE_X),
    int(VertexKind.EDGE_Y),
)
_CORNER, _ARC_COLUMN = int(VertexKind.CORNER), int(VertexKind.ARC_COLUMN)


@dataclasses.dataclass
class WindowPolygon:
    """A window-cut region's polygon and what each vertex is."""

    vertices: np.ndarray  # (N, 2) normalized, positive signed area
    kinds: np.ndarray  # (N,) VertexKind codes
    tangents: np.ndarray  # (N, 2) unit contour tangents (ARC_*, EDGE_*), else 0


def _interp(arc, cumulative, xs, ys):
    """The point at ``arc`` of a polyline ``(xs, ys)`` with arc lengths
    ``cumulative`` (non-decreasing): ``np.interp`` of each coordinate, by
    its arithmetic on floats (the last knot at or below ``arc``, its value
    at a knot, the first or last value outside the range)."""
    # The last knot at or below arc (bisect_right - 1).
    lo, hi = 0, len(cumulative)
    while lo < hi:
        mid = (lo + hi) // 2
        if arc < cumulative[mid]:
            hi = mid
        else:
            lo = mid + 1
    j = lo - 1
    if j < 0:
        return xs[0], ys[0]
    if j >= len(cumulative) - 1:
        return xs[-1], ys[-1]
    c0 = cumulative[j]
    if c0 == arc:
        return xs[j], ys[j]
    c1 = cumulative[j + 1]
    span, offset = c1 - c0, arc - c0
    x0, x1, y0, y1 = xs[j], xs[j + 1], ys[j], ys[j + 1]
    x = (x1 - x0) / span * offset + x0
    y = (y1 - y0) / span * offset + y0
    if x != x:
        x = _from_above(arc, c1, (x1 - x0) / span, x0, x1)
    if y != y:
        y = _from_above(arc, c1, (y1 - y0) / span, y0, y1)
    return x, y


def _from_above(arc, c1, slope, v0, v1):
    """``np.interp``'s value when the one from the knot below is NaN: from
    the knot above, else the knots' value if they are equal."""
    value = slope * (arc - c1) + v1
    if value != value and v0 == v1:
        return v0
    return value


def _secant_ends(cumulative, arcs, half_width):
    """The arc lengths ``arc - h`` and ``arc + h`` a tangent's secant runs
    between, clamped to the polyline."""
    length = cumulative[-1]
    return (
        np.clip(arcs - half_width, 0.0, length),
        np.clip(arcs + half_width, 0.0, length),
    )


def _tangent(arc, cumulative, xs, ys, half_width):
    """The unit secant direction over ``[arc - h, arc + h]`` (clamped to
    the polyline, as :func:`_secant_ends`)."""
    length = cumulative[-1]
    lower = min(max(arc - half_width, 0.0), length)
    upper = min(max(arc + half_width, 0.0), length)
    x1, y1 = _interp(upper, cumulative, xs, ys)
    x0, y0 = _interp(lower, cumulative, xs, ys)
    dx, dy = x1 - x0, y1 - y0
    norm = max(math.sqrt(dx * dx + dy * dy), 1e-12)
    return dx / norm, dy / norm


def _line_samples(values, cumulative, count):
    """Arc lengths where the polyline first reaches ``count`` values of its
    coordinate ``values`` equally spaced between its ends' (exclusive)."""
    start, end = values[0], values[-1]
    rise = end - start
    sign = 1.0 if rise > 0 else -1.0 if rise < 0 else 0.0
    arcs = []
    for k in range(1, count + 1):
        f = k / (count + 1)
        target = start + f * rise
        # The first point at or past the target (none: the first).
        i = next(
            (m for m, value in enumerate(values) if (value - target) * sign >= 0), 0
        )
        if i == 0:
            arcs.append(cumulative[-1] * f)
            continue
        w = (target - values[i - 1]) / (values[i] - values[i - 1])
        arcs.append(cumulative[i - 1] + w * (cumulative[i] - cumulative[i - 1]))
    return arcs


def _contour_arcs(on_edge, along):
    """The contour's arcs: ``(i, j)`` from each edge point ``i`` where a
    contour segment begins along contour segments to the next edge point
    ``j`` (modulo ``K``), for a walk that starts where an arc begins."""
    K = len(on_edge)
    arcs = []
    i = 0
    while i < K:
        if on_edge[i] and not along[i]:
            j = i + 1
            while j < K and not on_edge[j]:
                j += 1
            arcs.append((i, j % K))
            i = j
        else:
            i += 1
    return arcs


def _shared_budget(budget, lengths):
    """``budget`` samples shared among arcs in proportion to their
    ``lengths`` (largest remainders): a list, one count an arc.

    The arithmetic of numpy's ``budget * lengths / sum(lengths)`` on
    floats (a sequential sum below 8 arcs, numpy's pairwise one above)."""
    if len(lengths) < 8:
        total = 0.0
        for length in lengths:
            total += length
    else:
        total = float(np.sum(np.asarray(lengths, dtype=float)))
    total = max(total, 1e-12)
    share = [budget * length / total for length in lengths]
    counts = [math.floor(value) for value in share]
    extra = budget - sum(counts)
    if extra > 0:
        if len(share) == 1:
            order = [0]
        else:  # numpy's order of equal remainders
            remainders = [v - c for v, c in zip(share, counts, strict=True)]
            order = np.argsort(-np.array(remainders)).tolist()
        for n in order[:extra]:
            counts[n] += 1
    return counts


def _sample_axis(line):
    """The coordinate an arc's samples are equally spaced in, and their
    kind: rows for an arc that runs more up the image than across it."""
    chord = np.abs(line[-1] - line[0])
    if chord[1] >= chord[0]:
        return 1, VertexKind.ARC_ROW
    return 0, VertexKind.ARC_COLUMN


def window_polygon(
    clipped, lower, upper, num_vertices: int, tangent_length: float = 0.05
):
    """Builds the :class:`WindowPolygon` of a region clipped to a window.

    The outline is walked on Python floats (K is small: a few tens of
    points), with numpy's arithmetic operation for operation.

    Args:
        clipped: ``(K, 2)`` the region's outline clipped to the window
            (``model.clipping.clip_polygon_to_box``), positive signed area.
        lower, upper: the window's corners ``(x_min, y_min)`` and
            ``(x_max, y_max)`` [normalized].
        num_vertices: ``N``.
        tangent_length: the arc length on each side over which a tangent
            is measured [normalized].

    Returns:
        The polygon, or None when the window does not cut the region (no
        crossing), the region covers it, or it has more corners and
        crossings than ``N`` vertices.
    """
    x_min, y_min = (float(v) for v in lower)
    x_max, y_max = (float(v) for v in upper)
    points = np.asarray(clipped, dtype=float).tolist()
    # Which window edge line each point lies on: x_min, x_max, y_min, y_max.
    lines = [
        (
            abs(x - x_min) < _ON_EDGE,
            abs(x - x_max) < _ON_EDGE,
            abs(y - y_min) < _ON_EDGE,
            abs(y - y_max) < _ON_EDGE,
        )
        for x, y in points
    ]
    K = len(lines)
    on_edge = [any(line) for line in lines]
    # A segment runs along the window if both its ends are on one edge line;
    # every other segment is the contour's.
    along = [
        (a0 and b0) or (a1 and b1) or (a2 and b2) or (a3 and b3)
        for (a0, a1, a2, a3), (b0, b1, b2, b3) in zip(
            lines, lines[1:] + lines[:1], strict=True
        )
    ]
    if not any(on_edge) or all(along):
        return None
    # Start the walk where a contour arc begins, so that no arc wraps.
    start = next((k for k in range(K) if on_edge[k] and not along[k]), None)
    if start is None:
        return None
    points, lines, on_edge, along = (
        a[start:] + a[:start] for a in (points, lines, on_edge, along)
    )
    on_x = [line[0] or line[1] for line in lines]
    corner = [x and (line[2] or line[3]) for x, line in zip(on_x, lines, strict=True)]
    crossing = [
        on_edge[k] and not corner[k] and (not along[k] or not along[k - 1])
        for k in range(K)
    ]
    arcs = _contour_arcs(on_edge, along)
    budget = num_vertices - sum(corner) - sum(crossing)
    if budget < 0 or not arcs:
        return None
    polylines = []  # (xs, ys, cumulative) of each arc
    for a, b in arcs:
        line = [points[k % K] for k in range(a, a + (b - a) % K + 1)]
        xs = [x for x, _ in line]
        ys = [y for _, y in line]
        cumulative = [0.0]
        total = 0.0
        for k in range(1, len(line)):
            dx, dy = xs[k] - xs[k - 1], ys[k] - ys[k - 1]
            total += math.sqrt(dx * dx + dy * dy)
            cumulative.append(total)
        polylines.append((xs, ys, cumulative))
    lengths = [cumulative[-1] for _, _, cumulative in polylines]
    counts = _shared_budget(budget, lengths)
    starts = {a: n for n, (a, _) in enumerate(arcs)}
    ends = {b: n for n, (_, b) in enumerate(arcs)}
    main = lengths.index(max(lengths))
    flagged = [k for k in range(K) if corner[k] or crossing[k]]
    # The vertex count: a corner or a crossing each, and an arc's samples.
    if len(flagged) + sum(counts[starts[i]] for i in flagged if i in starts) != (
        num_vertices
    ):
        return None
    vertices, kinds, tangents = [], [], []
    end_tangents = {}  # arc -> the tangent at its end
    reference = 0
    for i in flagged:
        if corner[i]:
            vertices.append(points[i])
            kinds.append(_CORNER)
            tangents.append((0.0, 0.0))
            continue
        kind = _EDGE_Y if on_x[i] else _EDGE_X
        if i in ends and i in starts:
            return None  # the contour touches the window at one point
        if i not in starts:
            vertices.append(points[i])
            kinds.append(kind)
            tangents.append(end_tangents[ends[i]])
            continue
        n = starts[i]
        count = counts[n]
        xs, ys, cumulative = polylines[n]
        # Rows for an arc that runs more up the image than across it.
        if abs(ys[-1] - ys[0]) >= abs(xs[-1] - xs[0]):
            samples, sample_kind = _line_samples(ys, cumulative, count), _ARC_ROW
        else:
            samples, sample_kind = _line_samples(xs, cumulative, count), _ARC_COLUMN
        if n == main:
            reference = len(vertices) + 1
        vertices.append(points[i])
        kinds.append(kind)
        tangents.append(_tangent(0.0, cumulative, xs, ys, tangent_length))
        for arc in samples:
            vertices.append(_interp(arc, cumulative, xs, ys))
            kinds.append(sample_kind)
            tangents.append(_tangent(arc, cumulative, xs, ys, tangent_length))
        end_tangents[n] = _tangent(cumulative[-1], cumulative, xs, ys, tangent_length)
    if len(vertices) != num_vertices:
        return None
    order = [(k + reference) % num_vertices for k in range(num_vertices)]
    return WindowPolygon(
        np.array([vertices[k] for k in order], dtype=float),
        np.array([kinds[k] for k in order], dtype=int),
        np.array([tangents[k] for k in order], dtype=float),
    )
