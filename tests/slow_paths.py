"""The slow paths the extractor's fast paths are tested equal to
(tests/test_extractor_fast_paths.py), as they were: the region outline
(vision/outline.py), the tracker's window check (vision/frame_outline.py),
the window polygon before its vectorisation (vision/window_polygon.py) and
the target-motion filter in its 6-state form (vision/target_motion.py).
The sub-steps the fast paths kept as they were (the arc walk, the budget's
share, the contour search, the filter's polygon pairs) are imported from
the production modules, so only the slow forms stand here.
"""

import math

import numpy as np

from model.clipped_region import VertexKind
from model.frames import camera_to_level_points
from model.interaction import stacked_interaction_matrix
from vision.outline import approximated_points, largest_contour
from vision.target_motion import FilteredTargetMotion, centroid_response
from vision.window_polygon import (
    _ON_EDGE,
    WindowPolygon,
    _contour_arcs,
    _sample_axis,
    _secant_ends,
    _shared_budget,
)

__all__ = [
    "reference_region_outline",
    "reference_window_in_view",
    "reference_window_polygon",
    "ReferenceFilteredTargetMotion",
]


def _at(polyline, cumulative, arcs):
    return np.stack(
        [
            np.interp(arcs, cumulative, polyline[:, 0]),
            np.interp(arcs, cumulative, polyline[:, 1]),
        ],
        axis=-1,
    )


def _line_samples(polyline, cumulative, count, axis):
    """``vision.window_polygon._line_samples``, one sample at a time."""
    start, end = polyline[0, axis], polyline[-1, axis]
    values = polyline[:, axis]
    arcs = []
    for f in np.arange(1, count + 1) / (count + 1):
        target = start + f * (end - start)
        past = (values - target) * np.sign(end - start) >= 0
        i = int(np.argmax(past))
        if i == 0:
            arcs.append(cumulative[-1] * f)
            continue
        w = (target - values[i - 1]) / (values[i] - values[i - 1])
        arcs.append(cumulative[i - 1] + w * (cumulative[i] - cumulative[i - 1]))
    return np.array(arcs)


def _tangents(polyline, cumulative, arcs, half_width):
    """``vision.window_polygon._tangents``, each end interpolated apart."""
    lower, upper = _secant_ends(cumulative, arcs, half_width)
    d = _at(polyline, cumulative, upper) - _at(polyline, cumulative, lower)
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)


