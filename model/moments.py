"""Image moments of a polygon, and the classical moment features.

The classical alternative the paper compares against (its refs.
burlacu2014predictive, chaumette2004image) servoes image *moments* of the
region rather than the paper's vertex-based state. For a polygon the
moments follow in closed form from Green's theorem (Steger 1996); with
``d_j = x_j y_{j+1} - x_{j+1} y_j`` and ``A`` the signed area:

    m00 = A,  m10 = 1/6 sum (x_j + x_{j+1}) d_j,
    m20 = 1/12 sum (x_j^2 + x_j x_{j+1} + x_{j+1}^2) d_j,
    m11 = 1/24 sum (2 x_j y_j + x_j y_{j+1} + x_{j+1} y_j
                    + 2 x_{j+1} y_{j+1}) d_j

and likewise ``m01``, ``m02``. The features of Tahri and Chaumette (2005)
for a downward camera (a target plane parallel to the image):
``a_n = Z* sqrt(a* / a)``, ``x_n = a_n x_g``, ``y_n = a_n y_g`` and the
orientation ``alpha = 1/2 atan2(2 mu11, mu20 - mu02)``; their interaction
matrix for the translations and the yaw is ``-I`` (decoupled), which is
what makes the classical law simple.
"""

import math
import numbers

import numpy as np

from model._validation import as_points, check_depth
from model.fast_polygon import fast_is_simple_polygon
from model.polygon import area_tolerance

__all__ = ["polygon_moments", "moment_features"]


def polygon_moments(s):
    """``(m00, m10, m01, m20, m11, m02)`` of a polygon's region.

    Oriented like the vertices: all change sign with the vertex order, so
    ratios such as the centroid do not. Float arrays only.

    Args:
        s: ``(N, 2)`` vertices, N >= 3.

    Raises:
        TypeError: for complex, symbolic or non-numeric vertices.
        ValueError: as ``model._validation.as_points``.
    """
    s = as_points(s, min_count=3)
    if s.dtype != float:
        raise TypeError(f"polygon_moments needs float vertices, got {s.dtype}")
    x, y = s[:, 0], s[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    d = x * yn - xn * y
    return (
        0.5 * np.sum(d),
        np.sum((x + xn) * d) / 6.0,
        np.sum((y + yn) * d) / 6.0,
        np.sum((x * x + x * xn + xn * xn) * d) / 12.0,
        np.sum((2 * x * y + x * yn + xn * y + 2 * xn * yn) * d) / 24.0,
        np.sum((y * y + y * yn + yn * yn) * d) / 12.0,
    )


def moment_features(s, desired_depth: float, desired_area: float):
    """The classical features ``[x_n, y_n, a_n, alpha]`` of a polygon.

    Args:
        s: ``(N, 2)`` vertices, normalized coordinates.
        desired_depth: ``Z*`` [m], the depth at the desired view.
        desired_area: ``a*`` [normalized^2], the area at the desired view.

    Returns:
        ``(4,)`` array: ``a_n`` is in metres (it equals the depth when the
        area is the desired one), ``x_n, y_n`` too, ``alpha`` in radians in
        ``(-pi/2, pi/2]``.

    Raises:
        TypeError: for complex or non-numeric values.
        ValueError: a degenerate polygon (its area not above
            ``model.polygon.area_tolerance``, or not simple), a depth
            outside ``model._validation.DEPTH_RANGE``, an area that is not
            positive and finite.
    """
    check_depth(desired_depth, "desired_depth")
    if not isinstance(desired_area, numbers.Real) or isinstance(desired_area, bool):
        raise TypeError(
            f"desired_area must be a real number, got {type(desired_area).__name__}"
        )
    if not (math.isfinite(desired_area) and desired_area > 0):
        raise ValueError(f"desired_area must be positive, got {desired_area!r}")
    m00, m10, m01, m20, m11, m02 = polygon_moments(s)
    tolerance = area_tolerance(s)
    if not abs(m00) > tolerance:
        raise ValueError(
            f"the polygon is degenerate: its area {float(abs(m00))!r} is not "
            f"above {tolerance:.3g} (model.polygon.area_tolerance)"
        )
    if not fast_is_simple_polygon(as_points(s, min_count=3)):
        raise ValueError("the polygon is degenerate: it is not simple")
    x_g, y_g = m10 / m00, m01 / m00
    mu20 = m20 / m00 - x_g * x_g
    mu02 = m02 / m00 - y_g * y_g
    mu11 = m11 / m00 - x_g * y_g
    a_n = desired_depth * math.sqrt(desired_area) / math.sqrt(abs(m00))
    alpha = 0.5 * math.atan2(2.0 * mu11, mu20 - mu02)
    return np.array([a_n * x_g, a_n * y_g, a_n, alpha])
