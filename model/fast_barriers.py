"""The float fast path of the barriers: values, gradients and curvatures.

The float-only, vectorised counterparts of :mod:`model.barriers` (which
re-exports them), over a horizon of states, for the NMPC's speed: the
``*_and_gradient`` functions return ``inf`` with a zero gradient outside
the constraint set; :func:`state_barrier_curvature` and
:func:`input_barrier_hessian` give the second-order terms of a
Gauss-Newton Hessian.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from model.barriers import StateBarrierParams

__all__ = [
    "bump_and_derivative",
    "constraint_L1_and_gradient",
    "constraint_L2_and_gradient",
    "state_barrier_and_gradient",
    "input_barrier_and_gradient",
    "barrier_sum_and_gradient",
    "bump_second_derivative",
    "state_barrier_curvature",
    "input_barrier_hessian",
]


def bump_and_derivative(rho):
    """``L(rho)`` and ``dL/drho`` for a float array ``rho``."""
    rho = np.asarray(rho, dtype=float)
    value = np.where(rho >= 1.0, 1.0, 0.0)
    derivative = np.zeros_like(rho)
    inside = (rho > 0.0) & (rho < 1.0)
    if not inside.any():
        return value, derivative
    r = rho[inside]
    q = r / (r - 1.0)
    e = np.exp(-q * q)
    value[inside] = 1.0 - e
    # dq/drho = -1 / (rho - 1)^2.
    derivative[inside] = e * 2.0 * q * (-1.0 / (r - 1.0) ** 2)
    return value, derivative


def constraint_L1_and_gradient(centroids, params: StateBarrierParams):
    """``L1`` and its gradient for ``(n, 2)`` centroids.

    Returns:
        ``(L, dL)`` of shapes ``(n,)`` and ``(n, 2)``.
    """
    c = np.atleast_2d(np.asarray(centroids, dtype=float))
    ranges = _column_ranges(c)
    if ranges is not None and _fov_plateau(*ranges, params):
        return np.ones(c.shape[0]), np.zeros_like(c)
    rho, grad_rho = _active_fov_ratio(c, params)
    L, dL_drho = bump_and_derivative(rho)
    return L, dL_drho[:, None] * grad_rho


def _active_fov_ratio(centroids, params: StateBarrierParams):
    """``rho_1`` (the distance to the nearest field-of-view edge over its
    margin) and its gradient w.r.t. the centroid, for ``(n, 2)``
    centroids: ``(n,)`` and ``(n, 2)``. ``rho_1`` is linear in the
    centroid away from the corners' diagonals."""
    c = np.atleast_2d(np.asarray(centroids, dtype=float))
    x_min, x_max, y_min, y_max = params.fov_bounds
    gamma_x, gamma_y = params.gamma
    ratios = np.stack(
        [
            (c[:, 0] - x_min) / gamma_x,
            (x_max - c[:, 0]) / gamma_x,
            (c[:, 1] - y_min) / gamma_y,
            (y_max - c[:, 1]) / gamma_y,
        ],
        axis=1,
    )
    d_ratio = np.array(
        [
            [1 / gamma_x, 0.0],
            [-1 / gamma_x, 0.0],
            [0.0, 1 / gamma_y],
            [0.0, -1 / gamma_y],
        ]
    )
    active = np.argmin(ratios, axis=1)
    return ratios[np.arange(c.shape[0]), active], d_ratio[active]


def constraint_L2_and_gradient(sigma_bars, params: StateBarrierParams):
    """``L2`` and ``dL2/dsigma_bar`` for an ``(n,)`` array of log-areas;
    ``(0, 0)`` (violated) for a non-finite one."""
    sigma_bars = np.atleast_1d(np.asarray(sigma_bars, dtype=float))
    ranges = _column_ranges(sigma_bars[:, None])
    if ranges is not None and _area_plateau(ranges[0][0], ranges[1][0], params):
        return np.ones(sigma_bars.shape), np.zeros(sigma_bars.shape)
    finite = np.isfinite(sigma_bars)
    sigma = np.exp(np.where(finite, sigma_bars, 0.0))
    a_min, a_max = params.area_bounds
    lower = sigma - a_min
    upper = a_max - sigma
    use_lower = lower <= upper
    rho = np.where(finite, np.where(use_lower, lower, upper) / params.delta, np.nan)
    d_rho = np.where(use_lower, sigma, -sigma) / params.delta
    L, dL_drho = bump_and_derivative(rho)
    return L, dL_drho * d_rho


def _column_ranges(a):
    """The column-wise minima and maxima of a non-empty 2-D float array, as
    lists, or None when an entry is not finite."""
    if not a.size:
        return None
    low, high = a.min(axis=0).tolist(), a.max(axis=0).tolist()
    if not all(map(math.isfinite, low + high)):
        return None
    return low, high


