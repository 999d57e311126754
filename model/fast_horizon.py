"""The NMPC's horizon compiled: plans evaluated in one kernel
(``MpcConfig.evaluation = "compiled"``, the default).

The same model as the vectorised numpy forms the OCP composes otherwise
(:mod:`model.fast_prediction`, :mod:`model.fast_increments`,
:mod:`model.cost`, :mod:`model.fast_barriers`), written out step by step
and vertex by vertex: each plan's twists (the actuation lag and the
feed-forward), the vertex rollout under the point flow and the motion
map, the exact g's x~ increments and the states, and the cost J_n with
its partial derivatives w.r.t. every x~_k and command.
:mod:`model.fast_horizon_jacobian` gives the states' Jacobian and the
Gauss-Newton model.

Unlike the image pipeline's kernels (model/_jit.py), these do not follow
their numpy forms' order of operations: sums run in order and matrix
products are loops, where numpy's go through BLAS. Their results agree
with the numpy forms to rounding (tests/test_fast_horizon.py), not to the
bit. Only the exact g is compiled (the printed row 3 has its own
Jacobian). The kernel allocates nothing: its caller passes the scratch
arrays, so that ``tracemalloc`` sees every byte.
"""

import math
from typing import NamedTuple

import numpy as np

from model._jit import njit
from model.polygon import MIN_AREA, TAN_DENOMINATOR_TOLERANCE

__all__ = ["HorizonModel", "horizon_model", "horizon_evaluations"]

_EMPTY = np.zeros(0)
_EMPTY_MATRIX = np.zeros((0, 0))


class HorizonModel(NamedTuple):
    """The OCP's fixed terms as the kernels take them (:func:`horizon_model`);
    zero-size arrays for the terms it does not have."""

    free: np.ndarray  # (m,) int, the free twist components
    lag: np.ndarray  # (n, n) the actuation lag's map, (0, 0) without one
    decay: np.ndarray  # (n,) its decay of the twist it starts from, or (0,)
    Q: np.ndarray  # (4,) stage weights on the state error
    R: np.ndarray  # (m,) on the command
    P: np.ndarray  # (4,) terminal weights
    nu_max: np.ndarray  # (m,) the commands' limits [m/s, rad/s]
    R_delta: np.ndarray  # (m,) on the command's change, or (0,)
    delta_hessian: np.ndarray  # (n m, n m) that term's Hessian, or (0, 0)
    fov: np.ndarray  # (4,) the state barrier's field of view [normalized]
    gamma: np.ndarray  # (2,) its margins
    area_bounds: np.ndarray  # (2,) [normalized^2]
    area_margin: float  # [normalized^2]
    stage_weight: float  # each stage's weight (dt per unit time, else 1)
    dt: float  # the prediction step [s]
    angle_error: bool  # the orientation error as the wrapped angle


def horizon_model(free, lag, weights, nu_max, barrier, dt, angle) -> HorizonModel:
    """The :class:`HorizonModel` of an OCP.

    Args:
        free: the free twist components' indices.
        lag: ``(matrix (n, n), decay (n,))`` of the actuation lag, or
            ``(None, None)`` without one.
        weights: ``(Q, R, P, R_delta, stage_weight, delta_hessian)``, the
            last the R_delta term's constant Hessian.
        nu_max: the free components' limits; barrier: the state barrier's
            ``StateBarrierParams``; dt: the prediction step [s].
        angle: the orientation error as the wrapped angle.
    """
    matrix, decay = lag
    Q, R, P, R_delta, stage_weight, delta_hessian = weights
    floats = [np.ascontiguousarray(w, dtype=float) for w in (Q, R, P, nu_max, R_delta)]
    if not floats[-1].size:
        delta_hessian = _EMPTY_MATRIX
    return HorizonModel(
        np.asarray(free, dtype=np.int64),
        _EMPTY_MATRIX if matrix is None else np.ascontiguousarray(matrix, dtype=float),
        _EMPTY if decay is None else np.ascontiguousarray(decay, dtype=float),
        *floats,
        np.ascontiguousarray(delta_hessian, dtype=float),
        np.asarray(barrier.fov_bounds, dtype=float),
        np.asarray(barrier.gamma, dtype=float),
        np.asarray(barrier.area_bounds, dtype=float),
        float(barrier.delta),
        float(stage_weight),
        float(dt),
        bool(angle),
    )


