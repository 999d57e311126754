"""The evolving contour of a scenario as a Drake source system.

A thin adapter over :func:`vision.contours.contour_at`, which holds the
coastline and deformable-target generators.
"""

import dataclasses

from pydrake.systems.framework import LeafSystem

from vision.contours import (
    CoastlineConfig,
    DeformableTargetConfig,
    contour_at,
    num_contour_points,
)

__all__ = ["EvolvingContourSource"]


class EvolvingContourSource(LeafSystem):
    """The contour of a scenario as a function of time.

    .. pydrake_system::

        name: EvolvingContourSource
        output_ports:
        - contour_W
        - contour_velocity_W

    ``contour_W`` (3M) are the ``M`` contour points ``[x1, y1, z1, x2, ...]``
    on the ground plane in W [m]; ``contour_velocity_W`` (3M) their
    velocities in W [m/s] (see :func:`vision.contours.contour_at`). Both
    depend on time only.

    Args:
        config: a :class:`vision.contours.CoastlineConfig` or
            :class:`vision.contours.DeformableTargetConfig` (copied).

    Raises:
        TypeError: if ``config`` is neither.
    """

    def __init__(self, config: CoastlineConfig | DeformableTargetConfig):
        super().__init__()
        self.config = dataclasses.replace(config)
        self.num_points = num_contour_points(self.config)
        size = 3 * self.num_points
        time_only = {self.time_ticket()}
        self._contour_W = self.DeclareVectorOutputPort(
            "contour_W",
            size,
            self._CalcContour,
            prerequisites_of_calc=time_only,
        )
        self._contour_velocity_W = self.DeclareVectorOutputPort(
            "contour_velocity_W",
            size,
            self._CalcContourVelocity,
            prerequisites_of_calc=time_only,
        )

    def get_contour_output_port(self):
        """The ``contour_W`` output port (3M) [m]."""
        return self._contour_W

    def get_contour_velocity_output_port(self):
        """The ``contour_velocity_W`` output port (3M) [m/s]."""
        return self._contour_velocity_W

    def _CalcContour(self, context, output):
        points, _ = contour_at(self.config, context.get_time())
        output.SetFromVector(points.reshape(-1))

    def _CalcContourVelocity(self, context, output):
        _, velocity = contour_at(self.config, context.get_time())
        output.SetFromVector(velocity.reshape(-1))
