"""The image-moment NMPC as a Drake system.

A thin adapter over :class:`control.moments_nmpc.MomentsNmpc` (the NMPC of
Burlacu et al. on the moment features of Tahri and Chaumette): once a
control period it reads the extractor's vertices, solves, and holds the
first twist of the plan (:class:`systems.held_twist.HeldTwistController`).
"""

import numpy as np

from control.config import MpcConfig
from control.moments_nmpc import MomentGoal, MomentsNmpc
from control.policy import TargetSearch
from systems.held_twist import HeldMpcController

__all__ = ["MomentsNmpcSystem"]


class MomentsNmpcSystem(HeldMpcController):
    """The image-moment NMPC as a Drake system, in the VS-NMPC's place.

    .. pydrake_system::

        name: MomentsNmpcSystem
        input_ports:
        - vertices
        - depth
        - status (optional)
        output_ports:
        - camera_twist
        - heading_command
        - stats

    Ports:
        vertices: ``2N`` normalized vertices ``[x1, y1, x2, ...]`` of the
            region in the (level) camera frame.
        depth: ``1`` the altimeter's depth Z [m]. The prediction is the
            desired view's and does not use it; a non-positive or
            non-finite depth (a failed altimeter) gives the hover twist,
            as the VS-NMPC's does.
        status: ``1`` a :class:`model.status.FeatureStatus` code; if
            unconnected, VALID. LOST or DEGENERATE (or any unknown code, or
            non-finite vertices) give the hover twist.
        camera_twist, heading_command, stats: see
            :class:`systems.held_twist.HeldTwistController`; ``stats`` has
            the VS-NMPC's layout, with L1 and L2 of the region's centroid
            and area.

    The warm start lives in the :class:`MomentsNmpc` the system holds; an
    initialization event resets it, so one system serves one simulation at
    a time.

    Args:
        config: an :class:`control.config.MpcConfig` (``dof = 4``); its
            ``dt`` is the control period.
        num_vertices, search: see
            :class:`systems.held_twist.HeldMpcController`.
        goal: the desired moment features (``MomentGoal.FromView`` of the
            desired view).
        field_of_view: the L1 barrier's, as
            :class:`systems.vs_nmpc.VisualServoMpcSystem`'s.
    """

    def __init__(
        self,
        config: MpcConfig,
        num_vertices: int,
        goal: MomentGoal,
        field_of_view=None,
        search: TargetSearch | None = None,
    ):
        super().__init__(MomentsNmpc(config, goal, field_of_view), num_vertices, search)
        self._vertices = self.DeclareVectorInputPort("vertices", 2 * self._num_vertices)
        self._depth = self.DeclareVectorInputPort("depth", 1)
        self._status = self.DeclareVectorInputPort("status", 1)
        self.DeclareHeldOutputs(self._vertices, self._status)

    def _ComputeTwist(self, context):
        vertices = self._vertices.Eval(context).reshape(self._num_vertices, 2)
        depth = float(self._depth.Eval(context)[0])
        usable = (
            self.StatusHasFeatures(self._status, context)
            and np.isfinite(depth)
            and depth > 0
            and np.all(np.isfinite(vertices))
        )
        if usable:
            nu, stats = self._mpc.solve(vertices, depth)
        else:
            nu, stats = self._mpc.lost_target()
        return nu, stats.to_vector()
