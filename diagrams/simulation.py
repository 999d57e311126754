"""Running a closed-loop diagram: progress, a non-finite monitor, results.

:func:`RunSimulation` advances a diagram built by one of the factories in
this package to the scenario's duration in steps of :data:`ADVANCE_STEP`,
with a progress bar on a terminal, and returns a typed
:class:`SimulationResult` read from the diagram's loggers, whatever ended
the run: its ``outcome`` is ``"completed"``, ``"interrupted"`` (a stop was
requested between two steps) or ``"failed"`` (a monitor saw a non-finite
continuous or discrete state, a system raised, or no frame had a valid
target), and ``termination`` says why.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import EventStatus

from control.config import STATS_FIELDS
from diagrams.loop import ClosedLoopDiagram
from diagrams.scenario_io import check_simulator_config
from diagrams.scenarios import SensingAndControlConfig
from model.barriers import (
    StateBarrierParams,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
)
from model.camera import CameraIntrinsics
from model.status import FeatureStatus
from systems.free_camera import FreeFlyingCameraState
from systems.quadrotor_plant import QuadrotorState

__all__ = [
    "ADVANCE_STEP",
    "FEATURE_COLUMNS",
    "CAMERA_TWIST_COLUMNS",
    "SUMMARY_UNITS",
    "FeatureErrors",
    "SimulationResult",
    "RunSimulation",
    "RunScenario",
    "feature_errors",
    "margin_ratios",
]

# Simulated time between two checks for a stop request (and progress) [s].
ADVANCE_STEP = 0.5

# The columns of the logged polygon state x~ (and of the desired one).
FEATURE_COLUMNS = ("xbar", "ybar", "log_area", "tan_angle")
_FEATURE_UNITS = ("normalized", "normalized", "log(normalized^2)", "-")

# The columns of the commanded twist of the level camera.
CAMERA_TWIST_COLUMNS = ("vx", "vy", "vz", "wx", "wy", "wz")
_CAMERA_TWIST_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")

# The vehicles whose state layouts the run may log.
_VEHICLE_STATES = (QuadrotorState, FreeFlyingCameraState)

# The units of the summary's values, by key.
SUMMARY_UNITS = {
    **{
        f"{kind}_{name}": unit
        for kind in ("final", "tail_mean_abs")
        for name, unit in (
            ("centroid_u", "px"),
            ("centroid_v", "px"),
            ("area", "fraction of the desired area"),
            ("angle", "deg"),
        )
    },
    "min_L1": "- (1 outside the margin, 0 at the field-of-view edge)",
    "min_L2": "- (1 outside the margin, 0 at an area bound)",
    "min_fov_margins": "field-of-view margins gamma (0 at the edge)",
    "min_area_margins": "area margins delta (0 at a bound)",
    "lost_fraction": "fraction of control samples",
    "valid_fraction": "fraction of control samples",
    "simulated_time": "s",
    "wall_time": "s",
}


@dataclasses.dataclass
class FeatureErrors:
    """The paper's error plots, as time series (one value per sample)."""

    centroid_u: np.ndarray  # centroid error along u [px]
    centroid_v: np.ndarray  # centroid error along v [px]
    area: np.ndarray  # normalised area error (sigma - sigma_des) / sigma_des [-]
    angle: np.ndarray  # orientation error atan(x~_4) - atan(x~_4_des) [deg]
    L1: np.ndarray  # field-of-view constraint value [-], 1 far from the edges
    L2: np.ndarray  # area constraint value [-], 1 far from the bounds
    # Distance of the centroid to the nearest field-of-view edge, in units of
    # the margin gamma along that edge's axis [-]: the barrier acts below 1
    # (L1 < 1); 0 is the edge.
    fov_margins: np.ndarray
    # Distance of the area to the nearer area bound, in units of the margin
    # delta [-]: the barrier acts below 1 (L2 < 1); 0 is the bound.
    area_margins: np.ndarray


