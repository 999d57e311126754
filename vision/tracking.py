"""From a colour image to the paper's polygon features: one frame at a time.

Pipeline (:class:`ContourFeatureTracker`, one call a frame, memory between
frames):

1. **Segment** (vision/segmentation.py) at ``1/downsample`` resolution,
   in a region of interest around the last region when it holds
   (vision/frame_outline.py, ``region_of_interest``), else the whole image.
2. **Outline** (vision/outline.py): the largest outer contour, corrected to
   the region's true edge. Status: ``LOST`` when nothing is found, the
   region is smaller than ``min_region_area`` or covers more than
   ``max_coverage`` of the image (its boundary is out of view); ``PARTIAL``
   when it touches the image border (the normal case for a coastline: the
   polygon is the outline of the region *clipped by the image*, border
   segments included).
3. **Normalize and level**: pixels to normalized coordinates with the
   *extractor's* intrinsics (possibly wrong, for calibration studies), then
   to the level frame V with the attitude (``camera_to_level_points``, the
   paper's level-frame mapping): the outline is what a camera with zero
   roll and pitch at the same place would see. Rays that are not in front
   of V make the frame ``DEGENERATE``. With a ``level_window_inset`` the
   outline is then clipped (model/clipping.py) to a fixed window of V inset
   from the image borders: a region the image border cuts (a coastline's
   sea) keeps its shape when the drone rolls and pitches, which the image
   border alone, tilted with the camera, would not give.
4. **Resample** (vision/resampling.py) the closed outline in V to exactly
   ``N`` vertices about an anchor. **Reference rule.** On the first frame,
   and whenever ``|a|`` would exceed ``max_reference_angle`` (60 degrees by
   default), the anchor is the reference rule's (``initial_anchor``): ``a``
   starts near 0 and ``|E1| >= |E| cos(60 deg)`` keeps ``tan(a)`` off its
   singularity. On every other frame the anchor is the outline point
   nearest to the previous anchor *predicted*: moved by the outline
   centroid's displacement plus the rotation and scaling about it that the
   camera's own twist causes (the interaction matrix over the frame
   interval). So the vertices move continuously and ``a`` follows the
   camera's yaw as g predicts. A target's *own* rotation is followed only
   as far as its shape pins the nearest point (partly for lobed shapes,
   little for smooth ovals): the tracker does not estimate it. A
   re-anchoring is the only jump of ``a``; the frame reports it
   (``FeatureFrame.reanchored``).
5. **State** ``x~ = [xbar, ybar, log(area), tan(a)]`` (model/polygon.py); a
   polygon whose area or angle denominator is degenerate is ``DEGENERATE``.
   ``depth`` is the altitude (the paper's altimeter depth, equal for all
   vertices; exact for level ground in V).
6. **Target motion** (vision/target_motion.py): by default a Kalman
   filter of the contour's own motion from the vertex mean, with the
   motion the camera caused (the applied twist ``nu_hat`` in V, through the
   motion map of a window-cut polygon) as a known input; or the paper's raw
   eq. (velocity_errors_ekf) (``target_motion.estimator: raw``). The
   estimate is the contour's uniform material velocity at every vertex.

Frames without features (``LOST``, ``DEGENERATE``) hold the last valid
vertices, state and motion; before any, a regular N-gon of radius 0.1
centred in the image stands in. Nothing non-finite is ever returned.
"""

import copy
import dataclasses
import math

import numpy as np

from model._validation import require
from model.camera import CameraIntrinsics
from model.clipped_region import VertexKind
from model.fast_motion_map import fast_vertex_motion_map
from model.fast_polygon import fast_polygon_state
from model.polygon import polygon_state
from model.status import FeatureStatus
from vision.frame_outline import FrameOutliner
from vision.outline import Outline
from vision.resampling import (
    nearest_outline_point,
    polygon_from_outline,
    regular_polygon,
)
from vision.segmentation import SegmentationConfig, as_rgb_image
from vision.target_motion import TargetMotionConfig, image_flow, make_target_motion
from vision.window_polygon import window_polygon

__all__ = ["ExtractorConfig", "FeatureFrame", "ContourFeatureTracker"]


