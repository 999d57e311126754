"""The image motion of a region polygon that a fixed window cuts.

The paper's g treats every vertex as a physical point moving by its point
interaction matrix. For a region the (level) window cuts, as the
coastline's sea, that is false (docs/design.md, "The clipped sea region"):
the polygon's vertices are of six kinds (:class:`VertexKind`):

- ``MATERIAL``: a point of the region's contour, moved by the point flow
  ``w = L(s) nu + ds_dt`` (every vertex of a fully visible target);
- ``EDGE_X`` / ``EDGE_Y``: where the contour crosses a horizontal (``y``
  fixed) or vertical (``x`` fixed) edge of the window. The crossing slides
  along the edge: its velocity is the contour's motion at that point
  moved along the contour's tangent ``t`` until it lies along the edge,
  ``v = w + mu t`` with ``mu = -w_y / t_y`` (``EDGE_X``) or
  ``mu = -w_x / t_x`` (``EDGE_Y``);
- ``ARC_ROW`` / ``ARC_COLUMN``: a sample of a contour arc between two
  crossings ``a`` and ``b`` (the crossings before and after it in the
  polygon's order), where the contour meets the row (the column) at the
  fraction ``f`` of the way from ``a``'s row to ``b``'s
  (vision/window_polygon.py; ``f`` by index, the samples being equally
  spaced). Like a crossing, it slides along the contour, ``v = w + mu t``,
  now so that its row follows ``(1 - f) v_a,y + f v_b,y`` (its column
  ``(1 - f) v_a,x + f v_b,x``). Between two crossings of horizontal edges
  the rows are fixed, and the sample moves exactly as an ``EDGE_X``
  crossing of a virtual edge;
- ``CORNER``: a corner of the window inside the region; it does not move.

All of it is linear in the material velocities: ``v = K w``, with the
*vertex motion map* ``K`` (``2N x 2N``, order ``[x_1, y_1, x_2, ...]``)
built from the kinds and tangents by :func:`vertex_motion_map`. ``K`` is
data (what the extractor saw), held over a prediction horizon; the
position-dependent part stays in ``L(s)``, so every function here is
scalar-generic in ``s`` as the rest of ``model/``. With every vertex
``MATERIAL``, ``K = I`` and the model is exactly the paper's.
"""

import enum
import math

import numpy as np

from model._validation import as_points, check_depth
from model.interaction import stacked_interaction_matrix
from model.polygon import polygon_state_gradient

__all__ = [
    "MIN_CROSSING_SINE",
    "VertexKind",
    "vertex_motion_map",
    "clipped_interaction_matrix",
    "clipped_feature_interaction_matrix",
    "clipped_vertex_velocities",
]

# A crossing whose contour meets its edge at a shallower angle than
# asin(MIN_CROSSING_SINE) slides as if it met it at that angle: the slide
# rate 1 / sin(angle) is capped at 10.
MIN_CROSSING_SINE = 0.1


class VertexKind(enum.IntEnum):
    """How a polygon vertex moves (see the module docstring)."""

    MATERIAL = 0
    ARC_ROW = 1
    EDGE_X = 2
    EDGE_Y = 3
    CORNER = 4
    ARC_COLUMN = 5


_CROSSINGS = (VertexKind.EDGE_X, VertexKind.EDGE_Y)
_ARCS = (VertexKind.ARC_ROW, VertexKind.ARC_COLUMN)


def _check_kinds(kinds, tangents):
    kinds = np.asarray(kinds, dtype=float).reshape(-1)
    if not np.all(np.isfinite(kinds)) or np.any(kinds != np.round(kinds)):
        raise ValueError(f"vertex kinds must be integer codes, got {kinds!r}")
    kinds = kinds.astype(int)
    if np.any((kinds < 0) | (kinds > max(VertexKind))):
        raise ValueError(
            f"vertex kinds must be VertexKind codes 0..{int(max(VertexKind))}, "
            f"got {kinds!r}"
        )
    tangents = np.asarray(tangents, dtype=float).reshape(kinds.size, 2)
    if not np.all(np.isfinite(tangents)):
        raise ValueError(f"vertex tangents must be finite, got {tangents!r}")
    return kinds, tangents


def _capped(component):
    """A tangent component, kept at least ``MIN_CROSSING_SINE`` from zero."""
    if abs(component) >= MIN_CROSSING_SINE:
        return component
    return math.copysign(MIN_CROSSING_SINE, component)


