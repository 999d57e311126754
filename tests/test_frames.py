"""Tests of model.frames: the camera mounting, twist maps, the level frame."""

import numpy as np
import pytest
from pydrake.autodiffutils import (
    AutoDiffXd,
    ExtractGradient,
    ExtractValue,
    InitializeAutoDiff,
)
from pydrake.math import RollPitchYaw
from pydrake.symbolic import Evaluate, Expression, Variable

from model.camera import project_points
from model.frames import (
    R_BC,
    camera_rotation_in_world,
    camera_to_level_points,
    camera_twist_to_body,
    heading_command_to_level_twist,
    level_camera_rotation_in_world,
    level_camera_twist_from_state,
    level_to_camera_points,
    level_twist_to_heading_command,
    rotation_rpy,
    rotation_x,
    rotation_y,
    rotation_z,
    scalar_type,
)
from model.interaction import point_interaction_matrix
from systems.level_camera_twist import LevelCameraTwist

# A drone 10 m above the ground, looking at ground points around it.
P_WB = np.array([1.0, -2.0, 10.0])
GROUND_POINTS_W = np.array(
    [[1.0, -2.0, 0.0], [3.0, -1.0, 0.0], [-1.5, -3.0, 0.0], [2.0, -4.5, 0.0]]
)

# pydrake silences this numpy warning on `dtype=object` (Expression) arrays
# at import (RobotLocomotion/drake#17898); pytest resets warning filters for
# each test, so the filter is repeated here.
pytestmark = pytest.mark.filterwarnings(
    "ignore:invalid value encountered in:RuntimeWarning"
)


def _project(R_WC, p_WP):
    """Normalized points and depths of ``p_WP`` in a camera at P_WB."""
    return project_points((p_WP - P_WB) @ R_WC)  # each row R_CW (p - p_WB)


def test_mounting_is_a_downward_camera_with_forward_at_the_top():
    assert np.allclose(R_BC.T @ R_BC, np.eye(3))
    assert np.linalg.det(R_BC) == pytest.approx(1.0)
    # A level drone at yaw 0, 10 m up: a point 2 m ahead is at the top of
    # the image (y < 0), a point 2 m to the left is at the left (x < 0).
    R_WC = camera_rotation_in_world(0.0, 0.0, 0.0)
    s, Z = _project(R_WC, P_WB + np.array([[2.0, 0.0, -10.0], [0, 2.0, -10.0]]))
    np.testing.assert_allclose(s, [[0.0, -0.2], [-0.2, 0.0]], atol=1e-15)
    np.testing.assert_allclose(Z, 10.0)


def test_rotation_rpy_matches_drake():
    rpy = [0.3, -0.4, 1.1]
    np.testing.assert_allclose(
        rotation_rpy(*rpy),
        RollPitchYaw(rpy).ToRotationMatrix().matrix(),
        atol=1e-15,
    )


def _rotation_x_reference(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]], dtype=object)


def _rotation_y_reference(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=object)


def _rotation_z_reference(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=object)


def _rotation_rpy_reference(roll, pitch, yaw):
    return (
        _rotation_z_reference(yaw)
        @ _rotation_y_reference(pitch)
        @ _rotation_x_reference(roll)
    )


def _rotations(rpy):
    """Each rotation of model.frames, with its hand-written reference."""
    roll, pitch, yaw = rpy
    return [
        (rotation_x(roll), _rotation_x_reference(roll)),
        (rotation_y(pitch), _rotation_y_reference(pitch)),
        (rotation_z(yaw), _rotation_z_reference(yaw)),
        (rotation_rpy(roll, pitch, yaw), _rotation_rpy_reference(roll, pitch, yaw)),
    ]


def test_rotations_equal_the_hand_written_formulas():
    rng = np.random.default_rng(11)
    for _ in range(20):
        for drake, reference in _rotations(rng.uniform(-np.pi, np.pi, 3)):
            assert drake.dtype == float
            np.testing.assert_allclose(drake, reference.astype(float), atol=1e-15)


def test_rotations_equal_the_hand_written_formulas_in_autodiff():
    rng = np.random.default_rng(12)
    for _ in range(5):
        rpy = InitializeAutoDiff(rng.uniform(-np.pi, np.pi, 3)).ravel()
        for drake, reference in _rotations(rpy):
            assert isinstance(drake[0, 0], AutoDiffXd)
            np.testing.assert_allclose(
                ExtractValue(drake), ExtractValue(reference), atol=1e-15
            )
            np.testing.assert_allclose(
                ExtractGradient(drake.ravel()),
                ExtractGradient(reference.ravel()),
                atol=1e-15,
            )


def test_rotations_equal_the_hand_written_formulas_symbolically():
    variables = [Variable("roll"), Variable("pitch"), Variable("yaw")]
    rotations = _rotations(variables)
    rng = np.random.default_rng(13)
    for _ in range(5):
        env = dict(zip(variables, rng.uniform(-np.pi, np.pi, 3), strict=True))
        for drake, reference in rotations:
            assert isinstance(drake[0, 0], Expression)
            np.testing.assert_allclose(
                Evaluate(drake, env),
                Evaluate(reference, env),
                atol=1e-15,
            )


def test_scalar_type():
    assert scalar_type(0.3, np.zeros(3), 2) is float
    assert scalar_type(np.array([0.1, AutoDiffXd(0.2, [1.0])])) is AutoDiffXd
    assert scalar_type(0.1, Variable("a")) is Expression
    assert scalar_type(np.array([Expression(1.0), 2.0], dtype=object)) is Expression
    assert scalar_type(np.array([1.0, 2.0], dtype=object)) is float