def reference_window_polygon(
    clipped, lower, upper, num_vertices: int, tangent_length: float = 0.05
):
    """``vision.window_polygon.window_polygon`` before its vectorisation:
    the same arguments and result, on numpy masks and a vertex-by-vertex
    assembly."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    points = np.asarray(clipped, dtype=float)
    # Which window edge line each point lies on: x_min, x_max, y_min, y_max.
    lines = np.stack(
        [
            np.abs(points[:, 0] - lower[0]) < _ON_EDGE,
            np.abs(points[:, 0] - upper[0]) < _ON_EDGE,
            np.abs(points[:, 1] - lower[1]) < _ON_EDGE,
            np.abs(points[:, 1] - upper[1]) < _ON_EDGE,
        ],
        axis=1,
    )
    on_edge = np.any(lines, axis=1)
    # A segment runs along the window if both its ends are on one edge line;
    # every other segment is the contour's.
    along = np.any(lines & np.roll(lines, -1, axis=0), axis=1)
    if not np.any(on_edge) or np.all(along):
        return None
    # Start the walk where a contour arc begins, so that no arc wraps.
    begins = on_edge & ~along
    if not np.any(begins):
        return None
    start = int(np.flatnonzero(begins)[0])
    points, lines, on_edge, along = (
        np.roll(a, -start, axis=0) for a in (points, lines, on_edge, along)
    )
    K = points.shape[0]
    on_x = lines[:, 0] | lines[:, 1]
    corner = on_x & (lines[:, 2] | lines[:, 3])
    crossing = on_edge & ~corner & (~along | ~np.roll(along, 1))
    arcs = _contour_arcs(on_edge, along)
    budget = num_vertices - int(np.sum(corner)) - int(np.sum(crossing))
    if budget < 0 or not arcs:
        return None
    polylines = []
    for a, b in arcs:
        line = points[np.arange(a, a + (b - a) % K + 1) % K]
        segments = np.linalg.norm(np.diff(line, axis=0), axis=1)
        polylines.append((line, np.concatenate([[0.0], np.cumsum(segments)])))
    lengths = np.array([cumulative[-1] for _, cumulative in polylines])
    counts = _shared_budget(budget, lengths)
    starts = {a: n for n, (a, _) in enumerate(arcs)}
    ends = {b: n for n, (_, b) in enumerate(arcs)}
    main = int(np.argmax(lengths))
    vertices, kinds, tangents = [], [], []
    reference = 0
    for i in range(K):
        if corner[i]:
            vertices.append(points[i])
            kinds.append(VertexKind.CORNER)
            tangents.append(np.zeros(2))
        elif crossing[i]:
            kind = VertexKind.EDGE_Y if on_x[i] else VertexKind.EDGE_X
            if i in ends and i in starts:
                return None  # the contour touches the window at one point
            if i in starts:
                n = starts[i]
                line, cumulative = polylines[n]
                axis, sample_kind = _sample_axis(line)
                arcs_at = np.concatenate(
                    [[0.0], _line_samples(line, cumulative, counts[n], axis)]
                )
                t = _tangents(line, cumulative, arcs_at, tangent_length)
                if n == main:
                    reference = len(vertices) + 1
                vertices.extend([points[i], *_at(line, cumulative, arcs_at[1:])])
                kinds.extend([kind] + [sample_kind] * counts[n])
                tangents.extend(t)
            else:
                line, cumulative = polylines[ends[i]]
                end = np.array([cumulative[-1]])
                vertices.append(points[i])
                kinds.append(kind)
                tangents.append(_tangents(line, cumulative, end, tangent_length)[0])
    if len(vertices) != num_vertices:
        return None
    order = np.roll(np.arange(num_vertices), -reference)
    return WindowPolygon(
        np.array(vertices)[order],
        np.array(kinds, dtype=int)[order],
        np.array(tangents)[order],
    )


class ReferenceFilteredTargetMotion(FilteredTargetMotion):
    """:class:`vision.target_motion.FilteredTargetMotion` in its 6-state
    form: the state ``[p, d, r]`` (6) with its ``(6, 6)`` covariance and
    numpy matrices ``F``, ``Q`` and gain, the camera's part through the
    stacked interaction matrix and the estimate through least squares even
    without a motion map. The polygon pairs and restarts are the filter's.
    """

    def reset(self):
        """Forgets everything: ``d`` and ``r`` have unit variance."""
        super().reset()
        self._x = np.zeros(6)
        self._P = np.zeros((6, 6))
        self._P[2:, 2:] = np.eye(4)

    @property
    def centroid_velocity(self) -> np.ndarray:
        """``d``, the state's elements 2 and 3 [1/s]."""
        return self._x[2:4].copy()

    def _start(self, polygon):
        """Restarts ``p`` at the polygon's vertex mean."""
        self._x[:2] = polygon.vertices.mean(axis=0)
        self._P[:2, :] = 0.0
        self._P[:, :2] = 0.0
        self._P[:2, :2] = np.eye(2) * self.config.position_noise**2

    def _pair(self, previous, polygon, camera_twist):
        config = self.config
        dt = polygon.time - previous.time
        N = self.num_vertices
        # The camera's part, at the previous polygon.
        c = np.zeros(2)
        if camera_twist is not None:
            L = stacked_interaction_matrix(previous.vertices, previous.depth)
            flow = L @ np.asarray(camera_twist, dtype=float)
            if previous.motion_map is not None:
                flow = np.asarray(previous.motion_map) @ flow
            c = flow.reshape(N, 2).mean(axis=0)
        decay = math.exp(-dt / config.correlation_time)
        F = np.eye(6)
        F[:2, 2:4] = dt * np.eye(2)
        F[:2, 4:6] = 0.5 * dt * dt * np.eye(2)
        F[2:4, 2:4] *= decay
        F[2:4, 4:6] = dt * decay * np.eye(2)
        F[4:6, 4:6] *= decay
        q = config.acceleration_noise
        Q = np.zeros((6, 6))
        Q[:2, :2] = config.model_noise * dt * np.eye(2)
        Q[2:4, 2:4] = q * dt**3 / 3.0 * np.eye(2)
        Q[2:4, 4:6] = Q[4:6, 2:4] = q * dt**2 / 2.0 * np.eye(2)
        Q[4:6, 4:6] = q * dt * np.eye(2)
        x = F @ self._x
        x[:2] += dt * c
        P = F @ self._P @ F.T + Q
        # Measurement of the vertex mean.
        S = P[:2, :2] + config.position_noise**2 * np.eye(2)
        gain = np.linalg.solve(S, P[:2, :]).T
        x = x + gain @ (polygon.vertices.mean(axis=0) - x[:2])
        P = P - gain @ P[:2, :]
        self._x, self._P = x, 0.5 * (P + P.T)
        M = centroid_response(polygon.motion_map, N)
        m = np.linalg.lstsq(M, self._x[2:4], rcond=0.1)[0]
        return np.tile(m, N)


