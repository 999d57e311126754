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

import functools
from typing import NamedTuple

import numpy as np

from model._validation import DEPTH_RANGE, as_points, check_depth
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
    "vertex_sensitivities",
    "IncrementJacobians",
    "state_increment_jacobians",
    "StepJacobians",
    "euler_step_jacobians",
    "MAX_CLOSED_FORM_RATE",
]


def _check_fast_depth(Z):
    """:func:`check_depth` for the float-only functions, cheap for a float
    in range (they run in the NMPC's inner loop)."""
    if not (isinstance(Z, float) and DEPTH_RANGE[0] <= Z <= DEPTH_RANGE[1]):
        check_depth(Z)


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


# ------------------------------------------------------ vectorised, float
#
# The float functions hold the image plane as the complex plane: a vertex
# is z = x + i y (an (N, 2) float array's complex view), and the point flow
# of a twist is
#
#     z' = z (phi + wx y - wy x) + beta + ds_dt,
#     phi = vz / Z - i wz,  beta = -(vx + i vy) / Z - wy + i wx,
#
# the interaction matrix's rows in one complex product. With wx = wy = 0
# (a level camera, dof 4) the flow is affine in the vertices, a scaling and
# rotation plus a translation, and the Euler step is
# z_{k+1} = lambda_k z_k + dt (beta_k + ds_dt), lambda_k = 1 + dt phi_k.
# A real-linear function of the vertices, f(s) = sum_j (a_j x_j + b_j y_j),
# is held as the complex vector a_j + i b_j, whose float view is its
# gradient in the order [x_1, y_1, x_2, ...].

# The largest |dt phi| of the closed-form rollout of the affine flow: its
# products of lambda_k stay within [0.5^n, 1.5^n], far from underflow.
MAX_CLOSED_FORM_RATE = 0.5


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


@functools.lru_cache(maxsize=64)
def _lower_triangle(n):
    """``(n, n)`` ones where ``k >= j``: ``s_{k+1}`` depends on ``nu_j``."""
    mask = np.tri(n)
    mask.flags.writeable = False
    return mask


def _as_complex(points):
    """``(..., N, 2)`` float points as ``(..., N)`` complex ``x + i y``."""
    return np.ascontiguousarray(points, dtype=float).view(np.complex128)[..., 0]


def _as_points(z):
    """``(..., N)`` complex vertices as ``(..., N, 2)`` float points."""
    return np.ascontiguousarray(z)[..., None].view(np.float64)


@functools.lru_cache(maxsize=32)
def _flow_matrix(Z, dt):
    """The ``(6, 4)`` map from a twist to ``[dt phi, dt beta]`` as pairs of
    floats (real and imaginary parts), read-only."""
    scale = dt / Z
    matrix = np.array(
        [
            [0.0, 0.0, -scale, 0.0],
            [0.0, 0.0, 0.0, -scale],
            [scale, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, dt],
            [0.0, 0.0, -dt, 0.0],
            [0.0, -dt, 0.0, 0.0],
        ]
    )
    matrix.flags.writeable = False
    return matrix


def _flow_terms(nus, Z, dt):
    """``dt phi`` and ``dt beta`` (``(n,)`` complex, see above) of
    ``(n, 6)`` twists, and whether the flow is affine (wx = wy = 0)."""
    rate, step = (nus @ _flow_matrix(Z, dt)).view(np.complex128).T
    return rate, step, not nus[:, 3:5].any()


def _closed_form_products(rate):
    """``prod_{i <= k} (1 + dt phi_i)`` for every k, or None when a step
    is too large for the closed form (:data:`MAX_CLOSED_FORM_RATE`)."""
    if not abs(rate).max() <= MAX_CLOSED_FORM_RATE:
        return None
    return (1.0 + rate).cumprod()


