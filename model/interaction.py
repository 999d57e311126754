"""The point interaction matrix (image Jacobian) and its stack.

For a point at normalized ``(x, y)`` and depth ``Z`` and a camera twist
``nu = [vx, vy, vz, wx, wy, wz]`` in C (Chaumette and Hutchinson 2006; the
paper's eq. (flow_features) without the target-motion term)::

    xdot = -vx/Z + x vz/Z + x y wx - (1 + x^2) wy + y wz
    ydot = -vy/Z + y vz/Z + (1 + y^2) wx - x y wy - x wz
"""

from __future__ import annotations

import numpy as np

from model._validation import as_points, check_depth

__all__ = ["point_interaction_matrix", "stacked_interaction_matrix"]


def point_interaction_matrix(x, y, Z):
    """The ``(2, 6)`` interaction matrix of one point.

    Args:
        x, y: normalized image coordinates (any scalar type).
        Z: depth of the point along the optical axis [m], positive.
    """
    check_depth(Z)
    return np.array(
        [
            [-1.0 / Z, 0.0 * x, x / Z, x * y, -(1.0 + x * x), y],
            [0.0 * y, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x],
        ]
    )


def stacked_interaction_matrix(s, Z):
    """The ``(2N, 6)`` stack of the points' interaction matrices.

    Rows are ordered ``[x_1, y_1, x_2, y_2, ...]``, matching
    ``s.reshape(-1)``.

    Args:
        s: ``(N, 2)`` normalized image points.
        Z: depth [m]: a scalar (the paper's equal depths) or ``(N,)``.
    """
    s = as_points(s)
    check_depth(Z)
    x, y = s[:, 0], s[:, 1]
    inverse_Z = 1.0 / (np.asarray(Z) * np.ones_like(x))
    zero = 0.0 * x
    rows_x = np.stack(
        [-inverse_Z, zero, x * inverse_Z, x * y, -(1.0 + x * x), y], axis=1
    )
    rows_y = np.stack(
        [zero, -inverse_Z, y * inverse_Z, 1.0 + y * y, -x * y, -x], axis=1
    )
    L = np.empty((2 * s.shape[0], 6), dtype=rows_x.dtype)
    L[0::2] = rows_x
    L[1::2] = rows_y
    return L
