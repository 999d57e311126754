"""A kinematic, free-flying 6-DoF camera (the paper's first study).

The camera C is mounted by ``R_BC`` (model/frames.py) at the origin of a
virtual body B, so this system is interchangeable with the quadrotor plant:
its state is the body pose ``[x, y, z, roll, pitch, yaw]`` (Drake's
``RollPitchYaw``) and it outputs ``X_WB``. It integrates a commanded camera
twist ``nu = [v, w]`` expressed in C::

    p_WB_dot = R_WC v_C                (R_WC = R_WB R_BC)
    rpy_dot  = N(rpy) R_WC w_C         (angular velocity in W to RPY rates)

with ``R_WB`` and ``N`` from Drake's ``RollPitchYaw_[T]``
(``ToRotationMatrix``, ``CalcRpyDtFromAngularVelocityInParent``).

With ``hold_roll_pitch`` the camera moves as the paper's first study has
it (roll and pitch held, mimicking an underactuated multirotor): roll and
pitch keep their initial values (zero by default), the twist's ``wx`` and
``wy`` are ignored and the yaw rate is the body z rate, ``-wz``.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.containers import namedview
from pydrake.math import RollPitchYaw_
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from model.frames import R_BC, scalar_type
from systems._body_pose import declare_state_and_pose_outputs

__all__ = [
    "FreeFlyingCameraState",
    "free_camera_time_derivatives",
    "FreeFlyingCamera_",
    "FreeFlyingCamera",
]

FreeFlyingCameraState = namedview(
    "FreeFlyingCameraState", ["x", "y", "z", "roll", "pitch", "yaw"]
)


def free_camera_time_derivatives(state, nu_C, hold_roll_pitch: bool = False):
    """The state derivative for a camera twist ``nu_C`` (scalar-generic).

    Args:
        state: ``(6,)`` body pose ``[x, y, z, roll, pitch, yaw]`` [m, rad].
        nu_C: ``(6,)`` camera twist ``[vx, vy, vz, wx, wy, wz]`` in C
            [m/s, rad/s].
        hold_roll_pitch: hold roll and pitch (see the module docstring).

    Returns:
        ``(6,)`` ``[p_WB_dot (in W), roll_dot, pitch_dot, yaw_dot]``.

    Raises:
        RuntimeError: from Drake, for a float or ``AutoDiffXd`` pitch within
            about 0.46 deg of gimbal lock (``cos(pitch) = 0``), unless
            ``hold_roll_pitch``.
    """
    rpy = RollPitchYaw_[scalar_type(state, nu_C)](state[3:6])
    R_WC = rpy.ToRotationMatrix().matrix() @ R_BC
    p_dot = R_WC @ np.asarray(nu_C[:3])
    if hold_roll_pitch:
        w_B = R_BC @ np.asarray(nu_C[3:6])
        zero = 0.0 * w_B[2]
        rpy_dot = np.array([zero, zero, w_B[2]])
    else:
        rpy_dot = rpy.CalcRpyDtFromAngularVelocityInParent(R_WC @ np.asarray(nu_C[3:6]))
    return np.concatenate([p_dot, rpy_dot])


@TemplateSystem.define("FreeFlyingCamera_")
def FreeFlyingCamera_(T):
    class Impl(LeafSystem_[T]):
        """A kinematic camera integrating a twist commanded in C.

        .. pydrake_system::

            name: FreeFlyingCamera
            input_ports:
            - camera_twist
            output_ports:
            - state
            - X_WB

        ``camera_twist`` (6) is ``[vx, vy, vz, wx, wy, wz]`` in C [m/s,
        rad/s]. ``state`` (6) is the :data:`FreeFlyingCameraState` of the
        virtual body B ``[x, y, z, roll, pitch, yaw]`` [m, rad], zero by
        default; ``X_WB`` (``RigidTransform_[T]``) its pose, the camera
        being at B's origin with ``R_BC``.

        Args:
            hold_roll_pitch: hold roll and pitch at their initial values and
                ignore the twist's ``wx`` and ``wy`` (the paper's first
                study).
        """

        def _construct(self, hold_roll_pitch: bool = False, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self.hold_roll_pitch = bool(hold_roll_pitch)
            self._camera_twist = self.DeclareVectorInputPort("camera_twist", 6)
            self._state, self._X_WB = declare_state_and_pose_outputs(self, T, 6)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.hold_roll_pitch, converter=converter)

        def get_camera_twist_input_port(self):
            return self._camera_twist

        def get_state_output_port(self):
            return self._state

        def get_pose_output_port(self):
            return self._X_WB

        def DoCalcTimeDerivatives(self, context, derivatives):
            state = context.get_continuous_state_vector().CopyToVector()
            nu_C = self._camera_twist.Eval(context)
            derivatives.get_mutable_vector().SetFromVector(
                free_camera_time_derivatives(state, nu_C, self.hold_roll_pitch)
            )

    return Impl


FreeFlyingCamera = FreeFlyingCamera_[None]
