"""One session of a study: a seeded closed-loop run and its row of metrics.

A :class:`Session` names what to run: which diagram (the coastline or the
deformable target), a scenario file, ``KEY=VALUE`` overrides, the
controller, the seed and the duration. :func:`RunSession` loads its
scenario, builds the headless diagram, runs it and returns a
:class:`SessionRow`; it never raises: a session that fails is a row with
``status = "failed"`` and the error's text. :func:`LoadSessionScenario`
and :func:`SessionId` identify a session by the YAML of its loaded
scenario, so a study knows which sessions it has already run.

The metrics are those of the paper's statistics figures (mean |error| over
the second half of the run, in the units of the paper's plots) and of its
computational figure: the controller's solve times, refresh rate and peak
allocation (:class:`SolveProbe`).
"""

import dataclasses
import hashlib
import json
import math
import time
import traceback
import tracemalloc

import numpy as np
import psutil

from control.config import STATS_FIELDS, Fallback
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.scenario_io import LoadScenario, ScenarioYaml, overrides_to_yaml
from diagrams.scenarios import (
    CONTROLLERS,
    CoastlineTrackingScenario,
    DeformableTargetScenario,
    SensingAndControlConfig,
)
from diagrams.simulation import RunScenario, SimulationResult
from model.status import FeatureStatus
from vision.contours import waterline_at

__all__ = [
    "DIAGRAMS",
    "ERROR_METRICS",
    "NON_REPRODUCIBLE_FIELDS",
    "Session",
    "SessionRow",
    "SolveProbe",
    "LoadSessionScenario",
    "ScenarioHash",
    "SessionId",
    "RunSession",
    "FailedRow",
    "FallbackCounts",
]

# The diagram of a session: its scenario type and its factory.
DIAGRAMS = {
    "coastline": (CoastlineTrackingScenario, MakeCoastlineTrackingDiagram),
    "deformable": (DeformableTargetScenario, MakeDeformableTargetDiagram),
}

# The paper's four error metrics, as SessionRow fields, with their units.
ERROR_METRICS = {
    "centroid_u": "px",
    "centroid_v": "px",
    "area": "normalised",
    "angle": "deg",
}

# Fields that measure the machine, not the closed loop: two runs of one
# session agree on every other field bit for bit.
NON_REPRODUCIBLE_FIELDS = (
    "wall_time",
    "solve_time_median",
    "solve_time_p99",
    "solve_time_max",
    "refresh_rate",
    "controller_peak_memory",
    "controller_peak_memory_max",
    "process_rss",
)

_SOLVE_TIME = STATS_FIELDS.index("solve_time")
_SUCCESS = STATS_FIELDS.index("success")
_FALLBACK = STATS_FIELDS.index("fallback")


@dataclasses.dataclass
class Session:
    """What one session runs.

    Raises ``ValueError`` naming the field for a bad value.
    """

    diagram: str = "coastline"  # "coastline" or "deformable"
    # A scenario YAML file, or "" for the diagram's default scenario.
    scenario_file: str = ""
    # Scenario overrides, "KEY=VALUE" (diagrams.scenario_io.overrides_to_yaml),
    # applied after the file.
    overrides: list[str] = dataclasses.field(default_factory=list)
    controller: str = "vs_nmpc"  # one of diagrams.scenarios.CONTROLLERS
    seed: int = 0  # the scenario's seed
    duration: float | None = None  # simulated time [s]; None: the scenario's
    # Trace the allocations of every k-th solve (SolveProbe) [solves].
    memory_trace_every: int = 10

    def __post_init__(self):
        owner = "Session"
        if self.diagram not in DIAGRAMS:
            raise ValueError(
                f"{owner}.diagram must be one of {tuple(DIAGRAMS)}, got "
                f"{self.diagram!r}"
            )
        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"{owner}.controller must be one of {CONTROLLERS}, got "
                f"{self.controller!r}"
            )
        if isinstance(self.seed, bool) or not (
            isinstance(self.seed, int | np.integer) and self.seed >= 0
        ):
            raise ValueError(
                f"{owner}.seed must be a non-negative integer, got {self.seed!r}"
            )
        if self.duration is not None and not (
            isinstance(self.duration, int | float)
            and math.isfinite(self.duration)
            and self.duration > 0
        ):
            raise ValueError(
                f"{owner}.duration must be positive or None, got {self.duration!r}"
            )
        if not (
            isinstance(self.memory_trace_every, int) and self.memory_trace_every >= 2
        ):
            raise ValueError(
                f"{owner}.memory_trace_every must be an integer >= 2, got "
                f"{self.memory_trace_every!r}"
            )
        if not all(isinstance(o, str) for o in self.overrides):
            raise ValueError(
                f"{owner}.overrides must be KEY=VALUE strings, got {self.overrides!r}"
            )


