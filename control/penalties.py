"""The weights of the OCPs' stages and the penalty on the twist's change.

Shared by the paper's OCP (:mod:`control.ocp`) and the image-moment NMPC
(:mod:`control.moments_nmpc`): how ``MpcConfig.weighting`` weighs a stage,
and the ``R_delta`` penalty ``sum_i (u_i - u_{i-1})' R_delta (u_i -
u_{i-1})`` with its gradient and constant Hessian.
"""

import numpy as np

from control.config import MpcConfig

__all__ = ["change_penalty", "change_penalty_hessian", "stage_and_change_weights"]


def stage_and_change_weights(config: MpcConfig):
    """``(stage_weight, R_delta)`` of ``config``: the stages' weight, 1 per
    step or dt per unit time, and R_delta as an array, per unit time
    (divided by dt) with that weighting."""
    stage_weight = config.dt if config.weighting == "per_time" else 1.0
    R_delta = np.asarray(config.R_delta, dtype=float)
    if R_delta.size:
        per_step = 1.0 / config.dt if config.weighting == "per_time" else 1.0
        R_delta = R_delta * per_step
    return stage_weight, R_delta


def change_penalty_hessian(R_delta, horizon: int, dof: int):
    """The constant Hessian of the R_delta change penalty,
    ``(horizon dof, horizon dof)``; zero without R_delta."""
    n, m = horizon, dof
    if not R_delta.size:
        return np.zeros((n * m, n * m))
    # sum_i (u_i - u_{i-1})' R_d (u_i - u_{i-1}), u_{-1} given.
    D = np.eye(n) - np.eye(n, k=-1)
    return 2.0 * np.kron(D.T @ D, np.diag(R_delta))


def change_penalty(U, previous_twist, R_delta):
    """The R_delta change penalty of the ``(n, dof)`` plan ``U`` from
    ``previous_twist`` (zero for None) and its gradient w.r.t. U;
    ``(0.0, 0.0)`` without R_delta."""
    if not R_delta.size:
        return 0.0, 0.0
    previous = np.zeros(U.shape[1]) if previous_twist is None else previous_twist
    D = np.diff(np.vstack([previous, U]), axis=0)
    weighted = R_delta * D
    gradient = 2.0 * weighted
    gradient[:-1] -= 2.0 * weighted[1:]
    return float(np.sum(weighted * D)), gradient
