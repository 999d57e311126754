"""Measurement-latency compensation: the pure roll-forward
(control/latency.py) against the exact kinematics, the NMPC system with and
without a believed latency, and the pose of a late image's capture time
(systems/capture_pose.py)."""

import math

import numpy as np
import pytest
import scipy.linalg
from conftest import square
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from control.config import MpcConfig
from control.latency import compensate_latency, history_length, latency_steps
from control.mpc import VisualServoMpc
from model.clipped_region import VertexKind, vertex_motion_map
from model.polygon import polygon_state
from systems.capture_pose import CapturePose
from systems.vs_nmpc import VisualServoMpcSystem

X_DESIRED = polygon_state(square([0.0, 0.0], 0.3, 0.0))

# ------------------------------------------------------------ the pure core


def test_zero_latency_returns_the_measurement_unchanged():
    s = square((0.1, -0.2), 0.25, 0.3)
    twists = np.full((3, 6), 0.7)
    out, Z = compensate_latency(s, 4.0, twists, 0.0, 0.05, np.ones((4, 2)))
    assert out is s and Z == 4.0
    # No twists are needed for no latency.
    out, Z = compensate_latency(s, 4.0, np.zeros((0, 6)), 0.0, 0.05)
    assert out is s and Z == 4.0


@pytest.mark.parametrize(
    ("latency", "dt", "steps"),
    [
        (0.0, 0.05, []),
        (0.1, 0.05, [0.05, 0.05]),
        (0.12, 0.05, [0.02, 0.05, 0.05]),
        (0.03, 0.05, [0.03]),
        (0.15, 0.05, [0.05, 0.05, 0.05]),
    ],
)
def test_steps_cover_the_latency_with_the_oldest_partial(latency, dt, steps):
    assert history_length(latency, dt) == len(steps)
    np.testing.assert_allclose(latency_steps(latency, dt), steps, atol=1e-15)


def _camera_points(twist, P0, t):
    """Points fixed in the world seen from a camera moving with a constant
    twist (v, w) in its own frame: P' = -v - w x P, solved exactly by the
    matrix exponential of the affine flow."""
    v, w = np.asarray(twist[:3]), np.asarray(twist[3:])
    A = np.zeros((4, 4))
    A[:3, :3] = -np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    A[:3, 3] = -v
    Phi = scipy.linalg.expm(A * t)
    return P0 @ Phi[:3, :3].T + Phi[:3, 3]


def _project(P):
    return P[:, :2] / P[:, 2:3]


@pytest.mark.parametrize("latency", [0.1, 0.12, 0.2])
def test_compensation_matches_the_projection_of_a_moving_camera(latency):
    """A ground polygon seen by a level camera (wx = wy = 0, so one depth
    for all) translating and yawing at a constant twist: the image of
    t - d rolled forward by d matches the exact projection at t to the
    Euler method's error."""
    dt, Z0 = 0.05, 8.0
    twist = np.array([0.8, -0.5, 0.6, 0.0, 0.0, 0.4])
    s0 = square((0.15, -0.1), 0.3, 0.2)
    P0 = np.column_stack([s0 * Z0, np.full(4, Z0)])
    truth = _project(_camera_points(twist, P0, latency))
    Z_truth = Z0 - twist[2] * latency
    m = history_length(latency, dt)
    s, Z = compensate_latency(s0, Z0, np.tile(twist, (m, 1)), latency, dt)
    assert Z == pytest.approx(Z_truth, abs=1e-14)
    # Explicit Euler's global error over d with steps of at most dt is
    # below (dt / 2) d max|s''| e^(L d), L the flow's Lipschitz constant in
    # s (|vz| / Z + |wz|, Z at its smallest); s'' from the exact path.
    times = np.linspace(0.0, latency, 201)
    path = np.array([_project(_camera_points(twist, P0, t)) for t in times])
    h = times[1] - times[0]
    acceleration = np.abs(path[2:] - 2 * path[1:-1] + path[:-2]).max() / h**2
    L = abs(twist[2]) / min(Z0, Z_truth) + abs(twist[5])
    tolerance = 0.5 * dt * latency * acceleration * math.exp(L * latency)
    error = np.abs(s - truth).max()
    assert error <= tolerance
    # The bound is tight enough to mean something: the measurement itself
    # is far further from the truth than the compensation.
    assert np.abs(s0 - truth).max() > 20 * tolerance
    # And the error is first order in the step, as Euler's: smaller steps
    # (a faster controller, its history finer) approach the truth.
    fine = dt / 10
    m_fine = history_length(latency, fine)
    s_fine, _ = compensate_latency(s0, Z0, np.tile(twist, (m_fine, 1)), latency, fine)
    assert np.abs(s_fine - truth).max() < 0.2 * error + 1e-12


