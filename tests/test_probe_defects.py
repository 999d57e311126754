"""The probe's defects that no other test reproduced (issue 14, "Why").

Each test fails on the behaviour the probe found: a solver that raises
(2), SIGINT mid-run (3; SIGTERM is in test_cli.py), the IPOPT scenario on
fallbacks and a wall-time cap in the default mode (5), an extractor rate
apart from the camera's (7), a video held in memory (8), a NaN status (9)
and the float fast paths' depths (12).
"""

import math
import os
import pathlib
import signal

import av
import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform
from pydrake.solvers import IpoptSolver, SnoptSolver
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageRgba8U
from test_outputs import _constant_run, _strict_json

from control.config import STATS_FIELDS, Fallback, MpcConfig
from control.moments_nmpc import MomentGoal, MomentsNmpc
from control.mpc import VisualServoMpc
from control.nlp import _solver_and_options
from diagrams.cli import StopOnSignals
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.outputs import RunFolder, WriteRunOutputs
from diagrams.scenario_io import LoadScenario, overrides_to_yaml
from diagrams.scenarios import CoastlineTrackingScenario
from diagrams.simulation import RunScenario
from model.camera import CameraIntrinsics
from model.fast_increments import (
    euler_step_jacobians,
    state_increment_jacobians,
    state_increments,
)
from model.fast_prediction import vertex_rollout, vertex_sensitivities
from model.polygon import polygon_state
from model.status import FeatureStatus
from systems.camera_view_recorder import CameraViewRecorder
from systems.vs_nmpc import VisualServoMpcSystem

SCENARIOS = pathlib.Path(__file__).resolve().parents[1] / "scenarios"

# A square seen from 2 m, vertices 0 and 1 on its right edge, and the
# centred square the NMPC steers it to.
SQUARE = np.array([[0.55, -0.45], [0.55, 0.05], [0.05, 0.05], [0.05, -0.45]])
DESIRED_SQUARE = np.array([[0.3, -0.3], [0.3, 0.3], [-0.3, 0.3], [-0.3, -0.3]])
DESIRED = polygon_state(DESIRED_SQUARE)


def _raise(*args, **kwargs):
    raise RuntimeError("the solver broke")


# ------------------------------------------------- 2: a solver that raises


@pytest.mark.parametrize("solver", ["rti", "ipopt"])
def test_a_real_solver_that_raises_reaches_the_fallback(monkeypatch, solver):
    """Not the fault injector: the solver's own solve raises."""
    mpc = VisualServoMpc(MpcConfig(solver=solver, max_consecutive_failures=1))
    assert mpc.solve(SQUARE, 2.0, DESIRED)[1].success
    monkeypatch.setattr(mpc.solver, "solve", _raise)
    fallbacks = []
    for _ in range(3):
        nu, stats = mpc.solve(SQUARE, 2.0, DESIRED)
        assert stats.status == "solver_exception" and not stats.success
        assert stats.solver_status == "RuntimeError: the solver broke"
        assert np.all(np.isfinite(nu)) and np.all(np.isfinite(stats.to_vector()))
        fallbacks.append(stats.fallback)
    assert fallbacks == [Fallback.SHIFTED_PLAN, Fallback.HOVER, Fallback.HOVER]


def test_the_moments_nmpc_catches_a_raising_solver_too(monkeypatch):
    goal = MomentGoal.FromView(DESIRED_SQUARE, 2.0)
    mpc = MomentsNmpc(MpcConfig(solver="rti"), goal)
    assert mpc.solve(SQUARE)[1].success
    monkeypatch.setattr(mpc.solver, "solve", _raise)
    nu, stats = mpc.solve(SQUARE)
    assert stats.status == "solver_exception" and np.all(np.isfinite(nu))


