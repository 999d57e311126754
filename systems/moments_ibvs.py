"""The classical moment IBVS as a Drake system.

A thin adapter over :class:`control.moments_ibvs.MomentsIbvs` (the
exponential-decrease law on the image moments of Tahri and Chaumette): once
a control period it reads the extractor's vertices and holds the law's
twist (:class:`systems.held_twist.HeldTwistController`).
"""

import time

import numpy as np

from control.config import STATS_FIELDS, Fallback
from control.moments_ibvs import MomentsIbvs
from control.policy import TargetSearch
from model.barriers import (
    StateBarrierParams,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
)
from model.moments import moment_features
from model.polygon import polygon_state
from systems.held_twist import HeldTwistController

__all__ = ["MomentsIbvsSystem"]


class MomentsIbvsSystem(HeldTwistController):
    """The classical moment IBVS as a Drake system, in the NMPC's place.

    .. pydrake_system::

        name: MomentsIbvsSystem
        input_ports:
        - vertices
        - status (optional)
        output_ports:
        - camera_twist
        - heading_command
        - stats

    Ports as :class:`systems.vs_nmpc.VisualServoMpcSystem`'s of the same
    names; ``stats`` has its layout (``STATS_FIELDS``): ``success`` 1,
    ``iterations`` 0, ``solve_time`` the law's wall time, ``cost`` the
    squared feature error, L1 and L2 of the polygon state (for the
    figures), ``fallback`` HOVER when the target is lost.

    Args:
        controller: the :class:`MomentsIbvs` law.
        num_vertices: N.
        barrier: the constraints whose values the stats report.
        update_period: the control period [s].
        search: the search for a target out of view
            (:class:`systems.held_twist.HeldTwistController`); None hovers.
    """

    def __init__(
        self,
        controller: MomentsIbvs,
        num_vertices: int,
        barrier: StateBarrierParams,
        update_period: float = 0.05,
        search: TargetSearch | None = None,
    ):
        super().__init__(update_period, search)
        self._controller = controller
        self._barrier = barrier
        self._N = int(num_vertices)
        self._vertices = self.DeclareVectorInputPort("vertices", 2 * self._N)
        self._status = self.DeclareVectorInputPort("status", 1)
        self.DeclareHeldOutputs(self._vertices, self._status)

    def _ComputeTwist(self, context):
        start = time.perf_counter()
        vertices = self._vertices.Eval(context).reshape(self._N, 2)
        stats = dict.fromkeys(STATS_FIELDS, 0.0)
        nu = np.zeros(6)
        if self.StatusHasFeatures(self._status, context) and np.all(
            np.isfinite(vertices)
        ):
            try:
                nu = self._controller.twist(vertices)
                e = moment_features(
                    vertices,
                    self._controller.desired_depth,
                    self._controller.desired_area,
                )
                stats["success"] = 1.0
                stats["cost"] = float(np.sum((e - self._controller.desired) ** 2))
            except ValueError:  # a degenerate polygon
                nu = np.zeros(6)
            try:
                x = polygon_state(vertices)
                stats["L1"] = float(
                    constraint_L1_and_gradient(x[:2], self._barrier)[0][0]
                )
                stats["L2"] = float(
                    constraint_L2_and_gradient(x[2], self._barrier)[0][0]
                )
            except ValueError:  # the paper's state is undefined; L1, L2 = 0
                pass
        if not stats["success"]:
            stats["fallback"] = float(Fallback.HOVER)
        stats["solve_time"] = time.perf_counter() - start
        return nu, np.array([stats[k] for k in STATS_FIELDS])
