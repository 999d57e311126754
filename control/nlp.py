"""The full NLP of the OCP through ``MathematicalProgram``: IPOPT or SNOPT.

The program is built once: one cost over the plan, whose value and
gradient are the OCP's (:meth:`control.ocp.VisualServoOcp.cost_and_gradient`,
vectorised numpy) and reach Drake as one ``AutoDiffXd`` (no ``AutoDiffXd``
arithmetic in Python), and box bounds at the twist limits. The variables
are ``sqrt(R) nu``: the cost's curvature is then of one order in every
direction, which the limited-memory Hessian of Drake's IPOPT needs. IPOPT
is the reference the real-time iterations are checked against.
"""

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from control.config import MpcConfig
from control.ocp import OcpData, SolverOutcome, VisualServoOcp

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


class NlpSolver:
    """IPOPT or SNOPT (``config.solver``) on a :class:`VisualServoOcp`.

    Args:
        ocp: the OCP; its config gives the solver, caps and tolerance.
    """

    def __init__(self, ocp: VisualServoOcp):
        self._ocp = ocp
        n = ocp.horizon
        self._data: OcpData | None = None
        self._scale = np.tile(1.0 / np.sqrt(np.asarray(ocp.config.R, float)), n)
        self._program = MathematicalProgram()
        self._u = self._program.NewContinuousVariables(n * ocp.dof, "u")
        self._program.AddCost(self._Cost, self._u)
        limit = np.tile(ocp.nu_max, n) / self._scale
        self._program.AddBoundingBoxConstraint(-limit, limit, self._u)
        self._solver, self._options = _solver_and_options(ocp.config)
        self._is_ipopt = ocp.config.solver == "ipopt"

    def _Cost(self, u):
        """The NLP cost for Drake: floats in, ``AutoDiffXd`` out."""
        n = self._ocp.horizon
        if u.dtype != object:
            return self._ocp.cost((u * self._scale).reshape(n, -1), self._data)
        U = (ExtractValue(u).reshape(-1) * self._scale).reshape(n, -1)
        J, gradient = self._ocp.cost_and_gradient(U, self._data)
        return AutoDiffXd(J, (gradient.reshape(-1) * self._scale) @ ExtractGradient(u))

    def solve(self, U0, data: OcpData) -> SolverOutcome:
        """Solves from the warm start ``U0``."""
        self._data = data
        result = self._solver.Solve(
            self._program, U0.reshape(-1) / self._scale, self._options
        )
        U = (result.GetSolution(self._u) * self._scale).reshape(U0.shape)
        details = result.get_solver_details()
        if self._is_ipopt:
            message = details.ConvertStatusToString()
        else:
            message = f"SNOPT info {details.info}"
        return SolverOutcome(U, result.is_success(), 0, message)
