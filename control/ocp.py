"""The optimal control problem of the paper's NMPC, over the free twists.

The OCP of eq. (initial_ocp), over the camera twists ``nu_0 .. nu_{n-1}``::

    min  sum_{i=0}^{n-1} F(x~_i, nu_i) + e_n' P e_n,   e_i = x~_i - x~_des,

with the stage cost ``F`` of :mod:`model.cost` (quadratic terms and the
barriers ``B_x``, ``B_nu``), subject to the coupled Euler model (eq.
(discrete_time_system), :mod:`model.prediction`; the target motion
``ds_dt`` is held over the horizon, the depth is constant). Only the free
twist components are decision variables: with ``dof=4`` (an underactuated
multirotor) ``vx, vy, vz, wz``, and ``wx = wy = 0``.

:class:`VisualServoOcp` evaluates the cost, and its gradient and a
Gauss-Newton Hessian by forward sensitivities: a plan's rollout, cost and
states' Jacobian in compiled kernels (``model.fast_horizon``), or in the
vectorised numpy they are tested against (``MpcConfig.evaluation``). The
solvers of :mod:`control.rti` and :mod:`control.nlp` take it.
"""

import math

import numpy as np

from control.config import FREE_TWIST_COMPONENTS, MpcConfig
from control.ocp_data import OcpData, PlanEvaluation
from control.penalties import (
    change_penalty,
    change_penalty_hessian,
    stage_and_change_weights,
)
from control.references import holding_command
from model._validation import as_points, check_fast_depth
from model.barriers import (
    StateBarrierParams,
    barrier_sum_and_gradient,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
    input_barrier_hessian,
    state_barrier_curvature,
)
from model.cost import angle_residual, stage_costs_and_gradients
from model.fast_horizon import horizon_evaluations, horizon_model
from model.fast_horizon_jacobian import (
    horizon_gauss_newton,
    horizon_state_jacobian,
    load_horizon_kernels,
)
from model.fast_increments import (
    checked_state_increments,
    checked_state_increments_and_terms,
    state_increment_jacobians,
)
from model.fast_prediction import checked_vertex_rollouts, vertex_sensitivities

__all__ = ["VisualServoOcp"]


