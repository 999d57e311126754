"""Configuration and per-solve statistics of the image-space controllers.

:class:`MpcConfig` configures the visual-servoing NMPC (the OCP of the
paper's eq. (initial_ocp) and its solver); :class:`BarrierConfig` holds
the margins and bounds of its barrier costs, but not the field of view,
which the camera's intrinsics give (:meth:`BarrierConfig.params`).
:class:`MpcStats` is what one control step did, and :data:`STATS_FIELDS`
the layout of its vector form, which every controller system in
``systems/`` outputs.
"""

import dataclasses
import enum
import math

import numpy as np

from model.barriers import StateBarrierParams

__all__ = [
    "FREE_TWIST_COMPONENTS",
    "MAX_MEASUREMENT_LATENCY",
    "STATS_FIELDS",
    "SOLVERS",
    "QP_SOLVERS",
    "G_FORMS",
    "ANGLE_ERRORS",
    "EVALUATIONS",
    "TWIST_REFERENCES",
    "WEIGHTINGS",
    "Fallback",
    "BarrierConfig",
    "MpcConfig",
    "MpcStats",
    "check_twist_limits",
]

# The largest MpcConfig.measurement_latency [s]: the controller keeps a
# control period's twist for every dt of it.
MAX_MEASUREMENT_LATENCY = 1.0

# Indices into nu = [vx, vy, vz, wx, wy, wz] of the decision variables.
FREE_TWIST_COMPONENTS = {4: (0, 1, 2, 5), 6: (0, 1, 2, 3, 4, 5)}

# Layout of the ``stats`` output of the controller systems (and of
# MpcStats.to_vector()): success (0/1), iterations (RTI's Gauss-Newton
# iterations; 0 for IPOPT and SNOPT, whose count Drake does not report),
# cost_evaluations (of the cost and its gradient), solve_time [s], cost J*
# (-1 when not finite), L1 and L2 at the current state (-1 when not finite),
# fallback code (Fallback), consecutive failures.
STATS_FIELDS = (
    "success",
    "iterations",
    "cost_evaluations",
    "solve_time",
    "cost",
    "L1",
    "L2",
    "fallback",
    "consecutive_failures",
)

SOLVERS = ("ipopt", "snopt", "rti")
WEIGHTINGS = ("per_step", "per_time")
QP_SOLVERS = ("osqp", "clarabel", "newton")
G_FORMS = ("exact", "paper")
# How the orientation error is measured: "tangent" (the paper's tan(a)
# error) or "angle" (the wrapped angle error, model.cost.angle_residual).
ANGLE_ERRORS = ("tangent", "angle")
# How the OCP evaluates a plan (MpcConfig.evaluation).
EVALUATIONS = ("compiled", "numpy")
# What R weighs the twist against: "zero" (the paper's nu' R nu) or
# "target_motion" (the twist that holds the centroid still against the
# estimated target motion: an offset-free tracker's input target).
TWIST_REFERENCES = ("zero", "target_motion")


class Fallback(enum.IntEnum):
    """Which twist the controller applied instead of a fresh solution."""

    NONE = 0
    SHIFTED_PLAN = 1
    HOVER = 2
    # A fresh solution of the relaxed OCP (no state barriers), steering an
    # infeasible state or start back into the constraint set.
    RECOVERY = 3
    # The target out of view: a search twist towards where it should be
    # (control.policy.TargetSearch).
    SEARCH = 4


def _check_weights(name, value, length):
    array = np.asarray(value, dtype=float)
    if array.shape != (length,) or not np.all(np.isfinite(array)):
        raise ValueError(
            f"MpcConfig.{name} must be {length} finite diagonal entries, got {value!r}"
        )
    if np.any(array <= 0):
        raise ValueError(
            f"MpcConfig.{name} must be positive definite (every diagonal entry "
            f"> 0), got {value!r}"
        )


def check_twist_limits(owner: str, nu_max) -> None:
    """Raises ``ValueError`` naming ``owner.nu_max`` unless ``nu_max`` is 6
    positive finite limits ``[vx, vy, vz, wx, wy, wz]`` [m/s, rad/s]."""
    limits = np.asarray(nu_max, dtype=float)
    if limits.shape != (6,) or not np.all(np.isfinite(limits) & (limits > 0)):
        raise ValueError(
            f"{owner}.nu_max must be 6 positive finite limits, got {nu_max!r}"
        )


