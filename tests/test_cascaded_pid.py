"""Tests of systems.cascaded_pid in closed loop with the quadrotor plant.

Figures measured with the default gains on ``QuadrotorParams.iris()``
(5 % settling band, 10 ms samples):

- 1 m/s forward or lateral step: settles in 0.85 s, no overshoot;
- 1 m/s vertical step: settles in 0.90 s, no overshoot;
- 0.5 rad/s yaw-rate step: settles in 0.45 s, 2.4 % overshoot;
- 20 % of the weight as a horizontal gust: 0.53 m/s peak error, back
  within 0.1 m/s after 2.9 s, no steady-state error.

The tests allow some margin over these figures.
"""

import dataclasses
import math

import numpy as np
import pytest
from conftest import angular_velocity_in_body_reference
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Evaluate, Expression, MakeVectorVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    Linearize,
    LogVectorOutput,
)

from systems.cascaded_pid import (
    CascadedPidController,
    CascadedPidController_,
    CascadedPidGains,
    CascadedPidState,
    cascaded_pid_outputs,
)
from systems.quadrotor_plant import QuadrotorParams, QuadrotorPlant

# pydrake silences this numpy warning on `dtype=object` (Expression) arrays
# at import (RobotLocomotion/drake#17898); pytest resets warning filters for
# each test, so the filter is repeated here.
pytestmark = pytest.mark.filterwarnings(
    "ignore:invalid value encountered in:RuntimeWarning"
)

IRIS = QuadrotorParams.iris()
SAMPLE_PERIOD = 0.01  # [s]


def _closed_loop(command, disturbance_W=None, gains=None):
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", QuadrotorPlant(IRIS))
    controller = builder.AddNamedSystem(
        "controller", CascadedPidController(IRIS, gains)
    )
    builder.Connect(plant.GetOutputPort("state"), controller.GetInputPort("state"))
    builder.Connect(
        controller.GetOutputPort("propeller_force"),
        plant.GetInputPort("propeller_force"),
    )
    command_source = builder.AddSystem(ConstantVectorSource(command))
    builder.Connect(
        command_source.get_output_port(),
        controller.GetInputPort("velocity_command"),
    )
    if disturbance_W is not None:
        wind = builder.AddSystem(ConstantVectorSource(disturbance_W))
        builder.Connect(
            wind.get_output_port(), plant.GetInputPort("disturbance_force_W")
        )
    state_log = LogVectorOutput(plant.GetOutputPort("state"), builder, SAMPLE_PERIOD)
    force_log = LogVectorOutput(
        controller.GetOutputPort("propeller_force"), builder, SAMPLE_PERIOD
    )
    return builder.Build(), plant, controller, state_log, force_log


def _simulate(command, duration, disturbance_W=None, gains=None):
    diagram, plant, controller, state_log, force_log = _closed_loop(
        np.asarray(command, dtype=float), disturbance_W, gains
    )
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    root = simulator.get_context()
    states = state_log.FindLog(root)
    controller_state = (
        controller.GetMyContextFromRoot(root)
        .get_continuous_state_vector()
        .CopyToVector()
    )
    return (
        states.sample_times(),
        states.data(),
        force_log.FindLog(root).data(),
        controller_state,
    )


def _last_time_outside(times, error, bound):
    """The first sample time after which ``|error| <= bound`` for good."""
    outside = np.flatnonzero(np.abs(error) > bound)
    assert outside.size == 0 or outside[-1] + 1 < len(times), "never settles"
    return times[outside[-1] + 1] if outside.size else 0.0


