"""The image-moment NMPC, the baseline of the paper's coastline comparison.

The paper compares its VS-NMPC against the image-moment NMPC of Burlacu et
al. (2014), whose features are the image moments of Chaumette (2004) and
Tahri and Chaumette (2005): ``s = [x_n, y_n, a_n, alpha]`` of the
segmented region's polygon (``model.moments.moment_features``), predicted
through the moments' interaction matrix::

    s_{k+1} = s_k + dt L* nu_k,

and the OCP over the twists ``nu_0 .. nu_{n-1}`` is the VS-NMPC's
(:mod:`control.ocp`) with these features in the place of x~: the same
horizon, step, input limits and barrier, the same solvers
(:mod:`control.rti`, :mod:`control.nlp`) and the same control step
(:class:`control.mpc.PredictiveController`), so that a comparison measures
the formulation, not the plumbing. Its horizon is compiled as the
VS-NMPC's is (``MpcConfig.evaluation``: model/fast_moments.py, or this
module's numpy form), so that their solve times compare like for like.

**Interaction matrix: at the desired configuration, constant.** For a
target plane parallel to the image the moments' interaction matrix over
the drone's free twist ``(vx, vy, vz, wz)`` is::

    L = [[-1, 0, 0, y_n], [0, -1, 0, -x_n], [0, 0, -1, 0], [0, 0, 0, -1]]

(Tahri and Chaumette 2005, with ``a_n`` the depth). It is evaluated once,
at the desired features ``(x_n*, y_n*)``, and held: the classical choice
of moment-based servoing, and the one the paper's own text says such
schemes need ("computing the interaction matrix at the desired
configuration is necessary", section "Extraction of features dynamics"),
because the matrix of the current configuration depends on the target
plane's orientation and on higher-order moments that the image does not
give reliably. The model is linear in the twist and needs no depth. Where
the current features differ from the desired ones it is wrong only in the
yaw column's coupling terms; where the region is not a planar patch of
material points (the coastline's sea, cut by the image window) it is wrong
as the formulation is, which the comparison measures.

**Scaling of the weights.** The OCP takes the VS-NMPC's ``MpcConfig``
(``Q``, ``P``, ``R``, ``R_delta``, ``weighting``, ``recovery``); ``Q`` and
``P`` weigh the scaled error ``e = D (s - s*)`` with
``D = diag(1/Z*, 1/Z*, 2/Z*, 1)``: ``x_n / Z*`` and ``y_n / Z*`` are the
centroid in normalized image units, ``2 (a_n - a_n*) / Z*`` is to first
order minus the change of log(area), and ``alpha`` [rad] the orientation,
so each weight means what it means on the VS-NMPC's x~ (the centroid, the
log-area and, near zero, tan(a)).

**Barriers.** The L1 barrier keeps the region's (area) centroid
``(x_g, y_g) = (x_n, y_n) / a_n`` in the field of view and the L2 barrier
its area ``a = a* (Z* / a_n)^2`` in its bounds, with the VS-NMPC's
``StateBarrierParams``, recentred at ``s*`` (Wills and Heath 2004).

Burlacu et al. servo a static target and the model has no target-motion
term; the features have 4 components, so the NMPC steers the 4 free twist
components of the multirotor (``MpcConfig.dof = 4``).
"""

import copy
import dataclasses
import math
import time

import numpy as np

from control.config import FREE_TWIST_COMPONENTS, MpcConfig
from control.mpc import PredictiveController
from control.penalties import (
    change_penalty,
    change_penalty_hessian,
    stage_and_change_weights,
)
from model._validation import as_points, check_depth
from model.barriers import (
    StateBarrierParams,
    barrier_sum_and_gradient,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
    input_barrier_and_gradient,
    input_barrier_hessian,
    state_barrier_curvature,
)
from model.camera import CameraIntrinsics
from model.fast_moments import moments_hessian, moments_model, moments_terms
from model.moments import moment_features, polygon_moments

__all__ = [
    "MomentGoal",
    "MomentsOcpData",
    "MomentsOcp",
    "MomentsNmpc",
    "desired_interaction_matrix",
]


