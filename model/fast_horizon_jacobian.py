"""The states' Jacobian and the Gauss-Newton model of a plan of the NMPC's
compiled horizon (:mod:`model.fast_horizon`), each in one kernel.

``d x~_k / d U`` by forward sensitivities: the vertices' sensitivities to
the commands, ``d s_{k+1} = (I + K dt D_k) d s_k + K dt L(s_k) d nu_k``
(``D_k`` the point flow's Jacobian, ``L`` the interaction matrices' free
columns, ``K`` the motion map), through the exact increments' derivatives
w.r.t. ``s_k`` and ``s_{k+1}``, summed along the horizon, and back through
the actuation lag. The Gauss-Newton model adds to it the cost's gradient
and Hessian: the quadratic terms' weights (the angle error's through its
slope) and the state barrier's convexified curvature through the
Jacobian, the input barrier's and R's diagonal, the R_delta term's
constant Hessian. The numpy forms it is tested against are
:func:`model.fast_prediction.vertex_sensitivities`,
:func:`model.fast_increments.state_increment_jacobians`,
:func:`model.fast_barriers.state_barrier_curvature` and
:func:`model.fast_barriers.input_barrier_hessian`, composed by
``control.ocp``; as there, the results agree to rounding, not to the bit.
"""

import math
from types import SimpleNamespace

import numpy as np

from model._jit import njit
from model.fast_horizon import HorizonModel, horizon_evaluations

__all__ = ["horizon_state_jacobian", "horizon_gauss_newton", "load_horizon_kernels"]

_EMPTY_MATRIX = np.zeros((0, 0))


