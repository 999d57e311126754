"""The state and ``X_WB`` output ports shared by the plant and free camera.

Both systems have a continuous state that starts with the body pose
``[x, y, z, roll, pitch, yaw]`` and output the state and the pose
``X_WB`` (``RigidTransform_[T]``) computed from it.
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform_, RollPitchYaw_


def declare_state_and_pose_outputs(system, T, num_states: int):
    """Declare ``num_states`` continuous states, the ``state`` output port
    and the ``X_WB`` output port on ``system``; return both ports."""
    state_index = system.DeclareContinuousState(num_states)
    state_port = system.DeclareStateOutputPort("state", state_index)

    def calc_pose(context, output):
        state = context.get_continuous_state_vector().CopyToVector()
        output.set_value(RigidTransform_[T](RollPitchYaw_[T](state[3:6]), state[0:3]))

    pose_port = system.DeclareAbstractOutputPort(
        "X_WB",
        lambda: AbstractValue.Make(RigidTransform_[T]()),
        calc_pose,
        prerequisites_of_calc={system.xc_ticket()},
    )
    return state_port, pose_port
