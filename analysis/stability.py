"""Stability: Assumption 2 with a concrete local controller, and Lemma 5.

- :func:`check_assumption_2`: the paper's Assumption 2 made concrete with
  the classical IBVS law ``h = -lambda g_free^+ e`` on the drone's free
  components and ``E = e'Pe`` (:mod:`analysis.terminal_set`):
  ``E(f(x, h)) - E(x) <= -F(x, h)`` on the terminal set ``|e| <= eps_0``,
  by sampling polygons on the model, and by a sum-of-squares program on a
  polynomial surrogate (:func:`sos_assumption_2`);
- :func:`check_iss`: Lemma 5 for ``m = 0``, J* as an ISS Lyapunov
  function along recorded NMPC closed loops.

:func:`run_assumption_2_study` and :func:`run_iss_study` give the
report's :class:`Assumption2Finding` and :class:`IssCheck`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from analysis.closed_loop import ClosedLoopRecord
from analysis.config import VerificationConfig
from analysis.lipschitz import Lemma2Finding
from analysis.stage_cost_bounds import Lemma3Finding, lemma4_constant
from analysis.terminal_set import (
    TerminalSet,
    ibvs_gain_matrix,
    ibvs_law,
    terminal_radius,
)
from model.cost import stage_costs_and_gradients
from model.polygon import feature_interaction_matrix, polygon_state
from model.prediction import euler_step

__all__ = [
    "SOS_SCALE_FACTORS",
    "Assumption2Result",
    "check_assumption_2",
    "SosCertificate",
    "sos_assumption_2",
    "Assumption2Row",
    "Assumption2Finding",
    "run_assumption_2_study",
    "IssCheck",
    "check_iss",
    "run_iss_study",
]

# Factors of the exact P scale k at which the SOS program is solved again,
# to show that k separates infeasible from feasible [-].
SOS_SCALE_FACTORS = (0.99, 1.01)


# ------------------------------------------------------------ Assumption 2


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
    barriers, eq. (initial_ocp), :func:`model.cost.stage_costs_and_gradients`).

    Args:
        config: the OCP.
        gain: lambda of ``h`` [1/s].
        eps0: the radius of ``E_N`` in ``|e|``.
        samples: polygons to check.
        seed: seed of the polygons.
    """
    rng = np.random.default_rng(seed)
    x_des = config.x_desired()
    P = np.diag(config.P)
    nu_max = np.asarray(config.nu_max)
    decrease, states, inputs, errors, within = [], [], [], [], []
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
            decrease.append(e @ P @ e - e_next @ P @ e_next)
            states.append(x)
            inputs.append(nu)
            errors.append(e)
            within.append(bool(np.all(np.abs(nu) < nu_max)))
            accepted += 1
            if len(errors) >= samples:
                break
        if accepted < samples // 4:
            spread *= 0.5
    cost, _, _ = stage_costs_and_gradients(
        np.reshape(states, (-1, 4)),
        np.reshape(inputs, (-1, 6)),
        x_des,
        config.Q,
        config.R,
        config.barriers,
        nu_max,
    )
    decrease = np.array(decrease)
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


@dataclasses.dataclass
class SosCertificate:
    """The sum-of-squares program of :func:`sos_assumption_2`."""

    feasible: bool  # the solver's verdict
    solver: str  # its name, or "none" when the program was not posed
    min_eig: float  # smallest eigenvalue of the quadratic form of p
    nubar: np.ndarray  # (6,) largest |h_p| on the ball [m/s, rad/s]
    P_scale_needed: float  # smallest k for which k P passes
    reason: str  # why it failed ("" when feasible)


