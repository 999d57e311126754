"""Polygon clipping: a closed polygon cut by a half-space or a box.

Sutherland-Hodgman clipping, vectorised over the edges. The camera clips a
ground contour to its near plane and to the image; the extractor clips the
level-frame outline to a fixed window of the level camera.

Float data only (the result's vertex count depends on the values).
:func:`fast_clip_polygon_to_box` and :func:`fast_clip_polygon_to_half_space`
are :func:`clip_polygon_to_box` and :func:`clip_polygon_to_half_space`
compiled (model/_jit.py), edge by edge with the same arithmetic, for float
arrays and without the per-call checks: the same vertices to the bit
(tests/test_compiled_kernels.py).
"""

from __future__ import annotations

import numpy as np

from model._jit import njit

__all__ = [
    "clip_polygon_to_half_space",
    "clip_polygon_to_box",
    "fast_clip_polygon_to_half_space",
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


@njit
def _clip_kernel(points, d):
    """:func:`_clipped_edges` compiled, edge by edge: the same arithmetic
    on each vertex (``(M, D)`` float points, ``(M,)`` distances, at least
    one outside)."""
    M, D = points.shape
    out = np.empty((2 * M, D))
    k = 0
    for i in range(M):
        j = i + 1 if i + 1 < M else 0
        inside = d[i] >= 0
        if inside:
            out[k] = points[i]
            k += 1
        if inside != (d[j] >= 0):
            fraction = d[i] / (d[i] - d[j])
            for a in range(D):
                out[k, a] = points[i, a] + fraction * (points[j, a] - points[i, a])
            k += 1
    return out[:k].copy()


@njit
def _box_kernel(points, x_low, y_low, x_high, y_high):
    """:func:`clip_polygon_to_box` compiled: the four half-planes in its
    order, each distance its subtraction (``(M, 2)`` float points)."""
    bounds = ((0, x_low, 1.0), (0, x_high, -1.0), (1, y_low, 1.0), (1, y_high, -1.0))
    for axis, bound, sign in bounds:
        M = points.shape[0]
        if M == 0:
            return points
        d = np.empty(M)
        outside = False
        for i in range(M):
            d[i] = points[i, axis] - bound if sign > 0 else bound - points[i, axis]
            outside = outside or not d[i] >= 0
        if outside:
            points = _clip_kernel(points, d)
    return points


def fast_clip_polygon_to_half_space(points, signed_distance):
    """:func:`clip_polygon_to_half_space` of an ``(M, D)`` float array and
    its ``(M,)`` float distances, compiled: the same vertices to the bit,
    without the checks."""
    if points.shape[0] == 0 or (signed_distance >= 0).all():
        return points
    return _clip_kernel(
        np.ascontiguousarray(points, dtype=float),
        np.ascontiguousarray(signed_distance, dtype=float),
    )


def fast_clip_polygon_to_box(points, lower, upper):
    """:func:`clip_polygon_to_box` of an ``(M, 2)`` float array, compiled:
    the same vertices to the bit, without the checks.

    Args:
        points: ``(M, 2)`` float vertices.
        lower, upper: ``(2,)`` corners of the box.

    Returns:
        ``(K, 2)`` vertices of the clipped polygon (``K`` may be 0).
    """
    return _box_kernel(
        np.ascontiguousarray(points, dtype=float),
        float(lower[0]),
        float(lower[1]),
        float(upper[0]),
        float(upper[1]),
    )
