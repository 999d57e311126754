"""NMPC closed loops with a known, bounded disturbance, recorded for the checks.

The loop is the paper's first study (a free camera with roll and pitch
held at zero; with ``dof = 4`` the NMPC moves ``vx, vy, vz, wz``). The
"true" image dynamics are the point interaction model (eq.
(flow_features)) plus a target motion the controller is *not* told about::

    s_{k+1} = s_k + L(s_k) nu_k dt + w_k dt,    |w_k|_inf <= drift + noise,

integrated with ``substeps`` Euler steps per control period (so the
discretisation error of the NMPC's one-step model is part of the
disturbance too). ``w_k`` is a constant drift of all vertices plus a seeded
uniform noise per vertex and step: an unmodelled target motion and the
extractor's jitter. The disturbance on x~ the paper writes as ``xi_k``
(eq. (discrete_time_system_perturbed)) is then *measured*::

    xi_k = x~(s_{k+1}) - [x~(s_k) + g(s_k) nu_k dt],

the gap between the true next state and the NMPC's nominal prediction.

For Lemma 1, every successful plan is also replayed open loop on the true
system from the state it was computed at, under the same disturbance
realisation: the gap between that and the plan's predicted states is
the prediction error ``e(k + i | k)`` the lemma bounds.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from analysis.config import VerificationConfig
from control.mpc import VisualServoMpc
from model.polygon import polygon_state
from model.prediction import euler_step

__all__ = [
    "DisturbanceSpec",
    "ClosedLoopRecord",
    "initial_polygon",
    "run_closed_loop",
    "run_closed_loops",
]


@dataclasses.dataclass
class DisturbanceSpec:
    """A bounded target motion on the image plane."""

    drift: tuple[float, float] = (0.02, -0.01)  # constant vertex velocity [1/s]
    noise: float = 0.02  # bound of the uniform per-vertex velocity noise [1/s]
    seed: int = 0  # seed of the noise (a seed reproduces a run)

    def bound(self) -> float:
        """The largest ``|w_k|_inf`` [1/s]."""
        return float(np.max(np.abs(self.drift)) + self.noise)


@dataclasses.dataclass
class ClosedLoopRecord:
    """What one closed loop did, step by step (``k = 0 .. steps - 1``)."""

    x: np.ndarray  # (steps + 1, 4) true x~
    nu: np.ndarray  # (steps, 6) applied twists
    cost: np.ndarray  # (steps,) J* of each solve (inf on failure)
    success: np.ndarray  # (steps,) bool
    xi: np.ndarray  # (steps,) |xi_k| measured along the loop
    one_step_error: np.ndarray  # (steps,) |x~_{k+1} - x^(k+1 | k)|
    replay_error: np.ndarray  # (steps, n + 1) e(k + i | k); NaN on failure
    replay_xi: np.ndarray  # (steps,) max |xi| along each open-loop replay
    terminal_error: np.ndarray  # (steps, 4) predicted e at k + n
    solver: str  # the NMPC's solver
    disturbance: DisturbanceSpec  # the target motion the loop met


def initial_polygon(config: VerificationConfig, seed: int = 0) -> np.ndarray:
    """The desired polygon moved, turned and scaled.

    Args:
        config: gives the desired polygon.
        seed: seed of the move, turn and scale.

    Returns:
        The ``(N, 2)`` vertices [normalized].
    """
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0.1, 0.3) * rng.choice([-1, 1])
    c, s = np.cos(angle), np.sin(angle)
    scale = rng.uniform(0.75, 0.9)
    shift = rng.uniform(0.1, 0.25, 2) * rng.choice([-1, 1], 2)
    return (config.desired_vertices() @ np.array([[c, s], [-s, c]])) * scale + shift


def _true_step(s, nu, w, config, substeps):
    h = config.dt / substeps
    for _ in range(substeps):
        s, _ = euler_step(s, np.zeros(4), nu, config.depth, h, ds_dt=w)
    return s


def _disturbances(spec: DisturbanceSpec, N: int, count: int):
    rng = np.random.default_rng(spec.seed)
    return np.asarray(spec.drift)[None, None, :] + rng.uniform(
        -spec.noise, spec.noise, size=(count, N, 2)
    )


def run_closed_loop(
    config: VerificationConfig,
    disturbance: DisturbanceSpec,
    steps: int,
    start_seed: int = 0,
    substeps: int = 10,
) -> ClosedLoopRecord:
    """Runs the NMPC of ``config.mpc`` against the disturbed image dynamics.

    Args:
        config: the NMPC's configuration and the scene.
        disturbance: the target motion (unknown to the controller:
            ``ds_dt = None``).
        steps: control periods.
        start_seed: seed of the initial polygon (:func:`initial_polygon`).
        substeps: Euler sub-steps of the true dynamics per period.
    """
    n = config.horizon
    mpc = VisualServoMpc(config.mpc, config.barriers.fov_bounds)
    x_des = config.x_desired()
    s = initial_polygon(config, start_seed)
    N = s.shape[0]
    w = _disturbances(disturbance, N, steps + n)
    xs, nus, costs, successes, xis, one_step = [polygon_state(s)], [], [], [], [], []
    replay = np.full((steps, n + 1), np.nan)
    replay_xi = np.full(steps, np.nan)
    terminal = np.full((steps, 4), np.nan)
    for k in range(steps):
        x = xs[-1]
        nu, stats = mpc.solve(s, config.depth, x_des)
        s_next = _true_step(s, nu, w[k], config, substeps)
        x_next = polygon_state(s_next)
        _, nominal = euler_step(s, x, nu, config.depth, config.dt)
        xis.append(np.linalg.norm(x_next - nominal))
        one_step.append(np.linalg.norm(x_next - stats.predicted_states[1]))
        nus.append(nu)
        costs.append(stats.cost if stats.success else np.inf)
        successes.append(stats.success)
        if stats.success:
            replay[k], replay_xi[k] = _replay(s, stats, w[k : k + n], config, substeps)
            terminal[k] = stats.predicted_states[-1] - x_des
        s = s_next
        xs.append(x_next)
    return ClosedLoopRecord(
        np.array(xs),
        np.array(nus),
        np.array(costs),
        np.array(successes),
        np.array(xis),
        np.array(one_step),
        replay,
        replay_xi,
        terminal,
        config.mpc.solver,
        disturbance,
    )


def _replay(s, stats, w, config, substeps):
    """Applies a plan open loop on the true system: ``e(k+i|k)`` and max xi."""
    errors, xi_max = [0.0], 0.0
    x = polygon_state(s)
    for i, nu in enumerate(stats.plan):
        s_next = _true_step(s, nu, w[i], config, substeps)
        x_next = polygon_state(s_next)
        _, nominal = euler_step(s, x, nu, config.depth, config.dt)
        xi_max = max(xi_max, float(np.linalg.norm(x_next - nominal)))
        errors.append(float(np.linalg.norm(x_next - stats.predicted_states[i + 1])))
        s, x = s_next, x_next
    return np.array(errors), xi_max


def run_closed_loops(
    config: VerificationConfig,
    runs: int,
    steps: int,
    solver: str,
    max_solve_time: float,
    seed: int,
) -> list[ClosedLoopRecord]:
    """The report's closed loops: seeded starts, seeded disturbances.

    Run ``k`` starts from :func:`initial_polygon` with seed ``seed + k``
    against the default :class:`DisturbanceSpec` with the same seed.

    Args:
        config: the NMPC's configuration and the scene.
        runs: number of closed loops.
        steps: control periods per loop.
        solver: the NMPC's solver for these loops ("ipopt" or "rti").
        max_solve_time: the NMPC's wall-time cap per solve [s].
        seed: seed of the first loop.
    """
    mpc = dataclasses.replace(config.mpc, solver=solver, max_solve_time=max_solve_time)
    loop_config = dataclasses.replace(config, mpc=mpc)
    return [
        run_closed_loop(
            loop_config,
            DisturbanceSpec(seed=seed + k),
            steps,
            start_seed=seed + k,
        )
        for k in range(runs)
    ]
