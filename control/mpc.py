"""The predictive controllers' control step, and the paper's NMPC.

:class:`PredictiveController` is the control step every predictive
controller shares: check the state against the constraints, warm start
from the cheaper of the shifted previous plan and the zero plan, solve
(:mod:`control.rti` or :mod:`control.nlp`), check the result, and fall
back or recover (:mod:`control.policy`) where it fails.
:class:`VisualServoMpc` is the paper's NMPC on it (:mod:`control.ocp`).
One call of :meth:`VisualServoMpc.solve` is one control step; it returns
the first twist with its :class:`~control.config.MpcStats`. Speed, as
docs/design.md explains: each program is built once and only its data
change.
"""

import copy
import math
import time

import numpy as np

from control.config import Fallback, MpcConfig, MpcStats
from control.nlp import NlpSolver
from control.ocp import VisualServoOcp
from control.ocp_data import OcpData
from control.policy import PlanMemory
from control.rti import RtiSolver
from model.camera import CameraIntrinsics
from model.polygon import polygon_state

__all__ = ["PredictiveController", "VisualServoMpc"]


class PredictiveController:
    """The control step shared by the predictive controllers.

    A subclass builds its OCP's data from its measurements and calls
    :meth:`_step`.

    Args:
        config: the validated :class:`MpcConfig` (solver, caps, fallbacks,
            recovery).
        ocp: :class:`control.ocp.VisualServoOcp`, or an OCP with the same
            methods (``constraint_values``, ``cost``, ``cost_and_gradient``,
            ``gauss_newton``, ``full``, ``predicted_states``, the attributes
            ``config``, ``horizon``, ``dof``, ``nu_max``, ``evaluations``)
            whose data carry ``state``, ``previous_twist`` and ``relaxed``.
    """

    def __init__(self, config: MpcConfig, ocp):
        self._config = config
        self._ocp = ocp
        self._solver = RtiSolver(ocp) if config.solver == "rti" else NlpSolver(ocp)
        self._memory = PlanMemory(
            config.horizon, config.dof, config.max_consecutive_failures
        )
        self._faults = None

    @property
    def barrier(self):
        """The barriers' ``StateBarrierParams`` (margins and field of view)."""
        return self._ocp.barrier

    @property
    def config(self) -> MpcConfig:
        """A copy of the configuration."""
        return copy.deepcopy(self._config)

    @property
    def solver(self):
        """The solver (:class:`control.rti.RtiSolver` or
        :class:`control.nlp.NlpSolver`)."""
        return self._solver

    @property
    def ocp(self):
        """The OCP the controller solves."""
        return self._ocp

    def reset(self):
        """Forgets the warm start and the failure count."""
        self._memory.reset()
        if self._faults is not None:
            self._faults.reset()

    def inject_faults(self, injector):
        """Consults ``injector`` right before every solve; None for none.

        ``injector.consult(U0)`` returns None (solve), a failed
        ``SolverOutcome`` used instead of the solve, or raises (a solver
        exception); :meth:`reset` calls ``injector.reset()``. See
        :class:`control.faults.SolverFaultInjector`.
        """
        self._faults = injector

    def lost_target(self):
        """The safe (hover) twist for a lost target; resets the warm start.

        Returns:
            ``(zeros (6,), MpcStats)`` with status ``"lost_target"``.
        """
        self._ocp.evaluations = 0
        return self._hover("lost_target", time.perf_counter(), None)

    def hold(self, status: str = "degenerate"):
        """No usable features this step, the target not lost (a degenerate
        frame): the shifted previous plan while fallbacks are allowed, then
        hover.

        Returns:
            ``(nu (6,), MpcStats)`` with the given status.
        """
        self._ocp.evaluations = 0
        return self._failure(status, time.perf_counter(), None, 0.0, 0.0)

    def _step(self, data, start):
        """One control step on checked data whose ``state`` is set."""
        ocp = self._ocp
        self._memory.step()
        data.previous_twist = self._memory.applied
        L1, L2 = ocp.constraint_values(data)
        infeasible = None
        if not (L1 > 0 and L2 > 0):
            infeasible = "infeasible_state"
        else:
            U0, J0 = self._initial_guess(data)
            if not math.isfinite(J0):
                infeasible = "infeasible_start"
        if infeasible is not None:
            if not self._config.recovery:
                return self._failure(infeasible, start, data, L1, L2)
            # Steer back: the relaxed OCP, without the state barriers.
            data.relaxed = True
            U0, J0 = self._initial_guess(data)
            if not math.isfinite(J0):
                return self._failure(infeasible, start, data, L1, L2)
        try:
            injected = None if self._faults is None else self._faults.consult(U0)
            outcome = self._solver.solve(U0, data) if injected is None else injected
        except Exception as error:  # a solver that raises is a failure
            message = f"{type(error).__name__}: {error}"
            return self._failure("solver_exception", start, data, L1, L2, 0, message)
        U = outcome.plan
        J = math.inf
        if not outcome.success:
            status = "solver_failure"
        elif not np.all(np.isfinite(U)):
            status = "non_finite"
        elif np.any(np.abs(U) >= ocp.nu_max):
            status = "out_of_bounds"
        else:
            J = ocp.cost(U, data)
            status = "solved" if math.isfinite(J) else "non_finite"
        if status != "solved":
            return self._failure(
                status, start, data, L1, L2, outcome.iterations, outcome.message
            )
        self._memory.accept(U)
        return self._stats(
            "recovered" if data.relaxed else "solved",
            start,
            data,
            U,
            Fallback.RECOVERY if data.relaxed else Fallback.NONE,
            L1,
            L2,
            outcome.iterations,
            outcome.message,
            cost=J,
        )

    def _initial_guess(self, data: OcpData):
        """The cheaper of the shifted previous plan and the zero plan
        (``(plan, inf)`` when neither has a finite cost)."""
        zero = self._memory.zero()
        shifted = self._memory.shifted()
        if shifted is None:
            return zero, self._ocp.cost(zero, data)
        J_zero, J_shifted = self._ocp.costs([zero, shifted], data)
        return (shifted, J_shifted) if J_shifted < J_zero else (zero, J_zero)

    def _failure(self, status, start, data, L1, L2, iterations=0, message=""):
        """Shifted previous plan while allowed, else hover."""
        shifted = self._memory.fail()
        if shifted is None:
            return self._hover(status, start, data, L1, L2, iterations, message)
        return self._stats(
            status,
            start,
            data,
            shifted,
            Fallback.SHIFTED_PLAN,
            L1,
            L2,
            iterations,
            message,
        )

    def _hover(self, status, start, data, L1=0.0, L2=0.0, iterations=0, message=""):
        """The safe twist (zero), with the warm start reset."""
        failures = self._memory.failures
        if status in ("lost_target", "degenerate"):
            failures = 0
        self._memory.reset()
        return self._stats(
            status,
            start,
            data,
            self._memory.zero(),
            Fallback.HOVER,
            L1,
            L2,
            iterations,
            message,
            failures=failures,
        )

    def _stats(
        self,
        status,
        start,
        data,
        U,
        fallback,
        L1,
        L2,
        iterations,
        message,
        cost=None,
        failures=None,
    ):
        """The applied twist and its :class:`MpcStats` (the one builder)."""
        ocp = self._ocp
        plan = ocp.full(U)
        self._memory.applied = U[0].copy()
        if data is None:
            states, cost = np.zeros((ocp.horizon + 1, 4)), math.inf
        else:
            states = ocp.predicted_states(U, data)
            cost = ocp.cost(U, data) if cost is None else cost
        return plan[0].copy(), MpcStats(
            status=status,
            success=fallback in (Fallback.NONE, Fallback.RECOVERY),
            iterations=iterations,
            cost_evaluations=ocp.evaluations,
            solve_time=time.perf_counter() - start,
            cost=cost,
            L1=L1,
            L2=L2,
            fallback=fallback,
            consecutive_failures=(
                self._memory.failures if failures is None else failures
            ),
            plan=plan,
            predicted_states=states,
            solver_status=message,
        )


