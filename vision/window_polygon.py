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

import numpy as np

from model.clipped_region import VertexKind

__all__ = ["WindowPolygon", "window_polygon"]

# A clipped vertex within this distance of a window edge is on it
# [normalized].
_ON_EDGE = 1e-9


@dataclasses.dataclass
class WindowPolygon:
    """A window-cut region's polygon and what each vertex is."""

    vertices: np.ndarray  # (N, 2) normalized, positive signed area
    kinds: np.ndarray  # (N,) VertexKind codes
    tangents: np.ndarray  # (N, 2) unit contour tangents (ARC_*, EDGE_*), else 0


def _at(polyline, cumulative, arcs):
    out = np.empty((len(arcs), 2))
    out[:, 0] = np.interp(arcs, cumulative, polyline[:, 0])
    out[:, 1] = np.interp(arcs, cumulative, polyline[:, 1])
    return out


def _norms(d):
    """Row norms of ``(n, 2)`` ``d``, as ``np.linalg.norm(d, axis=1)``."""
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])


def _line_samples(polyline, cumulative, count, axis):
    """Arc lengths where the polyline first reaches ``count`` values of its
    coordinate ``axis`` equally spaced between its ends' (exclusive)."""
    start, end = polyline[0, axis], polyline[-1, axis]
    values = polyline[:, axis]
    f = np.arange(1, count + 1) / (count + 1)
    target = start + f * (end - start)
    past = (values[None, :] - target[:, None]) * np.sign(end - start) >= 0
    i = np.argmax(past, axis=1)
    previous = np.maximum(i - 1, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = (target - values[previous]) / (values[i] - values[previous])
    arcs = cumulative[previous] + w * (cumulative[i] - cumulative[previous])
    return np.where(i == 0, cumulative[-1] * f, arcs)


def _secant_ends(cumulative, arcs, half_width):
    """The arc lengths ``arc - h`` and ``arc + h`` a tangent's secant runs
    between, clamped to the polyline."""
    length = cumulative[-1]
    return (
        np.clip(arcs - half_width, 0.0, length),
        np.clip(arcs + half_width, 0.0, length),
    )


def _tangents(polyline, cumulative, arcs, half_width):
    """Unit secant directions over ``[arc - h, arc + h]`` (clamped)."""
    lower, upper = _secant_ends(cumulative, arcs, half_width)
    ends = _at(polyline, cumulative, np.concatenate([upper, lower]))
    d = ends[: arcs.size] - ends[arcs.size :]
    return d / np.maximum(_norms(d), 1e-12)[:, None]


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
    ``lengths`` (largest remainders): an int array, one count an arc."""
    share = budget * lengths / max(float(np.sum(lengths)), 1e-12)
    counts = np.floor(share).astype(int)
    for n in np.argsort(-(share - counts))[: budget - int(np.sum(counts))]:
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
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    points = np.asarray(clipped, dtype=float)
    # Which window edge line each point lies on: x_min, x_max, y_min, y_max
    # (the walk below runs on Python lists: K is small).
    bounds = np.array([lower[0], upper[0], lower[1], upper[1]])
    lines = (np.abs(points[:, [0, 0, 1, 1]] - bounds) < _ON_EDGE).tolist()
    K = len(lines)
    on_edge = [any(line) for line in lines]
    # A segment runs along the window if both its ends are on one edge line;
    # every other segment is the contour's.
    along = [
        any(a and b for a, b in zip(lines[k], lines[(k + 1) % K], strict=True))
        for k in range(K)
    ]
    if not any(on_edge) or all(along):
        return None
    # Start the walk where a contour arc begins, so that no arc wraps.
    begins = [e and not a for e, a in zip(on_edge, along, strict=True)]
    if not any(begins):
        return None
    start = begins.index(True)
    points = points[(np.arange(K) + start) % K]
    lines, on_edge, along = (a[start:] + a[:start] for a in (lines, on_edge, along))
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
    polylines = []
    for a, b in arcs:
        line = points[np.arange(a, a + (b - a) % K + 1) % K]
        segments = _norms(line[1:] - line[:-1])
        polylines.append((line, np.concatenate([[0.0], np.cumsum(segments)])))
    lengths = np.array([cumulative[-1] for _, cumulative in polylines])
    counts = _shared_budget(budget, lengths).tolist()
    starts = {a: n for n, (a, _) in enumerate(arcs)}
    ends = {b: n for n, (_, b) in enumerate(arcs)}
    main = int(np.argmax(lengths))
    flagged = [k for k in range(K) if corner[k] or crossing[k]]
    # The vertex count: a corner or a crossing each, and an arc's samples.
    if len(flagged) + sum(counts[starts[i]] for i in flagged if i in starts) != (
        num_vertices
    ):
        return None
    vertices = np.empty((num_vertices, 2))
    kinds = np.empty(num_vertices, dtype=int)
    tangents = np.zeros((num_vertices, 2))
    end_tangents = {}  # arc -> the tangent at its end
    reference = 0
    v = 0  # the next vertex
    for i in flagged:
        if corner[i]:
            vertices[v] = points[i]
            kinds[v] = VertexKind.CORNER
            v += 1
            continue
        kind = VertexKind.EDGE_Y if on_x[i] else VertexKind.EDGE_X
        if i in ends and i in starts:
            return None  # the contour touches the window at one point
        if i not in starts:
            vertices[v], kinds[v] = points[i], kind
            tangents[v] = end_tangents[ends[i]]
            v += 1
            continue
        n = starts[i]
        count = counts[n]
        line, cumulative = polylines[n]
        axis, sample_kind = _sample_axis(line)
        # The crossing, its arc's samples and the arc's end, in one batch.
        arcs_at = np.concatenate(
            [[0.0], _line_samples(line, cumulative, count, axis), cumulative[-1:]]
        )
        t = _tangents(line, cumulative, arcs_at, tangent_length)
        end_tangents[n] = t[-1]
        if n == main:
            reference = v + 1
        vertices[v] = points[i]
        vertices[v + 1 : v + 1 + count] = _at(line, cumulative, arcs_at[1:-1])
        kinds[v], kinds[v + 1 : v + 1 + count] = kind, sample_kind
        tangents[v : v + 1 + count] = t[:-1]
        v += 1 + count
    if v != num_vertices:
        return None
    order = (np.arange(num_vertices) + reference) % num_vertices
    return WindowPolygon(vertices[order], kinds[order], tangents[order])