def _mpc_system(status=None):
    system = VisualServoMpcSystem(MpcConfig(solver="rti"), num_vertices=4)
    context = system.CreateDefaultContext()
    system.GetInputPort("vertices").FixValue(context, SQUARE.reshape(-1))
    system.GetInputPort("depth").FixValue(context, [2.0])
    system.GetInputPort("x_desired").FixValue(context, DESIRED)
    if status is not None:
        system.GetInputPort("status").FixValue(context, [status])
    return system, context


def test_a_raising_solver_does_not_stop_the_simulation(monkeypatch):
    """The probe's run aborted 1.25 s in; here 10 solves raise and the
    simulation goes on, hovering."""
    system, context = _mpc_system()
    monkeypatch.setattr(system.mpc.solver, "solve", _raise)
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.5)
    assert context.get_time() == pytest.approx(0.5)
    np.testing.assert_array_equal(
        system.GetOutputPort("camera_twist").Eval(context), np.zeros(6)
    )
    stats = system.GetOutputPort("stats").Eval(context)
    assert stats[STATS_FIELDS.index("success")] == 0.0
    assert stats[STATS_FIELDS.index("fallback")] == float(Fallback.HOVER)


# ------------------------------------------------ 3: SIGINT mid-run


def test_sigint_stops_the_run_and_the_folder_says_interrupted(tmp_path):
    """SIGINT at 8 s of a 20 s run wrote nothing: now the run stops
    between steps, writes what was simulated and is marked interrupted."""
    calls = []
    # The handler the context restores: Python's default, or SIG_IGN when
    # the tests were started with SIGINT ignored (a background job).
    before = signal.getsignal(signal.SIGINT)
    with StopOnSignals() as stop:

        def requested():
            calls.append(None)
            if len(calls) == 3:
                os.kill(os.getpid(), signal.SIGINT)
            return stop()

        result = _constant_run(
            FeatureStatus.VALID, duration=5.0, stop_requested=requested
        )
        written = WriteRunOutputs(
            RunFolder(tmp_path), result, CoastlineTrackingScenario()
        )
        assert stop.exit_code() == 128 + signal.SIGINT
    assert signal.getsignal(signal.SIGINT) is before
    assert result.outcome == written.status == "interrupted"
    summary = _strict_json(tmp_path / "summary.json")
    assert summary["status"] == "interrupted"
    assert summary["termination"] == "interrupted by SIGINT"
    assert summary["simulated_time"] < 5.0
    data = np.load(tmp_path / "data.npz")
    assert data["times"][-1] == pytest.approx(summary["simulated_time"])
    assert not list(tmp_path.glob(".*.partial"))


# -------------------------------------------- 5: IPOPT on real solutions


def test_ipopt_and_snopt_stop_by_iterations_alone_unless_told_otherwise():
    """The default (deterministic) mode has no wall-time cap: the probe's
    IPOPT runs ended 71 of 111 feasible solves by "Wall time exceeded"."""
    for solver, solver_id, cap in (
        ("ipopt", IpoptSolver.id(), "max_wall_time"),
        ("snopt", SnoptSolver.id(), "Time limit"),
    ):
        config = MpcConfig(solver=solver, max_iterations=50)
        assert config.deterministic
        options = _solver_and_options(config)[1].options[solver_id.name()]
        assert cap not in options
        assert 50 in options.values()
        config = MpcConfig(solver=solver, deterministic=False, max_solve_time=0.04)
        options = _solver_and_options(config)[1].options[solver_id.name()]
        assert options[cap] == 0.04


def test_snopt_stops_at_its_wall_time_cap_and_says_so():
    """Not deterministic, SNOPT overran its "Time limit" (p99 1.15 s of a
    0.04 s cap); the cost goes flat past the deadline, and SNOPT stops."""
    free = VisualServoMpc(MpcConfig(solver="snopt"))
    _, reference = free.solve(SQUARE, 2.0, DESIRED)
    assert reference.success and reference.cost_evaluations > 10
    capped = VisualServoMpc(
        MpcConfig(solver="snopt", deterministic=False, max_solve_time=1e-9)
    )
    nu, stats = capped.solve(SQUARE, 2.0, DESIRED)
    assert not stats.success and "over max_solve_time" in stats.solver_status
    assert stats.cost_evaluations <= 3
    assert stats.fallback != Fallback.NONE and np.all(np.isfinite(nu))


