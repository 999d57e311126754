"""The base of the image-space controller systems: a twist held between
periodic updates, with its heading command and statistics.

Every controller in the loop (the paper's NMPC, the image-moment
baselines) computes, once a control period, a camera twist in the (level)
camera frame and a :data:`control.config.STATS_FIELDS` vector. Both are
discrete state, so the outputs hold between updates and depend only on
that state.
"""

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from control.config import STATS_FIELDS, Fallback
from control.policy import TargetSearch
from model.frames import level_twist_to_heading_command
from model.status import FeatureStatus

__all__ = ["HeldTwistController", "CheckNumVertices"]

# Not exported (the API guide lists what a module exports, and this base
# has no ports of its own): HeldMpcController, the predictive controllers'
# base.


def CheckNumVertices(num_vertices) -> int:
    """``num_vertices`` as an int, or ``ValueError`` unless it is an integer
    >= 3 (the polygon of the NMPC systems)."""
    if isinstance(num_vertices, bool) or not (
        int(num_vertices) == num_vertices and num_vertices >= 3
    ):
        raise ValueError(f"num_vertices must be an integer >= 3, got {num_vertices!r}")
    return int(num_vertices)


class HeldTwistController(LeafSystem):
    """A periodic controller whose twist and stats are held.

    .. pydrake_system::

        name: HeldTwistController
        output_ports:
        - camera_twist
        - heading_command
        - stats

    ``camera_twist`` (6) ``[vx, vy, vz, wx, wy, wz]`` in the (level) camera
    frame [m/s, rad/s]; ``heading_command`` (4) ``[vx_H, vy_H, vz_H,
    yaw_rate]`` for the velocity controller
    (``model.frames.level_twist_to_heading_command``); ``stats`` the vector
    of :data:`control.config.STATS_FIELDS`. Before the first update the
    twist is zero and the stats say HOVER.

    A subclass declares its inputs, then calls :meth:`DeclareHeldOutputs`
    with its ``vertices`` and ``status`` inputs, and implements
    :meth:`_ComputeTwist`.

    With no target in view (status without features, not DEGENERATE), a
    controller given a ``search`` applies its search twist instead of
    hovering, towards the image centroid of the last frame with features
    (kept in the discrete state ``last_seen``), and reports ``fallback``
    SEARCH.

    Args:
        update_period: the control period [s], positive.
        search: the search for a target out of view; None hovers.
    """

    def __init__(self, update_period: float, search: TargetSearch | None = None):
        super().__init__()
        self._search = search
        if not (
            isinstance(update_period, int | float)
            and math.isfinite(update_period)
            and update_period > 0
        ):
            raise ValueError(f"update_period must be positive, got {update_period!r}")
        self.update_period = float(update_period)

    def DeclareHeldOutputs(self, vertices_port, status_port):
        """Declares the held state, the periodic update and the outputs;
        the search reads the given ``vertices`` and ``status`` inputs."""
        self._target_vertices, self._target_status = vertices_port, status_port
        # [x, y, seen]: the image centroid of the last frame with features.
        self._last_seen = self.DeclareDiscreteState(3)
        held = np.zeros(6 + len(STATS_FIELDS))
        held[6 + STATS_FIELDS.index("fallback")] = float(Fallback.HOVER)
        self._held = self.DeclareDiscreteState(BasicVector(held))
        self.DeclarePeriodicDiscreteUpdateEvent(self.update_period, 0.0, self._Update)
        self.DeclareInitializationDiscreteUpdateEvent(self._Initialize)
        ticket = {self.discrete_state_ticket(self._held)}
        self._twist_port = self.DeclareVectorOutputPort(
            "camera_twist", 6, self._CalcTwist, prerequisites_of_calc=ticket
        )
        self._heading_port = self.DeclareVectorOutputPort(
            "heading_command", 4, self._CalcHeading, prerequisites_of_calc=ticket
        )
        self._stats_port = self.DeclareVectorOutputPort(
            "stats", len(STATS_FIELDS), self._CalcStats, prerequisites_of_calc=ticket
        )

    def get_vertices_input_port(self):
        return self._target_vertices

    def get_status_input_port(self):
        return self._target_status

    def get_camera_twist_output_port(self):
        return self._twist_port

    def get_heading_command_output_port(self):
        return self._heading_port

    def get_stats_output_port(self):
        return self._stats_port

    @staticmethod
    def StatusHasFeatures(port, context) -> bool:
        """True when an optional ``status`` input is unconnected or holds a
        :class:`model.status.FeatureStatus` with features."""
        if not port.HasValue(context):
            return True
        value = float(port.Eval(context)[0])
        if not math.isfinite(value) or value != int(value):
            return False
        try:
            return FeatureStatus(int(value)).has_features
        except ValueError:
            return False

    def _ComputeTwist(self, context):
        """Returns ``(nu (6,), stats (len(STATS_FIELDS),))``, finite."""
        raise NotImplementedError

    def _ResetController(self):
        """Called at initialization; forgets what the controller remembers."""

    def _Initialize(self, context, discrete_state):
        self._ResetController()
        for group in (self._held, self._last_seen):
            discrete_state.set_value(group, context.get_discrete_state(group).value())

    def _Update(self, context, discrete_state):
        nu, stats = self._ComputeTwist(context)
        last_seen = context.get_discrete_state(self._last_seen).value()
        vertices = self._target_vertices.Eval(context)
        status = self._target_status
        if self.StatusHasFeatures(status, context) and np.all(np.isfinite(vertices)):
            centroid = vertices.reshape(-1, 2).mean(axis=0)
            discrete_state.set_value(self._last_seen, [*centroid, 1.0])
        elif self._search is not None and not (
            status.HasValue(context)
            and float(status.Eval(context)[0]) == FeatureStatus.DEGENERATE
        ):
            seen = last_seen[:2] if last_seen[2] else None
            search = self._search.twist(seen)
            if search is not None:
                nu = search
                stats = np.array(stats, dtype=float)
                stats[STATS_FIELDS.index("fallback")] = float(Fallback.SEARCH)
        held = np.concatenate([nu, stats])
        if not np.all(np.isfinite(held)):
            held = np.zeros_like(held)
            held[6 + STATS_FIELDS.index("fallback")] = float(Fallback.HOVER)
        discrete_state.set_value(self._held, held)

    def _CalcTwist(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._held).value()[:6])

    def _CalcHeading(self, context, output):
        nu = context.get_discrete_state(self._held).value()[:6]
        output.SetFromVector(level_twist_to_heading_command(nu))

    def _CalcStats(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._held).value()[6:])


class HeldMpcController(HeldTwistController):
    """A :class:`HeldTwistController` that runs a pure predictive controller
    (``control.mpc.VisualServoMpc``, ``control.moments_nmpc.MomentsNmpc``).

    The controller's ``config.dt`` is the control period; an
    initialization event calls its ``reset()`` (its warm start lives in
    it, not in the Context, so one system serves one simulation at a
    time). A subclass declares its inputs, among them ``vertices`` (``2N``),
    ``depth`` and ``status``, then calls :meth:`DeclareHeldOutputs`.

    Args:
        mpc: the pure controller.
        num_vertices: N, the fixed vertex count of the extractor
            (:func:`CheckNumVertices`).
        search: the search for a target out of view; None hovers.
    """

    def __init__(self, mpc, num_vertices: int, search: TargetSearch | None = None):
        super().__init__(mpc.config.dt, search)
        self._mpc = mpc
        self._num_vertices = CheckNumVertices(num_vertices)

    @property
    def mpc(self):
        """The pure controller the system runs."""
        return self._mpc

    def get_depth_input_port(self):
        return self.GetInputPort("depth")

    def _ResetController(self):
        self._mpc.reset()