def margin_ratios(features: np.ndarray, barrier: StateBarrierParams):
    """The barriers' arguments ``rho`` for ``(K, 4)`` polygon states.

    ``rho = d / margin``, the distance to the constraint boundary in units
    of the margin (model/barriers.py): the barrier acts where ``rho < 1``
    and the boundary is ``rho = 0``; ``L = bump(rho)``.

    Returns:
        ``(rho_1, rho_2)``, each ``(K,)``: the field of view's (the
        centroid's nearest edge, over ``gamma`` along its axis) and the
        area's (the nearer bound, over ``delta``).
    """
    features = np.atleast_2d(np.asarray(features, dtype=float))
    x_min, x_max, y_min, y_max = barrier.fov_bounds
    gamma_x, gamma_y = barrier.gamma
    x, y = features[:, 0], features[:, 1]
    rho_1 = np.minimum(
        np.minimum(x - x_min, x_max - x) / gamma_x,
        np.minimum(y - y_min, y_max - y) / gamma_y,
    )
    sigma = np.exp(features[:, 2])
    a_min, a_max = barrier.area_bounds
    rho_2 = np.minimum(sigma - a_min, a_max - sigma) / barrier.delta
    return rho_1, rho_2


def feature_errors(
    features: np.ndarray,
    desired: np.ndarray,
    intrinsics: CameraIntrinsics,
    barrier: StateBarrierParams,
) -> FeatureErrors:
    """Errors of ``(K, 4)`` polygon states against ``(4,)`` desired ones."""
    features = np.atleast_2d(features)
    L1, _ = constraint_L1_and_gradient(features[:, :2], barrier)
    L2, _ = constraint_L2_and_gradient(features[:, 2], barrier)
    rho_1, rho_2 = margin_ratios(features, barrier)
    return FeatureErrors(
        centroid_u=(features[:, 0] - desired[0]) * intrinsics.fx,
        centroid_v=(features[:, 1] - desired[1]) * intrinsics.fy,
        area=np.exp(features[:, 2] - desired[2]) - 1.0,
        angle=np.degrees(np.arctan(features[:, 3]) - np.arctan(desired[3])),
        L1=L1,
        L2=L2,
        fov_margins=rho_1,
        area_margins=rho_2,
    )


def _column_names(width: int, candidates, prefix: str) -> tuple[str, ...]:
    """The first candidate layout of ``width`` names, else numbered ones."""
    for names in candidates:
        if len(names) == width:
            return tuple(names)
    return tuple(f"{prefix}_{i}" for i in range(width))


def _state_unit(name: str) -> str:
    """The SI unit of a vehicle state component, from its name."""
    angle = name.removesuffix("dot") in ("roll", "pitch", "yaw")
    unit = "rad" if angle else "m"
    return f"{unit}/s" if name.endswith("dot") else unit


_STATS_UNITS = {"solve_time": "s", "fallback": "control.config.Fallback code"}


