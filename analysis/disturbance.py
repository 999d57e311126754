"""Lemma 1 (prediction error) and the feasibility bound on the disturbance.

Lemma 1 of the paper: under a given input sequence, ::

    e(k + i | k) = |x~_{k+i} - x^(k + i | k)| <= sum_{j=0}^{i-1} L_f^j xi.

The feasibility condition (eq. (feasibility_condition)): recursive
feasibility needs, for ``m = 0 .. n - 1``, ::

    xi <= (a_eps - a_eps_f) / (L_E L_f^{(n-1)-m} sum_{i=0}^{m} L_f^i)

with ``a_eps = max(p_i) eps_0^2`` (Assumption 5), ``L_E = 2 eps_0
sigma_max(P)`` (Assumption 3) and ``a_eps_f`` in ``(0, a_eps)``; the
binding value is the minimum over ``m``. The paper fixes neither
``eps_0`` nor ``a_eps_f``: the caller chooses them (the report takes
``eps_0`` from the local controller of :mod:`analysis.terminal_set` and
``a_eps_f = a_eps / 2``).

:func:`run_prediction_error_study` checks both on the report's closed
loops (:mod:`analysis.closed_loop`), as a :class:`Lemma1Finding` and a
:class:`FeasibilityCheck`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from analysis.closed_loop import ClosedLoopRecord, DisturbanceSpec
from analysis.config import VerificationConfig
from analysis.lipschitz import Lemma2Finding
from analysis.terminal_set import (
    TerminalSet,
    terminal_cost_lipschitz,
    terminal_level,
)

__all__ = [
    "lemma1_bound",
    "Lemma1Check",
    "check_lemma1",
    "feasibility_xi_bound",
    "FeasibilityCheck",
    "check_feasibility",
    "Lemma1Finding",
    "run_prediction_error_study",
]


def lemma1_bound(L_f: float, xi: float, horizon: int) -> np.ndarray:
    """``sum_{j=0}^{i-1} L_f^j xi`` for ``i = 0 .. horizon``.

    Args:
        L_f: the Lipschitz constant of the nominal system.
        xi: the disturbance bound.
        horizon: n.

    Returns:
        The ``(horizon + 1,)`` bound per step.
    """
    powers = L_f ** np.arange(horizon)
    return xi * np.concatenate([[0.0], np.cumsum(powers)])


@dataclasses.dataclass
class Lemma1Check:
    """Measured prediction errors against Lemma 1's bound."""

    L_f: float  # the Lipschitz constant used
    xi: float  # the disturbance bound used (measured max |xi|)
    bound: np.ndarray  # (n + 1,) the lemma's bound per step i
    worst_error: np.ndarray  # (n + 1,) largest measured e(k + i | k) per i
    holds: bool  # worst_error <= bound at every i
    tightness: float  # max_i worst_error / bound (i >= 1): 1 is tight


def check_lemma1(records: list[ClosedLoopRecord], L_f: float) -> Lemma1Check:
    """Checks Lemma 1 on the open-loop replays of the recorded plans.

    ``xi`` is the largest ``|xi|`` measured along the replays (the
    disturbance the predictions actually met).

    Args:
        records: the closed loops.
        L_f: the Lipschitz constant to check the bound with.
    """
    errors = np.vstack([r.replay_error for r in records])
    errors = errors[np.all(np.isfinite(errors), axis=1)]
    xi = float(np.nanmax(np.concatenate([r.replay_xi for r in records])))
    horizon = errors.shape[1] - 1
    bound = lemma1_bound(L_f, xi, horizon)
    worst = errors.max(axis=0)
    ratio = worst[1:] / bound[1:]
    return Lemma1Check(
        L_f, xi, bound, worst, bool(np.all(worst <= bound + 1e-15)), float(ratio.max())
    )


def feasibility_xi_bound(
    L_f: float, horizon: int, eps0: float, P, a_eps_f_fraction: float = 0.5
) -> dict:
    """The largest ``xi`` of eq. (feasibility_condition), minimised over m.

    Args:
        L_f: the Lipschitz constant of the nominal system.
        horizon: n.
        eps0: the radius of E_N (Assumption 1).
        P: diagonal of P.
        a_eps_f_fraction: ``a_eps_f / a_eps``, in (0, 1).

    Returns:
        ``xi_max``, the ``binding_m`` where it is reached, ``a_eps``,
        ``a_eps_f`` and ``L_E``.

    Raises:
        ValueError: if ``a_eps_f_fraction`` is not in (0, 1).
    """
    if not 0.0 < a_eps_f_fraction < 1.0:
        raise ValueError(f"a_eps_f_fraction must be in (0, 1), got {a_eps_f_fraction}")
    a_eps = terminal_level(eps0, P)
    a_eps_f = a_eps_f_fraction * a_eps
    L_E = terminal_cost_lipschitz(eps0, P)
    n = horizon
    per_m = np.array(
        [
            (a_eps - a_eps_f)
            / (L_E * L_f ** ((n - 1) - m) * np.sum(L_f ** np.arange(m + 1)))
            for m in range(n)
        ]
    )
    return {
        "xi_max": float(per_m.min()),
        "binding_m": int(np.argmin(per_m)),
        "a_eps": a_eps,
        "a_eps_f": a_eps_f,
        "L_E": L_E,
    }


