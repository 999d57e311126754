"""The polygon state of the paper and its dynamics g(x~; s).

The state (the paper's eq. (state_vec))::

    x~ = [xbar, ybar, log(sigma), tan(a)]

with ``(xbar, ybar)`` the mean of the ``N`` vertices, ``sigma`` the area
(shoelace formula, eq. (area_1)) and ``tan(a) = E2 / E1`` with
``E2 = y_1 + y_2 - 2 ybar`` and ``E1 = x_1 + x_2 - 2 xbar``: vertices 0 and
1 (the paper's 1 and 2) are the reference vertices.

Vertex arrays ``s`` are ``(N, 2)``; stacked vectors and gradients use the
order ``[x_1, y_1, x_2, y_2, ...]`` of ``s.reshape(-1)``.

The dynamics ``x~dot = g(x~; s) nu`` (eq. (full_dynamics_matrix)): rows 1,
2 and 4 are exact as printed. Row 3 as printed, ``9 sum((y_j + y_{j+1})
d_j)``, is not the derivative of ``log(sigma)``; the exact row is
``[0, 0, 2/Z, 3 y_c, -3 x_c, 0]`` with ``(x_c, y_c)`` the *area* centroid
(see docs/design.md). :func:`feature_interaction_matrix` is exact;
:func:`paper_feature_interaction_matrix` keeps the printed row for studies.
"""

from __future__ import annotations

import numpy as np

from model._validation import as_points, check_depth, is_numeric
from model.interaction import stacked_interaction_matrix

__all__ = [
    "MIN_AREA",
    "TAN_DENOMINATOR_TOLERANCE",
    "area_tolerance",
    "is_simple_polygon",
    "signed_area",
    "polygon_area",
    "area_centroid",
    "angle_terms",
    "polygon_state",
    "polygon_state_gradient",
    "feature_interaction_matrix",
    "paper_feature_interaction_matrix",
    "select_feature_matrix",
    "exact_feature_interaction_matrix_by_chain_rule",
]

# Polygons with a smaller area (normalized units, about 6e-6 px^2 at the
# authors' focal length) are degenerate: log(sigma) is not defined. For
# vertices beyond unit magnitude the bound scales with the square of the
# largest coordinate (:func:`area_tolerance`): the shoelace sum's rounding
# grows so, and collinear points far out would otherwise pass.
MIN_AREA = 1e-10

# |E1| = |x_1 + x_2 - 2 xbar| below this (normalized units, 2.5e-4 px at the
# authors' focal length) makes tan(a) singular: an error, never a huge
# number. The extractor chooses reference vertices far from it.
TAN_DENOMINATOR_TOLERANCE = 1e-6


def _cross_terms(s):
    """``d_j = x_j y_{j+1} - x_{j+1} y_j`` and the next vertices."""
    x, y = s[:, 0], s[:, 1]
    x_next, y_next = np.roll(x, -1), np.roll(y, -1)
    return x * y_next - x_next * y, x_next, y_next


def signed_area(s):
    """Shoelace area ``(1/2) sum d_j``; positive when the vertices turn
    from the image's +x axis towards its +y axis."""
    s = as_points(s, min_count=3)
    d, _, _ = _cross_terms(s)
    return 0.5 * np.sum(d)


def polygon_area(s):
    """The area ``sigma = |signed_area(s)|`` of the paper's eq. (area_1)."""
    return abs(signed_area(s))


def area_tolerance(s) -> float:
    """The area a numeric polygon must exceed: :data:`MIN_AREA` times the
    square of its largest coordinate magnitude, if that is above 1.

    Args:
        s: ``(N, 2)`` numeric vertices.
    """
    s = as_points(s)
    if not is_numeric(s):
        raise TypeError("area_tolerance needs numeric vertices")
    return _area_tolerance(s)


def _area_tolerance(s) -> float:
    return MIN_AREA * max(1.0, float(np.max(np.abs(s)))) ** 2


def _check_area(A, s):
    if is_numeric(A) and is_numeric(s):
        tolerance = _area_tolerance(s)
        if not abs(A) > tolerance:
            raise ValueError(
                f"the polygon is degenerate: its area {float(abs(A))!r} is not "
                f"above {tolerance:.3g} (MIN_AREA = {MIN_AREA} scaled by its largest "
                "coordinate)"
            )


