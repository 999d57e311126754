"""Resampling an outline to the paper's ``N`` vertices about an anchor.

The closed outline is resampled to exactly ``N`` vertices, equally spaced
in arc length and turning with positive signed area (from the image's +x
towards +y), placed symmetrically about an *anchor* point of the outline:
vertices 1 and 2 (the paper's reference vertices) sit at arc lengths
``anchor -/+ P / (2N)`` (``P`` the perimeter), so ``tan(a)`` is the
direction from the vertex mean towards the anchor.

The reference rule's anchor (:func:`initial_anchor`) is where the ray from
the outline's area centroid along +x (image right) first leaves the region:
``a`` starts near 0, away from the singularity of ``tan(a)``.
:func:`nearest_outline_point` follows an anchor from frame to frame.
"""

import functools

import numpy as np

from model._jit import njit
from vision.outline import Outline

__all__ = [
    "initial_anchor",
    "nearest_outline_point",
    "polygon_from_outline",
    "regular_polygon",
]


@functools.lru_cache(maxsize=16)
def _fractions(num_vertices: int) -> np.ndarray:
    """``(arange(N + 1) - 0.5) / N``, the vertices' arc fractions."""
    fractions = (np.arange(num_vertices + 1) - 0.5) / num_vertices
    fractions.flags.writeable = False
    return fractions


def _as_outline(outline) -> Outline:
    return outline if isinstance(outline, Outline) else Outline(outline)


def initial_anchor(outline) -> float:
    """The reference rule's anchor: where the ray from the outline's area
    centroid along +x first crosses the outline.

    Falls back to the outline's rightmost point when the ray misses (a
    centroid outside a strongly concave region).

    Args:
        outline: an :class:`Outline` or ``(K, 2)`` closed outline.

    Returns:
        The anchor's arc length along the outline.
    """
    outline = _as_outline(outline)
    closed, segment, cumulative = outline.closed, outline.segment, outline.cumulative
    center = outline.centroid
    dy0 = closed[:-1, 1] - center[1]
    dy1 = closed[1:, 1] - center[1]
    crossing = (dy0 <= 0) != (dy1 <= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crossing, dy0 / (dy0 - dy1), 0.0)
    x = closed[:-1, 0] + t * segment[:, 0]
    candidates = np.nonzero(crossing & (x > center[0]))[0]
    if candidates.size == 0:
        return float(cumulative[int(np.argmax(outline.points[:, 0]))])
    i = candidates[np.argmin(x[candidates])]
    return float(cumulative[i] + t[i] * (cumulative[i + 1] - cumulative[i]))


def nearest_outline_point(outline, point) -> float:
    """The arc length of the outline point nearest to ``point``.

    Args:
        outline: an :class:`Outline` or ``(K, 2)`` closed outline.
        point: ``(2,)`` the point.
    """
    outline = _as_outline(outline)
    x, y = (float(v) for v in point)
    return _nearest_arc(
        outline.closed, outline.segment, outline.cumulative, outline.squared, x, y
    )


@njit
def _nearest_arc(closed, segment, cumulative, squared, x, y):
    """:func:`nearest_outline_point` on the outline's arrays, compiled with
    the numpy form's operations (the first nearest segment)."""
    best, best_arc = np.inf, 0.0
    for k in range(segment.shape[0]):
        sx, sy = closed[k, 0], closed[k, 1]
        ex, ey = segment[k, 0], segment[k, 1]
        # The sum of two as numpy's reduction makes it, from 0.0.
        t = ((0.0 + (x - sx) * ex) + (y - sy) * ey) / squared[k]
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        nx, ny = sx + t * ex - x, sy + t * ey - y
        distance = nx * nx + ny * ny
        if distance < best:
            best = distance
            best_arc = cumulative[k] + t * (cumulative[k + 1] - cumulative[k])
    return best_arc


def polygon_from_outline(outline, num_vertices: int, anchor_arc: float | None = None):
    """``N`` vertices equally spaced in arc length about an anchor.

    Args:
        outline: an :class:`Outline` or ``(K, 2)`` closed outline.
        num_vertices: ``N``.
        anchor_arc: the anchor's arc length along the outline; default the
            reference rule's :func:`initial_anchor`.

    Returns:
        ``(vertices, anchor_point)``: ``(N, 2)`` vertices, turning with
        positive signed area, vertices 0 and 1 at arc lengths ``anchor -/+
        P / (2N)``, and the anchor's ``(2,)`` position.
    """
    outline = _as_outline(outline)
    if anchor_arc is None:
        anchor_arc = initial_anchor(outline)
    arcs = anchor_arc + outline.perimeter * _fractions(num_vertices)
    arcs[-1] = anchor_arc
    points = outline.at(arcs)
    return points[:-1], points[-1]


def regular_polygon(num_vertices: int, radius: float = 0.1):
    """A regular N-gon about the origin, vertices 0 and 1 about +x.

    Args:
        num_vertices: ``N``.
        radius: the circumradius [normalized].

    Returns:
        ``(N, 2)`` vertices turning with positive signed area.
    """
    angle = 2.0 * np.pi * (np.arange(num_vertices) - 0.5) / num_vertices
    return radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
