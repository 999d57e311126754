"""Lemmas 3 and 4: the Lipschitz constant L_F of the stage cost, its lower bound.

The stage cost is :func:`model.cost.stage_cost`, ``F = e'Qe + nu'R nu +
B_x + B_nu`` (eq. (initial_ocp)); its gradient in x~ is ``2Qe + grad
B_x`` and does not depend on ``nu``.

- Lemma 3 claims ``L_F = 2 |x~| sigma_max(Q)``. On a box of x~ the true
  constant, ``sup ||dF/dx~||``, is bracketed as Lemma 2's (see
  :mod:`analysis.lipschitz`): a sampled lower bound with local
  maximisation, and an upper bound certified by intervals on ``2Qe`` and
  on the barrier's slope ``|L'|/L^2`` (bounded on a fine partition of
  ``rho``), with branch and bound (:func:`stage_cost_lipschitz`).
- Lemma 4 claims ``F >= min(q_i, r_i) |x~|^2``; it is sampled as printed
  and in the error form ``F >= c |x~ - x~_des|^2``
  (:func:`check_stage_cost_lower_bound`).

:func:`state_boxes` are the boxes the report checks, and
:func:`run_stage_cost_study` gives its :class:`Lemma3Finding` and
:class:`Lemma4Finding`.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from analysis.bracket import (
    NORM_ROUNDING_INFLATION,
    LipschitzBounds,
    branch_and_bound,
    local_maximise,
)
from analysis.config import VerificationConfig
from analysis.interval import Interval
from model.barriers import barrier_sum_and_gradient
from model.cost import stage_costs_and_gradients

__all__ = [
    "StateBox",
    "paper_L_F",
    "stage_cost_gradient_norms",
    "stage_cost_lipschitz",
    "lemma4_constant",
    "Lemma4Check",
    "check_stage_cost_lower_bound",
    "state_boxes",
    "Lemma3Finding",
    "Lemma4Finding",
    "run_stage_cost_study",
]


@dataclasses.dataclass
class StateBox:
    """A box of polygon states x~ = [xbar, ybar, log(sigma), tan(a)]."""

    name: str  # a label for the report
    lower: np.ndarray  # (4,)
    upper: np.ndarray  # (4,)


def paper_L_F(x_tilde_magnitude, Q) -> float:
    """Lemma 3's ``L_F = 2 |x~| sigma_max(Q)``.

    The paper writes ``|s_x|^2 + ...`` without saying where it is taken;
    the maximum over the set is the reading that makes it a constant.

    Args:
        x_tilde_magnitude: the largest ``|x~_i|`` over the set, one per
            component.
        Q: the diagonal of Q, or Q.
    """
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
    return float(2.0 * np.linalg.norm(x_tilde_magnitude) * np.linalg.norm(Q, 2))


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
    _, grad_b_des = barrier_sum_and_gradient(x_des, params)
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


def _stage_costs(x, nu, config: VerificationConfig):
    """``stage_costs_and_gradients`` of the OCP at rows of ``x`` and ``nu``."""
    return stage_costs_and_gradients(
        x,
        nu,
        config.x_desired(),
        config.Q,
        config.R,
        config.barriers,
        config.nu_max,
    )


def stage_cost_gradient_norms(x, nu, config: VerificationConfig) -> np.ndarray:
    """``||d F / d x~||`` at rows of ``x`` (float, vectorised).

    Args:
        x: ``(n, 4)`` states.
        nu: ``(n, 6)`` or ``(1, 6)`` twists (the gradient in x~ does not
            depend on them).
        config: the OCP.
    """
    _, gradient, _ = _stage_costs(x, nu, config)
    return np.linalg.norm(gradient, axis=1)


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

    Args:
        box: the states.
        config: the OCP.
        samples: random samples for the lower bound.
        seed: seed of the samples.
        max_leaves: largest number of sub-boxes of the certified bound.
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
    local_value, local_point = local_maximise(
        norms, points[np.argsort(-sampled)[:5]], lo, hi
    )
    if local_value >= sampled.max():
        lower, argmax = local_value, local_point
    else:
        lower, argmax = float(sampled.max()), points[np.argmax(sampled)]
    upper, leaves = branch_and_bound(
        lambda a, b: _stage_cost_gradient_bound(a, b, config),
        lo,
        hi,
        lower,
        max_leaves,
    )
    magnitude = np.maximum(np.abs(lo), np.abs(hi))
    paper = paper_L_F(magnitude, config.Q)
    return LipschitzBounds(
        box.name, paper, float(lower), upper, samples, leaves, argmax
    )


def lemma4_constant(config: VerificationConfig) -> float:
    """Lemma 4's ``c = min(q_1, .., q_4, r_1, .., r_m)``.

    Args:
        config: the OCP (its configured weights).
    """
    return min(min(config.Q), min(config.mpc.R))


@dataclasses.dataclass
class Lemma4Check:
    """Sampled check of Lemma 4 on one box of x~."""

    name: str  # the box
    c: float  # min(q, r) of the lemma
    paper_margin: float  # smallest F - c |x~|^2 (negative: the claim fails)
    paper_argmin: np.ndarray  # (4,) where it was found
    error_margin: float  # smallest F - c |x~ - x~_des|^2 (the error form)
    error_argmin: np.ndarray  # (4,) where it was found
    feasible_samples: int  # samples inside the constraint set (F finite)


def check_stage_cost_lower_bound(
    box: StateBox, config: VerificationConfig, samples: int = 100_000, seed: int = 0
) -> Lemma4Check:
    """Lemma 4: ``F(x~, nu) >= min(q, r) |x~|^2``, sampled.

    States are uniform on the box, inputs uniform within 0.99 of the
    limits on the free components; the state x_des itself (``F = 0``) is
    always among the samples.

    Args:
        box: the states.
        config: the OCP.
        samples: random samples.
        seed: seed of the samples.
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
    F, _, _ = _stage_costs(x, nu, config)
    finite = np.isfinite(F)
    c = lemma4_constant(config)
    paper_margin = F - c * np.sum(x**2, axis=1)
    error_margin = F - c * np.sum((x - x_des) ** 2, axis=1)
    paper_margin[~finite] = np.inf
    error_margin[~finite] = np.inf
    k_paper, k_error = np.argmin(paper_margin), np.argmin(error_margin)
    return Lemma4Check(
        box.name,
        c,
        float(paper_margin[k_paper]),
        x[k_paper],
        float(error_margin[k_error]),
        x[k_error],
        int(finite.sum()),
    )


