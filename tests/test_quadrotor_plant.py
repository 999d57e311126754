"""Contract tests of systems.quadrotor_plant against Drake's QuadrotorPlant."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import angular_velocity_in_body_reference
from pydrake.autodiffutils import (
    AutoDiffXd,
    ExtractGradient,
    ExtractValue,
    InitializeAutoDiff,
)
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.examples import QuadrotorPlant as DrakeQuadrotorPlant
from pydrake.math import RollPitchYaw
from pydrake.symbolic import Evaluate, Expression, MakeVectorVariable, Variable
from pydrake.systems.primitives import Linearize

from model.frames import rotation_rpy
from systems.quadrotor_plant import (
    QuadrotorParams,
    QuadrotorPhysicalParameters,
    QuadrotorPlant,
    QuadrotorPlant_,
    QuadrotorState,
    quadrotor_time_derivatives,
)

# pydrake silences this numpy warning on `dtype=object` (Expression) arrays
# at import (RobotLocomotion/drake#17898); pytest resets warning filters for
# each test, so the filter is repeated here.
pytestmark = pytest.mark.filterwarnings(
    "ignore:invalid value encountered in:RuntimeWarning"
)


def _drake_plant(params):
    return DrakeQuadrotorPlant(
        params.mass,
        params.arm_length,
        params.inertia(),
        params.force_constant,
        params.moment_constant,
    )


def _derivatives(plant, x, u, f_W=None):
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    plant.get_input_port(0).FixValue(context, u)
    if f_W is not None:
        plant.GetInputPort("disturbance_force_W").FixValue(context, f_W)
    return plant.EvalTimeDerivatives(context).CopyToVector()


def _rpy_rates_reference(rpy, w_WB_B):
    """``E(roll, pitch)^-1 w_WB_B``, written out."""
    sr, cr = np.sin(rpy[0]), np.cos(rpy[0])
    cp, tp = np.cos(rpy[1]), np.tan(rpy[1])
    wx, wy, wz = w_WB_B
    return np.array(
        [
            wx + sr * tp * wy + cr * tp * wz,
            cr * wy - sr * wz,
            (sr * wy + cr * wz) / cp,
        ]
    )


def _time_derivatives_reference(state, u, params, f_W):
    """Newton-Euler with the RPY-rate maps and E's derivative written out.

    ``u`` is unsaturated here; the inertia is inverted numerically.
    """
    roll, pitch, yaw = state[3:6]
    rolldot, pitchdot, yawdot = state[9:12]
    kF, kM, L = params.force_constant, params.moment_constant, params.arm_length
    F_B = np.array([0.0, 0.0, kF * np.sum(u)])
    tau_B = np.array(
        [
            L * kF * (u[1] - u[3]),
            L * kF * (u[2] - u[0]),
            kM * (u[0] - u[1] + u[2] - u[3]),
        ]
    )
    R_WB = rotation_rpy(roll, pitch, yaw)
    drag = np.array([params.drag_x, params.drag_y, params.drag_z])
    F_B = F_B - drag * (R_WB.T @ state[6:9])
    xyzDDt = (
        np.array([0.0, 0.0, -params.mass * params.gravity]) + R_WB @ F_B + f_W
    ) / params.mass
    inertia = params.inertia()
    w_B = angular_velocity_in_body_reference(state[3:6], state[9:12])
    alpha_B = np.linalg.inv(inertia) @ (tau_B - np.cross(w_B, inertia @ w_B))
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    Edot_rpyDt = np.array(
        [
            -cp * pitchdot * yawdot,
            -sr * rolldot * pitchdot
            + (cr * cp * rolldot - sr * sp * pitchdot) * yawdot,
            -cr * rolldot * pitchdot
            - (sr * cp * rolldot + cr * sp * pitchdot) * yawdot,
        ]
    )
    rpyDDt = _rpy_rates_reference(state[3:6], alpha_B - Edot_rpyDt)
    return np.concatenate([state[6:12], xyzDDt, rpyDDt])


# A vehicle with every term of the model active: full inertia, drag.
FULL_PARAMS = dataclasses.replace(
    QuadrotorParams.iris(),
    inertia_xy=1e-3,
    inertia_xz=-2e-3,
    inertia_yz=3e-3,
    drag_z=0.2,
    min_propeller_force=-math.inf,
    max_propeller_force=math.inf,
)


def _random_inputs(rng):
    state = rng.uniform(-2.0, 2.0, 12)
    state[4] = rng.uniform(-1.2, 1.2)  # away from gimbal lock
    return state, rng.uniform(-1.0, 6.0, 4), rng.uniform(-1.0, 1.0, 3)


def test_time_derivatives_equal_the_hand_written_formulas():
    rng = np.random.default_rng(21)
    for _ in range(50):
        state, u, f_W = _random_inputs(rng)
        np.testing.assert_allclose(
            quadrotor_time_derivatives(
                state, u, FULL_PARAMS.physical_parameters(), FULL_PARAMS, f_W
            ),
            _time_derivatives_reference(state, u, FULL_PARAMS, f_W),
            rtol=1e-12,
            atol=1e-12,
        )


def test_time_derivatives_equal_the_hand_written_formulas_in_autodiff():
    rng = np.random.default_rng(22)
    for _ in range(5):
        state, u, f_W = _random_inputs(rng)
        state = InitializeAutoDiff(state).ravel()
        ours = quadrotor_time_derivatives(
            state, u, FULL_PARAMS.physical_parameters(), FULL_PARAMS, f_W
        )
        reference = _time_derivatives_reference(state, u, FULL_PARAMS, f_W)
        np.testing.assert_allclose(
            ExtractValue(ours), ExtractValue(reference), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            ExtractGradient(ours),
            ExtractGradient(reference),
            rtol=1e-10,
            atol=1e-10,
        )


def test_time_derivatives_equal_the_hand_written_formulas_symbolically():
    x = MakeVectorVariable(12, "x")
    u = MakeVectorVariable(4, "u")
    ours = quadrotor_time_derivatives(
        x, u, FULL_PARAMS.physical_parameters(), FULL_PARAMS, np.zeros(3)
    )
    reference = _time_derivatives_reference(x, u, FULL_PARAMS, np.zeros(3))
    rng = np.random.default_rng(23)
    for _ in range(5):
        state, inputs, _ = _random_inputs(rng)
        env = dict(zip(list(x) + list(u), np.r_[state, inputs], strict=True))
        np.testing.assert_allclose(
            Evaluate(ours, env), Evaluate(reference, env), rtol=1e-12, atol=1e-12
        )


def test_ports_and_sizes():
    plant = QuadrotorPlant()
    assert plant.num_input_ports() == 2
    assert plant.num_output_ports() == 2
    assert plant.GetInputPort("propeller_force").size() == 4
    assert plant.GetInputPort("disturbance_force_W").size() == 3
    assert plant.GetOutputPort("state").size() == 12
    assert plant.num_continuous_states() == 12
    assert plant.get_propeller_force_input_port().get_name() == ("propeller_force")
    assert not plant.HasAnyDirectFeedthrough()
    assert list(QuadrotorState._fields[:6]) == [
        "x", "y", "z", "roll", "pitch", "yaw",
    ]  # fmt: skip


def test_port_accessors():
    plant = QuadrotorPlant()
    assert plant.get_propeller_force_input_port() is plant.GetInputPort(
        "propeller_force"
    )
    assert plant.get_disturbance_force_input_port() is plant.GetInputPort(
        "disturbance_force_W"
    )
    assert plant.get_state_output_port() is plant.GetOutputPort("state")
    assert plant.get_pose_output_port() is plant.GetOutputPort("X_WB")


def test_drake_default_matches_pydrake_constants():
    params = QuadrotorParams.drake_default()
    drake = DrakeQuadrotorPlant()
    assert params.mass == drake.m()
    assert params.gravity == drake.g()
    assert params.arm_length == drake.length()
    assert params.force_constant == drake.force_constant()
    assert params.moment_constant == drake.moment_constant()
    np.testing.assert_array_equal(params.inertia(), drake.inertia())


def test_default_vehicle_is_the_iris():
    assert QuadrotorParams() == QuadrotorParams.iris()
    assert QuadrotorPlant().params == QuadrotorParams.iris()
    assert QuadrotorParams.drake_default().mass == 0.775


@pytest.mark.parametrize(
    "params",
    [
        QuadrotorParams.drake_default(),
        dataclasses.replace(
            QuadrotorParams.iris(),
            drag_x=0.0,
            drag_y=0.0,
            min_propeller_force=-math.inf,
            max_propeller_force=math.inf,
        ),
        dataclasses.replace(
            QuadrotorParams.drake_default(),
            inertia_xy=1e-4,
            inertia_xz=-2e-4,
            inertia_yz=3e-4,
        ),
    ],
    ids=["drake_default", "iris_undragged", "full_inertia"],
)
def test_derivatives_equal_drake_at_random_states(params):
    ours, drake = QuadrotorPlant(params), _drake_plant(params)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = rng.uniform(-2.0, 2.0, 12)
        x[4] = rng.uniform(-1.2, 1.2)  # away from gimbal lock
        u = rng.uniform(-1.0, 6.0, 4)
        np.testing.assert_allclose(
            _derivatives(ours, x, u), _derivatives(drake, x, u), atol=1e-9
        )


def test_gimbal_lock_raises():
    plant = QuadrotorPlant()
    x = np.zeros(12)
    x[4] = math.pi / 2 - 1e-3
    with pytest.raises(RuntimeError, match="gimbal-lock"):
        _derivatives(plant, x, np.full(4, 3.0))


def test_disturbance_drag_and_saturation():
    params = QuadrotorParams.iris()
    plant = QuadrotorPlant(params)
    x = np.zeros(12)
    x[6:9] = [1.0, -2.0, 0.5]
    u = np.array([9.0, -1.0, 3.0, 3.0])  # rotors 0 and 1 saturate
    f_W = np.array([0.3, -0.2, 0.1])
    xdot = _derivatives(plant, x, u, f_W)
    clamped = np.array([params.max_propeller_force, 0.0, 3.0, 3.0])
    expected = (
        np.array(
            [
                -params.drag_x * 1.0,
                -params.drag_y * -2.0,
                clamped.sum() - params.mass * params.gravity,
            ]
        )
        + f_W
    ) / params.mass
    np.testing.assert_allclose(xdot[6:9], expected, atol=1e-12)
    # Saturated inputs give the same dynamics as the clamped inputs.
    np.testing.assert_allclose(xdot, _derivatives(plant, x, clamped, f_W), atol=1e-12)


def test_no_input():
    plant = QuadrotorPlant()
    context = plant.CreateDefaultContext()
    with pytest.raises(RuntimeError, match="propeller_force"):
        plant.EvalTimeDerivatives(context)
    # Zero thrust, no disturbance connected: free fall.
    xdot = _derivatives(plant, np.zeros(12), np.zeros(4))
    np.testing.assert_allclose(xdot, [0] * 8 + [-9.81, 0, 0, 0], atol=1e-15)


@pytest.mark.parametrize(
    "params", [QuadrotorParams.drake_default(), QuadrotorParams.iris()]
)
def test_hover_is_an_equilibrium(params):
    x = np.zeros(12)
    x[0:3] = [1.0, -2.0, 3.0]
    x[5] = 0.7  # any yaw
    u = np.full(4, params.hover_propeller_force())
    np.testing.assert_allclose(
        _derivatives(QuadrotorPlant(params), x, u), 0.0, atol=1e-12
    )


def test_linearization_at_hover_equals_drake():
    params = QuadrotorParams.drake_default()
    u0 = np.full(4, params.hover_propeller_force())
    linear = []
    for plant in (QuadrotorPlant(params), _drake_plant(params)):
        context = plant.CreateDefaultContext()
        plant.get_input_port(0).FixValue(context, u0)
        linear.append(
            Linearize(
                plant,
                context,
                input_port_index=plant.get_input_port(0).get_index(),
                output_port_index=plant.GetOutputPort("state").get_index(),
            )
        )
    np.testing.assert_allclose(linear[0].A(), linear[1].A(), atol=1e-12)
    np.testing.assert_allclose(linear[0].B(), linear[1].B(), atol=1e-12)
    # Thrust and torques: a rotor-0 push pitches the nose up (-y moment).
    assert linear[0].B()[10, 0] < 0


def test_scalar_conversion():
    plant = QuadrotorPlant(QuadrotorParams.iris())
    for converted in (plant.ToAutoDiffXd(), plant.ToSymbolic()):
        assert converted.params == plant.params
    ad = plant.ToAutoDiffXd()
    rng = np.random.default_rng(5)
    x, u = rng.uniform(-1, 1, 12), rng.uniform(0, 6, 4)
    context = ad.CreateDefaultContext()
    context.SetContinuousState([AutoDiffXd(v) for v in x])
    ad.get_input_port(0).FixValue(context, [AutoDiffXd(v) for v in u])
    values = [d.value() for d in ad.EvalTimeDerivatives(context).CopyToVector()]
    np.testing.assert_allclose(values, _derivatives(plant, x, u), atol=1e-12)
    assert QuadrotorPlant_[Expression] is type(plant.ToSymbolic())


def test_symbolic_first_six_derivatives_are_the_velocities():
    plant = QuadrotorPlant().ToSymbolic()
    context = plant.CreateDefaultContext()
    x = MakeVectorVariable(12, "x")
    u = MakeVectorVariable(4, "u")
    context.SetContinuousState(x)
    plant.get_input_port(0).FixValue(context, u)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    for i in range(6):
        assert xdot[i].EqualTo(Expression(x[i + 6])), (i, xdot[i])


def test_physical_parameters_are_symbolic_in_the_context():
    plant = QuadrotorPlant(QuadrotorParams.drake_default()).ToSymbolic()
    context = plant.CreateDefaultContext()
    mass, drag_x = Variable("m"), Variable("d_x")
    physical = QuadrotorPhysicalParameters(
        QuadrotorParams.drake_default().physical_parameters().astype(object)
    )
    physical.mass, physical.drag_x = mass, drag_x
    plant.get_physical_parameters(context).SetFromVector(physical[:])
    state = np.zeros(12)
    state[6] = 2.0  # flying along x_B
    context.SetContinuousState(state)
    plant.get_input_port(0).FixValue(context, np.full(4, 3.0))
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    env = {mass: 1.2, drag_x: 0.5}
    np.testing.assert_allclose(
        Evaluate(xdot[6:9], env).ravel(),
        [-0.5 * 2.0 / 1.2, 0.0, 12.0 / 1.2 - 9.81],
        atol=1e-12,
    )


def test_pose_output():
    plant = QuadrotorPlant()
    context = plant.CreateDefaultContext()
    x = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 0.3] + [0.0] * 6)
    context.SetContinuousState(x)
    X_WB = plant.GetOutputPort("X_WB").Eval(context)
    np.testing.assert_allclose(X_WB.translation(), x[0:3])
    np.testing.assert_allclose(
        X_WB.rotation().matrix(),
        RollPitchYaw(x[3:6]).ToRotationMatrix().matrix(),
        atol=1e-15,
    )
    symbolic = plant.ToSymbolic()
    X_WB = symbolic.GetOutputPort("X_WB").Eval(symbolic.CreateDefaultContext())
    assert X_WB.translation()[2].EqualTo(0.0)


def test_yaml_round_trip():
    params = QuadrotorParams.iris()
    loaded = yaml_load_typed(schema=QuadrotorParams, data=yaml_dump_typed(params))
    assert loaded == params
    drake = yaml_load_typed(
        schema=QuadrotorParams,
        data=yaml_dump_typed(QuadrotorParams.drake_default()),
    )
    assert drake.max_propeller_force == math.inf


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"mass": -1.0}, "mass"),
        ({"mass": math.nan}, "mass"),
        ({"inertia_zz": math.inf}, "inertia_zz"),
        ({"inertia_xy": 0.01}, "inertia_xy"),
        ({"arm_length": 0.0}, "arm_length"),
        ({"drag_y": -0.1}, "drag_y"),
        ({"min_propeller_force": 5.0, "max_propeller_force": 1.0},
         "max_propeller_force"),
        ({"max_propeller_force": math.nan}, "max_propeller_force"),
    ],
)  # fmt: skip
def test_bad_parameters_raise(changes, field):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(QuadrotorParams.drake_default(), **changes)
    params = QuadrotorParams.drake_default()
    for name, value in changes.items():
        setattr(params, name, value)
    with pytest.raises(ValueError, match=field):
        QuadrotorPlant(params)


def test_float_fast_path_equals_the_generic_derivatives(full_quadrotor_params):
    """The closed loop's scalar-Python path against the generic one
    (Drake's RollPitchYaw maps), at random states with full inertia, drag
    and wind, to rounding."""
    from model.quadrotor import _float_time_derivatives, _generic_time_derivatives

    rng = np.random.default_rng(7)
    params = full_quadrotor_params
    physical = np.asarray(params.physical_parameters())
    for _ in range(200):
        state = rng.normal(0.0, 1.0, 12)
        state[3:5] = rng.uniform(-1.3, 1.3, 2)
        u = rng.uniform(0.0, 7.0, 4)
        wind = rng.normal(0.0, 2.0, 3)
        fast = _float_time_derivatives(state, u, physical, params, wind)
        generic = _generic_time_derivatives(state, u, physical, params, wind, float)
        np.testing.assert_allclose(fast, generic, rtol=1e-12, atol=1e-12)
