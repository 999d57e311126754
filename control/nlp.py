"""The full NLP of the OCP through ``MathematicalProgram``: IPOPT or SNOPT.

The program is built once: one cost over the plan, whose value and
gradient are the OCP's (:meth:`control.ocp.VisualServoOcp.cost_and_gradient`,
vectorised numpy) and reach Drake as one ``AutoDiffXd`` (no ``AutoDiffXd``
arithmetic in Python). IPOPT is the reference the real-time iterations are
checked against.

Drake's IPOPT has only a limited-memory Hessian, and its iterations (not
the cost) took most of a solve. So each solve changes variables: the plan
is ``U = U_0 + S v`` with ``S = L^{-T}`` and ``L L' = H`` the Gauss-Newton
Hessian at the warm start ``U_0`` (:meth:`~control.ocp.VisualServoOcp.gauss_newton`),
so that the cost's curvature in ``v`` is the identity near the start, where
the limited-memory Hessian begins. A box on ``U`` would be a dense linear
constraint on ``v``; there is none: the input barrier ``B_nu`` of the cost
is infinite at the twist limits (so they are never active at the optimum,
as for the real-time iterations' Newton step), and the solvers' line
searches step back from an infinite cost.

With ``MpcConfig.deterministic`` the solvers stop by ``max_iterations``
alone, so that a run is the same on any machine; otherwise also at the
wall time ``max_solve_time``: IPOPT by its ``max_wall_time``; SNOPT, whose
"Time limit" was measured overrunning a 0.04 s cap at p99 1.15 s, by the
cost itself: past the deadline it returns its last value with a zero
gradient, on which SNOPT stops at once, and the solve is a failure.
"""

import time

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from control.config import MpcConfig
from control.ocp import VisualServoOcp
from control.ocp_data import OcpData, SolverOutcome

__all__ = ["NlpSolver"]


def _solver_and_options(config: MpcConfig):
    options = SolverOptions()
    if config.solver == "ipopt":
        solver_id = IpoptSolver.id()
        for key, value in (
            ("tol", config.tolerance),
            ("acceptable_tol", 1e3 * config.tolerance),
            ("acceptable_iter", 5),
            ("max_iter", int(config.max_iterations)),
            # The variables are scaled by the Gauss-Newton Hessian already.
            ("nlp_scaling_method", "none"),
            ("limited_memory_max_history", 10),
            ("limited_memory_initialization", "scalar2"),
            ("print_level", 0),
            ("sb", "yes"),
        ):
            options.SetOption(solver_id, key, value)
        if not config.deterministic:
            options.SetOption(solver_id, "max_wall_time", float(config.max_solve_time))
        return IpoptSolver(), options
    solver_id = SnoptSolver.id()
    for key, value in (
        ("Major iterations limit", int(config.max_iterations)),
        ("Major optimality tolerance", config.tolerance),
    ):
        options.SetOption(solver_id, key, value)
    if not config.deterministic:
        options.SetOption(solver_id, "Time limit", float(config.max_solve_time))
    return SnoptSolver(), options


class NlpSolver:
    """IPOPT or SNOPT (``config.solver``) on a :class:`VisualServoOcp`.

    Args:
        ocp: the OCP; its config gives the solver, caps and tolerance.
    """

    def __init__(self, ocp: VisualServoOcp):
        self._ocp = ocp
        size = ocp.horizon * ocp.dof
        self._data: OcpData | None = None
        # U = start + map v, set by each solve.
        self._start = np.zeros(size)
        self._map = np.eye(size)
        self._program = MathematicalProgram()
        self._v = self._program.NewContinuousVariables(size, "v")
        self._program.AddCost(self._Cost, self._v)
        self._solver, self._options = _solver_and_options(ocp.config)
        self._is_ipopt = ocp.config.solver == "ipopt"
        # SNOPT's wall-time cap (perf_counter deadline), None without one.
        self._capped = not (self._is_ipopt or ocp.config.deterministic)
        self._deadline: float | None = None
        self._timed_out = False
        self._last_cost = 0.0

    def _plan(self, v):
        """The ``(n, dof)`` plan of the variables ``v``."""
        return (self._start + self._map @ v).reshape(self._ocp.horizon, -1)

    def _Cost(self, v):
        """The NLP cost for Drake: floats in, ``AutoDiffXd`` out."""
        if self._deadline is not None and time.perf_counter() > self._deadline:
            # Flat from here: the solver stops, and solve() reports it.
            self._timed_out = True
            if v.dtype != object:
                return self._last_cost
            return AutoDiffXd(self._last_cost, np.zeros(ExtractGradient(v).shape[1]))
        if v.dtype != object:
            self._last_cost = self._ocp.cost(self._plan(v), self._data)
            return self._last_cost
        J, gradient = self._ocp.cost_and_gradient(
            self._plan(ExtractValue(v).reshape(-1)), self._data
        )
        self._last_cost = J
        return AutoDiffXd(J, (gradient.reshape(-1) @ self._map) @ ExtractGradient(v))

    def solve(self, U0, data: OcpData) -> SolverOutcome:
        """Solves from the warm start ``U0`` (inside the barriers).

        Raises:
            ValueError: if the polygon degenerates along ``U0``.
            numpy.linalg.LinAlgError: if the Gauss-Newton Hessian at ``U0``
                is not positive definite in floats.
        """
        self._data = data
        H = self._ocp.gauss_newton(U0, data)[2]
        self._map = np.linalg.inv(np.linalg.cholesky(H)).T
        self._start = U0.reshape(-1).copy()
        self._timed_out = False
        cap = self._ocp.config.max_solve_time
        self._deadline = time.perf_counter() + cap if self._capped else None
        try:
            result = self._solver.Solve(
                self._program, np.zeros(self._start.size), self._options
            )
        finally:
            self._deadline = None
        U = self._plan(result.GetSolution(self._v))
        details = result.get_solver_details()
        if self._is_ipopt:
            message = details.ConvertStatusToString()
        else:
            message = f"SNOPT info {details.info}"
        if self._timed_out:
            return SolverOutcome(U, False, 0, f"over max_solve_time {cap:g} s")
        return SolverOutcome(U, result.is_success(), 0, message)