@dataclasses.dataclass
class SimulationResult:
    """What a closed-loop run produced.

    Control-rate series share ``times``; the vehicle's state is sampled at
    its own ``vehicle_times``. A run that did not complete holds what was
    simulated until it ended.
    """

    times: np.ndarray  # control samples [s]
    features: np.ndarray  # (K, 4) measured x~ (FEATURE_COLUMNS)
    desired: np.ndarray  # (4,) desired x~
    status: np.ndarray  # (K,) FeatureStatus codes
    camera_twist: np.ndarray  # (K, 6) commanded twist in the level camera frame
    mpc_stats: np.ndarray  # (K, m) the controller's stats vector (STATS_FIELDS)
    vehicle_times: np.ndarray  # [s]
    vehicle_state: np.ndarray  # (K2, n) plant or free-camera state
    errors: FeatureErrors
    termination: str  # "completed" or why the run stopped early
    wall_time: float  # [s]
    summary: dict = dataclasses.field(default_factory=dict)  # units: SUMMARY_UNITS
    # "completed", "interrupted" (a stop was requested) or "failed".
    outcome: str = "completed"
    # The exception a system raised, for an outcome "failed" by one.
    exception: Exception | None = None
    # The simulator's work: "steps" taken, "derivative_evaluations".
    integrator: dict = dataclasses.field(default_factory=dict)

    def columns(self) -> dict[str, tuple[str, ...]]:
        """The column names of each 2-D array of :meth:`as_arrays`."""
        return {
            "features": FEATURE_COLUMNS,
            "camera_twist": CAMERA_TWIST_COLUMNS,
            "mpc_stats": _column_names(self.mpc_stats.shape[1], [STATS_FIELDS], "stat"),
            "vehicle_state": _column_names(
                self.vehicle_state.shape[1],
                [view.get_fields() for view in _VEHICLE_STATES],
                "state",
            ),
        }

    def units(self) -> dict[str, str | list[str]]:
        """The unit of each array of :meth:`as_arrays` (a list: per column)."""
        columns = self.columns()
        return {
            "times": "s",
            "features": list(_FEATURE_UNITS),
            "desired": list(_FEATURE_UNITS),
            "status": "model.status.FeatureStatus code",
            "camera_twist": list(_CAMERA_TWIST_UNITS),
            "mpc_stats": [_STATS_UNITS.get(n, "-") for n in columns["mpc_stats"]],
            "vehicle_times": "s",
            "vehicle_state": [_state_unit(n) for n in columns["vehicle_state"]],
            "error_centroid_u": "px",
            "error_centroid_v": "px",
            "error_area": "fraction of the desired area",
            "error_angle": "deg",
            "error_L1": "-",
            "error_L2": "-",
            "error_fov_margins": "field-of-view margins gamma",
            "error_area_margins": "area margins delta",
        }

    def as_arrays(self) -> dict[str, np.ndarray]:
        """Everything as named arrays, for ``np.savez``.

        Each 2-D array ``X`` has its column names in ``X_columns``;
        ``status_names`` names the status codes (index = code) and
        ``desired_columns`` the desired state's entries.
        """
        arrays = {
            name: getattr(self, name)
            for name in (
                "times", "features", "desired", "status", "camera_twist",
                "mpc_stats", "vehicle_times", "vehicle_state",
            )
        }  # fmt: skip
        for field in dataclasses.fields(FeatureErrors):
            arrays[f"error_{field.name}"] = getattr(self.errors, field.name)
        for name, names in self.columns().items():
            arrays[f"{name}_columns"] = np.array(names)
        arrays["desired_columns"] = np.array(FEATURE_COLUMNS)
        arrays["status_names"] = np.array([status.name for status in FeatureStatus])
        return arrays


def _finite_or_none(value):
    """A float, or None where it is not finite (JSON has no NaN)."""
    return float(value) if math.isfinite(value) else None


def _summary(result_times, errors: FeatureErrors, status, fraction=1 / 3):
    """Mean absolute errors over the last ``fraction`` of the run, the
    final values (of the last frame with features) and the smallest
    constraint values and margins (:data:`SUMMARY_UNITS`). None where no
    frame had features."""
    summary = {}
    if result_times.size == 0:
        return summary
    tail = result_times >= result_times[-1] * (1 - fraction)
    with_features = np.flatnonzero(np.isfinite(errors.centroid_u))
    for name in ("centroid_u", "centroid_v", "area", "angle"):
        series = getattr(errors, name)
        last = series[with_features[-1]] if with_features.size else np.nan
        summary[f"final_{name}"] = _finite_or_none(last)
        tail_values = np.abs(series[tail & np.isfinite(series)])
        summary[f"tail_mean_abs_{name}"] = (
            float(np.mean(tail_values)) if tail_values.size else None
        )
    for name in ("L1", "L2", "fov_margins", "area_margins"):
        series = getattr(errors, name)
        finite = series[np.isfinite(series)]
        summary[f"min_{name}"] = float(np.min(finite)) if finite.size else None
    lost = np.isin(status, [FeatureStatus.LOST, FeatureStatus.DEGENERATE])
    summary["lost_fraction"] = float(np.mean(lost))
    return summary


