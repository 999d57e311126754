"""Contract tests of the kinematic free-flying camera."""

import numpy as np
import pytest
from pydrake.autodiffutils import (
    AutoDiffXd,
    ExtractGradient,
    ExtractValue,
    InitializeAutoDiff,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.symbolic import Evaluate, Expression, MakeVectorVariable, Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from model.frames import R_BC, rotation_rpy
from systems.free_camera import (
    FreeFlyingCamera,
    FreeFlyingCamera_,
    FreeFlyingCameraState,
    free_camera_time_derivatives,
)


def _skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _time_derivatives_reference(state, nu_C):
    """``p_dot = R_WB R_BC v_C``, ``rpy_dot = E(rpy)^-1 R_BC w_C``, written out."""
    roll, pitch = state[3], state[4]
    p_dot = rotation_rpy(*state[3:6]) @ (R_BC @ nu_C[:3])
    w_B = R_BC @ nu_C[3:6]
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    rpy_dot = np.array(
        [
            w_B[0] + (sr * w_B[1] + cr * w_B[2]) * sp / cp,
            cr * w_B[1] - sr * w_B[2],
            (sr * w_B[1] + cr * w_B[2]) / cp,
        ]
    )
    return np.concatenate([p_dot, rpy_dot])


def _random_pose_and_twist(rng):
    state = np.concatenate([rng.normal(size=3), rng.uniform(-1.2, 1.2, 3)])
    return state, rng.normal(size=6)


def test_derivatives_equal_the_hand_written_formulas():
    rng = np.random.default_rng(31)
    for _ in range(50):
        state, nu_C = _random_pose_and_twist(rng)
        np.testing.assert_allclose(
            free_camera_time_derivatives(state, nu_C),
            _time_derivatives_reference(state, nu_C),
            rtol=1e-12,
            atol=1e-12,
        )


def test_derivatives_equal_the_hand_written_formulas_in_autodiff():
    rng = np.random.default_rng(32)
    for _ in range(5):
        state, nu_C = _random_pose_and_twist(rng)
        variables = InitializeAutoDiff(np.r_[state, nu_C]).ravel()
        ours = free_camera_time_derivatives(variables[:6], variables[6:])
        reference = _time_derivatives_reference(variables[:6], variables[6:])
        np.testing.assert_allclose(
            ExtractValue(ours), ExtractValue(reference), atol=1e-12
        )
        np.testing.assert_allclose(
            ExtractGradient(ours), ExtractGradient(reference), atol=1e-12
        )


def test_derivatives_equal_the_hand_written_formulas_symbolically():
    x, nu = MakeVectorVariable(6, "x"), MakeVectorVariable(6, "nu")
    ours = free_camera_time_derivatives(x, nu)
    reference = _time_derivatives_reference(x, nu)
    rng = np.random.default_rng(33)
    for _ in range(5):
        state, nu_C = _random_pose_and_twist(rng)
        env = dict(zip(list(x) + list(nu), np.r_[state, nu_C], strict=True))
        np.testing.assert_allclose(
            Evaluate(ours, env), Evaluate(reference, env), atol=1e-12
        )


def test_ports_and_sizes():
    camera = FreeFlyingCamera()
    assert camera.num_input_ports() == 1
    assert camera.get_camera_twist_input_port().get_name() == "camera_twist"
    assert camera.get_camera_twist_input_port().size() == 6
    assert camera.get_state_output_port().get_name() == "state"
    assert camera.get_state_output_port().size() == 6
    assert camera.get_pose_output_port().get_name() == "X_WB"
    assert camera.GetOutputPort("X_WB") is camera.get_pose_output_port()
    assert camera.num_continuous_states() == 6


@pytest.mark.parametrize("seed", range(5))
def test_derivatives_match_rigid_body_kinematics(seed):
    """p_dot = R_WB R_BC v_C and d/dt R_WB = R_WB [R_BC w_C]x."""
    rng = np.random.default_rng(seed)
    state = np.concatenate([rng.normal(size=3), rng.uniform(-0.6, 0.6, 3)])
    nu_C = rng.normal(size=6)
    state_dot = free_camera_time_derivatives(state, nu_C)
    R_WB = rotation_rpy(*state[3:6])
    np.testing.assert_allclose(state_dot[:3], R_WB @ R_BC @ nu_C[:3], atol=1e-12)
    h = 1e-6
    R_plus = rotation_rpy(*(state[3:6] + h * state_dot[3:6]))
    R_minus = rotation_rpy(*(state[3:6] - h * state_dot[3:6]))
    R_dot = (R_plus - R_minus) / (2 * h)
    np.testing.assert_allclose(R_dot, R_WB @ _skew(R_BC @ nu_C[3:]), atol=1e-7)


def test_gimbal_lock_raises_unless_roll_and_pitch_are_held():
    state = np.array([0.0, 0.0, 10.0, 0.1, np.pi / 2 - 1e-3, 0.0])
    nu_C = np.array([0.0, 0.0, 0.0, 0.1, 0.2, 0.3])
    with pytest.raises(RuntimeError, match="gimbal-lock"):
        free_camera_time_derivatives(state, nu_C)
    assert np.all(np.isfinite(free_camera_time_derivatives(state, nu_C, True)))


def test_system_derivatives_and_pose_output():
    camera = FreeFlyingCamera()
    context = camera.CreateDefaultContext()
    state = np.array([1.0, -2.0, 10.0, 0.1, -0.2, 0.7])
    nu_C = np.array([0.3, -0.1, 0.2, 0.05, -0.04, 0.3])
    context.SetContinuousState(state)
    camera.get_camera_twist_input_port().FixValue(context, nu_C)
    derivatives = camera.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(
        derivatives, free_camera_time_derivatives(state, nu_C), atol=1e-14
    )
    X_WB = camera.get_pose_output_port().Eval(context)
    expected = RigidTransform(RollPitchYaw(state[3:6]), state[:3])
    assert X_WB.IsNearlyEqualTo(expected, 1e-14)
    view = FreeFlyingCameraState(camera.get_state_output_port().Eval(context))
    assert view.yaw == pytest.approx(0.7)


def test_hold_roll_pitch_ignores_wx_wy():
    state = np.array([0.0, 0.0, 8.0, 0.0, 0.0, 0.4])
    nu_C = np.array([0.5, 0.2, -0.1, 0.3, -0.7, 0.25])
    state_dot = free_camera_time_derivatives(state, nu_C, hold_roll_pitch=True)
    assert state_dot[3] == 0.0 and state_dot[4] == 0.0
    # The camera's z axis points down: a positive wz turns the yaw negative.
    assert state_dot[5] == pytest.approx(-0.25)
    # Level camera: v_W = R_z(yaw) R_BC v_C.
    np.testing.assert_allclose(
        state_dot[:3], rotation_rpy(0, 0, 0.4) @ R_BC @ nu_C[:3], atol=1e-12
    )


def test_scalar_conversion_and_symbolic_form():
    camera = FreeFlyingCamera(hold_roll_pitch=True)
    for converted in (camera.ToAutoDiffXd(), camera.ToSymbolic()):
        assert converted.hold_roll_pitch
    assert FreeFlyingCamera_[AutoDiffXd] is type(camera.ToAutoDiffXd())
    symbolic = FreeFlyingCamera_[Expression]()
    context = symbolic.CreateDefaultContext()
    x = [Variable(name) for name in FreeFlyingCameraState._fields]
    nu = [Variable(f"nu{i}") for i in range(6)]
    context.SetContinuousState([Expression(v) for v in x])
    symbolic.get_camera_twist_input_port().FixValue(
        context, [Expression(v) for v in nu]
    )
    derivatives = symbolic.EvalTimeDerivatives(context).CopyToVector()
    # The position rates do not depend on the position, and are linear in v.
    for k in range(3):
        variables = derivatives[k].GetVariables()
        assert not any(variables.include(x[i]) for i in range(3))
        assert not any(variables.include(nu[i]) for i in range(3, 6))
    # Substituting numbers reproduces the float derivatives.
    values = np.array([1.0, 2.0, 3.0, 0.2, -0.1, 0.5])
    twist = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    env = dict(zip(x + nu, np.concatenate([values, twist]), strict=True))
    numeric = [d.Evaluate(env) for d in derivatives]
    np.testing.assert_allclose(
        numeric, free_camera_time_derivatives(values, twist), atol=1e-12
    )


def test_simulation_with_constant_twist_moves_along_the_rotated_velocity():
    builder = DiagramBuilder()
    camera = builder.AddSystem(FreeFlyingCamera(hold_roll_pitch=True))
    nu_C = np.array([0.5, -0.2, 0.1, 0.0, 0.0, 0.0])
    twist = builder.AddSystem(ConstantVectorSource(nu_C))
    builder.Connect(twist.get_output_port(), camera.get_camera_twist_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = camera.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    context.SetContinuousState([0.0, 0.0, 10.0, 0.0, 0.0, 0.3])
    simulator.AdvanceTo(2.0)
    expected = np.array([0.0, 0.0, 10.0]) + 2.0 * (
        rotation_rpy(0, 0, 0.3) @ R_BC @ nu_C[:3]
    )
    state = context.get_continuous_state_vector().CopyToVector()
    np.testing.assert_allclose(state[:3], expected, atol=1e-6)
    np.testing.assert_allclose(state[3:], [0.0, 0.0, 0.3], atol=1e-12)
