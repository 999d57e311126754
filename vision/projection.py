"""The polygon the camera's coverage rasterises, and where its samples differ.

Step 1 of the renderer (vision/rendering.py): the ground contour expressed
in the camera frame, clipped to the near plane, projected and clipped to
the image plus a margin (:func:`project_ground_polygon`); then, for the
sub-pixel fills, the polygon inset by half a pixel (a fill sets every
pixel its boundary touches), the samples' offsets, and the box around the
boundary's edges inside the image where the samples can disagree.

The per-vertex loops are compiled (model/_jit.py) with the numpy forms'
operations, the same results to the bit (tests/test_compiled_kernels.py).
"""

import functools
import math

import numpy as np
from pydrake.math import RigidTransform

from model._jit import njit
from model.camera import CameraIntrinsics
from model.clipping import (
    fast_clip_polygon_to_box,
    fast_clip_polygon_to_half_space,
)
from model.fast_polygon import fast_offset_polygon

__all__ = ["project_ground_polygon"]


def project_ground_polygon(
    intrinsics: CameraIntrinsics,
    X_WC: RigidTransform,
    p_WP,
    near_distance=0.05,
    margin=None,
):
    """The pixel polygon a camera sees of a closed polygon in W.

    Args:
        intrinsics: the camera's intrinsics.
        X_WC: the camera's pose in W.
        p_WP: ``(M, 3)`` polygon vertices in W [m].
        near_distance: near clipping plane along the optical axis [m].
        margin: if given, also clip to the image enlarged by this many
            pixels on each side (0: exactly the image) [px].

    Returns:
        ``(K, 2)`` continuous pixel coordinates ``(u, v)`` of the visible
        part (``K = 0`` when none is in front of the camera).
    """
    p_CP = X_WC.inverse().multiply(np.asarray(p_WP, dtype=float).T).T
    p_CP = fast_clip_polygon_to_half_space(p_CP, p_CP[:, 2] - near_distance)
    if p_CP.shape[0] == 0:
        return np.zeros((0, 2))
    uv = intrinsics.normalized_to_pixel(p_CP[:, :2] / p_CP[:, 2:3])
    if margin is not None:
        uv = fast_clip_polygon_to_box(
            np.ascontiguousarray(uv, dtype=float),
            (-margin, -margin),
            (intrinsics.width + margin, intrinsics.height + margin),
        )
    return uv


def _inset_polygon(points, distance: float):
    """The closed polygon with every edge moved inwards by ``distance``
    (a miter offset; the turn at each vertex is capped at 120 degrees),
    its orientation by numpy."""
    following = np.concatenate((points[1:], points[:1]))
    x, y = points.T
    turn = np.sign((x * following[:, 1]).sum() - (following[:, 0] * y).sum())
    return fast_offset_polygon(points, float(turn), float(distance))


@functools.lru_cache(maxsize=8)
def _sample_offsets(s: int) -> np.ndarray:
    """The ``s x s`` sub-pixel samples' offsets ``[dx, dy]`` [px], dx the
    outer loop, as ``(s^2, 1, 2)`` (read-only)."""
    offsets = (np.arange(s) + 0.5) / s - 0.5
    grid = np.stack(np.meshgrid(offsets, offsets, indexing="ij"), axis=-1)
    grid = grid.reshape(-1, 1, 2)
    grid.flags.writeable = False
    return grid


# Pixels around a boundary edge whose samples may disagree: the half-pixel
# inset, the sub-pixel offsets and a LINE_8 fill's touched pixels stay
# within 2 px of the edge; 3 px is kept.
_BOUNDARY_MARGIN = 3


def _boundary_box(uv, shape, margin: float):
    """The pixel box ``((x0, y0), (x1, y1))`` (end exclusive) within
    :data:`_BOUNDARY_MARGIN` of every edge of the polygon ``uv`` (clipped
    to the image enlarged by ``margin``) that is not on that enlarged
    border, clipped to the image; None when the box is the whole image or
    the polygon has no such edge inside."""
    height, width = shape
    inner, x_min, y_min, x_max, y_max = _inner_edge_extent(
        uv, -margin, width + margin, height + margin
    )
    if not inner:
        return None
    x0 = math.floor(x_min) - _BOUNDARY_MARGIN
    y0 = math.floor(y_min) - _BOUNDARY_MARGIN
    x1 = math.ceil(x_max) + _BOUNDARY_MARGIN + 1
    y1 = math.ceil(y_max) + _BOUNDARY_MARGIN + 1
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, width), min(y1, height)
    if x0 == 0 and y0 == 0 and x1 == width and y1 == height:
        return None
    if x1 <= x0 or y1 <= y0:
        # Every edge off the image: the box is empty, the one fill exact.
        x1, y1 = x0, y0
    return (int(x0), int(y0)), (int(x1), int(y1))


@njit
def _inner_edge_extent(uv, low, x_high, y_high):
    """``(any, x_min, y_min, x_max, y_max)``: whether any edge of ``uv``
    is not on the border ``[low, x_high] x [low, y_high]``, and the extent
    of those edges' ends."""
    K = uv.shape[0]
    found = False
    x_min = y_min = math.inf
    x_max = y_max = -math.inf
    for k in range(K):
        k1 = k + 1 if k + 1 < K else 0
        ax, ay, bx, by = uv[k, 0], uv[k, 1], uv[k1, 0], uv[k1, 1]
        if (
            (ax <= low and bx <= low)
            or (ax >= x_high and bx >= x_high)
            or (ay <= low and by <= low)
            or (ay >= y_high and by >= y_high)
        ):
            continue
        found = True
        x_min = min(x_min, ax, bx)
        y_min = min(y_min, ay, by)
        x_max = max(x_max, ax, bx)
        y_max = max(y_max, ay, by)
    return found, x_min, y_min, x_max, y_max