def test_the_ipopt_scenario_flies_on_real_solutions():
    scenario = LoadScenario(
        filename=SCENARIOS / "coastline_ipopt.yaml", data="duration: 1.2"
    )
    assert scenario.mpc.solver == "ipopt" and scenario.mpc.deterministic
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    result = RunScenario(built, scenario, progress=False)
    assert result.termination == "completed"
    stats = result.mpc_stats
    solved = stats[:, STATS_FIELDS.index("cost_evaluations")] > 0
    # Every period that ran IPOPT (the others saw no usable target) got
    # its solution, none a fallback.
    assert np.sum(solved) >= 8
    assert np.all(stats[solved, STATS_FIELDS.index("success")] == 1.0)
    assert np.all(stats[solved, STATS_FIELDS.index("fallback")] == Fallback.NONE)


# ----------------------------------------------- 7: one rate per sensor


def test_the_extractor_runs_at_the_camera_rate_and_has_no_rate_of_its_own():
    """An extractor at 10 Hz behind a 30 Hz camera lost 59 px and 34 deg;
    its rate is now the camera's, and a rate of its own is refused."""
    scenario = LoadScenario(data=overrides_to_yaml(["camera.frame_rate=10.0"]))
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    extractor = built.diagram.GetSubsystemByName("feature_extractor")
    assert extractor.frame_rate == scenario.camera.frame_rate == 10.0
    for override, field in (
        ("extractor.frame_rate=10.0", "frame_rate"),
        ("mpc_rate=20.0", "mpc_rate"),
    ):
        with pytest.raises(ValueError, match=field) as error:
            LoadScenario(data=overrides_to_yaml([override]))
        assert "\n" not in str(error.value)
    # The NMPC's rate is its prediction step: mpc.dt = 0.2 runs at 5 Hz.
    scenario = LoadScenario(data=overrides_to_yaml(["mpc.dt=0.2"]))
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    system = built.diagram.GetSubsystemByName("vs_nmpc")
    period = system.GetUniquePeriodicDiscreteUpdateAttribute().period_sec()
    assert period == 0.2


# ---------------------------------------------- 8: the video is streamed


def _array_bytes(value, depth=0):
    """The bytes of the numpy arrays reachable from ``value`` through
    lists, tuples, dicts and object attributes (a few levels deep)."""
    if isinstance(value, np.ndarray):
        return value.nbytes
    if depth > 3:
        return 0
    if isinstance(value, list | tuple | set):
        return sum(_array_bytes(v, depth + 1) for v in value)
    if isinstance(value, dict):
        return sum(_array_bytes(v, depth + 1) for v in value.values())
    if hasattr(value, "__dict__") and not isinstance(value, type):
        return _array_bytes(vars(value), depth + 1)
    return 0