@njit
def _state_jacobian(s, nus, Z, K, model, Jx, Phi, column, flowed, by_s, by_next, made):
    """``d x~_k / d U`` into ``Jx`` (see :func:`horizon_state_jacobian`);
    the arguments after it are scratch."""
    free, lag, dt = model.free, model.lag, model.dt
    n, N2 = nus.shape[0], s.shape[1]
    N, m = N2 // 2, free.size
    has_K = K.shape[0] > 0
    Phi[:] = 0.0
    Jx[:] = 0.0
    for k in range(n):
        vz, wx, wy, wz = nus[k, 2], nus[k, 3], nus[k, 4], nus[k, 5]
        a, turn = dt * vz / Z, dt * wz
        tilt_x, tilt_y = dt * wx, dt * wy
        sk, s_next = s[k], s[k + 1]
        # The twist's columns of the interaction matrices times dt.
        for i in range(m):
            for j in range(N):
                x, y = sk[2 * j], sk[2 * j + 1]
                component = free[i]
                if component == 0:
                    cx, cy = -dt / Z, 0.0
                elif component == 1:
                    cx, cy = 0.0, -dt / Z
                elif component == 2:
                    cx, cy = dt / Z * x, dt / Z * y
                elif component == 3:
                    cx, cy = dt * (x * y), dt * (1.0 + y * y)
                elif component == 4:
                    cx, cy = -dt * (1.0 + x * x), -dt * (x * y)
                else:
                    cx, cy = dt * y, -dt * x
                column[i, 2 * j], column[i, 2 * j + 1] = cx, cy
        # d s_{k+1} = (I + K D_k) d s_k (+ K L_k dt d nu_k at j = k).
        for j in range(k + 1):
            for i in range(m):
                if j < k:
                    v = Phi[k, j, i]
                    for q in range(N):
                        x, y = sk[2 * q], sk[2 * q + 1]
                        vx_, vy_ = v[2 * q], v[2 * q + 1]
                        flowed[2 * q] = (a + y * tilt_x - 2.0 * x * tilt_y) * vx_ + (
                            x * tilt_x + turn
                        ) * vy_
                        flowed[2 * q + 1] = (-y * tilt_y - turn) * vx_ + (
                            a + 2.0 * y * tilt_x - x * tilt_y
                        ) * vy_
                else:
                    v = Phi[k, j, i]  # zero: s_k does not depend on nu_k
                    flowed[:] = column[i]
                for p in range(N2):
                    moved = flowed[p]
                    if has_K:
                        moved = 0.0
                        for q in range(N2):
                            moved += K[p, q] * flowed[q]
                    Phi[k + 1, j, i, p] = v[p] + moved
        # The increment's derivatives w.r.t. s_k and s_{k+1}.
        A = E1 = E2 = eps1 = eps2 = change = 0.0
        for j in range(N):
            jn, jp = (j + 1) % N, (j - 1) % N
            x, y = sk[2 * j], sk[2 * j + 1]
            A += x * sk[2 * jn + 1] - y * sk[2 * jn]
            c = (1.0 if j < 2 else 0.0) - 2.0 / N
            E1 += c * x
            E2 += c * y
            eps1 += c * (s_next[2 * j] - x)
            eps2 += c * (s_next[2 * j + 1] - y)
            change += 0.5 * (
                (sk[2 * jn + 1] - sk[2 * jp + 1]) * (s_next[2 * j] - x)
                - (sk[2 * jn] - sk[2 * jp]) * (s_next[2 * j + 1] - y)
            )
        A *= 0.5
        T = E2 / E1
        log_change = change / A
        row_x, row_y = 2.0 * T * eps1 - eps2, -eps1
        for j in range(N):
            jn, jp = (j + 1) % N, (j - 1) % N
            c = (1.0 if j < 2 else 0.0) - 2.0 / N
            grad_x = 0.5 * (sk[2 * jn + 1] - sk[2 * jp + 1]) / A
            grad_y = -0.5 * (sk[2 * jn] - sk[2 * jp]) / A
            by_next[0, 2 * j], by_next[0, 2 * j + 1] = 1.0 / N, 0.0
            by_next[1, 2 * j], by_next[1, 2 * j + 1] = 0.0, 1.0 / N
            by_next[2, 2 * j], by_next[2, 2 * j + 1] = grad_x, grad_y
            by_next[3, 2 * j], by_next[3, 2 * j + 1] = -T * c / E1, c / E1
            # delta_{j-1} - delta_{j+1}, times 0.5 i / A.
            u = (s_next[2 * jp] - sk[2 * jp]) - (s_next[2 * jn] - sk[2 * jn])
            w = (s_next[2 * jp + 1] - sk[2 * jp + 1]) - (
                s_next[2 * jn + 1] - sk[2 * jn + 1]
            )
            for r in range(4):
                by_s[r, 2 * j] = -by_next[r, 2 * j]
                by_s[r, 2 * j + 1] = -by_next[r, 2 * j + 1]
            by_s[2, 2 * j] += -0.5 * w / A - log_change * grad_x
            by_s[2, 2 * j + 1] += 0.5 * u / A - log_change * grad_y
            by_s[3, 2 * j] += row_x * c / (E1 * E1)
            by_s[3, 2 * j + 1] += row_y * c / (E1 * E1)
        # x~_{k+1} = x~_k + increment(s_k, s_{k+1}).
        for j in range(k + 1):
            for i in range(m):
                for r in range(4):
                    total = 0.0
                    for p in range(N2):
                        total += (
                            Phi[k, j, i, p] * by_s[r, p]
                            + Phi[k + 1, j, i, p] * by_next[r, p]
                        )
                    Jx[j * m + i, 4 * (k + 1) + r] = Jx[j * m + i, 4 * k + r] + total
        for j in range(k + 1, n):
            for i in range(m):
                for r in range(4):
                    Jx[j * m + i, 4 * (k + 1) + r] = Jx[j * m + i, 4 * k + r]
    if lag.shape[0] > 0:
        # d x~ / d U = d x~ / d(made) d(made) / dU, made = lag U + ...
        made[:] = Jx
        for j in range(n):
            for i in range(m):
                for col in range(Jx.shape[1]):
                    total = 0.0
                    for jj in range(j, n):
                        total += lag[jj, j] * made[jj * m + i, col]
                    Jx[j * m + i, col] = total