class _Step(NamedTuple):
    """One control step's data, as the kernel takes it."""

    s0: np.ndarray  # (2N,) vertices [x_1, y_1, ...]
    Z: float  # depth [m]
    drift: np.ndarray  # (2N,) target motion [1/s], or (0,)
    K: np.ndarray  # (2N, 2N) motion map, or (0, 0)
    state: np.ndarray  # (4,) x~_0
    x_desired: np.ndarray  # (4,)
    b_desired: float  # b_1 + b_2 at the goal
    db_desired: np.ndarray  # (4,) its gradient
    start: np.ndarray  # (m,) the twist the lag starts from
    feed_forward: np.ndarray  # (6,)
    reference: np.ndarray  # (m,) the twist R weighs departures from, or (0,)
    previous: np.ndarray  # (m,) the twist applied last
    state_barrier_on: bool  # False for the relaxed OCP


class _Outputs(NamedTuple):
    nus: np.ndarray  # (B, n, 6)
    s: np.ndarray  # (B, n + 1, 2N)
    x_traj: np.ndarray  # (B, n + 1, 4)
    J: np.ndarray  # (B,)
    dJ_dx: np.ndarray  # (B, n + 1, 4)
    dJ_dU: np.ndarray  # (B, n, m)
    slope: np.ndarray  # (B, n + 1) d error_4 / d tan(a)
    bad: np.ndarray  # (B, 3): the degenerate step (-1 for none), |A|, E1
    work: np.ndarray  # (2N + 12 + 3m,) scratch


@njit
def _bump(rho):
    """``(L(rho), dL/drho)`` of the barriers' bump function."""
    if rho >= 1.0:
        return 1.0, 0.0
    if rho <= 0.0:
        return 0.0, 0.0
    q = rho / (rho - 1.0)
    e = math.exp(-q * q)
    return 1.0 - e, e * 2.0 * q * (-1.0 / ((rho - 1.0) * (rho - 1.0)))


@njit
def _barrier_sum(x, model, db):
    """``b_1 + b_2`` at the state ``x`` (``inf`` outside), its gradient
    into ``db`` (4,) (zero outside)."""
    fov, gamma, area_bounds = model.fov, model.gamma, model.area_bounds
    area_margin = model.area_margin
    x0, x1, x2 = x[0], x[1], x[2]
    db[:] = 0.0
    # The active field-of-view ratio: the least, the first of equals.
    rho1, active = (x0 - fov[0]) / gamma[0], 0
    for index, ratio in (
        (1, (fov[1] - x0) / gamma[0]),
        (2, (x1 - fov[2]) / gamma[1]),
        (3, (fov[3] - x1) / gamma[1]),
    ):
        if ratio < rho1:
            rho1, active = ratio, index
    L1, dL1 = _bump(rho1)
    sigma = math.exp(x2)
    lower, upper = sigma - area_bounds[0], area_bounds[1] - sigma
    if lower <= upper:
        L2, dL2 = _bump(lower / area_margin)
        dL2 *= sigma / area_margin
    else:
        L2, dL2 = _bump(upper / area_margin)
        dL2 *= -sigma / area_margin
    finite = math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)
    if not (L1 > 0.0 and L2 > 0.0 and finite):
        return math.inf
    d1 = -dL1 / (L1 * L1)
    if active < 2:
        db[0] = d1 / gamma[0] if active == 0 else -d1 / gamma[0]
    else:
        db[1] = d1 / gamma[1] if active == 2 else -d1 / gamma[1]
    db[2] = -dL2 / (L2 * L2)
    return 1.0 / L1 + 1.0 / L2