class _Progress:
    def __init__(self, duration, stream=None):
        self._duration = duration
        self._stream = stream or sys.stderr
        self._tty = self._stream.isatty()
        self._last_print = -math.inf

    def update(self, t, force=False):
        if self._tty:
            filled = int(30 * t / self._duration)
            self._stream.write(
                f"\r[{'#' * filled}{'.' * (30 - filled)}] "
                f"{t:6.1f} / {self._duration:.1f} s"
            )
            self._stream.flush()
        elif force or t - self._last_print >= max(self._duration / 10, 1e-9):
            self._stream.write(f"simulated {t:.1f} / {self._duration:.1f} s\n")
            self._last_print = t

    def close(self):
        if self._tty:
            self._stream.write("\n")


def _non_finite_monitor(diagram):
    """A monitor that ends the run at a non-finite continuous or discrete
    state: one ``isfinite`` over all of it (called after every step)."""
    succeeded = EventStatus.Succeeded()

    def monitor(context):
        groups = range(context.num_discrete_state_groups())
        state = np.concatenate(
            [context.get_continuous_state_vector().CopyToVector()]
            + [context.get_discrete_state(i).value() for i in groups]
        )
        if np.isfinite(state).all():
            return succeeded
        return EventStatus.ReachedTermination(
            diagram, f"non-finite state at t = {context.get_time():.3f} s"
        )

    return monitor