@dataclasses.dataclass
class MomentGoal:
    """The desired view of the moment features.

    Raises ``ValueError`` naming the field for a bad value.
    """

    # [x_n*, y_n*, a_n*, alpha*] [m, m, m, rad].
    features: list[float]
    # Z*, the depth of the desired view [m].
    depth: float
    # a*, the region's area at the desired view [normalized^2].
    area: float

    def __post_init__(self):
        features = np.asarray(self.features, dtype=float)
        if features.shape != (4,) or not np.all(np.isfinite(features)):
            raise ValueError(
                f"MomentGoal.features must be 4 finite values, got {self.features!r}"
            )
        if features[2] <= 0:
            raise ValueError(
                f"MomentGoal.features must have a_n* > 0, got {self.features!r}"
            )
        self.features = [float(v) for v in features]
        for name in ("depth", "area"):
            value = getattr(self, name)
            if not (
                isinstance(value, int | float) and math.isfinite(value) and value > 0
            ):
                raise ValueError(f"MomentGoal.{name} must be positive, got {value!r}")

    @classmethod
    def FromView(cls, desired_vertices, desired_depth: float) -> "MomentGoal":
        """The goal of a desired view's polygon seen from ``desired_depth``."""
        area = abs(float(polygon_moments(desired_vertices)[0]))
        features = moment_features(desired_vertices, desired_depth, area)
        return cls(list(features), float(desired_depth), area)


def desired_interaction_matrix(goal: MomentGoal) -> np.ndarray:
    """``L*``: the ``(4, 4)`` interaction matrix of ``[x_n, y_n, a_n, alpha]``
    over ``(vx, vy, vz, wz)`` at the desired view, for a target plane
    parallel to the image (Tahri and Chaumette 2005)."""
    x_n, y_n = goal.features[0], goal.features[1]
    return np.array(
        [
            [-1.0, 0.0, 0.0, y_n],
            [0.0, -1.0, 0.0, -x_n],
            [0.0, 0.0, -1.0, 0.0],
            [0.0, 0.0, 0.0, -1.0],
        ]
    )


def _wrap_angle(angle):
    """An orientation difference in ``[-pi/2, pi/2)`` (alpha is modulo pi)."""
    return (angle + math.pi / 2) % math.pi - math.pi / 2


@dataclasses.dataclass
class MomentsOcpData:
    """The data of one OCP: the measured features and what the step adds."""

    features: np.ndarray  # (4,) measured [x_n, y_n, a_n, alpha]
    # (4,) the state the prediction starts from: the features with alpha
    # unwrapped to within pi/2 of alpha*.
    state: np.ndarray
    # (dof,) the twist applied last, for the R_delta term; None for zero.
    previous_twist: np.ndarray | None = None
    # True for the relaxed OCP of a recovery: no state barriers.
    relaxed: bool = False


