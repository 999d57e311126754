"""Float fast paths of the polygon state, level mapping and point flow.

The image pipeline (vision/) calls these once a frame on float data. Each
is the float form of a scalar-generic function of ``model/``, without its
type dispatch and per-call validation, and is tested equal to it to 1e-12
(tests/test_extractor_fast_paths.py). Small point sets (N vertices, a few
crossings) are done in scalar Python arithmetic, where numpy's per-call
cost exceeds the work; IEEE operations in the same order give the same
bits either way.

- :func:`fast_signed_area`, :func:`fast_area_centroid`,
  :func:`fast_area_and_centroid`, :func:`fast_polygon_state`:
  ``model.polygon``'s ``signed_area``, ``area_centroid`` and
  ``polygon_state`` (the same arithmetic, but for the polygon state's sums,
  which run in order where numpy's sum pairwise; the same ``ValueError``
  for a degenerate polygon, raised by the generic function itself);
- :func:`level_rotation`, :func:`fast_camera_to_level_points`:
  ``model.frames.camera_to_level_points`` with ``R_VC`` in closed form;
- :func:`fast_point_flow`: ``model.interaction.stacked_interaction_matrix(s,
  Z) @ nu``, the rows written out;
- :func:`fast_offset_polygon`: a polygon's edges moved along their normals
  with mitred vertices (the camera's inset, the outline's correction to
  the region's edge);
- :func:`numpy_sum`: ``np.add.reduce`` of a float array, to the bit.

The loops over vertices are compiled (model/_jit.py), with the numpy or
Python forms' operations in the same order (tests/test_compiled_kernels.py).

A value the fast path does not take as is (a coordinate that is not finite
or beyond ``MAX_NORMALIZED_COORDINATE``, a possibly degenerate polygon) is
handed to the generic function, which raises its error.
"""

from __future__ import annotations

import math

import numpy as np

from model._jit import njit
from model._validation import MAX_NORMALIZED_COORDINATE, check_fast_depth
from model.frames import camera_to_level_points
from model.polygon import (
    MIN_AREA,
    TAN_DENOMINATOR_TOLERANCE,
    _crossing_edges,
    area_centroid,
    polygon_state,
    signed_area,
)

__all__ = [
    "fast_signed_area",
    "fast_area_centroid",
    "fast_area_and_centroid",
    "fast_area_terms",
    "fast_centroid_of_terms",
    "fast_polygon_state",
    "fast_is_simple_polygon",
    "level_rotation",
    "fast_camera_to_level_points",
    "fast_point_flow",
    "fast_offset_polygon",
    "numpy_sum",
]

# Point sets up to this size are done in scalar arithmetic.
_SCALAR_POINTS = 16


# numpy's pairwise summation: blocks of up to this many values are summed
# with eight accumulators, longer runs split in halves (at a multiple of 8).
_BLOCK = 128


