"""The float fast path of the vertex prediction: rollout and sensitivities.

The vertex half of :func:`model.prediction.rollout`, vectorised over a
horizon, and its closed-form derivatives w.r.t. the twists, for the NMPC's
inner loop. :mod:`model.fast_increments` turns the vertex trajectory into
the ``x~`` increments and their Jacobians.
"""

from __future__ import annotations

import functools

import numpy as np

from model._validation import check_fast_depth, check_motion_map

__all__ = [
    "vertex_rollout",
    "checked_vertex_rollout",
    "checked_vertex_rollouts",
    "vertex_sensitivities",
    "MAX_CLOSED_FORM_RATE",
]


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
    a, wz = rate.real[:, None], -rate.imag[:, None]
    wx, wy = dt * nus[:, 3, None], dt * nus[:, 4, None]
    if not (wx.any() or wy.any()):
        # The affine flow: D_k = a_k I + wz_k J, the same for every vertex
        # (J the block diagonal of [[0, 1], [-1, 0]]); its entries are a,
        # wz and -wz to the bit, as the general form's are.
        D = a[:, :, None] * np.eye(2 * N) + wz[:, :, None] * _rotation_generator(N)
    else:
        D = _general_flow_jacobian(z, a, wz, wx, wy)
    if K is not None:
        D = K @ D
    return np.eye(2 * N) + D


@functools.lru_cache(maxsize=64)
def _rotation_generator(N):
    """``(2N, 2N)``: the block diagonal of ``[[0, 1], [-1, 0]]``, read-only."""
    J = np.kron(np.eye(N), np.array([[0.0, 1.0], [-1.0, 0.0]]))
    J.flags.writeable = False
    return J


def _general_flow_jacobian(z, a, wz, wx, wy):
    """The point flow's block diagonal Jacobian ``(n, 2N, 2N)`` at the
    ``(n, N)`` vertices ``z`` (see :func:`_step_matrices`)."""
    n, N = z.shape
    x, y = z.real, z.imag
    D = np.zeros((n, N, 2, N, 2))
    j = np.arange(N)
    D[:, j, 0, j, 0] = a + y * wx - 2.0 * x * wy
    D[:, j, 0, j, 1] = x * wx + wz
    D[:, j, 1, j, 0] = -y * wy - wz
    D[:, j, 1, j, 1] = a + 2.0 * y * wx - x * wy
    return D.reshape(n, 2 * N, 2 * N)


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
    if offset.shape != (n, N):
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


def _complex_rollouts(z0, nus, Z, dt, drift, K):
    """:func:`_complex_rollout` of ``(B, n, 6)`` plans that share the
    affine flow, vectorised over the plans with the same arithmetic,
    ``(B, n + 1, N)``; None when the plans would take different forms (not
    every one affine, or the closed form's rate bound met by some only)."""
    B, n, N = nus.shape[0], nus.shape[1], z0.size
    if nus[:, :, 3:5].any():
        return None
    flows = (nus @ _flow_matrix(Z, dt)).view(np.complex128)
    rate, step = flows[..., 0], flows[..., 1]
    offset = step[..., None] if drift is None else step[..., None] + dt * drift
    z = np.empty((B, n + 1, N), dtype=complex)
    z[:, 0] = z0
    if K is None:
        closed = abs(rate).max(axis=1) <= MAX_CLOSED_FORM_RATE
        if not closed.all():
            return None
        products = (1.0 + rate).cumprod(axis=1)[..., None]
        z[:, 1:] = products * (z0 + (offset / products).cumsum(axis=1))
        return z
    if offset.shape[-1] != N:
        offset = np.broadcast_to(offset, (B, n, N))
    M = _step_matrices(
        rate.reshape(-1), nus.reshape(-1, 6), np.zeros((B * n, N)), dt, K
    ).reshape(B, n, 2 * N, 2 * N)
    c = np.ascontiguousarray(offset).view(np.float64) @ K.T
    s = z.view(np.float64)
    for b in range(B):
        for k in range(n):
            s[b, k + 1] = M[b, k] @ s[b, k] + c[b, k]
    return z


def checked_vertex_rollouts(s, nus, Z, dt, ds_dt=None, motion_map=None):
    """:func:`checked_vertex_rollout` of ``B`` plans, ``nus`` ``(B, n, 6)``:
    ``(B, n + 1, N, 2)``, each plan's to the bit, vectorised over the plans
    where they share the affine flow (the controller's warm starts)."""
    drift = None if ds_dt is None else _as_complex(ds_dt)
    z = _complex_rollouts(_as_complex(s), nus, Z, dt, drift, motion_map)
    if z is None:
        return np.stack(
            [checked_vertex_rollout(s, plan, Z, dt, ds_dt, motion_map) for plan in nus]
        )
    return _as_points(z)


def vertex_rollout(s, nus, Z, dt, ds_dt=None, motion_map=None):
    """The vertex half of :func:`model.prediction.rollout`, float and fast.

    The vertices do not depend on ``x~``, so they are propagated alone;
    :func:`model.fast_increments.state_increments` then gives every step's
    ``x~`` increment at once. With ``wx = wy = 0`` at every step the flow
    is affine: without a motion map the rollout is then in closed form
    (products and sums of the steps' scalings), with one a matrix-vector
    product a step.

    Args:
        s: ``(N, 2)`` vertices, normalized.
        nus: ``(n, 6)`` camera twists [m/s, rad/s].
        Z: depth [m], finite, in ``DEPTH_RANGE`` (else ``ValueError``);
            dt: step [s]; ds_dt: ``(N, 2)`` [1/s] or None.
        motion_map: ``(2N, 2N)`` vertex motion map, or None.

    Returns:
        ``(n + 1, N, 2)`` vertices, starting with ``s``.
    """
    check_fast_depth(Z)
    s = np.asarray(s, dtype=float)
    nus = np.asarray(nus, dtype=float)
    K = check_motion_map(motion_map, s.shape[0])
    return checked_vertex_rollout(s, nus, Z, dt, ds_dt, K)


def checked_vertex_rollout(s, nus, Z, dt, ds_dt=None, motion_map=None):
    """:func:`vertex_rollout` of inputs already checked: float arrays of
    the right shapes, ``Z`` a float in ``DEPTH_RANGE`` and a finite motion
    map (the NMPC checks its data once a control step, then rolls out many
    plans). The same arithmetic, without the checks."""
    drift = None if ds_dt is None else _as_complex(ds_dt)
    return _as_points(_complex_rollout(_as_complex(s), nus, Z, dt, drift, motion_map))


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
    check_fast_depth(Z)
    z = _as_complex(s_traj)
    nus = np.asarray(nus, dtype=float)
    n, N, m = nus.shape[0], z.shape[1], len(components)
    K = check_motion_map(motion_map, N)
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
