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

Two families of functions: :func:`euler_step` and :func:`rollout` here are
scalar-generic (float, ``AutoDiffXd``, ``Expression``), for analysis; the
float-only ones are vectorised over a horizon and give the NMPC the
closed-form Jacobians of the step (for an adjoint gradient and a
Gauss-Newton Hessian): the vertex rollout and its sensitivities in
:mod:`model.fast_prediction`, the ``x~`` increments and the step's
Jacobians in :mod:`model.fast_increments`.
"""

from __future__ import annotations

import numpy as np

from model._validation import as_points, check_depth, check_motion_map
from model.interaction import stacked_interaction_matrix
from model.polygon import (
    paper_feature_interaction_matrix,
    polygon_state_gradient,
    select_feature_matrix,
)

__all__ = ["euler_step", "rollout"]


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
    K = check_motion_map(motion_map, s.shape[0])
    nu = np.asarray(nu)
    if ds_dt is not None:
        ds_dt = as_points(ds_dt, name="ds_dt", min_count=s.shape[0])
    if K is None:
        # The paper's model, with g in closed form.
        g = select_feature_matrix(g_form)(s, Z)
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
    if select_feature_matrix(g_form) is paper_feature_interaction_matrix:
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