def horizon_state_jacobian(s_traj, nus, Z, motion_map, model: HorizonModel):
    """``d x~_k / d U`` of one plan, compiled: ``(n m, (n + 1) 4)``, column
    ``4 k + a`` the derivative of ``x~_k[a]``, row ``m j + i`` w.r.t.
    command ``j``'s free component ``i``.

    Args:
        s_traj: ``(n + 1, N, 2)`` vertices of
            :func:`model.fast_horizon.horizon_evaluations`.
        nus: ``(n, 6)`` its twists; Z: depth [m].
        motion_map: ``(2N, 2N)`` or None.
        model: the OCP's :class:`model.fast_horizon.HorizonModel`.
    """
    s = np.ascontiguousarray(s_traj).reshape(nus.shape[0] + 1, -1)
    n, m, N2 = nus.shape[0], model.free.size, s.shape[1]
    Jx = np.empty((n * m, 4 * (n + 1)))
    # Scratch, allocated here (so that tracemalloc sees it): the vertices'
    # sensitivities, the twist's columns, a flowed sensitivity, the
    # increment's derivatives and the Jacobian before the lag.
    scratch = (
        np.empty((n + 1, n, m, N2)),
        np.empty((m, N2)),
        np.empty(N2),
        np.empty((4, N2)),
        np.empty((4, N2)),
        np.empty_like(Jx),
    )
    K = _EMPTY_MATRIX if motion_map is None else np.ascontiguousarray(motion_map)
    nus = np.ascontiguousarray(nus, dtype=float)
    _state_jacobian(s, nus, float(Z), K, model, Jx, *scratch)
    return Jx


@njit
def _inverse_bump(rho):
    """``(L, b', b'')`` of ``b = 1 / L(rho)``: ``b'`` and ``b''`` zero
    where ``L`` is 0 (outside) or 1 (flat)."""
    if rho >= 1.0:
        return 1.0, 0.0, 0.0
    if not rho > 0.0:
        return 0.0, 0.0, 0.0
    q = rho / (rho - 1.0)
    dq = -1.0 / ((rho - 1.0) * (rho - 1.0))
    ddq = 2.0 / ((rho - 1.0) * (rho - 1.0) * (rho - 1.0))
    e = math.exp(-q * q)
    L, dL = 1.0 - e, e * 2.0 * q * dq
    if not L > 0.0:
        return 0.0, 0.0, 0.0
    ddL = 2.0 * e * (dq * dq + q * ddq - 2.0 * q * q * dq * dq)
    return L, -dL / (L * L), -ddL / (L * L) + 2.0 * dL * dL / (L * L * L)


@njit
def _barrier_curvature(x, model, H):
    """The convexified Hessian ``(4, 4)`` of ``B_x`` at the state ``x``
    into ``H``: zero outside the constraint set."""
    H[:] = 0.0
    if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])):
        return
    fov, gamma = model.fov, model.gamma
    # The active field-of-view ratio: the least, the first of equals.
    rho1, active = (x[0] - fov[0]) / gamma[0], 0
    for index, ratio in (
        (1, (fov[1] - x[0]) / gamma[0]),
        (2, (x[1] - fov[2]) / gamma[1]),
        (3, (fov[3] - x[1]) / gamma[1]),
    ):
        if ratio < rho1:
            rho1, active = ratio, index
    sigma = math.exp(x[2])
    lower, upper = sigma - model.area_bounds[0], model.area_bounds[1] - sigma
    if lower <= upper:
        rho2, d_rho2 = lower / model.area_margin, sigma / model.area_margin
    else:
        rho2, d_rho2 = upper / model.area_margin, -sigma / model.area_margin
    L1, _, ddb1 = _inverse_bump(rho1)
    L2, db2, ddb2 = _inverse_bump(rho2)
    if not (L1 > 0.0 and L2 > 0.0):
        return
    # rho_1 is linear in one coordinate, rho_2'' = rho_2'.
    axis = active // 2
    H[axis, axis] = max(ddb1, 0.0) / (gamma[axis] * gamma[axis])
    H[2, 2] = max(ddb2 * d_rho2 * d_rho2 + db2 * d_rho2, 0.0)