def _fov_plateau(low, high, params) -> bool:
    """Whether every centroid within ``low = [x, y]`` and ``high`` has
    ``rho_1 >= 1``: each ratio of :func:`_active_fov_ratio` is monotone in
    a coordinate, so its least value is at a bound, computed with the same
    arithmetic."""
    x_min, x_max, y_min, y_max = params.fov_bounds
    gamma_x, gamma_y = params.gamma
    return (
        (low[0] - x_min) / gamma_x >= 1.0
        and (x_max - high[0]) / gamma_x >= 1.0
        and (low[1] - y_min) / gamma_y >= 1.0
        and (y_max - high[1]) / gamma_y >= 1.0
    )


def _area_plateau(low, high, params) -> bool:
    """Whether every log-area within the bounds has ``rho_2 >= 1``.

    Within a few ulp of ``rho_2 = 1`` the two sides agree (``L2`` is 1 and
    its derivatives are 0 in floats for ``rho_2 > 0.96``), so ``math.exp``
    and ``np.exp`` may differ there.
    """
    a_min, a_max = params.area_bounds
    return (math.exp(low) - a_min) / params.delta >= 1.0 and (
        a_max - math.exp(high)
    ) / params.delta >= 1.0


def _on_plateau(x, params) -> bool:
    """Whether every one of ``(n, 4)`` states is finite with ``rho_1 >= 1``
    and ``rho_2 >= 1``: there ``L1 = L2 = 1``, so ``b_1 + b_2 = 2`` and its
    derivatives are zero."""
    ranges = _column_ranges(x)
    if ranges is None:
        return False
    low, high = ranges
    return _fov_plateau(low, high, params) and _area_plateau(low[2], high[2], params)


def _barrier_b_and_gradient(x, params):
    """``b_1 + b_2`` and its gradient w.r.t. x~ for ``(n, 4)`` states."""
    if _on_plateau(x, params):
        return np.full(x.shape[0], 2.0), np.zeros_like(x)
    L1, dL1 = constraint_L1_and_gradient(x[:, :2], params)
    L2, dL2 = constraint_L2_and_gradient(x[:, 2], params)
    # A state with a non-finite component is outside the constraint set.
    feasible = (L1 > 0.0) & (L2 > 0.0) & np.all(np.isfinite(x), axis=1)
    b = np.full(x.shape[0], np.inf)
    db = np.zeros_like(x)
    L1f, L2f = L1[feasible], L2[feasible]
    b[feasible] = 1.0 / L1f + 1.0 / L2f
    db[feasible, :2] = -dL1[feasible] / (L1f**2)[:, None]
    db[feasible, 2] = -dL2[feasible] / L2f**2
    return b, db


def state_barrier_and_gradient(x_tilde, x_desired, params: StateBarrierParams):
    """``B_x`` and its gradient for ``(n, 4)`` states, float.

    ``inf`` with a zero gradient outside the constraint set, a state with
    a non-finite component included. Raises ``ValueError`` if
    ``x_desired`` is not finite or violates the constraints.
    """
    x = np.atleast_2d(np.asarray(x_tilde, dtype=float))
    x_desired = np.asarray(x_desired, dtype=float).reshape(1, 4)
    if not np.all(np.isfinite(x_desired)):
        raise ValueError(f"x_desired must be finite, got {x_desired[0]!r}")
    b_des, db_des = _barrier_b_and_gradient(x_desired, params)
    if not np.isfinite(b_des[0]):
        raise ValueError(
            f"x_desired = {x_desired[0]!r} violates the barrier constraints"
        )
    b, db = _barrier_b_and_gradient(x, params)
    outside = ~np.isfinite(b)
    value = np.full(x.shape[0], np.inf)
    value[~outside] = b[~outside] - b_des[0] - (x[~outside] - x_desired) @ db_des[0]
    gradient = db - db_des[0]
    gradient[outside] = 0.0
    return value, gradient


def input_barrier_and_gradient(nu, nu_max):
    """``B_nu`` and its gradient for ``(n, m)`` twists, float.

    ``nu_max`` is ``(m,)``. Returns ``(value (n,), gradient (n, m))``;
    ``inf`` with a zero gradient where a limit is reached.
    """
    nu = np.atleast_2d(np.asarray(nu, dtype=float))
    m = np.asarray(nu_max, dtype=float)
    upper, lower = m - nu, m + nu
    if upper.min() > 0.0 and lower.min() > 0.0:  # every |nu_p| < m_p
        inverse_upper, inverse_lower = 1.0 / upper, 1.0 / lower
        value = (inverse_upper + inverse_lower - 2.0 / m).sum(axis=1)
        return value, inverse_upper * inverse_upper - inverse_lower * inverse_lower
    inside = np.all(np.abs(nu) < m, axis=1)
    value = np.full(nu.shape[0], np.inf)
    gradient = np.zeros_like(nu)
    upper, lower = upper[inside], lower[inside]
    value[inside] = np.sum(-2.0 / m + 1.0 / upper + 1.0 / lower, axis=1)
    gradient[inside] = 1.0 / upper**2 - 1.0 / lower**2
    return value, gradient


