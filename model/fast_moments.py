"""The image-moment NMPC's horizon, compiled (``MpcConfig.evaluation``).

The OCP of :mod:`control.moments_nmpc`: the features' linear prediction
``x_{k+1} = x_k + B u_k``, the weighted errors, the input barrier, the
state barriers on ``z = [x_n / a_n, y_n / a_n, log(a), 0]`` recentred at
the goal and the ``R_delta`` change penalty (:func:`moments_terms`); the
Gauss-Newton Hessian with the barriers' convexified curvature
(:func:`moments_hessian`). Each kernel does the numpy form's operations
as loops over scalars, its sums in order where numpy's are pairwise or go
through BLAS, so the two agree to rounding, not to the bit
(tests/test_fast_moments.py), as the VS-NMPC's horizon kernels
(model/fast_horizon.py) do.

The barrier's bump and its derivatives are written here again, as in
model/fast_horizon.py and model/fast_horizon_jacobian.py: a kernel calls
only kernels of its own module (model/_jit.py).
"""

import math
from typing import NamedTuple

import numpy as np

from model._jit import njit

__all__ = ["MomentsModel", "moments_model", "moments_terms", "moments_hessian"]


class MomentsModel(NamedTuple):
    """The image-moment OCP's fixed terms as the kernels take them."""

    B: np.ndarray  # (4, m) dt L*: the features' change per step and twist
    desired: np.ndarray  # (4,) s*
    Q: np.ndarray  # (4,) stage weights on D (s - s*), D folded in
    P: np.ndarray  # (4,) terminal weights, likewise
    R: np.ndarray  # (m,) on the command
    nu_max: np.ndarray  # (m,) the commands' limits [m/s, rad/s]
    R_delta: np.ndarray  # (m,) on the command's change, or (0,)
    fov: np.ndarray  # (4,) the L1 barrier's field of view [normalized]
    gamma: np.ndarray  # (2,) its margins
    area_bounds: np.ndarray  # (2,) the L2 barrier's [normalized^2]
    area_margin: float  # [normalized^2]
    log_area_offset: float  # log(a*) + 2 log(Z*): log(a) = it - 2 log(a_n)
    stage_weight: float  # each stage's weight (dt per unit time, else 1)
    b_desired: float  # b_1 + b_2 at the goal
    db_desired: np.ndarray  # (4,) its gradient w.r.t. the features


def moments_model(terms, R_delta, barrier, log_area_offset, stage_weight, goal):
    """The :class:`MomentsModel` of an OCP.

    Args:
        terms: ``(B, desired, Q, P, R, nu_max)`` as the model's fields.
        R_delta: the change penalty's weights, or an empty array.
        barrier: the state barrier's ``StateBarrierParams``.
        log_area_offset, stage_weight: as the model's fields.
        goal: ``(b_1 + b_2, its gradient (4,))`` at the goal's features.
    """

    def floats(values):
        return np.ascontiguousarray(values, dtype=float)

    return MomentsModel(
        *(floats(term) for term in terms),
        floats(R_delta),
        floats(barrier.fov_bounds),
        floats(barrier.gamma),
        floats(barrier.area_bounds),
        float(barrier.delta),
        float(log_area_offset),
        float(stage_weight),
        float(goal[0]),
        floats(goal[1]),
    )


@njit
def _bump(rho):
    """``(L, dL/drho, d^2L/drho^2)`` of the barriers' bump function."""
    if rho >= 1.0:
        return 1.0, 0.0, 0.0
    if rho <= 0.0:
        return 0.0, 0.0, 0.0
    q = rho / (rho - 1.0)
    dq = -1.0 / ((rho - 1.0) * (rho - 1.0))
    ddq = 2.0 / ((rho - 1.0) * (rho - 1.0) * (rho - 1.0))
    e = math.exp(-q * q)
    return (
        1.0 - e,
        e * 2.0 * q * dq,
        2.0 * e * (dq * dq + q * ddq - 2.0 * q * q * dq * dq),
    )


