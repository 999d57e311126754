"""The paper's visual-servoing NMPC as a Drake system.

A thin adapter over :class:`control.mpc.VisualServoMpc` (the OCP of eq.
(initial_ocp) with barrier costs, its solvers and its fallback policy):
once a control period it reads the extractor's features, solves, and holds
the first twist of the plan (:class:`systems.held_twist.HeldTwistController`).
"""

import numpy as np

from control.config import MpcConfig
from control.mpc import VisualServoMpc
from control.policy import TargetSearch
from model.clipped_region import VertexKind, vertex_motion_map
from model.fast_polygon import fast_vertex_motion_map
from model.status import FeatureStatus
from systems.held_twist import HeldMpcController

__all__ = ["VisualServoMpcSystem"]

_KIND_CODES = [int(kind) for kind in VertexKind]


class VisualServoMpcSystem(HeldMpcController):
    """The NMPC as a Drake system: a periodic solve, output held between.

    .. pydrake_system::

        name: VisualServoMpcSystem
        input_ports:
        - vertices
        - state (optional)
        - depth
        - status (optional)
        - x_desired
        - target_motion (optional)
        - vertex_kinds (optional)
        - vertex_tangents (optional)
        - measured_twist (optional)
        - feed_forward (optional)
        output_ports:
        - camera_twist
        - heading_command
        - stats

    Ports:
        vertices: ``2N`` normalized vertices ``[x1, y1, x2, ...]`` in the
            (level) camera frame.
        state: ``4`` measured x~; if unconnected, computed from vertices.
        depth: ``1`` common depth Z [m].
        status: ``1`` a :class:`model.status.FeatureStatus` code; if
            unconnected, VALID. DEGENERATE holds the shifted previous plan
            while fallbacks are allowed, then hovers; LOST (or any unknown
            code, or non-finite data) gives the hover twist.
        x_desired: ``4`` desired x~.
        target_motion: ``2N`` ds_dt [1/s]; if unconnected, zero.
        vertex_kinds, vertex_tangents: ``N`` ``VertexKind`` codes and ``2N``
            unit tangents of a window-cut polygon; if unconnected (or all
            MATERIAL), every vertex is a material point (the paper's g).
        measured_twist: ``6`` the twist the (level) camera makes now [m/s,
            rad/s], where the actuation lag starts; if unconnected, the
            twist applied last.
        feed_forward: ``6`` a twist added to the output downstream (the
            coastline's forward flight, in the camera frame) [m/s, rad/s],
            which the prediction includes; if unconnected, none.
        camera_twist, heading_command, stats: see
            :class:`systems.held_twist.HeldTwistController`.

    The warm start lives in the :class:`VisualServoMpc` the system holds,
    not in the Context; an initialization event resets it, so one system
    serves one simulation at a time.

    Args:
        config: an :class:`control.config.MpcConfig`; its ``dt`` is the
            control period.
        num_vertices, search: see
            :class:`systems.held_twist.HeldMpcController`.
        field_of_view: ``[x_min, x_max, y_min, y_max]`` of the L1 barrier
            [normalized], from the camera's intrinsics; None for the full
            image of the authors' camera.
    """

    def __init__(
        self,
        config: MpcConfig,
        num_vertices: int,
        field_of_view=None,
        search: TargetSearch | None = None,
    ):
        super().__init__(VisualServoMpc(config, field_of_view), num_vertices, search)
        N2 = 2 * self._num_vertices
        self._vertices = self.DeclareVectorInputPort("vertices", N2)
        self._state = self.DeclareVectorInputPort("state", 4)
        self._depth = self.DeclareVectorInputPort("depth", 1)
        self._status = self.DeclareVectorInputPort("status", 1)
        self._x_desired = self.DeclareVectorInputPort("x_desired", 4)
        self._target_motion = self.DeclareVectorInputPort("target_motion", N2)
        self._vertex_kinds = self.DeclareVectorInputPort("vertex_kinds", N2 // 2)
        self._vertex_tangents = self.DeclareVectorInputPort("vertex_tangents", N2)
        self._measured_twist = self.DeclareVectorInputPort("measured_twist", 6)
        self._feed_forward = self.DeclareVectorInputPort("feed_forward", 6)
        self.DeclareHeldOutputs(self._vertices, self._status)

    def get_state_input_port(self):
        return self._state

    def get_x_desired_input_port(self):
        return self._x_desired

    def get_target_motion_input_port(self):
        return self._target_motion

    def get_vertex_kinds_input_port(self):
        return self._vertex_kinds

    def get_vertex_tangents_input_port(self):
        return self._vertex_tangents

    def get_measured_twist_input_port(self):
        return self._measured_twist

    def get_feed_forward_input_port(self):
        return self._feed_forward

    def _MotionMap(self, context):
        """The vertex motion map of the inputs, or None (material points);
        ValueError for codes that are not kinds."""
        if not self._vertex_kinds.HasValue(context):
            return None
        kinds = self._vertex_kinds.Eval(context)
        if not np.any(kinds != VertexKind.MATERIAL):
            return None
        tangents = (
            self._vertex_tangents.Eval(context)
            if self._vertex_tangents.HasValue(context)
            else np.zeros(kinds.size * 2)
        ).reshape(-1, 2)
        codes = kinds.astype(int)
        if (
            np.array_equal(codes, kinds)
            and np.isin(codes, _KIND_CODES).all()
            and np.isfinite(tangents).all()
        ):
            return fast_vertex_motion_map(codes, tangents)
        return vertex_motion_map(kinds, tangents)  # raises for what is not kinds

    def _ComputeTwist(self, context):
        N = self._num_vertices
        vertices = self._vertices.Eval(context).reshape(N, 2)
        depth = float(self._depth.Eval(context)[0])
        x_desired = self._x_desired.Eval(context)
        x_tilde = self._state.Eval(context) if self._state.HasValue(context) else None
        ds_dt = (
            self._target_motion.Eval(context).reshape(N, 2)
            if self._target_motion.HasValue(context)
            else None
        )
        measured, feed_forward = (
            port.Eval(context) if port.HasValue(context) else None
            for port in (self._measured_twist, self._feed_forward)
        )
        data = [vertices, x_desired, [depth]]
        data += [a for a in (x_tilde, ds_dt, measured, feed_forward) if a is not None]
        usable = (
            self.StatusHasFeatures(self._status, context)
            and depth > 0
            and all(np.all(np.isfinite(a)) for a in data)
        )
        motion_map = None
        if usable:
            try:
                motion_map = self._MotionMap(context)
            except ValueError:  # not kinds: no usable features
                usable = False
        if usable:
            nu, stats = self._mpc.solve(
                vertices,
                depth,
                x_desired,
                ds_dt,
                x_tilde=x_tilde,
                motion_map=motion_map,
                measured_twist=measured,
                feed_forward=feed_forward,
            )
        elif self._Degenerate(context):
            nu, stats = self._mpc.hold()
        else:
            nu, stats = self._mpc.lost_target()
        return nu, stats.to_vector()

    def _Degenerate(self, context) -> bool:
        return (
            self._status.HasValue(context)
            and float(self._status.Eval(context)[0]) == FeatureStatus.DEGENERATE
        )
