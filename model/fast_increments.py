"""The float fast path of the ``x~`` prediction: increments and Jacobians.

Along a vertex trajectory of :func:`model.fast_prediction.vertex_rollout`,
the ``x~`` increments of the coupled model
(:func:`model.prediction.euler_step`) and their closed-form Jacobians, and
one Euler step with its Jacobians (:func:`euler_step_jacobians`),
vectorised, for the NMPC's adjoint gradient and Gauss-Newton Hessian.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from model._validation import check_fast_depth, check_motion_map
from model.fast_prediction import _as_complex
from model.polygon import MIN_AREA, TAN_DENOMINATOR_TOLERANCE, select_feature_matrix

__all__ = [
    "state_increments",
    "checked_state_increments",
    "checked_state_increments_and_terms",
    "IncrementTerms",
    "IncrementJacobians",
    "state_increment_jacobians",
    "StepJacobians",
    "euler_step_jacobians",
]


@functools.lru_cache(maxsize=64)
def _neighbours(N):
    """The next and previous vertices' indices and the weights ``c`` of
    ``E1 = c . x`` (``c_j = [j < 2] - 2 / N``), float and complex,
    read-only."""
    index = np.arange(N)
    c = np.full(N, -2.0 / N)
    c[:2] += 1.0
    arrays = (np.roll(index, -1), np.roll(index, 1), c, c.astype(complex))
    for array in arrays:
        array.flags.writeable = False
    return arrays


def _polygon_terms(s):
    """Area, angle terms and their gradients for a ``(K, N, 2)`` batch."""
    K, N, _ = s.shape
    next_, previous, c, _ = _neighbours(N)
    x, y = s[..., 0], s[..., 1]
    x_next, y_next = x[:, next_], y[:, next_]
    x_prev, y_prev = x[:, previous], y[:, previous]
    cross = x * y_next - x_next * y
    A = 0.5 * np.sum(cross, axis=1)
    E1, E2 = x @ c, y @ c
    _check_polygons(A, E1)
    grad_A = 0.5 * np.stack([y_next - y_prev, x_prev - x_next], axis=-1)
    return A, grad_A, c, E1, E2, cross


def _check_polygons(A, E1):
    """Raises for a degenerate polygon or a singular angle at any step."""
    if abs(A).min() > MIN_AREA and abs(E1).min() > TAN_DENOMINATOR_TOLERANCE:
        return
    bad = (np.abs(A) <= MIN_AREA) | (np.abs(E1) <= TAN_DENOMINATOR_TOLERANCE)
    if np.any(bad):
        # Steps along the last axis (a stack of trajectories before it).
        k = int(np.argmax(bad.reshape(-1)))
        area, E1_k = abs(A.reshape(-1)[k]), E1.reshape(-1)[k]
        raise ValueError(
            f"step {k % bad.shape[-1]}: the polygon is degenerate (area "
            f"{area!r}) or its angle is singular (x_1 + x_2 - 2 xbar = {E1_k!r})"
        )


def _paper_row_3(s, cross, Z):
    """Row 3 of g as printed, ``(K, 6)``."""
    next_ = _neighbours(s.shape[1])[0]
    x, y = s[..., 0], s[..., 1]
    S_x = np.sum((x + x[:, next_]) * cross, axis=1)
    S_y = np.sum((y + y[:, next_]) * cross, axis=1)
    row = np.zeros((s.shape[0], 6))
    row[:, 2] = 2.0 / Z
    row[:, 3] = 9.0 * S_y
    row[:, 4] = -9.0 * S_x
    return row


class IncrementTerms(NamedTuple):
    """The exact increments along ``(..., n + 1, N)`` complex vertices and
    the intermediates their Jacobians take (:func:`_increment_terms`)."""

    increments: np.ndarray  # (..., n, 4)
    delta: np.ndarray  # (..., n, N) complex s_{k+1} - s_k
    A: np.ndarray  # (..., n) areas
    E1: np.ndarray  # (..., n) x_1 + x_2 - 2 xbar
    T: np.ndarray  # (..., n) tan(a)
    epsilon: np.ndarray  # (..., n) complex c . delta
    area_gradient: np.ndarray  # (..., n, N) complex
    log_area_change: np.ndarray  # (..., n)

    def plan(self, b: int) -> IncrementTerms:
        """The terms of plan ``b`` of a stack (views)."""
        return IncrementTerms(*(value[b] for value in self))


def _increment_terms(z) -> IncrementTerms:
    """The exact g's x~ increments along ``(..., n + 1, N)`` complex
    vertices, ``(..., n, 4)``, with their intermediates."""
    zs, delta = z[..., :-1, :], z[..., 1:, :] - z[..., :-1, :]
    N = zs.shape[-1]
    next_, previous, _, c_complex = _neighbours(N)
    z_next = zs[..., next_]
    A = 0.5 * (zs.conj() * z_next).imag.sum(axis=-1)
    E = zs @ c_complex
    E1 = E.real
    _check_polygons(A, E1)
    T = E.imag / E1
    epsilon = delta @ c_complex
    # d A = Re(conj(a) . dz) with a = -i (z_{j+1} - z_{j-1}) / 2.
    area_gradient = -0.5j * (z_next - zs[..., previous])
    log_area_change = (area_gradient.conj() * delta).real.sum(axis=-1) / A
    increments = np.empty((*zs.shape[:-1], 4))
    increments[..., :2] = (delta.sum(axis=-1) / N)[..., None].view(np.float64)
    increments[..., 2] = log_area_change
    increments[..., 3] = (epsilon.imag - T * epsilon.real) / E1
    return IncrementTerms(
        increments, delta, A, E1, T, epsilon, area_gradient, log_area_change
    )


def _increment_jacobians(terms: IncrementTerms):
    """The derivatives of one trajectory's increments (``(n, 4)``) w.r.t.
    ``s_k`` and ``s_{k+1}`` as ``(n, 4, N)`` complex functionals, from
    their :class:`IncrementTerms`."""
    delta, A, E1, T = terms.delta, terms.A, terms.E1, terms.T
    n, N = delta.shape
    next_, previous, c, _ = _neighbours(N)
    epsilon = terms.epsilon
    # Row 4: the increment (eps_2 - T eps_1) / E1 with eps = c . delta.
    by_next = np.empty((n, 4, N), dtype=complex)
    by_next[:, 0] = 1.0 / N
    by_next[:, 1] = 1j / N
    by_next[:, 2] = terms.area_gradient / A[:, None]
    by_next[:, 3] = ((-T + 1j) / E1)[:, None] * c
    # d/d s_k with delta held: the Hessians of A and of E2 / E1 along delta.
    by_s = -by_next
    by_s[:, 2] += (0.5j / A)[:, None] * (
        delta[:, previous] - delta[:, next_]
    ) - terms.log_area_change[:, None] * by_next[:, 2]
    row = (2.0 * T * epsilon.real - epsilon.imag) - 1j * epsilon.real
    by_s[:, 3] += (row / (E1 * E1))[:, None] * c
    return by_s, by_next


def _exact_increments(z, jacobians):
    """The exact g's x~ increments along ``(..., n + 1, N)`` complex
    vertices, ``(..., n, 4)``, and with ``jacobians`` (one trajectory,
    ``(n + 1, N)``) their derivatives w.r.t. ``s_k`` and ``s_{k+1}`` as
    ``(n, 4, N)`` complex functionals (else None)."""
    terms = _increment_terms(z)
    if not jacobians:
        return terms.increments, None, None
    return (terms.increments, *_increment_jacobians(terms))


def _paper_log_area_increment(s, nus, Z, dt, ds_dt, motion_map):
    """Row 3 as printed: the log-area increment at ``(n, N, 2)`` vertices."""
    N = s.shape[1]
    A, grad_A, _, _, _, cross = _polygon_terms(s)
    row = _paper_row_3(s, cross, Z)
    drift = 0.0
    if ds_dt is not None:
        moved = np.asarray(ds_dt, dtype=float).reshape(-1)
        M = check_motion_map(motion_map, N)
        if M is not None:
            moved = M @ moved
        drift = np.einsum("kna,na->k", grad_A, moved.reshape(N, 2)) / A
    return dt * (np.einsum("ki,ki->k", row, np.asarray(nus)) + drift)


def state_increments(s_traj, nus, Z, dt, ds_dt=None, g_form="exact", motion_map=None):
    """The x~ increments ``x~_{k+1} - x~_k`` along a vertex trajectory.

    For the exact g, ``x~_{k+1} - x~_k = grad_s x~(s_k) (s_{k+1} - s_k)``
    (the chain rule that defines g, and the Euler step of the vertices);
    ``g_form="paper"`` replaces row 3 by the printed one.

    Args:
        s_traj: ``(n + 1, N, 2)`` from
            :func:`model.fast_prediction.vertex_rollout`.
        nus, Z, dt, ds_dt, motion_map: as
            :func:`model.fast_prediction.vertex_rollout`.

    Returns:
        ``(n, 4)``.

    Raises:
        ValueError: for a degenerate polygon or a singular angle.
    """
    select_feature_matrix(g_form)
    check_fast_depth(Z)
    return checked_state_increments(s_traj, nus, Z, dt, ds_dt, g_form, motion_map)


def checked_state_increments(
    s_traj, nus, Z, dt, ds_dt=None, g_form="exact", motion_map=None
):
    """:func:`state_increments` of inputs already checked (``g_form`` a
    known form, ``Z`` a float in ``DEPTH_RANGE``), as the NMPC's data are
    once a control step. The same arithmetic, without the checks.

    Raises:
        ValueError: for a degenerate polygon or a singular angle.
    """
    increments = _exact_increments(_as_complex(s_traj), jacobians=False)[0]
    if g_form == "paper":
        increments[:, 2] = _paper_log_area_increment(
            np.asarray(s_traj, dtype=float)[:-1], nus, Z, dt, ds_dt, motion_map
        )
    return increments


def checked_state_increments_and_terms(
    s_traj, nus, Z, dt, ds_dt=None, g_form="exact", motion_map=None
):
    """:func:`checked_state_increments` and, for the exact g, the
    :class:`IncrementTerms` that :func:`state_increment_jacobians` can
    take instead of recomputing them (None for ``g_form="paper"``)."""
    if g_form != "exact":
        return checked_state_increments(
            s_traj, nus, Z, dt, ds_dt, g_form, motion_map
        ), None
    terms = _increment_terms(_as_complex(s_traj))
    return terms.increments, terms


class IncrementJacobians(NamedTuple):
    """The x~ increments along a vertex trajectory and their Jacobians.

    ``x~_{k+1} - x~_k`` is a function of ``s_k``, ``s_{k+1}`` and ``nu_k``
    (the latter only through row 3 as printed). Vertex vectors are ordered
    ``[x_1, y_1, x_2, ...]``.
    """

    x_increment: np.ndarray  # (n, 4) x~_{k+1} - x~_k.
    d_s: np.ndarray  # (n, 4, 2N) d (x~_{k+1} - x~_k) / d s_k.
    d_s_next: np.ndarray  # (n, 4, 2N) d (x~_{k+1} - x~_k) / d s_{k+1}.
    d_nu: np.ndarray | None  # (n, 4, 6) d (x~_{k+1} - x~_k) / d nu_k; None: 0.


def state_increment_jacobians(
    s_traj, nus, Z, dt, ds_dt=None, g_form="exact", motion_map=None, terms=None
):
    """:func:`state_increments` and their closed-form Jacobians.

    The exact increment is ``grad_s x~(s_k) (s_{k+1} - s_k)``: its
    derivative w.r.t. ``s_{k+1}`` is ``grad_s x~(s_k)``, and w.r.t. ``s_k``
    the Hessians of ``log(sigma)`` and ``tan(a)`` along the step, less
    ``grad_s x~(s_k)``. With
    :func:`model.fast_prediction.vertex_sensitivities` they give the
    states' derivatives w.r.t. the twists. ``g_form="paper"`` takes row 3
    from :func:`euler_step_jacobians`.

    Args:
        s_traj, nus, Z, dt, ds_dt, g_form, motion_map: as
            :func:`state_increments`.
        terms: for the exact g, the trajectory's :class:`IncrementTerms`
            from :func:`checked_state_increments_and_terms` (its
            increments and intermediates, which are then not recomputed),
            or None.

    Returns:
        :class:`IncrementJacobians`.

    Raises:
        ValueError: for a degenerate polygon or a singular angle.
    """
    select_feature_matrix(g_form)
    check_fast_depth(Z)
    if terms is None or g_form != "exact":
        terms = _increment_terms(_as_complex(s_traj))
    increments = terms.increments.copy()
    by_s, by_next = _increment_jacobians(terms)
    d_s, d_s_next = by_s.view(np.float64), by_next.view(np.float64)
    d_nu = None
    if g_form == "paper":
        s = np.asarray(s_traj, dtype=float)
        jac = euler_step_jacobians(s[:-1], nus, Z, dt, ds_dt, g_form, motion_map)
        increments[:, 2] = jac.x_increment[:, 2]
        d_s[:, 2] = jac.dx_ds[:, 2]
        d_s_next[:, 2] = 0.0
        d_nu = np.zeros((increments.shape[0], 4, 6))
        d_nu[:, 2] = jac.dx_dnu[:, 2]
    return IncrementJacobians(increments, d_s, d_s_next, d_nu)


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
    """:func:`model.prediction.euler_step` and its Jacobians, vectorised.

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
        Z: depth [m], finite, in ``DEPTH_RANGE`` (else ``ValueError``);
            dt: step [s]; ds_dt: ``(N, 2)`` [1/s] or None.
        g_form: ``"exact"`` or ``"paper"``.
        motion_map: ``(2N, 2N)`` vertex motion map, or None.

    Returns:
        :class:`StepJacobians` (with a leading ``K`` axis, also for one
        step).

    Raises:
        ValueError: for a degenerate polygon or a singular angle at any
            step (as :func:`model.polygon.polygon_state`).
    """
    select_feature_matrix(g_form)
    check_fast_depth(Z)
    s = np.asarray(s, dtype=float).reshape(-1, *np.shape(s)[-2:])
    nu = np.asarray(nu, dtype=float).reshape(-1, 6)
    K, N, _ = s.shape
    M = check_motion_map(motion_map, N)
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
    next_, previous, _, _ = _neighbours(N)
    x_next, y_next = x[:, next_], y[:, next_]
    x_prev, y_prev = x[:, previous], y[:, previous]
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
                u_y[:, next_] - u_y[:, previous],
                u_x[:, previous] - u_x[:, next_],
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
        cross_prev = cross[:, previous]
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
