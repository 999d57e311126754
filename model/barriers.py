"""The paper's barrier functions (section "Constraint embedding via barrier
functions").

Constraint functions ``L_j >= 0`` (eqs. (1st_bar_function_constraint) and
(2nd_bar_function_constraint)) share one shape. With ``rho = d / gamma`` the
distance to the constraint boundary in units of the margin::

    L(rho) = 0                          rho <= 0   (boundary or beyond)
             1 - exp(-(rho/(rho-1))^2)  0 < rho < 1
             1                          rho >= 1   (far from the boundary)

which is smooth (C-infinity) at ``rho = 1``.

- ``L1``: ``d`` is the distance of the centroid ``(xbar, ybar)`` to the
  nearest edge of the field of view; the margin ``gamma`` may differ along
  x and y (the paper's ``gamma in R^2_+``).
- ``L2``: ``d`` is the distance of the area ``sigma = exp(x~_3)`` to the
  nearer of its bounds ``[sigma_min, sigma_max]``, with margin ``delta``.

Barriers ``b_j = 1 / L_j`` grow without bound at the boundary. The
recentred barrier (Wills and Heath 2004) is
``r_j(x) = b_j(x) - b_j(x_des) - grad b_j(x_des)' (x - x_des)``, zero at the
desired state; ``B_x = r_1 + r_2``. The input barrier is
``B_nu(nu) = sum_p (-2/m_p + 1/(m_p - nu_p) + 1/(m_p + nu_p))``.

Where ``b_j`` is convex along the segment to ``x_des`` (always true if
``x_des`` lies on the plateau ``rho >= 1``, as it should), ``r_j >= 0``;
it is zero on the plateau and positive within the margin. The quadratic
terms of the stage cost make the cost positive away from ``x_des``.

Two families of functions:

- scalar-generic ones (``constraint_L1``, ``constraint_L2``,
  ``state_barrier``, ``input_barrier``) for float, ``AutoDiffXd`` and
  ``Expression``, for analysis;
- float-only ``*_and_gradient`` ones, vectorised over a horizon of states,
  for the NMPC's speed. Outside the constraint set they return ``inf`` with
  a zero gradient. ``state_barrier_curvature`` and ``input_barrier_hessian``
  give the second-order terms of a Gauss-Newton Hessian. They live in
  :mod:`model.fast_barriers` and are re-exported here.
"""

import dataclasses

import numpy as np
import pydrake.math as dmath
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression, if_then_else

from model.camera import CameraIntrinsics
from model.fast_barriers import (
    barrier_sum_and_gradient,
    bump_and_derivative,
    bump_second_derivative,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
    input_barrier_and_gradient,
    input_barrier_hessian,
    state_barrier_and_gradient,
    state_barrier_curvature,
)

__all__ = [
    "StateBarrierParams",
    "bump",
    "bump_and_derivative",
    "constraint_L1",
    "constraint_L2",
    "constraint_L1_and_gradient",
    "constraint_L2_and_gradient",
    "state_barrier",
    "state_barrier_and_gradient",
    "input_barrier",
    "input_barrier_and_gradient",
    "barrier_sum_and_gradient",
    "bump_second_derivative",
    "state_barrier_curvature",
    "input_barrier_hessian",
]


@dataclasses.dataclass
class StateBarrierParams:
    """Parameters of the visibility (L1) and area (L2) constraints.

    Raises ``ValueError`` naming the field for non-positive margins or
    empty bounds.
    """

    # Field-of-view edges [x_min, x_max, y_min, y_max] [normalized].
    fov_bounds: list[float] = dataclasses.field(
        default_factory=lambda: list(CameraIntrinsics().normalized_bounds())
    )
    # Margin of L1 along x and y [normalized].
    gamma: list[float] = dataclasses.field(default_factory=lambda: [0.4, 0.3])
    # Area bounds [sigma_min, sigma_max] [normalized^2].
    area_bounds: list[float] = dataclasses.field(default_factory=lambda: [0.05, 4.0])
    # Margin of L2 [normalized^2].
    delta: float = 0.1

    def __post_init__(self):
        if len(self.fov_bounds) != 4:
            raise ValueError(
                "StateBarrierParams.fov_bounds must be [x_min, x_max, y_min, "
                f"y_max], got {self.fov_bounds!r}"
            )
        x_min, x_max, y_min, y_max = self.fov_bounds
        if not (np.isfinite(self.fov_bounds).all() and x_min < x_max and y_min < y_max):
            raise ValueError(
                f"StateBarrierParams.fov_bounds must be finite with "
                f"x_min < x_max and y_min < y_max, got {self.fov_bounds!r}"
            )
        if len(self.gamma) != 2 or not all(
            np.isfinite(g) and g > 0 for g in self.gamma
        ):
            raise ValueError(
                f"StateBarrierParams.gamma must be two positive margins, "
                f"got {self.gamma!r}"
            )
        if len(self.area_bounds) != 2:
            raise ValueError(
                "StateBarrierParams.area_bounds must be [sigma_min, sigma_max], "
                f"got {self.area_bounds!r}"
            )
        a_min, a_max = self.area_bounds
        if not (np.isfinite(self.area_bounds).all() and 0 < a_min < a_max):
            raise ValueError(
                "StateBarrierParams.area_bounds must satisfy "
                f"0 < sigma_min < sigma_max, got {self.area_bounds!r}"
            )
        if not (np.isfinite(self.delta) and self.delta > 0):
            raise ValueError(
                f"StateBarrierParams.delta must be positive, got {self.delta!r}"
            )