@dataclasses.dataclass
class FeasibilityCheck:
    """The runs' disturbance against the feasibility bound."""

    xi_max_paper: float  # bound with the paper's L_f
    xi_max_lower: float  # bound with the sampled lower bound of L_f
    xi_measured: float  # largest |xi| met along the closed loops
    satisfied_paper: bool  # xi_measured <= xi_max_paper
    terminal_fraction: float  # solves whose predicted x^(k+n|k) is in E_f
    a_eps: float  # E_f = {E <= a_eps}
    eps0: float  # E_N radius


def check_feasibility(
    records: list[ClosedLoopRecord],
    L_f_paper: float,
    L_f_lower: float,
    horizon: int,
    eps0: float,
    P,
) -> FeasibilityCheck:
    """Compares the runs' ``max |xi|`` with eq. (feasibility_condition).

    Also reports how often the NMPC's predicted terminal state satisfied
    the terminal constraint ``E(x^(k+n|k)) <= a_eps`` of eq.
    (initial_ocp) (the implemented OCP has no terminal constraint; this
    says whether one would have been met).

    Args:
        records: the closed loops.
        L_f_paper: the paper's L_f.
        L_f_lower: a lower bound of the true L_f.
        horizon: n.
        eps0: the radius of E_N.
        P: diagonal of P.
    """
    paper = feasibility_xi_bound(L_f_paper, horizon, eps0, P)
    lower = feasibility_xi_bound(L_f_lower, horizon, eps0, P)
    xi = float(np.max(np.concatenate([r.xi for r in records])))
    terminal = np.vstack([r.terminal_error for r in records])
    terminal = terminal[np.all(np.isfinite(terminal), axis=1)]
    E = np.einsum("ki,i,ki->k", terminal, np.asarray(P, dtype=float), terminal)
    return FeasibilityCheck(
        paper["xi_max"],
        lower["xi_max"],
        xi,
        xi <= paper["xi_max"],
        float(np.mean(E <= paper["a_eps"])) if E.size else float("nan"),
        paper["a_eps"],
        eps0,
    )


@dataclasses.dataclass
class Lemma1Finding:
    """Lemma 1 on the report's closed loops, with three values of L_f."""

    runs: int  # closed loops
    steps: int  # control periods per loop
    solver: str  # the NMPC's solver in the loops
    success_fraction: float  # of the solves
    disturbance: DisturbanceSpec  # the target motion the loops met
    paper: Lemma1Check  # with the paper's L_f
    sampled: Lemma1Check  # with the sampled L_f on the nominal box
    unit: Lemma1Check  # with L_f = 1 (the bound i xi)

    @property
    def ratio_at_n(self) -> float:
        """The largest measured ``e(k+n|k)`` over the paper's bound at n."""
        return float(self.paper.worst_error[-1] / self.paper.bound[-1])


def run_prediction_error_study(
    config: VerificationConfig,
    records: list[ClosedLoopRecord],
    lemma2: Lemma2Finding,
    terminal: TerminalSet,
) -> tuple[Lemma1Finding, FeasibilityCheck]:
    """Lemma 1 and the feasibility bound on the closed loops.

    Lemma 1 is checked with the paper's L_f, with the sampled lower bound
    of Lemma 2 on the nominal box and with 1; the feasibility bound with
    the first two.

    Args:
        config: the OCP (horizon, P).
        records: the closed loops.
        lemma2: gives the paper's L_f and the sampled one.
        terminal: gives eps_0.
    """
    L_paper, L_lower = lemma2.paper_L_f, lemma2.nominal_lower
    success = np.concatenate([r.success for r in records])
    lemma1 = Lemma1Finding(
        len(records),
        int(records[0].nu.shape[0]),
        records[0].solver,
        float(success.mean()),
        records[0].disturbance,
        *(check_lemma1(records, L) for L in (L_paper, L_lower, 1.0)),
    )
    feasibility = check_feasibility(
        records, L_paper, L_lower, config.horizon, terminal.eps0, config.P
    )
    return lemma1, feasibility