def test_level_drone_gives_the_identity():
    s = np.array([[0.1, -0.2], [-0.3, 0.05], [0.0, 0.0]])
    np.testing.assert_allclose(camera_to_level_points(s, 0.0, 0.0), s)
    np.testing.assert_allclose(level_to_camera_points(s, 0.0, 0.0), s)
    np.testing.assert_allclose(
        camera_rotation_in_world(0.0, 0.0, 0.8),
        level_camera_rotation_in_world(0.8),
    )


@pytest.mark.parametrize(
    "roll, pitch, yaw",
    [(0.2, 0.0, 0.0), (0.0, -0.25, 0.0), (0.15, -0.2, 0.9), (-0.3, 0.1, -2.5)],
)
def test_tilted_drone_sees_the_level_frame_projection(roll, pitch, yaw):
    s_C, Z_C = _project(camera_rotation_in_world(roll, pitch, yaw), GROUND_POINTS_W)
    s_V, Z_V = _project(level_camera_rotation_in_world(yaw), GROUND_POINTS_W)
    assert np.all(Z_C > 0) and np.all(Z_V > 0)
    np.testing.assert_allclose(Z_V, 10.0)  # V looks straight down
    # The tilt moves the image: the mapping is not the identity here.
    assert np.max(np.abs(s_C - s_V)) > 0.05
    np.testing.assert_allclose(
        camera_to_level_points(s_C, roll, pitch), s_V, atol=1e-12
    )
    np.testing.assert_allclose(
        level_to_camera_points(s_V, roll, pitch), s_C, atol=1e-12
    )


def test_level_mapping_is_scalar_generic():
    roll, pitch = Variable("roll"), Variable("pitch")
    s_C = np.array([[0.1, -0.2]])
    mapped = camera_to_level_points(s_C, roll, pitch)
    env = {roll: 0.15, pitch: -0.2}
    np.testing.assert_allclose(
        Evaluate(mapped, env), camera_to_level_points(s_C, 0.15, -0.2)
    )


def test_camera_twist_to_body():
    # Moving along the optical axis (down) and right in the image.
    nu_C = np.array([1.0, 0.0, 2.0, 0.0, 0.0, 0.5])
    nu_B = camera_twist_to_body(nu_C)
    np.testing.assert_allclose(nu_B, [0.0, -1.0, -2.0, 0.0, 0.0, -0.5])


def test_heading_command_round_trip_and_level_body_agreement():
    command = np.array([0.4, -0.3, 0.2, 0.25])
    nu_V = heading_command_to_level_twist(command)
    np.testing.assert_allclose(level_twist_to_heading_command(nu_V), command)
    # For a level drone V = C and H = B, so both maps agree.
    nu_B = camera_twist_to_body(nu_V)
    np.testing.assert_allclose(nu_B[[0, 1, 2, 5]], command)
    np.testing.assert_allclose(nu_B[3:5], 0.0)


def test_heading_command_moves_points_as_the_interaction_matrix_says():
    # Fly a level drone with a heading-frame command for a short dt and
    # compare the level-camera image motion with L(s, Z) nu_V.
    yaw, dt = 0.6, 1e-6
    command = np.array([0.7, -0.4, 0.3, 0.5])
    nu_V = heading_command_to_level_twist(command)
    s0, Z0 = _project(level_camera_rotation_in_world(yaw), GROUND_POINTS_W)
    p_WB = P_WB + rotation_z(yaw) @ command[:3] * dt
    s1, _ = project_points(
        (GROUND_POINTS_W - p_WB) @ level_camera_rotation_in_world(yaw + command[3] * dt)
    )
    for s_start, s_end, Z in zip(s0, s1, Z0, strict=True):
        predicted = point_interaction_matrix(s_start[0], s_start[1], Z) @ nu_V
        np.testing.assert_allclose(
            (s_end - s_start) / dt, predicted, rtol=1e-4, atol=1e-6
        )


def test_level_camera_twist_is_the_motion_of_the_level_frame():
    yaw, velocity_W, yaw_rate = 0.8, np.array([0.3, -0.5, 0.2]), 0.4
    nu_V = level_camera_twist_from_state(yaw, velocity_W, yaw_rate)
    R_WV = level_camera_rotation_in_world(yaw)
    np.testing.assert_allclose(nu_V[:3], R_WV.T @ velocity_W, atol=1e-15)
    # R_WV^T dR_WV/dt = [w_V]x, by central differences.
    h = 1e-6
    R_dot = (
        level_camera_rotation_in_world(yaw + h * yaw_rate)
        - level_camera_rotation_in_world(yaw - h * yaw_rate)
    ) / (2 * h)
    w_skew = R_WV.T @ R_dot
    np.testing.assert_allclose(
        nu_V[3:], [w_skew[2, 1], w_skew[0, 2], w_skew[1, 0]], atol=1e-9
    )


def test_level_camera_twist_system():
    system = LevelCameraTwist()
    assert system.get_state_input_port().get_name() == "state"
    assert system.get_state_input_port().size() == 12
    assert system.get_camera_twist_output_port().get_name() == "camera_twist"
    assert system.get_camera_twist_output_port().size() == 6
    context = system.CreateDefaultContext()
    state = np.arange(12.0) / 10.0
    system.get_state_input_port().FixValue(context, state)
    np.testing.assert_allclose(
        system.get_camera_twist_output_port().Eval(context),
        level_camera_twist_from_state(state[5], state[6:9], state[11]),
    )