@dataclasses.dataclass
class ExtractorConfig:
    """The feature extractor's parameters.

    The sampling rate is not here: it is the camera's, given to the
    extractor system with it.

    Raises ``ValueError`` naming the field for an invalid value.
    """

    num_vertices: int = 8  # N, the polygon's vertex count
    segmentation: SegmentationConfig = dataclasses.field(
        default_factory=SegmentationConfig
    )
    min_region_area: float = 100.0  # smaller regions are lost [px^2]
    max_coverage: float = 0.995  # a larger image fraction is lost [-]
    max_reference_angle: float = math.pi / 3  # re-anchor beyond |a| [rad]
    min_depth: float = 0.1  # floor of the depth output [m]
    # Inset of the level-frame window from the image borders, [x, y] (the
    # side edges, the top and bottom edges) [normalized]; zeros for none.
    # The region is clipped to this fixed window of the level camera V, so
    # a region the image border cuts (a coastline's sea) does not change
    # shape with roll and pitch; the inset must exceed the shift of the
    # image's edges the tilt causes, or the frame is DEGENERATE.
    level_window_inset: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0]
    )
    # With a level window: build the polygon of a region the window cuts
    # from its corners, crossings and arc samples (vision/window_polygon.py),
    # each vertex with its kind for model/clipped_region.py. False:
    # resample the clipped outline as a whole, every vertex taken for a
    # material point (the paper's model).
    window_polygon: bool = True
    # Segment around the last region first, the whole image as a fallback
    # (vision/frame_outline.py).
    region_of_interest: bool = True
    # The estimate of the target's own motion (vision/target_motion.py).
    target_motion: TargetMotionConfig = dataclasses.field(
        default_factory=TargetMotionConfig
    )

    def __post_init__(self):
        owner = "ExtractorConfig"
        require(
            int(self.num_vertices) == self.num_vertices and self.num_vertices >= 3,
            owner,
            "num_vertices",
            self.num_vertices,
            "an integer >= 3",
        )
        self.num_vertices = int(self.num_vertices)
        require(
            isinstance(self.segmentation, SegmentationConfig),
            owner,
            "segmentation",
            type(self.segmentation).__name__,
            "a SegmentationConfig",
        )
        checks = {
            "min_region_area": (self.min_region_area >= 0, "non-negative"),
            "max_coverage": (0 < self.max_coverage <= 1, "in (0, 1]"),
            "max_reference_angle": (
                0 < self.max_reference_angle < math.pi / 2,
                "in (0, pi/2)",
            ),
            "min_depth": (self.min_depth > 0, "positive"),
        }
        inset = self.level_window_inset
        require(
            len(inset) == 2
            and all(
                isinstance(v, int | float) and math.isfinite(v) and 0 <= v < 0.9
                for v in inset
            ),
            owner,
            "level_window_inset",
            inset,
            "[x, y], each in [0, 0.9)",
        )
        require(
            isinstance(self.target_motion, TargetMotionConfig),
            owner,
            "target_motion",
            type(self.target_motion).__name__,
            "a TargetMotionConfig",
        )
        for name in ("window_polygon", "region_of_interest"):
            value = getattr(self, name)
            require(isinstance(value, bool), owner, name, value, "true or false")
        for name, (ok, what) in checks.items():
            value = getattr(self, name)
            require(math.isfinite(value) and ok, owner, name, value, what)


@dataclasses.dataclass
class FeatureFrame:
    """What the extractor reports for one frame (all finite)."""

    status: FeatureStatus
    vertices: np.ndarray  # (N, 2) level-frame normalized coordinates
    state: np.ndarray  # (4,) [xbar, ybar, log(area), tan(a)]
    depth: float  # [m]
    target_motion: np.ndarray  # (2N,) ds/dt of each vertex in V [1/s]
    reanchored: bool = False  # the reference vertices were re-chosen
    time: float = 0.0  # when the image was taken [s]
    # (N,) model.clipped_region.VertexKind of each vertex (all MATERIAL
    # but for a window-cut polygon), and (N, 2) the contour's unit tangent
    # at the crossings and arc samples (zero elsewhere).
    vertex_kinds: np.ndarray | None = None
    vertex_tangents: np.ndarray | None = None

    def __post_init__(self):
        N = self.vertices.shape[0]
        if self.vertex_kinds is None:
            self.vertex_kinds = np.zeros(N, dtype=int)
        if self.vertex_tangents is None:
            self.vertex_tangents = np.zeros((N, 2))

    @property
    def motion_map(self) -> np.ndarray | None:
        """The vertex motion map ``K`` (``model.clipped_region``), or None
        when every vertex is a material point."""
        if not np.any(self.vertex_kinds != int(VertexKind.MATERIAL)):
            return None
        return fast_vertex_motion_map(self.vertex_kinds, self.vertex_tangents)


