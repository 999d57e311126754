"""A bracket of a Lipschitz constant over a box: a sampled lower bound
improved by local maximisation, a certified upper bound tightened by
branch and bound, and the verdict on the paper's value.

Shared by Lemma 2 (:mod:`analysis.lipschitz`) and Lemma 3
(:mod:`analysis.stage_cost_bounds`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import minimize

__all__ = [
    "NORM_ROUNDING_INFLATION",
    "LipschitzBounds",
    "verdict",
    "local_maximise",
    "branch_and_bound",
]

# The spectral norm of M is computed in floating point; its relative error
# is a small multiple of the unit round-off, far below this inflation.
NORM_ROUNDING_INFLATION = 1.0 + 1e-9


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
    """Which side of the bracket ``[lower, upper]`` the paper's value is on.

    Args:
        paper: the paper's constant.
        lower: a value the true constant is at least.
        upper: a value the true constant is at most.

    Returns:
        "FAILS: ..." (below ``lower``), "holds, conservatively: ..." (at or
        above ``upper``) or "undecided: ...", with the ratio.
    """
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


def local_maximise(norm_function, starts, lo, hi):
    """L-BFGS-B ascent of a batched norm function from each start.

    Args:
        norm_function: maps ``(M, d)`` points to ``(M,)`` values.
        starts: ``(k, d)`` starting points inside ``[lo, hi]``.
        lo: ``(d,)`` lower corner of the box.
        hi: ``(d,)`` upper corner of the box.

    Returns:
        ``(value, point)``: the largest value reached and where.
    """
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
            objective,
            (start - lo) / width,
            jac=True,
            method="L-BFGS-B",
            bounds=[(0.0, 1.0)] * lo.size,
            options={"maxiter": 50},
        )
        point = lo + np.clip(result.x, 0.0, 1.0) * width
        value = norm_function(point[None, :])[0]
        if value > best_value:
            best_value, best_point = value, point
    return best_value, best_point


def branch_and_bound(
    bound_function, lo, hi, target, max_leaves, split_dims=None, batch=64
):
    """Bisects the boxes with the largest bounds until none exceeds
    ``target * 1.001`` or ``max_leaves`` is reached.

    Args:
        bound_function: maps ``(M, d)`` lower and upper corners to ``(M,)``
            certified bounds.
        lo: ``(d,)`` lower corner of the box.
        hi: ``(d,)`` upper corner of the box.
        target: the bound to reach (the sampled lower bound).
        max_leaves: largest number of sub-boxes.
        split_dims: the coordinates that are bisected (default: all), along
            the one widest relative to the first box.
        batch: boxes bisected at once.

    Returns:
        ``(bound, leaves)``: the certified bound (largest over the leaves)
        and the number of leaves.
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
