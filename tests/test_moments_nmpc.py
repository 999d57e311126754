"""The image-moment NMPC: its model against rendered images, its closed
loop, its configuration checks and its Drake system."""

import numpy as np
import pytest
from conftest import TEST_Q, TEST_R4, rectangle
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from control.config import STATS_FIELDS, Fallback, MpcConfig
from control.moments_nmpc import (
    MomentGoal,
    MomentsNmpc,
    MomentsOcp,
    desired_interaction_matrix,
)
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.scenario_io import LoadScenario
from diagrams.scenarios import DeformableTargetScenario
from diagrams.simulation import RunScenario
from model.frames import R_BC
from model.prediction import euler_step
from model.status import FeatureStatus
from systems.moments_nmpc import MomentsNmpcSystem
from vision.rendering import GRASS_RGB, TARGET_RGB, DownwardCameraConfig, GroundRenderer
from vision.tracking import ContourFeatureTracker, ExtractorConfig

GOAL_VERTICES = rectangle([0.05, -0.04], 0.3, 0.18, 0.15)
GOAL = MomentGoal.FromView(GOAL_VERTICES, 2.0)


def _config(**changes):
    return MpcConfig(solver="rti", Q=TEST_Q, P=TEST_Q, R=TEST_R4, **changes)


# ------------------------------------------------------------ the model


def _pose_after(X_WC: RigidTransform, nu_C, duration):
    """The camera pose after a constant twist of C (in C) for ``duration``:
    the rotation about C's optical axis and the translation in C."""
    R_WC = X_WC.rotation().matrix()
    p = X_WC.translation() + R_WC @ np.asarray(nu_C[:3]) * duration
    turn = RotationMatrix.MakeZRotation(nu_C[5] * duration).matrix()
    return RigidTransform(RotationMatrix(R_WC @ turn), p)


def _body(X_WC: RigidTransform) -> RigidTransform:
    return RigidTransform(
        RotationMatrix(X_WC.rotation().matrix() @ R_BC.T), X_WC.translation()
    )


def test_model_matches_the_moments_of_rendered_images():
    """Over the horizon, the predicted change of each moment feature under
    a constant vx, vy, vz or wz is the change measured on rendered images
    (central differences), for a fully visible planar target."""
    camera = DownwardCameraConfig(region_rgb=TARGET_RGB, background_rgb=GRASS_RGB)
    renderer = GroundRenderer(camera)
    # An ellipse on the ground, off the image centre: a smooth outline, whose
    # resampled polygon has the region's moments.
    theta = np.linspace(0.0, 2 * np.pi, 240, endpoint=False)
    c, s = np.cos(0.4), np.sin(0.4)
    ellipse = np.column_stack([2.4 * np.cos(theta), 1.3 * np.sin(theta)])
    target_W = np.column_stack(
        [ellipse @ np.array([[c, s], [-s, c]]) + [0.6, -0.5], np.zeros(240)]
    )
    depth = 8.0
    X_WC = RigidTransform(
        RotationMatrix(R_BC), [0.0, 0.0, depth]
    )  # level, yaw 0: C = R_BC

    def features_at(X_WC, goal=None):
        tracker = ContourFeatureTracker(ExtractorConfig(num_vertices=64))
        frame = tracker.process(renderer.render(_body(X_WC), target_W), 0.0, 0.0, depth)
        assert frame.status == FeatureStatus.VALID
        if goal is None:
            return frame.vertices
        return MomentsNmpc(MpcConfig(solver="rti"), goal).features(frame.vertices)

    goal = MomentGoal.FromView(features_at(X_WC), depth)
    config = MpcConfig(solver="rti")
    ocp = MomentsOcp(config, config.barrier.params([-1.2, 1.2, -0.8, 0.8]), goal)
    duration = config.horizon * config.dt
    measured, predicted = [], []
    for column, index in ((0, 0), (1, 1), (2, 2), (5, 3)):
        nu = np.zeros(6)
        nu[column] = 0.8 * config.nu_max[column]
        after = features_at(_pose_after(X_WC, nu, duration), goal)
        before = features_at(_pose_after(X_WC, -nu, duration), goal)
        measured.append((after - before) / 2.0)
        data = ocp.make_data(features_at(X_WC))
        U = np.tile(nu[ocp.free], (config.horizon, 1))
        states = ocp.predicted_states(U, data)
        predicted.append(states[-1] - states[0])
        # Each twist moves its own feature by the most.
        assert np.argmax(np.abs(measured[-1] / [depth, depth, depth, 1])) == index
    measured, predicted = np.array(measured).T, np.array(predicted).T
    # Each feature within 6 % of the change its own twist drives: 2.4 cm of
    # 0.4 m for x_n, y_n, a_n [m], 12 mrad of 0.2 rad for alpha (the
    # rendered outline's sub-pixel error alone reaches 5 % on alpha).
    tolerance = 0.06 * np.abs(np.diag(predicted))[:, None]
    assert np.all(np.abs(measured - predicted) < tolerance), measured - predicted
    # The yaw column's coupling terms (y_n*, -x_n*) are what it measures.
    L = desired_interaction_matrix(goal)
    assert abs(L[0, 3]) > 0.3 and abs(L[1, 3]) > 0.3


