"""The ArduPilot-style cascaded P/PID velocity controller as a Drake system.

A thin adapter over ``control/cascaded_pid.py``, which holds the control
law (the cascade of the paper's sections "Multirotor Low-Level Control"
and "Multirotor Under-actuation") and its gains; their names are
re-exported here.
"""

import dataclasses

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from control.cascaded_pid import (
    CASCADED_PID_STATE_FIELDS,
    CascadedPidGains,
    cascaded_pid_outputs,
    float_cascaded_pid_outputs,
)
from model.quadrotor import QuadrotorParams

__all__ = [
    "CascadedPidGains",
    "CascadedPidState",
    "CascadedPidController_",
    "CascadedPidController",
    "cascaded_pid_outputs",
]

CascadedPidState = namedview("CascadedPidState", CASCADED_PID_STATE_FIELDS)


@TemplateSystem.define("CascadedPidController_")
def CascadedPidController_(T):
    class Impl(LeafSystem_[T]):
        """ArduPilot-style cascaded velocity controller of a quadrotor.

        .. pydrake_system::

            name: CascadedPidController
            input_ports:
            - velocity_command
            - state
            output_ports:
            - propeller_force

        ``velocity_command`` (4) is ``[vx, vy, vz]`` in the heading frame
        H [m/s] and the yaw rate [rad/s]; ``state`` (12) is the plant's
        ``QuadrotorState``; ``propeller_force`` (4) are the rotor inputs,
        saturated to the rotor limits. The continuous state (12) is the
        :class:`CascadedPidState` (shaped reference and integrators).

        Args:
            params: the plant's ``QuadrotorParams`` (default ``iris()``).
            gains: the :class:`CascadedPidGains` (default: tuned for
                ``iris()``).
        """

        def _construct(self, params=None, gains=None, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self.params = (
                QuadrotorParams.iris()
                if params is None
                else dataclasses.replace(params)
            )
            self.gains = (
                CascadedPidGains() if gains is None else dataclasses.replace(gains)
            )
            self.params.validate()
            self.gains.validate()
            self.DeclareContinuousState(12)
            self._velocity_command = self.DeclareVectorInputPort("velocity_command", 4)
            self._state = self.DeclareVectorInputPort("state", 12)
            # The output and the derivatives share one evaluation a context.
            self._outputs = self.DeclareCacheEntry(
                "propeller force and state derivative",
                ValueProducer(
                    allocate=lambda: AbstractValue.Make((np.zeros(4), np.zeros(12))),
                    calc=self._CalcOutputs,
                ),
                {
                    self.xc_ticket(),
                    self._velocity_command.ticket(),
                    self._state.ticket(),
                },
            )
            self._propeller_force = self.DeclareVectorOutputPort(
                "propeller_force",
                4,
                self._CalcPropellerForce,
                prerequisites_of_calc={self._outputs.ticket()},
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, other.gains, converter=converter)

        def get_velocity_command_input_port(self):
            return self._velocity_command

        def get_state_input_port(self):
            return self._state

        def get_propeller_force_output_port(self):
            return self._propeller_force

        def _CalcOutputs(self, context, value):
            # The double system skips the scalar-type check (float path).
            outputs = float_cascaded_pid_outputs if T is float else cascaded_pid_outputs
            value.set_value(
                outputs(
                    context.get_continuous_state_vector().CopyToVector(),
                    self._velocity_command.Eval(context),
                    self._state.Eval(context),
                    self.gains,
                    self.params,
                )
            )

        def _CalcPropellerForce(self, context, output):
            output.SetFromVector(self._outputs.Eval(context)[0])

        def DoCalcTimeDerivatives(self, context, derivatives):
            derivatives.get_mutable_vector().SetFromVector(
                self._outputs.Eval(context)[1]
            )

    return Impl


CascadedPidController = CascadedPidController_[None]
