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

The printed row 3 (log-area) is not the derivative of log(A) (see
docs/design.md): :func:`row3_ratio_on_samples` measures the ratio of the
printed entries to the exact ones, ``18 A``. :func:`run_g_derivation_study`
gives the report's :class:`GDerivationFinding`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.symbolic import Expression, Jacobian, Variable

from analysis.config import desired_polygon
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
    "Row3Ratio",
    "row3_ratio_on_samples",
    "RATIO_VERTEX_COUNT",
    "RATIO_SAMPLES",
    "GDerivationFinding",
    "run_g_derivation_study",
]

# The printed row 3 over the exact one is measured on this many random
# polygons of this many vertices.
RATIO_VERTEX_COUNT = 4
RATIO_SAMPLES = 4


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

    def paper_disagreeing_entries(self) -> list[str]:
        """Names ``g_ij`` (1-based) of the printed entries that are wrong."""
        return [f"g_{i + 1}{j + 1}" for i, j in np.argwhere(~self.agrees_with_paper)]


def make_symbolic_polygon(N: int) -> SymbolicPolygon:
    """Symbolic vertices ``x_1 .. x_N``, ``y_1 .. y_N`` and depth ``Z``.

    Args:
        N: vertex count.

    Raises:
        ValueError: if ``N < 3``.
    """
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
    """g = (d x~/d s) L by the chain rule, as a ``(4, 6)`` Expression array.

    Args:
        polygon: the symbolic vertices and depth.
    """
    s = polygon.s
    x_tilde = _state_positive_orientation(s)
    gradient = Jacobian(x_tilde, polygon.vertex_variables.reshape(-1))
    L = stacked_interaction_matrix(s, Expression(polygon.depth))
    return gradient @ L


def exactly_equal(a, b) -> bool:
    """Exact equality of two rational expressions (see module docstring).

    Args:
        a: an ``Expression`` built from ``+ - * /`` and integer powers.
        b: another.
    """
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
    """Derives g for an N-gon and compares it with both closed forms.

    Args:
        N: vertex count.
    """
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


@dataclasses.dataclass
class Row3Ratio:
    """The printed row 3 over the exact one on one polygon."""

    signed_area: float  # A [normalized^2]
    ratio_g34: float  # printed g_34 / exact g_34
    ratio_g35: float  # printed g_35 / exact g_35
    eighteen_area: float  # 18 A, which both ratios should equal


def row3_ratio_on_samples(N: int, count: int = 5, seed: int = 0) -> list[Row3Ratio]:
    """The printed row 3 over the exact one on random polygons.

    Args:
        N: vertex count.
        count: number of polygons.
        seed: seed of the polygons and depths.

    Returns:
        One :class:`Row3Ratio` per polygon (see model/polygon.py for why
        the ratio is ``18 A``).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(count):
        radius = rng.uniform(0.1, 0.6)
        center = rng.uniform(-0.4, 0.4, 2)
        s = desired_polygon(N, radius, rng.uniform(0, 1)) + center
        s = s + rng.uniform(-0.2, 0.2, s.shape) * radius
        Z = rng.uniform(2.0, 20.0)
        exact = feature_interaction_matrix(s, Z)
        printed = paper_feature_interaction_matrix(s, Z)
        A = signed_area(s)
        rows.append(
            Row3Ratio(
                A, printed[2, 3] / exact[2, 3], printed[2, 4] / exact[2, 4], 18.0 * A
            )
        )
    return rows


@dataclasses.dataclass
class GDerivationFinding:
    """The derived g against the closed form and the printed matrix."""

    comparisons: list[GComparison]  # one per vertex count
    ratios: list[Row3Ratio]  # printed / exact row 3 on random polygons
    derived_g34: str  # the derived g_34 for N = 3, in full

    @property
    def closed_form_exact(self) -> bool:
        """Every derived entry equals the closed form, for every N."""
        return all(bool(c.agrees_with_exact.all()) for c in self.comparisons)

    @property
    def paper_disagreeing_entries(self) -> list[str]:
        """The printed entries that are wrong for some N, sorted."""
        return sorted(
            {name for c in self.comparisons for name in c.paper_disagreeing_entries()}
        )

    @property
    def row3_ratio_relative_error(self) -> float:
        """Largest ``|ratio_g34 / (18 A) - 1|`` over the polygons."""
        return max(abs(r.ratio_g34 / r.eighteen_area - 1.0) for r in self.ratios)


def run_g_derivation_study(vertex_counts, seed: int) -> GDerivationFinding:
    """Derives and compares g for each vertex count; measures row 3's ratio.

    Args:
        vertex_counts: the N to derive g for.
        seed: seed of the ratio's polygons.
    """
    comparisons = [compare_g(N) for N in vertex_counts]
    triangle = next((c for c in comparisons if c.N == 3), None) or compare_g(3)
    ratios = row3_ratio_on_samples(RATIO_VERTEX_COUNT, RATIO_SAMPLES, seed)
    return GDerivationFinding(comparisons, ratios, triangle.derived_row3[0])