def _step_matrices(rate, nus, z, dt, K):
    """``d s_{k+1} / d s_k = I + K dt D_k``, ``(n, 2N, 2N)``, with ``D_k``
    the point flow's (block diagonal) Jacobian at the ``(n, N)`` vertices
    ``z`` (``K = I`` for None)."""
    n, N = z.shape
    x, y = z.real, z.imag
    a, wz = rate.real[:, None], -rate.imag[:, None]
    wx, wy = dt * nus[:, 3, None], dt * nus[:, 4, None]
    D = np.zeros((n, N, 2, N, 2))
    j = np.arange(N)
    D[:, j, 0, j, 0] = a + y * wx - 2.0 * x * wy
    D[:, j, 0, j, 1] = x * wx + wz
    D[:, j, 1, j, 0] = -y * wy - wz
    D[:, j, 1, j, 1] = a + 2.0 * y * wx - x * wy
    D = D.reshape(n, 2 * N, 2 * N)
    if K is not None:
        D = K @ D
    return np.eye(2 * N) + D


def _complex_rollout(z0, nus, Z, dt, drift, K):
    """The ``(n + 1, N)`` complex vertices of :func:`vertex_rollout`."""
    n, N = nus.shape[0], z0.size
    rate, step, affine = _flow_terms(nus, Z, dt)
    # dt (beta_k + ds_dt), (n, N) or (n, 1).
    offset = step[:, None] if drift is None else step[:, None] + dt * drift
    z = np.empty((n + 1, N), dtype=complex)
    z[0] = z0
    products = _closed_form_products(rate) if affine and K is None else None
    if products is not None:
        # z_{k+1} = P_k (z_0 + sum_{i <= k} offset_i / P_i), with
        # P_k = prod_{i <= k} lambda_i.
        z[1:] = products[:, None] * (z0 + (offset / products[:, None]).cumsum(axis=0))
        return z
    offset = np.broadcast_to(offset, (n, N))
    if affine:
        # s_{k+1} = M_k s_k + K offset_k, on the float view of z.
        M = _step_matrices(rate, nus, np.zeros((n, N)), dt, K)
        c = np.ascontiguousarray(offset).view(np.float64)
        if K is not None:
            c = c @ K.T
        s = z.view(np.float64)
        for k in range(n):
            s[k + 1] = M[k] @ s[k] + c[k]
        return z
    wx, wy = dt * nus[:, 3], dt * nus[:, 4]
    for k in range(n):
        zk = z[k]
        w = zk * (rate[k] + (wx[k] * zk.imag - wy[k] * zk.real)) + offset[k]
        if K is not None:
            w = (K @ w.view(np.float64)).view(np.complex128)
        z[k + 1] = zk + w
    return z


def vertex_rollout(s, nus, Z, dt, ds_dt=None, motion_map=None):
    """The vertex half of :func:`rollout`, float and fast.

    The vertices do not depend on ``x~``, so they are propagated alone;
    :func:`state_increments` then gives every step's ``x~`` increment at
    once. With ``wx = wy = 0`` at every step the flow is affine: without a
    motion map the rollout is then in closed form (products and sums of
    the steps' scalings), with one a matrix-vector product a step.

    Args:
        s: ``(N, 2)`` vertices, normalized.
        nus: ``(n, 6)`` camera twists [m/s, rad/s].
        Z: depth [m], finite, in ``DEPTH_RANGE`` (else ``ValueError``);
            dt: step [s]; ds_dt: ``(N, 2)`` [1/s] or None.
        motion_map: ``(2N, 2N)`` vertex motion map, or None.

    Returns:
        ``(n + 1, N, 2)`` vertices, starting with ``s``.
    """
    _check_fast_depth(Z)
    s = np.asarray(s, dtype=float)
    nus = np.asarray(nus, dtype=float)
    K = _check_motion_map(motion_map, s.shape[0])
    drift = None if ds_dt is None else _as_complex(ds_dt)
    return _as_points(_complex_rollout(_as_complex(s), nus, Z, dt, drift, K))