def state_boxes(config: VerificationConfig) -> list[StateBox]:
    """The boxes of x~ on which the report checks Lemmas 3 and 4.

    Each keeps the centroid and the area at least ``rho`` margins inside
    the barriers (``rho = 1``: the plateau, where the barriers are flat;
    then 0.2 and 0.02), with ``|tan(a)| <= 1 + |tan(a_des)|``.

    Args:
        config: the OCP (barriers, desired polygon).
    """
    b = config.barriers
    x0, x1, y0, y1 = b.fov_bounds
    gx, gy = b.gamma
    a0, a1 = b.area_bounds
    tan_max = 1.0 + abs(config.x_desired()[3])
    boxes = []
    for name, rho in (
        ("plateau (rho >= 1)", 1.0),
        ("into the margins (rho >= 0.2)", 0.2),
        ("near the boundary (rho >= 0.02)", 0.02),
    ):
        lower = [x0 + rho * gx, y0 + rho * gy, np.log(a0 + rho * b.delta), -tan_max]
        upper = [x1 - rho * gx, y1 - rho * gy, np.log(a1 - rho * b.delta), tan_max]
        boxes.append(StateBox(name, np.array(lower), np.array(upper)))
    return boxes


@dataclasses.dataclass
class Lemma3Finding:
    """Lemma 3's L_F against the true constant on each of :func:`state_boxes`."""

    boxes: list[StateBox]
    rows: list[LipschitzBounds]  # one per box
    samples: int  # random samples per box
    max_leaves: int  # largest number of sub-boxes of the certified bound

    @property
    def plateau(self) -> LipschitzBounds:
        """The first box, on the barriers' plateau (Lemma 5 uses its L_F)."""
        return self.rows[0]

    @property
    def brackets(self) -> list[tuple[float, float]]:
        """``(lower, upper)`` per box."""
        return [(row.lower, row.upper) for row in self.rows]


@dataclasses.dataclass
class Lemma4Finding:
    """Lemma 4 as printed and in the error form, on each of :func:`state_boxes`."""

    rows: list[Lemma4Check]  # one per box

    @property
    def c(self) -> float:
        """``min(q, r)``, the lemma's constant."""
        return self.rows[0].c

    @property
    def paper_margin(self) -> float:
        """Smallest ``F - c|x~|^2`` on the first box (the plateau)."""
        return self.rows[0].paper_margin

    @property
    def error_margin(self) -> float:
        """Smallest ``F - c|x~ - x~_des|^2`` on the first box (the plateau)."""
        return self.rows[0].error_margin


def run_stage_cost_study(
    config: VerificationConfig, samples: int, seed: int, max_leaves: int
) -> tuple[Lemma3Finding, Lemma4Finding]:
    """Checks Lemmas 3 and 4 on every box of :func:`state_boxes`.

    Args:
        config: the OCP.
        samples: random samples per box and lemma.
        seed: the k-th box is sampled with ``seed + k``.
        max_leaves: largest number of sub-boxes of each certified bound.
    """
    boxes = state_boxes(config)
    lemma3 = [
        stage_cost_lipschitz(box, config, samples, seed + k, max_leaves)
        for k, box in enumerate(boxes)
    ]
    lemma4 = [
        check_stage_cost_lower_bound(box, config, samples, seed + k)
        for k, box in enumerate(boxes)
    ]
    return Lemma3Finding(boxes, lemma3, samples, max_leaves), Lemma4Finding(lemma4)