def test_compensation_uses_the_last_twists_oldest_first():
    s = square((0.0, 0.0), 0.2, 0.0)
    Z, dt = 5.0, 0.05
    vx = np.zeros((3, 6))
    vx[:, 0] = [9.0, 1.0, 2.0]  # the first is older than the latency
    out, _ = compensate_latency(s, Z, vx, 0.08, dt)
    # Pure translation moves every vertex by -vx dt / Z: the partial oldest
    # step (0.03 s) at vx = 1, then 0.05 s at vx = 2.
    np.testing.assert_allclose(out[:, 0] - s[:, 0], -(1.0 * 0.03 + 2.0 * 0.05) / Z)
    np.testing.assert_allclose(out[:, 1], s[:, 1])
    with pytest.raises(ValueError, match="twists"):
        compensate_latency(s, Z, vx[:1], 0.08, dt)


def test_target_motion_and_motion_map_are_the_ocp_model():
    s = np.array([[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]])
    ds_dt = np.tile([0.2, -0.1], (4, 1))
    out, Z = compensate_latency(s, 3.0, np.zeros((2, 6)), 0.1, 0.05, ds_dt)
    np.testing.assert_allclose(out - s, 0.1 * ds_dt, atol=1e-15)
    assert Z == 3.0
    # A window corner does not move; a crossing of a horizontal edge keeps
    # its row.
    kinds = [VertexKind.CORNER, VertexKind.EDGE_X, VertexKind.MATERIAL, 0]
    tangents = np.array([[1.0, 0.0], [0.6, 0.8], [0.0, 1.0], [0.0, 1.0]])
    K = vertex_motion_map(kinds, tangents)
    twist = np.tile([0.5, 0.3, 0.0, 0.0, 0.0, 0.2], (2, 1))
    out, _ = compensate_latency(s, 3.0, twist, 0.1, 0.05, ds_dt, K)
    np.testing.assert_array_equal(out[0], s[0])
    assert out[1, 1] == s[1, 1] and out[1, 0] != s[1, 0]


# ------------------------------------------------------------ configuration


@pytest.mark.parametrize("value", [-0.01, math.nan, math.inf, 1.5, True, "0.1", None])
def test_bad_latency_raises_a_one_line_error_naming_the_value(value):
    with pytest.raises(ValueError, match="measurement_latency") as error:
        MpcConfig(measurement_latency=value)
    message = str(error.value)
    assert "\n" not in message
    assert repr(value) in message


def test_latency_defaults_to_zero():
    assert MpcConfig().measurement_latency == 0.0
    MpcConfig(measurement_latency=1.0)
    MpcConfig(measurement_latency=0)


# ------------------------------------------------------------ the system

MEASURED = np.array([0.3, -0.2, 0.05, 0.0, 0.0, 0.15])
FEED_FORWARD = np.array([0.0, -0.4, 0.0, 0.0, 0.0, 0.0])


def _build(config, vertices, depth, measured=MEASURED, drift=True):
    builder = DiagramBuilder()
    system = builder.AddSystem(VisualServoMpcSystem(config, num_vertices=4))
    sources = {
        "vertices": vertices.reshape(-1),
        "state": polygon_state(vertices),
        "depth": [depth],
        "x_desired": X_DESIRED,
        "feed_forward": FEED_FORWARD,
    }
    if drift:
        sources["target_motion"] = np.tile([0.02, -0.01], 4)
    if measured is not None:
        sources["measured_twist"] = measured
    for name, value in sources.items():
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, float)))
        builder.Connect(source.get_output_port(), system.GetInputPort(name))
    return builder.Build(), system


def _twists(diagram, system, times):
    simulator = Simulator(diagram)
    context = system.GetMyContextFromRoot(simulator.get_context())
    out = []
    for t in times:
        simulator.AdvanceTo(t)
        out.append(system.get_camera_twist_output_port().Eval(context).copy())
    return out, simulator


TIMES = [0.01, 0.06, 0.11, 0.16]


@pytest.mark.parametrize("measured", [MEASURED, None])
def test_zero_latency_gives_the_uncompensated_twists_exactly(measured):
    s = square((0.3, -0.2), 0.25, 0.2)
    config = MpcConfig(solver="rti", actuation_time_constant=0.3)
    diagram, system = _build(config, s, 2.0, measured)
    twists, simulator = _twists(diagram, system, TIMES)
    # Today's system: the pure controller on the measurement as it is.
    reference = VisualServoMpc(config)
    for twist in twists:
        expected, _ = reference.solve(
            s,
            2.0,
            X_DESIRED,
            np.tile([0.02, -0.01], (4, 1)),
            x_tilde=polygon_state(s),
            measured_twist=measured,
            feed_forward=FEED_FORWARD,
        )
        np.testing.assert_array_equal(twist, expected)
    # No history is kept for no latency.
    context = system.GetMyContextFromRoot(simulator.get_context())
    assert context.num_discrete_state_groups() == 2


