"""The feature extractor as a Drake system: image in, polygon features out.

A thin adapter over :class:`vision.tracking.ContourFeatureTracker`, which
holds the method (segmentation, outline, level mapping, resampling with the
reference-vertex rule, state and target motion). The system samples its
inputs at the camera's frame rate, pairs each image with the pose and twist
of the moment it was taken, and holds the tracker's frame as discrete state.
"""

import copy

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from model._validation import check_rate
from model.camera import CameraIntrinsics
from vision.tracking import ContourFeatureTracker, ExtractorConfig, FeatureFrame

__all__ = ["ContourFeatureExtractor"]


class _ExtractorMemory:
    """The extractor's abstract state: the tracker and the pending sample."""

    def __init__(self, tracker: ContourFeatureTracker):
        self.tracker = tracker
        # (time, roll, pitch, altitude, twist) sampled at the previous update.
        self.pending = None

    def __deepcopy__(self, memo):
        """A copy that goes on apart from the original (Drake clones the
        abstract state at every update): the tracker copies its own memory;
        the pending sample is only ever replaced whole, so it is shared."""
        clone = _ExtractorMemory.__new__(_ExtractorMemory)
        clone.pending = self.pending
        clone.tracker = copy.deepcopy(self.tracker, memo)
        return clone


def _pack(frame: FeatureFrame):
    """The discrete state ``[vertices, state, depth, status, target_motion,
    vertex_kinds, vertex_tangents]``."""
    return np.concatenate(
        [
            frame.vertices.reshape(-1),
            frame.state,
            [frame.depth, float(frame.status)],
            frame.target_motion,
            frame.vertex_kinds,
            frame.vertex_tangents.reshape(-1),
        ]
    )


