"""The closed loop's fast paths against the slow ones they replace.

- the plant's and the autopilot's ``double`` systems (scalar Python, no
  scalar-type checks, no numpy clip) against the generic, Drake-typed
  evaluation, to 1e-12, saturations and wind included;
- a steady wind, computed once a context, against its evaluation at each
  time; gusts still change with time.
"""

import numpy as np
import pytest

from control.cascaded_pid import _generic_cascaded_pid_outputs
from model.quadrotor import _generic_time_derivatives, saturate
from systems.cascaded_pid import CascadedPidController, CascadedPidGains
from systems.quadrotor_plant import QuadrotorParams, QuadrotorPlant
from systems.wind import GustConfig, GustsConfig, WindDisturbance

# A vehicle with every term of the dynamics: full inertia, drag on each
# axis, rotor limits.
FULL = QuadrotorParams(
    inertia_xy=0.001,
    inertia_xz=-0.0005,
    inertia_yz=0.0003,
    drag_x=0.3,
    drag_y=0.2,
    drag_z=0.1,
)


@pytest.mark.parametrize("with_wind", [True, False])
def test_plant_float_system_equals_the_generic_evaluation(with_wind):
    rng = np.random.default_rng(11)
    plant = QuadrotorPlant(FULL)
    context = plant.CreateDefaultContext()
    physical = np.asarray(FULL.physical_parameters())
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
            saturate(u, FULL.min_propeller_force, FULL.max_propeller_force),
            physical,
            FULL,
            wind,
            float,
        )
        np.testing.assert_allclose(fast, generic, rtol=1e-12, atol=1e-12)


def test_plant_float_system_reads_the_context_parameters():
    plant = QuadrotorPlant(FULL)
    context = plant.CreateDefaultContext()
    state = np.r_[0.0, 0.0, 10.0, 0.1, -0.2, 0.3, 1.0, -0.5, 0.2, 0.3, 0.1, -0.2]
    context.SetContinuousState(state)
    u = np.full(4, 3.0)
    plant.get_propeller_force_input_port().FixValue(context, u)
    physical = plant.get_physical_parameters(context)
    physical.SetAtIndex(0, 2.0)  # mass [kg]
    physical.SetAtIndex(7, 0.9)  # drag_x [N s/m]
    generic = _generic_time_derivatives(
        state, u, physical.CopyToVector(), FULL, np.zeros(3), float
    )
    np.testing.assert_allclose(
        plant.EvalTimeDerivatives(context).CopyToVector(),
        generic,
        rtol=1e-12,
        atol=1e-12,
    )


def test_plant_float_system_near_gimbal_lock_is_drakes():
    plant = QuadrotorPlant(FULL)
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