@njit
def _fov_ratio(z0, z1, model):
    """``(rho_1, active)``: the least field-of-view ratio, the first of
    equals, and which (0: x low, 1: x high, 2: y low, 3: y high)."""
    fov, gamma = model.fov, model.gamma
    rho, active = (z0 - fov[0]) / gamma[0], 0
    for index, ratio in (
        (1, (fov[1] - z0) / gamma[0]),
        (2, (z1 - fov[2]) / gamma[1]),
        (3, (fov[3] - z1) / gamma[1]),
    ):
        if ratio < rho:
            rho, active = ratio, index
    return rho, active


@njit
def _area_ratio(z2, model):
    """``(rho_2, d rho_2 / d z_2)`` of the log-area ``z2``: the nearer bound."""
    sigma = math.exp(z2)
    lower = sigma - model.area_bounds[0]
    upper = model.area_bounds[1] - sigma
    if lower <= upper:
        return lower / model.area_margin, sigma / model.area_margin
    return upper / model.area_margin, -sigma / model.area_margin


@njit
def _barrier_state(x, model, z, dz):
    """``z`` (4,) and ``dz/dx`` (4, 4) of the features ``x``; False where
    ``a_n <= 0``."""
    a_n = x[2]
    if not a_n > 0.0:
        return False
    z[0] = x[0] / a_n
    z[1] = x[1] / a_n
    z[2] = model.log_area_offset - 2.0 * math.log(a_n)
    z[3] = 0.0
    dz[:] = 0.0
    dz[0, 0] = 1.0 / a_n
    dz[1, 1] = 1.0 / a_n
    dz[0, 2] = -z[0] / a_n
    dz[1, 2] = -z[1] / a_n
    dz[2, 2] = -2.0 / a_n
    return True


@njit
def _barrier(z, model, db):
    """``b_1 + b_2`` at ``z`` (``inf`` outside), its gradient into ``db``."""
    db[:] = 0.0
    rho1, active = _fov_ratio(z[0], z[1], model)
    L1, dL1, _ = _bump(rho1)
    rho2, d_rho2 = _area_ratio(z[2], model)
    L2, dL2, _ = _bump(rho2)
    finite = math.isfinite(z[0]) and math.isfinite(z[1]) and math.isfinite(z[2])
    if not (L1 > 0.0 and L2 > 0.0 and finite):
        return math.inf
    d1 = -dL1 / (L1 * L1)
    gamma = model.gamma
    if active < 2:
        db[0] = d1 / gamma[0] if active == 0 else -d1 / gamma[0]
    else:
        db[1] = d1 / gamma[1] if active == 2 else -d1 / gamma[1]
    db[2] = -(dL2 * d_rho2) / (L2 * L2)
    return 1.0 / L1 + 1.0 / L2


@njit
def _curvature(z, model, C):
    """The barriers' convexified Hessian w.r.t. ``z`` into ``C`` (4, 4):
    ``max(b_1'', 0) grad rho_1 grad rho_1'`` and ``max(b_2'' rho_2'^2 +
    b_2' rho_2', 0)`` on the log-area's diagonal; zero outside."""
    C[:] = 0.0
    if not (math.isfinite(z[0]) and math.isfinite(z[1]) and math.isfinite(z[2])):
        return
    rho1, active = _fov_ratio(z[0], z[1], model)
    L1, dL1, ddL1 = _bump(rho1)
    rho2, d_rho2 = _area_ratio(z[2], model)
    L2, dL2, ddL2 = _bump(rho2)
    if not (L1 > 0.0 and L2 > 0.0):
        return
    ddb1 = -ddL1 / (L1 * L1) + 2.0 * dL1 * dL1 / (L1 * L1 * L1)
    if ddb1 > 0.0:
        axis = 0 if active < 2 else 1
        slope = 1.0 / model.gamma[axis]
        C[axis, axis] = ddb1 * slope * slope
    db2 = -dL2 / (L2 * L2)
    ddb2 = -ddL2 / (L2 * L2) + 2.0 * dL2 * dL2 / (L2 * L2 * L2)
    C[2, 2] = max(ddb2 * d_rho2 * d_rho2 + db2 * d_rho2, 0.0)