@dataclasses.dataclass
class SessionRow:
    """One finished session: its identity, the metrics and the machine's
    figures. Metrics that do not apply (or of a failed session) are NaN."""

    session_id: str  # diagram_controller_seed_hash, unique in a study
    diagram: str  # "coastline" or "deformable"
    scenario_file: str  # as given, "" for the default
    overrides: str  # JSON list of the session's overrides
    controller: str
    seed: int
    target_preset: str  # the deformable target's preset, "" otherwise
    scenario_hash: str  # SHA-256 of the loaded scenario's YAML
    status: str  # "ok", or "failed" (the session raised: see error)
    error: str = ""  # the error's text for a failed session
    termination: str = ""  # the simulation's ("completed" or why it stopped)
    duration: float = math.nan  # the scenario's duration [s]
    simulated_time: float = math.nan  # [s]
    wall_time: float = math.nan  # of the whole session [s]
    # Mean |error| over the second half of the run (the paper's figures).
    centroid_u: float = math.nan  # [px]
    centroid_v: float = math.nan  # [px]
    area: float = math.nan  # (sigma - sigma*) / sigma* [-]
    angle: float = math.nan  # [deg]
    # Mean signed error over the second half: the steady-state offset.
    centroid_u_bias: float = math.nan  # [px]
    centroid_v_bias: float = math.nan  # [px]
    area_bias: float = math.nan  # [-]
    angle_bias: float = math.nan  # [deg]
    # Coastline only: the drone's velocity along the shore (its local
    # tangent at the nearest waterline point), mean over the second half
    # [m/s].
    along_shore_speed: float = math.nan
    # Coastline only: |z - altitude|, mean over the second half and max
    # over the run [m].
    altitude_error: float = math.nan
    altitude_error_max: float = math.nan
    valid_fraction: float = math.nan  # of frames with a valid target [-]
    hovers: int = 0  # control steps whose fallback was HOVER
    recoveries: int = 0  # control steps whose fallback was RECOVERY
    searches: int = 0  # control steps whose fallback was SEARCH
    # The time of the first frame with features [s]; NaN if none had any.
    first_view_time: float = math.nan
    # Frames after the first sighting that lost the target or had its
    # centroid outside the field of view (L1 <= 0).
    fov_exits: int = 0
    # The barriers' smallest values over the run (1 outside the margins,
    # 0 on the constraint's boundary) [-].
    min_L1: float = math.nan
    min_L2: float = math.nan
    # Mean |error| over the run's last 20 s (the whole run if shorter).
    centroid_u_last_20s: float = math.nan  # [px]
    centroid_v_last_20s: float = math.nan  # [px]
    # Of the frames with a valid target, those inside a barrier's margin
    # (L1 < 1 or L2 < 1) [-].
    barrier_margin_fraction: float = math.nan
    solves: int = 0  # controller calls timed
    solve_time_median: float = math.nan  # [s]
    solve_time_p99: float = math.nan  # [s]
    solve_time_max: float = math.nan  # [s]
    # Solves per second of the controller's own compute [1/s].
    refresh_rate: float = math.nan
    # Peak Python and numpy allocation during a solve (tracemalloc), the
    # median over the traced solves (SolveProbe.PeakMemory); NaN for a
    # controller without a solve [bytes].
    controller_peak_memory: float = math.nan
    # The largest of the traced solves' peaks, other threads' allocations
    # during that solve included [bytes].
    controller_peak_memory_max: float = math.nan
    memory_traced_solves: int = 0  # solves traced for memory
    # Of the worker at the session's end [bytes]: it keeps what the sessions
    # the worker ran before took, so it is not a controller's figure
    # (studies/memory.py measures that in fresh processes).
    process_rss: float = math.nan


