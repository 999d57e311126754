"""A Newton-Euler quadrotor with Drake's ``QuadrotorPlant`` layout.

The vehicle under the paper's NMPC (a 3DR Iris under ArduPilot in the
paper's section "Realistic Simulation Results"). The state, input
and rotor layout are those of ``pydrake.examples.QuadrotorPlant``:

- state ``[x, y, z, roll, pitch, yaw, xdot, ydot, zdot, rolldot, pitchdot,
  yawdot]``: ``p_WB_W`` [m], Drake's ``RollPitchYaw`` of ``R_WB`` [rad]
  and their time derivatives;
- input: four rotor commands ``u`` (propeller forces when
  ``force_constant = 1``); rotor ``i`` pushes ``force_constant * u_i``
  along ``+z_B`` and twists ``moment_constant * u_i`` about ``z_B`` with
  sign ``+, -, +, -``. Rotors 0, 1, 2, 3 sit at ``+x_B, +y_B, -x_B, -y_B``,
  ``arm_length`` from the centre of mass (a "+" frame).

Beyond Drake's plant: a linear drag in the body frame, a world-frame
disturbance force (wind) and rotor saturation. With zero drag, no
disturbance and unsaturated inputs the time derivatives equal Drake's.
Mass, inertia and drag are numeric parameters of the Context, so a
symbolic study can make them variables.

The parameters and the dynamics are ``model/quadrotor.py``'s (re-exported
here); this module is the Drake system and the state's named views.
"""

import dataclasses

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from model.quadrotor import (
    PHYSICAL_PARAMETER_FIELDS,
    STATE_FIELDS,
    QuadrotorParams,
    float_quadrotor_time_derivatives,
    float_saturate,
    inertia_matrix,
    quadrotor_time_derivatives,
    saturate,
)
from systems._body_pose import declare_state_and_pose_outputs

__all__ = [
    "QuadrotorParams",
    "QuadrotorState",
    "QuadrotorPhysicalParameters",
    "QuadrotorPlant_",
    "QuadrotorPlant",
    "inertia_matrix",
    "quadrotor_time_derivatives",
    "saturate",
]

# No disturbance force, for the float path's unconnected input [N].
_ZERO3 = (0.0, 0.0, 0.0)

QuadrotorState = namedview("QuadrotorState", STATE_FIELDS)

# The numeric parameter of the plant's Context.
QuadrotorPhysicalParameters = namedview(
    "QuadrotorPhysicalParameters", PHYSICAL_PARAMETER_FIELDS
)


@TemplateSystem.define("QuadrotorPlant_")
def QuadrotorPlant_(T):
    class Impl(LeafSystem_[T]):
        """A quadrotor written from Newton-Euler, with Drake's layout.

        .. pydrake_system::

            name: QuadrotorPlant
            input_ports:
            - propeller_force
            - disturbance_force_W (optional)
            output_ports:
            - state
            - X_WB

        ``propeller_force`` (4) are the rotor inputs, each saturated to
        ``[min_propeller_force, max_propeller_force]``;
        ``disturbance_force_W`` (3) is an external force on the body in W
        [N], zero when unconnected. ``state`` (12) is the
        :class:`QuadrotorState`; ``X_WB`` (``RigidTransform_[T]``) is the
        body pose for the camera and visualisation.

        The Context's numeric parameter 0 is the
        :class:`QuadrotorPhysicalParameters` (mass, inertia, drag).

        Args:
            params: the :class:`QuadrotorParams`; default
                :meth:`QuadrotorParams.iris`, the vehicle the default
                ``CascadedPidController`` is built for (Drake's own
                plant's constants are :meth:`QuadrotorParams.drake_default`).
        """

        def _construct(self, params=None, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self.params = (
                QuadrotorParams.iris()
                if params is None
                else dataclasses.replace(params)
            )
            self.params.validate()
            self._physical_index = self.DeclareNumericParameter(
                BasicVector_[T](self.params.physical_parameters())
            )
            self._propeller_force = self.DeclareVectorInputPort("propeller_force", 4)
            self._disturbance_force_W = self.DeclareVectorInputPort(
                "disturbance_force_W", 3
            )
            self._state, self._X_WB = declare_state_and_pose_outputs(self, T, 12)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, converter=converter)

        def get_propeller_force_input_port(self):
            return self._propeller_force

        def get_disturbance_force_input_port(self):
            return self._disturbance_force_W

        def get_state_output_port(self):
            return self._state

        def get_pose_output_port(self):
            return self._X_WB

        def get_physical_parameters(self, context):
            """The mutable numeric parameter (a ``BasicVector_[T]``)."""
            return context.get_mutable_numeric_parameter(self._physical_index)

        def DoCalcTimeDerivatives(self, context, derivatives):
            if T is float:
                derivatives.SetFromVector(self._FloatTimeDerivatives(context))
                return
            state = context.get_continuous_state_vector().CopyToVector()
            u = saturate(
                self._propeller_force.Eval(context),
                self.params.min_propeller_force,
                self.params.max_propeller_force,
            )
            if self._disturbance_force_W.HasValue(context):
                f_disturbance_W = self._disturbance_force_W.Eval(context)
            else:
                f_disturbance_W = np.zeros(3)
            physical = context.get_numeric_parameter(
                self._physical_index
            ).CopyToVector()
            derivatives.get_mutable_vector().SetFromVector(
                quadrotor_time_derivatives(
                    state, u, physical, self.params, f_disturbance_W
                )
            )

        def _FloatTimeDerivatives(self, context):
            """The ``double`` system's derivatives: the scalar-Python path
            without the scalar-type checks and numpy's clip (the closed
            loop's hot path; tests/test_fast_loop.py checks it equal to
            the generic evaluation)."""
            disturbance = self._disturbance_force_W
            return float_quadrotor_time_derivatives(
                context.get_continuous_state_vector().CopyToVector(),
                float_saturate(
                    self._propeller_force.Eval(context),
                    self.params.min_propeller_force,
                    self.params.max_propeller_force,
                ),
                context.get_numeric_parameter(self._physical_index).value(),
                self.params,
                disturbance.Eval(context) if disturbance.HasValue(context) else _ZERO3,
            )

    return Impl


QuadrotorPlant = QuadrotorPlant_[None]
