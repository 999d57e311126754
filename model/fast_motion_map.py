"""The vertex motion map of a clipped region, compiled.

:func:`fast_vertex_motion_map` is ``model.clipped_region.vertex_motion_map``
for kinds and tangents a trusted caller built (integer codes, finite
tangents): each entry by the generic function's operations in its order, so
the matrix is the same to the bit (tests/test_compiled_kernels.py,
tests/test_extractor_exact_paths.py). Any other input goes to the generic
function, which validates it.
"""

from __future__ import annotations

import math

import numpy as np

from model._jit import njit
from model.clipped_region import MIN_CROSSING_SINE, vertex_motion_map

__all__ = ["fast_vertex_motion_map"]

# VertexKind codes as ints (model.clipped_region.VertexKind).
_ARC_ROW, _EDGE_X, _EDGE_Y, _CORNER, _ARC_COLUMN = 1, 2, 3, 4, 5


def fast_vertex_motion_map(kinds, tangents) -> np.ndarray:
    """``model.clipped_region.vertex_motion_map`` for ``(N,)`` integer
    kinds and ``(N, 2)`` finite float tangents (not checked; any other
    input goes to the generic function), compiled."""
    if not (
        isinstance(kinds, np.ndarray)
        and kinds.dtype.kind == "i"
        and isinstance(tangents, np.ndarray)
        and tangents.shape == (kinds.size, 2)
    ):
        return vertex_motion_map(kinds, tangents)
    return _motion_map_kernel(
        np.ascontiguousarray(kinds, dtype=np.int64),
        np.ascontiguousarray(tangents, dtype=np.float64),
        MIN_CROSSING_SINE,
    )


@njit
def _motion_map_kernel(codes, t, min_sine):
    """:func:`fast_vertex_motion_map`'s matrix: each entry by the generic
    function's operations in its order, starting from zero."""
    N = codes.size
    K = np.zeros((2 * N, 2 * N))
    for i in range(N):
        if codes[i] != _CORNER:
            K[2 * i, 2 * i] = K[2 * i + 1, 2 * i + 1] = 1.0
    # Each crossing's two rows, at its columns 2i and 2i + 1.
    rows = np.zeros((N, 2, 2))
    crossings = np.empty(N, np.int64)
    count = 0
    for i in range(N):
        kind = codes[i]
        if kind == _EDGE_X or kind == _EDGE_Y:
            # v = w + mu t with the component across the edge held at zero.
            axis = 1 if kind == _EDGE_X else 0
            cap = t[i, axis]
            if not abs(cap) >= min_sine:
                cap = math.copysign(min_sine, cap)
            rows[i, 0, 0] = rows[i, 1, 1] = 1.0
            for m in range(2):
                rows[i, m, axis] -= t[i, m] / cap
                K[2 * i + m, 2 * i + axis] = rows[i, m, axis]
            crossings[count] = i
            count += 1
    if count == 0:
        return K
    for k in range(N):
        kind = codes[k]
        if kind != _ARC_ROW and kind != _ARC_COLUMN:
            continue
        axis = 1 if kind == _ARC_ROW else 0
        # The crossings before and after k, cyclically.
        n = 0
        while n < count and crossings[n] < k:
            n += 1
        before = crossings[n - 1] if n > 0 else crossings[count - 1]
        after = crossings[n] if n < count else crossings[0]
        span = (after - before) % N
        if span == 0:
            span = N
        f = ((k - before) % N) / span
        # v_k = w_k + mu t_k with v_k[axis] = (1 - f) v_a[axis] + f v_b[axis].
        cap = t[k, axis]
        if not abs(cap) >= min_sine:
            cap = math.copysign(min_sine, cap)
        slide0, slide1 = t[k, 0] / cap, t[k, 1] / cap
        K[2 * k, 2 * k + axis] -= slide0
        K[2 * k + 1, 2 * k + axis] -= slide1
        for c, weight in ((before, 1.0 - f), (after, f)):
            for b in range(2):
                K[2 * k, 2 * c + b] += weight * (slide0 * rows[c, axis, b])
                K[2 * k + 1, 2 * c + b] += weight * (slide1 * rows[c, axis, b])
    return K