# The types a real-number argument may have (not bool).
_REAL = (int, float, np.integer, np.floating)


def _shallow_copy(instance):
    """``copy.copy`` of a plain instance, without its reduce protocol."""
    clone = object.__new__(type(instance))
    clone.__dict__.update(instance.__dict__)
    return clone


def _as_twist(camera_twist):
    """The twist as a finite ``(6,)`` array, None for None, or an error."""
    if camera_twist is None:
        return None
    twist = np.asarray(camera_twist, dtype=float)
    # np.all without its wrapper.
    if twist.shape != (6,) or not np.logical_and.reduce(np.isfinite(twist)):
        raise ValueError(f"camera_twist must be 6 finite numbers, got {camera_twist!r}")
    return twist


class ContourFeatureTracker:
    """The extractor's pure core: one call a frame, memory between frames.

    Args:
        config: the :class:`ExtractorConfig` (copied).
        intrinsics: the intrinsics the extractor *believes* (default the
            authors' camera); the image size must match the images.
    """

    def __init__(
        self,
        config: ExtractorConfig | None = None,
        intrinsics: CameraIntrinsics | None = None,
    ):
        self.config = dataclasses.replace(config or ExtractorConfig())
        self.intrinsics = dataclasses.replace(intrinsics or CameraIntrinsics())
        self._window = None
        inset = self.config.level_window_inset
        if max(inset) > 0:
            x_min, x_max, y_min, y_max = self.intrinsics.field_of_view(inset)
            self._window = (np.array([x_min, y_min]), np.array([x_max, y_max]))
        self._motion = make_target_motion(
            self.config.num_vertices, self.config.target_motion
        )
        self._outliner = FrameOutliner(
            self.config.segmentation,
            self.intrinsics,
            self._window,
            self.config.min_region_area,
            self.config.max_coverage,
            self.config.region_of_interest,
        )
        self.reset()

    def __deepcopy__(self, memo):
        """A copy that goes on apart from the original: Drake clones the
        extractor's state at every update. It shares what never changes
        after construction (the configuration, intrinsics, window and the
        outliner's constants) and what is only ever replaced whole, never
        changed in place (the last frame and the anchor); the target-motion
        filter copies its own memory."""
        clone = _shallow_copy(self)
        clone._motion = copy.deepcopy(self._motion, memo)
        # The outliner's only memory is its boxes, tuples it replaces.
        clone._outliner = _shallow_copy(self._outliner)
        return clone

    @property
    def outliner(self) -> FrameOutliner:
        """The first three steps (vision/frame_outline.py): its ``roi()`` is
        where the next frame will be segmented first, its ``used_box`` the
        region of interest the last frame was found in (None: the whole
        image)."""
        return self._outliner

    def reset(self):
        """Forgets every frame: back to the placeholder polygon, lost."""
        vertices = regular_polygon(self.config.num_vertices)
        self._motion.reset()
        self._outliner.reset()
        self.last = FeatureFrame(
            status=FeatureStatus.LOST,
            vertices=vertices,
            state=polygon_state(vertices),
            depth=1.0,
            target_motion=self._motion.estimate,
        )
        self._anchor = None  # (anchor point, outline centroid) in V

    def process(
        self,
        image,
        roll: float = 0.0,
        pitch: float = 0.0,
        altitude: float = 1.0,
        time: float = 0.0,
        camera_twist=None,
    ) -> FeatureFrame:
        """Extracts the features of one frame.

        Args:
            image: ``ImageRgba8U`` or ``(h, w, 3|4)`` uint8 RGB(A) array.
            roll, pitch: the body attitude when the image was taken [rad],
                finite.
            altitude: the camera's height above the ground [m], positive;
                NaN or +inf keeps the last depth.
            time: when the image was taken [s], finite.
            camera_twist: ``(6,)`` twist of the level camera V applied since
                the previous frame [m/s, rad/s]; default zero.

        Returns:
            The :class:`FeatureFrame` (also kept as ``self.last``). A region
            too small or lost in clutter (``vision.quality``) is ``LOST``; a
            self-intersecting polygon is ``DEGENERATE``.

        Raises:
            TypeError, ValueError: for an image of the wrong type or size.
            TypeError: for a roll, pitch, altitude or time that is not a
                real number.
            ValueError: for a non-finite roll, pitch or time, an altitude
                that is not positive, or a camera twist that is not 6
                finite numbers.
        """
        image = as_rgb_image(image, self.intrinsics)
        camera_twist = _as_twist(camera_twist)
        arguments = {"roll": roll, "pitch": pitch, "altitude": altitude, "time": time}
        for name, value in arguments.items():
            if not isinstance(value, _REAL) or isinstance(value, bool):
                raise TypeError(f"{name} must be a real number, got {value!r}")
            if name != "altitude" and not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if altitude <= 0:
            raise ValueError(
                f"altitude (the camera's height above the ground) must be "
                f"positive [m], got {altitude!r}"
            )
        depth = self.last.depth
        if math.isfinite(altitude):
            depth = max(float(altitude), self.config.min_depth)
        status, outline, cut = self._outliner.find(image, roll, pitch)
        reanchored = False
        kinds = tangents = None
        if status.has_features:
            if cut and self.config.window_polygon:
                vertices, state, kinds, tangents, reanchored = self._window_polygon(
                    outline
                )
            else:
                vertices, state, reanchored = self._polygon(
                    outline, time, depth, camera_twist
                )
            if vertices is None:
                status = FeatureStatus.DEGENERATE
        if not status.has_features:
            self._motion.interrupt()
            self.last = dataclasses.replace(
                self.last, status=status, depth=depth, reanchored=False, time=time
            )
            return self.last
        frame = FeatureFrame(
            status,
            vertices,
            state,
            depth,
            self.last.target_motion,
            reanchored,
            time,
            kinds,
            tangents,
        )
        frame.target_motion = self._motion.update(
            vertices, depth, time, camera_twist, reanchored, frame.motion_map
        )
        self.last = frame
        return self.last

    def _window_polygon(self, outline: Outline):
        """``(vertices, state, kinds, tangents, reanchored)`` of a region the
        window cuts; vertices None if it has no such polygon. The polygon
        is re-anchored whenever its kinds differ from the last frame's."""
        lower, upper = self._window
        found = window_polygon(outline.points, lower, upper, self.config.num_vertices)
        if found is None:
            return None, None, None, None, False
        try:
            state = fast_polygon_state(found.vertices)
        except ValueError:
            return None, None, None, None, False
        # The anchor of a resampled outline no longer applies.
        self._anchor = None
        # np.array_equal of two integer arrays, as lists.
        reanchored = found.kinds.tolist() != self.last.vertex_kinds.tolist()
        return found.vertices, state, found.kinds, found.tangents, reanchored

    def _polygon(self, outline: Outline, time, depth, camera_twist):
        """``(vertices, state, reanchored)``, vertices None if degenerate."""
        N = self.config.num_vertices
        center = outline.centroid
        anchor_arc = None
        if self._anchor is not None:
            point, previous_center = self._anchor
            # The anchor moves as the centroid does, plus the rotation and
            # scaling about it that the camera's own motion causes.
            predicted = point + center - previous_center
            dt = time - self.last.time
            if camera_twist is not None and dt > 0:
                flow = image_flow(
                    np.array((point, previous_center)), depth, camera_twist
                )
                predicted += dt * (flow[0] - flow[1])
            anchor_arc = nearest_outline_point(outline, predicted)
        reanchored = False
        vertices, anchor_point = polygon_from_outline(outline, N, anchor_arc)
        if anchor_arc is None or self._angle_too_large(vertices):
            reanchored = anchor_arc is not None
            vertices, anchor_point = polygon_from_outline(outline, N)
        try:
            state = fast_polygon_state(vertices)
        except ValueError:
            return None, None, False
        self._anchor = (anchor_point, center)
        return vertices, state, reanchored

    def _angle_too_large(self, vertices) -> bool:
        # model.polygon.angle_terms of float vertices, on Python floats.
        mean_x, mean_y = (np.add.reduce(vertices, axis=0) / vertices.shape[0]).tolist()
        (x0, y0), (x1, y1) = vertices[:2].tolist()
        E1 = x0 + x1 - 2.0 * mean_x
        E2 = y0 + y1 - 2.0 * mean_y
        return abs(math.atan2(E2, E1)) > self.config.max_reference_angle
