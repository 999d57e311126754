"""Stability checks: the plant and PID at hover, and Assumption 2.

- :func:`hover_linearization`: the quadrotor plant in closed loop with the
  cascaded PID, linearised at hover with Drake's ``Linearize``; its
  eigenvalues and damping ratios.
- :func:`parametric_plant_linearization`: the plant's ``A`` and ``B`` at
  hover with mass and principal inertias as symbols (``ToSymbolic``, the
  mass and inertia set in the Context's numeric parameter, and a symbolic
  Jacobian).
- :func:`check_assumption_2`: the paper's Assumption 2 made concrete with
  the classical IBVS law ``h = -lambda g_free^+ e`` on the drone's free
  components and ``E = e'Pe``: ``E(f(x, h)) - E(x) <= -F(x, h)`` on the
  terminal set ``|e| <= eps_0``, by sampling polygons on the model, and by
  a sum-of-squares program on a polynomial surrogate
  (:func:`sos_assumption_2`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram
from pydrake.symbolic import Expression, Jacobian, Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Linearize

from analysis.config import VerificationConfig
from analysis.evaluate import to_rational_function
from model.barriers import input_barrier_and_gradient, state_barrier_and_gradient
from model.polygon import feature_interaction_matrix, polygon_state
from model.prediction import euler_step
from systems.cascaded_pid import CascadedPidController
from systems.quadrotor_plant import QuadrotorParams, QuadrotorPlant

__all__ = [
    "HoverLinearization",
    "hover_linearization",
    "parametric_plant_linearization",
    "ibvs_law",
    "ibvs_gain_matrix",
    "Assumption2Result",
    "check_assumption_2",
    "sos_assumption_2",
    "IssCheck",
    "check_iss",
    "simplify_monomial_ratio",
]

# Plant states that the velocity-controlled loop does not feed back at
# hover: position x, y, z and yaw (pure integrators of the velocities).
POSITION_AND_YAW = (0, 1, 2, 5)


@dataclasses.dataclass
class HoverLinearization:
    """The closed loop plant + PID linearised at hover."""

    A: np.ndarray  # (24, 24): plant state (12) then PID state (12)
    eigenvalues: np.ndarray  # of A
    reduced_eigenvalues: np.ndarray  # of A without POSITION_AND_YAW
    damping: np.ndarray  # -Re/|lambda| of reduced_eigenvalues
    residual: float  # |xdot| at the linearisation point (0 at equilibrium)

    @property
    def stable(self) -> bool:
        """All eigenvalues but the position and yaw integrators in Re < 0."""
        return bool(np.all(self.reduced_eigenvalues.real < 0))


def _closed_loop(plant_params, controller_params):
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", QuadrotorPlant(plant_params))
    pid = builder.AddNamedSystem("pid", CascadedPidController(controller_params))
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
) -> HoverLinearization:
    """Linearises plant + PID at hover, zero velocity command.

    The PID's integrators at hover are found by simulating from level
    hover with a zero command for ``settle_time`` seconds (the loop
    settles; ``residual`` reports how well).

    Parameters
    ----------
    params : QuadrotorParams
        The vehicle the PID is built for (default ``iris()``).
    settle_time : float
        Simulated time to reach the equilibrium [s].
    plant_params : QuadrotorParams
        The vehicle actually flown, if not ``params`` (a mass or inertia
        error the PID does not know about).
    """
    params = QuadrotorParams.iris() if params is None else params
    plant_params = params if plant_params is None else plant_params
    diagram, plant, _ = _closed_loop(plant_params, params)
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

    Returns
    -------
    (A, B, symbols)
        ``(12, 12)`` and ``(12, 4)`` arrays of Expressions and the list
        ``[m, Ixx, Iyy, Izz]``.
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


# ------------------------------------------------------------ Assumption 2


def ibvs_law(s, x_tilde, config: VerificationConfig, gain: float):
    """The local controller ``h = -lambda g_free^+ (x~ - x~_des)``.

    ``g_free`` is g (exact, closed form) restricted to the drone's free
    components ``config.free_components``; the other inputs are zero.
    """
    g = feature_interaction_matrix(s, config.depth)
    free = list(config.free_components)
    nu = np.zeros(6)
    nu[free] = -gain * np.linalg.pinv(g[:, free]) @ (x_tilde - config.x_desired())
    return nu


def ibvs_gain_matrix(config: VerificationConfig, gain: float) -> np.ndarray:
    """``K`` with ``h = K e`` at the desired polygon, ``(6, 4)``.

    Rows of the components the drone does not move are zero.
    """
    free = list(config.free_components)
    G = feature_interaction_matrix(config.desired_vertices(), config.depth)
    K = np.zeros((6, 4))
    K[free] = -gain * np.linalg.pinv(G[:, free])
    return K


@dataclasses.dataclass
class Assumption2Result:
    """Sampled check of Assumption 2 for one gain lambda."""

    gain: float  # lambda [1/s]
    eps0: float  # radius of the terminal set E_N in |e|
    samples: int  # polygons with |e| <= eps0 checked
    fraction_holding: float  # of samples with E(f) - E + F <= 0
    worst_margin: float  # min of -(E(f) - E + F) (negative: fails)
    worst_error: np.ndarray  # e at the worst sample
    inputs_within_limits: float  # fraction of samples with |h_p| < nu_max_p
    P_scale_needed: float  # smallest k with the check holding for k P


def _random_polygons(config: VerificationConfig, count: int, spread: float, rng):
    """Desired polygon moved, scaled, turned and perturbed a little."""
    base = config.desired_vertices()
    for _ in range(count):
        angle = rng.uniform(-spread, spread)
        c, si = np.cos(angle), np.sin(angle)
        scale = np.exp(rng.uniform(-spread, spread))
        shift = rng.uniform(-spread, spread, 2)
        noise = rng.normal(0.0, 0.1 * spread * config.desired_radius, base.shape)
        yield (base @ np.array([[c, si], [-si, c]])) * scale + shift + noise


def check_assumption_2(
    config: VerificationConfig,
    gain: float,
    eps0: float,
    samples: int = 2000,
    seed: int = 0,
) -> Assumption2Result:
    """Samples polygons with ``|e| <= eps0`` and checks Assumption 2.

    The next state is the model's Euler step (eq. (discrete_time_system))
    under ``h``; ``F`` is the full stage cost (quadratic terms and both
    barriers, eq. (initial_ocp)).
    """
    rng = np.random.default_rng(seed)
    x_des = config.x_desired()
    P, Q, R = np.diag(config.P), np.diag(config.Q), np.diag(config.R)
    nu_max = np.asarray(config.nu_max)
    decrease, cost, errors, within = [], [], [], []
    spread = 0.5
    while len(errors) < samples and spread > 1e-4:
        accepted = 0
        for s in _random_polygons(config, 4 * samples, spread, rng):
            try:
                x = polygon_state(s)
            except ValueError:
                continue
            e = x - x_des
            if np.linalg.norm(e) > eps0:
                continue
            nu = ibvs_law(s, x, config, gain)
            _, x_next = euler_step(s, x, nu, config.depth, config.dt)
            e_next = x_next - x_des
            B_x, _ = state_barrier_and_gradient(x[None, :], x_des, config.barriers)
            B_nu, _ = input_barrier_and_gradient(nu[None, :], nu_max)
            decrease.append(e @ P @ e - e_next @ P @ e_next)
            cost.append(e @ Q @ e + nu @ R @ nu + B_x[0] + B_nu[0])
            errors.append(e)
            within.append(bool(np.all(np.abs(nu) < nu_max)))
            accepted += 1
            if len(errors) >= samples:
                break
        if accepted < samples // 4:
            spread *= 0.5
    decrease, cost = np.array(decrease), np.array(cost)
    margin = decrease - cost
    worst = int(np.argmin(margin))
    with np.errstate(divide="ignore", invalid="ignore"):
        needed = np.where(decrease > 0, cost / decrease, np.inf)
    return Assumption2Result(
        gain,
        eps0,
        len(errors),
        float(np.mean(margin >= 0)),
        float(margin[worst]),
        np.array(errors[worst]),
        float(np.mean(within)),
        float(np.max(needed)),
    )


def sos_assumption_2(config: VerificationConfig, gain: float, eps0: float):
    """Assumption 2 on a polynomial surrogate, as a sum-of-squares program.

    The surrogate (what is certified, and what is not):

    - g is frozen at the desired polygon, ``G = g_free(s_des)``, so the
      closed loop under ``h = -lambda G^+ e`` is linear in e;
    - ``B_x`` is dropped: it is zero where both constraints are on their
      plateau, which the caller checks holds on the ball (the report
      samples it);
    - ``B_nu(nu) = sum 2 nu_p^2 / (m_p (m_p^2 - nu_p^2))`` is replaced by
      its upper bound ``sum 2 nu_p^2 / (m_p (m_p^2 - nubar_p^2))`` with
      ``nubar_p`` the largest ``|h_p|`` on the ball (valid if below
      ``m_p``).

    Then ``p(e) = E(e) - E(e+) - F(e, h(e))`` is a quadratic form in e, and
    the program asks that it be a sum of squares (for a homogeneous
    quadratic, non-negativity on the ball ``|e| <= eps0``, non-negativity
    everywhere and SOS coincide: the certificate is the LMI ``W >= 0``).

    Returns
    -------
    dict
        ``feasible`` (the solver's verdict), ``solver``, ``min_eig`` of
        the quadratic form of ``p`` (the certificate's margin), ``nubar``,
        ``P_scale_needed`` (the smallest k for which ``k P`` passes; the
        decrease ``P - C'PC`` of the frozen closed loop ``C`` is definite
        for ``0 < lambda dt < 2``).
    """
    s_des = config.desired_vertices()
    K = ibvs_gain_matrix(config, gain)
    closed = np.eye(4) + config.dt * feature_interaction_matrix(s_des, config.depth) @ K
    nu_max = np.asarray(config.nu_max)
    nubar = eps0 * np.linalg.norm(K, axis=1)
    if np.any(nubar >= nu_max):
        return {
            "feasible": False,
            "solver": "none",
            "min_eig": -np.inf,
            "nubar": nubar,
            "P_scale_needed": np.inf,
            "reason": "h leaves the input limits on the ball",
        }
    barrier_weights = 2.0 / (nu_max * (nu_max**2 - nubar**2))
    P, Q, R = np.diag(config.P), np.diag(config.Q), np.diag(config.R)
    decrease = P - closed.T @ P @ closed
    cost = Q + K.T @ (R + np.diag(barrier_weights)) @ K
    W = 0.5 * (decrease + decrease.T) - cost
    # The smallest k with k * decrease - cost >= 0 (scaling P by k).
    D = np.linalg.cholesky(0.5 * (decrease + decrease.T))
    D_inv = np.linalg.inv(D)
    scale_needed = float(np.linalg.eigvalsh(D_inv @ cost @ D_inv.T)[-1])

    # p is a homogeneous quadratic, so p >= 0 on the ball iff everywhere,
    # and an S-procedure multiplier would be 0: the program is "p is SOS".
    # A positive diagonal congruence S W S (PSD-ness is kept) conditions it:
    # the raw entries span seven orders of magnitude.
    S = np.diag(1.0 / np.sqrt(np.maximum(np.abs(np.diag(W)), 1e-300)))
    prog = MathematicalProgram()
    z = prog.NewIndeterminates(4, "z")
    prog.AddSosConstraint(z @ (S @ W @ S) @ z)
    solver = ClarabelSolver()
    result = solver.Solve(prog)
    return {
        "feasible": bool(result.is_success()),
        "solver": solver.solver_id().name(),
        "min_eig": float(np.linalg.eigvalsh(W)[0]),
        "nubar": nubar,
        "P_scale_needed": scale_needed,
        "reason": "" if result.is_success() else str(result.get_solution_result()),
    }


# ------------------------------------------------------------ ISS (Lemma 5)


@dataclasses.dataclass
class IssCheck:
    """J* along the closed loops as a candidate ISS Lyapunov function."""

    steps: int  # consecutive pairs of successful solves
    fraction_decreasing: float  # of those with J*(k) < J*(k-1)
    largest_increase: float  # max of J*(k) - J*(k-1) (negative: always fell)
    L_z0: float  # Lemma 5's constant for m = 0
    violations: int  # steps with Delta J* above Lemma 5's bound
    largest_bound_use: float  # max of Delta J* / bound where bound > 0


def check_iss(records, L_f, L_F, L_E, horizon, c_lower) -> IssCheck:
    """Lemma 5 for ``m = 0`` along recorded closed loops.

    ``Delta J*_0 = J*(k) - J*(k-1) <= L_z0 e(k | k-1) - F_lower(x~_{k-1})``
    with ``L_z0 = L_E L_f^{n-1} + L_F (L_f^{n-1} - 1) / (L_f - 1)``,
    ``e(k | k-1)`` the measured one-step prediction error and
    ``F_lower(x~) = c_lower |x~|^2`` as Lemma 4 prints it.
    """
    n = horizon
    L_z0 = L_E * L_f ** (n - 1) + L_F * (L_f ** (n - 1) - 1.0) / (L_f - 1.0)
    increases, bounds = [], []
    for r in records:
        for k in range(1, r.cost.size):
            if not (r.success[k] and r.success[k - 1]):
                continue
            increases.append(r.cost[k] - r.cost[k - 1])
            bounds.append(
                L_z0 * r.one_step_error[k - 1] - c_lower * r.x[k - 1] @ r.x[k - 1]
            )
    increases, bounds = np.array(increases), np.array(bounds)
    positive = bounds > 0
    return IssCheck(
        int(increases.size),
        float(np.mean(increases < 0)),
        float(increases.max()),
        float(L_z0),
        int(np.sum(increases > bounds)),
        float(np.max(increases[positive] / bounds[positive]))
        if np.any(positive)
        else float("nan"),
    )


def simplify_monomial_ratio(e) -> Expression:
    """Cancels a rational expression whose denominator is one monomial.

    The symbolic plant's Jacobian comes out as ``p / (Ixx^2 Iyy^2 Izz^2)``
    with ``p`` sharing most of the denominator; this divides each term of
    ``p`` by it and drops terms below ``1e-12`` in magnitude. Other
    expressions are returned unchanged.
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
