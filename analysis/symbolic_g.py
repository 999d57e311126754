"""Symbolic derivation of the polygon dynamics g(x~; s), checked entry by entry.

The paper's eq. (full_dynamics_matrix) is derived "with some work" and
printed; here it is derived again by machine. With symbolic vertices
``s`` and depth ``Z`` (``pydrake.symbolic``), the polygon state x~ is built
from the model's own functions (vertex mean, shoelace area, angle terms,
eqs. (s_bar1), (area_1) and (state_vec)), and the chain rule gives::

    g = (d x~ / d s) L(s, Z)

with ``L`` the stacked point interaction matrix (eq. (flow_features)).
Each entry is then compared *exactly* with the closed forms of
:func:`model.polygon.feature_interaction_matrix` and with the printed
matrix :func:`model.polygon.paper_feature_interaction_matrix`: both sides
are turned into rational functions of the vertices and ``Z``, and the
numerator of their difference must vanish coefficient by coefficient.

The area enters as ``log(A)`` with ``A`` the *signed* area, i.e. for
polygons whose vertices turn from +x towards +y; ``d log|A| = dA / A``
holds for both orientations, so g is the same for the other one.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.symbolic import Expression, Jacobian, Variable

from analysis.evaluate import is_zero_polynomial, to_rational_function
from model.interaction import stacked_interaction_matrix
from model.polygon import (
    angle_terms,
    feature_interaction_matrix,
    paper_feature_interaction_matrix,
    signed_area,
)

__all__ = [
    "SymbolicPolygon",
    "GComparison",
    "make_symbolic_polygon",
    "derive_g",
    "compare_g",
    "exactly_equal",
    "row3_ratio_on_samples",
    "regular_polygon",
]


@dataclasses.dataclass
class SymbolicPolygon:
    """Symbolic vertices and depth of an N-gon."""

    vertex_variables: np.ndarray  # (N, 2) Variables x_j, y_j [normalized]
    depth: Variable  # Z [m]

    @property
    def s(self) -> np.ndarray:
        """The vertices as an ``(N, 2)`` array of Expressions."""
        return np.vectorize(Expression, otypes=[object])(self.vertex_variables)


@dataclasses.dataclass
class GComparison:
    """Entry-by-entry agreement of the derived g with the two closed forms."""

    N: int  # vertex count
    agrees_with_exact: np.ndarray  # (4, 6) bool: model's closed form
    agrees_with_paper: np.ndarray  # (4, 6) bool: the printed matrix
    derived_row3: list[str]  # derived entries g_34, g_35 (strings)


def make_symbolic_polygon(N: int) -> SymbolicPolygon:
    """Symbolic vertices ``x_1 .. x_N``, ``y_1 .. y_N`` and depth ``Z``."""
    if N < 3:
        raise ValueError(f"N must be at least 3, got {N}")
    variables = np.array(
        [[Variable(f"x{j + 1}"), Variable(f"y{j + 1}")] for j in range(N)]
    )
    return SymbolicPolygon(variables, Variable("Z"))


def _state_positive_orientation(s):
    """x~ of eq. (state_vec), with ``log`` of the signed area."""
    N = s.shape[0]
    E1, E2 = angle_terms(s)
    return np.array(
        [
            np.sum(s[:, 0]) / N,
            np.sum(s[:, 1]) / N,
            np.log(signed_area(s)),
            E2 / E1,
        ]
    )


def derive_g(polygon: SymbolicPolygon) -> np.ndarray:
    """g = (d x~/d s) L by the chain rule, as a ``(4, 6)`` Expression array."""
    s = polygon.s
    x_tilde = _state_positive_orientation(s)
    gradient = Jacobian(x_tilde, polygon.vertex_variables.reshape(-1))
    L = stacked_interaction_matrix(s, Expression(polygon.depth))
    return gradient @ L


def exactly_equal(a, b) -> bool:
    """Exact equality of two rational expressions (see module docstring)."""
    ra, rb = to_rational_function(a), to_rational_function(b)
    left = ra.numerator() * rb.denominator()
    right = rb.numerator() * ra.denominator()
    scale = max(
        [1.0]
        + [abs(c.Evaluate()) for c in left.monomial_to_coefficient_map().values()]
        + [abs(c.Evaluate()) for c in right.monomial_to_coefficient_map().values()]
    )
    return is_zero_polynomial(left - right, scale)


def compare_g(N: int) -> GComparison:
    """Derives g for an N-gon and compares it with both closed forms."""
    polygon = make_symbolic_polygon(N)
    derived = derive_g(polygon)
    Z = Expression(polygon.depth)
    exact = feature_interaction_matrix(polygon.s, Z)
    paper = paper_feature_interaction_matrix(polygon.s, Z)
    agrees_exact = np.zeros((4, 6), dtype=bool)
    agrees_paper = np.zeros((4, 6), dtype=bool)
    for i in range(4):
        for j in range(6):
            agrees_exact[i, j] = exactly_equal(derived[i, j], exact[i, j])
            agrees_paper[i, j] = exactly_equal(derived[i, j], paper[i, j])
    return GComparison(
        N, agrees_exact, agrees_paper, [str(derived[2, 3]), str(derived[2, 4])]
    )


def regular_polygon(N, radius=0.3, center=(0.0, 0.0), phase=0.3):
    """A regular N-gon, counter-clockwise in image axes [normalized]."""
    angles = phase + 2.0 * np.pi * np.arange(N) / N
    return np.stack(
        [center[0] + radius * np.cos(angles), center[1] + radius * np.sin(angles)],
        axis=1,
    )


def row3_ratio_on_samples(N: int, count: int = 5, seed: int = 0):
    """The printed row 3 over the exact one on random polygons.

    Returns
    -------
    list of dict
        One per polygon: ``signed_area``, the ratios of ``g_34`` and
        ``g_35`` (printed / exact) and ``18 * signed_area``, which the
        ratios should equal (see model/polygon.py).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(count):
        radius = rng.uniform(0.1, 0.6)
        s = regular_polygon(N, radius, rng.uniform(-0.4, 0.4, 2), rng.uniform(0, 1))
        s = s + rng.uniform(-0.2, 0.2, s.shape) * radius
        Z = rng.uniform(2.0, 20.0)
        exact = feature_interaction_matrix(s, Z)
        printed = paper_feature_interaction_matrix(s, Z)
        A = signed_area(s)
        rows.append(
            {
                "signed_area": A,
                "ratio_g34": printed[2, 3] / exact[2, 3],
                "ratio_g35": printed[2, 4] / exact[2, 4],
                "eighteen_area": 18.0 * A,
            }
        )
    return rows
