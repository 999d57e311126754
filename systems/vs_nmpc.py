"""The paper's visual-servoing NMPC as a Drake system.

A thin adapter over :class:`control.mpc.VisualServoMpc` (the OCP of eq.
(initial_ocp) with barrier costs, its solvers and its fallback policy):
once a control period it reads the extractor's features, solves, and holds
the first twist of the plan (:class:`systems.held_twist.HeldTwistController`).
With a believed ``MpcConfig.measurement_latency`` it first rolls the
measured polygon forward to the present (:mod:`control.latency`) over the
twists of the last control periods, which it keeps as discrete state.
"""

import math

import numpy as np

from control.config import MpcConfig
from control.latency import compensate_latency, history_length
from control.mpc import VisualServoMpc
from control.policy import TargetSearch
from model.clipped_region import VertexKind, vertex_motion_map
from model.fast_motion_map import fast_vertex_motion_map
from model.polygon import polygon_state
from model.status import FeatureStatus
from systems.held_twist import HeldMpcController

__all__ = ["VisualServoMpcSystem"]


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

    With ``config.measurement_latency`` ``d > 0`` the vertices (and
    depth, and x~) are taken as of ``d`` seconds ago: before each solve
    they are rolled forward to the present by
    :func:`control.latency.compensate_latency`, over the camera's twists of
    the last ``ceil(d / dt)`` control periods. Those are the system's
    third discrete state group (the count recorded, then the twists,
    oldest first), recorded at every update from the measured twist input when it
    is connected and finite, else as the twist just applied plus the
    feed-forward input; an initialization event empties it, and periods before
    the first record count as the oldest twist recorded (the current one
    while none is). A compensation that fails (a degenerate polygon, a
    non-finite value) leaves the measurement as it is. With ``d = 0`` the
    system has no such state and solves on the measurement.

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
        config = self._mpc.config
        self._latency = float(config.measurement_latency)
        self._history_length = history_length(self._latency, config.dt)
        self._history = None
        if self._history_length:
            self._history = self.DeclareDiscreteState(1 + 6 * self._history_length)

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
            # VertexKind's codes are 0 .. len(VertexKind) - 1.
            and 0 <= codes.min()
            and codes.max() < len(VertexKind)
            and np.isfinite(tangents).all()
        ):
            return fast_vertex_motion_map(codes, tangents)
        return vertex_motion_map(kinds, tangents)  # raises for what is not kinds

    def _CameraTwist(self, context, held):
        """The twist the camera makes: the measured one when connected and
        finite, else the command in ``held`` (the held-twist state) plus the
        feed-forward when connected and finite."""
        if self._measured_twist.HasValue(context):
            measured = self._measured_twist.Eval(context)
            if np.all(np.isfinite(measured)):
                return measured
        twist = np.array(held[:6])
        if self._feed_forward.HasValue(context):
            feed_forward = self._feed_forward.Eval(context)
            if np.all(np.isfinite(feed_forward)):
                twist = twist + feed_forward
        return twist

    def _TwistHistory(self, context, now):
        """The ``(m, 6)`` twists of the last ``m`` control periods, oldest
        first, the periods not yet recorded filled in (see the class)."""
        m = self._history_length
        values = context.get_discrete_state(self._history).value()
        count = int(values[0])
        twists = values[1:].reshape(m, 6).copy()
        if count < m:
            twists[: m - count] = twists[m - count] if count else now
        return twists

    def _Compensated(self, context, vertices, depth, x_tilde, ds_dt, motion_map, now):
        """``(vertices, depth, x_tilde)`` rolled forward over the believed
        latency, or as given when that fails or is not finite."""
        try:
            s, Z = compensate_latency(
                vertices,
                depth,
                self._TwistHistory(context, now),
                self._latency,
                self.update_period,
                ds_dt,
                motion_map,
            )
            if not (np.all(np.isfinite(s)) and math.isfinite(Z) and Z > 0):
                return vertices, depth, x_tilde
            x = polygon_state(s)
        except ValueError:  # a degenerate polygon or a depth out of range
            return vertices, depth, x_tilde
        if not np.all(np.isfinite(x)):
            return vertices, depth, x_tilde
        return s, Z, x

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
        if usable and self._history is not None:
            held = context.get_discrete_state(self._held).value()
            now = self._CameraTwist(context, held)
            vertices, depth, x_tilde = self._Compensated(
                context, vertices, depth, x_tilde, ds_dt, motion_map, now
            )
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

    def _Initialize(self, context, discrete_state):
        super()._Initialize(context, discrete_state)
        if self._history is not None:
            discrete_state.set_value(
                self._history, np.zeros(1 + 6 * self._history_length)
            )

    def _Update(self, context, discrete_state):
        super()._Update(context, discrete_state)
        if self._history is None:
            return
        # The twist the camera makes over the period starting now.
        sample = self._CameraTwist(context, discrete_state.get_value(self._held))
        m = self._history_length
        values = context.get_discrete_state(self._history).value()
        twists = np.vstack([values[1:].reshape(m, 6)[1:], sample])
        count = min(int(values[0]) + 1, m)
        discrete_state.set_value(self._history, [float(count), *twists.reshape(-1)])

    def _Degenerate(self, context) -> bool:
        return (
            self._status.HasValue(context)
            and float(self._status.Eval(context)[0]) == FeatureStatus.DEGENERATE
        )