def _miter_offset(points):
    """The outline's vertices moved out to the region's true edge: every
    edge moves out by its ``delta(n)`` (a new array)."""
    edge = np.concatenate([points[1:], points[:1]]) - points
    length = np.maximum(np.hypot(edge[:, 0], edge[:, 1]), 1e-12)
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / length[:, None]
    delta = 0.5 * np.max(np.abs(normal), axis=1)
    normal_in = np.concatenate([normal[-1:], normal[:-1]])
    delta_vertex = 0.5 * (delta + np.concatenate([delta[-1:], delta[:-1]]))
    denominator = np.maximum(1.0 + np.sum(normal * normal_in, axis=1), 0.5)
    return points + (delta_vertex / denominator)[:, None] * (normal + normal_in)


def reference_region_outline(mask, downsample: int = 1, approximation: float = 1.0):
    """``vision.outline.region_outline`` as it was: the border test on the
    contour's points and the miter offset in its first arithmetic."""
    contour = largest_contour(mask)
    if contour is None:
        return None
    height, width = mask.shape
    raw = contour[:, 0, :]
    touches = bool(
        raw.min() == 0 or raw[:, 0].max() == width - 1 or raw[:, 1].max() == height - 1
    )
    points = approximated_points(contour, approximation)
    if points is None:
        return None
    return _miter_offset(points) * downsample, touches


def reference_window_in_view(intrinsics, window, roll: float, pitch: float) -> bool:
    """True when the image, seen from the level camera at this attitude,
    covers the whole level window (the tracker's ``_window_in_view``)."""
    x_min, x_max, y_min, y_max = intrinsics.normalized_bounds()
    corners = np.array([[x_min, y_min], [x_max, y_min], [x_max, y_max]])
    corners = np.vstack([corners, [[x_min, y_max]]])
    try:
        footprint = camera_to_level_points(corners, roll, pitch, min_depth=1e-3)
    except ValueError:
        return False
    lower, upper = window
    window = np.array(
        [lower, [upper[0], lower[1]], upper, [lower[0], upper[1]]], dtype=float
    )
    # Inside a convex quadrilateral: on the same side of every edge.
    edges = np.roll(footprint, -1, axis=0) - footprint
    for point in window:
        offsets = point - footprint
        cross = edges[:, 0] * offsets[:, 1] - edges[:, 1] * offsets[:, 0]
        if not (np.all(cross > 0) or np.all(cross < 0)):
            return False
    return True