def test_the_camera_video_is_streamed_not_kept(tmp_path, rng):
    """The recorder kept every frame (2.5 MB a simulated second). Now it
    holds the last frame only, and the encoded frames reach the file while
    the run goes on (the peak memory itself is measured elsewhere)."""
    intrinsics = CameraIntrinsics()
    recorder = CameraViewRecorder(4, intrinsics, period=0.1)
    context = recorder.CreateDefaultContext()
    recorder.get_vertices_input_port().FixValue(context, SQUARE.reshape(-1))
    recorder.get_status_input_port().FixValue(context, [float(FeatureStatus.VALID)])
    pose = RigidTransform(Quaternion(), [0.0, 0.0, 10.0])
    recorder.get_pose_input_port().FixValue(context, pose)
    path = tmp_path / "camera_view.mp4"
    stream = recorder.StartStream(path)
    simulator = Simulator(recorder, context)
    image = ImageRgba8U(intrinsics.width, intrinsics.height)
    sizes = []
    for k in range(1, 31):
        image.mutable_data[:] = rng.integers(0, 256, image.data.shape, np.uint8)
        recorder.get_color_image_input_port().FixValue(context, image)
        simulator.AdvanceTo(0.1 * k + 0.05)
        sizes.append(os.path.getsize(path))
        assert stream.frame_count == k
    # One frame held, however many were drawn.
    frame_bytes = recorder.last_frame.nbytes
    assert frame_bytes == intrinsics.width * intrinsics.height * 3 // 4
    assert _array_bytes(recorder) <= frame_bytes
    assert _array_bytes(stream) == 0
    assert len(recorder.frame_log) == 30
    # The file grows with the frames before it is finalised (in the
    # muxer's 256 KiB writes).
    assert sizes == sorted(sizes) and len(set(sizes)) >= 3, sizes
    assert recorder.FinishStream() == 30
    with av.open(str(path)) as video:
        assert sum(1 for _ in video.decode(video.streams.video[0])) == 30


# -------------------------------------------------- 9: a NaN status


@pytest.mark.parametrize("status", [math.nan, math.inf, -math.inf, 2.5, -1.0, 99.0])
def test_a_nan_or_unknown_status_gives_the_hover_twist(status):
    """A NaN status raised "cannot convert float NaN to integer"; the
    docstring promises the hover twist for any unknown code."""
    system, context = _mpc_system(status)
    Simulator(system, context).AdvanceTo(0.12)
    np.testing.assert_array_equal(
        system.GetOutputPort("camera_twist").Eval(context), np.zeros(6)
    )
    stats = system.GetOutputPort("stats").Eval(context)
    assert np.all(np.isfinite(stats))
    assert stats[STATS_FIELDS.index("fallback")] == float(Fallback.HOVER)
    # The same system with a VALID status solves.
    system.GetInputPort("status").FixValue(context, [float(FeatureStatus.VALID)])
    Simulator(system, context).AdvanceTo(0.2)
    assert np.any(system.GetOutputPort("camera_twist").Eval(context) != 0.0)


# -------------------------------------- 12: the float fast paths' depth


def _fast_paths(Z):
    nus = np.full((3, 6), 0.1)
    s_traj = vertex_rollout(SQUARE, nus, 2.0, 0.05)
    return {
        "vertex_rollout": lambda: vertex_rollout(SQUARE, nus, Z, 0.05),
        "vertex_sensitivities": lambda: vertex_sensitivities(s_traj, nus, Z, 0.05),
        "euler_step_jacobians": lambda: euler_step_jacobians(SQUARE, nus[0], Z, 0.05),
        "state_increments": lambda: state_increments(s_traj, nus, Z, 0.05),
        "state_increment_jacobians": lambda: state_increment_jacobians(
            s_traj, nus, Z, 0.05
        ),
    }


@pytest.mark.parametrize("Z", [0, 0.0, -2.0, math.nan, math.inf, 1e-300])
def test_the_float_fast_paths_refuse_a_bad_depth(Z):
    """Z = 0 raised ZeroDivisionError and Z < 0 gave a rollout."""
    for name, call in _fast_paths(Z).items():
        with pytest.raises(ValueError, match="Z .depth along the optical axis."):
            call()
            pytest.fail(name)


def test_the_float_fast_paths_take_a_good_depth_of_any_real_type():
    reference = vertex_rollout(SQUARE, np.full((3, 6), 0.1), 2.0, 0.05)
    for Z in (2, np.float64(2.0)):
        for name, call in _fast_paths(Z).items():
            assert np.all(np.isfinite(np.asarray(call()[0]))), name
        np.testing.assert_array_equal(
            vertex_rollout(SQUARE, np.full((3, 6), 0.1), Z, 0.05), reference
        )
    with pytest.raises(TypeError, match="Z must hold real numbers"):
        vertex_rollout(SQUARE, np.zeros((3, 6)), "2", 0.05)