def _rotation_z_reference(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _check_frame_maps(controller_state_dot, rng):
    """The PID's body rates and heading-frame velocities, against formulas.

    Two plant states that differ only in the RPY rates (or in the world
    velocity) change the integrators' rates by ``-ki E(rpy) delta_rpyDt``
    (or ``-ki R_WH^T delta_v_W``): the targets do not depend on them.
    """
    gains = CascadedPidGains()
    ki_rate = np.array(
        [gains.rate_ki_roll_pitch, gains.rate_ki_roll_pitch, gains.rate_ki_yaw]
    )
    ki_vel = np.array([gains.velocity_ki_xy, gains.velocity_ki_xy, gains.velocity_ki_z])
    for _ in range(10):
        state = rng.uniform(-0.5, 0.5, 12)
        changed = state.copy()
        changed[9:12] += rng.uniform(-1.0, 1.0, 3)
        delta = controller_state_dot(changed) - controller_state_dot(state)
        np.testing.assert_allclose(
            -delta[6:9] / ki_rate,
            angular_velocity_in_body_reference(state[3:6], changed[9:12] - state[9:12]),
            atol=1e-12,
        )
        changed = state.copy()
        changed[6:9] += rng.uniform(-1.0, 1.0, 3)
        delta = controller_state_dot(changed) - controller_state_dot(state)
        np.testing.assert_allclose(
            -delta[3:6] / ki_vel,
            _rotation_z_reference(state[5]).T @ (changed[6:9] - state[6:9]),
            atol=1e-12,
        )


def test_frame_maps_equal_the_hand_written_formulas():
    rng = np.random.default_rng(41)
    controller_state = rng.uniform(-0.2, 0.2, 12)
    command = np.array([0.5, -0.3, 0.2, 0.1])
    _check_frame_maps(
        lambda plant_state: cascaded_pid_outputs(
            controller_state, command, plant_state, CascadedPidGains(), IRIS
        )[1],
        rng,
    )


def test_frame_maps_equal_the_hand_written_formulas_symbolically():
    rng = np.random.default_rng(42)
    x = MakeVectorVariable(12, "x")
    controller_state_dot = cascaded_pid_outputs(
        rng.uniform(-0.2, 0.2, 12),
        np.array([0.5, -0.3, 0.2, 0.1]),
        x,
        CascadedPidGains(),
        IRIS,
    )[1]
    _check_frame_maps(
        lambda plant_state: Evaluate(
            controller_state_dot, dict(zip(x, plant_state, strict=True))
        ).ravel(),
        rng,
    )


def test_ports_and_sizes():
    controller = CascadedPidController()
    assert controller.num_input_ports() == 2
    assert controller.GetInputPort("velocity_command").size() == 4
    assert controller.GetInputPort("state").size() == 12
    assert controller.GetOutputPort("propeller_force").size() == 4
    assert controller.num_continuous_states() == len(CascadedPidState._fields)
    assert controller.params == IRIS


def test_port_accessors():
    controller = CascadedPidController()
    assert controller.get_velocity_command_input_port() is (
        controller.GetInputPort("velocity_command")
    )
    assert controller.get_state_input_port() is controller.GetInputPort("state")
    assert controller.get_propeller_force_output_port() is (
        controller.GetOutputPort("propeller_force")
    )


def test_no_input_raises_and_hover_command_gives_hover_forces():
    controller = CascadedPidController()
    context = controller.CreateDefaultContext()
    with pytest.raises(RuntimeError, match="velocity_command|state"):
        controller.GetOutputPort("propeller_force").Eval(context)
    controller.GetInputPort("velocity_command").FixValue(context, np.zeros(4))
    controller.GetInputPort("state").FixValue(context, np.zeros(12))
    np.testing.assert_allclose(
        controller.GetOutputPort("propeller_force").Eval(context),
        IRIS.hover_propeller_force(),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(), 0.0
    )


def test_mixer_inverts_the_plant_allocation():
    # A level drone asked to yaw: the yaw torque alone, no net thrust change,
    # so the plant's rotor torques reproduce I * alpha_des exactly.
    controller = CascadedPidController()
    context = controller.CreateDefaultContext()
    controller.GetInputPort("velocity_command").FixValue(context, [0.0, 0.0, 0.0, 0.5])
    controller.GetInputPort("state").FixValue(context, np.zeros(12))
    u = controller.GetOutputPort("propeller_force").Eval(context)
    gains = controller.gains
    alpha_z = (
        gains.rate_kp_yaw * 0.5
        + gains.rate_kd_yaw * 0.5 / gains.rate_derivative_filter_time_constant
    )
    assert np.sum(u) == pytest.approx(IRIS.mass * IRIS.gravity, rel=1e-12)
    assert IRIS.moment_constant * (u[0] - u[1] + u[2] - u[3]) == (
        pytest.approx(IRIS.inertia_zz * alpha_z, rel=1e-12)
    )
    assert u[1] - u[3] == pytest.approx(0.0, abs=1e-12)


def test_scalar_conversion_and_symbolic_output():
    controller = CascadedPidController()
    for converted in (controller.ToAutoDiffXd(), controller.ToSymbolic()):
        assert converted.gains == controller.gains
        assert converted.params == controller.params
    assert type(controller.ToSymbolic()) is CascadedPidController_[Expression]
    ad = controller.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    ad.GetInputPort("velocity_command").FixValue(
        context, [AutoDiffXd(v) for v in (0.3, -0.2, 0.1, 0.2)]
    )
    ad.GetInputPort("state").FixValue(context, [AutoDiffXd(0.0)] * 12)
    forces = ad.GetOutputPort("propeller_force").Eval(context)
    assert all(np.isfinite([f.value() for f in forces]))

    symbolic = controller.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    x = MakeVectorVariable(12, "x")
    symbolic.GetInputPort("velocity_command").FixValue(context, np.zeros(4))
    symbolic.GetInputPort("state").FixValue(context, x)
    forces = symbolic.GetOutputPort("propeller_force").Eval(context)
    # Rotor 0 (on +x_B) pitches, rotor 1 (on +y_B) rolls.
    assert {v.get_name() for v in forces[0].GetVariables()} >= {"x(4)", "x(10)"}
    assert {v.get_name() for v in forces[1].GetVariables()} >= {"x(3)", "x(9)"}


def test_default_plant_and_controller_hold_altitude():
    # Both defaults are the Iris: wired together with a zero velocity
    # command, the drone holds its altitude.
    assert QuadrotorPlant().params == CascadedPidController().params == IRIS
    builder = DiagramBuilder()
    plant = builder.AddSystem(QuadrotorPlant())
    controller = builder.AddSystem(CascadedPidController())
    builder.Connect(plant.get_state_output_port(), controller.get_state_input_port())
    builder.Connect(
        controller.get_propeller_force_output_port(),
        plant.get_propeller_force_input_port(),
    )
    command = builder.AddSystem(ConstantVectorSource(np.zeros(4)))
    builder.Connect(
        command.get_output_port(), controller.get_velocity_command_input_port()
    )
    simulator = Simulator(builder.Build())
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    z0 = 10.0
    plant_context.SetContinuousState(np.r_[0.0, 0.0, z0, np.zeros(9)])
    simulator.AdvanceTo(5.0)
    state = plant_context.get_continuous_state_vector().CopyToVector()
    assert abs(state[2] - z0) < 0.05
    np.testing.assert_allclose(state[6:9], 0.0, atol=0.01)


def test_closed_loop_hover_is_stable():
    diagram, plant, controller, _, _ = _closed_loop(np.zeros(4))
    context = diagram.CreateDefaultContext()
    A = Linearize(diagram, context, equilibrium_check_tolerance=1e-10).A()
    # Where x, y, z and yaw sit in the diagram's state.
    plant.GetMyContextFromRoot(context).SetContinuousState(np.arange(1, 13))
    diagram_state = context.get_continuous_state_vector().CopyToVector()
    free = [int(np.flatnonzero(diagram_state == i + 1)[0]) for i in (0, 1, 2, 5)]
    # Velocity mode feeds back neither position nor yaw: their columns are
    # zero, so they contribute four zero eigenvalues and nothing else.
    assert np.all(A[:, free] == 0.0)
    kept = [i for i in range(A.shape[0]) if i not in free]
    eigenvalues = np.linalg.eigvals(A[np.ix_(kept, kept)])
    assert len(eigenvalues) == 20
    assert np.max(eigenvalues.real) < -0.1, np.sort_complex(eigenvalues)


@pytest.mark.parametrize(
    "command, index, settle_by, max_overshoot",
    [
        ([1.0, 0.0, 0.0, 0.0], 6, 1.2, 0.03),  # forward, xdot
        ([0.0, 1.0, 0.0, 0.0], 7, 1.2, 0.03),  # lateral (left), ydot
        ([0.0, 0.0, 1.0, 0.0], 8, 1.2, 0.03),  # up, zdot
        ([0.0, 0.0, 0.0, 0.5], 11, 0.8, 0.05),  # yaw rate
    ],
    ids=["forward", "lateral", "vertical", "yaw_rate"],
)
def test_step_response(command, index, settle_by, max_overshoot):
    times, states, forces, _ = _simulate(command, duration=4.0)
    target = command[index - 8] if index == 11 else command[index - 6]
    response = states[index]
    settling_time = _last_time_outside(times, response - target, 0.05 * abs(target))
    assert settling_time <= settle_by
    assert np.max(response) <= target * (1.0 + max_overshoot)
    # The other velocities stay small: the loops are decoupled.
    others = [i for i in (6, 7, 8, 11) if i != index]
    assert np.max(np.abs(states[others])) < 0.05
    # No saturation at all, hence no saturation chatter.
    assert np.all(forces > IRIS.min_propeller_force)
    assert np.all(forces < IRIS.max_propeller_force)


def test_gust_is_rejected_with_integral_action():
    gust = 0.2 * IRIS.mass * IRIS.gravity
    duration = 8.0
    times, states, forces, controller_state = _simulate(
        np.zeros(4), duration, disturbance_W=[0.0, gust, 0.0]
    )
    error = np.linalg.norm(states[6:9], axis=0)
    assert 0.2 < np.max(error)  # the gust is felt
    assert _last_time_outside(times, error, 0.1) <= 3.5
    assert error[-1] < 0.005  # no steady-state error
    # The integral term holds the gust: -F / m along y_H (yaw stays 0).
    c = CascadedPidState(controller_state)
    assert c.i_vel_y == pytest.approx(-gust / IRIS.mass, abs=0.02)
    assert np.all(forces < IRIS.max_propeller_force)

    # Without the integral term, a steady error remains.
    proportional_only = dataclasses.replace(CascadedPidGains(), velocity_ki_xy=0.0)
    _, states, _, _ = _simulate(
        np.zeros(4),
        duration,
        disturbance_W=[0.0, gust, 0.0],
        gains=proportional_only,
    )
    assert np.abs(states[7, -1]) > 0.3


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"velocity_kp_xy": math.nan}, "velocity_kp_xy"),
        ({"rate_ki_yaw": math.inf}, "rate_ki_yaw"),
        ({"attitude_kp": -1.0}, "attitude_kp"),
        ({"rate_kp_roll_pitch": 0.0}, "rate_kp_roll_pitch"),
        ({"rate_derivative_filter_time_constant": 0.0},
         "rate_derivative_filter_time_constant"),
        ({"max_tilt": 2.0}, "max_tilt"),
        ({"tilt_region_roll": 0.0}, "tilt_region_roll"),
        ({"tilt_region_pitch": math.nan}, "tilt_region_pitch"),
        ({"tilt_region_exponent": 0.5}, "tilt_region_exponent"),
    ],
)  # fmt: skip
def test_bad_gains_raise(changes, field):
    with pytest.raises(ValueError, match=field):
        CascadedPidGains(**changes)
    gains = CascadedPidGains()
    for name, value in changes.items():
        setattr(gains, name, value)
    with pytest.raises(ValueError, match=field):
        CascadedPidController(IRIS, gains)