# ---------------------------------------------------------------- generic


def bump(rho):
    """The constraint shape ``L(rho)`` above, for any scalar type; 0 (the
    constraint violated) for a NaN ``rho``, 1 for ``+inf``."""
    if isinstance(rho, Expression):
        inner = 1.0 - dmath.exp(-((rho / (rho - 1.0)) ** 2))
        return if_then_else(
            rho >= 1.0,
            Expression(1.0),
            if_then_else(rho <= 0.0, Expression(0.0), inner),
        )
    value = rho.value() if isinstance(rho, AutoDiffXd) else rho
    if value >= 1.0:
        return _constant_like(rho, 1.0)
    if not value > 0.0:  # at or beyond the boundary, or NaN: outside
        return _constant_like(rho, 0.0)
    return 1.0 - dmath.exp(-((rho / (rho - 1.0)) ** 2))


def _constant_like(rho, constant: float):
    """``constant`` as a float or an ``AutoDiffXd`` with zero derivatives
    (``0 * rho`` would be NaN for an infinite or NaN ``rho``)."""
    if isinstance(rho, AutoDiffXd):
        return AutoDiffXd(constant, np.zeros(rho.derivatives().size))
    return constant


def _fov_ratio(xbar, ybar, params):
    x_min, x_max, y_min, y_max = params.fov_bounds
    gamma_x, gamma_y = params.gamma
    return dmath.min(
        dmath.min((xbar - x_min) / gamma_x, (x_max - xbar) / gamma_x),
        dmath.min((ybar - y_min) / gamma_y, (y_max - ybar) / gamma_y),
    )


def constraint_L1(xbar, ybar, params: StateBarrierParams):
    """``L1`` of the centroid: 1 far inside the view, 0 at its border."""
    return bump(_fov_ratio(xbar, ybar, params))


def _area_ratio(sigma_bar, params):
    sigma = dmath.exp(sigma_bar)
    a_min, a_max = params.area_bounds
    return dmath.min(sigma - a_min, a_max - sigma) / params.delta


def constraint_L2(sigma_bar, params: StateBarrierParams):
    """``L2`` of the log-area ``sigma_bar = x~_3``."""
    return bump(_area_ratio(sigma_bar, params))


def state_barrier(x_tilde, x_desired, params: StateBarrierParams):
    """``B_x = r_1 + r_2``, the recentred state barrier (any scalar type).

    The gradient at ``x_desired`` (which is numeric) comes from the float
    implementation.
    """
    x_tilde = np.asarray(x_tilde)
    x_desired = np.asarray(x_desired, dtype=float)
    if x_tilde.dtype != object:
        return state_barrier_and_gradient(x_tilde[None, :], x_desired, params)[0][0]
    b1 = 1.0 / constraint_L1(x_tilde[0], x_tilde[1], params)
    b2 = 1.0 / constraint_L2(x_tilde[2], params)
    b_des, db_des = barrier_sum_and_gradient(x_desired, params)
    return b1 + b2 - b_des[0] - db_des[0] @ (x_tilde - x_desired)


def input_barrier(nu, nu_max):
    """``B_nu``: zero at ``nu = 0``, unbounded at ``|nu_p| = nu_max_p``;
    ``inf`` for a float twist with a non-finite component."""
    nu = np.asarray(nu)
    m = np.asarray(nu_max, dtype=float)
    if nu.dtype != object and not np.all(np.isfinite(nu)):
        return np.inf
    return np.sum(-2.0 / m + 1.0 / (m - nu) + 1.0 / (m + nu))