def bump_second_derivative(rho):
    """``d^2 L / d rho^2`` for a float array ``rho`` (zero off ``(0, 1)``).

    With ``q = rho / (rho - 1)``, ``q' = -1 / (rho - 1)^2`` and
    ``q'' = 2 / (rho - 1)^3``:
    ``L'' = 2 exp(-q^2) (q'^2 + q q'' - 2 q^2 q'^2)``.
    """
    rho = np.asarray(rho, dtype=float)
    second = np.zeros_like(rho)
    inside = (rho > 0.0) & (rho < 1.0)
    r = rho[inside]
    q = r / (r - 1.0)
    dq = -1.0 / (r - 1.0) ** 2
    ddq = 2.0 / (r - 1.0) ** 3
    second[inside] = 2.0 * np.exp(-q * q) * (dq * dq + q * ddq - 2.0 * q * q * dq * dq)
    return second


def _barrier_second_derivative(rho):
    """``b = 1 / L`` as a function of ``rho``: ``(b', b'')`` (float arrays)."""
    L, dL = bump_and_derivative(rho)
    ddL = bump_second_derivative(rho)
    db = np.zeros_like(L)
    ddb = np.zeros_like(L)
    ok = L > 0.0
    db[ok] = -dL[ok] / L[ok] ** 2
    ddb[ok] = -ddL[ok] / L[ok] ** 2 + 2.0 * dL[ok] ** 2 / L[ok] ** 3
    return db, ddb


def state_barrier_curvature(x_tilde, params: StateBarrierParams):
    """A positive semidefinite approximation of the Hessian of ``B_x``.

    ``B_x`` is ``b_1(rho_1(xbar, ybar)) + b_2(rho_2(x~_3))`` plus terms
    linear in x~ (the recentring), so its Hessian is
    ``b_1'' grad rho_1 grad rho_1' + (b_2'' rho_2'^2 + b_2' rho_2'')``
    on the x~_3 diagonal; negative curvature is dropped (clipped to 0), as
    a generalised Gauss-Newton method does. Float only.

    Args:
        x_tilde: ``(n, 4)`` states.

    Returns:
        ``(n, 4, 4)``; zero where a state violates the constraints or has a
        non-finite component.
    """
    x = np.atleast_2d(np.asarray(x_tilde, dtype=float))
    if _on_plateau(x, params):
        return np.zeros((x.shape[0], 4, 4))
    # A state with a non-finite component is outside: evaluated at 0, zeroed.
    finite = np.all(np.isfinite(x), axis=1)
    x = np.where(finite[:, None], x, 0.0)
    n = x.shape[0]
    H = np.zeros((n, 4, 4))
    # L1: the active ratio is linear in the centroid.
    L1, dL1 = constraint_L1_and_gradient(x[:, :2], params)
    rho1, grad_rho1 = _active_fov_ratio(x[:, :2], params)
    _, ddb1 = _barrier_second_derivative(rho1)
    H[:, :2, :2] = np.maximum(ddb1, 0.0)[:, None, None] * (
        grad_rho1[:, :, None] * grad_rho1[:, None, :]
    )
    # L2: rho_2 = +-(exp(x~_3) - bound) / delta, so rho_2' = rho_2''.
    sigma = np.exp(x[:, 2])
    a_min, a_max = params.area_bounds
    use_lower = sigma - a_min <= a_max - sigma
    rho2 = np.where(use_lower, sigma - a_min, a_max - sigma) / params.delta
    d_rho2 = np.where(use_lower, sigma, -sigma) / params.delta
    db2, ddb2 = _barrier_second_derivative(rho2)
    H[:, 2, 2] = np.maximum(ddb2 * d_rho2**2 + db2 * d_rho2, 0.0)
    infeasible = (L1 <= 0.0) | (bump_and_derivative(rho2)[0] <= 0.0) | ~finite
    H[infeasible] = 0.0
    return H


def input_barrier_hessian(nu, nu_max):
    """The diagonal of the Hessian of ``B_nu``, ``(n, m)``, float.

    ``2 / (m_p - nu_p)^3 + 2 / (m_p + nu_p)^3``, positive inside the
    limits; zero where a limit is reached.
    """
    nu = np.atleast_2d(np.asarray(nu, dtype=float))
    m = np.asarray(nu_max, dtype=float)
    upper, lower = m - nu, m + nu
    if upper.min() > 0.0 and lower.min() > 0.0:  # every |nu_p| < m_p
        return 2.0 / upper**3 + 2.0 / lower**3
    inside = np.all(np.abs(nu) < m, axis=1)
    hessian = np.zeros_like(nu)
    hessian[inside] = 2.0 / upper[inside] ** 3 + 2.0 / lower[inside] ** 3
    return hessian


def barrier_sum_and_gradient(x_tilde, params: StateBarrierParams):
    """``b_1 + b_2`` (not recentred) and its gradient for ``(n, 4)`` states.

    ``B_x(x) = b(x) - b(x_des) - grad b(x_des)' (x - x_des)``: a caller that
    evaluates ``B_x`` often for one ``x_des`` computes ``b(x_des)`` once.
    ``inf`` with a zero gradient outside the constraint set. Float only.
    """
    return _barrier_b_and_gradient(
        np.atleast_2d(np.asarray(x_tilde, dtype=float)), params
    )
