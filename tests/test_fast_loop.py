"""The closed loop's fast paths against the slow ones they replace.

- the plant's and the autopilot's ``double`` systems (scalar Python, no
  scalar-type checks, no numpy clip) against the generic, Drake-typed
  evaluation, to 1e-12, saturations and wind included;
- a steady wind, computed once a context, against its evaluation at each
  time; gusts still change with time;
- the coastline's fixed-step integrator (RK3 at 1/60 s) against the
  error-controlled RK3 it replaced and a 1e-10 accurate RK5, over 20 s of
  the autopilot flying random commands at the control rate in wind and a
  gust;
- the run's non-finite monitor (one ``isfinite`` over the whole state)
  against the state's entries one group at a time.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from control.cascaded_pid import _generic_cascaded_pid_outputs
from diagrams.scenarios import CoastlineTrackingScenario
from model.quadrotor import _generic_time_derivatives, saturate
from systems.cascaded_pid import CascadedPidController, CascadedPidGains
from systems.quadrotor_plant import QuadrotorParams, QuadrotorPlant
from systems.wind import GustConfig, GustsConfig, WindDisturbance


@pytest.mark.parametrize("with_wind", [True, False])
def test_plant_float_system_equals_the_generic_evaluation(
    with_wind, full_quadrotor_params
):
    params = full_quadrotor_params
    rng = np.random.default_rng(11)
    plant = QuadrotorPlant(params)
    context = plant.CreateDefaultContext()
    physical = np.asarray(params.physical_parameters())
    for _ in range(100):
        state = rng.normal(0.0, 1.0, 12)
        state[3:5] = rng.uniform(-1.3, 1.3, 2)
        # Beyond both rotor limits at times: the saturation is the system's.
        u = rng.uniform(-2.0, 9.0, 4)
        wind = rng.normal(0.0, 2.0, 3) if with_wind else np.zeros(3)
        context.SetContinuousState(state)
        plant.get_propeller_force_input_port().FixValue(context, u)
        if with_wind:
            plant.get_disturbance_force_input_port().FixValue(context, wind)
        fast = plant.EvalTimeDerivatives(context).CopyToVector()
        generic = _generic_time_derivatives(
            state,
            saturate(u, params.min_propeller_force, params.max_propeller_force),
            physical,
            params,
            wind,
            float,
        )
        np.testing.assert_allclose(fast, generic, rtol=1e-12, atol=1e-12)


def test_plant_float_system_reads_the_context_parameters(full_quadrotor_params):
    params = full_quadrotor_params
    plant = QuadrotorPlant(params)
    context = plant.CreateDefaultContext()
    state = np.r_[0.0, 0.0, 10.0, 0.1, -0.2, 0.3, 1.0, -0.5, 0.2, 0.3, 0.1, -0.2]
    context.SetContinuousState(state)
    u = np.full(4, 3.0)
    plant.get_propeller_force_input_port().FixValue(context, u)
    physical = plant.get_physical_parameters(context)
    physical.SetAtIndex(0, 2.0)  # mass [kg]
    physical.SetAtIndex(7, 0.9)  # drag_x [N s/m]
    generic = _generic_time_derivatives(
        state, u, physical.CopyToVector(), params, np.zeros(3), float
    )
    np.testing.assert_allclose(
        plant.EvalTimeDerivatives(context).CopyToVector(),
        generic,
        rtol=1e-12,
        atol=1e-12,
    )


def test_plant_float_system_near_gimbal_lock_is_drakes():
    plant = QuadrotorPlant()
    context = plant.CreateDefaultContext()
    state = np.zeros(12)
    state[4] = np.pi / 2
    context.SetContinuousState(state)
    plant.get_propeller_force_input_port().FixValue(context, np.full(4, 3.0))
    with pytest.raises(RuntimeError):
        plant.EvalTimeDerivatives(context)


def test_pid_float_system_equals_the_generic_evaluation():
    rng = np.random.default_rng(12)
    params = QuadrotorParams(inertia_xy=0.001, inertia_xz=-0.0005, drag_x=0.3)
    gains = CascadedPidGains()
    controller = CascadedPidController(params, gains)
    context = controller.CreateDefaultContext()
    for _ in range(100):
        controller_state = rng.normal(0.0, 3.0, 12)
        command = rng.normal(0.0, 2.0, 4)
        plant_state = rng.normal(0.0, 1.0, 12)
        plant_state[3:5] = rng.uniform(-1.2, 1.2, 2)
        context.SetContinuousState(controller_state)
        controller.get_velocity_command_input_port().FixValue(context, command)
        controller.get_state_input_port().FixValue(context, plant_state)
        u, state_dot = _generic_cascaded_pid_outputs(
            controller_state, command, plant_state, gains, params
        )
        np.testing.assert_allclose(
            controller.get_propeller_force_output_port().Eval(context),
            u,
            rtol=1e-12,
            atol=1e-12,
        )
        np.testing.assert_allclose(
            controller.EvalTimeDerivatives(context).CopyToVector(),
            state_dot,
            rtol=1e-12,
            atol=1e-12,
        )


class _CountingWind(WindDisturbance):
    """Counts the force's evaluations."""

    calls = 0

    def _CalcForce(self, context, output):
        self.calls += 1
        super()._CalcForce(context, output)


