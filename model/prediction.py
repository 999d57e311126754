"""The paper's coupled discrete-time prediction model.

Eq. (discrete_time_system) of the paper, one explicit Euler step of the
coupled model (eq. (coupled_dynamics_model))::

    s_{k+1} = s_k + L(s_k) nu_k dt + ds_dt dt
    x_{k+1} = x_k + g(x_k; s_k) nu_k dt + grad_s x~(s_k) ds_dt dt

The vertices ``s`` and the state ``x~`` are propagated side by side, as the
paper does; the target-motion term ``ds_dt`` is held over the horizon and
the depth ``Z`` is constant (the paper's Assumption 1).
"""

from __future__ import annotations

import numpy as np

from model._validation import as_points, check_depth
from model.interaction import stacked_interaction_matrix
from model.polygon import (
    feature_interaction_matrix,
    paper_feature_interaction_matrix,
    polygon_state_gradient,
)

__all__ = ["euler_step", "rollout"]


def _feature_matrix(g_form):
    if g_form == "exact":
        return feature_interaction_matrix
    if g_form == "paper":
        return paper_feature_interaction_matrix
    raise ValueError(f"g_form must be 'exact' or 'paper', got {g_form!r}")


def euler_step(s, x_tilde, nu, Z, dt, ds_dt=None, g_form="exact"):
    """One Euler step of the coupled model.

    Args:
        s: ``(N, 2)`` vertices at step k, normalized.
        x_tilde: ``(4,)`` polygon state at step k.
        nu: ``(6,)`` camera twist in C [m/s, rad/s].
        Z: depth [m], positive.
        dt: step [s], positive.
        ds_dt: ``(N, 2)`` target motion on the image plane [1/s], or None.
        g_form: ``"exact"`` or ``"paper"`` (row 3 as printed).

    Returns:
        ``(s_next, x_next)``.
    """
    s = as_points(s, min_count=3)
    check_depth(Z)
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    g = _feature_matrix(g_form)(s, Z)
    nu = np.asarray(nu)
    s_dot = (stacked_interaction_matrix(s, Z) @ nu).reshape(s.shape)
    x_dot = g @ nu
    if ds_dt is not None:
        ds_dt = as_points(ds_dt, name="ds_dt", min_count=s.shape[0])
        s_dot = s_dot + ds_dt
        x_dot = x_dot + polygon_state_gradient(s) @ ds_dt.reshape(-1)
    return s + s_dot * dt, np.asarray(x_tilde) + x_dot * dt


def rollout(s, x_tilde, nus, Z, dt, ds_dt=None, g_form="exact"):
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
        s_next, x_next = euler_step(s_traj[-1], x_traj[-1], nu, Z, dt, ds_dt, g_form)
        s_traj.append(s_next)
        x_traj.append(x_next)
    return np.array(s_traj), np.array(x_traj)
