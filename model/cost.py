"""The stage cost F of the paper's OCP (eq. (initial_ocp)), in one place.

::

    F(x~, nu) = e' Q e + nu' R nu + B_x(x~, x~_des) + B_nu(nu),
    e = x~ - x~_des,

with the recentred state barrier ``B_x`` and the input barrier ``B_nu``
of :mod:`model.barriers`; ``Q`` and ``R`` are diagonal. The NMPC's
horizon cost, the Lipschitz study of Lemma 3 and the check of Assumption
2 all evaluate this function. Two options of the NMPC depart from it (the
analysis is of the paper's form): its orientation error may be the
wrapped angle (:func:`angle_residual`, ``MpcConfig.angle_error``), and
its twist terms may be centred on a reference twist (``nu_reference``,
``MpcConfig.twist_reference``).

Two forms, as the rest of ``model/``: :func:`stage_cost` is
scalar-generic (float, ``AutoDiffXd``, ``Expression``) for one stage;
:func:`stage_costs_and_gradients` is float-only and vectorised over a
horizon, with the gradients the NMPC needs.
"""

import numpy as np

from model.barriers import (
    StateBarrierParams,
    barrier_sum_and_gradient,
    input_barrier,
    input_barrier_and_gradient,
    state_barrier,
)

__all__ = ["angle_residual", "stage_cost", "stage_costs_and_gradients"]


def angle_residual(tan_a, tan_a_desired):
    """The orientation error measured as an angle, in units of ``tan(a)``.

    ``tan(a)`` is the paper's orientation feature, and ``Q_4`` weighs its
    error. Near ``a = +-90 deg`` that error is ill-conditioned: a small
    turn or shift of the reference vertices (a bumpy coast can put them
    level with the vertex mean) changes it without bound, and a cost
    quadratic in it can only be lowered by turning the long way round,
    away from the singularity. This residual is the angle error wrapped to
    the tangent's period, scaled to the tangent's slope at the goal::

        r = Delta / cos^2 a_d,   Delta = wrap(atan(tan a) - a_d) in [-90, 90) deg,

    so ``r = tan a - tan a_d`` to first order at the goal (the paper's
    error there), ``r`` is continuous through ``a = +-90 deg`` (where
    ``tan a`` jumps from ``+inf`` to ``-inf``) and bounded by
    ``pi / (2 cos^2 a_d)``.

    Args:
        tan_a: measured or predicted ``tan(a)``, any shape (float).
        tan_a_desired: the goal's (float).

    Returns:
        ``(r, dr / dtan a)``, each of the shape of ``tan_a``.
    """
    tan_a = np.asarray(tan_a, dtype=float)
    slope_desired = 1.0 + tan_a_desired * tan_a_desired  # 1 / cos^2 a_d
    delta = np.arctan(tan_a) - np.arctan(tan_a_desired)
    delta = (delta + 0.5 * np.pi) % np.pi - 0.5 * np.pi
    return slope_desired * delta, slope_desired / (1.0 + tan_a * tan_a)


def stage_cost(x_tilde, nu, x_desired, Q, R, barrier: StateBarrierParams, nu_max):
    """``F(x~, nu)`` for one stage, any scalar type.

    Args:
        x_tilde: ``(4,)`` polygon state.
        nu: ``(m,)`` twist components [m/s, rad/s].
        x_desired: ``(4,)`` desired state (numeric, inside the barriers).
        Q: ``(4,)`` diagonal of Q; R: ``(m,)`` diagonal of R.
        barrier: the state barrier's parameters.
        nu_max: ``(m,)`` limits of ``nu``.
    """
    x_tilde = np.asarray(x_tilde)
    nu = np.asarray(nu)
    e = x_tilde - np.asarray(x_desired, dtype=float)
    return (
        np.sum(np.asarray(Q, dtype=float) * e * e)
        + np.sum(np.asarray(R, dtype=float) * nu * nu)
        + state_barrier(x_tilde, x_desired, barrier)
        + input_barrier(nu, nu_max)
    )


def stage_costs_and_gradients(
    x_tilde,
    nu,
    x_desired,
    Q,
    R,
    barrier: StateBarrierParams,
    nu_max,
    desired_barrier=None,
    state_barrier_on: bool = True,
    nu_reference=None,
):
    """``F`` at ``n`` stages and its gradients, float and vectorised.

    Args:
        x_tilde: ``(n, 4)`` states; nu: ``(n, m)`` twists.
        x_desired, Q, R, barrier, nu_max: as :func:`stage_cost`.
        desired_barrier: ``(b, grad b)`` of ``b_1 + b_2`` at ``x_desired``
            (``barrier_sum_and_gradient``), for a caller that evaluates
            many horizons for one goal; computed if None.
        state_barrier_on: False drops ``B_x`` (the relaxed cost of a
            recovery from outside the constraint set).
        nu_reference: ``(m,)`` the twist the twist terms are centred on:
            ``(nu - nu_ref)' R (nu - nu_ref)`` and ``B_nu`` recentred there
            (its value and slope at ``nu_ref`` subtracted); None for zero,
            the paper's.

    Returns:
        ``(F (n,), dF/dx~ (n, 4), dF/dnu (n, m))``; ``F`` is ``inf`` (with
        zero gradients of its barrier terms) where a barrier is crossed.
    """
    x = np.atleast_2d(np.asarray(x_tilde, dtype=float))
    nu = np.atleast_2d(np.asarray(nu, dtype=float))
    x_desired = np.asarray(x_desired, dtype=float)
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float)
    e = x - x_desired
    B_nu, dB_nu = input_barrier_and_gradient(nu, nu_max)
    d_nu = nu
    if nu_reference is not None:
        nu_reference = np.asarray(nu_reference, dtype=float)
    # A zero reference is the paper's: B_nu(0) and its slope there are
    # zero in floats (1/m + 1/m = 2/m exactly), so the recentring would
    # change nothing.
    if nu_reference is not None and nu_reference.any():
        # Both terms on the twist recentred at the reference, as B_x is at
        # the goal: each is then least there, the barrier still infinite
        # at the limits.
        d_nu = nu - nu_reference
        B_ref, dB_ref = input_barrier_and_gradient(nu_reference[None, :], nu_max)
        B_nu = B_nu - B_ref[0] - d_nu @ dB_ref[0]
        dB_nu = dB_nu - dB_ref[0]
    F = (e * e) @ Q + (d_nu * d_nu) @ R + B_nu
    dF_dx = (2.0 * Q) * e
    dF_dnu = (2.0 * R) * d_nu + dB_nu
    if state_barrier_on:
        if desired_barrier is None:
            b_des, db_des = barrier_sum_and_gradient(x_desired, barrier)
            desired_barrier = (b_des[0], db_des[0])
        b_des, db_des = desired_barrier
        b, db = barrier_sum_and_gradient(x, barrier)
        F = F + (b - b_des - e @ db_des)
        dF_dx = dF_dx + (db - db_des)
    return F, dF_dx, dF_dnu