def _twist(value, name: str) -> np.ndarray:
    """``value`` as a ``(6,)`` float twist; ``ValueError`` naming ``name``
    unless it is 6 finite numbers."""
    twist = np.asarray(value, dtype=float)
    if twist.shape != (6,) or not np.all(np.isfinite(twist)):
        raise ValueError(f"{name} must be 6 finite numbers, got {value!r}")
    return twist


class VisualServoMpc(PredictiveController):
    """The NMPC of the paper: one :meth:`solve` a control step.

    Args:
        config: an :class:`MpcConfig`; it is copied and validated.
        field_of_view: ``[x_min, x_max, y_min, y_max]`` the L1 barrier
            keeps the centroid in [normalized]; None for the full image of
            the authors' camera (``CameraIntrinsics().field_of_view()``).
    """

    def __init__(self, config: MpcConfig, field_of_view=None):
        config = copy.deepcopy(config)
        config.__post_init__()
        if field_of_view is None:
            field_of_view = CameraIntrinsics().field_of_view()
        super().__init__(
            config, VisualServoOcp(config, config.barrier.params(field_of_view))
        )

    def cost_and_gradient(
        self, plan, vertices, depth, x_desired, ds_dt=None, *, x_tilde=None
    ):
        """J_n of eq. (initial_ocp) and its gradient, for a plan.

        Args:
            plan: ``(n, dof)`` free twist components over the horizon.
            vertices, depth, x_desired, ds_dt, x_tilde: as :meth:`solve`.

        Returns:
            ``(J, gradient (n, dof))``; ``(inf, 0)`` outside the barriers.
        """
        data = self._ocp.make_data(vertices, depth, x_desired, ds_dt, x_tilde)
        if data.state is None:
            data.state = polygon_state(data.vertices)
        return self._ocp.cost_and_gradient(np.asarray(plan, dtype=float), data)

    def gauss_newton(self, plan, vertices, depth, x_desired, ds_dt=None):
        """``(J, gradient (n dof,), Gauss-Newton Hessian (n dof, n dof))``
        of the RTI mode, for a plan inside the barriers."""
        data = self._ocp.make_data(vertices, depth, x_desired, ds_dt)
        data.state = polygon_state(data.vertices)
        return self._ocp.gauss_newton(np.asarray(plan, dtype=float), data)

    def solve(
        self,
        vertices,
        depth,
        x_desired,
        ds_dt=None,
        *,
        x_tilde=None,
        motion_map=None,
        measured_twist=None,
        feed_forward=None,
    ):
        """One control step: solves the OCP and returns the first twist.

        Args:
            vertices, depth, x_desired, ds_dt, motion_map: the step's data,
                as :meth:`control.ocp.VisualServoOcp.make_data` takes them.
            x_tilde: the measured ``(4,)`` x~, or None for
                ``polygon_state(vertices)``.
            measured_twist: ``(6,)`` the twist the camera makes now [m/s,
                rad/s], feed-forward included; less the feed-forward, the
                start of the actuation lag. None for the command applied
                last.
            feed_forward: ``(6,)`` a twist added to the command downstream
                (the coastline's forward flight) [m/s, rad/s], which the
                prediction includes; None for none.

        Returns:
            ``(nu (6,), MpcStats)``: the twist [m/s, rad/s], finite and
            strictly within the limits (wx = wy = 0 with dof 4).

        Raises:
            ValueError: malformed data (shapes, non-finite values, depth).
                A degenerate polygon is a status, not an error.
        """
        start = time.perf_counter()
        self._ocp.evaluations = 0
        data = self._ocp.make_data(
            vertices, depth, x_desired, ds_dt, x_tilde, motion_map
        )
        if data.state is None:
            try:
                data.state = polygon_state(data.vertices)
            except ValueError:  # the vertices are valid: a degenerate polygon
                return self._hover("degenerate", start, None)
        if feed_forward is not None:
            data.feed_forward = _twist(feed_forward, "feed_forward")
        if measured_twist is not None:
            twist = _twist(measured_twist, "measured_twist")
            # The lag acts on the command, to which the feed-forward is
            # added downstream: it starts from the measured twist less it.
            if data.feed_forward is not None:
                twist = twist - data.feed_forward
            data.measured_twist = twist[self._ocp.free]
        return self._step(data, start)
