"""The vehicle at hover: the plant with its cascaded PID, linearised.

- :func:`hover_linearization`: the quadrotor plant in closed loop with the
  cascaded PID, linearised at hover with Drake's ``Linearize``; its
  eigenvalues and damping ratios.
- :func:`parametric_plant_linearization`: the plant's ``A`` and ``B`` at
  hover with mass and principal inertias as symbols (``ToSymbolic``, the
  mass and inertia set in the Context's numeric parameter, and a symbolic
  Jacobian).
- :func:`run_hover_study`: both for the configured vehicle, and the loop
  with the flown vehicle's mass and inertia off the PID's model
  (:data:`MASS_SCALES`), as a :class:`HoverFinding`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.symbolic import Expression, Jacobian, Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Linearize

from analysis.config import VerificationConfig
from analysis.evaluate import to_rational_function
from systems.cascaded_pid import CascadedPidController, CascadedPidGains
from systems.quadrotor_plant import QuadrotorParams, QuadrotorPlant

__all__ = [
    "POSITION_AND_YAW",
    "MASS_SCALES",
    "HoverLinearization",
    "hover_linearization",
    "parametric_plant_linearization",
    "simplify_monomial_ratio",
    "MassScaledHover",
    "HoverFinding",
    "run_hover_study",
]

# Plant states that the velocity-controlled loop does not feed back at
# hover: position x, y, z and yaw (pure integrators of the velocities).
POSITION_AND_YAW = (0, 1, 2, 5)

# Scales of the flown vehicle's mass and principal inertias against the
# PID's model, for the robustness rows of the study [-].
MASS_SCALES = (0.7, 1.3)


@dataclasses.dataclass
class HoverLinearization:
    """The closed loop plant + PID linearised at hover."""

    A: np.ndarray  # (24, 24): plant state (12) then PID state (12)
    eigenvalues: np.ndarray  # of A [1/s]
    reduced_eigenvalues: np.ndarray  # of A without POSITION_AND_YAW [1/s]
    damping: np.ndarray  # -Re/|lambda| of reduced_eigenvalues [-]
    residual: float  # |xdot| at the linearisation point (0 at equilibrium)

    @property
    def stable(self) -> bool:
        """All eigenvalues but the position and yaw integrators in Re < 0."""
        return bool(np.all(self.reduced_eigenvalues.real < 0))


def _closed_loop(plant_params, controller_params, gains):
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", QuadrotorPlant(plant_params))
    pid = builder.AddNamedSystem("pid", CascadedPidController(controller_params, gains))
    builder.Connect(
        pid.get_propeller_force_output_port(), plant.get_propeller_force_input_port()
    )
    builder.Connect(plant.get_state_output_port(), pid.get_state_input_port())
    builder.ExportInput(pid.get_velocity_command_input_port(), "velocity_command")
    builder.ExportOutput(plant.get_state_output_port(), "state")
    diagram = builder.Build()
    diagram.set_name("plant_and_pid")
    return diagram, plant, pid


def hover_linearization(
    params: QuadrotorParams | None = None,
    settle_time: float = 20.0,
    plant_params: QuadrotorParams | None = None,
    gains: CascadedPidGains | None = None,
) -> HoverLinearization:
    """Linearises plant + PID at hover, zero velocity command.

    The PID's integrators at hover are found by simulating from level
    hover with a zero command for ``settle_time`` seconds (the loop
    settles; ``residual`` reports how well).

    Args:
        params: the vehicle the PID is built for (default ``iris()``).
        settle_time: simulated time to reach the equilibrium [s].
        plant_params: the vehicle actually flown, if not ``params`` (a mass
            or inertia error the PID does not know about).
        gains: the PID's gains (default ``CascadedPidGains()``).
    """
    params = QuadrotorParams.iris() if params is None else params
    plant_params = params if plant_params is None else plant_params
    diagram, plant, _ = _closed_loop(plant_params, params, gains)
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, np.zeros(4))
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant_context.SetContinuousState(np.r_[0.0, 0.0, 10.0, np.zeros(9)])
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(settle_time)
    state = context.get_continuous_state_vector().CopyToVector()
    residual = float(
        np.linalg.norm(diagram.EvalTimeDerivatives(context).CopyToVector())
    )
    linear = Linearize(
        diagram,
        context,
        input_port_index=diagram.get_input_port(0).get_index(),
        output_port_index=diagram.get_output_port(0).get_index(),
        equilibrium_check_tolerance=1e-6,
    )
    A = linear.A()
    keep = [i for i in range(state.size) if i not in POSITION_AND_YAW]
    reduced = np.linalg.eigvals(A[np.ix_(keep, keep)])
    damping = -reduced.real / np.maximum(np.abs(reduced), 1e-300)
    return HoverLinearization(A, np.linalg.eigvals(A), reduced, damping, residual)


def parametric_plant_linearization(params: QuadrotorParams | None = None):
    """The plant's ``A`` and ``B`` at hover with symbolic mass and inertia.

    The plant is converted with ``ToSymbolic``; its Context's numeric
    parameter gets symbols ``m``, ``Ixx``, ``Iyy``, ``Izz`` (products of
    inertia and drag zero), the state and input are symbols, and the
    time derivatives are differentiated symbolically, then evaluated at
    hover: zero state, each rotor at ``m g / (4 kF)``.

    Args:
        params: the vehicle (default ``iris()``): its arm length, rotor
            constants and gravity.

    Returns:
        ``(A, B, symbols)``: ``(12, 12)`` and ``(12, 4)`` arrays of
        Expressions and the list ``[m, Ixx, Iyy, Izz]``.
    """
    params = QuadrotorParams.iris() if params is None else params
    # Hover is inside the rotor limits: drop them so the symbolic model has
    # no min/max (whose derivatives are not defined at the limits).
    params = dataclasses.replace(
        params, min_propeller_force=-np.inf, max_propeller_force=np.inf
    )
    plant = QuadrotorPlant(params).ToSymbolic()
    context = plant.CreateDefaultContext()
    m, Ixx, Iyy, Izz = (Variable(n) for n in ("m", "Ixx", "Iyy", "Izz"))
    parameters = np.array([m, Ixx, Iyy, Izz] + [0.0] * 6, dtype=object)
    plant.get_physical_parameters(context).SetFromVector(
        np.vectorize(Expression, otypes=[object])(parameters)
    )
    x = np.array([Variable(f"q{i}") for i in range(12)])
    u = np.array([Variable(f"u{i}") for i in range(4)])
    context.SetContinuousState(np.vectorize(Expression, otypes=[object])(x))
    plant.get_propeller_force_input_port().FixValue(
        context, np.vectorize(Expression, otypes=[object])(u)
    )
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    hover = {xi: 0.0 for xi in x}
    hover.update({ui: m * params.gravity / (4.0 * params.force_constant) for ui in u})

    def at_hover(M):
        return np.vectorize(
            lambda e: simplify_monomial_ratio(e.Substitute(hover)), otypes=[object]
        )(M)

    return at_hover(Jacobian(xdot, x)), at_hover(Jacobian(xdot, u)), [m, Ixx, Iyy, Izz]


def simplify_monomial_ratio(e) -> Expression:
    """Cancels a rational expression whose denominator is one monomial.

    The symbolic plant's Jacobian comes out as ``p / (Ixx^2 Iyy^2 Izz^2)``
    with ``p`` sharing most of the denominator; this divides each term of
    ``p`` by it and drops terms below ``1e-12`` in magnitude. Other
    expressions are returned unchanged.

    Args:
        e: an ``Expression`` built from ``+ - * /`` and integer powers.
    """
    rational = to_rational_function(e)
    denominator = rational.denominator().monomial_to_coefficient_map()
    if len(denominator) != 1:
        return e
    ((monomial, coefficient),) = denominator.items()
    d_powers = monomial.get_powers()
    scale = coefficient.Evaluate()
    total = Expression(0.0)
    for term, c in rational.numerator().monomial_to_coefficient_map().items():
        value = c.Evaluate() / scale
        if abs(value) < 1e-12:
            continue
        factor = Expression(value)
        exponents = {v.get_id(): [v, 0] for v in d_powers}
        for v, power in term.get_powers().items():
            exponents.setdefault(v.get_id(), [v, 0])[1] += power
        for v, power in d_powers.items():
            exponents[v.get_id()][1] -= power
        for v, power in exponents.values():
            if power != 0:
                factor = factor * Expression(v) ** power
        total = total + factor
    return total


@dataclasses.dataclass
class MassScaledHover:
    """The loop with the flown vehicle's mass and inertias scaled."""

    scale: float  # of the mass and principal inertias [-]
    linearization: HoverLinearization