def _is_integer(value) -> bool:
    return (
        isinstance(value, int | float | np.integer)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and int(value) == value
    )


@dataclasses.dataclass
class BarrierConfig:
    """The barrier costs' margins and bounds (section "Constraint embedding
    via barrier functions" of the paper).

    The field of view the L1 barrier keeps the centroid in is not here: it
    follows from the camera's intrinsics (and the extractor's level window),
    so :meth:`params` takes it. Raises ``ValueError`` naming the field.
    """

    # Margin of L1 along x and y [normalized].
    gamma: list[float] = dataclasses.field(default_factory=lambda: [0.4, 0.3])
    # Area bounds [sigma_min, sigma_max] [normalized^2].
    area_bounds: list[float] = dataclasses.field(default_factory=lambda: [0.05, 4.0])
    # Margin of L2 [normalized^2].
    delta: float = 0.1

    def __post_init__(self):
        # StateBarrierParams checks the same fields; the window here is a
        # placeholder that passes its own check.
        self.params([-1.0, 1.0, -1.0, 1.0], owner="BarrierConfig")

    def params(self, field_of_view, owner: str = "") -> StateBarrierParams:
        """The :class:`model.barriers.StateBarrierParams` for a field of view.

        Args:
            field_of_view: ``[x_min, x_max, y_min, y_max]`` [normalized], as
                ``CameraIntrinsics.field_of_view`` gives it.
        """
        try:
            return StateBarrierParams(
                fov_bounds=[float(v) for v in field_of_view],
                gamma=list(self.gamma),
                area_bounds=list(self.area_bounds),
                delta=self.delta,
            )
        except ValueError as error:
            if owner:
                raise ValueError(
                    str(error).replace("StateBarrierParams", owner)
                ) from None
            raise