@njit
def _input_barrier(u, nu_max, gradient):
    """``B_nu`` of one command (``inf`` past a limit), its gradient into
    ``gradient`` (zero past a limit)."""
    value = 0.0
    for p in range(u.size):
        upper, lower = nu_max[p] - u[p], nu_max[p] + u[p]
        if not (upper > 0.0 and lower > 0.0):
            gradient[:] = 0.0
            return math.inf
        value += 1.0 / upper + 1.0 / lower - 2.0 / nu_max[p]
        gradient[p] = 1.0 / (upper * upper) - 1.0 / (lower * lower)
    return value


@njit
def _twists(U, model, step, nus):
    """The ``(n, 6)`` camera twists of the ``(n, m)`` commands ``U``."""
    n, m = U.shape
    free, lag, decay = model.free, model.lag, model.decay
    start, feed_forward = step.start, step.feed_forward
    for k in range(n):
        for c in range(6):
            nus[k, c] = feed_forward[c]
        for i in range(m):
            if lag.shape[0] > 0:
                made = decay[k] * start[i]
                for j in range(k + 1):
                    made += lag[k, j] * U[j, i]
            else:
                made = U[k, i]
            nus[k, free[i]] += made


@njit
def _rollout(nus, Z, dt, drift, K, s, w):
    """The vertices ``s`` ``(n + 1, 2N)`` (``s[0]`` given) under the point
    flow of the twists, the drift ``dt ds/dt`` and the motion map ``K``
    (none for a zero-size array); ``w`` ``(2N,)`` scratch."""
    n, N2 = nus.shape[0], s.shape[1]
    for k in range(n):
        vx, vy, vz = nus[k, 0], nus[k, 1], nus[k, 2]
        wx, wy, wz = nus[k, 3], nus[k, 4], nus[k, 5]
        scale = dt / Z
        rate_re, rate_im = scale * vz, -dt * wz
        step_re, step_im = -scale * vx - dt * wy, -scale * vy + dt * wx
        tilt_x, tilt_y = dt * wx, dt * wy
        for j in range(N2 // 2):
            x, y = s[k, 2 * j], s[k, 2 * j + 1]
            rate = rate_re + (tilt_x * y - tilt_y * x)
            w[2 * j] = x * rate - y * rate_im + step_re
            w[2 * j + 1] = x * rate_im + y * rate + step_im
            if drift.size:
                w[2 * j] += dt * drift[2 * j]
                w[2 * j + 1] += dt * drift[2 * j + 1]
        for p in range(N2):
            if K.shape[0] > 0:
                moved = 0.0
                for q in range(N2):
                    moved += K[p, q] * w[q]
            else:
                moved = w[p]
            s[k + 1, p] = s[k, p] + moved


@njit
def _increment(s, s_next, out):
    """The exact g's x~ increment from vertices ``s`` to ``s_next`` (2N,)
    into ``out`` (4,); returns ``(A, E1)`` at ``s`` for the checks."""
    N = s.size // 2
    A = E1 = E2 = eps1 = eps2 = dx = dy = change = 0.0
    for j in range(N):
        jn, jp = (j + 1) % N, (j - 1) % N
        x, y = s[2 * j], s[2 * j + 1]
        A += x * s[2 * jn + 1] - y * s[2 * jn]
        c = (1.0 if j < 2 else 0.0) - 2.0 / N
        E1 += c * x
        E2 += c * y
        d_x, d_y = s_next[2 * j] - x, s_next[2 * j + 1] - y
        eps1 += c * d_x
        eps2 += c * d_y
        dx += d_x
        dy += d_y
        # Re(conj(grad A_j) delta_j), grad A_j = -i (z_{j+1} - z_{j-1}) / 2.
        change += 0.5 * (
            (s[2 * jn + 1] - s[2 * jp + 1]) * d_x - (s[2 * jn] - s[2 * jp]) * d_y
        )
    A *= 0.5
    if abs(A) > 0.0 and E1 != 0.0:
        T = E2 / E1
        out[0], out[1] = dx / N, dy / N
        out[2] = change / A
        out[3] = (eps2 - T * eps1) / E1
    return A, E1


@njit
def _evaluate(U, model, step, out):
    B, n, m = U.shape
    N2 = step.s0.size
    work = out.work
    w, db = work[:N2], work[N2 : N2 + 4]
    x_error, error = work[N2 + 4 : N2 + 8], work[N2 + 8 : N2 + 12]
    dB, dB_reference = work[N2 + 12 : N2 + 12 + m], work[N2 + 12 + m : N2 + 12 + 2 * m]
    d = work[N2 + 12 + 2 * m :]
    dB_reference[:] = 0.0
    B_reference = 0.0
    if step.reference.size:
        B_reference = _input_barrier(step.reference, model.nu_max, dB_reference)
    x_desired, weight = step.x_desired, model.stage_weight
    tan_desired = x_desired[3]
    slope_desired = 1.0 + tan_desired * tan_desired
    for b in range(B):
        nus, s, x_traj = out.nus[b], out.s[b], out.x_traj[b]
        dJ_dx, dJ_dU = out.dJ_dx[b], out.dJ_dU[b]
        out.bad[b, 0] = -1.0
        _twists(U[b], model, step, nus)
        s[0] = step.s0
        _rollout(nus, step.Z, model.dt, step.drift, step.K, s, w)
        x_traj[0] = step.state
        for k in range(n):
            A, E1 = _increment(s[k], s[k + 1], x_traj[k + 1])
            if not (abs(A) > MIN_AREA and abs(E1) > TAN_DENOMINATOR_TOLERANCE):
                out.bad[b, 0], out.bad[b, 1], out.bad[b, 2] = k, abs(A), E1
                break
            for a in range(4):
                x_traj[k + 1, a] += x_traj[k, a]
        if out.bad[b, 0] >= 0.0:
            out.J[b] = math.inf
            continue
        total = 0.0
        for k in range(n + 1):
            # The state the cost weighs: x~, its tan(a) replaced by the
            # wrapped angle's residual with the angle error.
            x_error[:] = x_traj[k]
            out.slope[b, k] = 1.0
            if model.angle_error:
                tan_a = x_traj[k, 3]
                delta = math.atan(tan_a) - math.atan(tan_desired)
                delta = (delta + 0.5 * math.pi) % math.pi - 0.5 * math.pi
                x_error[3] = tan_desired + slope_desired * delta
                out.slope[b, k] = slope_desired / (1.0 + tan_a * tan_a)
            for a in range(4):
                error[a] = x_error[a] - x_desired[a]
            if k == n:
                for a in range(4):
                    total += model.P[a] * error[a] * error[a]
                    dJ_dx[k, a] = 2.0 * model.P[a] * error[a]
                break
            F = _input_barrier(U[b, k], model.nu_max, dB)
            d[:] = U[b, k]
            if step.reference.size:
                F -= B_reference
                for p in range(m):
                    d[p] -= step.reference[p]
                    F -= d[p] * dB_reference[p]
                    dB[p] -= dB_reference[p]
            for p in range(m):
                F += model.R[p] * d[p] * d[p]
                dJ_dU[k, p] = weight * (2.0 * model.R[p] * d[p] + dB[p])
            for a in range(4):
                F += model.Q[a] * error[a] * error[a]
                dJ_dx[k, a] = 2.0 * model.Q[a] * error[a]
            if step.state_barrier_on:
                F += _barrier_sum(x_error, model, db) - step.b_desired
                for a in range(4):
                    F -= error[a] * step.db_desired[a]
                    dJ_dx[k, a] += db[a] - step.db_desired[a]
            for a in range(4):
                dJ_dx[k, a] *= weight
            total += weight * F
        R_delta = model.R_delta
        if R_delta.size:
            for k in range(n):
                for p in range(m):
                    before = step.previous[p] if k == 0 else U[b, k - 1, p]
                    change = U[b, k, p] - before
                    total += R_delta[p] * change * change
                    dJ_dU[k, p] += 2.0 * R_delta[p] * change
                    if k > 0:
                        dJ_dU[k - 1, p] -= 2.0 * R_delta[p] * change
        if model.angle_error:
            for k in range(n + 1):
                dJ_dx[k, 3] *= out.slope[b, k]
        out.J[b] = total if math.isfinite(total) else math.inf


def _floats(a):
    return np.ascontiguousarray(a, dtype=float)


def horizon_evaluations(U, data, model: HorizonModel, reference):
    """The rollouts and cost terms of ``(B, n, m)`` plans, compiled.

    Args:
        U: ``(B, n, m)`` commands (their free components).
        data: the step's ``OcpData`` (vertices, state, depth, goal, target
            motion, motion map, the goal's barrier terms, the feed-forward,
            the twists measured and applied last, whether relaxed). The
            actuation lag starts from the measured twist, else the one
            applied last, else zero.
        model: the OCP's :class:`HorizonModel`.
        reference: the ``(m,)`` twist R weighs departures from, or None.

    Returns:
        ``(J (B,), x_traj (B, n + 1, 4), s_traj (B, n + 1, N, 2), nus
        (B, n, 6), dJ_dx (B, n + 1, 4), dJ_dU (B, n, m), slopes, errors)``:
        ``slopes[b]`` is plan ``b``'s ``(n + 1,)`` d error_4 / d tan(a) with
        the angle error (else None), ``errors[b]`` why its polygon
        degenerates, or "" (its ``J`` is then ``inf``).
    """
    U = _floats(U)
    B, n, m = U.shape
    N = data.vertices.shape[0]
    zeros = np.zeros(m)
    start = data.measured_twist
    start = data.previous_twist if start is None else start
    b_desired, db_desired = data.desired_barrier
    # C-contiguous float arrays: the kernel's one compiled signature.
    step = _Step(
        _floats(data.vertices).reshape(-1),
        float(data.depth),
        _EMPTY if data.target_motion is None else _floats(data.target_motion).ravel(),
        _EMPTY_MATRIX if data.motion_map is None else _floats(data.motion_map),
        _floats(data.state),
        _floats(data.x_desired),
        float(b_desired),
        _floats(db_desired),
        zeros if start is None else _floats(start),
        np.zeros(6) if data.feed_forward is None else _floats(data.feed_forward),
        _EMPTY if reference is None or not reference.any() else _floats(reference),
        zeros if data.previous_twist is None else _floats(data.previous_twist),
        not data.relaxed,
    )
    out = _Outputs(
        np.empty((B, n, 6)),
        np.empty((B, n + 1, 2 * N)),
        np.empty((B, n + 1, 4)),
        np.empty(B),
        np.empty((B, n + 1, 4)),
        np.empty((B, n, m)),
        np.empty((B, n + 1)),
        np.empty((B, 3)),
        np.empty(2 * N + 12 + 3 * m),
    )
    _evaluate(U, model, step, out)
    errors = [
        ""
        if k < 0
        else (
            f"step {int(k)}: the polygon is degenerate (area {area!r}) or its "
            f"angle is singular (x_1 + x_2 - 2 xbar = {E1!r})"
        )
        for k, area, E1 in out.bad.tolist()
    ]
    slopes = out.slope if model.angle_error else [None] * B
    s_traj = out.s.reshape(B, n + 1, N, 2)
    return out.J, out.x_traj, s_traj, out.nus, out.dJ_dx, out.dJ_dU, slopes, errors