@dataclasses.dataclass
class HoverFinding:
    """Plant + PID at hover, and the plant's symbolic linear model."""

    vehicle: QuadrotorParams  # the vehicle the PID is built for
    nominal: HoverLinearization  # the flown vehicle is that vehicle
    mass_scaled: list[MassScaledHover]  # one per MASS_SCALES entry
    A: np.ndarray  # (12, 12) Expressions in m, Ixx, Iyy, Izz
    B: np.ndarray  # (12, 4) Expressions
    symbols: list[Variable]  # [m, Ixx, Iyy, Izz]

    def nonzero_entries(self) -> list[tuple[str, Expression]]:
        """``("A[i,j]", A_ij)`` then ``("B[i,j]", B_ij)`` for each nonzero entry."""
        entries = []
        for label, M in (("A", self.A), ("B", self.B)):
            rows, columns = M.shape
            entries += [
                (f"{label}[{i},{j}]", M[i, j])
                for i in range(rows)
                for j in range(columns)
                if not M[i, j].EqualTo(0.0)
            ]
        return entries


def run_hover_study(config: VerificationConfig) -> HoverFinding:
    """Linearises the configured vehicle and PID at hover.

    Args:
        config: its ``vehicle`` and ``pid``.
    """
    vehicle = config.vehicle
    nominal = hover_linearization(vehicle, gains=config.pid)
    mass_scaled = []
    for scale in MASS_SCALES:
        flown = dataclasses.replace(
            vehicle,
            mass=vehicle.mass * scale,
            inertia_xx=vehicle.inertia_xx * scale,
            inertia_yy=vehicle.inertia_yy * scale,
            inertia_zz=vehicle.inertia_zz * scale,
        )
        mass_scaled.append(
            MassScaledHover(
                scale,
                hover_linearization(vehicle, plant_params=flown, gains=config.pid),
            )
        )
    A, B, symbols = parametric_plant_linearization(vehicle)
    return HoverFinding(vehicle, nominal, mass_scaled, A, B, symbols)
