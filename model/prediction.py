"""The paper's coupled discrete-time prediction model.

Eq. (discrete_time_system) of the paper, one explicit Euler step of the
coupled model (eq. (coupled_dynamics_model))::

    s_{k+1} = s_k + L(s_k) nu_k dt + ds_dt dt
    x_{k+1} = x_k + g(x_k; s_k) nu_k dt + grad_s x~(s_k) ds_dt dt

The vertices ``s`` and the state ``x~`` are propagated side by side, as the
paper does; the target-motion term ``ds_dt`` is held over the horizon and
the depth ``Z`` is constant (the paper's Assumption 1).

Every function takes an optional *vertex motion map* ``K``
(``model.clipped_region.vertex_motion_map``), held over the horizon: the
vertices then move by ``K (L(s) nu + ds_dt)`` instead of ``L(s) nu +
ds_dt``, which is the motion of a polygon a fixed window cuts (its
crossings slide along the window's edges, its corners stay). With
``K = None`` (every vertex a material point) the model is the paper's.

Two families of functions: :func:`euler_step` and :func:`rollout` are
scalar-generic (float, ``AutoDiffXd``, ``Expression``), for analysis; the
float-only :func:`vertex_rollout` and :func:`euler_step_jacobians` are
vectorised over a horizon and give the NMPC the closed-form Jacobians of
the step (for an adjoint gradient and a Gauss-Newton Hessian).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from model._validation import as_points, check_depth
from model.interaction import stacked_interaction_matrix
from model.polygon import (
    MIN_AREA,
    TAN_DENOMINATOR_TOLERANCE,
    feature_interaction_matrix,
    paper_feature_interaction_matrix,
    polygon_state_gradient,
)

__all__ = [
    "euler_step",
    "rollout",
    "vertex_rollout",
    "state_increments",
    "StepJacobians",
    "euler_step_jacobians",
]


def _feature_matrix(g_form):
    if g_form == "exact":
        return feature_interaction_matrix
    if g_form == "paper":
        return paper_feature_interaction_matrix
    raise ValueError(f"g_form must be 'exact' or 'paper', got {g_form!r}")


def _check_motion_map(motion_map, N):
    if motion_map is None:
        return None
    K = np.asarray(motion_map, dtype=float)
    if K.shape != (2 * N, 2 * N) or not np.all(np.isfinite(K)):
        raise ValueError(
            f"motion_map must be a finite ({2 * N}, {2 * N}) array for {N} "
            f"vertices, got shape {K.shape}"
        )
    return K


def euler_step(s, x_tilde, nu, Z, dt, ds_dt=None, g_form="exact", motion_map=None):
    """One Euler step of the coupled model.

    Args:
        s: ``(N, 2)`` vertices at step k, normalized.
        x_tilde: ``(4,)`` polygon state at step k.
        nu: ``(6,)`` camera twist in C [m/s, rad/s].
        Z: depth [m], positive.
        dt: step [s], positive.
        ds_dt: ``(N, 2)`` target motion on the image plane [1/s], or None.
        g_form: ``"exact"`` or ``"paper"`` (row 3 as printed).
        motion_map: ``(2N, 2N)`` vertex motion map ``K``, or None.

    Returns:
        ``(s_next, x_next)``.
    """
    s = as_points(s, min_count=3)
    check_depth(Z)
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    K = _check_motion_map(motion_map, s.shape[0])
    nu = np.asarray(nu)
    if ds_dt is not None:
        ds_dt = as_points(ds_dt, name="ds_dt", min_count=s.shape[0])
    if K is None:
        # The paper's model, with g in closed form.
        g = _feature_matrix(g_form)(s, Z)
        s_dot = (stacked_interaction_matrix(s, Z) @ nu).reshape(s.shape)
        x_dot = g @ nu
        if ds_dt is not None:
            s_dot = s_dot + ds_dt
            x_dot = x_dot + polygon_state_gradient(s) @ ds_dt.reshape(-1)
        return s + s_dot * dt, np.asarray(x_tilde) + x_dot * dt
    # The clipped polygon: x~dot = grad_s x~ K (L nu + ds_dt).
    w = stacked_interaction_matrix(s, Z) @ nu
    if ds_dt is not None:
        w = w + ds_dt.reshape(-1)
    G = polygon_state_gradient(s)
    v = K @ w
    x_dot = G @ v
    if _feature_matrix(g_form) is paper_feature_interaction_matrix:
        # Row 3 as printed acts on the twist; the drift enters by the chain
        # rule through the motion map.
        drift = 0.0 if ds_dt is None else G[2] @ (K @ ds_dt.reshape(-1))
        x_dot[2] = paper_feature_interaction_matrix(s, Z)[2] @ nu + drift
    return s + v.reshape(s.shape) * dt, np.asarray(x_tilde) + x_dot * dt


def rollout(s, x_tilde, nus, Z, dt, ds_dt=None, g_form="exact", motion_map=None):
    """Predicts over a horizon of twists.

    Args:
        nus: ``(n, 6)`` camera twists, one a step.
        The others as :func:`euler_step`.

    Returns:
        ``(s_traj, x_traj)`` of shapes ``(n + 1, N, 2)`` and ``(n + 1, 4)``,
        starting with the given ``s`` and ``x_tilde``.
    """
    s = as_points(s, min_count=3)
    nus = np.asarray(nus)
    if nus.ndim != 2 or nus.shape[1] != 6:
        raise ValueError(f"nus must be (n, 6), got shape {nus.shape}")
    s_traj, x_traj = [s], [np.asarray(x_tilde)]
    for nu in nus:
        s_next, x_next = euler_step(
            s_traj[-1], x_traj[-1], nu, Z, dt, ds_dt, g_form, motion_map
        )
        s_traj.append(s_next)
        x_traj.append(x_next)
    return np.array(s_traj), np.array(x_traj)


def vertex_rollout(s, nus, Z, dt, ds_dt=None, motion_map=None):
    """The vertex half of :func:`rollout`, float and fast.

    The vertices do not depend on ``x~``, so they are propagated alone;
    :func:`state_increments` then gives every step's ``x~`` increment at
    once.

    Args:
        s: ``(N, 2)`` vertices, normalized.
        nus: ``(n, 6)`` camera twists [m/s, rad/s].
        Z: depth [m]; dt: step [s]; ds_dt: ``(N, 2)`` [1/s] or None.
        motion_map: ``(2N, 2N)`` vertex motion map, or None.

    Returns:
        ``(n + 1, N, 2)`` vertices, starting with ``s``.
    """
    s = np.asarray(s, dtype=float)
    nus = np.asarray(nus, dtype=float)
    n = nus.shape[0]
    M = _check_motion_map(motion_map, s.shape[0])
    xs = np.empty((n + 1, s.shape[0]))
    ys = np.empty((n + 1, s.shape[0]))
    xs[0], ys[0] = s[:, 0], s[:, 1]
    drift = np.zeros_like(s) if ds_dt is None else np.asarray(ds_dt, dtype=float)
    # Per step: x += dt (a x + wx x y - wy x^2 + wz y + b_x), and likewise y,
    # with a = vz / Z, b_x = -vx / Z - wy + drift_x, b_y = -vy / Z + wx + drift_y.
    a = nus[:, 2] / Z * dt
    wx, wy, wz = nus[:, 3] * dt, nus[:, 4] * dt, nus[:, 5] * dt
    b_x = (-nus[:, 0] / Z - nus[:, 4])[:, None] * dt + drift[:, 0] * dt
    b_y = (-nus[:, 1] / Z + nus[:, 3])[:, None] * dt + drift[:, 1] * dt
    for k in range(n):
        x, y = xs[k], ys[k]
        xy = x * y
        step_x = a[k] * x + wx[k] * xy - wy[k] * x * x + wz[k] * y + b_x[k]
        step_y = a[k] * y - wy[k] * xy + wx[k] * y * y - wz[k] * x + b_y[k]
        if M is not None:
            moved = M @ np.stack([step_x, step_y], axis=1).reshape(-1)
            step_x, step_y = moved[0::2], moved[1::2]
        xs[k + 1] = x + step_x
        ys[k + 1] = y + step_y
    return np.stack([xs, ys], axis=-1)


def _polygon_terms(s):
    """Area, angle terms and their gradients for a ``(K, N, 2)`` batch."""
    K, N, _ = s.shape
    x, y = s[..., 0], s[..., 1]
    x_next, y_next = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    x_prev, y_prev = np.roll(x, 1, axis=1), np.roll(y, 1, axis=1)
    cross = x * y_next - x_next * y
    A = 0.5 * np.sum(cross, axis=1)
    c = np.full(N, -2.0 / N)
    c[:2] += 1.0
    E1, E2 = x @ c, y @ c
    bad = (np.abs(A) <= MIN_AREA) | (np.abs(E1) <= TAN_DENOMINATOR_TOLERANCE)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ValueError(
            f"step {k}: the polygon is degenerate (area {abs(A[k])!r}) or its "
            f"angle is singular (x_1 + x_2 - 2 xbar = {E1[k]!r})"
        )
    grad_A = 0.5 * np.stack([y_next - y_prev, x_prev - x_next], axis=-1)
    return A, grad_A, c, E1, E2, cross


def _paper_row_3(s, cross, Z):
    """Row 3 of g as printed, ``(K, 6)``."""
    x, y = s[..., 0], s[..., 1]
    S_x = np.sum((x + np.roll(x, -1, axis=1)) * cross, axis=1)
    S_y = np.sum((y + np.roll(y, -1, axis=1)) * cross, axis=1)
    row = np.zeros((s.shape[0], 6))
    row[:, 2] = 2.0 / Z
    row[:, 3] = 9.0 * S_y
    row[:, 4] = -9.0 * S_x
    return row


def state_increments(s_traj, nus, Z, dt, ds_dt=None, g_form="exact", motion_map=None):
    """The x~ increments ``x~_{k+1} - x~_k`` along a vertex trajectory.

    For the exact g, ``x~_{k+1} - x~_k = grad_s x~(s_k) (s_{k+1} - s_k)``
    (the chain rule that defines g, and the Euler step of the vertices);
    ``g_form="paper"`` replaces row 3 by the printed one.

    Args:
        s_traj: ``(n + 1, N, 2)`` from :func:`vertex_rollout`.
        nus, Z, dt, ds_dt, motion_map: as :func:`vertex_rollout`.

    Returns:
        ``(n, 4)``.

    Raises:
        ValueError: for a degenerate polygon or a singular angle.
    """
    _feature_matrix(g_form)
    s = s_traj[:-1]
    delta = s_traj[1:] - s
    N = s.shape[1]
    A, grad_A, c, E1, E2, cross = _polygon_terms(s)
    dx, dy = delta[..., 0], delta[..., 1]
    increments = np.empty((s.shape[0], 4))
    increments[:, 0] = np.sum(dx, axis=1) / N
    increments[:, 1] = np.sum(dy, axis=1) / N
    increments[:, 2] = np.einsum("kna,kna->k", grad_A, delta) / A
    increments[:, 3] = (dy @ c - E2 / E1 * (dx @ c)) / E1
    if g_form == "paper":
        row = _paper_row_3(s, cross, Z)
        drift = 0.0
        if ds_dt is not None:
            moved = np.asarray(ds_dt, dtype=float).reshape(-1)
            M = _check_motion_map(motion_map, N)
            if M is not None:
                moved = M @ moved
            drift = np.einsum("kna,na->k", grad_A, moved.reshape(N, 2)) / A
        increments[:, 2] = dt * (np.einsum("ki,ki->k", row, np.asarray(nus)) + drift)
    return increments


class StepJacobians(NamedTuple):
    """One Euler step and its Jacobians, for a batch of ``K`` steps.

    The step's Jacobian w.r.t. ``x~`` is the identity. Vertex vectors are
    ordered ``[x_1, y_1, x_2, ...]``.
    """

    s_next: np.ndarray  # (K, N, 2) next vertices [normalized].
    x_increment: np.ndarray  # (K, 4) x~_{k+1} - x~_k.
    ds_ds: np.ndarray  # (K, 2N, 2N) d s_{k+1} / d s_k.
    dx_ds: np.ndarray  # (K, 4, 2N) d x~_{k+1} / d s_k.
    ds_dnu: np.ndarray  # (K, 2N, 6) d s_{k+1} / d nu_k [s/m, s/rad].
    dx_dnu: np.ndarray  # (K, 4, 6) d x~_{k+1} / d nu_k = g dt.


def euler_step_jacobians(s, nu, Z, dt, ds_dt=None, g_form="exact", motion_map=None):
    """:func:`euler_step` and its closed-form Jacobians, vectorised.

    With the vertex velocity ``v = K (L(s) nu + ds_dt)`` (``K = I`` without a
    motion map), the exact ``x~`` dynamics are ``x~dot = grad_s x~(s) v``
    (the chain rule that defines g), so ``d x~dot / d s = (d grad_s x~ /
    d s) v + grad_s x~ (d v / d s)``; the Hessians of ``log(sigma)`` and
    ``tan(a) = E2 / E1`` contract with ``v`` in O(N). ``g_form="paper"``
    replaces row 3 by the printed one (see
    :func:`model.polygon.paper_feature_interaction_matrix`).

    Args:
        s: ``(K, N, 2)`` (or ``(N, 2)``) vertices, float.
        nu: ``(K, 6)`` (or ``(6,)``) twists [m/s, rad/s].
        Z: depth [m]; dt: step [s]; ds_dt: ``(N, 2)`` [1/s] or None.
        g_form: ``"exact"`` or ``"paper"``.
        motion_map: ``(2N, 2N)`` vertex motion map, or None.

    Returns:
        :class:`StepJacobians` (with a leading ``K`` axis, also for one
        step).

    Raises:
        ValueError: for a degenerate polygon or a singular angle at any
            step (as :func:`model.polygon.polygon_state`).
    """
    _feature_matrix(g_form)
    s = np.asarray(s, dtype=float).reshape(-1, *np.shape(s)[-2:])
    nu = np.asarray(nu, dtype=float).reshape(-1, 6)
    K, N, _ = s.shape
    M = _check_motion_map(motion_map, N)
    x, y = s[..., 0], s[..., 1]
    vz, wx, wy, wz = (nu[:, i, None] for i in (2, 3, 4, 5))
    inverse_Z = 1.0 / Z
    drift = np.zeros((N, 2)) if ds_dt is None else np.asarray(ds_dt, dtype=float)

    # Point interaction matrices, rows [x_1, y_1, x_2, ...] (interaction.py).
    L = np.empty((K, N, 2, 6))
    ones, zeros = np.full_like(x, inverse_Z), np.zeros_like(x)
    L[:, :, 0] = np.stack([-ones, zeros, x * inverse_Z, x * y, -(1 + x * x), y], -1)
    L[:, :, 1] = np.stack([zeros, -ones, y * inverse_Z, 1 + y * y, -x * y, -x], -1)
    L = L.reshape(K, 2 * N, 6)
    w = np.einsum("kji,ki->kj", L, nu) + drift.reshape(-1)
    # d w_j / d s_j: the material flow's Jacobian, block diagonal.
    dw = np.zeros((K, N, 2, N, 2))
    j = np.arange(N)
    dw[:, j, 0, j, 0] = vz * inverse_Z + y * wx - 2 * x * wy
    dw[:, j, 0, j, 1] = x * wx + wz
    dw[:, j, 1, j, 0] = -y * wy - wz
    dw[:, j, 1, j, 1] = vz * inverse_Z + 2 * y * wx - x * wy
    dw = dw.reshape(K, 2 * N, 2 * N)
    if M is None:
        v, dv, B = w, dw, L
    else:
        v, dv, B = w @ M.T, M @ dw, M @ L
    v_points = v.reshape(K, N, 2)

    # grad_s x~ (polygon.polygon_state_gradient), as (K, 4, N, 2).
    A, grad_A, c, E1, E2, cross = _polygon_terms(s)
    x_next, y_next = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    x_prev, y_prev = np.roll(x, 1, axis=1), np.roll(y, 1, axis=1)
    T = E2 / E1
    G = np.zeros((K, 4, N, 2))
    G[:, 0, :, 0] = 1.0 / N
    G[:, 1, :, 1] = 1.0 / N
    G[:, 2] = grad_A / A[:, None, None]
    G[:, 3, :, 0] = -(T / E1)[:, None] * c
    G[:, 3, :, 1] = c / E1[:, None]
    G = G.reshape(K, 4, 2 * N)

    def log_area_hessian_times(u):
        # H_logA u = H_A u / A - grad_A (grad_A . u) / A^2, H_A bilinear.
        u_x, u_y = u[..., 0], u[..., 1]
        H_A_u = 0.5 * np.stack(
            [
                np.roll(u_y, -1, axis=1) - np.roll(u_y, 1, axis=1),
                np.roll(u_x, 1, axis=1) - np.roll(u_x, -1, axis=1),
            ],
            axis=-1,
        )
        grad_A_u = np.einsum("kna,kna->k", grad_A, u)
        return H_A_u / A[:, None, None] - grad_A * (grad_A_u / A**2)[:, None, None]

    # (d grad_s x~ / d s) v, row by row; rows 1 and 2 are constant.
    dGv = np.zeros((K, 4, N, 2))
    dGv[:, 2] = log_area_hessian_times(v_points)
    c_vx, c_vy = v_points[..., 0] @ c, v_points[..., 1] @ c
    dGv[:, 3, :, 0] = ((-c_vy + 2 * T * c_vx) / E1**2)[:, None] * c
    dGv[:, 3, :, 1] = (-c_vx / E1**2)[:, None] * c
    dx_ds = dGv.reshape(K, 4, 2 * N) + G @ dv

    x_dot = np.einsum("krj,kj->kr", G, v)
    g = G @ B
    if g_form == "paper":
        # Row 3 as printed: [0, 0, 2/Z, 9 S_y, -9 S_x, 0] + grad log A ds_dt.
        cross_prev = np.roll(cross, 1, axis=1)
        dS_x = np.stack(
            [
                cross + cross_prev + (x + x_next) * y_next - (x_prev + x) * y_prev,
                -(x + x_next) * x_next + (x_prev + x) * x_prev,
            ],
            axis=-1,
        )
        dS_y = np.stack(
            [
                (y + y_next) * y_next - (y_prev + y) * y_prev,
                cross + cross_prev - (y + y_next) * x_next + (y_prev + y) * x_prev,
            ],
            axis=-1,
        )
        g[:, 2] = _paper_row_3(s, cross, Z)
        moved_drift = drift.reshape(-1) if M is None else M @ drift.reshape(-1)
        drift_k = np.broadcast_to(moved_drift.reshape(N, 2), (K, N, 2))
        x_dot[:, 2] = np.einsum("ki,ki->k", g[:, 2], nu) + G[:, 2] @ moved_drift
        dx_ds[:, 2] = (
            9.0 * wx * dS_y.reshape(K, 2 * N)
            - 9.0 * wy * dS_x.reshape(K, 2 * N)
            + log_area_hessian_times(drift_k).reshape(K, 2 * N)
        )

    return StepJacobians(
        s_next=s + dt * v_points,
        x_increment=dt * x_dot,
        ds_ds=np.eye(2 * N) + dt * dv,
        dx_ds=dt * dx_ds,
        ds_dnu=dt * B,
        dx_dnu=dt * g,
    )
