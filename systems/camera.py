"""The downward camera as a Drake system: renders the ground contour.

A thin adapter over :class:`vision.rendering.GroundRenderer`, which holds
the camera model and the rendering method.
"""

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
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
    ``color_image`` is an ``ImageRgba8U`` of the intrinsics' size: the state
    rendered by a periodic update at ``frame_rate`` (and at initialization),
    so it holds the frame taken at the last sample time.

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
        blank = ImageRgba8U(intrinsics.width, intrinsics.height)
        self._image_index = self.DeclareAbstractState(AbstractValue.Make(blank))
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            1.0 / self.config.frame_rate, 0.0, self._Render
        )
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Render)
        self._color_image = self.DeclareStateOutputPort(
            "color_image", self._image_index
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

    def _Render(self, context, state):
        p_WP = self._contour_W.Eval(context).reshape(-1, 3)
        rgba = self.renderer.render(self._X_WB.Eval(context), p_WP, context.get_time())
        # Written into the state's image in place (no image allocated).
        image = state.get_mutable_abstract_state(self._image_index).get_mutable_value()
        image.mutable_data[:] = rgba