class VisualServoOcp:
    """The OCP's cost and derivatives for plans of free twist components.

    A plan ``U`` is an ``(n, dof)`` array. Every evaluation counts in
    :attr:`evaluations`; the last cost evaluation is remembered, as a line
    search ends on it.

    Args:
        config: the validated :class:`MpcConfig`.
        barrier: the state barrier's parameters (margins and field of view).
    """

    def __init__(self, config: MpcConfig, barrier: StateBarrierParams):
        self.config = config
        self.barrier = barrier
        self.horizon, self.dof = config.horizon, config.dof
        self.free = np.array(FREE_TWIST_COMPONENTS[config.dof])
        self._selection = np.eye(6)[:, self.free]
        self._Q = np.asarray(config.Q, dtype=float)
        self._R = np.asarray(config.R, dtype=float)
        self._P = np.asarray(config.P, dtype=float)
        self._stage_weight, self._R_delta = stage_and_change_weights(config)
        # The R_delta term's constant Hessian, (n dof, n dof).
        self._delta_hessian = change_penalty_hessian(
            self._R_delta, config.horizon, config.dof
        )
        # The actuation lag: the twist made follows the command through a
        # first-order lag, made = T U + decay made_0 (identity without one).
        n = config.horizon
        if config.actuation_time_constant > 0:
            alpha = -math.expm1(-config.dt / config.actuation_time_constant)
            k = np.arange(n)
            lag = alpha * (1.0 - alpha) ** (k[:, None] - k[None, :])
            self._lag = np.tril(lag)
            self._lag_decay = (1.0 - alpha) ** (k + 1)
        else:
            self._lag, self._lag_decay = None, None
        # Limits of the free components, (dof,) [m/s, rad/s].
        self.nu_max = np.asarray(config.nu_max, dtype=float)[self.free]
        # The Gauss-Newton weights of the states' quadratic terms, the
        # diagonals of x~_0 .. x~_n in a row.
        self._state_weights = np.concatenate(
            [np.tile(2.0 * self._stage_weight * self._Q, n), 2.0 * self._P]
        )
        self._R_diagonal = 2.0 * np.tile(self._R, n)
        self._horizon = None  # the compiled horizon's terms (model.fast_horizon)
        if config.evaluation == "compiled" and config.g_form == "exact":
            weights = (self._Q, self._R, self._P, self._R_delta, self._stage_weight)
            weights += (self._delta_hessian,)
            lag, angle = (self._lag, self._lag_decay), config.angle_error == "angle"
            self._horizon = horizon_model(
                self.free, lag, weights, self.nu_max, barrier, config.dt, angle
            )
            load_horizon_kernels(self._horizon, n)  # not in the first step
        self.evaluations = 0
        self._memo = []
        # (x_desired's bytes, b_1 + b_2 and its gradient there) of the last
        # goal: the goal seldom changes between control steps.
        self._desired_barrier = None

    def make_data(
        self, vertices, depth, x_desired, ds_dt=None, x_tilde=None, motion_map=None
    ):
        """Checks one step's data and returns it as :class:`OcpData`.

        Args:
            vertices: ``(N, 2)`` normalized vertices (reference vertices
                first, see ``model.polygon``).
            depth: the common depth Z [m].
            x_desired: ``(4,)`` desired x~, inside the barriers.
            ds_dt: ``(N, 2)`` target motion on the image [1/s], or None.
            x_tilde: the measured ``(4,)`` x~, or None (the caller then sets
                ``state``, e.g. to ``polygon_state(vertices)``).
            motion_map: the ``(2N, 2N)`` vertex motion map of a clipped
                polygon (``model.clipped_region.vertex_motion_map``), or
                None for material vertices.

        Raises:
            ValueError: malformed data (shapes, non-finite values, depth),
                or a goal outside the barriers.
        """
        s = as_points(vertices, name="vertices", min_count=3)
        check_fast_depth(depth, name="depth")
        x_desired = np.asarray(x_desired, dtype=float)
        if x_desired.shape != (4,) or not np.all(np.isfinite(x_desired)):
            raise ValueError(f"x_desired must be 4 finite numbers, got {x_desired!r}")
        if ds_dt is not None:
            ds_dt = as_points(ds_dt, name="ds_dt")
            if ds_dt.shape != s.shape:
                raise ValueError(
                    f"ds_dt must have the shape of vertices {s.shape}, got "
                    f"{ds_dt.shape}"
                )
        if x_tilde is not None:
            x_tilde = np.asarray(x_tilde, dtype=float)
            if x_tilde.shape != (4,) or not np.all(np.isfinite(x_tilde)):
                raise ValueError(f"x_tilde must be 4 finite numbers, got {x_tilde!r}")
        key = x_desired.tobytes()
        if self._desired_barrier is None or self._desired_barrier[0] != key:
            b, db = barrier_sum_and_gradient(x_desired, self.barrier)
            self._desired_barrier = (key, b, db)
        _, b, db = self._desired_barrier
        if not np.isfinite(b[0]):
            raise ValueError(
                f"x_desired = {x_desired!r} violates the barrier constraints"
            )
        if motion_map is not None:
            motion_map = np.asarray(motion_map, dtype=float)
            if motion_map.shape != (2 * s.shape[0],) * 2 or not np.all(
                np.isfinite(motion_map)
            ):
                raise ValueError(
                    f"motion_map must be a finite ({2 * s.shape[0]}, "
                    f"{2 * s.shape[0]}) array, got shape {motion_map.shape}"
                )
        self._memo = []
        return OcpData(
            s, x_tilde, float(depth), x_desired, ds_dt, (b[0], db[0]), motion_map
        )

    def constraint_values(self, data: OcpData):
        """``(L1, L2)`` at the measured state (0 outside the constraints)."""
        L1 = constraint_L1_and_gradient(data.state[:2], self.barrier)[0][0]
        L2 = constraint_L2_and_gradient(data.state[2], self.barrier)[0][0]
        return float(L1), float(L2)

    def full(self, U):
        """The ``(n, 6)`` twists of a plan of free components."""
        return U @ self._selection.T

    def made(self, U, data: OcpData):
        """The ``(n, dof)`` twists the vehicle makes under the commands
        ``U``: through the actuation lag from the measured twist, or ``U``
        itself without a lag."""
        if self._lag is None:
            return U
        start = data.measured_twist
        start = data.previous_twist if start is None else start
        start = np.zeros(self.dof) if start is None else start
        return self._lag @ U + self._lag_decay[:, None] * start

    def _twists(self, U, data: OcpData):
        """The ``(n, 6)`` twists the camera makes under the commands ``U``:
        the actuation lag's, plus the feed-forward."""
        nus = self.full(self.made(U, data))
        if data.feed_forward is not None:
            nus = nus + data.feed_forward
        return nus

    def _evaluation(self, U, data: OcpData, count=True) -> PlanEvaluation:
        """The rollout and cost terms of ``U``, from the memory of the last
        two plans when they are there (a line search's accepted candidate
        is the next iteration's plan, and the warm start one of the two
        the controller compares)."""
        key = (U.tobytes(), data.relaxed)
        for entry_key, entry_data, evaluation in self._memo:
            if entry_key == key and entry_data is data:
                return evaluation
        if count:
            self.evaluations += 1
        evaluation = self._rollout_and_terms(U, data)
        self._memo = [*self._memo[-1:], (key, data, evaluation)]
        return evaluation

    def _rollout_and_terms(self, U, data: OcpData) -> PlanEvaluation:
        return self._rollouts_and_terms(U[None], data)[0]

    def _rollouts_and_terms(self, Us, data: OcpData) -> list:
        """The evaluations of ``(B, n, dof)`` plans, vectorised over them
        (each plan's numbers as alone, to the bit); one by one where a
        polygon degenerates."""
        if self._horizon is not None:
            return self._compiled_evaluations(Us, data)
        nus = np.stack([self._twists(U, data) for U in Us])
        config = self.config
        try:
            # make_data checked the data; the plan's twists are floats.
            s_traj = checked_vertex_rollouts(
                data.vertices,
                nus,
                data.depth,
                config.dt,
                data.target_motion,
                data.motion_map,
            )
            model = self._increment_model(s_traj, nus, data)
            terms = None
            if config.g_form == "exact":
                increments, terms = checked_state_increments_and_terms(*model)
            else:
                increments = np.stack(
                    [
                        checked_state_increments(s, nu, *model[2:])
                        for s, nu in zip(s_traj, nus, strict=True)
                    ]
                )
        except ValueError as error:
            if len(Us) > 1:
                return [self._rollout_and_terms(U, data) for U in Us]
            return [
                PlanEvaluation(math.inf, None, None, nus[0], None, None, str(error))
            ]
        B, n = Us.shape[:2]
        x_traj = np.empty((B, n + 1, 4))
        x_traj[:, 0] = data.state
        np.cumsum(increments, axis=1, out=x_traj[:, 1:])
        x_traj[:, 1:] += data.state
        return [
            PlanEvaluation(
                J if math.isfinite(J) else math.inf,
                *(x_traj[b], s_traj[b], nus[b], dJ_dx, dJ_dU, "", slope),
                None if terms is None else terms.plan(b),
            )
            for b, (J, dJ_dx, dJ_dU, slope) in enumerate(self._terms(Us, x_traj, data))
        ]

    def _compiled_evaluations(self, Us, data: OcpData) -> list:
        """:meth:`_rollouts_and_terms` by ``model.fast_horizon``'s kernel."""
        reference = self._twist_reference(data)
        evaluations = horizon_evaluations(Us, data, self._horizon, reference)
        return [
            PlanEvaluation(math.inf, None, None, nus, None, None, error)
            if error
            else PlanEvaluation(J, x, s, nus, dJ_dx, dJ_dU, "", slope)
            for J, x, s, nus, dJ_dx, dJ_dU, slope, error in zip(
                *evaluations, strict=True
            )
        ]

    def _angle_errors(self, x_traj, data: OcpData):
        """``(x~ with its tan(a) replaced so that x~ - x~_des is the error
        the cost weighs, d error_4 / d tan(a))`` along a trajectory: the
        tan(a) error itself (slope 1), or the wrapped angle error of
        ``MpcConfig.angle_error = "angle"`` (model.cost.angle_residual)."""
        if self.config.angle_error != "angle":
            return x_traj, None
        tan_desired = float(data.x_desired[3])
        residual, slope = angle_residual(x_traj[..., 3], tan_desired)
        x_error = x_traj.copy()
        x_error[..., 3] = tan_desired + residual
        return x_error, slope

    def _twist_reference(self, data: OcpData):
        """The command R weighs departures from: zero, or the least-R-norm
        command under which the centroid holds still against the estimated
        target motion (with the feed-forward added downstream)."""
        if data.twist_reference is None:
            data.twist_reference = np.zeros(self.dof)
            if (
                self.config.twist_reference == "target_motion"
                and data.target_motion is not None
            ):
                data.twist_reference = holding_command(
                    data, self.free, self._R, self.nu_max, self.config.dt
                )
        return data.twist_reference

    def _increment_model(self, s_traj, nus, data: OcpData) -> tuple:
        """The arguments of ``model.fast_increments``' x~ increments along a
        rollout (vertices, twists, depth, dt, target motion, form of g,
        motion map): one tuple, so that the Jacobians differentiate the very
        increments the cost sums."""
        config = self.config
        return (
            s_traj,
            nus,
            data.depth,
            config.dt,
            data.target_motion,
            config.g_form,
            data.motion_map,
        )

    def _terms(self, Us, x_traj, data: OcpData) -> list:
        """``[(J_n, its partials w.r.t. every x~_k and nu_k, the angle
        slope)]`` of ``(B, n, dof)`` plans along their ``(B, n + 1, 4)``
        states, the stage costs of all in one call."""
        if len(Us) > 1 and not (np.abs(Us) < self.nu_max).all():
            # The input barrier's form past a limit rounds differently.
            return [
                self._terms(U[None], x[None], data)[0]
                for U, x in zip(Us, x_traj, strict=True)
            ]
        # The state barrier does not depend on tan(a): x_error serves it.
        x_error, slope = self._angle_errors(x_traj, data)
        n = self.horizon
        F, dF_dx, dF_dU = stage_costs_and_gradients(
            x_error[:, :-1].reshape(-1, 4),
            Us.reshape(-1, self.dof),
            data.x_desired,
            self._Q,
            self._R,
            self.barrier,
            self.nu_max,
            desired_barrier=data.desired_barrier,
            state_barrier_on=not data.relaxed,
            nu_reference=self._twist_reference(data),
        )
        w = self._stage_weight
        e_n = x_error[:, -1] - data.x_desired
        terms = []
        for b in range(len(Us)):
            stages = slice(b * n, (b + 1) * n)
            change, dchange_dU = change_penalty(
                Us[b], data.previous_twist, self._R_delta
            )
            J = float(w * F[stages].sum() + (self._P * e_n[b] * e_n[b]).sum() + change)
            dJ_dx = np.empty((n + 1, 4))
            dJ_dx[:-1] = w * dF_dx[stages]
            dJ_dx[-1] = 2.0 * self._P * e_n[b]
            slope_b = None if slope is None else slope[b]
            if slope is not None:
                dJ_dx[:, 3] *= slope_b
            terms.append((J, dJ_dx, w * dF_dU[stages] + dchange_dU, slope_b))
        return terms

    def evaluate(self, U, data: OcpData):
        """``(J_n, states (n + 1, 4))`` of a plan; ``(inf, None)`` where the
        polygon degenerates, ``inf`` where a barrier is crossed."""
        evaluation = self._evaluation(U, data)
        return evaluation.J, evaluation.x_traj

    def cost(self, U, data: OcpData) -> float:
        """J_n of a plan (``inf`` where undefined)."""
        return self._evaluation(U, data).J

    def costs(self, plans, data: OcpData) -> list:
        """:meth:`cost` of each of two plans (the controller's warm
        starts), rolled out together: the same numbers, each remembered."""
        keys = [(U.tobytes(), data.relaxed) for U in plans]
        remembered = {key for key, entry_data, _ in self._memo if entry_data is data}
        if len(plans) != 2 or remembered.intersection(keys):
            return [self.cost(U, data) for U in plans]
        self.evaluations += 2
        evaluations = self._rollouts_and_terms(np.stack(plans), data)
        self._memo = [(key, data, e) for key, e in zip(keys, evaluations, strict=True)]
        return [e.J for e in evaluations]

    def predicted_states(self, U, data: OcpData):
        """The ``(n + 1, 4)`` x~ along a plan (x~_0 repeated if undefined)."""
        x_traj = self._evaluation(U, data).x_traj
        if x_traj is None:
            x_traj = np.repeat(data.state[None, :], U.shape[0] + 1, axis=0)
        return x_traj

    def _state_jacobian(self, evaluation: PlanEvaluation, data: OcpData):
        """``d x~_k / d U`` by forward sensitivities: the vertices'
        (``model.fast_prediction.vertex_sensitivities``) through the increments'
        Jacobians, summed over the steps; ``(n dof, (n + 1) 4)``, column
        ``4 k + a`` the derivative of ``x~_k[a]``."""
        s_traj, nus = evaluation.s_traj, evaluation.nus
        if self._horizon is not None:
            return horizon_state_jacobian(
                s_traj, nus, data.depth, data.motion_map, self._horizon
            )
        n, m = self.horizon, self.dof
        size = n * m
        config = self.config
        Phi = vertex_sensitivities(
            s_traj, nus, data.depth, config.dt, data.motion_map, self.free
        ).reshape(n + 1, size, -1)
        jac = state_increment_jacobians(
            *self._increment_model(s_traj, nus, data),
            terms=evaluation.increment_terms,
        )
        # d (x~_{k+1} - x~_k) / d U, (n, n dof, 4).
        D = Phi[:-1] @ jac.d_s.transpose(0, 2, 1)
        D += Phi[1:] @ jac.d_s_next.transpose(0, 2, 1)
        if jac.d_nu is not None:
            steps = np.arange(n)
            D.reshape(n, n, m, 4)[steps, steps] += jac.d_nu[:, :, self.free].transpose(
                0, 2, 1
            )
        Jx = np.zeros((size, n + 1, 4))
        Jx[:, 1:] = D.cumsum(axis=0).transpose(1, 0, 2)
        Jx = Jx.reshape(size, -1)
        if self._lag is not None:
            # d x~ / d U = d x~ / d(made) d(made) / dU.
            Jx = (self._lag.T @ Jx.reshape(n, -1)).reshape(size, -1)
        return Jx

    def cost_and_gradient(self, U, data: OcpData):
        """J_n and dJ_n/dU, by forward sensitivities of the rollout.

        Returns:
            ``(J, gradient (n, dof))``; ``(inf, 0)`` where undefined.
        """
        evaluation = self._evaluation(U, data, count=False)
        self.evaluations += 1
        if not math.isfinite(evaluation.J):
            return math.inf, np.zeros_like(U)
        Jx = self._state_jacobian(evaluation, data)
        gradient = Jx @ evaluation.dJ_dx.reshape(-1)
        return evaluation.J, gradient.reshape(U.shape) + evaluation.dJ_dU

    def gauss_newton(self, U, data: OcpData):
        """J_n, its gradient and a Gauss-Newton Hessian, by forward
        sensitivities of the rollout, for a plan inside the barriers.

        The Hessian is that of the quadratic terms through the rollout's
        Jacobian, plus the convexified curvature of the barriers.

        Returns:
            ``(J, gradient (n dof,), H (n dof, n dof))``.

        Raises:
            ValueError: if the polygon degenerates along the plan.
        """
        evaluation = self._evaluation(U, data, count=False)
        self.evaluations += 1
        if evaluation.s_traj is None:
            raise ValueError(evaluation.error)
        if self._horizon is not None:
            model = self._horizon
            return evaluation.J, *horizon_gauss_newton(U, evaluation, data, model)
        Jx = self._state_jacobian(evaluation, data)
        curvature = None
        if not data.relaxed:
            curvature = state_barrier_curvature(evaluation.x_traj[:-1], self.barrier)
        state_weights = self._state_weights
        slope = evaluation.angle_slope
        if slope is not None:
            # The Gauss-Newton weight of the residual through its slope.
            state_weights = state_weights.copy()
            state_weights[3::4] *= slope * slope
        if curvature is None or not curvature.any():
            H = (Jx * state_weights) @ Jx.T
        else:
            # The barriers' curvature couples the components of a state.
            W = np.zeros((self.horizon + 1, 4, 4))
            W[:, np.arange(4), np.arange(4)] = state_weights.reshape(-1, 4)
            W[:-1] += self._stage_weight * curvature
            JW = np.einsum("pka,kab->pkb", Jx.reshape(Jx.shape[0], -1, 4), W)
            H = JW.reshape(Jx.shape) @ Jx.T
        H.flat[:: H.shape[0] + 1] += self._stage_weight * (
            self._R_diagonal + input_barrier_hessian(U, self.nu_max).reshape(-1)
        )
        if self._R_delta.size:
            H += self._delta_hessian
        gradient = Jx @ evaluation.dJ_dx.reshape(-1)
        return evaluation.J, gradient + evaluation.dJ_dU.reshape(-1), H
