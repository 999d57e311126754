"""The visual-servoing NMPC with barrier costs, and its Drake system.

The OCP of the paper (eq. (initial_ocp)), over the camera twists
``nu_0 .. nu_{n-1}``::

    min  sum_{i=0}^{n-1} [ e_i' Q e_i + nu_i' R nu_i + B_x(x~_i) + B_nu(nu_i) ]
         + e_n' P e_n,                 e_i = x~_i - x~_des,

subject to the coupled Euler model (eq. (discrete_time_system),
``model.prediction``; the target motion ``ds_dt`` is held over the
horizon, the depth is constant) and the input bounds ``|nu_p| < nu_max_p``.
The barriers (section "Constraint embedding via barrier functions",
``model.barriers``) keep the centroid in the field of view and the area in
its bounds. Only the free twist components are decision variables: with
``dof=4`` (an underactuated multirotor; the paper's "Multirotor
Under-actuation") ``vx, vy, vz, wz``, and ``wx = wy = 0``; for the coastline
the twist is that of the level camera (the extractor maps the points).

Speed, as DESIGN.md asks: each program is built once and only its data
change; the cost's value and gradient are vectorised numpy from the
closed-form Jacobians of the Euler step (``euler_step_jacobians``) through
an adjoint recursion, and reach Drake as one ``AutoDiffXd`` (no
``AutoDiffXd`` arithmetic in Python); each solve is warm started from the
shifted previous plan. Solvers:

- ``"ipopt"`` (the reference) and ``"snopt"``: the full NLP through
  ``MathematicalProgram`` with the adjoint gradient (Drake's IPOPT uses a
  limited-memory Hessian);
- ``"rti"``: real-time iterations of a Gauss-Newton SQP. Forward
  sensitivities of the rollout give the Jacobian of every ``x~_k``; the QP
  (Gauss-Newton Hessian of the quadratic terms, convexified curvature of
  the barriers) over the step is a ``MathematicalProgram`` built once and
  solved by OSQP or Clarabel; a backtracking line search on the true cost
  keeps every iterate strictly inside the barriers.

Failure handling (DESIGN.md, "Reliability rules"): a solve that fails,
hits its caps, or returns a non-finite or out-of-bounds plan is a failure
whatever the solver says. The controller then applies the shifted previous
plan, and after ``max_consecutive_failures`` of those a zero (hover) twist,
and resets its warm start; :class:`MpcStats` says which. A lost target
gives the hover twist too (:meth:`VisualServoMpc.lost_target`).
"""

import copy
import dataclasses
import math
import time

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import (
    ChooseBestSolver,
    ClarabelSolver,
    IpoptSolver,
    MakeSolver,
    MathematicalProgram,
    OsqpSolver,
    SnoptSolver,
    SolverOptions,
)
from pydrake.systems.framework import BasicVector, LeafSystem

from control.config import (
    FREE_TWIST_COMPONENTS,
    STATS_FIELDS,
    Fallback,
    MpcConfig,
    MpcStats,
)
from model._validation import as_points, check_depth
from model.barriers import (
    barrier_sum_and_gradient,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
    input_barrier_and_gradient,
    input_barrier_hessian,
    state_barrier_curvature,
)
from model.camera import CameraIntrinsics
from model.frames import level_twist_to_heading_command
from model.polygon import polygon_state
from model.prediction import euler_step_jacobians, state_increments, vertex_rollout
from model.status import FeatureStatus

__all__ = [
    "VisualServoMpc",
    "VisualServoMpcSystem",
]

# Fraction of the distance to an input bound an RTI step may cover (as
# IPOPT's fraction-to-the-boundary rule), so iterates stay strictly inside.
_FRACTION_TO_BOUNDARY = 0.99
# Levenberg regularisation of the Gauss-Newton Hessian, relative to its
# largest diagonal entry.
_HESSIAN_REGULARISATION = 1e-9
# RTI line search: sufficient-decrease constant and step halvings.
_ARMIJO = 1e-4
_MAX_STEP_HALVINGS = 20
# An RTI iteration whose step is below this (inf-norm, [m/s, rad/s])
# has converged.
_RTI_STEP_TOLERANCE = 1e-7