def _interaction_columns(z, Z, dt, components):
    """Columns ``components`` of the interaction matrices at the ``(n, N)``
    vertices times ``dt``, as ``(n, len(components), N)`` complex vertex
    velocities."""
    x, y = z.real, z.imag
    columns = np.empty((z.shape[0], len(components), z.shape[1]), dtype=complex)
    for index, component in enumerate(components):
        if component == 0:
            columns[:, index] = -dt / Z
        elif component == 1:
            columns[:, index] = -1j * dt / Z
        elif component == 2:
            columns[:, index] = (dt / Z) * z
        elif component == 3:
            columns[:, index] = dt * (x * y + 1j * (1.0 + y * y))
        elif component == 4:
            columns[:, index] = dt * (-(1.0 + x * x) - 1j * (x * y))
        else:
            columns[:, index] = -1j * dt * z
    return columns


def vertex_sensitivities(
    s_traj, nus, Z, dt, motion_map=None, components=(0, 1, 2, 3, 4, 5)
):
    """The derivatives of a :func:`vertex_rollout` w.r.t. its twists.

    ``d s_{k+1} = (I + dt K D_k) d s_k + dt K L(s_k) d nu_k``, with ``D_k``
    the point flow's Jacobian; for the affine flow without a motion map
    (``wx = wy = 0``) ``I + dt D_k`` is the scaling ``lambda_k`` and the
    products telescope: ``d s_k / d nu_j = (P_{k-1} / P_j) dt L(s_j)``.

    Args:
        s_traj: ``(n + 1, N, 2)`` from :func:`vertex_rollout`.
        nus, Z, dt, motion_map: as :func:`vertex_rollout`.
        components: the twist components [0..5] to differentiate by.

    Returns:
        ``(n + 1, n, c, 2N)``: ``[k, j, i]`` is ``d s_k / d nu_j[components[i]]``
        with ``s_k`` ordered ``[x_1, y_1, x_2, ...]``; zero for ``j >= k``.
    """
    _check_fast_depth(Z)
    z = _as_complex(s_traj)
    nus = np.asarray(nus, dtype=float)
    n, N, m = nus.shape[0], z.shape[1], len(components)
    K = _check_motion_map(motion_map, N)
    rate, _, affine = _flow_terms(nus, Z, dt)
    columns = _interaction_columns(z[:-1], Z, dt, components)
    products = _closed_form_products(rate) if affine and K is None else None
    if products is not None:
        scale = np.zeros((n + 1, n), dtype=complex)
        scale[1:] = products[:, None] / products * _lower_triangle(n)
        Phi = scale[:, :, None, None] * columns
        return Phi.view(np.float64)
    B = columns.view(np.float64)
    if K is not None:
        B = B @ K.T
    M = _step_matrices(rate, nus, z[:-1], dt, K)
    Phi = np.zeros((n + 1, n, m, 2 * N))
    for k in range(n):
        Phi[k + 1, :k] = Phi[k, :k] @ M[k].T
        Phi[k + 1, k] = B[k]
    return Phi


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
        k = int(np.argmax(bad))
        raise ValueError(
            f"step {k}: the polygon is degenerate (area {abs(A[k])!r}) or its "
            f"angle is singular (x_1 + x_2 - 2 xbar = {E1[k]!r})"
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


def _exact_increments(z, jacobians):
    """The exact g's x~ increments along ``(n + 1, N)`` complex vertices,
    ``(n, 4)``, and with ``jacobians`` their derivatives w.r.t. ``s_k``
    and ``s_{k+1}`` as ``(n, 4, N)`` complex functionals (else None)."""
    zs, delta = z[:-1], z[1:] - z[:-1]
    n, N = zs.shape
    next_, previous, c, c_complex = _neighbours(N)
    z_next = zs[:, next_]
    A = 0.5 * (zs.conj() * z_next).imag.sum(axis=1)
    E = zs @ c_complex
    E1 = E.real
    _check_polygons(A, E1)
    T = E.imag / E1
    epsilon = delta @ c_complex
    # d A = Re(conj(a) . dz) with a = -i (z_{j+1} - z_{j-1}) / 2.
    area_gradient = -0.5j * (z_next - zs[:, previous])
    log_area_change = (area_gradient.conj() * delta).real.sum(axis=1) / A
    increments = np.empty((n, 4))
    increments[:, :2] = (delta.sum(axis=1) / N)[:, None].view(np.float64)
    increments[:, 2] = log_area_change
    increments[:, 3] = (epsilon.imag - T * epsilon.real) / E1
    if not jacobians:
        return increments, None, None
    # Row 4: the increment (eps_2 - T eps_1) / E1 with eps = c . delta.
    by_next = np.empty((n, 4, N), dtype=complex)
    by_next[:, 0] = 1.0 / N
    by_next[:, 1] = 1j / N
    by_next[:, 2] = area_gradient / A[:, None]
    by_next[:, 3] = ((-T + 1j) / E1)[:, None] * c
    # d/d s_k with delta held: the Hessians of A and of E2 / E1 along delta.
    by_s = -by_next
    by_s[:, 2] += (0.5j / A)[:, None] * (
        delta[:, previous] - delta[:, next_]
    ) - log_area_change[:, None] * by_next[:, 2]
    row = (2.0 * T * epsilon.real - epsilon.imag) - 1j * epsilon.real
    by_s[:, 3] += (row / (E1 * E1))[:, None] * c
    return increments, by_s, by_next


def _paper_log_area_increment(s, nus, Z, dt, ds_dt, motion_map):
    """Row 3 as printed: the log-area increment at ``(n, N, 2)`` vertices."""
    N = s.shape[1]
    A, grad_A, _, _, _, cross = _polygon_terms(s)
    row = _paper_row_3(s, cross, Z)
    drift = 0.0
    if ds_dt is not None:
        moved = np.asarray(ds_dt, dtype=float).reshape(-1)
        M = _check_motion_map(motion_map, N)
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
        s_traj: ``(n + 1, N, 2)`` from :func:`vertex_rollout`.
        nus, Z, dt, ds_dt, motion_map: as :func:`vertex_rollout`.

    Returns:
        ``(n, 4)``.

    Raises:
        ValueError: for a degenerate polygon or a singular angle.
    """
    _feature_matrix(g_form)
    _check_fast_depth(Z)
    increments = _exact_increments(_as_complex(s_traj), jacobians=False)[0]
    if g_form == "paper":
        increments[:, 2] = _paper_log_area_increment(
            np.asarray(s_traj, dtype=float)[:-1], nus, Z, dt, ds_dt, motion_map
        )
    return increments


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
    s_traj, nus, Z, dt, ds_dt=None, g_form="exact", motion_map=None
):
    """:func:`state_increments` and their closed-form Jacobians.

    The exact increment is ``grad_s x~(s_k) (s_{k+1} - s_k)``: its
    derivative w.r.t. ``s_{k+1}`` is ``grad_s x~(s_k)``, and w.r.t. ``s_k``
    the Hessians of ``log(sigma)`` and ``tan(a)`` along the step, less
    ``grad_s x~(s_k)``. With :func:`vertex_sensitivities` they give the
    states' derivatives w.r.t. the twists. ``g_form="paper"`` takes row 3
    from :func:`euler_step_jacobians`.

    Args:
        s_traj, nus, Z, dt, ds_dt, g_form, motion_map: as
            :func:`state_increments`.

    Returns:
        :class:`IncrementJacobians`.

    Raises:
        ValueError: for a degenerate polygon or a singular angle.
    """
    _feature_matrix(g_form)
    _check_fast_depth(Z)
    increments, by_s, by_next = _exact_increments(_as_complex(s_traj), True)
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
    _feature_matrix(g_form)
    _check_fast_depth(Z)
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