class SolveProbe:
    """Times a predictive controller's solves and traces the allocations
    of every ``trace_every``-th one.

    It stands in for the controller's ``solve`` on the instance (the
    system calls ``mpc.solve``). A traced solve runs under ``tracemalloc``,
    whose bookkeeping slows it, so its time is left out of :attr:`times`;
    the others' times are the controller's own (``MpcStats.solve_time``).
    Drake's C++ allocations inside its solvers are not seen by
    ``tracemalloc``; both NMPCs run the same ones.

    ``tracemalloc`` counts the allocations of every thread of the process:
    in a Dask worker, its own threads (heartbeats, monitors) allocate
    during some solves and add up to a few hundred KiB to those solves'
    peaks. :meth:`PeakMemory` therefore gives the median over the traced
    solves, which such a solve does not move (a controller's solves
    allocate alike: within 1 % of each other when run alone), and the
    largest, which it does.

    Args:
        mpc: the controller, with ``solve(...) -> (nu, MpcStats)``.
        trace_every: trace one solve in this many, >= 2.
    """

    def __init__(self, mpc, trace_every: int):
        self._solve = mpc.solve
        self._trace_every = trace_every
        self.calls = 0
        self.times: list[float] = []  # untraced solve times [s]
        self.peaks: list[int] = []  # traced solves' peak allocations [bytes]
        mpc.solve = self

    def __call__(self, *args, **kwargs):
        self.calls += 1
        if self.calls % self._trace_every:
            nu, stats = self._solve(*args, **kwargs)
            self.times.append(stats.solve_time)
            return nu, stats
        was_tracing = tracemalloc.is_tracing()
        if not was_tracing:
            tracemalloc.start()
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        try:
            return self._solve(*args, **kwargs)
        finally:
            self.peaks.append(tracemalloc.get_traced_memory()[1] - base)
            if not was_tracing:
                tracemalloc.stop()

    def PeakMemory(self) -> tuple[float, float]:
        """``(median, max)`` of the traced solves' peak allocations [bytes];
        NaN without a traced solve."""
        if not self.peaks:
            return math.nan, math.nan
        return float(np.median(self.peaks)), float(max(self.peaks))


def LoadSessionScenario(session: Session) -> SensingAndControlConfig:
    """The session's scenario: its file, its overrides, then its
    controller, seed and duration.

    Raises:
        ValueError: naming the field, for a bad file or override.
    """
    scenario_type, _ = DIAGRAMS[session.diagram]
    assignments = list(session.overrides)
    assignments += [f"controller={session.controller}", f"seed={session.seed}"]
    if session.duration is not None:
        assignments.append(f"duration={float(session.duration)!r}")
    return LoadScenario(
        filename=session.scenario_file or None,
        data=overrides_to_yaml(assignments),
        scenario_type=scenario_type,
    )


def ScenarioHash(scenario: SensingAndControlConfig) -> str:
    """The SHA-256 of the scenario's YAML (``yaml_dump_typed``)."""
    return hashlib.sha256(ScenarioYaml(scenario).encode()).hexdigest()


def SessionId(session: Session, scenario_hash: str) -> str:
    """``diagram_controller_sSEED_HASH``: one session of one scenario."""
    return (
        f"{session.diagram}_{session.controller}_s{session.seed}_{scenario_hash[:16]}"
    )


def _identity(session: Session, scenario=None, scenario_hash: str = ""):
    preset = getattr(scenario, "target_preset", "") if scenario is not None else ""
    return dict(
        session_id=SessionId(session, scenario_hash or "unloaded"),
        diagram=session.diagram,
        scenario_file=session.scenario_file,
        overrides=json.dumps(list(session.overrides)),
        controller=session.controller,
        seed=int(session.seed),
        target_preset=preset,
        scenario_hash=scenario_hash,
    )


def FailedRow(session: Session, error: str, scenario_hash: str = "") -> SessionRow:
    """The row of a session that raised, with the error's text."""
    return SessionRow(
        **_identity(session, scenario_hash=scenario_hash), status="failed", error=error
    )


def _mean(values) -> float:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.mean(values)) if values.size else math.nan


def FallbackCounts(result: SimulationResult) -> dict[str, int]:
    """The control steps of a run that hovered, recovered (the relaxed OCP)
    and searched for the target: ``{"hovers", "recoveries", "searches"}``."""
    steps = result.times > 0.0  # the sample at t = 0 precedes the first step
    fallback = result.mpc_stats[steps, _FALLBACK]
    return {
        "hovers": int(np.sum(fallback == Fallback.HOVER)),
        "recoveries": int(np.sum(fallback == Fallback.RECOVERY)),
        "searches": int(np.sum(fallback == Fallback.SEARCH)),
    }


def _error_metrics(result: SimulationResult) -> dict:
    second_half = result.times >= 0.5 * result.times[-1]
    metrics = {}
    for name in ERROR_METRICS:
        series = getattr(result.errors, name)[second_half]
        metrics[name] = _mean(np.abs(series))
        metrics[f"{name}_bias"] = _mean(series)
    valid = np.isfinite(result.errors.L1)
    inside = (result.errors.L1[valid] < 1.0) | (result.errors.L2[valid] < 1.0)
    metrics["barrier_margin_fraction"] = _mean(inside)
    metrics["valid_fraction"] = float(result.summary["valid_fraction"])
    metrics.update(FallbackCounts(result))
    seen = np.flatnonzero(valid)
    if seen.size:
        after = np.arange(result.times.size) >= seen[0]
        lost = result.status == FeatureStatus.LOST
        outside = np.nan_to_num(result.errors.L1, nan=1.0) <= 0.0
        exits = after & (lost | outside)
        metrics["first_view_time"] = float(result.times[seen[0]])
        metrics["fov_exits"] = int(np.sum(exits))
        metrics["min_L1"] = float(np.min(result.errors.L1[valid]))
        metrics["min_L2"] = float(np.min(result.errors.L2[valid]))
    last = result.times >= result.times[-1] - 20.0
    for name in ("centroid_u", "centroid_v"):
        metrics[f"{name}_last_20s"] = _mean(np.abs(getattr(result.errors, name)[last]))
    return metrics