def _wind_forces(wind, times):
    context = wind.CreateDefaultContext()
    forces = []
    for t in times:
        context.SetTime(t)
        forces.append(wind.get_force_output_port().Eval(context).copy())
    return np.array(forces)


def test_steady_wind_is_computed_once_and_equals_its_evaluation():
    times = np.linspace(0.0, 10.0, 11)
    steady = _CountingWind([1.0, -2.0, 0.5])
    forces = _wind_forces(steady, times)
    np.testing.assert_array_equal(forces, np.tile([1.0, -2.0, 0.5], (11, 1)))
    assert steady.calls == 1


def test_gusts_still_follow_time():
    times = np.linspace(0.0, 10.0, 11)
    gust = GustConfig(start=2.0, duration=4.0, peak_force_W=[3.0, 0.0, 0.0])
    gusty = _CountingWind([1.0, -2.0, 0.5], GustsConfig(schedule=[gust]))
    forces = _wind_forces(gusty, times)
    expected = np.array([gusty.gusts.force(t) for t in times]) + [1.0, -2.0, 0.5]
    np.testing.assert_array_equal(forces, expected)
    assert forces[4, 0] == pytest.approx(4.0)  # mid-gust, t = 4 s
    assert gusty.calls == len(times)


class _CommandSequence(LeafSystem):
    """A velocity command that steps through ``table`` every ``period``, as
    the NMPC's does; with a no-op event at the camera's 30 Hz, which cuts
    the integrator's steps as the camera does."""

    def __init__(self, table, period):
        super().__init__()
        self._table = np.asarray(table)
        self._period = period
        index = self.DeclareDiscreteState(self._table[0])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Step)
        self.DeclareStateOutputPort("command", index)
        self.DeclarePeriodicPublishEvent(1.0 / 30.0, 0.0, lambda context: None)

    def _Step(self, context, discrete_state):
        k = round(context.get_time() / self._period)
        discrete_state.set_value(0, self._table[min(k, len(self._table) - 1)])


def _random_commands(duration, period, seed=0):
    """A random walk of ``[vx, vy, vz, yaw rate]`` about 1.5 m/s forward,
    within the coastline's range of commands."""
    rng = np.random.default_rng(seed)
    lower, upper = [0.5, -1.0, -0.5, -0.4], [2.5, 1.0, 0.5, 0.4]
    command, table = np.array([1.5, 0.0, 0.0, 0.0]), []
    for _ in range(int(duration / period) + 2):
        steps = rng.normal(0.0, [0.15, 0.15, 0.08, 0.06])
        command = np.clip(command + steps, lower, upper)
        table.append(command)
    return np.array(table)