class MomentsOcp:
    """The image-moment OCP's cost and derivatives, for plans of free
    twist components; the protocol of :class:`control.ocp.VisualServoOcp`.

    A plan ``U`` is an ``(n, dof)`` array. Every evaluation counts in
    :attr:`evaluations`; the last cost evaluation is remembered.

    Args:
        config: the validated :class:`MpcConfig`, ``dof = 4``.
        barrier: the state barrier's parameters (margins and field of view).
        goal: the desired moment features.

    Raises:
        ValueError: naming ``MpcConfig.dof`` for ``dof != 4``, or a goal
            outside the barriers.
    """

    def __init__(
        self, config: MpcConfig, barrier: StateBarrierParams, goal: MomentGoal
    ):
        if config.dof != 4:
            raise ValueError(
                f"MpcConfig.dof must be 4 for the image-moment NMPC (its 4 "
                f"features steer vx, vy, vz, wz), got {config.dof!r}"
            )
        self.config = config
        self.barrier = barrier
        self.goal = goal
        self.horizon, self.dof = config.horizon, config.dof
        self.free = np.array(FREE_TWIST_COMPONENTS[config.dof])
        self._selection = np.eye(6)[:, self.free]
        self.nu_max = np.asarray(config.nu_max, dtype=float)[self.free]
        self._desired = np.asarray(goal.features, dtype=float)
        # B = dt L*: the change of the features per step and unit twist.
        self._B = config.dt * desired_interaction_matrix(goal)
        # D of the module docstring: Q and P weigh D (s - s*).
        Z = goal.depth
        scale = np.array([1.0 / Z, 1.0 / Z, 2.0 / Z, 1.0])
        self._Q = scale**2 * np.asarray(config.Q, dtype=float)
        self._P = scale**2 * np.asarray(config.P, dtype=float)
        self._R = np.asarray(config.R, dtype=float)
        self._stage_weight, self._R_delta = stage_and_change_weights(config)
        self._delta_hessian = self._change_hessian()
        self._log_area_offset = math.log(goal.area) + 2.0 * math.log(goal.depth)
        b, db = self._barrier_terms(self._desired[None, :])
        if not np.isfinite(b[0]):
            raise ValueError(
                f"MomentGoal {goal.features!r} (area {goal.area!r}) violates "
                f"the barrier constraints"
            )
        self._desired_barrier = (float(b[0]), db[0])
        self._model = None  # the kernels' (model/fast_moments.py), if compiled
        if config.evaluation == "compiled":
            self._model = moments_model(
                (self._B, self._desired, self._Q, self._P, self._R, self.nu_max),
                self._R_delta,
                barrier,
                self._log_area_offset,
                self._stage_weight,
                self._desired_barrier,
            )
        self.evaluations = 0
        self._memo = None

    def _compiled_terms(self, U, data: MomentsOcpData):
        """:func:`model.fast_moments.moments_terms` of a plan."""
        previous = data.previous_twist
        if previous is None:
            previous = np.zeros(self.dof)
        return moments_terms(
            np.ascontiguousarray(U, dtype=float),
            data.state,
            np.ascontiguousarray(previous, dtype=float),
            bool(data.relaxed),
            self._model,
        )

    # ------------------------------------------------------------ data

    def make_data(self, vertices) -> MomentsOcpData:
        """The features of one step's polygon, as :class:`MomentsOcpData`.

        Args:
            vertices: ``(N, 2)`` normalized vertices of the region.

        Raises:
            ValueError: malformed vertices, or a degenerate polygon.
        """
        s = as_points(vertices, name="vertices", min_count=3)
        goal = self.goal
        features = moment_features(s, goal.depth, goal.area)
        state = features.copy()
        state[3] = self._desired[3] + _wrap_angle(features[3] - self._desired[3])
        self._memo = None
        return MomentsOcpData(features=features, state=state)

    def full(self, U):
        """The ``(n, 6)`` twists of a plan of free components."""
        return U @ self._selection.T

    def _barrier_state(self, x):
        """``z = [x_g, y_g, log(area), 0]`` of ``(n, 4)`` features and
        ``dz/dx`` ``(n, 4, 4)``; None where ``a_n <= 0``."""
        a_n = x[:, 2]
        if np.any(a_n <= 0.0):
            return None, None
        z = np.zeros_like(x)
        z[:, 0] = x[:, 0] / a_n
        z[:, 1] = x[:, 1] / a_n
        z[:, 2] = self._log_area_offset - 2.0 * np.log(a_n)
        dz = np.zeros((x.shape[0], 4, 4))
        dz[:, 0, 0] = 1.0 / a_n
        dz[:, 1, 1] = 1.0 / a_n
        dz[:, 0, 2] = -z[:, 0] / a_n
        dz[:, 1, 2] = -z[:, 1] / a_n
        dz[:, 2, 2] = -2.0 / a_n
        return z, dz

    def _barrier_terms(self, x):
        """``b_1 + b_2`` of the features and its gradient w.r.t. them;
        ``inf`` (zero gradient) outside the constraint set."""
        z, dz = self._barrier_state(x)
        if z is None:
            return np.full(x.shape[0], np.inf), np.zeros_like(x)
        b, db = barrier_sum_and_gradient(z, self.barrier)
        return b, np.einsum("kj,kji->ki", db, dz)

    def constraint_values(self, data: MomentsOcpData):
        """``(L1, L2)`` at the measured features (0 outside the constraints)."""
        z, _ = self._barrier_state(data.state[None, :])
        L1 = constraint_L1_and_gradient(z[:, :2], self.barrier)[0][0]
        L2 = constraint_L2_and_gradient(z[:, 2], self.barrier)[0][0]
        return float(L1), float(L2)

    # ------------------------------------------------------------ the cost

    def _change_hessian(self):
        """The constant Hessian of the R_delta term, ``(n dof, n dof)``."""
        return change_penalty_hessian(self._R_delta, self.horizon, self.dof)

    def _change_terms(self, U, data: MomentsOcpData):
        """The R_delta term and its gradient w.r.t. U."""
        return change_penalty(U, data.previous_twist, self._R_delta)

    def _trajectory(self, U, data: MomentsOcpData):
        """The ``(n + 1, 4)`` predicted features of a plan (linear model)."""
        x_traj = np.empty((U.shape[0] + 1, 4))
        x_traj[0] = data.state
        x_traj[1:] = data.state + np.cumsum(U @ self._B.T, axis=0)
        return x_traj

    def _terms(self, U, x_traj, data: MomentsOcpData):
        """J_n and its partial derivatives w.r.t. every state and twist."""
        e = x_traj - self._desired
        w = self._stage_weight
        stages = e[:-1]
        B_nu, dB_nu = input_barrier_and_gradient(U, self.nu_max)
        F = np.sum(self._Q * stages * stages, axis=1)
        F += np.sum(self._R * U * U, axis=1) + B_nu
        dF_dx = 2.0 * self._Q * stages
        if not data.relaxed:
            b, db = self._barrier_terms(x_traj[:-1])
            b_des, db_des = self._desired_barrier
            F = F + (b - b_des - stages @ db_des)
            dF_dx = dF_dx + (db - db_des)
        change, dchange_dU = self._change_terms(U, data)
        J = float(w * np.sum(F) + np.sum(self._P * e[-1] * e[-1]) + change)
        dJ_dx = np.empty_like(x_traj)
        dJ_dx[:-1] = w * dF_dx
        dJ_dx[-1] = 2.0 * self._P * e[-1]
        return J, dJ_dx, w * (2.0 * self._R * U + dB_nu) + dchange_dU

    def evaluate(self, U, data: MomentsOcpData):
        """``(J_n, states (n + 1, 4))`` of a plan; ``(inf, None)`` where a
        barrier is crossed."""
        key = U.tobytes()
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1], self._memo[2]
        self.evaluations += 1
        if self._model is not None:
            J, x_traj = self._compiled_terms(U, data)[:2]
        else:
            x_traj = self._trajectory(U, data)
            J = self._terms(U, x_traj, data)[0]
        if not math.isfinite(J):
            J, x_traj = math.inf, None
        self._memo = (key, J, x_traj)
        return J, x_traj

    def cost(self, U, data: MomentsOcpData) -> float:
        """J_n of a plan (``inf`` where undefined)."""
        return self.evaluate(U, data)[0]

    def costs(self, plans, data: MomentsOcpData) -> list:
        """:meth:`cost` of each plan."""
        return [self.cost(U, data) for U in plans]

    def predicted_states(self, U, data: MomentsOcpData):
        """The ``(n + 1, 4)`` features along a plan (the start repeated if
        undefined)."""
        x_traj = self.evaluate(U, data)[1]
        if x_traj is None:
            x_traj = np.repeat(data.state[None, :], U.shape[0] + 1, axis=0)
        return x_traj

    def cost_and_gradient(self, U, data: MomentsOcpData):
        """J_n and dJ_n/dU; ``(inf, 0)`` where undefined.

        ``x_k = x_0 + sum_{i<k} B u_i``, so
        ``dJ/du_i = B' sum_{k>i} dJ/dx_k + dJ/du_i`` (partial).
        """
        self.evaluations += 1
        if self._model is not None:
            J, _, _, _, gradient = self._compiled_terms(U, data)
            if not math.isfinite(J):
                return math.inf, np.zeros_like(U)
            return J, gradient
        x_traj = self._trajectory(U, data)
        J, dJ_dx, dJ_dU = self._terms(U, x_traj, data)
        if not math.isfinite(J):
            return math.inf, np.zeros_like(U)
        later = np.cumsum(dJ_dx[:0:-1], axis=0)[::-1]
        return J, later @ self._B + dJ_dU

    def gauss_newton(self, U, data: MomentsOcpData):
        """J_n, its gradient and a Gauss-Newton Hessian, for a plan inside
        the barriers: the quadratic terms' exact Hessian through the linear
        model, plus the convexified curvature of the barriers.

        Returns:
            ``(J, gradient (n dof,), H (n dof, n dof))``.
        """
        n, m = U.shape
        self.evaluations += 1
        if self._model is not None:
            J, x_traj, _, _, gradient = self._compiled_terms(U, data)
            H = moments_hessian(
                np.ascontiguousarray(U, dtype=float),
                x_traj,
                bool(data.relaxed),
                self._model,
                self._delta_hessian,
            )
            return J, gradient.reshape(-1), H
        x_traj = self._trajectory(U, data)
        J, dJ_dx, dJ_dU = self._terms(U, x_traj, data)
        w = self._stage_weight
        W = np.zeros((n + 1, 4, 4))
        W[:, np.arange(4), np.arange(4)] = 2.0 * w * self._Q
        W[-1] = np.diag(2.0 * self._P)
        if not data.relaxed:
            z, dz = self._barrier_state(x_traj[:-1])
            if z is not None:
                curvature = state_barrier_curvature(z, self.barrier)
                W[:-1] += w * np.einsum("kai,kab,kbj->kij", dz, curvature, dz)
        # d x_k / d u_i = B for i < k: block (i, j) is B' (sum_{k > max(i,
        # j)} W_k) B.
        later = np.cumsum(W[:0:-1], axis=0)[::-1]
        blocks = np.einsum("ai,kab,bj->kij", self._B, later, self._B)
        index = np.maximum.outer(np.arange(n), np.arange(n))
        H = blocks[index].transpose(0, 2, 1, 3).reshape(n * m, n * m)
        H[np.diag_indices(n * m)] += w * (
            2.0 * np.tile(self._R, n)
            + input_barrier_hessian(U, self.nu_max).reshape(-1)
        )
        H += self._delta_hessian
        gradient = (np.cumsum(dJ_dx[:0:-1], axis=0)[::-1] @ self._B + dJ_dU).reshape(-1)
        return J, gradient, H