def sos_assumption_2(
    config: VerificationConfig, gain: float, eps0: float
) -> SosCertificate:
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
    The decrease ``P - C'PC`` of the frozen closed loop ``C`` is definite
    for ``0 < lambda dt < 2``, so the smallest passing scale of P is exact.

    Args:
        config: the OCP.
        gain: lambda of ``h`` [1/s].
        eps0: the radius of the ball.
    """
    s_des = config.desired_vertices()
    K = ibvs_gain_matrix(config, gain)
    closed = np.eye(4) + config.dt * feature_interaction_matrix(s_des, config.depth) @ K
    nu_max = np.asarray(config.nu_max)
    nubar = eps0 * np.linalg.norm(K, axis=1)
    if np.any(nubar >= nu_max):
        return SosCertificate(
            False,
            "none",
            -np.inf,
            nubar,
            np.inf,
            "h leaves the input limits on the ball",
        )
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
    return SosCertificate(
        bool(result.is_success()),
        solver.solver_id().name(),
        float(np.linalg.eigvalsh(W)[0]),
        nubar,
        scale_needed,
        "" if result.is_success() else str(result.get_solution_result()),
    )


@dataclasses.dataclass
class Assumption2Row:
    """Assumption 2 for one gain: sampled, and the SOS surrogate."""

    gain: float  # lambda [1/s]
    eps0: float  # radius of E_N for this gain
    sampled: Assumption2Result
    sos: SosCertificate
    # The SOS verdict with P scaled by each SOS_SCALE_FACTORS entry times
    # the exact scale k; None when k is infinite.
    scaled_P_feasible: tuple[bool, ...] | None


@dataclasses.dataclass
class Assumption2Finding:
    """Assumption 2 with the IBVS law, one row per gain."""

    rows: list[Assumption2Row]
    P_below_Q: bool  # P <= Q entrywise: then no local controller can work


def _scaled_P(config: VerificationConfig, scale: float) -> VerificationConfig:
    """``config`` with the terminal weight P multiplied by ``scale``."""
    return dataclasses.replace(
        config, mpc=dataclasses.replace(config.mpc, P=tuple(config.P * scale))
    )


def run_assumption_2_study(
    config: VerificationConfig, gains, samples: int, seed: int
) -> Assumption2Finding:
    """Checks Assumption 2 for each IBVS gain, on ``E_N`` of that gain.

    Args:
        config: the OCP.
        gains: the lambdas of ``h`` [1/s].
        samples: polygons sampled per gain.
        seed: seed of the polygons.
    """
    rows = []
    for gain in gains:
        radius = terminal_radius(config, gain)
        sampled = check_assumption_2(config, gain, radius, samples, seed)
        sos = sos_assumption_2(config, gain, radius)
        k = sos.P_scale_needed
        scaled = (
            tuple(
                sos_assumption_2(_scaled_P(config, factor * k), gain, radius).feasible
                for factor in SOS_SCALE_FACTORS
            )
            if np.isfinite(k)
            else None
        )
        rows.append(Assumption2Row(gain, radius, sampled, sos, scaled))
    return Assumption2Finding(rows, bool(np.all(config.P <= config.Q)))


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

    Args:
        records: the closed loops (:class:`ClosedLoopRecord`).
        L_f: Lemma 2's constant.
        L_F: Lemma 3's constant.
        L_E: Assumption 3's constant.
        horizon: n.
        c_lower: Lemma 4's constant.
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


def run_iss_study(
    config: VerificationConfig,
    records: list[ClosedLoopRecord],
    lemma2: Lemma2Finding,
    lemma3: Lemma3Finding,
    terminal: TerminalSet,
) -> IssCheck:
    """Lemma 5 along the closed loops with the paper's constants.

    Args:
        config: the OCP (horizon, Lemma 4's constant).
        records: the closed loops.
        lemma2: gives the paper's L_f.
        lemma3: gives the paper's L_F on the barriers' plateau.
        terminal: gives L_E.
    """
    return check_iss(
        records,
        lemma2.paper_L_f,
        lemma3.plateau.paper,
        terminal.L_E,
        config.horizon,
        lemma4_constant(config),
    )
