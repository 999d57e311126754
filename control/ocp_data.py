"""The data an OCP of the NMPC takes for one control step, one plan's
evaluation, and what its solvers give back (:mod:`control.ocp`,
:mod:`control.rti`, :mod:`control.nlp`)."""

import dataclasses
from typing import NamedTuple

import numpy as np

from model.fast_increments import IncrementTerms

__all__ = ["OcpData", "PlanEvaluation", "SolverOutcome"]


@dataclasses.dataclass
class OcpData:
    """The data of one OCP: current vertices and state, depth, goal, drift."""

    vertices: np.ndarray  # (N, 2) normalized
    state: np.ndarray | None  # (4,) measured x~; None until computed
    depth: float  # Z [m]
    x_desired: np.ndarray  # (4,)
    target_motion: np.ndarray | None  # (N, 2) ds_dt [1/s], or None
    # b_1 + b_2 and its gradient at x_desired, for the recentring.
    desired_barrier: tuple[float, np.ndarray]
    # (2N, 2N) vertex motion map (model.clipped_region), or None.
    motion_map: np.ndarray | None = None
    # (dof,) the twist applied last, for the R_delta term; None for zero.
    previous_twist: np.ndarray | None = None
    # True for the relaxed OCP of a recovery: no state barriers.
    relaxed: bool = False
    # (dof,) the twist the vehicle makes now, for the actuation lag; None
    # for the twist applied last.
    measured_twist: np.ndarray | None = None
    # (6,) a twist added to every command downstream (the coastline's
    # forward flight), which the prediction includes; None for none.
    feed_forward: np.ndarray | None = None
    # (dof,) the twist R weighs departures from (MpcConfig.twist_reference);
    # None until the first evaluation sets it.
    twist_reference: np.ndarray | None = None


@dataclasses.dataclass
class SolverOutcome:
    """What a solver of the OCP returns for one warm start."""

    plan: np.ndarray  # (n, dof) free twist components [m/s, rad/s]
    success: bool  # the solver's own verdict (checked again by the caller)
    iterations: int  # Gauss-Newton iterations (RTI); 0 where not reported
    message: str  # the solver's own words, for logs


class PlanEvaluation(NamedTuple):
    """One plan's rollout and cost terms, kept for its derivatives."""

    J: float  # J_n; inf where undefined
    x_traj: np.ndarray | None  # (n + 1, 4); None where the polygon degenerates
    s_traj: np.ndarray | None  # (n + 1, N, 2) vertices; None likewise
    nus: np.ndarray  # (n, 6) the twists the camera makes
    dJ_dx: np.ndarray | None  # (n + 1, 4) partial derivatives of J_n
    dJ_dU: np.ndarray | None  # (n, dof)
    error: str  # why the polygon degenerates, or ""
    angle_slope: np.ndarray | None = None  # (n + 1,) of _angle_errors, or None
    # The exact increments' intermediates, for their Jacobians; or None.
    increment_terms: IncrementTerms | None = None