class MomentsNmpc(PredictiveController):
    """The image-moment NMPC: one :meth:`solve` a control step.

    Args:
        config: an :class:`MpcConfig` (``dof = 4``); copied and validated.
        goal: the desired moment features (:meth:`MomentGoal.FromView`).
        field_of_view: ``[x_min, x_max, y_min, y_max]`` the L1 barrier
            keeps the region's centroid in [normalized]; None for the full
            image of the authors' camera.

    Raises:
        ValueError: naming the field of a bad configuration or goal.
    """

    def __init__(self, config: MpcConfig, goal: MomentGoal, field_of_view=None):
        config = copy.deepcopy(config)
        config.__post_init__()
        goal = copy.deepcopy(goal)
        goal.__post_init__()
        if field_of_view is None:
            field_of_view = CameraIntrinsics().field_of_view()
        super().__init__(
            config, MomentsOcp(config, config.barrier.params(field_of_view), goal)
        )

    @property
    def goal(self) -> MomentGoal:
        """A copy of the desired moment features."""
        return copy.deepcopy(self._ocp.goal)

    def features(self, vertices) -> np.ndarray:
        """The ``(4,)`` moment features ``[x_n, y_n, a_n, alpha]`` of a
        polygon, relative to the goal's ``Z*`` and ``a*``."""
        goal = self._ocp.goal
        return moment_features(vertices, goal.depth, goal.area)

    def solve(self, vertices, depth: float | None = None):
        """One control step: solves the OCP and returns the first twist.

        Args:
            vertices: ``(N, 2)`` normalized vertices of the region.
            depth: the measured depth [m], checked when given; the model
                is the desired view's and does not use it.

        Returns:
            ``(nu (6,), MpcStats)``: the twist [m/s, rad/s], finite and
            strictly within the limits (wx = wy = 0).

        Raises:
            ValueError: malformed vertices or depth. A degenerate polygon
                is a status (hover), not an error.
        """
        start = time.perf_counter()
        self._ocp.evaluations = 0
        as_points(vertices, name="vertices", min_count=3)
        if depth is not None:
            check_depth(depth, name="depth")
        try:
            data = self._ocp.make_data(vertices)
        except ValueError:  # the vertices are valid: a degenerate polygon
            return self._hover("degenerate", start, None)
        return self._step(data, start)
