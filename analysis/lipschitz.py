"""Lipschitz constants of the nominal model and the stage cost (Lemmas 2-4).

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

Lemma 3's ``L_F`` (of the stage cost in x~) and Lemma 4's lower bound are
checked the same way on a box of x~, in :func:`stage_cost_lipschitz` and
:func:`check_stage_cost_lower_bound`.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from pydrake.symbolic import Expression, Jacobian, Variable
from scipy.optimize import minimize

from analysis.config import VerificationConfig
from analysis.evaluate import CompiledExpressions
from analysis.interval import Interval
from model.barriers import (
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
    input_barrier_and_gradient,
    state_barrier_and_gradient,
)
from model.polygon import angle_terms
from model.prediction import euler_step

__all__ = [
    "VertexBox",
    "LipschitzBounds",
    "paper_L_f",
    "paper_L_F",
    "discrete_map_jacobian",
    "discrete_map_lipschitz",
    "StateBox",
    "stage_cost_lipschitz",
    "check_stage_cost_lower_bound",
    "verdict",
]

# The spectral norm of M is computed in floating point; its relative error
# is a small multiple of the unit round-off, far below this inflation.
NORM_ROUNDING_INFLATION = 1.0 + 1e-9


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

    def area_range(self):
        """An interval containing the signed area over the box."""
        lo, hi = self.lower_upper()
        n = np.size(self.vertices)
        s = Interval(lo[:n], hi[:n])
        xs = [Interval(s.lo[2 * j], s.hi[2 * j]) for j in range(n // 2)]
        ys = [Interval(s.lo[2 * j + 1], s.hi[2 * j + 1]) for j in range(n // 2)]
        return signed_area_interval(xs, ys)

    def angle_denominator_range(self):
        """An interval containing ``E1 = x_1 + x_2 - 2 xbar`` over the box."""
        N = len(self.vertices)
        r = self.vertex_radius
        E1, _ = angle_terms(np.asarray(self.vertices))
        # E1 is linear in the x_j with coefficients [1 - 2/N, 1 - 2/N, -2/N..].
        spread = r * (2 * (1 - 2 / N) + (N - 2) * 2 / N)
        return E1 - spread, E1 + spread


def signed_area_interval(xs, ys):
    """Shoelace formula on intervals (for the report's area ranges)."""
    N = len(xs)
    total = Interval(0.0)
    for j in range(N):
        k = (j + 1) % N
        total = total + xs[j] * ys[k] - xs[k] * ys[j]
    return total * 0.5


@dataclasses.dataclass
class LipschitzBounds:
    """A sampled lower and a certified upper bound, and the paper's value."""

    name: str  # the box
    paper: float  # the paper's formula
    lower: float  # largest value found (samples + local maximisation)
    upper: float  # certified bound over the box
    samples: int  # number of random samples
    leaves: int  # boxes of the final subdivision
    argmax: np.ndarray  # where the lower bound was found

    def verdict(self) -> str:
        """How the paper's value compares (see :func:`verdict`)."""
        return verdict(self.paper, self.lower, self.upper)


def verdict(paper: float, lower: float, upper: float) -> str:
    """Which side of the bracket ``[lower, upper]`` the paper's value is on."""
    if paper < lower:
        return (
            f"FAILS: the paper's value is below a value the map attains "
            f"(lower bound / paper = {lower / paper:.3g})"
        )
    if paper >= upper:
        return (
            f"holds, conservatively: the paper's value exceeds the certified "
            f"bound by a factor {paper / upper:.3g}"
        )
    return "undecided: the paper's value lies between the bounds"


def paper_L_f(nu_z_max: float, w_z_max: float, depth: float, dt: float) -> float:
    """Lemma 2's formula for the Lipschitz constant of the nominal system."""
    return float(
        np.sqrt(
            2.0
            * max(4.0 * (1.0 + nu_z_max / depth * dt) ** 2, 4.0 * (w_z_max * dt) ** 2)
        )
    )


def paper_L_F(x_tilde_magnitude, Q) -> float:
    """Lemma 3's ``L_F = 2 |x~| sigma_max(Q)``.

    ``x_tilde_magnitude`` is the largest ``|x~_i|`` over the set, one per
    component (the paper writes ``|s_x|^2 + ...`` without saying where it
    is taken; the maximum over the set is the reading that makes it a
    constant).
    """
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
    return float(2.0 * np.linalg.norm(x_tilde_magnitude) * np.linalg.norm(Q, 2))


# ------------------------------------------------------------ Lemma 2


@functools.cache
def discrete_map_jacobian(N: int, depth: float, dt: float):
    """``d f / d [s, x~]`` of the model's Euler step, symbolically.

    Returns
    -------
    (J, variables)
        ``J`` is the ``(2N + 4, 2N + 4)`` array of Expressions in the
        vertex and input variables, compiled (:class:`CompiledExpressions`);
        ``variables`` lists them in the order of :meth:`VertexBox.lower_upper`.
    """
    s_vars = np.array([[Variable(f"x{j}"), Variable(f"y{j}")] for j in range(N)])
    x_vars = np.array([Variable(f"xt{i}") for i in range(4)])
    nu_vars = np.array([Variable(f"nu{p}") for p in range(6)])
    to_expression = np.vectorize(Expression, otypes=[object])
    s_next, x_next = euler_step(
        to_expression(s_vars), to_expression(x_vars), to_expression(nu_vars),
        depth, dt,
    )  # fmt: skip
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


def _local_maximise(norm_function, starts, lo, hi):
    """L-BFGS-B ascent of a batched norm function from each start."""
    width = np.maximum(hi - lo, 1e-12)
    best_value, best_point = -np.inf, None

    def objective(z):
        point = lo + z * width
        step = 1e-7
        batch = np.vstack([point, point + np.diag(step * width)])
        values = norm_function(batch)
        return -values[0], -(values[1:] - values[0]) / step

    for start in starts:
        result = minimize(
            objective, (start - lo) / width, jac=True, method="L-BFGS-B",
            bounds=[(0.0, 1.0)] * lo.size, options={"maxiter": 50},
        )  # fmt: skip
        point = lo + np.clip(result.x, 0.0, 1.0) * width
        value = norm_function(point[None, :])[0]
        if value > best_value:
            best_value, best_point = value, point
    return best_value, best_point


def _branch_and_bound(
    bound_function, lo, hi, target, max_leaves, split_dims=None, batch=64
):
    """Bisects the boxes with the largest bounds until none exceeds
    ``target * 1.001`` or ``max_leaves`` is reached.

    Only the coordinates ``split_dims`` (default: all) are bisected, along
    the one widest relative to the first box.

    Returns the certified bound (largest over the leaves) and the count.
    """
    width0 = np.maximum(hi - lo, 1e-300)
    if split_dims is not None:
        mask = np.zeros(lo.size)
        mask[list(split_dims)] = 1.0
        width0 = np.where(mask > 0, width0, np.inf)
    los, his = lo[None, :].copy(), hi[None, :].copy()
    bounds = bound_function(los, his)
    while los.shape[0] < max_leaves:
        order = np.argsort(-bounds)
        split = order[: min(batch, max_leaves - los.shape[0])]
        split = split[bounds[split] > target * 1.001]
        if split.size == 0:
            break
        keep = np.setdiff1d(np.arange(los.shape[0]), split)
        axis = np.argmax((his[split] - los[split]) / width0, axis=1)
        rows = np.arange(split.size)
        mid = 0.5 * (los[split, axis] + his[split, axis])
        left_hi = his[split].copy()
        left_hi[rows, axis] = mid
        right_lo = los[split].copy()
        right_lo[rows, axis] = mid
        new_los = np.vstack([los[split], right_lo])
        new_his = np.vstack([left_hi, his[split]])
        new_bounds = bound_function(new_los, new_his)
        los = np.vstack([los[keep], new_los])
        his = np.vstack([his[keep], new_his])
        bounds = np.concatenate([bounds[keep], new_bounds])
    return float(bounds.max()), los.shape[0]


def discrete_map_lipschitz(
    box: VertexBox, samples: int = 100_000, seed: int = 0, max_leaves: int = 512
) -> LipschitzBounds:
    """Lemma 2 on one box: the paper's L_f, a lower and a certified upper bound.

    Parameters
    ----------
    box : VertexBox
        The set of vertices and inputs.
    samples : int
        Random samples for the lower bound (the issue asks for >= 10^5).
    seed : int
        Seed of the samples (a seed reproduces the figures).
    max_leaves : int
        Largest number of sub-boxes of the certified bound.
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
    local_value, local_point = _local_maximise(
        lambda p: _spectral_norms(J, variables, p), starts, lo, hi
    )
    if local_value >= norms.max():
        lower, argmax = local_value, local_point
    else:
        lower, argmax = float(norms.max()), points[np.argmax(norms)]
    upper, leaves = _branch_and_bound(
        lambda a, b: _interval_bounds(J, variables, a, b, 2 * N),
        lo, hi, lower, max_leaves, split_dims=range(2 * N),
    )  # fmt: skip
    paper = paper_L_f(box.nu_max[2], box.nu_max[5], box.depth, box.dt)
    return LipschitzBounds(
        box.name, paper, float(lower), upper, samples, leaves, argmax
    )


# ------------------------------------------------------------ Lemmas 3, 4


@dataclasses.dataclass
class StateBox:
    """A box of polygon states x~ = [xbar, ybar, log(sigma), tan(a)]."""

    name: str  # a label for the report
    lower: np.ndarray  # (4,)
    upper: np.ndarray  # (4,)


def _bump_slope_interval(r: Interval) -> np.ndarray:
    """Interval bound of ``2 rho t^3 exp(-u) / (1 - exp(-u))^2`` on
    ``0 < rho <= 0.9`` (``t = 1/(1 - rho)``, ``u = (rho t)^2``)."""
    t = (1.0 - r).reciprocal()
    u = (r * t) ** 2
    e = (-u).exp()
    return (2.0 * r * t**3 * e / (1.0 - e) ** 2).magnitude()


@functools.cache
def _bump_slope_table(pieces: int = 4000, smallest: float = 1e-6):
    """Bounds of the bump's slope on a fine, geometric partition of
    ``[smallest, 0.9]``: narrow pieces keep interval overestimation small."""
    edges = np.geomspace(smallest, 0.9, pieces + 1)
    return edges, _bump_slope_interval(Interval(edges[:-1], edges[1:]))


def _bump_slope_over_square(rho: Interval):
    """An upper bound of ``|L'(rho)| / L(rho)^2`` over each rho interval.

    With ``t = 1/(1 - rho)`` and ``u = (rho t)^2``, on ``0 < rho < 1``::

        |L'| / L^2 = 2 rho t^3 exp(-u) / (1 - exp(-u))^2

    (``L' = 0`` for ``rho >= 1``, and ``L = 0`` at ``rho <= 0``: infinite).
    On ``(0, 0.9]`` the bound is the largest of interval bounds on the
    pieces of a fine partition that meet the rho interval (intervals
    directly below the partition's first edge). On ``[0.9, 1)``,
    ``t >= 10`` and ``t^3 exp(-0.81 t^2)`` decreases for ``t > 1.37``, so
    its value at ``t = 10`` (``1e3 e^-81``) bounds it, and
    ``1 / (1 - e^-81)^2 < 2`` bounds the rest.
    """
    edges, table = _bump_slope_table()
    lo, hi = rho.lo, rho.hi
    result = np.zeros_like(lo)
    for k in range(lo.size):
        a, b = lo.flat[k], hi.flat[k]
        if a <= 0.0:
            result.flat[k] = np.inf
            continue
        if a >= 1.0:
            continue
        value = 0.0
        if a < 0.9:
            top = min(b, 0.9)
            if a < edges[0]:
                value = float(_bump_slope_interval(Interval(a, min(top, edges[0]))))
            first = max(np.searchsorted(edges, a, side="right") - 1, 0)
            last = np.searchsorted(edges, top, side="left")
            if top > edges[0]:
                value = max(value, float(table[first : max(last, first + 1)].max()))
        if b > 0.9:
            value = max(value, 2.0 * 1e3 * np.exp(-81.0) * 2.0)
        result.flat[k] = value
    return result


def _stage_cost_gradient_bound(x_lo, x_hi, config: VerificationConfig):
    """Certified bound of ``||d F / d x~||`` over each box (rows)."""
    params = config.barriers
    x_des = config.x_desired()
    Q = np.diag(config.Q)
    # The recentring subtracts grad b(x_des); zero if x_des is on the plateau.
    grad_b_des = _barrier_gradient(x_des[None, :], params)
    error = [Interval(x_lo[:, i] - x_des[i], x_hi[:, i] - x_des[i]) for i in range(4)]
    x_min, x_max, y_min, y_max = params.fov_bounds
    gamma_x, gamma_y = params.gamma
    xb = Interval(x_lo[:, 0], x_hi[:, 0])
    yb = Interval(x_lo[:, 1], x_hi[:, 1])
    rho1 = (
        ((xb - x_min) / gamma_x)
        .minimum((x_max - xb) / gamma_x)
        .minimum((yb - y_min) / gamma_y)
        .minimum((y_max - yb) / gamma_y)
    )
    slope1 = _bump_slope_over_square(rho1)
    sigma = Interval(x_lo[:, 2], x_hi[:, 2]).exp()
    a_min, a_max = params.area_bounds
    rho2 = ((sigma - a_min).minimum(a_max - sigma)) / params.delta
    slope2 = _bump_slope_over_square(rho2) * (sigma.magnitude() / params.delta)
    barrier = [slope1 / gamma_x, slope1 / gamma_y, slope2, np.zeros_like(slope2)]
    squared = np.zeros(x_lo.shape[0])
    for i in range(4):
        quadratic = sum((error[j] * (2.0 * Q[i, j]) for j in range(4)), Interval(0.0))
        component = quadratic.magnitude() + barrier[i] + abs(grad_b_des[0, i])
        squared = squared + component**2
    return np.sqrt(squared) * NORM_ROUNDING_INFLATION


def _barrier_gradient(x, params):
    """Gradient of ``b_1 + b_2`` (not recentred), float, ``(n, 4)``."""
    L1, dL1 = constraint_L1_and_gradient(x[:, :2], params)
    L2, dL2 = constraint_L2_and_gradient(x[:, 2], params)
    gradient = np.zeros_like(x)
    gradient[:, :2] = -dL1 / (L1**2)[:, None]
    gradient[:, 2] = -dL2 / L2**2
    return gradient


def stage_cost_gradient_norms(x, nu, config: VerificationConfig):
    """``||d F / d x~||`` at rows of ``x`` (float, vectorised).

    ``F = e'Qe + nu'R nu + B_x(x~) + B_nu(nu)`` (eq. (initial_ocp)); its
    gradient in x~ does not depend on ``nu``.
    """
    x_des = config.x_desired()
    _, grad_barrier = state_barrier_and_gradient(x, x_des, config.barriers)
    gradient = 2.0 * (x - x_des) @ np.diag(config.Q) + grad_barrier
    return np.linalg.norm(gradient, axis=1)


def stage_cost(x, nu, config: VerificationConfig):
    """The stage cost ``F`` at rows of ``x`` and ``nu`` (float)."""
    x_des = config.x_desired()
    e = x - x_des
    B_x, _ = state_barrier_and_gradient(x, x_des, config.barriers)
    B_nu, _ = input_barrier_and_gradient(nu, np.asarray(config.nu_max))
    return (
        np.einsum("ki,ij,kj->k", e, np.diag(config.Q), e)
        + np.einsum("ki,ij,kj->k", nu, np.diag(config.R), nu)
        + B_x
        + B_nu
    )


def stage_cost_lipschitz(
    box: StateBox,
    config: VerificationConfig,
    samples: int = 100_000,
    seed: int = 0,
    max_leaves: int = 4096,
) -> LipschitzBounds:
    """Lemma 3 on a box of x~: the paper's ``L_F`` and a bracket of the truth.

    The lower bound is the largest sampled ``||dF/dx~||`` (with a local
    maximisation from the best samples); the upper bound is certified by
    intervals (see :func:`_bump_slope_over_square`), with branch and bound.
    """
    lo, hi = np.asarray(box.lower, float), np.asarray(box.upper, float)
    rng = np.random.default_rng(seed)
    points = rng.uniform(lo, hi, size=(samples, 4))
    # Concentrate a tenth of the samples at the faces, where barriers peak.
    face = rng.integers(0, 4, size=samples // 10)
    points[: samples // 10][np.arange(face.size), face] = np.where(
        rng.random(face.size) < 0.5, lo[face], hi[face]
    )
    zero_nu = np.zeros((1, 6))

    def norms(p):
        values = stage_cost_gradient_norms(p, zero_nu, config)
        return np.where(np.isfinite(values), values, 0.0)

    sampled = norms(points)
    local_value, local_point = _local_maximise(
        norms, points[np.argsort(-sampled)[:5]], lo, hi
    )
    if local_value >= sampled.max():
        lower, argmax = local_value, local_point
    else:
        lower, argmax = float(sampled.max()), points[np.argmax(sampled)]
    upper, leaves = _branch_and_bound(
        lambda a, b: _stage_cost_gradient_bound(a, b, config), lo, hi, lower,
        max_leaves,
    )  # fmt: skip
    magnitude = np.maximum(np.abs(lo), np.abs(hi))
    paper = paper_L_F(magnitude, config.Q)
    return LipschitzBounds(
        box.name, paper, float(lower), upper, samples, leaves, argmax
    )


def check_stage_cost_lower_bound(
    box: StateBox, config: VerificationConfig, samples: int = 100_000, seed: int = 0
):
    """Lemma 4: ``F(x~, nu) >= min(q, r) |x~|^2``, sampled.

    Returns
    -------
    dict
        ``paper_margin``: the smallest ``F - c |x~|^2`` found (negative: the
        claim fails), with ``c = min(q_i, r_i)``, and where; the same for
        the error form ``F - c |x~ - x~_des|^2``, ``error_margin``.
        The state x_des itself (``F = 0``) is always among the samples.
    """
    lo, hi = np.asarray(box.lower, float), np.asarray(box.upper, float)
    rng = np.random.default_rng(seed)
    x = rng.uniform(lo, hi, size=(samples, 4))
    nu_max = np.asarray(config.nu_max)
    nu = rng.uniform(-nu_max, nu_max, size=(samples, 6)) * 0.99
    fixed = [p for p in range(6) if p not in config.free_components]
    nu[:, fixed] = 0.0
    x_des = config.x_desired()
    x[0], nu[0] = x_des, 0.0
    F = stage_cost(x, nu, config)
    finite = np.isfinite(F)
    c = min(min(config.Q), min(config.mpc.R))
    paper_margin = F - c * np.sum(x**2, axis=1)
    error_margin = F - c * np.sum((x - x_des) ** 2, axis=1)
    paper_margin[~finite] = np.inf
    error_margin[~finite] = np.inf
    k_paper, k_error = np.argmin(paper_margin), np.argmin(error_margin)
    return {
        "c": c,
        "paper_margin": float(paper_margin[k_paper]),
        "paper_argmin": x[k_paper],
        "error_margin": float(error_margin[k_error]),
        "error_argmin": x[k_error],
        "feasible_samples": int(finite.sum()),
    }