# ------------------------------------------------------------ closed loop


def simulate(mpc, s, Z, duration, substeps=10):
    """Closed loop with a kinematic camera above a static planar target
    parallel to the image: the exact point kinematics (model.prediction)
    at dt / substeps, the depth changing as Z' = -vz."""
    dt = mpc.config.dt
    h = dt / substeps
    log = []
    for _ in range(round(duration / dt)):
        nu, stats = mpc.solve(s, Z)
        log.append((nu, stats))
        for _ in range(substeps):
            s, _ = euler_step(s, np.zeros(4), nu, Z, h)
            Z -= nu[2] * h
    return s, Z, log


@pytest.mark.parametrize(
    "center, half_x, half_y, angle, Z",
    [((0.45, -0.35), 0.2, 0.12, 0.5, 2.0), ((-0.5, 0.3), 0.35, 0.2, -0.3, 2.6)],
)
def test_closed_loop_converges_on_a_static_target(center, half_x, half_y, angle, Z):
    config = _config()
    mpc = MomentsNmpc(config, GOAL)
    s, Z_end, log = simulate(mpc, rectangle(center, half_x, half_y, angle), Z, 6.0)
    nu_max = np.asarray(config.nu_max)
    for nu, stats in log:
        assert stats.success, stats.status
        assert np.all(np.abs(nu) < nu_max) and nu[3] == nu[4] == 0.0
        assert stats.L1 > 0 and stats.L2 > 0 and np.isfinite(stats.cost)
    error = mpc.features(s) - GOAL.features
    # [m, m, m, rad]: the goal's features, at the depth where the target
    # has the goal's area.
    assert np.all(np.abs(error) < [2e-3, 2e-3, 5e-3, 2e-3]), error
    area = 4 * half_x * half_y
    assert Z_end == pytest.approx(Z * np.sqrt(area / GOAL.area), rel=1e-2)


def test_rti_and_ipopt_agree():
    s = rectangle((0.3, -0.2), 0.22, 0.14, 0.3)
    twists = []
    for solver in ("rti", "ipopt"):
        config = _config(max_solve_time=1.0, rti_iterations=50, tolerance=1e-9)
        config.solver = solver
        nu, stats = MomentsNmpc(config, GOAL).solve(s, 2.0)
        assert stats.success, stats.solver_status
        twists.append(nu)
    np.testing.assert_allclose(twists[0], twists[1], atol=0.02)


@pytest.mark.parametrize("evaluation", ["compiled", "numpy"])
@pytest.mark.parametrize(
    "region",
    [
        ((0.3, -0.2), 0.22, 0.14),
        # Within the field of view's margin and the area bound's.
        ((1.2, 0.7), 0.14, 0.12),
    ],
)
def test_gradient_and_hessian_match_finite_differences(rng, evaluation, region):
    config = _config(R_delta=[1.0, 1.0, 2.0, 1.0], evaluation=evaluation)
    mpc = MomentsNmpc(config, GOAL)
    ocp = mpc.ocp
    data = ocp.make_data(rectangle(*region, 0.3))
    data.previous_twist = np.array([0.1, -0.1, 0.05, 0.02])
    U = rng.uniform(-0.2, 0.2, (config.horizon, 4))
    J, gradient = ocp.cost_and_gradient(U, data)
    J_gn, gradient_gn, H = ocp.gauss_newton(U, data)
    assert J == pytest.approx(ocp.cost(U, data)) and J_gn == pytest.approx(J)
    np.testing.assert_allclose(gradient_gn, gradient.reshape(-1))
    h = 1e-6
    for i in range(U.size):
        step = np.zeros(U.size)
        step[i] = h
        plus = ocp.cost(U + step.reshape(U.shape), data)
        minus = ocp.cost(U - step.reshape(U.shape), data)
        assert gradient.reshape(-1)[i] == pytest.approx(
            (plus - minus) / (2 * h), rel=1e-5, abs=1e-6
        )
    assert np.allclose(H, H.T) and np.all(np.linalg.eigvalsh(H) > 0)