class ContourFeatureExtractor(LeafSystem):
    """Extracts the polygon features from the camera image at its rate.

    .. pydrake_system::

        name: ContourFeatureExtractor
        input_ports:
        - color_image
        - X_WB
        - camera_twist (optional)
        output_ports:
        - vertices
        - state
        - depth
        - status
        - target_motion
        - vertex_kinds
        - vertex_tangents

    ``color_image`` is an ``ImageRgba8U`` (as ``DownwardCamera``'s);
    ``X_WB`` the body pose (an abstract ``RigidTransform``): its roll and
    pitch give the level-frame mapping and its height the depth.
    ``camera_twist`` (6) is the applied twist of the level camera V
    ``[vx, vy, vz, wx, wy, wz]`` [m/s, rad/s], zero when unconnected.

    ``vertices`` (2N) ``[x1, y1, x2, y2, ...]`` and ``state`` (4) ``[xbar,
    ybar, log(area), tan(a)]`` are in V's normalized coordinates; ``depth``
    (1) [m]; ``status`` (1) a :class:`model.status.FeatureStatus` code;
    ``target_motion`` (2N) the paper's ``ds/dt`` estimate [1/s];
    ``vertex_kinds`` (N) each vertex's ``model.clipped_region.VertexKind``
    code and ``vertex_tangents`` (2N) the contour's unit tangent at it
    (what the NMPC's motion map of a window-cut polygon needs). All are
    discrete state, updated periodically at ``frame_rate`` (see
    vision/tracking.py for the method and the reference-vertex rule).

    ``DownwardCamera`` holds the frame it rendered at the previous sample
    time (its state), so with ``image_delay=1`` the extractor pairs each
    image with the pose and twist it sampled one period earlier, when the
    image was taken; use ``image_delay=0`` for an image computed at the
    sample time itself.

    Args:
        config: the :class:`vision.tracking.ExtractorConfig`.
        intrinsics: the intrinsics the extractor believes (possibly wrong);
            the image size must match the camera's.
        image_delay: the image's age at each sample [periods], 0 or 1.
        frame_rate: the sampling rate, the camera's frame rate [Hz].

    Raises:
        ValueError: if ``image_delay`` is not 0 or 1, or ``frame_rate`` is
            not positive and finite.
    """

    def __init__(
        self,
        config: ExtractorConfig | None = None,
        intrinsics: CameraIntrinsics | None = None,
        image_delay: int = 1,
        *,
        frame_rate: float = 30.0,
    ):
        super().__init__()
        if image_delay not in (0, 1):
            raise ValueError(f"image_delay must be 0 or 1, got {image_delay!r}")
        self.image_delay = image_delay
        self.frame_rate = check_rate(frame_rate)
        tracker = ContourFeatureTracker(config, intrinsics)
        self.config = tracker.config
        self.intrinsics = tracker.intrinsics
        N = self.config.num_vertices
        self._color_image = self.DeclareAbstractInputPort(
            "color_image",
            AbstractValue.Make(
                ImageRgba8U(self.intrinsics.width, self.intrinsics.height)
            ),
        )
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self._camera_twist = self.DeclareVectorInputPort("camera_twist", 6)
        self._memory_index = self.DeclareAbstractState(
            AbstractValue.Make(_ExtractorMemory(tracker))
        )
        slices = {
            "vertices": slice(0, 2 * N),
            "state": slice(2 * N, 2 * N + 4),
            "depth": slice(2 * N + 4, 2 * N + 5),
            "status": slice(2 * N + 5, 2 * N + 6),
            "target_motion": slice(2 * N + 6, 4 * N + 6),
            "vertex_kinds": slice(4 * N + 6, 5 * N + 6),
            "vertex_tangents": slice(5 * N + 6, 7 * N + 6),
        }
        self._features_index = self.DeclareDiscreteState(
            BasicVector(_pack(tracker.last))
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            1.0 / self.frame_rate, 0.0, self._Update
        )
        self._outputs = {
            name: self.DeclareVectorOutputPort(
                name,
                piece.stop - piece.start,
                self._MakeCalc(piece),
                prerequisites_of_calc={self.xd_ticket()},
            )
            for name, piece in slices.items()
        }

    def get_color_image_input_port(self):
        """The ``color_image`` input port (abstract ``ImageRgba8U``)."""
        return self._color_image

    def get_pose_input_port(self):
        """The ``X_WB`` input port (abstract ``RigidTransform``)."""
        return self._X_WB

    def get_camera_twist_input_port(self):
        """The optional ``camera_twist`` input port (6) [m/s, rad/s]."""
        return self._camera_twist

    def get_vertices_output_port(self):
        """The ``vertices`` output port (2N) [normalized]."""
        return self._outputs["vertices"]

    def get_state_output_port(self):
        """The ``state`` output port (4), the polygon state x~."""
        return self._outputs["state"]

    def get_depth_output_port(self):
        """The ``depth`` output port (1) [m]."""
        return self._outputs["depth"]

    def get_status_output_port(self):
        """The ``status`` output port (1), a ``FeatureStatus`` code."""
        return self._outputs["status"]

    def get_target_motion_output_port(self):
        """The ``target_motion`` output port (2N) [1/s]."""
        return self._outputs["target_motion"]

    def get_vertex_kinds_output_port(self):
        """The ``vertex_kinds`` output port (N), ``VertexKind`` codes."""
        return self._outputs["vertex_kinds"]

    def get_vertex_tangents_output_port(self):
        """The ``vertex_tangents`` output port (2N), unit tangents."""
        return self._outputs["vertex_tangents"]

    def _MakeCalc(self, piece):
        def calc(context, output):
            features = context.get_discrete_state(self._features_index).value()
            output.SetFromVector(features[piece])

        return calc

    def _Update(self, context, state):
        X_WB = self._X_WB.Eval(context)
        rpy = RollPitchYaw(X_WB.rotation())
        twist = (
            np.array(self._camera_twist.Eval(context))
            if self._camera_twist.HasValue(context)
            else None
        )
        sample = (
            context.get_time(),
            rpy.roll_angle(),
            rpy.pitch_angle(),
            X_WB.translation()[2],
            twist,
        )
        memory = state.get_mutable_abstract_state(
            self._memory_index
        ).get_mutable_value()
        taken = sample
        if self.image_delay == 1 and memory.pending is not None:
            taken = memory.pending
        memory.pending = sample
        time, roll, pitch, altitude, twist = taken
        # The same object Eval gives, without its type dispatch (11 us
        # less); the tracker only reads it during the call.
        image = self._color_image.EvalAbstract(context).get_value()
        frame = memory.tracker.process(
            image,
            roll=roll,
            pitch=pitch,
            altitude=altitude,
            time=time,
            camera_twist=twist,
        )
        state.get_mutable_discrete_state(self._features_index).SetFromVector(
            _pack(frame)
        )
