"""Real-time iterations: a Gauss-Newton SQP of the OCP, a few steps a solve.

Each iteration forms the Gauss-Newton model of the OCP at the current
plan (:meth:`control.ocp.VisualServoOcp.gauss_newton`) and solves the QP
of the step ``du``::

    min 0.5 du' H du + g' du

as a ``MathematicalProgram`` built once, whose coefficients are updated
each time. With ``qp_solver="newton"`` the QP has no bounds: the input
barrier ``B_nu`` is infinite at the limits, so the box is never active at
the optimum, and the step is Drake's EqualityConstrainedQPSolver's (a
Cholesky factorisation), cut by the fraction-to-the-boundary rule; with
``"osqp"`` or ``"clarabel"`` the step's box keeps the iterate inside the
limits. A backtracking line search on the true cost keeps every iterate
strictly inside the barriers.
"""

import numpy as np
from pydrake.solvers import (
    ChooseBestSolver,
    ClarabelSolver,
    MakeSolver,
    MathematicalProgram,
    OsqpSolver,
    SolverOptions,
)

from control.ocp import VisualServoOcp
from control.ocp_data import OcpData, SolverOutcome

__all__ = ["RtiSolver"]

# Fraction of the distance to an input bound a step may cover (as IPOPT's
# fraction-to-the-boundary rule), so iterates stay strictly inside.
FRACTION_TO_BOUNDARY = 0.99
# Levenberg regularisation of the Gauss-Newton Hessian, relative to its
# largest diagonal entry.
HESSIAN_REGULARISATION = 1e-9
# Line search: sufficient-decrease constant and step halvings.
ARMIJO = 1e-4
MAX_STEP_HALVINGS = 20
# An iteration whose step is below this (inf-norm, [m/s, rad/s]) has
# converged.
STEP_TOLERANCE = 1e-7


class RtiSolver:
    """Real-time Gauss-Newton iterations on a :class:`VisualServoOcp`.

    Args:
        ocp: the OCP (its config gives ``rti_iterations`` and
            ``qp_solver``).
    """

    def __init__(self, ocp: VisualServoOcp):
        self._ocp = ocp
        config = ocp.config
        size = ocp.horizon * ocp.dof
        self._iterations = config.rti_iterations
        self._limit = np.tile(ocp.nu_max, ocp.horizon)
        self._zero = np.zeros(size)
        self._program = MathematicalProgram()
        self._step = self._program.NewContinuousVariables(size, "du")
        self._qp_cost = self._program.AddQuadraticCost(
            np.eye(size), np.zeros(size), self._step, is_convex=True
        )
        self._box = None
        if config.qp_solver != "newton":
            self._box = self._program.AddBoundingBoxConstraint(
                -np.ones(size), np.ones(size), self._step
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

    def solve(self, U0, data: OcpData) -> SolverOutcome:
        """Iterates from the warm start ``U0`` (inside the barriers)."""
        ocp = self._ocp
        U = U0
        size = U.size
        message = "rti: iteration cap"
        iterations = 0
        for iterations in range(1, self._iterations + 1):
            J, gradient, H = ocp.gauss_newton(U, data)
            H.flat[:: size + 1] += HESSIAN_REGULARISATION * H.diagonal().max()
            u = U.reshape(-1)
            self._qp_cost.evaluator().UpdateCoefficients(H, gradient, 0.0, True)
            lower = -FRACTION_TO_BOUNDARY * (self._limit + u)
            upper = FRACTION_TO_BOUNDARY * (self._limit - u)
            if self._box is not None:
                self._box.evaluator().set_bounds(lower, upper)
            result = self._solver.Solve(self._program, self._zero, self._options)
            # The program's only variables are the step's.
            step = result.get_x_val()
            if not (result.is_success() and np.isfinite(step).all()):
                return SolverOutcome(
                    U, False, iterations, f"rti: QP {result.get_solution_result()}"
                )
            if self._box is None:
                # Fraction to the boundary: the largest scaling of the step
                # that keeps every component inside its (shrunk) bounds.
                room = np.divide(
                    np.where(step > 0, upper, lower),
                    step,
                    out=np.ones(size),
                    where=step != 0,
                )
                step = step * min(1.0, float(room.min()))
            slope = gradient @ step
            if abs(step).max() < STEP_TOLERANCE or slope >= 0.0:
                message = "rti: converged"
                break
            alpha = 1.0
            for _ in range(MAX_STEP_HALVINGS):
                candidate = U + alpha * step.reshape(U.shape)
                if ocp.cost(candidate, data) <= J + ARMIJO * alpha * slope:
                    U = candidate
                    break
                alpha *= 0.5
            else:
                message = "rti: line search found no decrease"
                break
        return SolverOutcome(U, True, iterations, message)