@njit
def _gauss_newton(U, Jx, x_traj, slope, dJ_dx, dJ_dU, model, relaxed, W, JW, H, g):
    size, columns = Jx.shape
    n, m = U.shape
    weight = model.stage_weight
    for k in range(n + 1):
        # One state's block of the weights: the quadratic terms' (the angle
        # residual's through its slope) and the barrier's curvature.
        W[:] = 0.0
        if k < n and not relaxed:
            _barrier_curvature(x_traj[k], model, W)
            for a in range(3):
                for b in range(3):
                    W[a, b] *= weight
        for a in range(4):
            W[a, a] += 2.0 * (weight * model.Q[a] if k < n else model.P[a])
        if slope.size:
            W[3, 3] *= slope[k] * slope[k]
        for p in range(size):
            for b in range(4):
                total = 0.0
                for a in range(4):
                    total += Jx[p, 4 * k + a] * W[a, b]
                JW[p, 4 * k + b] = total
    np.dot(JW, Jx.T, H)
    for p in range(size):
        total = 0.0
        for c in range(columns):
            total += Jx[p, c] * dJ_dx[c // 4, c % 4]
        g[p] = total + dJ_dU[p // m, p % m]
    # The input barrier's and R's diagonal; the barrier's zero for a command
    # past a limit.
    for j in range(n):
        inside = True
        for i in range(m):
            if not abs(U[j, i]) < model.nu_max[i]:
                inside = False
        for i in range(m):
            upper, lower = model.nu_max[i] - U[j, i], model.nu_max[i] + U[j, i]
            barrier = 2.0 / upper**3 + 2.0 / lower**3 if inside else 0.0
            H[j * m + i, j * m + i] += weight * (2.0 * model.R[i] + barrier)


def horizon_gauss_newton(U, evaluation, data, model: HorizonModel):
    """The cost's gradient and Gauss-Newton Hessian of the ``(n, m)`` plan
    ``U``, compiled.

    Args:
        U: the plan (its free components).
        evaluation: its ``PlanEvaluation`` from
            :func:`model.fast_horizon.horizon_evaluations` (the vertices,
            twists, states, angle slope and partial derivatives).
        data: the step's ``OcpData`` (depth, motion map, whether relaxed).
        model: the OCP's :class:`model.fast_horizon.HorizonModel`.

    Returns:
        ``(gradient (n m,), H (n m, n m))``.
    """
    Jx = horizon_state_jacobian(
        evaluation.s_traj, evaluation.nus, data.depth, data.motion_map, model
    )
    size = Jx.shape[0]
    H, gradient = np.empty((size, size)), np.empty(size)
    slope = evaluation.angle_slope
    _gauss_newton(
        np.ascontiguousarray(U, dtype=float),
        Jx,
        evaluation.x_traj,
        np.zeros(0) if slope is None else slope,
        evaluation.dJ_dx,
        evaluation.dJ_dU,
        model,
        bool(data.relaxed),
        np.empty((4, 4)),
        np.empty_like(Jx),
        H,
        gradient,
    )
    if model.delta_hessian.size:
        H += model.delta_hessian
    return gradient, H


def load_horizon_kernels(model: HorizonModel, horizon: int):
    """Runs the horizon's kernels once on a dummy plan of ``model``'s size
    (``horizon`` steps), so that a process loads them (or compiles them,
    the first time in a checkout) before its first control step rather
    than in it: reading the cached kernels' machine code takes about 0.4 s,
    several control periods. The dummy's numbers are discarded."""
    n, m = horizon, model.free.size
    s = np.array([[0.3, -0.05], [0.3, 0.05], [-0.2, 0.2], [-0.2, -0.2]])
    data = SimpleNamespace(
        vertices=s,
        depth=1.0,
        target_motion=np.zeros_like(s),
        motion_map=np.eye(s.size),
        state=np.zeros(4),
        x_desired=np.zeros(4),
        desired_barrier=(2.0, np.zeros(4)),
        feed_forward=None,
        measured_twist=None,
        previous_twist=None,
        relaxed=False,
    )
    U = np.zeros((1, n, m))
    J, x_traj, s_traj, nus, dJ_dx, dJ_dU, slopes, _ = horizon_evaluations(
        U, data, model, None
    )
    evaluation = SimpleNamespace(
        s_traj=s_traj[0],
        nus=nus[0],
        x_traj=x_traj[0],
        angle_slope=slopes[0],
        dJ_dx=dJ_dx[0],
        dJ_dU=dJ_dU[0],
    )
    horizon_gauss_newton(U[0], evaluation, data, model)
