"""The measured twist of the level camera, from the vehicle's state."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from model.frames import level_camera_twist_from_state

__all__ = ["LevelCameraTwist"]


class LevelCameraTwist(LeafSystem):
    """The twist of the level camera V of a quadrotor, from its state.

    .. pydrake_system::

        name: LevelCameraTwist
        input_ports:
        - state
        output_ports:
        - camera_twist

    ``state`` (12) is the quadrotor's (``QuadrotorPlant`` layout);
    ``camera_twist`` (6) is ``[vx, vy, vz, wx, wy, wz]`` of V in V
    [m/s, rad/s] (``model.frames.level_camera_twist_from_state``). It is the
    paper's camera-velocity estimate ``nu_hat`` of eq. (velocity_errors_ekf)
    for the target-motion estimate: the motion the camera actually made,
    which lags the NMPC's command through the autopilot and the airframe.
    """

    def __init__(self):
        super().__init__()
        self._state = self.DeclareVectorInputPort("state", 12)
        self._camera_twist = self.DeclareVectorOutputPort(
            "camera_twist", 6, self._CalcCameraTwist
        )

    def get_state_input_port(self):
        return self._state

    def get_camera_twist_output_port(self):
        return self._camera_twist

    def _CalcCameraTwist(self, context, output):
        x = self._state.Eval(context)
        output.SetFromVector(
            np.asarray(level_camera_twist_from_state(x[5], x[6:9], x[11]), float)
        )