def test_degenerate_polygon_hovers_and_bad_data_raises():
    mpc = MomentsNmpc(_config(), GOAL)
    line = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    nu, stats = mpc.solve(line, 2.0)
    assert stats.status == "degenerate" and stats.fallback == Fallback.HOVER
    np.testing.assert_array_equal(nu, 0.0)
    with pytest.raises(ValueError, match="vertices"):
        mpc.solve(np.zeros((4, 3)), 2.0)
    with pytest.raises(ValueError, match="depth"):
        mpc.solve(GOAL_VERTICES, -1.0)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: MomentsNmpc(MpcConfig(dof=6, R=[1.0] * 6), GOAL), "MpcConfig.dof"),
        (lambda: MomentsNmpc(MpcConfig(horizon=0), GOAL), "MpcConfig.horizon"),
        (lambda: MomentGoal([0.0, 0.0, np.nan, 0.0], 2.0, 0.1), "MomentGoal.features"),
        (lambda: MomentGoal([0.0, 0.0, 2.0, 0.0], 0.0, 0.1), "MomentGoal.depth"),
        (lambda: MomentGoal([0.0, 0.0, 2.0, 0.0], 2.0, -0.1), "MomentGoal.area"),
        # An area below the barrier's lower bound.
        (lambda: MomentsNmpc(_config(), MomentGoal([0, 0, 2.0, 0], 2.0, 0.01)), "area"),
    ],
)
def test_bad_configuration_names_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


# ------------------------------------------------------------ the system


def _system_diagram(vertices, depth, status):
    builder = DiagramBuilder()
    system = builder.AddSystem(MomentsNmpcSystem(_config(), 4, GOAL))
    for port, value in (
        (system.get_vertices_input_port(), vertices.reshape(-1)),
        (system.get_depth_input_port(), [depth]),
        (system.get_status_input_port(), [float(status)]),
    ):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), port)
    return builder.Build(), system


def test_system_ports():
    system = MomentsNmpcSystem(_config(), 4, GOAL)
    assert [system.get_input_port(i).get_name() for i in range(3)] == [
        "vertices",
        "depth",
        "status",
    ]
    assert system.get_vertices_input_port().size() == 8
    assert system.get_camera_twist_output_port().size() == 6
    assert system.get_heading_command_output_port().size() == 4
    assert system.get_stats_output_port().size() == len(STATS_FIELDS)
    period = system.GetUniquePeriodicDiscreteUpdateAttribute().period_sec()
    assert period == system.mpc.config.dt
    with pytest.raises(ValueError, match="num_vertices"):
        MomentsNmpcSystem(_config(), 2, GOAL)


@pytest.mark.parametrize(
    "depth, status, solves",
    [
        (2.0, FeatureStatus.PARTIAL, True),
        (2.0, FeatureStatus.LOST, False),
        (0.0, FeatureStatus.VALID, False),
    ],
)
def test_system_solves_or_hovers(depth, status, solves):
    vertices = rectangle((0.3, -0.2), 0.22, 0.14, 0.3)
    diagram, system = _system_diagram(vertices, depth, status)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.01)
    context = system.GetMyContextFromRoot(simulator.get_context())
    twist = system.get_camera_twist_output_port().Eval(context)
    stats = system.get_stats_output_port().Eval(context)
    if solves:
        expected, _ = MomentsNmpc(_config(), GOAL).solve(vertices, depth)
        np.testing.assert_allclose(twist, expected)
        assert stats[STATS_FIELDS.index("success")] == 1.0
    else:
        np.testing.assert_array_equal(twist, 0.0)
        assert stats[STATS_FIELDS.index("fallback")] == Fallback.HOVER


def test_deformable_target_loop_with_the_moments_nmpc():
    scenario = LoadScenario(
        data=["controller: moments_nmpc", "duration: 1.5"],
        scenario_type=DeformableTargetScenario,
    )
    built = MakeDeformableTargetDiagram(scenario, record_video=False)
    assert isinstance(
        built.diagram.GetSubsystemByName("moments_nmpc"), MomentsNmpcSystem
    )
    result = RunScenario(built, scenario, progress=False)
    assert result.termination == "completed"
    assert np.all(np.isfinite(result.camera_twist))
    success = result.mpc_stats[1:, STATS_FIELDS.index("success")]
    assert np.mean(success) > 0.9
    # The camera closes in on the target's centroid.
    first, last = result.errors.centroid_u[1], result.errors.centroid_u[-1]
    assert abs(last) < abs(first)