@njit
def _block_sum(values, start, count):
    """numpy's sum of ``values[start : start + count]``, count <= 128: a
    plain loop below 8 values, else eight accumulators and the rest."""
    if count < 8:
        total = 0.0
        for i in range(count):
            total += values[start + i]
        return total
    r0, r1 = values[start], values[start + 1]
    r2, r3 = values[start + 2], values[start + 3]
    r4, r5 = values[start + 4], values[start + 5]
    r6, r7 = values[start + 6], values[start + 7]
    i = 8
    while i < count - count % 8:
        k = start + i
        r0 += values[k]
        r1 += values[k + 1]
        r2 += values[k + 2]
        r3 += values[k + 3]
        r4 += values[k + 4]
        r5 += values[k + 5]
        r6 += values[k + 6]
        r7 += values[k + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        total += values[start + i]
        i += 1
    return total


@njit
def _pairwise(values, start, count):
    """numpy's pairwise sum of ``values[start : start + count]``: the
    halving recursion walked with an explicit stack (numba's cache cannot
    reload a recursive function)."""
    starts = np.empty(64, np.int64)
    counts = np.empty(64, np.int64)
    lefts = np.empty(64)
    has_left = np.zeros(64, np.bool_)
    depth = 0
    starts[0], counts[0] = start, count
    while True:
        n = counts[depth]
        if n > _BLOCK:  # descend into the left half
            half = n // 2
            half -= half % 8
            depth += 1
            starts[depth], counts[depth] = starts[depth - 1], half
            has_left[depth] = False
            continue
        value = _block_sum(values, starts[depth], n)
        # Hand the value up: a parent without its left half takes it and
        # goes on to its right half; one with it adds the two.
        while True:
            if depth == 0:
                return value
            parent = depth - 1
            half = counts[parent] // 2
            half -= half % 8
            if not has_left[parent]:
                has_left[parent] = True
                lefts[parent] = value
                starts[depth] = starts[parent] + half
                counts[depth] = counts[parent] - half
                has_left[depth] = False
                break
            value = lefts[parent] + value
            depth = parent


@njit
def numpy_sum(values):
    """``np.add.reduce`` of a 1-D float array, to the bit: numpy starts
    from its identity, 0.0, and adds the pairwise sum
    (tests/test_compiled_kernels.py)."""
    return 0.0 + _pairwise(values, 0, values.size)


def _plain(s) -> bool:
    """True for finite coordinates within ``MAX_NORMALIZED_COORDINATE``
    (NaN fails the comparison)."""
    return bool(np.abs(s).max() <= MAX_NORMALIZED_COORDINATE)


def _cross_terms(s):
    """``model.polygon._cross_terms`` without ``np.roll``."""
    x, y = s[:, 0], s[:, 1]
    x_next = np.concatenate((x[1:], x[:1]))
    y_next = np.concatenate((y[1:], y[:1]))
    return x * y_next - x_next * y, x_next, y_next


def fast_signed_area(s) -> float:
    """``model.polygon.signed_area`` of an ``(N, 2)`` float array, N >= 3."""
    s = np.asarray(s, dtype=float)
    if s.ndim != 2 or s.shape[0] < 3 or s.shape[1] != 2 or not _plain(s):
        return float(signed_area(s))
    d, _, _ = _cross_terms(s)
    return float(0.5 * d.sum())


def fast_area_centroid(s):
    """``model.polygon.area_centroid`` of an ``(N, 2)`` float array.

    Raises:
        ValueError: as the generic function, for a degenerate polygon.
    """
    _, centroid = fast_area_and_centroid(s)
    return area_centroid(s) if centroid is None else centroid  # raises


def fast_area_and_centroid(s):
    """``(signed_area(s), area_centroid(s))`` of an ``(N, 2)`` float array,
    from one set of cross terms; the centroid is None for a degenerate
    polygon (where ``area_centroid`` raises).

    Raises:
        ValueError: as ``signed_area``, for fewer than 3 points or a
            coordinate that is not finite or too large.
    """
    A, terms = fast_area_terms(s)
    return A, None if terms is None else fast_centroid_of_terms(terms)


def fast_area_terms(s):
    """``(signed_area(s), terms)`` of an ``(N, 2)`` float array: ``terms``
    the cross terms :func:`fast_centroid_of_terms` takes, None for a
    degenerate polygon (where ``area_centroid`` raises).

    Raises:
        ValueError: as ``signed_area``, for fewer than 3 points or a
            coordinate that is not finite or too large.
    """
    s = np.asarray(s, dtype=float)
    if s.ndim != 2 or s.shape[0] < 3 or s.shape[1] != 2:
        signed_area(s)  # raises
    # _plain(s) and _area_tolerance(s) from one largest |coordinate|
    # (np.add.reduce is ndarray.sum without its wrapper).
    largest = float(np.abs(s).max())
    if not largest <= MAX_NORMALIZED_COORDINATE:
        signed_area(s)  # raises: not finite, or too large
    d, x_next, y_next = _cross_terms(s)
    A = 0.5 * numpy_sum(d)
    if not abs(A) > MIN_AREA * max(1.0, largest) ** 2:
        return float(A), None
    return float(A), (s, d, x_next, y_next, A)


def fast_centroid_of_terms(terms) -> np.ndarray:
    """``area_centroid(s)`` from the cross terms of
    :func:`fast_area_terms` (not None)."""
    s, d, x_next, y_next, A = terms
    return _centroid_kernel(s, d, x_next, y_next, 6.0 * A)


@njit
def _centroid_kernel(s, d, x_next, y_next, scale):
    """The centroid's two sums, numpy's pairwise ones, over ``scale``."""
    K = d.size
    terms_x = np.empty(K)
    terms_y = np.empty(K)
    for k in range(K):
        terms_x[k] = (s[k, 0] + x_next[k]) * d[k]
        terms_y[k] = (s[k, 1] + y_next[k]) * d[k]
    centroid = np.empty(2)
    centroid[0] = numpy_sum(terms_x) / scale
    centroid[1] = numpy_sum(terms_y) / scale
    return centroid


@njit
def _clearly_simple_kernel(s) -> bool:
    """:func:`_is_clearly_simple` of an ``(N, 2)`` float array, compiled."""
    N = s.shape[0]
    ex = np.empty(N)
    ey = np.empty(N)
    for k in range(N):
        k1 = k + 1 if k + 1 < N else 0
        ex[k] = s[k1, 0] - s[k, 0]
        ey[k] = s[k1, 1] - s[k, 1]
    for k in range(N):
        k1 = k + 1 if k + 1 < N else 0
        if not ex[k] * ey[k1] - ey[k] * ex[k1] != 0:
            return False
    for i in range(N):
        i1 = i + 1 if i + 1 < N else 0
        px, py, vx, vy = s[i, 0], s[i, 1], ex[i], ey[i]
        for j in range(i + 2, N):
            if i == 0 and j == N - 1:
                continue
            j1 = j + 1 if j + 1 < N else 0
            qx, qy, ux, uy = s[j, 0], s[j, 1], ex[j], ey[j]
            # p1 and p2 against the edge q, then q1 and q2 against the edge p.
            d0 = ux * (py - qy) - uy * (px - qx)
            d1 = ux * (s[i1, 1] - qy) - uy * (s[i1, 0] - qx)
            d2 = vx * (qy - py) - vy * (qx - px)
            d3 = vx * (s[j1, 1] - py) - vy * (s[j1, 0] - px)
            if not (d0 != 0 and d1 != 0 and d2 != 0 and d3 != 0):
                return False
            if (d0 > 0) != (d1 > 0) and (d2 > 0) != (d3 > 0):
                return False
    return True


def _is_clearly_simple(points) -> bool:
    """True when ``_crossing_edges(s)`` is None without a collinear case:
    no adjacent edges parallel, no orientation test zero and no pair of
    edges that cross. False means: ask ``_crossing_edges``. The same
    operations as ``_crossing_edges``'s, compiled (the ``(N, 2)`` float
    array or ``[x, y]`` list ``points``): each orientation test of ``c``
    against the edge ``(a, b)`` is ``(bx - ax) (cy - ay) - (by - ay) (cx -
    ax)``, the edge's differences computed once."""
    return bool(_clearly_simple_kernel(np.asarray(points, dtype=float)))


def fast_is_simple_polygon(s) -> bool:
    """``model.polygon.is_simple_polygon`` of an ``(N, 2)`` float array:
    the compiled test of :func:`_is_clearly_simple` first, the exact test
    where that one cannot tell (the same answer)."""
    return bool(_clearly_simple_kernel(s)) or _crossing_edges(s) is None


def fast_polygon_state(s):
    """``model.polygon.polygon_state`` of an ``(N, 2)`` float array.

    Raises:
        ValueError: as the generic function (a degenerate or
            self-intersecting polygon, a singular angle).
    """
    s = np.asarray(s, dtype=float)
    if s.ndim != 2 or s.shape[0] < 3 or s.shape[1] != 2:
        return polygon_state(s)  # raises
    points = s.tolist()
    N = len(points)
    largest = 0.0
    for x, y in points:
        a, b = abs(x), abs(y)
        if not (a <= MAX_NORMALIZED_COORDINATE and b <= MAX_NORMALIZED_COORDINATE):
            return polygon_state(s)  # raises: not finite, or too large
        largest = max(largest, a, b)
    mean_x = sum(x for x, _ in points) / N
    mean_y = sum(y for _, y in points) / N
    A = 0.0
    for (x, y), (x_next, y_next) in zip(points, points[1:] + points[:1], strict=True):
        A += x * y_next - x_next * y
    A *= 0.5
    # model.polygon._area_tolerance.
    if not abs(A) > MIN_AREA * max(1.0, largest) ** 2:
        return polygon_state(s)  # raises
    if not fast_is_simple_polygon(s):
        return polygon_state(s)  # raises
    E1 = points[0][0] + points[1][0] - 2.0 * mean_x
    E2 = points[0][1] + points[1][1] - 2.0 * mean_y
    if not abs(E1) > TAN_DENOMINATOR_TOLERANCE:
        return polygon_state(s)  # raises
    return np.array([mean_x, mean_y, math.log(abs(A)), E2 / E1])


def level_rotation(roll: float, pitch: float) -> np.ndarray:
    """``R_VC = R_BC^T Ry(pitch) Rx(roll) R_BC`` (model/frames.py), the
    rotation of :func:`model.frames.camera_to_level_points`, as a float
    ``(3, 3)`` array in closed form.

    ``R_BC`` is a signed permutation, so ``R_VC`` is ``R_HB`` with rows and
    columns swapped and signs flipped: ``R_VC[i, j] = s_i s_j R_HB[p_i,
    p_j]`` with ``p = (1, 0, 2)``, ``s = (-1, -1, -1)``.
    """
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    # R_HB = Ry(pitch) Rx(roll) = [[cp, sp sr, sp cr], [0, cr, -sr],
    # [-sp, cp sr, cp cr]].
    return np.array(
        [
            [cr, 0.0, -sr],
            [sp * sr, cp, sp * cr],
            [cp * sr, -sp, cp * cr],
        ]
    )


def fast_camera_to_level_points(s_C, roll: float, pitch: float, min_depth=None):
    """``model.frames.camera_to_level_points`` of ``(K, 2)`` float points
    (the generic function's ray rotation, with ``R_VC`` in closed form).

    Raises:
        ValueError: as the generic function, if ``min_depth`` is given and
            a ray is not in front of V by more than it.
    """
    R = level_rotation(roll, pitch)
    rays = np.empty((s_C.shape[0], 3))
    rays[:, :2] = s_C
    rays[:, 2] = 1.0
    rays = rays @ R.T
    # np.minimum.reduce: ndarray.min without its wrapper (inf for none).
    nearest = np.minimum.reduce(rays[:, 2]) if rays.shape[0] else np.inf
    if min_depth is not None and not nearest > min_depth:
        return camera_to_level_points(s_C, roll, pitch, min_depth)  # raises
    return rays[:, :2] / rays[:, 2:3]


def fast_point_flow(s, Z: float, nu) -> np.ndarray:
    """``(stacked_interaction_matrix(s, Z) @ nu).reshape(-1, 2)``: the image
    velocities ``(N, 2)`` of float points ``s`` at depth ``Z`` under the
    twist ``nu`` [1/s] (model/interaction.py's rows).

    A few points are done in scalar arithmetic, more in numpy: the same
    operations either way."""
    check_fast_depth(Z)
    if isinstance(nu, np.ndarray) and nu.dtype == np.float64 and nu.shape == (6,):
        vx, vy, vz, wx, wy, wz = nu.tolist()
    else:
        vx, vy, vz, wx, wy, wz = (float(v) for v in nu)
    inverse_Z = 1.0 / Z
    tx, ty, sz = -vx * inverse_Z, -vy * inverse_Z, vz * inverse_Z
    if s.shape[0] <= _SCALAR_POINTS:
        rows = []
        for x, y in s.tolist():
            xy = x * y
            rows.append(
                (
                    tx + x * sz + xy * wx - (1.0 + x * x) * wy + y * wz,
                    ty + y * sz + (1.0 + y * y) * wx - xy * wy - x * wz,
                )
            )
        return np.array(rows).reshape(-1, 2)
    x, y = s[:, 0], s[:, 1]
    xy = x * y
    out = np.empty((s.shape[0], 2))
    out[:, 0] = tx + x * sz + xy * wx - (1.0 + x * x) * wy + y * wz
    out[:, 1] = ty + y * sz + (1.0 + y * y) * wx - xy * wy - x * wz
    return out


def fast_offset_polygon(points, sign: float, distance=None, scale: float = 1.0):
    """The closed ``(K, 2)`` float polygon with every edge moved along its
    normal ``sign (-e_y, e_x) / |e|`` (``|e|`` at least 1e-12) and each
    vertex by the mean of its two edges' distances over ``max(1 + n_k .
    n_{k-1}, 0.5)`` along ``n_k + n_{k-1}`` (a mitre, its turn capped at
    120 degrees), then times ``scale``.

    Args:
        points: ``(K, 2)`` float vertices.
        sign: +1 moves a counter-clockwise polygon's edges inwards, -1
            outwards (0: no move).
        distance: every edge's distance, or None for a pixel outline's
            ``0.5 max(|n_x|, |n_y|)`` (its centres' bias from the edge).
        scale: the result's factor.
    """
    staircase = distance is None
    return _offset_kernel(
        points, float(sign), 0.0 if staircase else float(distance), staircase, scale
    )


@njit
def _offset_kernel(points, sign, distance, staircase, scale):
    """:func:`fast_offset_polygon`'s vertices."""
    K = points.shape[0]
    nx = np.empty(K)
    ny = np.empty(K)
    moved = np.empty(K)
    for k in range(K):
        k1 = k + 1 if k + 1 < K else 0
        ex = points[k1, 0] - points[k, 0]
        ey = points[k1, 1] - points[k, 1]
        length = np.hypot(ex, ey)
        length = length if length >= 1e-12 else 1e-12
        nx[k] = sign * -ey / length
        ny[k] = sign * ex / length
        moved[k] = 0.5 * max(abs(nx[k]), abs(ny[k])) if staircase else distance
    out = np.empty((K, 2))
    for k in range(K):
        p = k - 1 if k > 0 else K - 1  # the edge into the vertex
        denominator = 1.0 + (nx[k] * nx[p] + ny[k] * ny[p])
        shift = (0.5 * (moved[k] + moved[p])) / (
            denominator if denominator >= 0.5 else 0.5
        )
        out[k, 0] = (points[k, 0] + shift * (nx[k] + nx[p])) * scale
        out[k, 1] = (points[k, 1] + shift * (ny[k] + ny[p])) * scale
    return out