def _orientation_signs(a, b, c):
    """Signs of the cross products ``(b - a) x (c - a)``, row-wise."""
    return np.sign(
        (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
        - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
    )


def _within_box(a, b, p):
    """Whether ``p`` lies in the bounding box of segment ``ab``, row-wise."""
    return np.all((np.minimum(a, b) <= p) & (p <= np.maximum(a, b)), axis=-1)


def _crossing_edges(s):
    """The first pair ``(i, j)`` of edges that meet although they should
    not, or None. Edge ``i`` joins vertices ``i`` and ``i + 1``."""
    N = s.shape[0]
    start, end = s, np.roll(s, -1, axis=0)
    # Adjacent edges meet only at their shared vertex: not if they fold back.
    u, v = end - start, np.roll(end - start, -1, axis=0)
    folded = (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0] == 0) & (np.sum(u * v, 1) < 0)
    if np.any(folded):
        i = int(np.argmax(folded))
        return i, (i + 1) % N
    i, j = np.triu_indices(N, k=2)
    keep = ~((i == 0) & (j == N - 1))
    i, j = i[keep], j[keep]
    if i.size == 0:
        return None
    p1, p2, q1, q2 = start[i], end[i], start[j], end[j]
    d1 = _orientation_signs(q1, q2, p1)
    d2 = _orientation_signs(q1, q2, p2)
    d3 = _orientation_signs(p1, p2, q1)
    d4 = _orientation_signs(p1, p2, q2)
    meet = ((d1 * d2 < 0) & (d3 * d4 < 0)) | (
        ((d1 == 0) & _within_box(q1, q2, p1))
        | ((d2 == 0) & _within_box(q1, q2, p2))
        | ((d3 == 0) & _within_box(p1, p2, q1))
        | ((d4 == 0) & _within_box(p1, p2, q2))
    )
    if not np.any(meet):
        return None
    k = int(np.argmax(meet))
    return int(i[k]), int(j[k])


def is_simple_polygon(s) -> bool:
    """Whether a numeric polygon is simple: no two edges meet except
    adjacent ones at their shared vertex (touching counts as meeting).

    The polygon state of a self-intersecting polygon is not the paper's:
    its shoelace area is a difference of lobes and its region is
    undefined. O(N^2) in the vertex count.

    Args:
        s: ``(N, 2)`` numeric vertices, N >= 3.

    Raises:
        TypeError: for symbolic or autodiff vertices.
    """
    s = as_points(s, min_count=3)
    if not is_numeric(s):
        raise TypeError("is_simple_polygon needs numeric vertices")
    return _crossing_edges(s) is None


def _check_simple(s):
    if is_numeric(s):
        crossing = _crossing_edges(s)
        if crossing is not None:
            i, j = crossing
            raise ValueError(
                f"the polygon is degenerate: it is not simple, its edges {i} "
                f"and {j} meet (edge k joins vertices k and k + 1)"
            )


def area_centroid(s):
    """The centroid of the polygon's *area* (not of its vertices).

    ``x_c = (1 / (6 A)) sum (x_j + x_{j+1}) d_j`` and likewise ``y_c``,
    with ``A`` the signed area. Raises ``ValueError`` for a degenerate
    polygon.
    """
    s = as_points(s, min_count=3)
    d, x_next, y_next = _cross_terms(s)
    A = 0.5 * np.sum(d)
    _check_area(A, s)
    return np.array(
        [
            np.sum((s[:, 0] + x_next) * d) / (6.0 * A),
            np.sum((s[:, 1] + y_next) * d) / (6.0 * A),
        ]
    )


def angle_terms(s):
    """``(E1, E2)`` of the angle feature, ``tan(a) = E2 / E1``."""
    s = as_points(s, min_count=3)
    mean = np.sum(s, axis=0) / s.shape[0]
    return (
        s[0, 0] + s[1, 0] - 2.0 * mean[0],
        s[0, 1] + s[1, 1] - 2.0 * mean[1],
    )


def _check_angle_denominator(E1):
    if is_numeric(E1) and not abs(E1) > TAN_DENOMINATOR_TOLERANCE:
        raise ValueError(
            f"tan(a) is singular: its denominator x_1 + x_2 - 2 xbar = {E1!r} "
            f"is within TAN_DENOMINATOR_TOLERANCE = "
            f"{TAN_DENOMINATOR_TOLERANCE} of zero; choose other reference "
            "vertices"
        )


def polygon_state(s):
    """The paper's state ``[xbar, ybar, log(sigma), tan(a)]``.

    Raises ``ValueError`` for fewer than 3 vertices, non-finite
    coordinates, a degenerate polygon (its area not above
    :func:`area_tolerance`, or not simple: :func:`is_simple_polygon`) or a
    singular angle; ``TypeError`` for complex or non-numeric values.
    """
    s = as_points(s, min_count=3)
    N = s.shape[0]
    mean = np.sum(s, axis=0) / N
    A = signed_area(s)
    _check_area(A, s)
    _check_simple(s)
    E1, E2 = angle_terms(s)
    _check_angle_denominator(E1)
    return np.array([mean[0], mean[1], np.log(abs(A)), E2 / E1])