def RunSimulation(
    diagram,
    loggers: dict,
    duration: float,
    desired: np.ndarray,
    intrinsics: CameraIntrinsics,
    barrier: StateBarrierParams,
    simulator_config: SimulatorConfig | None = None,
    context=None,
    progress: bool = True,
    stop_requested: Callable[[], str | None] | None = None,
) -> SimulationResult:
    """Simulates ``diagram`` for ``duration`` seconds and reads its loggers.

    Args:
        diagram: the closed loop.
        loggers: ``VectorLogSink`` s keyed ``features``, ``status``,
            ``camera_twist``, ``mpc_stats`` and ``vehicle_state``.
        duration: simulated time [s].
        desired: the desired polygon state x~ (4).
        intrinsics: the camera model that turns the normalized errors
            into pixels.
        barrier: the constraints whose values the result reports.
        simulator_config: the integrator; Drake's defaults if None.
        context: an initial diagram context; the default one if None.
        progress: show progress (a bar on a terminal, lines otherwise).
        stop_requested: called every :data:`ADVANCE_STEP` of simulated
            time; a reason (e.g. ``"interrupted by SIGTERM"``) stops the run
            there, with the outcome ``"interrupted"``.

    Returns:
        The :class:`SimulationResult`; ``outcome`` and ``termination`` say
        how and why it ended. An exception a system raises ends the run as
        ``"failed"`` (kept in ``exception``), as does a run in which no
        frame had a valid target.

    Raises:
        ValueError: for a duration that is not positive and finite, or a
            simulator configuration :func:`check_simulator_config` refuses.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive and finite, got {duration!r}")
    simulator_config = simulator_config or SimulatorConfig()
    check_simulator_config(simulator_config)
    simulator = Simulator(diagram, context)
    ApplySimulatorConfig(simulator_config, simulator)
    simulator.set_monitor(_non_finite_monitor(diagram))
    bar = _Progress(duration) if progress else None
    termination, outcome, exception = "completed", "completed", None
    start = time.perf_counter()
    step = min(ADVANCE_STEP, duration)
    try:
        simulator.Initialize()
        t = simulator.get_context().get_time()
        while t < duration - 1e-12:
            reason = stop_requested() if stop_requested else None
            if reason:
                termination, outcome = reason, "interrupted"
                break
            status = simulator.AdvanceTo(min(t + step, duration))
            t = simulator.get_context().get_time()
            if bar:
                bar.update(t)
            if status.reason() == status.ReturnReason.kReachedTerminationCondition:
                termination = status.message() or "terminated by a monitor"
                outcome = "failed"
                break
    except Exception as error:  # a system raised: the run failed, say why
        first_line = (str(error).strip().splitlines() or [""])[0]
        termination = f"{type(error).__name__}: {first_line}"
        outcome, exception = "failed", error
    t = simulator.get_context().get_time()
    wall_time = time.perf_counter() - start
    if bar:
        bar.update(t, force=True)
        bar.close()
    root = simulator.get_context()
    integrator = simulator.get_integrator()

    def log(name):
        data = loggers[name].FindLog(root)
        return data.sample_times(), data.data().T

    times, features = log("features")
    _, status_codes = log("status")
    _, twist = log("camera_twist")
    _, stats = log("mpc_stats")
    vehicle_times, vehicle_state = log("vehicle_state")
    count = min(len(times), len(status_codes), len(twist), len(stats))
    times, features = times[:count], features[:count]
    status_codes = status_codes[:count, 0].astype(int)
    valid = np.isin(status_codes, [FeatureStatus.VALID, FeatureStatus.PARTIAL])
    errors = feature_errors(features, np.asarray(desired), intrinsics, barrier)
    # Frames without features hold stale values: they are gaps (NaN).
    for field in dataclasses.fields(FeatureErrors):
        getattr(errors, field.name)[~valid] = np.nan
    if outcome == "completed" and not np.any(valid):
        termination, outcome = "no frame had a valid target", "failed"
    result = SimulationResult(
        times=times,
        features=features,
        desired=np.asarray(desired, dtype=float),
        status=status_codes,
        camera_twist=twist[:count],
        mpc_stats=stats[:count],
        vehicle_times=vehicle_times,
        vehicle_state=vehicle_state,
        errors=errors,
        termination=termination,
        wall_time=wall_time,
        outcome=outcome,
        exception=exception,
        integrator={
            "steps": integrator.get_num_steps_taken(),
            "derivative_evaluations": integrator.get_num_derivative_evaluations(),
        },
    )
    result.summary = _summary(times, errors, status_codes)
    result.summary["valid_fraction"] = float(np.mean(valid)) if count else 0.0
    result.summary["simulated_time"] = float(t)
    result.summary["wall_time"] = wall_time
    return result


def RunScenario(
    built: ClosedLoopDiagram,
    scenario: SensingAndControlConfig,
    *,
    progress: bool = True,
    stop_requested: Callable[[], str | None] | None = None,
) -> SimulationResult:
    """Runs a diagram built by ``MakeCoastlineTrackingDiagram`` or
    ``MakeDeformableTargetDiagram`` for its scenario's duration.

    The errors are in the pixels of the believed intrinsics (those the
    extractor measured with), the constraint values those of the
    controller's barrier. Starts the Meshcat recording first when the
    diagram draws to Meshcat (:func:`diagrams.outputs.WriteRunOutputs`
    stops and saves it). ``stop_requested`` is :func:`RunSimulation`'s.
    """
    if built.visualizer is not None:
        built.visualizer.StartRecording(set_transforms_while_recording=True)
    return RunSimulation(
        built.diagram,
        built.loggers,
        scenario.duration,
        built.x_desired,
        scenario.believed_intrinsics(),
        scenario.mpc.barrier.params(scenario.controller_field_of_view()),
        scenario.simulator,
        context=built.CreateInitialContext(),
        progress=progress,
        stop_requested=stop_requested,
    )