@dataclasses.dataclass
class _Problem:
    """The data of one OCP: current vertices and state, depth, goal, drift."""

    s: np.ndarray
    x: np.ndarray
    Z: float
    x_desired: np.ndarray
    ds_dt: np.ndarray | None
    # b_1 + b_2 and its gradient at x_desired, for the recentring.
    b_desired: float = 0.0
    db_desired: np.ndarray | None = None


class VisualServoMpc:
    """The NMPC of the paper as a plain class (no Drake system).

    Args:
        config: an :class:`MpcConfig`; it is copied and validated.
        field_of_view: ``[x_min, x_max, y_min, y_max]`` the L1 barrier
            keeps the centroid in [normalized]; None for the full image of
            the authors' camera (``CameraIntrinsics().field_of_view()``).
    """

    def __init__(self, config: MpcConfig, field_of_view=None):
        config = copy.deepcopy(config)
        config.__post_init__()
        self._config = config
        if field_of_view is None:
            field_of_view = CameraIntrinsics().field_of_view()
        self._barrier = config.barrier.params(field_of_view)
        n, m = config.horizon, config.dof
        self._free = np.array(FREE_TWIST_COMPONENTS[m])
        self._selection = np.eye(6)[:, self._free]
        self._Q = np.asarray(config.Q, dtype=float)
        self._R = np.asarray(config.R, dtype=float)
        self._P = np.asarray(config.P, dtype=float)
        self._nu_max = np.asarray(config.nu_max, dtype=float)[self._free]
        self._problem: _Problem | None = None
        self._memo = None
        self._evaluations = 0
        self._program = MathematicalProgram()
        self._u = self._program.NewContinuousVariables(n * m, "u")
        if config.solver == "rti":
            # The QP over the step du: 0.5 du' H du + g' du, box bounds.
            self._qp_cost = self._program.AddQuadraticCost(
                np.eye(n * m), np.zeros(n * m), self._u, is_convex=True
            )
            # "newton": no bounds in the QP. The input barrier B_nu is
            # infinite at the limits, so the box is never active at the
            # optimum; the Newton step of the barrier-augmented cost is
            # solved by Drake's EqualityConstrainedQPSolver (a Cholesky
            # factorisation) and cut by the fraction-to-the-boundary rule.
            self._box = None
            if config.qp_solver != "newton":
                self._box = self._program.AddBoundingBoxConstraint(
                    -np.ones(n * m), np.ones(n * m), self._u
                )
            self._solver = {
                "osqp": OsqpSolver,
                "clarabel": ClarabelSolver,
                # Drake's choice for an unconstrained QP: its
                # EqualityConstrainedQPSolver, which has no Python class.
                "newton": lambda: MakeSolver(ChooseBestSolver(self._program)),
            }[config.qp_solver]()
            self._options = SolverOptions()
            if config.qp_solver == "osqp":
                for key, value in (
                    ("eps_abs", 1e-7),
                    ("eps_rel", 1e-7),
                    ("max_iter", 10000),
                    ("verbose", 0),
                    ("polishing", 0),
                ):
                    self._options.SetOption(OsqpSolver.id(), key, value)
        else:
            # The NLP's variables are sqrt(R) nu: the curvature of the
            # cost is then of one order in every direction, which the
            # limited-memory Hessian of Drake's IPOPT needs.
            self._scale = np.tile(1.0 / np.sqrt(self._R), n)
            self._program.AddCost(self._drake_cost, self._u)
            limit = np.tile(self._nu_max, n) / self._scale
            self._program.AddBoundingBoxConstraint(-limit, limit, self._u)
            self._solver, self._options = self._nlp_solver(config)
        self.reset()

    @staticmethod
    def _nlp_solver(config):
        options = SolverOptions()
        if config.solver == "ipopt":
            solver_id = IpoptSolver.id()
            for key, value in (
                ("tol", config.tolerance),
                ("acceptable_tol", 1e3 * config.tolerance),
                ("acceptable_iter", 5),
                ("max_iter", int(config.max_iterations)),
                ("max_wall_time", float(config.max_solve_time)),
                ("mu_strategy", "adaptive"),
                ("mu_init", 1e-3),
                ("limited_memory_max_history", 10),
                ("limited_memory_initialization", "scalar2"),
                ("bound_relax_factor", 0.0),
                ("bound_push", 1e-6),
                ("bound_frac", 1e-6),
                ("print_level", 0),
                ("sb", "yes"),
            ):
                options.SetOption(solver_id, key, value)
            return IpoptSolver(), options
        solver_id = SnoptSolver.id()
        for key, value in (
            ("Major iterations limit", int(config.max_iterations)),
            ("Major optimality tolerance", config.tolerance),
            ("Time limit", float(config.max_solve_time)),
        ):
            options.SetOption(solver_id, key, value)
        return SnoptSolver(), options

    @property
    def barrier(self):
        """The barriers' ``StateBarrierParams`` (margins and field of view)."""
        return self._barrier

    @property
    def config(self) -> MpcConfig:
        """A copy of the configuration."""
        return copy.deepcopy(self._config)

    def reset(self):
        """Forgets the warm start and the failure count."""
        self._plan = None  # last good (n, m) plan of free components
        self._plan_age = 0  # solves since it was computed
        self._failures = 0

    # ------------------------------------------------------------ the cost

    def _full(self, U):
        return U @ self._selection.T

    def _trajectory(self, U, problem, jacobians=True):
        """Rollout of the free-component plan ``U`` (n, m): the step
        Jacobians (or None) and the states; raises ValueError if the
        polygon degenerates."""
        nus = self._full(U)
        dt = self._config.dt
        s_traj = vertex_rollout(problem.s, nus, problem.Z, dt, problem.ds_dt)
        if jacobians:
            jac = euler_step_jacobians(
                s_traj[:-1], nus, problem.Z, dt, problem.ds_dt, self._config.g_form
            )
            increments = jac.x_increment
        else:
            jac = None
            increments = state_increments(
                s_traj, nus, problem.Z, dt, problem.ds_dt, self._config.g_form
            )
        x_traj = np.empty((U.shape[0] + 1, 4))
        x_traj[0] = problem.x
        x_traj[1:] = problem.x + np.cumsum(increments, axis=0)
        return jac, x_traj

    def _stage_terms(self, U, x_traj, problem):
        """J_n and its partial derivatives w.r.t. every x~_k and nu_k."""
        e = x_traj - problem.x_desired
        # B_x = r_1 + r_2, recentred at x_desired (model.barriers).
        b, db = barrier_sum_and_gradient(x_traj[:-1], self._barrier)
        B_x = b - problem.b_desired - e[:-1] @ problem.db_desired
        dB_x = db - problem.db_desired
        B_nu, dB_nu = input_barrier_and_gradient(U, self._nu_max)
        J = (
            np.sum(e[:-1] ** 2 * self._Q)
            + np.sum(U**2 * self._R)
            + np.sum(B_x)
            + np.sum(B_nu)
            + np.sum(e[-1] ** 2 * self._P)
        )
        dJ_dx = np.empty_like(e)
        dJ_dx[:-1] = 2.0 * self._Q * e[:-1] + dB_x
        dJ_dx[-1] = 2.0 * self._P * e[-1]
        dJ_dU = 2.0 * self._R * U + dB_nu
        return J, dJ_dx, dJ_dU

    def _evaluate(self, U, problem):
        """``(J_n, states)`` of a plan (``(inf, None)`` if undefined); the
        last evaluation is remembered, as a line search ends on it."""
        key = U.tobytes()
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1], self._memo[2]
        self._evaluations += 1
        try:
            _, x_traj = self._trajectory(U, problem, jacobians=False)
            J = self._stage_terms(U, x_traj, problem)[0]
        except ValueError:
            J, x_traj = math.inf, None
        if not math.isfinite(J):
            J = math.inf
        self._memo = (key, J, x_traj)
        return J, x_traj

    def _cost(self, U, problem):
        return self._evaluate(U, problem)[0]

    def _cost_and_gradient(self, U, problem):
        """J_n and dJ_n/dU by the adjoint (reverse) recursion."""
        n = U.shape[0]
        self._evaluations += 1
        try:
            jac, x_traj = self._trajectory(U, problem)
        except ValueError:
            return math.inf, np.zeros_like(U)
        J, dJ_dx, dJ_dU = self._stage_terms(U, x_traj, problem)
        if not math.isfinite(J):
            return math.inf, np.zeros_like(U)
        # lambda_x_{k+1} = sum_{j > k} dJ/dx~_j, since dx~_{k+1}/dx~_k = I.
        lambda_x = np.cumsum(dJ_dx[:0:-1], axis=0)[::-1]
        forcing = np.einsum("kri,kr->ki", jac.dx_ds, lambda_x).reshape(n, -1, 2)
        lambda_s = np.zeros((n + 1, *problem.s.shape))
        for k in range(n - 1, 0, -1):
            lambda_s[k] = (
                np.einsum("jab,ja->jb", jac.ds_ds[k], lambda_s[k + 1]) + forcing[k]
            )
        grad_nu = np.einsum(
            "kri,kr->ki", jac.ds_dnu, lambda_s[1:].reshape(n, -1)
        ) + np.einsum("kri,kr->ki", jac.dx_dnu, lambda_x)
        return J, grad_nu @ self._selection + dJ_dU

    def _gauss_newton(self, U, problem):
        """J_n, its gradient and a Gauss-Newton Hessian, by forward
        sensitivities of the rollout."""
        n, m = U.shape
        self._evaluations += 1
        jac, x_traj = self._trajectory(U, problem)
        J, dJ_dx, dJ_dU = self._stage_terms(U, x_traj, problem)
        N = problem.s.shape[0]
        B_s = (jac.ds_dnu @ self._selection).reshape(n, N, 2, m)
        B_x = jac.dx_dnu @ self._selection
        # Phi = d s_k / dU, (N, 2, n, m); Jx[k] = d x~_k / dU, (4, n, m).
        Phi = np.zeros((N, 2, n, m))
        Jx = np.zeros((n + 1, 4, n, m))
        for k in range(n):
            Jx[k + 1] = Jx[k] + np.tensordot(
                jac.dx_ds[k].reshape(4, N, 2), Phi, axes=([1, 2], [0, 1])
            )
            Jx[k + 1, :, k] += B_x[k]
            Phi = np.einsum("jab,jbkm->jakm", jac.ds_ds[k], Phi)
            Phi[:, :, k] += B_s[k]
        Jx = Jx.reshape(n + 1, 4, n * m)
        W = np.zeros((n + 1, 4, 4))
        W[:, np.arange(4), np.arange(4)] = 2.0 * self._Q
        W[-1] = np.diag(2.0 * self._P)
        W[:-1] += state_barrier_curvature(x_traj[:-1], self._barrier)
        H = np.tensordot(Jx, W @ Jx, axes=([0, 1], [0, 1]))
        H[np.diag_indices(n * m)] += 2.0 * np.tile(self._R, n) + input_barrier_hessian(
            U, self._nu_max
        ).reshape(-1)
        gradient = np.einsum("kai,ka->i", Jx, dJ_dx) + dJ_dU.reshape(-1)
        return J, gradient, H

    def _drake_cost(self, u):
        """The NLP cost for Drake: floats in, ``AutoDiffXd`` out."""
        n = self._config.horizon
        if u.dtype != object:
            return self._cost((u * self._scale).reshape(n, -1), self._problem)
        U = (ExtractValue(u).reshape(-1) * self._scale).reshape(n, -1)
        J, gradient = self._cost_and_gradient(U, self._problem)
        return AutoDiffXd(J, (gradient.reshape(-1) * self._scale) @ ExtractGradient(u))

    def _problem_from(self, vertices, depth, x_desired, ds_dt, x_tilde):
        s = as_points(vertices, name="vertices", min_count=3)
        check_depth(depth, name="depth")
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
        b, db = barrier_sum_and_gradient(x_desired, self._barrier)
        if not np.isfinite(b[0]):
            raise ValueError(
                f"x_desired = {x_desired!r} violates the barrier constraints"
            )
        self._memo = None
        return _Problem(s, x_tilde, float(depth), x_desired, ds_dt, b[0], db[0])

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
        problem = self._problem_from(vertices, depth, x_desired, ds_dt, x_tilde)
        if problem.x is None:
            problem.x = polygon_state(problem.s)
        plan = np.asarray(plan, dtype=float)
        return self._cost_and_gradient(plan, problem)

    def gauss_newton(self, plan, vertices, depth, x_desired, ds_dt=None):
        """``(J, gradient (n dof,), Gauss-Newton Hessian (n dof, n dof))``
        of the RTI mode, for a plan inside the barriers."""
        problem = self._problem_from(vertices, depth, x_desired, ds_dt, None)
        problem.x = polygon_state(problem.s)
        return self._gauss_newton(np.asarray(plan, dtype=float), problem)

    # ----------------------------------------------------------- solving

    def _shifted_plan(self):
        if self._plan is None or self._plan_age >= self._config.horizon:
            return None
        age = self._plan_age
        return np.vstack([self._plan[age:], np.repeat(self._plan[-1:], age, axis=0)])

    def _initial_guess(self, problem):
        """The shifted previous plan if its cost is finite, else zero."""
        shifted = self._shifted_plan()
        if shifted is not None:
            J = self._cost(shifted, problem)
            if math.isfinite(J):
                return shifted, J
        zero = np.zeros((self._config.horizon, self._config.dof))
        return zero, self._cost(zero, problem)

    def _solve_nlp(self, U0, problem):
        result = self._solver.Solve(
            self._program, U0.reshape(-1) / self._scale, self._options
        )
        U = (result.GetSolution(self._u) * self._scale).reshape(U0.shape)
        details = result.get_solver_details()
        if self._config.solver == "ipopt":
            message = details.ConvertStatusToString()
        else:
            message = f"SNOPT info {details.info}"
        return U, result.is_success(), 0, message

    def _solve_rti(self, U0, problem):
        U = U0
        n_m = U.size
        limit = np.tile(self._nu_max, self._config.horizon)
        message = "rti: iteration cap"
        iterations = 0
        for iterations in range(1, self._config.rti_iterations + 1):
            J, gradient, H = self._gauss_newton(U, problem)
            H[np.diag_indices(n_m)] += _HESSIAN_REGULARISATION * np.max(np.diag(H))
            u = U.reshape(-1)
            self._qp_cost.evaluator().UpdateCoefficients(H, gradient, 0.0, True)
            lower = -_FRACTION_TO_BOUNDARY * (limit + u)
            upper = _FRACTION_TO_BOUNDARY * (limit - u)
            if self._box is not None:
                self._box.evaluator().set_bounds(lower, upper)
            result = self._solver.Solve(self._program, np.zeros(n_m), self._options)
            step = result.GetSolution(self._u)
            if not (result.is_success() and np.all(np.isfinite(step))):
                return U, False, iterations, f"rti: QP {result.get_solution_result()}"
            if self._box is None:
                # Fraction to the boundary: the largest scaling of the step
                # that keeps every component inside its (shrunk) bounds.
                with np.errstate(divide="ignore"):
                    room = np.where(step > 0, upper / step, lower / step)
                step = step * min(1.0, float(np.min(room[step != 0], initial=1.0)))
            slope = gradient @ step
            if np.max(np.abs(step)) < _RTI_STEP_TOLERANCE or slope >= 0.0:
                message = "rti: converged"
                break
            alpha = 1.0
            for _ in range(_MAX_STEP_HALVINGS):
                candidate = U + alpha * step.reshape(U.shape)
                if self._cost(candidate, problem) <= J + _ARMIJO * alpha * slope:
                    U = candidate
                    break
                alpha *= 0.5
            else:
                message = "rti: line search found no decrease"
                break
        return U, True, iterations, message

    def _plan_and_states(self, U, problem):
        x_traj = self._evaluate(U, problem)[1]
        if x_traj is None:
            x_traj = np.repeat(problem.x[None, :], U.shape[0] + 1, axis=0)
        return self._full(U), x_traj

    def solve(self, vertices, depth, x_desired, ds_dt=None, *, x_tilde=None):
        """One control step: solves the OCP and returns the first twist.

        Args:
            vertices: ``(N, 2)`` normalized vertices (reference vertices
                first, see ``model.polygon``).
            depth: the common depth Z [m].
            x_desired: ``(4,)`` desired x~, inside the barriers.
            ds_dt: ``(N, 2)`` target motion on the image [1/s], or None.
            x_tilde: the measured ``(4,)`` x~, or None for
                ``polygon_state(vertices)``.

        Returns:
            ``(nu (6,), MpcStats)``: the twist [m/s, rad/s], finite and
            strictly within the limits (wx = wy = 0 with dof 4).

        Raises:
            ValueError: malformed data (shapes, non-finite values, depth).
                A degenerate polygon is a status, not an error.
        """
        start = time.perf_counter()
        self._evaluations = 0
        problem = self._problem_from(vertices, depth, x_desired, ds_dt, x_tilde)
        if problem.x is None:
            try:
                problem.x = polygon_state(problem.s)
            except ValueError:
                return self._hover("degenerate", start, problem=None)
        self._problem = problem
        self._plan_age += 1
        L1 = float(constraint_L1_and_gradient(problem.x[:2], self._barrier)[0][0])
        L2 = float(constraint_L2_and_gradient(problem.x[2], self._barrier)[0][0])
        if not (L1 > 0 and L2 > 0):
            return self._failure("infeasible_state", start, problem, L1, L2, 0, "")
        U0, J0 = self._initial_guess(problem)
        if not math.isfinite(J0):
            return self._failure("infeasible_start", start, problem, L1, L2, 0, "")
        if self._config.solver == "rti":
            U, ok, iterations, message = self._solve_rti(U0, problem)
        else:
            U, ok, iterations, message = self._solve_nlp(U0, problem)
        if not ok:
            status = "solver_failure"
        elif not np.all(np.isfinite(U)):
            status = "non_finite"
        elif np.any(np.abs(U) >= self._nu_max):
            status = "out_of_bounds"
        else:
            J = self._cost(U, problem)
            status = "solved" if math.isfinite(J) else "non_finite"
        if status != "solved":
            return self._failure(status, start, problem, L1, L2, iterations, message)
        self._plan, self._plan_age, self._failures = U, 0, 0
        plan, states = self._plan_and_states(U, problem)
        return plan[0].copy(), MpcStats(
            status="solved",
            success=True,
            iterations=iterations,
            cost_evaluations=self._evaluations,
            solve_time=time.perf_counter() - start,
            cost=J,
            L1=L1,
            L2=L2,
            fallback=Fallback.NONE,
            consecutive_failures=0,
            plan=plan,
            predicted_states=states,
            solver_status=message,
        )

    def _failure(self, status, start, problem, L1, L2, iterations, message):
        """Shifted previous plan while allowed, else hover."""
        self._failures += 1
        shifted = self._shifted_plan()
        if shifted is None or self._failures > self._config.max_consecutive_failures:
            return self._hover(status, start, problem, L1, L2, iterations, message)
        plan, states = self._plan_and_states(shifted, problem)
        return plan[0].copy(), MpcStats(
            status=status,
            success=False,
            iterations=iterations,
            cost_evaluations=self._evaluations,
            solve_time=time.perf_counter() - start,
            cost=self._cost(shifted, problem),
            L1=L1,
            L2=L2,
            fallback=Fallback.SHIFTED_PLAN,
            consecutive_failures=self._failures,
            plan=plan,
            predicted_states=states,
            solver_status=message,
        )

    def _hover(self, status, start, problem, L1=0.0, L2=0.0, iterations=0, message=""):
        """The safe twist (zero), with the warm start reset."""
        failures = self._failures if status not in ("lost_target", "degenerate") else 0
        self.reset()
        n = self._config.horizon
        U = np.zeros((n, self._config.dof))
        if problem is None:
            plan, states, cost = self._full(U), np.zeros((n + 1, 4)), math.inf
        else:
            plan, states = self._plan_and_states(U, problem)
            cost = self._cost(U, problem)
        return np.zeros(6), MpcStats(
            status=status,
            success=False,
            iterations=iterations,
            cost_evaluations=self._evaluations,
            solve_time=time.perf_counter() - start,
            cost=cost,
            L1=L1,
            L2=L2,
            fallback=Fallback.HOVER,
            consecutive_failures=failures,
            plan=plan,
            predicted_states=states,
            solver_status=message,
        )

    def lost_target(self):
        """The safe (hover) twist for a lost target; resets the warm start.

        Returns:
            ``(zeros (6,), MpcStats)`` with status ``"lost_target"``.
        """
        self._evaluations = 0
        return self._hover("lost_target", time.perf_counter(), problem=None)


