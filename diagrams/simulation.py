"""Running a closed-loop diagram: progress, a non-finite monitor, results.

:func:`RunSimulation` advances a diagram built by one of the factories in
this package to the scenario's duration, with a progress bar on a
terminal, stops cleanly (with the reason) when a monitor sees a non-finite
continuous or discrete state, and returns a typed
:class:`SimulationResult` read from the diagram's loggers.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import EventStatus

from diagrams.loop import ClosedLoopDiagram
from diagrams.scenarios import SensingAndControlConfig
from model.barriers import (
    StateBarrierParams,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
)
from model.camera import CameraIntrinsics
from model.status import FeatureStatus

__all__ = [
    "FeatureErrors",
    "SimulationResult",
    "RunSimulation",
    "RunScenario",
    "feature_errors",
]


@dataclasses.dataclass
class FeatureErrors:
    """The paper's error plots, as time series (one value per sample)."""

    centroid_u: np.ndarray  # centroid error along u [px]
    centroid_v: np.ndarray  # centroid error along v [px]
    area: np.ndarray  # normalised area error (sigma - sigma_des) / sigma_des [-]
    angle: np.ndarray  # orientation error atan(x~_4) - atan(x~_4_des) [deg]
    L1: np.ndarray  # field-of-view constraint value [-], 1 far from the edges
    L2: np.ndarray  # area constraint value [-], 1 far from the bounds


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
    return FeatureErrors(
        centroid_u=(features[:, 0] - desired[0]) * intrinsics.fx,
        centroid_v=(features[:, 1] - desired[1]) * intrinsics.fy,
        area=np.exp(features[:, 2] - desired[2]) - 1.0,
        angle=np.degrees(np.arctan(features[:, 3]) - np.arctan(desired[3])),
        L1=L1,
        L2=L2,
    )


@dataclasses.dataclass
class SimulationResult:
    """What a closed-loop run produced.

    Control-rate series share ``times``; the vehicle's state is sampled at
    its own ``vehicle_times``.
    """

    times: np.ndarray  # control samples [s]
    features: np.ndarray  # (K, 4) measured x~
    desired: np.ndarray  # (4,) desired x~
    status: np.ndarray  # (K,) FeatureStatus codes
    camera_twist: np.ndarray  # (K, 6) commanded twist in the level camera frame
    mpc_stats: np.ndarray  # (K, m) the NMPC's stats vector
    vehicle_times: np.ndarray  # [s]
    vehicle_state: np.ndarray  # (K2, n) plant or free-camera state
    errors: FeatureErrors
    termination: str  # "completed" or why the run stopped early
    wall_time: float  # [s]
    summary: dict = dataclasses.field(default_factory=dict)

    def as_arrays(self) -> dict[str, np.ndarray]:
        """Everything as named arrays, for ``np.savez``."""
        arrays = {
            name: getattr(self, name)
            for name in (
                "times", "features", "desired", "status", "camera_twist",
                "mpc_stats", "vehicle_times", "vehicle_state",
            )
        }  # fmt: skip
        for field in dataclasses.fields(FeatureErrors):
            arrays[f"error_{field.name}"] = getattr(self.errors, field.name)
        return arrays


def _summary(result_times, errors: FeatureErrors, status, fraction=1 / 3):
    """Mean absolute errors over the last ``fraction`` of the run, the
    final values (of the last frame with features) and the smallest
    constraint values. NaN where no frame had features."""
    summary = {}
    if result_times.size == 0:
        return summary
    tail = result_times >= result_times[-1] * (1 - fraction)
    with_features = np.flatnonzero(np.isfinite(errors.centroid_u))
    for name in ("centroid_u", "centroid_v", "area", "angle"):
        series = getattr(errors, name)
        last = series[with_features[-1]] if with_features.size else np.nan
        summary[f"final_{name}"] = float(last)
        tail_values = np.abs(series[tail & np.isfinite(series)])
        summary[f"tail_mean_abs_{name}"] = (
            float(np.mean(tail_values)) if tail_values.size else float("nan")
        )
    for name in ("L1", "L2"):
        series = getattr(errors, name)
        finite = series[np.isfinite(series)]
        summary[f"min_{name}"] = float(np.min(finite)) if finite.size else float("nan")
    lost = np.isin(status, [FeatureStatus.LOST, FeatureStatus.DEGENERATE])
    summary["lost_fraction"] = float(np.mean(lost))
    return summary


class _Progress:
    def __init__(self, duration, stream=sys.stderr):
        self._duration = duration
        self._stream = stream
        self._tty = stream.isatty()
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
    def monitor(context):
        continuous = context.get_continuous_state_vector().CopyToVector()
        bad = not np.all(np.isfinite(continuous))
        for i in range(context.num_discrete_state_groups()):
            if bad:
                break
            bad = not np.all(np.isfinite(context.get_discrete_state(i).value()))
        if bad:
            return EventStatus.ReachedTermination(
                diagram, f"non-finite state at t = {context.get_time():.3f} s"
            )
        return EventStatus.Succeeded()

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

    Returns:
        The :class:`SimulationResult`; ``termination`` says why it ended.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive and finite, got {duration!r}")
    simulator = Simulator(diagram, context)
    ApplySimulatorConfig(simulator_config or SimulatorConfig(), simulator)
    simulator.set_monitor(_non_finite_monitor(diagram))
    simulator.Initialize()
    bar = _Progress(duration) if progress else None
    termination = "completed"
    start = time.perf_counter()
    step = min(0.5, duration)
    t = simulator.get_context().get_time()
    while t < duration - 1e-12:
        status = simulator.AdvanceTo(min(t + step, duration))
        t = simulator.get_context().get_time()
        if bar:
            bar.update(t)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            termination = status.message() or "terminated by a monitor"
            break
    wall_time = time.perf_counter() - start
    if bar:
        bar.update(t, force=True)
        bar.close()
    root = simulator.get_context()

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
) -> SimulationResult:
    """Runs a diagram built by ``MakeCoastlineTrackingDiagram`` or
    ``MakeDeformableTargetDiagram`` for its scenario's duration.

    The errors are in the pixels of the believed intrinsics (those the
    extractor measured with), the constraint values those of the
    controller's barrier. Starts the Meshcat recording first when the
    diagram draws to Meshcat (:func:`diagrams.outputs.WriteRunOutputs`
    stops and saves it).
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
    )