@dataclasses.dataclass
class MpcConfig:
    """Configuration of the visual-servoing NMPC.

    The defaults are the paper's OCP with the authors' weights, summed per
    prediction step; the scenarios in ``diagrams/`` choose their own (see
    docs/design.md, "Weights per unit time").

    Raises ``ValueError`` naming the field for a bad value.
    """

    # Prediction horizon n [steps].
    horizon: int = 10
    # Prediction step Delta t [s]; the controller runs every dt.
    dt: float = 0.05
    # Diagonal of Q, stage weight on e = x~ - x~_des [1/unit^2 of x~].
    Q: list[float] = dataclasses.field(
        default_factory=lambda: [650.0, 650.0, 1.0, 180.0]
    )
    # Diagonal of R, one entry per free twist component (dof of them)
    # [s^2/m^2 for velocities, s^2/rad^2 for rates].
    R: list[float] = dataclasses.field(default_factory=lambda: [5.0, 10.0, 300.0, 5.0])
    # Diagonal of P, terminal weight on e_n [1/unit^2 of x~].
    P: list[float] = dataclasses.field(
        default_factory=lambda: [650.0, 650.0, 1.0, 180.0]
    )
    # Twist limits |nu_p| < nu_max_p for [vx, vy, vz, wx, wy, wz]
    # [m/s, m/s, m/s, rad/s, rad/s, rad/s].
    nu_max: list[float] = dataclasses.field(
        default_factory=lambda: [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]
    )
    # Margins and bounds of the visibility (L1) and area (L2) barriers.
    barrier: BarrierConfig = dataclasses.field(default_factory=BarrierConfig)
    # Free twist components: 4 (vx, vy, vz, wz; wx = wy = 0) or 6 [-].
    dof: int = 4
    # "ipopt" (reference), "snopt", or "rti" (real-time Gauss-Newton SQP).
    solver: str = "ipopt"
    # Iteration cap of IPOPT / SNOPT [iterations]: a safety net, not the
    # stopping rule (the tolerance is). A cold first solve of the coastline
    # flight took 201 IPOPT iterations on one CPU and fewer on another (its
    # cost flat from about 140 on, its dual infeasibility settling to the
    # acceptable level), so the cap sits well above that.
    max_iterations: int = 1000
    # Wall-time cap of the IPOPT / SNOPT solve when not deterministic [s].
    max_solve_time: float = 0.04
    # IPOPT / SNOPT stop by max_iterations alone, so that a seed reproduces
    # a run on any machine at any load; false also stops them at
    # max_solve_time (a real-time cap, whose results depend on the load).
    deterministic: bool = True
    # Convergence tolerance of IPOPT (tol) and SNOPT (optimality) [-].
    tolerance: float = 1e-6
    # Gauss-Newton QP iterations a solve in "rti" mode [iterations].
    rti_iterations: int = 2
    # QP solver of "rti": "osqp", "clarabel" (box-constrained QP) or
    # "newton" (the unconstrained Newton step of the barrier-augmented cost,
    # cut to stay inside the limits).
    qp_solver: str = "newton"
    # g(x~; s): "exact" or "paper" (row 3 as printed; see docs/design.md).
    g_form: str = "exact"
    # How a plan's rollout, cost, state Jacobian and Gauss-Newton model are
    # evaluated: "compiled" (numba kernels, model.fast_horizon and
    # model.fast_horizon_jacobian; the image-moment NMPC's model.fast_moments)
    # or "numpy" (vectorised numpy, the reference they are tested against:
    # the same model, agreeing to rounding). g_form "paper" is evaluated by
    # numpy either way.
    evaluation: str = "compiled"
    # "tangent": Q_4 and P_4 weigh the tan(a) error, as the paper's; "angle":
    # they weigh the angle error (mod 180 degrees) in units of tan(a) at the
    # goal, the same to first order there and well-conditioned where tan(a)
    # is not, near a = +-90 degrees (model.cost.angle_residual).
    angle_error: str = "tangent"
    # "zero": R weighs the twist itself, as the paper's; "target_motion": R
    # weighs its departure from the twist that holds the centroid still
    # against the estimated target motion (the least-R-norm one), so a
    # steadily moving target is followed without the steady offset a
    # penalty on the tracking twist itself leaves.
    twist_reference: str = "zero"
    # Shifted-plan fallbacks before the hover twist [solves].
    max_consecutive_failures: int = 3
    # How the stage costs add up: "per_step" (the paper's sum over the
    # horizon's steps) or "per_time" (each stage weighted by dt, so the
    # cost is a time integral and means the same at any step; the terminal
    # cost is not weighted).
    weighting: str = "per_step"
    # Diagonal weight on the change of the twist between steps, one entry
    # per free component, or [] for none. "per_step": on (nu_i - nu_{i-1})^2
    # [s^2/m^2, s^2/rad^2]; "per_time": on the rate ((nu_i - nu_{i-1})/dt)^2,
    # times dt [s^4/m^2, s^4/rad^2]. nu_{-1} is the twist last applied.
    R_delta: list[float] = dataclasses.field(default_factory=list)
    # Steer back into the constraint set with the relaxed OCP (no state
    # barriers) when the state or every warm start is outside it, instead
    # of the shifted-plan / hover fallback.
    recovery: bool = False
    # The autopilot's lag between the commanded twist and the one the
    # vehicle makes, modelled as first order [s]; 0 for the paper's
    # kinematic camera (the twist made at once).
    actuation_time_constant: float = 0.0
    # The believed latency of the measurement: the age of the image the
    # vertices come from when the controller reads them [s], at most
    # MAX_MEASUREMENT_LATENCY. The polygon is rolled forward over it with
    # the twists the camera made meanwhile (control.latency), and the
    # closed loops pair each image with the pose of its capture time
    # (systems.capture_pose); 0 takes the measurement as of now, as the
    # paper does.
    measurement_latency: float = 0.0

    def __post_init__(self):
        for name in ("horizon", "max_iterations", "rti_iterations"):
            value = getattr(self, name)
            if not (_is_integer(value) and value >= 1):
                raise ValueError(
                    f"MpcConfig.{name} must be an integer >= 1, got {value!r}"
                )
        value = self.max_consecutive_failures
        if not (_is_integer(value) and value >= 0):
            raise ValueError(
                f"MpcConfig.max_consecutive_failures must be an integer >= 0, "
                f"got {value!r}"
            )
        for name in ("dt", "max_solve_time", "tolerance"):
            value = getattr(self, name)
            if not (
                isinstance(value, int | float) and math.isfinite(value) and value > 0
            ):
                raise ValueError(f"MpcConfig.{name} must be positive, got {value!r}")
        if not (_is_integer(self.dof) and self.dof in FREE_TWIST_COMPONENTS):
            raise ValueError(f"MpcConfig.dof must be 4 or 6, got {self.dof!r}")
        _check_weights("Q", self.Q, 4)
        _check_weights("P", self.P, 4)
        _check_weights("R", self.R, self.dof)
        if len(self.R_delta):
            _check_weights("R_delta", self.R_delta, self.dof)
        value = self.actuation_time_constant
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise ValueError(
                "MpcConfig.actuation_time_constant must be finite and "
                f"non-negative, got {value!r}"
            )
        value = self.measurement_latency
        if not (
            isinstance(value, int | float)
            and not isinstance(value, bool)
            and math.isfinite(value)
            and 0 <= value <= MAX_MEASUREMENT_LATENCY
        ):
            raise ValueError(
                "MpcConfig.measurement_latency must be finite and within "
                f"[0, {MAX_MEASUREMENT_LATENCY}] s, got {value!r}"
            )
        for name in ("recovery", "deterministic"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"MpcConfig.{name} must be true or false, got "
                    f"{getattr(self, name)!r}"
                )
        check_twist_limits("MpcConfig", self.nu_max)
        if not isinstance(self.barrier, BarrierConfig):
            raise ValueError(
                f"MpcConfig.barrier must be a BarrierConfig, got {self.barrier!r}"
            )
        for name, allowed in (
            ("solver", SOLVERS),
            ("qp_solver", QP_SOLVERS),
            ("g_form", G_FORMS),
            ("angle_error", ANGLE_ERRORS),
            ("evaluation", EVALUATIONS),
            ("twist_reference", TWIST_REFERENCES),
            ("weighting", WEIGHTINGS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"MpcConfig.{name} must be one of {allowed}, got "
                    f"{getattr(self, name)!r}"
                )


@dataclasses.dataclass
class MpcStats:
    """What one control step of a controller did."""

    # "solved"; "recovered" (the relaxed OCP steered an infeasible state or
    # start back); or why not: "solver_failure", "solver_exception",
    # "non_finite", "out_of_bounds", "infeasible_start", "infeasible_state",
    # "degenerate", "lost_target".
    status: str
    # True when the returned twist comes from this solve (nominal or relaxed).
    success: bool
    # Gauss-Newton iterations of RTI; 0 for IPOPT and SNOPT (Drake does not
    # report their iteration count).
    iterations: int
    # Evaluations of the cost (with or without its gradient) [-].
    cost_evaluations: int
    # Wall time of the whole call, measured outside the solver [s].
    solve_time: float
    # J_n of the applied plan (the optimal J* on success); inf if undefined.
    cost: float
    # L1 and L2 at the current state (0 outside the constraint set).
    L1: float
    L2: float
    # Which fallback, if any, produced the twist.
    fallback: Fallback
    # Failed solves in a row, including this one.
    consecutive_failures: int
    # The plan: (n, 6) twists [m/s, rad/s] from now on.
    plan: np.ndarray
    # (n + 1, 4) predicted x~ along the plan (x~_0 repeated if undefined).
    predicted_states: np.ndarray
    # The solver's own words (IPOPT status, RTI termination), for logs.
    solver_status: str = ""

    def to_vector(self):
        """The finite ``(len(STATS_FIELDS),)`` vector of the stats port."""
        values = [
            float(self.success),
            float(self.iterations),
            float(self.cost_evaluations),
            self.solve_time,
            self.cost,
            self.L1,
            self.L2,
            float(self.fallback),
            float(self.consecutive_failures),
        ]
        return np.array([v if math.isfinite(v) else -1.0 for v in values])