class VisualServoMpcSystem(LeafSystem):
    """The NMPC as a Drake system: a periodic solve, output held between.

    .. pydrake_system::

        name: VisualServoMpcSystem
        input_ports:
        - vertices
        - state (optional)
        - depth
        - status (optional)
        - x_desired
        - target_motion (optional)
        output_ports:
        - camera_twist
        - heading_command
        - stats

    Ports:
        vertices: ``2N`` normalized vertices ``[x1, y1, x2, ...]`` in the
            (level) camera frame.
        state: ``4`` measured x~; if unconnected, computed from vertices.
        depth: ``1`` common depth Z [m].
        status: ``1`` a :class:`model.status.FeatureStatus` code; if
            unconnected, VALID. LOST or DEGENERATE (or any unknown code, or
            non-finite data) give the hover twist.
        x_desired: ``4`` desired x~.
        target_motion: ``2N`` ds_dt [1/s]; if unconnected, zero.
        camera_twist: ``6`` ``[vx, vy, vz, wx, wy, wz]`` in the (level)
            camera frame [m/s, rad/s].
        heading_command: ``4`` ``[vx_H, vy_H, vz_H, yaw_rate]`` for the
            velocity controller (``level_twist_to_heading_command``).
        stats: the vector described by :data:`STATS_FIELDS`.

    The warm start lives in the :class:`VisualServoMpc` the system holds,
    not in the Context; an initialization event resets it, so one system
    serves one simulation at a time.

    Args:
        config: an :class:`MpcConfig`.
        num_vertices: N, the fixed vertex count of the extractor.
        update_period: period of the solve [s] (20 Hz by default); it should
            equal ``config.dt`` for the shifted-plan fallback to be in step.
        field_of_view: as :class:`VisualServoMpc`'s.
    """

    def __init__(
        self,
        config: MpcConfig,
        num_vertices: int,
        update_period=0.05,
        field_of_view=None,
    ):
        super().__init__()
        if int(num_vertices) != num_vertices or num_vertices < 3:
            raise ValueError(
                f"num_vertices must be an integer >= 3, got {num_vertices!r}"
            )
        if not (math.isfinite(update_period) and update_period > 0):
            raise ValueError(f"update_period must be positive, got {update_period!r}")
        self._mpc = VisualServoMpc(config, field_of_view)
        self._num_vertices = int(num_vertices)
        N2 = 2 * self._num_vertices
        self._vertices = self.DeclareVectorInputPort("vertices", N2)
        self._state = self.DeclareVectorInputPort("state", 4)
        self._depth = self.DeclareVectorInputPort("depth", 1)
        self._status = self.DeclareVectorInputPort("status", 1)
        self._x_desired = self.DeclareVectorInputPort("x_desired", 4)
        self._target_motion = self.DeclareVectorInputPort("target_motion", N2)
        held = np.zeros(6 + len(STATS_FIELDS))
        held[6 + STATS_FIELDS.index("fallback")] = float(Fallback.HOVER)
        self._held = self.DeclareDiscreteState(BasicVector(held))
        self.DeclarePeriodicDiscreteUpdateEvent(update_period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        ticket = {self.discrete_state_ticket(self._held)}
        self._twist_port = self.DeclareVectorOutputPort(
            "camera_twist", 6, self._calc_twist, prerequisites_of_calc=ticket
        )
        self._heading_port = self.DeclareVectorOutputPort(
            "heading_command", 4, self._calc_heading, prerequisites_of_calc=ticket
        )
        self._stats_port = self.DeclareVectorOutputPort(
            "stats", len(STATS_FIELDS), self._calc_stats, prerequisites_of_calc=ticket
        )

    @property
    def mpc(self) -> VisualServoMpc:
        """The pure controller the system runs."""
        return self._mpc

    def get_vertices_input_port(self):
        return self._vertices

    def get_state_input_port(self):
        return self._state

    def get_depth_input_port(self):
        return self._depth

    def get_status_input_port(self):
        return self._status

    def get_x_desired_input_port(self):
        return self._x_desired

    def get_target_motion_input_port(self):
        return self._target_motion

    def get_camera_twist_output_port(self):
        return self._twist_port

    def get_heading_command_output_port(self):
        return self._heading_port

    def get_stats_output_port(self):
        return self._stats_port

    def _initialize(self, context, discrete_state):
        self._mpc.reset()
        discrete_state.set_value(
            self._held, context.get_discrete_state(self._held).value()
        )

    def _update(self, context, discrete_state):
        N = self._num_vertices
        status = (
            int(self._status.Eval(context)[0])
            if self._status.HasValue(context)
            else int(FeatureStatus.VALID)
        )
        vertices = self._vertices.Eval(context).reshape(N, 2)
        depth = float(self._depth.Eval(context)[0])
        x_desired = self._x_desired.Eval(context)
        x_tilde = self._state.Eval(context) if self._state.HasValue(context) else None
        ds_dt = (
            self._target_motion.Eval(context).reshape(N, 2)
            if self._target_motion.HasValue(context)
            else None
        )
        data = [vertices, x_desired, [depth]]
        data += [a for a in (x_tilde, ds_dt) if a is not None]
        usable = (
            status in (FeatureStatus.VALID, FeatureStatus.PARTIAL)
            and depth > 0
            and all(np.all(np.isfinite(a)) for a in data)
        )
        if usable:
            nu, stats = self._mpc.solve(
                vertices, depth, x_desired, ds_dt, x_tilde=x_tilde
            )
        else:
            nu, stats = self._mpc.lost_target()
        discrete_state.set_value(self._held, np.concatenate([nu, stats.to_vector()]))

    def _calc_twist(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._held).value()[:6])

    def _calc_heading(self, context, output):
        nu = context.get_discrete_state(self._held).value()[:6]
        output.SetFromVector(level_twist_to_heading_command(nu))

    def _calc_stats(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._held).value()[6:])