def _autopilot_flight(config, duration=20.0):
    """The coastline's vehicle and autopilot under ``config``: the plant's
    state every 50 ms, and the derivative evaluations."""
    scenario = CoastlineTrackingScenario()
    builder = DiagramBuilder()
    plant = builder.AddSystem(QuadrotorPlant(scenario.quadrotor))
    pid = builder.AddSystem(CascadedPidController(scenario.quadrotor, scenario.pid))
    builder.Connect(pid.get_output_port(), plant.get_propeller_force_input_port())
    builder.Connect(plant.get_state_output_port(), pid.get_state_input_port())
    period = scenario.mpc.dt
    commands = builder.AddSystem(
        _CommandSequence(_random_commands(duration, period), period)
    )
    builder.Connect(commands.get_output_port(), pid.get_velocity_command_input_port())
    gust = GustConfig(start=3.0, duration=2.0, peak_force_W=[3.0, 2.0, 0.0])
    wind = builder.AddSystem(WindDisturbance([1.0, -0.5, 0.0], GustsConfig([gust])))
    builder.Connect(wind.get_output_port(), plant.get_disturbance_force_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, period)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(config, simulator)
    context = simulator.get_mutable_context()
    initial = np.zeros(12)
    initial[[2, 6]] = [scenario.altitude, 1.5]
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(initial)
    reference = np.zeros(12)
    reference[0] = 1.5
    pid.GetMyMutableContextFromRoot(context).SetContinuousState(reference)
    simulator.AdvanceTo(duration)
    evaluations = simulator.get_integrator().get_num_derivative_evaluations()
    return log.FindLog(context).data().T, evaluations


def test_fixed_step_integrator_is_within_its_stated_accuracy():
    """The default's fixed step against the error-controlled RK3 it replaced
    (relative accuracy 1e-3, steps of at most 10 ms) over 20 s: the
    position within 1e-3 m, the attitude within 5e-4 rad, the velocity
    within 5e-4 m/s, the attitude rates within 5e-3 rad/s (measured: 1.4e-4
    m, 9.0e-5 rad, 5.5e-5 m/s, 1.7e-3 rad/s in the rate loop's transients;
    against a 1e-10 accurate RK5 the same to two digits, the replaced
    integrator being within 5e-5 of it), a pixel of the default camera at
    15 m being 0.06 m or 4e-3 rad; with at most 30 % of the derivative
    evaluations (measured 27 %)."""
    default = CoastlineTrackingScenario().simulator
    assert not default.use_error_control
    fixed, fixed_evaluations = _autopilot_flight(default)
    slow, slow_evaluations = _autopilot_flight(
        SimulatorConfig(
            integration_scheme="runge_kutta3", max_step_size=0.01, accuracy=1e-3
        )
    )
    assert fixed.shape == slow.shape
    error = np.abs(fixed - slow)
    assert error[:, 0:3].max() < 1e-3, error[:, 0:3].max()
    assert error[:, 3:6].max() < 5e-4, error[:, 3:6].max()
    assert error[:, 6:9].max() < 5e-4, error[:, 6:9].max()
    assert error[:, 9:12].max() < 5e-3, error[:, 9:12].max()
    assert fixed_evaluations <= 0.3 * slow_evaluations


def test_monitor_stops_at_any_non_finite_state():
    from pydrake.systems.framework import EventStatus

    from diagrams.simulation import _non_finite_monitor
    from systems.wind import TurbulenceConfig

    builder = DiagramBuilder()
    builder.AddSystem(QuadrotorPlant())
    turbulence = TurbulenceConfig(force_std=[1.0, 1.0, 1.0])
    builder.AddSystem(WindDisturbance(turbulence=turbulence))
    builder.AddSystem(WindDisturbance(turbulence=turbulence))
    diagram = builder.Build()
    monitor = _non_finite_monitor(diagram)
    context = diagram.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 2
    succeeded = EventStatus.Severity.kSucceeded
    assert monitor(context).severity() == succeeded
    for bad in (np.nan, np.inf, -np.inf):
        for group in (None, 0, 1):
            trial = context.Clone()
            if group is None:
                state = np.zeros(12)
                state[7] = bad
                trial.SetContinuousState(state)
            else:
                trial.SetDiscreteState(group, [0.0, bad, 0.0])
            status = monitor(trial)
            assert status.severity() == EventStatus.Severity.kReachedTermination
            assert status.message().startswith("non-finite state")