def test_bad_plant_parameters_raise():
    params = QuadrotorParams.iris()
    params.mass = -1.5
    with pytest.raises(ValueError, match="mass"):
        CascadedPidController(params)


@pytest.mark.parametrize("region", [False, True])
def test_float_fast_path_equals_the_generic_controller(region):
    """The closed loop's scalar-Python path against the generic one, at
    random controller and plant states (saturations included, and the
    joint roll-pitch region where it binds), to rounding."""
    from control.cascaded_pid import (
        _generic_cascaded_pid_outputs,
        float_cascaded_pid_outputs,
    )

    rng = np.random.default_rng(8)
    params = QuadrotorParams(inertia_xy=0.001, inertia_xz=-0.0005, drag_x=0.3)
    gains = CascadedPidGains()
    if region:
        gains = dataclasses.replace(
            gains,
            tilt_region_roll=0.35,
            tilt_region_pitch=0.3,
            tilt_region_exponent=1.5,
        )
    for _ in range(300):
        controller_state = rng.normal(0.0, 3.0, 12)
        command = rng.normal(0.0, 2.0, 4)
        plant_state = rng.normal(0.0, 1.0, 12)
        plant_state[3:5] = rng.uniform(-1.2, 1.2, 2)
        fast = float_cascaded_pid_outputs(
            controller_state, command, plant_state, gains, params
        )
        generic = _generic_cascaded_pid_outputs(
            controller_state, command, plant_state, gains, params
        )
        for a, b in zip(fast, generic, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def _desired_tilt(gains, a_des_H):
    """The desired (roll, pitch) the controller makes of a horizontal
    acceleration demand ``a_des_H``, read back from its attitude targets
    (hover state, zero rates: ``r_des = kp (roll_des - 0)``)."""
    from control.cascaded_pid import float_cascaded_pid_outputs

    controller_state = np.zeros(12)
    controller_state[3:5] = a_des_H  # the velocity integrals
    outputs = float_cascaded_pid_outputs(
        controller_state, np.zeros(4), np.zeros(12), gains, IRIS
    )
    rates = np.asarray(outputs[1])[6:8] / gains.rate_ki_roll_pitch  # rate errors
    return rates / gains.attitude_kp


def test_the_joint_region_cuts_the_pitch_and_keeps_the_roll():
    free = CascadedPidGains(max_tilt=0.3)
    region = dataclasses.replace(
        free, tilt_region_roll=0.35, tilt_region_pitch=0.25, tilt_region_exponent=1.5
    )
    for demand in ([2.0, 0.0], [0.0, -2.0], [2.0, -2.0], [-3.0, 1.5], [0.5, 0.5]):
        roll_free, pitch_free = _desired_tilt(free, demand)
        roll, pitch = _desired_tilt(region, demand)
        assert roll == pytest.approx(roll_free, abs=1e-12)  # the roll holds
        inside = (abs(roll_free) / 0.35) ** 1.5 + (abs(pitch_free) / 0.25) ** 1.5
        if inside <= 1.0:
            assert pitch == pytest.approx(pitch_free, abs=1e-12)
        else:  # on the boundary, the pitch's sign kept
            bound = (abs(roll) / 0.35) ** 1.5 + (abs(pitch) / 0.25) ** 1.5
            assert bound == pytest.approx(1.0, abs=1e-9)
            assert np.sign(pitch) == np.sign(pitch_free)
