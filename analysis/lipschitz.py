"""Lipschitz bounds, and Lemma 2: the constant L_f of the nominal model.

Lemma 2 of the paper claims that the nominal discrete system
(eq. (discrete_time_system)), ``f: [s, x~] -> [s_{k+1}, x~_{k+1}]``, is
Lipschitz on the constraint set with ::

    L_f = [2 max(4 (1 + nu_z_max dt / z)^2, 4 (w_z_max dt)^2)]^(1/2).

On a *box* (each vertex coordinate within ``vertex_radius`` of a nominal
polygon, each input within its limit, fixed depth and step) the best
constant is ``sup ||J||_2`` with ``J = d f / d [s, x~]`` (the Jacobian at
fixed input; the map is smooth on the box). Two bounds bracket it:

- a *lower* bound: the largest ``||J||_2`` over at least ``10^5`` seeded
  samples, then improved by local maximisation (L-BFGS-B from the best
  samples); any value of ``||J||_2`` is a lower bound of the sup;
- a certified *upper* bound: every entry of ``J``, a symbolic expression
  (``pydrake.symbolic.Jacobian`` of the model's own Euler step), is bounded
  over the box by interval arithmetic (:mod:`analysis.interval`); with
  ``M_ij >= |J_ij|`` on the box, ``||J||_2 <= || |J| ||_2 <= ||M||_2``
  (the spectral norm of a non-negative matrix grows with its entries).
  The box is bisected where the bound is largest (branch and bound) to
  tighten it; the bound is the largest over the leaves, times
  ``1 + 1e-9`` for the round-off of the floating-point norm of ``M``.

The bracket (:class:`~analysis.bracket.LipschitzBounds`), the verdict on
the paper's value, the local maximisation and the branch and bound are
:mod:`analysis.bracket`'s, shared with Lemma 3
(:mod:`analysis.stage_cost_bounds`). :func:`vertex_boxes` are the boxes
the report checks, and :func:`run_lemma2_study` gives its
:class:`Lemma2Finding`.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from pydrake.symbolic import Expression, Jacobian, Variable

from analysis.bracket import (
    NORM_ROUNDING_INFLATION,
    LipschitzBounds,
    branch_and_bound,
    local_maximise,
)
from analysis.config import VerificationConfig, desired_polygon
from analysis.evaluate import CompiledExpressions
from analysis.interval import Interval
from model.polygon import angle_terms
from model.prediction import euler_step

__all__ = [
    "VertexBox",
    "signed_area_interval",
    "paper_L_f",
    "discrete_map_jacobian",
    "discrete_map_lipschitz",
    "vertex_boxes",
    "Lemma2Row",
    "Lemma2Finding",
    "run_lemma2_study",
]

# ------------------------------------------------------------ Lemma 2


@dataclasses.dataclass
class VertexBox:
    """A box of vertices and inputs for Lemma 2.

    Each vertex coordinate lies within ``vertex_radius`` of ``vertices``;
    each input ``nu_p`` within ``[-nu_max_p, nu_max_p]``.
    """

    name: str  # a label for the report
    vertices: np.ndarray  # (N, 2) nominal polygon [normalized]
    vertex_radius: float  # half-width of each coordinate's range [normalized]
    nu_max: np.ndarray  # (6,) input limits [m/s, rad/s]
    depth: float  # Z [m]
    dt: float  # [s]

    def lower_upper(self):
        """Bounds of the box's coordinates ``[s.reshape(-1), nu]``."""
        centre = np.concatenate([np.reshape(self.vertices, -1), np.zeros(6)])
        half = np.concatenate(
            [np.full(np.size(self.vertices), self.vertex_radius), self.nu_max]
        )
        return centre - half, centre + half

    def area_range(self) -> Interval:
        """An interval containing the signed area over the box."""
        lo, hi = self.lower_upper()
        n = np.size(self.vertices)
        s = Interval(lo[:n], hi[:n])
        xs = [Interval(s.lo[2 * j], s.hi[2 * j]) for j in range(n // 2)]
        ys = [Interval(s.lo[2 * j + 1], s.hi[2 * j + 1]) for j in range(n // 2)]
        return signed_area_interval(xs, ys)

    def angle_denominator_range(self) -> tuple[float, float]:
        """An interval containing ``E1 = x_1 + x_2 - 2 xbar`` over the box."""
        N = len(self.vertices)
        r = self.vertex_radius
        E1, _ = angle_terms(np.asarray(self.vertices))
        # E1 is linear in the x_j with coefficients [1 - 2/N, 1 - 2/N, -2/N..].
        spread = r * (2 * (1 - 2 / N) + (N - 2) * 2 / N)
        return E1 - spread, E1 + spread


def signed_area_interval(xs, ys) -> Interval:
    """The shoelace formula on intervals.

    Args:
        xs: the N vertices' x coordinates, as intervals.
        ys: the N vertices' y coordinates, as intervals.
    """
    N = len(xs)
    total = Interval(0.0)
    for j in range(N):
        k = (j + 1) % N
        total = total + xs[j] * ys[k] - xs[k] * ys[j]
    return total * 0.5


def paper_L_f(nu_z_max: float, w_z_max: float, depth: float, dt: float) -> float:
    """Lemma 2's formula for the Lipschitz constant of the nominal system.

    Args:
        nu_z_max: the limit of ``v_z`` [m/s].
        w_z_max: the limit of ``w_z`` [rad/s].
        depth: z [m].
        dt: the prediction step [s].
    """
    return float(
        np.sqrt(
            2.0
            * max(4.0 * (1.0 + nu_z_max / depth * dt) ** 2, 4.0 * (w_z_max * dt) ** 2)
        )
    )


@functools.cache
def discrete_map_jacobian(N: int, depth: float, dt: float):
    """``d f / d [s, x~]`` of the model's Euler step, symbolically.

    Args:
        N: vertex count.
        depth: Z [m].
        dt: the step [s].

    Returns:
        ``(J, variables)``: ``J`` is the ``(2N + 4, 2N + 4)`` array of
        Expressions in the vertex and input variables, compiled
        (:class:`CompiledExpressions`); ``variables`` lists them in the
        order of :meth:`VertexBox.lower_upper`.
    """
    s_vars = np.array([[Variable(f"x{j}"), Variable(f"y{j}")] for j in range(N)])
    x_vars = np.array([Variable(f"xt{i}") for i in range(4)])
    nu_vars = np.array([Variable(f"nu{p}") for p in range(6)])
    to_expression = np.vectorize(Expression, otypes=[object])
    s_next, x_next = euler_step(
        to_expression(s_vars),
        to_expression(x_vars),
        to_expression(nu_vars),
        depth,
        dt,
    )
    state = np.concatenate([s_vars.reshape(-1), x_vars])
    J = Jacobian(np.concatenate([s_next.reshape(-1), x_next]), state)
    return CompiledExpressions(J), list(s_vars.reshape(-1)) + list(nu_vars)


def _assemble(entries, batch_shape):
    """Nested entry lists (floats, arrays) to an array ``batch + (n, n)``."""
    n = len(entries)
    J = np.empty(batch_shape + (n, n))
    for i, row in enumerate(entries):
        for j, value in enumerate(row):
            J[..., i, j] = value
    return J


def _spectral_norms(J, variables, points):
    """``||J||_2`` at each row of ``points`` (``(M, len(variables))``)."""
    env = {v: points[:, k] for k, v in enumerate(variables)}
    entries = J(env)
    return np.linalg.norm(_assemble(entries, (points.shape[0],)), 2, axis=(1, 2))


def _interval_bounds(J, variables, lo, hi, n_vertex_coords):
    """Certified bounds of ``||J||_2`` on boxes ``[lo, hi]`` (rows).

    ``J`` is affine in ``nu``, so ``||J||_2`` is convex in ``nu`` and its
    sup over the input box is attained at one of its corners: the vertex
    coordinates are intervals, the inputs are each corner exactly, and the
    bound is the largest over the corners.
    """
    n_inputs = lo.shape[1] - n_vertex_coords
    signs = np.array(np.meshgrid(*[[0, 1]] * n_inputs, indexing="ij"))
    signs = signs.reshape(n_inputs, -1).T  # (corners, inputs)
    corners = np.where(signs == 1, hi[:1, n_vertex_coords:], lo[:1, n_vertex_coords:])
    corners = np.unique(corners, axis=0)  # inputs fixed at zero repeat
    boxes, count = lo.shape[0], corners.shape[0]
    env = {
        v: Interval(np.repeat(lo[:, k], count), np.repeat(hi[:, k], count))
        for k, v in enumerate(variables[:n_vertex_coords])
    }
    for k, v in enumerate(variables[n_vertex_coords:]):
        env[v] = np.tile(corners[:, k], boxes)
    entries = J(env)
    M = np.empty((boxes * count, len(entries), len(entries)))
    for i, row in enumerate(entries):
        for j, value in enumerate(row):
            M[:, i, j] = (
                value.magnitude() if isinstance(value, Interval) else abs(value)
            )
    finite = np.all(np.isfinite(M), axis=(1, 2))
    norms = np.full(M.shape[0], np.inf)
    norms[finite] = np.linalg.norm(M[finite], 2, axis=(1, 2))
    return norms.reshape(boxes, count).max(axis=1) * NORM_ROUNDING_INFLATION


def _sample_points(lo, hi, count, n_vertex_coords, rng):
    """Uniform vertices; inputs at the box's corners for half the samples.

    ``J`` is affine in ``nu``, so ``||J||_2`` is convex in ``nu`` and its
    maximum over the input box is at a corner: corners are where to look.
    """
    points = rng.uniform(lo, hi, size=(count, lo.size))
    corners = rng.random(count) < 0.5
    signs = rng.choice(
        [-1.0, 1.0], size=(int(corners.sum()), lo.size - n_vertex_coords)
    )
    points[corners, n_vertex_coords:] = np.where(
        signs > 0, hi[n_vertex_coords:], lo[n_vertex_coords:]
    )
    return points


def discrete_map_lipschitz(
    box: VertexBox, samples: int = 100_000, seed: int = 0, max_leaves: int = 512
) -> LipschitzBounds:
    """Lemma 2 on one box: the paper's L_f, a lower and a certified upper bound.

    Args:
        box: the set of vertices and inputs.
        samples: random samples for the lower bound (at least 10^5 for the
            report's figures).
        seed: seed of the samples (a seed reproduces the figures).
        max_leaves: largest number of sub-boxes of the certified bound.
    """
    N = len(box.vertices)
    J, variables = discrete_map_jacobian(N, float(box.depth), float(box.dt))
    lo, hi = box.lower_upper()
    rng = np.random.default_rng(seed)
    points = _sample_points(lo, hi, samples, 2 * N, rng)
    norms = np.concatenate(
        [_spectral_norms(J, variables, chunk) for chunk in np.array_split(points, 10)]
    )
    starts = points[np.argsort(-norms)[:5]]
    local_value, local_point = local_maximise(
        lambda p: _spectral_norms(J, variables, p), starts, lo, hi
    )
    if local_value >= norms.max():
        lower, argmax = local_value, local_point
    else:
        lower, argmax = float(norms.max()), points[np.argmax(norms)]
    upper, leaves = branch_and_bound(
        lambda a, b: _interval_bounds(J, variables, a, b, 2 * N),
        lo,
        hi,
        lower,
        max_leaves,
        split_dims=range(2 * N),
    )
    paper = paper_L_f(box.nu_max[2], box.nu_max[5], box.depth, box.dt)
    return LipschitzBounds(
        box.name, paper, float(lower), upper, samples, leaves, argmax
    )


def vertex_boxes(config: VerificationConfig) -> list[VertexBox]:
    """The boxes on which the report checks Lemma 2.

    Inputs within the NMPC's limits (zero on the components the drone does
    not move), the configured depth and step; vertices near the desired
    polygon (two radii), a small polygon, one near the image corner and one
    whose angle feature is near its singularity, the last three where the
    true constant grows.

    Args:
        config: the OCP and the desired polygon.
    """
    nu = config.nu_max.copy()
    nu[[p for p in range(6) if p not in config.free_components]] = 0.0
    r = config.desired_radius
    N = config.vertex_count

    def box(name, vertices, radius):
        return VertexBox(name, vertices, radius, nu, config.depth, config.dt)

    # Phase 0.714 rad puts x_1 + x_2 - 2 xbar near 0.05 for a square.
    singular_phase = 0.714 if N == 4 else 0.3
    corner = desired_polygon(N, 0.25) + np.array([1.0, 0.6])
    return [
        box("desired polygon, +-0.02", desired_polygon(N, r), 0.02),
        box("desired polygon, +-0.05", desired_polygon(N, r), 0.05),
        box("small (area near sigma_min)", desired_polygon(N, 0.17), 0.01),
        box("near the image corner", corner, 0.02),
        box("tan(a) near singular", desired_polygon(N, r, singular_phase), 0.005),
    ]


@dataclasses.dataclass
class Lemma2Row:
    """Lemma 2 on one box."""

    box: VertexBox
    area: Interval  # contains the signed area over the box [normalized^2]
    angle_denominator: tuple[float, float]  # contains E1 over the box
    bounds: LipschitzBounds  # the paper's L_f and the bracket of the truth


@dataclasses.dataclass
class Lemma2Finding:
    """Lemma 2's L_f against the true constant on each of :func:`vertex_boxes`."""

    rows: list[Lemma2Row]
    samples: int  # random samples per box
    max_leaves: int  # largest number of sub-boxes of the certified bound

    @property
    def paper_L_f(self) -> float:
        """The paper's L_f (the same on every box: it depends on the limits,
        the depth and the step only)."""
        return self.rows[0].bounds.paper

    @property
    def nominal_lower(self) -> float:
        """The sampled lower bound on the first box (near the desired polygon)."""
        return self.rows[0].bounds.lower

    @property
    def brackets(self) -> list[tuple[float, float]]:
        """``(lower, upper)`` per box."""
        return [(row.bounds.lower, row.bounds.upper) for row in self.rows]


def run_lemma2_study(
    config: VerificationConfig, samples: int, seed: int, max_leaves: int
) -> Lemma2Finding:
    """Checks Lemma 2 on every box of :func:`vertex_boxes`.

    Args:
        config: the OCP.
        samples: random samples per box.
        seed: the k-th box is sampled with ``seed + k``.
        max_leaves: largest number of sub-boxes of each certified bound.
    """
    rows = []
    for k, box in enumerate(vertex_boxes(config)):
        bounds = discrete_map_lipschitz(box, samples, seed + k, max_leaves)
        rows.append(
            Lemma2Row(box, box.area_range(), box.angle_denominator_range(), bounds)
        )
    return Lemma2Finding(rows, samples, max_leaves)
