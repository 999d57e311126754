"""The classical alternative: image-based visual servoing on image moments.

The paper compares its NMPC against image-moment schemes (its refs.
burlacu2014predictive and chaumette2004image). This is the classical law
those build on: the features ``s = [x_n, y_n, a_n, alpha]`` of Tahri and
Chaumette (2005) (``model.moments``), whose interaction matrix for a
downward camera over a plane parallel to the image is ``-I`` in ``(vx, vy,
vz, wz)``, so the exponential-decrease law ``nu = -lambda L^+ (s - s*)`` is

    vx = lambda (x_n - x_n*),  vy = lambda (y_n - y_n*),
    vz = lambda (a_n - a_n*),  wz = lambda_w (alpha - alpha*),

saturated at the twist limits. It has no model of the target's motion and
no constraint handling: a proportional law on the error, which leaves a
steady error on a moving target (the paper's finding for the image-moment
scheme).
"""

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from control.config import STATS_FIELDS, Fallback
from model._validation import check_depth
from model.barriers import (
    StateBarrierParams,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
)
from model.frames import level_twist_to_heading_command
from model.moments import moment_features, polygon_moments
from model.polygon import polygon_state
from model.status import FeatureStatus

__all__ = ["MomentsIbvsConfig", "MomentsIbvs", "MomentsIbvsSystem"]


@dataclasses.dataclass
class MomentsIbvsConfig:
    """Gains and limits of :class:`MomentsIbvs`."""

    gain: float = 0.5  # lambda of x_n, y_n, a_n [1/s]
    yaw_gain: float = 0.5  # lambda_w of alpha [1/s]
    # Twist limits [vx, vy, vz, wx, wy, wz] [m/s, rad/s]; the twist is
    # scaled down as a whole to respect them (its direction is kept).
    nu_max: list[float] = dataclasses.field(
        default_factory=lambda: [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]
    )

    def __post_init__(self):
        for name in ("gain", "yaw_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"MomentsIbvsConfig.{name} must be positive, got {value!r}"
                )
        nu_max = np.asarray(self.nu_max, dtype=float)
        if nu_max.shape != (6,) or not np.all(np.isfinite(nu_max) & (nu_max > 0)):
            raise ValueError(
                f"MomentsIbvsConfig.nu_max must be 6 positive limits, got "
                f"{self.nu_max!r}"
            )


class MomentsIbvs:
    """The classical moment-based IBVS law (pure; no Drake system).

    Args:
        config: gains and limits.
        desired_features: ``[x_n*, y_n*, a_n*, alpha*]``; see
            :meth:`DesiredFeatures`.
        desired_depth: ``Z*`` [m]; with ``desired_area`` it defines
            ``a_n`` (``model.moments.moment_features``).
        desired_area: ``a*`` [normalized^2].
    """

    def __init__(
        self, config: MomentsIbvsConfig, desired_features, desired_depth, desired_area
    ):
        self.config = dataclasses.replace(config)
        self.desired = np.asarray(desired_features, dtype=float)
        if self.desired.shape != (4,) or not np.all(np.isfinite(self.desired)):
            raise ValueError(
                f"desired_features must be 4 finite values, got {desired_features!r}"
            )
        check_depth(float(desired_depth), "desired_depth")
        if not (math.isfinite(desired_area) and desired_area > 0):
            raise ValueError(f"desired_area must be positive, got {desired_area!r}")
        self.desired_depth = float(desired_depth)
        self.desired_area = float(desired_area)

    @staticmethod
    def DesiredFeatures(desired_vertices, desired_depth):
        """``(features, area)`` of the desired view's polygon."""
        area = abs(polygon_moments(desired_vertices)[0])
        return moment_features(desired_vertices, desired_depth, area), area

    def twist(self, vertices) -> np.ndarray:
        """The ``(6,)`` twist in the (level) camera frame for the vertices.

        Raises ``ValueError`` for a degenerate polygon.
        """
        s = moment_features(vertices, self.desired_depth, self.desired_area)
        e = s - self.desired
        # alpha is defined modulo pi.
        e[3] = (e[3] + math.pi / 2) % math.pi - math.pi / 2
        nu = np.zeros(6)
        nu[[0, 1, 2]] = self.config.gain * e[:3]
        nu[5] = self.config.yaw_gain * e[3]
        limit = np.asarray(self.config.nu_max, dtype=float)
        peak = float(np.max(np.abs(nu) / limit))
        # 1 - 1e-9: strictly inside the limits, as the NMPC's twists are.
        return nu * ((1.0 - 1e-9) / peak) if peak >= 1.0 - 1e-9 else nu


class MomentsIbvsSystem(LeafSystem):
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
        update_period: [s].
    """

    def __init__(
        self,
        controller: MomentsIbvs,
        num_vertices: int,
        barrier: StateBarrierParams,
        update_period: float = 0.05,
    ):
        super().__init__()
        if not (math.isfinite(update_period) and update_period > 0):
            raise ValueError(f"update_period must be positive, got {update_period!r}")
        self._controller = controller
        self._barrier = barrier
        self._N = int(num_vertices)
        self._vertices = self.DeclareVectorInputPort("vertices", 2 * self._N)
        self._status = self.DeclareVectorInputPort("status", 1)
        held = np.zeros(6 + len(STATS_FIELDS))
        held[6 + STATS_FIELDS.index("fallback")] = float(Fallback.HOVER)
        self._held = self.DeclareDiscreteState(BasicVector(held))
        self.DeclarePeriodicDiscreteUpdateEvent(update_period, 0.0, self._Update)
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
        return self._vertices

    def get_status_input_port(self):
        return self._status

    def get_camera_twist_output_port(self):
        return self._twist_port

    def get_heading_command_output_port(self):
        return self._heading_port

    def get_stats_output_port(self):
        return self._stats_port

    def _Update(self, context, discrete_state):
        start = time.perf_counter()
        status = (
            int(self._status.Eval(context)[0])
            if self._status.HasValue(context)
            else int(FeatureStatus.VALID)
        )
        vertices = self._vertices.Eval(context).reshape(self._N, 2)
        stats = dict.fromkeys(STATS_FIELDS, 0.0)
        nu = np.zeros(6)
        try:
            usable = FeatureStatus(status).has_features
        except ValueError:
            usable = False
        if usable and np.all(np.isfinite(vertices)):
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
        discrete_state.set_value(
            self._held, np.concatenate([nu, [stats[k] for k in STATS_FIELDS]])
        )

    def _CalcTwist(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._held).value()[:6])

    def _CalcHeading(self, context, output):
        nu = context.get_discrete_state(self._held).value()[:6]
        output.SetFromVector(level_twist_to_heading_command(nu))

    def _CalcStats(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._held).value()[6:])
