"""Polygon clipping: a closed polygon cut by a half-space or a box.

Sutherland-Hodgman clipping, vectorised over the edges. The camera clips a
ground contour to its near plane and to the image; the extractor clips the
level-frame outline to a fixed window of the level camera.

Float data only (the result's vertex count depends on the values).
:func:`fast_clip_polygon_to_box` is :func:`clip_polygon_to_box` for an
``(M, 2)`` float array without the per-call checks and ``np.roll``, the
same arithmetic (tests/test_extractor_fast_paths.py).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "clip_polygon_to_half_space",
    "clip_polygon_to_box",
    "fast_clip_polygon_to_box",
]


def clip_polygon_to_half_space(points, signed_distance):
    """Sutherland-Hodgman clipping of a closed polygon to ``distance >= 0``.

    Vectorised: every edge ``(i, i+1)`` contributes its start if inside and
    its crossing if it crosses, in order.

    Args:
        points: ``(M, D)`` vertices.
        signed_distance: ``(M,)`` distance of each vertex to the boundary,
            positive inside (an affine function of the position).

    Returns:
        ``(K, D)`` vertices of the clipped polygon (``K`` may be 0).

    Raises:
        ValueError: if ``points`` is not ``(M, D)`` or ``signed_distance``
            not ``(M,)``.
    """
    points = np.asarray(points, dtype=float)
    d = np.asarray(signed_distance, dtype=float)
    if points.ndim != 2 or d.shape != points.shape[:1]:
        raise ValueError(
            f"points must be (M, D) and signed_distance (M,), got shapes "
            f"{points.shape} and {d.shape}"
        )
    if points.shape[0] == 0:
        return points
    inside = d >= 0
    if np.all(inside):
        return points
    return _clipped_edges(
        points, d, inside, np.roll(points, -1, axis=0), np.roll(d, -1)
    )


def _clipped_edges(points, d, inside, points_next, d_next):
    """The clipped polygon from each edge ``(i, i+1)``: its start if inside
    and its crossing if it crosses, in order.

    Args:
        points: ``(M, D)`` vertices.
        d: ``(M,)`` their signed distances.
        inside: ``(M,)`` ``d >= 0``.
        points_next, d_next: the vertices and distances at each edge's end.

    Returns:
        ``(K, D)`` vertices of the clipped polygon.
    """
    crosses = inside != (d_next >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(crosses, d / (d - d_next), 0.0)
    crossing = points + fraction[:, None] * (points_next - points)
    candidates = np.stack([points, crossing], axis=1)
    keep = np.stack([inside, crosses], axis=1)
    return candidates[keep]


def clip_polygon_to_box(points, lower, upper):
    """Clips a closed 2-D polygon to the box ``lower <= p <= upper``.

    Args:
        points: ``(M, 2)`` vertices.
        lower, upper: ``(2,)`` corners of the box.

    Returns:
        ``(K, 2)`` vertices of the clipped polygon (``K`` may be 0).
    """
    points = np.asarray(points, dtype=float)
    for axis in range(2):
        points = clip_polygon_to_half_space(points, points[:, axis] - lower[axis])
        points = clip_polygon_to_half_space(points, upper[axis] - points[:, axis])
    return points


# Polygons up to this many vertices are clipped in scalar arithmetic.
_SCALAR_VERTICES = 64


def _fast_clip(points, d):
    """:func:`clip_polygon_to_half_space` of checked float data."""
    inside = d >= 0
    if inside.all():
        return points
    following = np.concatenate((np.arange(1, d.size), [0]))
    return _clipped_edges(points, d, inside, points[following], d[following])


def _scalar_clip(points, axis, bound, sign):
    """:func:`_fast_clip` of a list of ``[x, y]`` points, the distance
    ``sign (p[axis] - bound)``: the same arithmetic, vertex by vertex."""
    if sign > 0:
        d = [p[axis] - bound for p in points]
    else:
        d = [bound - p[axis] for p in points]
    if all(v >= 0 for v in d):
        return points
    out = []
    M = len(points)
    for i in range(M):
        j = i + 1 if i + 1 < M else 0
        inside = d[i] >= 0
        if inside:
            out.append(points[i])
        if inside != (d[j] >= 0):
            fraction = d[i] / (d[i] - d[j])
            (x, y), (x_next, y_next) = points[i], points[j]
            out.append([x + fraction * (x_next - x), y + fraction * (y_next - y)])
    return out


def fast_clip_polygon_to_box(points, lower, upper):
    """:func:`clip_polygon_to_box` of an ``(M, 2)`` float array.

    Args:
        points: ``(M, 2)`` float vertices.
        lower, upper: ``(2,)`` corners of the box.

    Returns:
        ``(K, 2)`` vertices of the clipped polygon (``K`` may be 0).
    """
    if points.shape[0] <= _SCALAR_VERTICES:
        clipped = points.tolist()
        for axis in range(2):
            for sign, bound in ((1.0, float(lower[axis])), (-1.0, float(upper[axis]))):
                if not clipped:
                    return np.zeros((0, 2))
                clipped = _scalar_clip(clipped, axis, bound, sign)
        return np.array(clipped, dtype=float).reshape(-1, 2)
    for axis in range(2):
        for sign, bound in ((1.0, lower[axis]), (-1.0, upper[axis])):
            if points.shape[0] == 0:
                return points
            d = points[:, axis] - bound if sign > 0 else bound - points[:, axis]
            points = _fast_clip(points, d)
    return points