def _shore_tangents(scenario, xy):
    """The unit tangents of the waterline (at rest: no waves, no tide),
    along the direction of travel, at the point nearest each of the
    ``(K, 2)`` positions."""
    coastline = dataclasses.replace(scenario.coastline, seed=scenario.seed)
    waterline = waterline_at(coastline, 0.0)
    nearest = np.argmin(
        np.sum((xy[:, None, :] - waterline.rest[None, :, :]) ** 2, axis=2), axis=1
    )
    return waterline.tangents[nearest]


def _vehicle_metrics(result: SimulationResult, scenario) -> dict:
    if not isinstance(scenario, CoastlineTrackingScenario):
        return {}
    times, state = result.vehicle_times, result.vehicle_state
    second_half = times >= 0.5 * times[-1]
    altitude_error = np.abs(state[:, 2] - scenario.altitude)
    tangents = _shore_tangents(scenario, state[:, :2])
    along = np.sum(state[:, 6:8] * tangents, axis=1)
    return dict(
        along_shore_speed=_mean(along[second_half]),
        altitude_error=_mean(altitude_error[second_half]),
        altitude_error_max=float(np.max(altitude_error)),
    )


def _compute_metrics(result: SimulationResult, probe: SolveProbe | None) -> dict:
    if probe is None:
        # A law without a solve (the IBVS): its logged times.
        ran = result.mpc_stats[:, _SUCCESS] == 1.0
        times = result.mpc_stats[ran, _SOLVE_TIME]
        peaks = []
    else:
        times, peaks = np.asarray(probe.times), probe.peaks
    metrics = dict(solves=int(len(times)), memory_traced_solves=len(peaks))
    if len(times):
        metrics.update(
            solve_time_median=float(np.median(times)),
            solve_time_p99=float(np.percentile(times, 99)),
            solve_time_max=float(np.max(times)),
            refresh_rate=float(len(times) / np.sum(times)),
        )
    if peaks:
        median, largest = probe.PeakMemory()
        metrics.update(
            controller_peak_memory=median, controller_peak_memory_max=largest
        )
    return metrics


def RunSession(session: Session, scenario_yaml: str | None = None) -> SessionRow:
    """Runs one session headless and returns its row; never raises.

    Args:
        session: what to run.
        scenario_yaml: the session's scenario as ``yaml_dump_typed`` wrote
            it (a study loads it where it runs, so a worker on another
            machine needs no scenario file); None to load it here
            (:func:`LoadSessionScenario`).

    A session whose scenario, diagram or simulation raises is a row with
    ``status = "failed"`` and the error's text (the exception's own line).
    """
    start = time.perf_counter()
    scenario_hash = ""
    try:
        if scenario_yaml is None:
            scenario = LoadSessionScenario(session)
        else:
            scenario_type, _ = DIAGRAMS[session.diagram]
            scenario = LoadScenario(data=scenario_yaml, scenario_type=scenario_type)
        scenario_hash = ScenarioHash(scenario)
        _, make_diagram = DIAGRAMS[session.diagram]
        built = make_diagram(scenario, record_video=False)
        controller = built.diagram.GetSubsystemByName(scenario.controller)
        mpc = getattr(controller, "mpc", None)
        probe = None if mpc is None else SolveProbe(mpc, session.memory_trace_every)
        result = RunScenario(built, scenario, progress=False)
        metrics = _error_metrics(result)
        metrics.update(_vehicle_metrics(result, scenario))
        metrics.update(_compute_metrics(result, probe))
        return SessionRow(
            **_identity(session, scenario, scenario_hash),
            status="ok",
            termination=result.termination,
            duration=float(scenario.duration),
            simulated_time=float(result.summary["simulated_time"]),
            wall_time=time.perf_counter() - start,
            process_rss=float(psutil.Process().memory_info().rss),
            **metrics,
        )
    except Exception as error:  # a failing session is a row
        lines = traceback.format_exception_only(type(error), error)
        row = FailedRow(session, "".join(lines).strip(), scenario_hash)
        row.wall_time = time.perf_counter() - start
        return row