def polygon_state_gradient(s):
    """The ``(4, 2N)`` gradient of :func:`polygon_state` w.r.t. ``s``.

    Raises as :func:`polygon_state`.
    """
    s = as_points(s, min_count=3)
    N = s.shape[0]
    x, y = s[:, 0], s[:, 1]
    A = signed_area(s)
    _check_area(A, s)
    _check_simple(s)
    E1, E2 = angle_terms(s)
    _check_angle_denominator(E1)
    tan_a = E2 / E1
    # d(log|A|)/d s_j = (1 / (2 A)) [y_{j+1} - y_{j-1}, x_{j-1} - x_{j+1}].
    dlog_dx = (np.roll(y, -1) - np.roll(y, 1)) / (2.0 * A)
    dlog_dy = (np.roll(x, 1) - np.roll(x, -1)) / (2.0 * A)
    # dE1/dx_j = dE2/dy_j = [j in {0, 1}] - 2/N.
    dE = np.full(N, -2.0 / N)
    dE[:2] += 1.0
    G = np.zeros((4, 2 * N), dtype=np.result_type(dlog_dx, tan_a, float))
    G[0, 0::2] = 1.0 / N
    G[1, 1::2] = 1.0 / N
    G[2, 0::2] = dlog_dx
    G[2, 1::2] = dlog_dy
    G[3, 0::2] = -tan_a / E1 * dE
    G[3, 1::2] = dE / E1
    return G


def _rows_1_2_4(s, Z):
    """Rows 1, 2 and 4 of g, as printed in the paper (they are exact)."""
    N = s.shape[0]
    x, y = s[:, 0], s[:, 1]
    xbar, ybar = np.sum(x) / N, np.sum(y) / N
    mean_xy = np.sum(x * y) / N
    E1, E2 = angle_terms(s)
    _check_angle_denominator(E1)
    tan_a = E2 / E1
    # g_44, g_45, g_46 of the paper.
    sum_y2 = y[0] ** 2 + y[1] ** 2 - 2.0 * np.sum(y * y) / N
    sum_x2 = x[0] ** 2 + x[1] ** 2 - 2.0 * np.sum(x * x) / N
    sum_xy = x[0] * y[0] + x[1] * y[1] - 2.0 * mean_xy
    g44 = sum_y2 / E1 - tan_a * sum_xy / E1
    g45 = tan_a * sum_x2 / E1 - sum_xy / E1
    g46 = -(tan_a**2) - 1.0
    zero = 0.0 * xbar
    row1 = [-1.0 / Z + zero, zero, xbar / Z, mean_xy, -(1.0 + np.sum(x * x) / N), ybar]
    row2 = [zero, -1.0 / Z + zero, ybar / Z, 1.0 + np.sum(y * y) / N, -mean_xy, -xbar]
    row4 = [zero, zero, zero, g44, g45, g46]
    return row1, row2, row4


def feature_interaction_matrix(s, Z):
    """The exact ``(4, 6)`` g(x~; s) of ``x~dot = g nu``, in closed form.

    Eq. (full_dynamics_matrix) of the paper, with row 3 corrected to
    ``[0, 0, 2/Z, 3 y_c, -3 x_c, 0]`` (area centroid; see docs/design.md).

    Args:
        s: ``(N, 2)`` vertices, N >= 3, normalized coordinates.
        Z: the common depth of the vertices [m], positive.
    """
    s = as_points(s, min_count=3)
    check_depth(Z)
    row1, row2, row4 = _rows_1_2_4(s, Z)
    x_c, y_c = area_centroid(s)
    zero = 0.0 * x_c
    row3 = [zero, zero, 2.0 / Z + zero, 3.0 * y_c, -3.0 * x_c, zero]
    return np.array([row1, row2, row3, row4])


def paper_feature_interaction_matrix(s, Z):
    """g(x~; s) with row 3 *exactly as printed* in the paper.

    Row 3 reads ``[0, 0, 2/Z, 9 sum((y_j + y_{j+1}) d_j),
    -9 sum((x_j + x_{j+1}) d_j), 0]``. It is wrong (the exact entries are
    ``3 y_c`` and ``-3 x_c``, a ratio of ``18 A`` with ``A`` the signed
    area); it is kept, named as such, to study its effect.
    """
    s = as_points(s, min_count=3)
    check_depth(Z)
    row1, row2, row4 = _rows_1_2_4(s, Z)
    d, x_next, y_next = _cross_terms(s)
    _check_area(0.5 * np.sum(d), s)
    zero = 0.0 * row1[2]
    row3 = [
        zero,
        zero,
        2.0 / Z + zero,
        9.0 * np.sum((s[:, 1] + y_next) * d),
        -9.0 * np.sum((s[:, 0] + x_next) * d),
        zero,
    ]
    return np.array([row1, row2, row3, row4])


def select_feature_matrix(g_form):
    """:func:`feature_interaction_matrix` for ``"exact"``,
    :func:`paper_feature_interaction_matrix` for ``"paper"``, else
    ``ValueError``."""
    if g_form == "exact":
        return feature_interaction_matrix
    if g_form == "paper":
        return paper_feature_interaction_matrix
    raise ValueError(f"g_form must be 'exact' or 'paper', got {g_form!r}")


def exact_feature_interaction_matrix_by_chain_rule(s, Z):
    """``polygon_state_gradient(s) @ stacked_interaction_matrix(s, Z)``.

    The definition of g by the chain rule, used to check the closed forms.
    """
    return polygon_state_gradient(s) @ stacked_interaction_matrix(s, Z)