def moments_terms(U, state, previous, relaxed, model):
    """A plan's cost, predicted features and derivatives.

    Args:
        U: ``(n, m)`` plan of free twist components.
        state: ``(4,)`` the features the prediction starts from.
        previous: ``(m,)`` the twist applied last (zeros for none).
        relaxed: True for the relaxed OCP (no state barriers).
        model: the :class:`MomentsModel`.

    Returns:
        ``(J, x_traj (n + 1, 4), dJ/dx (n + 1, 4), dJ/dU (n, m), gradient
        (n, m))``: ``J`` the cost, ``inf`` where a barrier is crossed;
        ``dJ/dx`` and ``dJ/dU`` its partial derivatives, ``gradient`` its
        total derivative w.r.t. the plan.
    """
    # The arrays come from numpy, so that tracemalloc (the paper's memory
    # claim) sees them as it sees the numpy form's.
    n, m = U.shape
    x_traj, dJ_dx = np.empty((n + 1, 4)), np.empty((n + 1, 4))
    dJ_dU, gradient = np.empty((n, m)), np.empty((n, m))
    outputs = (x_traj, dJ_dx, dJ_dU, gradient, np.empty(28))
    J = _terms(U, state, previous, relaxed, model, *outputs)
    return J, x_traj, dJ_dx, dJ_dU, gradient


@njit
def _terms(U, state, previous, relaxed, model, x_traj, dJ_dx, dJ_dU, gradient, work):
    """:func:`moments_terms` into its arrays, with ``work`` (28,) as
    scratch; returns J."""
    n, m = U.shape
    B, desired, w = model.B, model.desired, model.stage_weight
    work[:] = 0.0
    moved, z, db, dz = work[:4], work[4:8], work[8:12], work[12:].reshape((4, 4))
    # x_{k+1} = x_0 + sum_{j <= k} B u_j, the sum running as numpy's cumsum.
    x_traj[0] = state
    for k in range(n):
        for i in range(4):
            change = 0.0
            for p in range(m):
                change += U[k, p] * B[i, p]
            moved[i] += change
            x_traj[k + 1, i] = state[i] + moved[i]
    dJ_dx[:] = 0.0
    dJ_dU[:] = 0.0
    gradient[:] = 0.0
    total = 0.0
    for k in range(n):
        stage = 0.0
        for i in range(4):
            e = x_traj[k, i] - desired[i]
            stage += model.Q[i] * e * e
            dJ_dx[k, i] = 2.0 * model.Q[i] * e
        for p in range(m):
            u = U[k, p]
            upper, lower = model.nu_max[p] - u, model.nu_max[p] + u
            if not (upper > 0.0 and lower > 0.0):
                return math.inf
            stage += model.R[p] * u * u + (
                1.0 / upper + 1.0 / lower - 2.0 / model.nu_max[p]
            )
            dJ_dU[k, p] = w * (
                2.0 * model.R[p] * u + (1.0 / (upper * upper) - 1.0 / (lower * lower))
            )
        if not relaxed:
            if not _barrier_state(x_traj[k], model, z, dz):
                return math.inf
            b = _barrier(z, model, db)
            if not math.isfinite(b):
                return math.inf
            recentred = b - model.b_desired
            for i in range(4):
                recentred -= (x_traj[k, i] - desired[i]) * model.db_desired[i]
                chained = 0.0
                for j in range(4):
                    chained += db[j] * dz[j, i]
                dJ_dx[k, i] += chained - model.db_desired[i]
            stage += recentred
        total += stage
        for i in range(4):
            dJ_dx[k, i] *= w
    terminal = 0.0
    for i in range(4):
        e = x_traj[n, i] - desired[i]
        terminal += model.P[i] * e * e
        dJ_dx[n, i] = 2.0 * model.P[i] * e
    change = 0.0
    if model.R_delta.size:
        for k in range(n):
            for p in range(m):
                before = previous[p] if k == 0 else U[k - 1, p]
                weighted = model.R_delta[p] * (U[k, p] - before)
                change += weighted * (U[k, p] - before)
                dJ_dU[k, p] += 2.0 * weighted
                if k > 0:
                    dJ_dU[k - 1, p] -= 2.0 * weighted
    J = w * total + terminal + change
    # dJ/du_k = B' sum_{j > k} dJ/dx_j + dJ/du_k (partial).
    later = moved
    later[:] = 0.0
    for k in range(n - 1, -1, -1):
        for i in range(4):
            later[i] += dJ_dx[k + 1, i]
        for p in range(m):
            value = dJ_dU[k, p]
            for i in range(4):
                value += later[i] * B[i, p]
            gradient[k, p] = value
    return J