def vertex_motion_map(kinds, tangents):
    """The ``(2N, 2N)`` map ``K`` from material to vertex velocities.

    Args:
        kinds: ``(N,)`` :class:`VertexKind` codes.
        tangents: ``(N, 2)`` unit tangents of the contour, oriented along
            the polygon's order, at the arc samples and the crossings (other
            rows are not used).

    Returns:
        ``K`` (float). An arc sample with no crossing before or after it
        moves as a ``MATERIAL`` vertex.

    Raises:
        ValueError: for codes that are not kinds or non-finite tangents.
    """
    kinds, tangents = _check_kinds(kinds, tangents)
    N = kinds.size
    K = np.zeros((2 * N, 2 * N))
    for i, kind in enumerate(kinds):
        if kind == VertexKind.CORNER:
            continue
        rows = slice(2 * i, 2 * i + 2)
        K[rows, rows] = np.eye(2)
        if kind in _CROSSINGS:
            # v = w + mu t with the component across the edge held at zero.
            axis = 1 if kind == VertexKind.EDGE_X else 0
            K[rows, 2 * i + axis] -= tangents[i] / _capped(tangents[i, axis])
    crossings = [int(i) for i in np.flatnonzero(np.isin(kinds, _CROSSINGS))]
    if not crossings:
        return K
    for k in np.flatnonzero(np.isin(kinds, _ARCS)):
        axis = 1 if kinds[k] == VertexKind.ARC_ROW else 0
        before = max((c for c in crossings if c < k), default=crossings[-1])
        after = min((c for c in crossings if c > k), default=crossings[0])
        span = (after - before) % N or N
        f = ((k - before) % N) / span
        # v_k = w_k + mu t_k with v_k[axis] = (1 - f) v_a[axis] + f v_b[axis].
        slide = tangents[k] / _capped(tangents[k, axis])
        K[2 * k : 2 * k + 2, 2 * k + axis] -= slide
        for c, weight in ((before, 1.0 - f), (after, f)):
            K[2 * k : 2 * k + 2] += weight * np.outer(slide, K[2 * c + axis])
    return K


def clipped_interaction_matrix(s, Z, motion_map):
    """``K L(s)``: the ``(2N, 6)`` image Jacobian of the clipped polygon's
    vertices (rows ``[x_1, y_1, x_2, ...]``).

    Args:
        s: ``(N, 2)`` vertices, normalized (any scalar type).
        Z: depth [m], positive.
        motion_map: ``(2N, 2N)`` numeric ``K`` of :func:`vertex_motion_map`.
    """
    s = as_points(s)
    check_depth(Z)
    K = np.asarray(motion_map, dtype=float)
    if K.shape != (2 * s.shape[0],) * 2:
        raise ValueError(
            f"motion_map must be ({2 * s.shape[0]}, {2 * s.shape[0]}) for "
            f"{s.shape[0]} vertices, got shape {K.shape}"
        )
    return K @ stacked_interaction_matrix(s, Z)


def clipped_feature_interaction_matrix(s, Z, motion_map):
    """The ``(4, 6)`` g of ``x~dot = g nu`` for the clipped polygon:
    ``grad_s x~(s) K L(s)``, the paper's g composed with the vertices'
    motion. With ``K = I`` it is ``model.polygon.feature_interaction_matrix``.
    """
    s = as_points(s, min_count=3)
    return polygon_state_gradient(s) @ clipped_interaction_matrix(s, Z, motion_map)


def clipped_vertex_velocities(s, Z, nu, motion_map, ds_dt=None):
    """``K (L(s) nu + ds_dt)``: the vertices' image velocities, ``(N, 2)``.

    Args:
        s, Z, motion_map: as :func:`clipped_interaction_matrix`.
        nu: ``(6,)`` camera twist in C [m/s, rad/s].
        ds_dt: ``(N, 2)`` the contour's own motion at the vertices [1/s],
            or None.
    """
    s = as_points(s)
    check_depth(Z)
    w = stacked_interaction_matrix(s, Z) @ np.asarray(nu)
    if ds_dt is not None:
        w = w + as_points(ds_dt, name="ds_dt", min_count=s.shape[0]).reshape(-1)
    return (np.asarray(motion_map, dtype=float) @ w).reshape(s.shape)
