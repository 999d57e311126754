"""The downward camera as a Drake system: renders the ground contour.

A thin adapter over :class:`vision.rendering.GroundRenderer`, which holds
the camera model and the rendering method.
"""

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from vision.rendering import DownwardCameraConfig, GroundRenderer

__all__ = ["DownwardCamera"]


class DownwardCamera(LeafSystem):
    """A downward camera on the body that renders the ground contour.

    .. pydrake_system::

        name: DownwardCamera
        input_ports:
        - X_WB
        - contour_W
        output_ports:
        - color_image

    ``X_WB`` is the body pose (an abstract ``RigidTransform``, as the
    plant's and the free camera's ``X_WB`` outputs); the camera is at the
    body origin with ``R_BC``. ``contour_W`` (3M) are the contour points
    ``[x1, y1, z1, ...]`` in W [m], as ``EvolvingContourSource`` gives them.
    ``color_image`` is an ``ImageRgba8U`` of the intrinsics' size: the frame
    taken at the last sample time. A periodic update at ``frame_rate`` (and
    at initialization) samples the time, the pose and the contour into a
    small discrete state; the frame is rendered from that sample when the
    port is first evaluated after it, and cached until the next (a 1.4 MB
    image as the state would be copied at every update).

    Args:
        num_contour_points: ``M``, the contour's fixed number of points.
        config: the :class:`vision.rendering.DownwardCameraConfig`
            (copied); default the authors' 720 x 480 camera at 30 Hz with
            coastline colours.

    Raises:
        ValueError: if ``num_contour_points`` is not an integer >= 3.
    """

    def __init__(
        self, num_contour_points: int, config: DownwardCameraConfig | None = None
    ):
        super().__init__()
        if int(num_contour_points) != num_contour_points or num_contour_points < 3:
            raise ValueError(
                "num_contour_points must be an integer >= 3, "
                f"got {num_contour_points!r}"
            )
        self.num_contour_points = int(num_contour_points)
        self.renderer = GroundRenderer(config)
        self.config = self.renderer.config
        intrinsics = self.config.intrinsics
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self._contour_W = self.DeclareVectorInputPort(
            "contour_W", 3 * self.num_contour_points
        )
        # The sample: [t, R_WB (9, row by row), p_WB (3), contour_W (3M)].
        self._sample_index = self.DeclareDiscreteState(13 + 3 * self.num_contour_points)
        self.DeclarePeriodicDiscreteUpdateEvent(
            1.0 / self.config.frame_rate, 0.0, self._Sample
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._Sample)
        blank = ImageRgba8U(intrinsics.width, intrinsics.height)
        self._color_image = self.DeclareAbstractOutputPort(
            "color_image",
            lambda: AbstractValue.Make(blank),
            self._Render,
            prerequisites_of_calc={self.discrete_state_ticket(self._sample_index)},
        )

    def get_pose_input_port(self):
        """The ``X_WB`` input port (abstract ``RigidTransform``)."""
        return self._X_WB

    def get_contour_input_port(self):
        """The ``contour_W`` input port (3M) [m]."""
        return self._contour_W

    def get_color_image_output_port(self):
        """The ``color_image`` output port (abstract ``ImageRgba8U``)."""
        return self._color_image

    def _Sample(self, context, discrete_state):
        X_WB = self._X_WB.Eval(context)
        sample = discrete_state.get_mutable_value(self._sample_index)
        sample[0] = context.get_time()
        sample[1:10] = X_WB.rotation().matrix().reshape(-1)
        sample[10:13] = X_WB.translation()
        sample[13:] = self._contour_W.Eval(context)

    def _Render(self, context, output):
        sample = context.get_discrete_state(self._sample_index).get_value()
        X_WB = RigidTransform(RotationMatrix(sample[1:10].reshape(3, 3)), sample[10:13])
        # Rendered into the output's image (no image allocated).
        self.renderer.render(
            X_WB,
            sample[13:].reshape(-1, 3),
            sample[0],
            out=output.get_mutable_value().mutable_data,
        )