def moments_hessian(U, x_traj, relaxed, model, delta_hessian):
    """The Gauss-Newton Hessian ``(n m, n m)`` of a plan inside the
    barriers, at its predicted features ``x_traj`` (of
    :func:`moments_terms`): the quadratic terms' exact Hessian through the
    linear model, the barriers' convexified curvature and the input
    barrier's diagonal, plus ``delta_hessian`` (the ``R_delta`` term's
    constant Hessian, ``(0, 0)`` for none)."""
    n, m = U.shape
    H = np.empty((n * m, n * m))  # from numpy, as in moments_terms
    W, blocks = np.empty((n + 1, 4, 4)), np.empty((n, m, m))
    _hessian(U, x_traj, relaxed, model, delta_hessian, H, W, blocks, np.empty(52))
    return H


@njit
def _hessian(U, x_traj, relaxed, model, delta_hessian, H, W, blocks, work):
    """:func:`moments_hessian` into ``H``, with ``W``, ``blocks`` and
    ``work`` (52,) as scratch."""
    n, m = U.shape
    B, w = model.B, model.stage_weight
    work[:] = 0.0
    z, dz = work[:4], work[4:20].reshape((4, 4))
    C, later = work[20:36].reshape((4, 4)), work[36:52].reshape((4, 4))
    # W_k: the Hessian of the stage (and terminal) cost w.r.t. x_k.
    W[:] = 0.0
    for i in range(4):
        for k in range(n):
            W[k, i, i] = 2.0 * w * model.Q[i]
        W[n, i, i] = 2.0 * model.P[i]
    if not relaxed:
        for k in range(n):
            if not _barrier_state(x_traj[k], model, z, dz):
                continue
            _curvature(z, model, C)
            for i in range(4):
                for j in range(4):
                    value = 0.0
                    for a in range(4):
                        for b in range(4):
                            value += dz[a, i] * C[a, b] * dz[b, j]
                    W[k, i, j] += w * value
    # Block (i, j) is B' (sum_{k > max(i, j)} W_k) B.
    for k in range(n - 1, -1, -1):
        later += W[k + 1]
        for p in range(m):
            for q in range(p, m):  # symmetric, to the bit
                value = 0.0
                for a in range(4):
                    for b in range(4):
                        value += B[a, p] * later[a, b] * B[b, q]
                blocks[k, p, q] = blocks[k, q, p] = value
    for i in range(n):
        for j in range(n):
            block = blocks[max(i, j)]
            for p in range(m):
                for q in range(m):
                    H[i * m + p, j * m + q] = block[p, q]
    # The input barrier's diagonal, zero on a stage past a limit.
    for k in range(n):
        inside = True
        for p in range(m):
            inside = inside and abs(U[k, p]) < model.nu_max[p]
        for p in range(m):
            upper, lower = model.nu_max[p] - U[k, p], model.nu_max[p] + U[k, p]
            curvature = 0.0
            if inside:
                curvature = 2.0 / (upper * upper * upper) + 2.0 / (
                    lower * lower * lower
                )
            H[k * m + p, k * m + p] += w * (2.0 * model.R[p] + curvature)
    if delta_hessian.size:
        H += delta_hessian
    return H