@pytest.mark.parametrize("measured", [MEASURED, None])
def test_the_system_solves_on_the_compensated_measurement(measured):
    s = square((0.3, -0.2), 0.25, 0.2)
    drift = np.tile([0.02, -0.01], (4, 1))
    config = MpcConfig(solver="rti", measurement_latency=0.07)
    diagram, system = _build(config, s, 2.0, measured)
    twists, simulator = _twists(diagram, system, TIMES)
    reference = VisualServoMpc(config)
    # The twists the camera made, as the system records them: the measured
    # one, or the one applied plus the feed-forward. Periods before the
    # first record count as the oldest record, or as the current twist
    # while there is none (the twist applied before the first solve is 0).
    now = FEED_FORWARD.copy() if measured is None else measured
    records = []
    for twist in twists:
        history = ([records[0]] * 2 + records)[-2:] if records else [now, now]
        s_now, Z_now = compensate_latency(s, 2.0, np.array(history), 0.07, 0.05, drift)
        expected, _ = reference.solve(
            s_now,
            Z_now,
            X_DESIRED,
            drift,
            x_tilde=polygon_state(s_now),
            measured_twist=measured,
            feed_forward=FEED_FORWARD,
        )
        np.testing.assert_allclose(twist, expected, rtol=0, atol=1e-12)
        records.append(expected + FEED_FORWARD if measured is None else measured)
    assert not np.allclose(s_now, s)
    context = system.GetMyContextFromRoot(simulator.get_context())
    values = context.get_discrete_state(2).value()
    assert values[0] == 2.0
    np.testing.assert_allclose(values[1:].reshape(2, 6), records[-2:], atol=1e-12)


def test_a_failed_compensation_solves_on_the_measurement():
    """A twist that drives the depth out of range over the latency: the
    system falls back to the measurement, and its outputs stay finite."""
    s = square((0.3, -0.2), 0.25, 0.2)
    config = MpcConfig(solver="rti", measurement_latency=0.2)
    plunge = np.array([0.0, 0.0, 50.0, 0.0, 0.0, 0.0])  # 10 m in 0.2 s at Z = 2
    diagram, system = _build(config, s, 2.0, plunge, drift=False)
    twists, _ = _twists(diagram, system, TIMES[:2])
    reference = VisualServoMpc(config)
    for twist in twists:
        expected, _ = reference.solve(
            s,
            2.0,
            X_DESIRED,
            x_tilde=polygon_state(s),
            measured_twist=plunge,
            feed_forward=FEED_FORWARD,
        )
        np.testing.assert_allclose(twist, expected, rtol=0, atol=1e-12)
        assert np.all(np.isfinite(twist))


# ------------------------------------------------------------ capture pose


class _Clock(LeafSystem):
    """A pose whose x is the time [m]."""

    def __init__(self):
        super().__init__()
        self.DeclareAbstractOutputPort(
            "X_WB",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda context, output: output.set_value(
                RigidTransform([context.get_time(), 0.0, 10.0])
            ),
        )


class _Reader(LeafSystem):
    """Reads a pose at every frame, as the extractor does (a periodic
    update at the frame rate), and remembers the x it read."""

    def __init__(self, frame_rate):
        super().__init__()
        self.read = []
        self._pose = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / frame_rate, 0.0, self._Update)

    def _Update(self, context, state):
        self.read.append(self._pose.Eval(context).translation()[0])


@pytest.mark.parametrize("frames", [1, 3])
def test_capture_pose_reads_the_pose_of_d_frames_ago(frames):
    rate = 30.0
    builder = DiagramBuilder()
    clock = builder.AddSystem(_Clock())
    capture = builder.AddSystem(CapturePose(frames, rate))
    reader = builder.AddSystem(_Reader(rate))
    builder.Connect(clock.get_output_port(), capture.get_pose_input_port())
    builder.Connect(capture.get_captured_pose_output_port(), reader.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(10.5 / rate)
    # Frame k reads the pose of frame k - D, frame 0's before D frames.
    expected = [max(k - frames, 0) / rate for k in range(11)]
    np.testing.assert_allclose(reader.read, expected, atol=1e-12)


@pytest.mark.parametrize(
    ("frames", "rate"), [(0, 30.0), (1.5, 30.0), (True, 30.0), (2, 0.0), (2, math.inf)]
)
def test_capture_pose_rejects_bad_arguments(frames, rate):
    with pytest.raises(ValueError, match="frames|frame_rate"):
        CapturePose(frames, rate)


def test_the_loop_pairs_images_with_their_capture_pose_only_with_a_latency():
    from diagrams.coastline import MakeCoastlineTrackingDiagram
    from diagrams.scenarios import CoastlineTrackingScenario

    def names(scenario):
        built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
        return {system.get_name() for system in built.diagram.GetSystems()}

    scenario = CoastlineTrackingScenario()
    assert "capture_pose" not in names(scenario)
    scenario.mpc.measurement_latency = 0.1
    assert "capture_pose" in names(scenario)
