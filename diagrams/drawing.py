"""What a closed-loop run draws in Meshcat and records of the camera's view.

:class:`MeshcatAndVideoConfig` nests Drake's ``VisualizationConfig`` for
the scene's drawing, with the video's and the trail's settings; the
scenarios (:mod:`diagrams.scenarios`) hold one.
"""

import dataclasses
import math

from pydrake.geometry import MeshcatVisualizerParams, Role
from pydrake.visualization import VisualizationConfig

from model._validation import require

__all__ = ["MeshcatAndVideoConfig"]


# The parts of Drake's VisualizationConfig the diagrams cannot honour: they
# have no MultibodyPlant (contacts, inertia) and register illustration
# geometry only.
_UNSUPPORTED_PUBLISHING = ("publish_proximity", "publish_contacts", "publish_inertia")


def _meshcat_publishing():
    return VisualizationConfig(
        publish_period=0.05,
        publish_proximity=False,
        publish_contacts=False,
        publish_inertia=False,
    )


@dataclasses.dataclass
class MeshcatAndVideoConfig:
    """What a run draws in Meshcat and records of the camera's view.

    ``meshcat`` is Drake's ``VisualizationConfig`` for the drawing of the
    scene's geometry (:meth:`meshcat_visualizer_params`): its
    ``publish_period``, ``default_illustration_color``,
    ``delete_on_initialization_event`` and ``enable_alpha_sliders`` apply;
    ``publish_illustration`` must stay true and ``publish_proximity``,
    ``publish_contacts`` and ``publish_inertia`` false (no proximity
    geometry, no ``MultibodyPlant``); ``lcm_bus`` and
    ``enable_meshcat_creation`` have no effect, as the run draws in the
    Meshcat it is given. Raises ``ValueError`` naming the field.
    """

    # Drake's visualization of the scene geometry (period [s], colours).
    meshcat: VisualizationConfig = dataclasses.field(
        default_factory=_meshcat_publishing
    )
    overlay_period: float = 0.1  # contour, footprint and trail period [s]
    trail_length: int = 300  # trail segments [-]
    contour_radius: float = 80.0  # draw the contour this near the drone [m]
    video_period: float = 0.1  # camera-view video frame period [s]
    video_scale: float = 0.5  # camera-view video image scale [-]

    def __post_init__(self):
        owner = "MeshcatAndVideoConfig"
        require(
            isinstance(self.meshcat, VisualizationConfig),
            owner,
            "meshcat",
            self.meshcat,
            "a pydrake.visualization.VisualizationConfig",
        )
        require(
            math.isfinite(self.meshcat.publish_period)
            and self.meshcat.publish_period > 0,
            owner,
            "meshcat.publish_period",
            self.meshcat.publish_period,
            "positive",
        )
        require(
            self.meshcat.publish_illustration,
            owner,
            "meshcat.publish_illustration",
            self.meshcat.publish_illustration,
            "true (the replay records the illustration)",
        )
        for name in _UNSUPPORTED_PUBLISHING:
            value = getattr(self.meshcat, name)
            require(
                not value,
                owner,
                f"meshcat.{name}",
                value,
                "false (no proximity geometry, no MultibodyPlant)",
            )
        for name in ("overlay_period", "contour_radius", "video_period"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, owner, name, value, "positive")
        require(
            0 < self.video_scale <= 1,
            owner,
            "video_scale",
            self.video_scale,
            "in (0, 1]",
        )
        require(
            int(self.trail_length) == self.trail_length and self.trail_length >= 1,
            owner,
            "trail_length",
            self.trail_length,
            "an integer >= 1",
        )

    def meshcat_visualizer_params(self) -> MeshcatVisualizerParams:
        """The ``MeshcatVisualizer``'s parameters for the illustration."""
        return MeshcatVisualizerParams(
            publish_period=self.meshcat.publish_period,
            role=Role.kIllustration,
            default_color=self.meshcat.default_illustration_color,
            delete_on_initialization_event=self.meshcat.delete_on_initialization_event,
            enable_alpha_slider=self.meshcat.enable_alpha_sliders,
        )
