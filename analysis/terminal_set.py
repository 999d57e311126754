"""The terminal ingredients of the paper's OCP, made concrete.

The paper leaves the local controller ``h`` of Assumptions 2 and 4 and the
radius ``eps_0`` of the set ``E_N = {|e| <= eps_0}`` (Assumption 1)
unspecified. The studies take:

- ``h = -lambda g_free^+ e``, the classical IBVS law on the drone's free
  twist components (:func:`ibvs_law`), with ``K`` its gain matrix at the
  desired polygon (:func:`ibvs_gain_matrix`);
- ``eps_0`` half the radius on which ``h`` keeps within the input limits
  (:func:`terminal_radius`), with :data:`REFERENCE_GAIN` as ``lambda``;
- ``E = e'Pe``, so ``a_eps = max(p_i) eps_0^2`` (Assumption 5) and
  ``L_E = 2 eps_0 sigma_max(P)`` (Assumption 3).

The feasibility bound on the disturbance (:mod:`analysis.disturbance`) and
Lemma 5 (:mod:`analysis.stability`) both read them from here.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from analysis.config import VerificationConfig
from model.polygon import feature_interaction_matrix

__all__ = [
    "REFERENCE_GAIN",
    "ibvs_law",
    "ibvs_gain_matrix",
    "terminal_radius",
    "terminal_level",
    "terminal_cost_lipschitz",
    "TerminalSet",
    "terminal_set",
]

# lambda of the IBVS law that fixes eps_0 for the feasibility bound and
# Lemma 5 [1/s].
REFERENCE_GAIN = 1.0


def ibvs_law(s, x_tilde, config: VerificationConfig, gain: float) -> np.ndarray:
    """The local controller ``h = -lambda g_free^+ (x~ - x~_des)``.

    Args:
        s: ``(N, 2)`` vertices [normalized].
        x_tilde: ``(4,)`` polygon state of ``s``.
        config: the OCP (depth, free components, desired polygon).
        gain: lambda [1/s].

    Returns:
        The ``(6,)`` twist; ``g_free`` is g (exact, closed form) restricted
        to ``config.free_components``, and the other inputs are zero.
    """
    g = feature_interaction_matrix(s, config.depth)
    free = list(config.free_components)
    nu = np.zeros(6)
    nu[free] = -gain * np.linalg.pinv(g[:, free]) @ (x_tilde - config.x_desired())
    return nu


def ibvs_gain_matrix(config: VerificationConfig, gain: float) -> np.ndarray:
    """``K`` with ``h = K e`` at the desired polygon.

    Args:
        config: the OCP.
        gain: lambda [1/s].

    Returns:
        The ``(6, 4)`` gain; rows of the components the drone does not
        move are zero.
    """
    free = list(config.free_components)
    G = feature_interaction_matrix(config.desired_vertices(), config.depth)
    K = np.zeros((6, 4))
    K[free] = -gain * np.linalg.pinv(G[:, free])
    return K


def terminal_radius(config: VerificationConfig, gain: float) -> float:
    """``eps_0``: half the radius on which ``h = K e`` keeps within the limits.

    Args:
        config: the OCP (input limits).
        gain: lambda of ``h`` [1/s].
    """
    K = ibvs_gain_matrix(config, gain)
    norms = np.linalg.norm(K, axis=1)
    free = norms > 0
    return 0.5 * float(np.min(config.nu_max[free] / norms[free]))


def terminal_level(eps0: float, P) -> float:
    """``a_eps = max(p_i) eps_0^2`` of Assumption 5.

    Args:
        eps0: the radius of ``E_N``.
        P: diagonal of P.
    """
    return float(np.max(np.asarray(P, dtype=float)) * eps0**2)


def terminal_cost_lipschitz(eps0: float, P) -> float:
    """``L_E = 2 eps_0 sigma_max(P)`` of Assumption 3 (P diagonal).

    Args:
        eps0: the radius of ``E_N``.
        P: diagonal of P.
    """
    return 2.0 * eps0 * float(np.max(np.asarray(P, dtype=float)))


@dataclasses.dataclass
class TerminalSet:
    """``E_N`` and ``E_f`` of the studies, with their constants."""

    gain: float  # lambda of the IBVS law h [1/s]
    eps0: float  # radius of E_N in |e| [x~ units]
    a_eps: float  # E_f = {e'Pe <= a_eps} [cost]
    L_E: float  # Lipschitz constant of E on E_N [cost per x~ unit]


def terminal_set(
    config: VerificationConfig, gain: float = REFERENCE_GAIN
) -> TerminalSet:
    """The terminal set of the IBVS law with gain ``gain``.

    Args:
        config: the OCP.
        gain: lambda [1/s].
    """
    eps0 = terminal_radius(config, gain)
    return TerminalSet(
        gain,
        eps0,
        terminal_level(eps0, config.P),
        terminal_cost_lipschitz(eps0, config.P),
    )
