"""From a colour image to the paper's polygon features, with OpenCV.

Pipeline (:class:`ContourFeatureTracker`, the pure core, one frame):

1. **Segment** at ``1/downsample`` resolution: average the image down
   (``INTER_AREA``), score each pixel by ``channel_plus - channel_minus``
   (saturating), threshold it and open the mask morphologically.
2. **Outline**: the largest outer contour (``cv2.findContours``,
   ``RETR_EXTERNAL``). Contour points are the centres of the region's
   boundary pixels, inside the true edge by half a pixel along the axis
   closest to the edge normal; each is moved out by ``0.5 max(|n_x|,
   |n_y|)`` segmentation pixels (a miter offset), which removes that bias.
   Status: ``LOST`` when nothing is found, the region is smaller than
   ``min_region_area`` or covers more than ``max_coverage`` of the image
   (its boundary is out of view); ``PARTIAL`` when it touches the image
   border (the normal case for a coastline: the polygon is the outline of
   the region *clipped by the image*, border segments included).
3. **Normalize and level**: pixels to normalized coordinates with the
   *extractor's* intrinsics (possibly wrong, for calibration studies), then
   to the level frame V with the attitude (``camera_to_level_points``, the
   paper's level-frame mapping): the outline is what a camera with zero
   roll and pitch at the same place would see. Rays that are not in front
   of V make the frame ``DEGENERATE``. With ``level_window_inset > 0`` the
   outline is then clipped to a fixed window of V inset from the image
   borders: a region the image border cuts (a coastline's sea) keeps its
   shape when the drone rolls and pitches, which the image border alone,
   tilted with the camera, would not give.
4. **Resample** the closed outline in V to exactly ``N`` vertices, equally
   spaced in arc length, turning with positive signed area (from the
   image's +x towards +y), placed symmetrically about an *anchor* point of
   the outline: vertices 1 and 2 (the paper's reference vertices) sit at
   arc lengths ``anchor -/+ P / (2N)`` (``P`` the perimeter), so ``tan(a)``
   is the direction from the vertex mean towards the anchor.
   **Reference rule.** On the first frame, and whenever ``|a|`` would
   exceed ``max_reference_angle`` (60 degrees by default), the anchor is
   where the ray from the outline's area centroid along +x (image right)
   first leaves the region: ``a`` starts near 0 and ``|E1| >= |E| cos(60
   deg)`` keeps ``tan(a)`` off its singularity. On every other frame the
   anchor is the outline point nearest to the previous anchor *predicted*:
   moved by the outline centroid's displacement plus the rotation and
   scaling about it that the camera's own twist causes (the interaction
   matrix over the frame interval). So the vertices move continuously and
   ``a`` follows the camera's yaw as g predicts. A target's *own* rotation
   is followed only as far as its shape pins the nearest point (partly for
   lobed shapes, little for smooth ovals): the tracker does not estimate
   it. A re-anchoring is the only jump of ``a``; the frame reports it
   (``FeatureFrame.reanchored``).
5. **State** ``x~ = [xbar, ybar, log(area), tan(a)]`` (model/polygon.py); a
   polygon whose area or angle denominator is degenerate is ``DEGENERATE``.
   ``depth`` is the altitude (the paper's altimeter depth, equal for all
   vertices; exact for level ground in V).
6. **Target motion** (the paper's eq. (velocity_errors_ekf)): the
   finite-differenced vertex mean minus the motion the camera caused,
   ``L_hat nu_hat``, with ``L_hat`` the mean of the vertices' interaction
   matrices (rows 1-2 of g) at the midpoint of the two polygons and
   ``nu_hat`` the applied twist in V. The same centroid motion is given to
   every vertex, as the paper does. It is updated only between two
   consecutive frames with features and no re-anchoring, held otherwise.

Frames without features (``LOST``, ``DEGENERATE``) hold the last valid
vertices, state and motion; before any, a regular N-gon of radius 0.1
centred in the image stands in. Nothing non-finite is ever returned.
"""

import dataclasses
import math

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from model.camera import CameraIntrinsics
from model.clipping import clip_polygon_to_box
from model.frames import R_BC, rotation_x, rotation_y
from model.polygon import polygon_state
from model.status import FeatureStatus

__all__ = [
    "SegmentationConfig",
    "ExtractorConfig",
    "FeatureFrame",
    "segment_region",
    "Outline",
    "region_outline",
    "initial_anchor",
    "nearest_outline_point",
    "polygon_from_outline",
    "regular_polygon",
    "ContourFeatureTracker",
    "ContourFeatureExtractor",
]


@dataclasses.dataclass
class SegmentationConfig:
    """How the tracked region is told from the background.

    The region is where ``image[channel_plus] - image[channel_minus] >
    threshold``; the defaults (blue minus red) separate the camera's sea
    from sand and its target from grass.
    """

    channel_plus: int = 2  # channel high in the region (0 R, 1 G, 2 B)
    channel_minus: int = 0  # channel subtracted from it (0 R, 1 G, 2 B)
    threshold: int = 40  # score threshold [0-255 levels]
    downsample: int = 2  # segment at 1/downsample of the resolution [-]
    opening_size: int = 3  # square opening kernel, 1 for none [segmentation px]
    outline_tolerance: float = 1.0  # approxPolyDP tolerance, 0 for none [seg. px]

    def __post_init__(self):
        owner = "SegmentationConfig"
        for name in ("channel_plus", "channel_minus"):
            if getattr(self, name) not in (0, 1, 2):
                raise ValueError(
                    f"{owner}.{name} must be 0, 1 or 2, got {getattr(self, name)!r}"
                )
        if self.channel_plus == self.channel_minus:
            raise ValueError(
                f"{owner}.channel_minus must differ from channel_plus, "
                f"got {self.channel_minus!r}"
            )
        if int(self.threshold) != self.threshold or not 0 <= self.threshold < 255:
            raise ValueError(
                f"{owner}.threshold must be an integer in [0, 255), "
                f"got {self.threshold!r}"
            )
        if not (math.isfinite(self.outline_tolerance) and self.outline_tolerance >= 0):
            raise ValueError(
                f"{owner}.outline_tolerance must be non-negative, "
                f"got {self.outline_tolerance!r}"
            )
        for name in ("downsample", "opening_size"):
            value = getattr(self, name)
            if int(value) != value or not 1 <= value <= 16:
                raise ValueError(
                    f"{owner}.{name} must be an integer in [1, 16], got {value!r}"
                )


@dataclasses.dataclass
class ExtractorConfig:
    """The feature extractor's parameters.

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
    frame_rate: float = 30.0  # sampling rate, the camera's [Hz]
    # Inset of the level-frame window from the image borders [normalized];
    # 0 for none. The region is clipped to this fixed window of the level
    # camera V, so a region the image border cuts (a coastline's sea) does
    # not change shape with roll and pitch; the inset must exceed the image
    # shift the tilt causes (about tan(tilt)).
    level_window_inset: float = 0.0

    def __post_init__(self):
        owner = "ExtractorConfig"
        if int(self.num_vertices) != self.num_vertices or self.num_vertices < 3:
            raise ValueError(
                f"{owner}.num_vertices must be an integer >= 3, "
                f"got {self.num_vertices!r}"
            )
        self.num_vertices = int(self.num_vertices)
        if not isinstance(self.segmentation, SegmentationConfig):
            raise ValueError(
                f"{owner}.segmentation must be a SegmentationConfig, "
                f"got {type(self.segmentation).__name__}"
            )
        checks = {
            "min_region_area": self.min_region_area >= 0,
            "max_coverage": 0 < self.max_coverage <= 1,
            "max_reference_angle": 0 < self.max_reference_angle < math.pi / 2,
            "min_depth": self.min_depth > 0,
            "frame_rate": self.frame_rate > 0,
            "level_window_inset": 0 <= self.level_window_inset < 0.9,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and ok):
                raise ValueError(f"{owner}.{name} is out of range: {value!r}")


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


def _as_rgb(image, intrinsics: CameraIntrinsics):
    """The image as an ``(h, w, 3 or 4)`` uint8 array, or a clear error."""
    if isinstance(image, ImageRgba8U):
        image = image.data
    if not isinstance(image, np.ndarray):
        raise TypeError(
            f"the image must be an ImageRgba8U or a numpy array, "
            f"got {type(image).__name__}"
        )
    if image.size == 0:
        raise ValueError(f"the image is empty (shape {image.shape})")
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(
            "the image must be (height, width, 3 or 4) uint8 RGB(A), got "
            f"{image.dtype} of shape {image.shape}"
        )
    if image.shape[:2] != (intrinsics.height, intrinsics.width):
        raise ValueError(
            f"the image is {image.shape[1]} x {image.shape[0]} px but the "
            f"extractor's intrinsics are {intrinsics.width} x {intrinsics.height}"
        )
    return image


def segment_region(image, segmentation: SegmentationConfig):
    """The region's binary mask (0 or 255) at ``1/downsample`` resolution."""
    d = segmentation.downsample
    if d > 1:
        size = (image.shape[1] // d, image.shape[0] // d)
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    score = cv2.subtract(
        cv2.extractChannel(image, segmentation.channel_plus),
        cv2.extractChannel(image, segmentation.channel_minus),
    )
    _, mask = cv2.threshold(score, segmentation.threshold, 255, cv2.THRESH_BINARY)
    if segmentation.opening_size > 1:
        kernel = np.ones((segmentation.opening_size,) * 2, np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    return mask


class Outline:
    """A closed outline with its arc lengths, area and area centroid.

    Args:
        points: ``(K, 2)`` vertices, K >= 3, oriented to positive signed
            area here (reversed if needed).
    """

    def __init__(self, points):
        points = np.asarray(points, dtype=float)
        closed = np.concatenate([points, points[:1]])
        x, y = closed[:, 0], closed[:, 1]
        cross = x[:-1] * y[1:] - x[1:] * y[:-1]
        area = 0.5 * float(np.sum(cross))
        if area < 0:
            closed = closed[::-1]
            x, y = closed[:, 0], closed[:, 1]
            cross = -cross[::-1]
            area = -area
        self.points = closed[:-1]
        self.closed = closed
        self.segment = closed[1:] - closed[:-1]
        self.cumulative = np.concatenate(
            [[0.0], np.cumsum(np.hypot(self.segment[:, 0], self.segment[:, 1]))]
        )
        self.perimeter = float(self.cumulative[-1])
        self.area = area
        with np.errstate(divide="ignore", invalid="ignore"):
            self.centroid = np.array(
                [np.dot(x[:-1] + x[1:], cross), np.dot(y[:-1] + y[1:], cross)]
            ) / (6.0 * area)

    def at(self, arcs):
        """The ``(..., 2)`` points at arc lengths ``arcs`` (modulo P)."""
        arcs = np.mod(arcs, self.perimeter)
        return np.stack(
            [
                np.interp(arcs, self.cumulative, self.closed[:, 0]),
                np.interp(arcs, self.cumulative, self.closed[:, 1]),
            ],
            axis=-1,
        )


def region_outline(mask, downsample: int = 1, approximation: float = 1.0):
    """The largest region's outline, corrected to its true edge.

    Args:
        mask: a binary ``(h, w)`` uint8 mask (nonzero inside).
        downsample: the mask's resolution divisor: outline points are
            returned in pixels of the full image.
        approximation: ``cv2.approxPolyDP`` tolerance, which straightens
            the pixel staircase so that arc lengths are those of the edge
            (0 for none) [mask px].

    Returns:
        ``None`` if no region of 3 vertices or more is found, else
        ``(outline, touches)``: ``(K, 2)`` continuous pixel coordinates
        with positive signed area, and whether the region touches the
        image border.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    contour = max(contours, key=cv2.contourArea)
    height, width = mask.shape
    raw = contour[:, 0, :]
    touches = bool(
        raw.min() == 0 or raw[:, 0].max() == width - 1 or raw[:, 1].max() == height - 1
    )
    if approximation > 0:
        contour = cv2.approxPolyDP(contour, approximation, closed=True)
    if contour.shape[0] < 3:
        return None
    points = contour[:, 0, :].astype(float) + 0.5
    if cv2.contourArea(contour, oriented=True) < 0:
        points = points[::-1]
    # Miter offset of each vertex: every edge moves out by its delta(n).
    edge = np.concatenate([points[1:], points[:1]]) - points
    length = np.maximum(np.hypot(edge[:, 0], edge[:, 1]), 1e-12)
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / length[:, None]
    delta = 0.5 * np.max(np.abs(normal), axis=1)
    normal_in = np.concatenate([normal[-1:], normal[:-1]])
    delta_vertex = 0.5 * (delta + np.concatenate([delta[-1:], delta[:-1]]))
    denominator = np.maximum(1.0 + np.sum(normal * normal_in, axis=1), 0.5)
    points += (delta_vertex / denominator)[:, None] * (normal + normal_in)
    return points * downsample, touches


def _as_outline(outline) -> Outline:
    return outline if isinstance(outline, Outline) else Outline(outline)


def initial_anchor(outline) -> float:
    """The reference rule's anchor: where the ray from the outline's area
    centroid along +x first crosses the outline (its arc length).

    Falls back to the outline's rightmost point when the ray misses (a
    centroid outside a strongly concave region).
    """
    outline = _as_outline(outline)
    closed, segment, cumulative = outline.closed, outline.segment, outline.cumulative
    center = outline.centroid
    dy0 = closed[:-1, 1] - center[1]
    dy1 = closed[1:, 1] - center[1]
    crossing = (dy0 <= 0) != (dy1 <= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crossing, dy0 / (dy0 - dy1), 0.0)
    x = closed[:-1, 0] + t * segment[:, 0]
    candidates = np.nonzero(crossing & (x > center[0]))[0]
    if candidates.size == 0:
        return float(cumulative[int(np.argmax(outline.points[:, 0]))])
    i = candidates[np.argmin(x[candidates])]
    return float(cumulative[i] + t[i] * (cumulative[i + 1] - cumulative[i]))


def nearest_outline_point(outline, point) -> float:
    """The arc length of the outline point nearest to ``point``."""
    outline = _as_outline(outline)
    closed, segment, cumulative = outline.closed, outline.segment, outline.cumulative
    squared = np.maximum(np.sum(segment * segment, axis=1), 1e-300)
    t = np.clip(np.sum((point - closed[:-1]) * segment, axis=1) / squared, 0.0, 1.0)
    nearest = closed[:-1] + t[:, None] * segment - point
    i = int(np.argmin(np.sum(nearest * nearest, axis=1)))
    return float(cumulative[i] + t[i] * (cumulative[i + 1] - cumulative[i]))


def polygon_from_outline(outline, num_vertices: int, anchor_arc: float | None = None):
    """``N`` vertices equally spaced in arc length about an anchor.

    Args:
        outline: an :class:`Outline` or ``(K, 2)`` closed outline.
        num_vertices: ``N``.
        anchor_arc: the anchor's arc length along the outline; default the
            reference rule's :func:`initial_anchor`.

    Returns:
        ``(vertices, anchor_point)``: ``(N, 2)`` vertices, turning with
        positive signed area, vertices 0 and 1 at arc lengths ``anchor -/+
        P / (2N)``, and the anchor's ``(2,)`` position.
    """
    outline = _as_outline(outline)
    if anchor_arc is None:
        anchor_arc = initial_anchor(outline)
    arcs = anchor_arc + outline.perimeter * (
        (np.arange(num_vertices + 1) - 0.5) / num_vertices
    )
    arcs[-1] = anchor_arc
    points = outline.at(arcs)
    return points[:-1], points[-1]


def regular_polygon(num_vertices: int, radius: float = 0.1):
    """A regular N-gon about the origin, vertices 0 and 1 about +x."""
    angle = 2.0 * np.pi * (np.arange(num_vertices) - 0.5) / num_vertices
    return radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)


def _camera_to_level(s_C, roll: float, pitch: float):
    """``camera_to_level_points`` (model/frames.py) for float data, with
    ``None`` when a ray is not in front of the level camera V."""
    R_VC = R_BC.T @ rotation_y(pitch) @ rotation_x(roll) @ R_BC
    rays = s_C @ R_VC[:, :2].T + R_VC[:, 2]
    if not np.min(rays[:, 2]) > 1e-3:
        return None
    return rays[:, :2] / rays[:, 2:3]


def _centroid_flow(s, Z, nu):
    """The mean of the points' image velocities ``L(s_j, Z) nu``: rows 1-2
    of g, ``[-vx/Z + xbar vz/Z + mean(xy) wx - (1 + mean(x^2)) wy + ybar wz,
    -vy/Z + ybar vz/Z + (1 + mean(y^2)) wx - mean(xy) wy - xbar wz]``."""
    x, y = s[:, 0], s[:, 1]
    n = float(s.shape[0])
    xbar, ybar = float(np.sum(x)) / n, float(np.sum(y)) / n
    xy, xx, yy = float(x @ y) / n, float(x @ x) / n, float(y @ y) / n
    vx, vy, vz, wx, wy, wz = (float(v) for v in nu)
    return np.array(
        [
            -vx / Z + xbar * vz / Z + xy * wx - (1.0 + xx) * wy + ybar * wz,
            -vy / Z + ybar * vz / Z + (1.0 + yy) * wx - xy * wy - xbar * wz,
        ]
    )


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
        if inset > 0:
            x_min, x_max, y_min, y_max = self.intrinsics.normalized_bounds()
            self._window = (
                np.array([x_min + inset, y_min + inset]),
                np.array([x_max - inset, y_max - inset]),
            )
        self.reset()

    def reset(self):
        """Forgets every frame: back to the placeholder polygon, lost."""
        N = self.config.num_vertices
        vertices = regular_polygon(N)
        self.last = FeatureFrame(
            status=FeatureStatus.LOST,
            vertices=vertices,
            state=polygon_state(vertices),
            depth=1.0,
            target_motion=np.zeros(2 * N),
        )
        self._anchor = None  # (anchor point, outline centroid) in V
        self._previous_valid = False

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
            roll, pitch: the body attitude when the image was taken [rad].
            altitude: the camera's height above the ground [m].
            time: when the image was taken [s].
            camera_twist: ``(6,)`` twist of the level camera V applied since
                the previous frame [m/s, rad/s]; default zero.

        Returns:
            The :class:`FeatureFrame` (also kept as ``self.last``).

        Raises:
            TypeError, ValueError: for an image of the wrong type or size.
        """
        image = _as_rgb(image, self.intrinsics)
        depth = self.last.depth
        if math.isfinite(altitude):
            depth = max(float(altitude), self.config.min_depth)
        status, outline = self._outline(image, roll, pitch)
        reanchored = False
        if status.has_features:
            vertices, state, reanchored = self._polygon(
                outline, time, depth, camera_twist
            )
            if vertices is None:
                status = FeatureStatus.DEGENERATE
        if not status.has_features:
            self._previous_valid = False
            self.last = dataclasses.replace(
                self.last, status=status, depth=depth, reanchored=False, time=time
            )
            return self.last
        motion = self.last.target_motion
        if self._previous_valid and not reanchored and time > self.last.time:
            motion = self._target_motion(vertices, time, depth, camera_twist)
        self._previous_valid = True
        self.last = FeatureFrame(
            status, vertices, state, depth, motion, reanchored, time
        )
        return self.last

    def _outline(self, image, roll, pitch):
        """``(status, Outline in V)``; the outline is None without features."""
        segmentation = self.config.segmentation
        mask = segment_region(image, segmentation)
        count = cv2.countNonZero(mask)
        if (
            count * segmentation.downsample**2 < self.config.min_region_area
            or count > self.config.max_coverage * mask.size
        ):
            return FeatureStatus.LOST, None
        found = region_outline(
            mask, segmentation.downsample, segmentation.outline_tolerance
        )
        if found is None:
            return FeatureStatus.LOST, None
        outline_px, touches = found
        s_C = self.intrinsics.pixel_to_normalized(outline_px)
        if roll != 0.0 or pitch != 0.0:
            s_C = _camera_to_level(s_C, roll, pitch)
            if s_C is None:
                return FeatureStatus.DEGENERATE, None
        if self._window is not None:
            lower, upper = self._window
            clipped = clip_polygon_to_box(s_C, lower, upper)
            if clipped.shape[0] < 3:
                return FeatureStatus.LOST, None
            touches = (
                touches
                or clipped.shape[0] != s_C.shape[0]
                or not np.allclose(clipped, s_C)
            )
            s_C = clipped
        outline = Outline(s_C)
        if not outline.area > 0:
            return FeatureStatus.DEGENERATE, None
        return (FeatureStatus.PARTIAL if touches else FeatureStatus.VALID), outline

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
                pair = np.stack([point, previous_center])
                flow = _centroid_flow(pair[:1], depth, camera_twist)
                predicted += dt * (flow - _centroid_flow(pair[1:], depth, camera_twist))
            anchor_arc = nearest_outline_point(outline, predicted)
        reanchored = False
        vertices, anchor_point = polygon_from_outline(outline, N, anchor_arc)
        if anchor_arc is None or self._angle_too_large(vertices):
            reanchored = anchor_arc is not None
            vertices, anchor_point = polygon_from_outline(outline, N)
        try:
            state = polygon_state(vertices)
        except ValueError:
            return None, None, False
        self._anchor = (anchor_point, center)
        return vertices, state, reanchored

    def _angle_too_large(self, vertices) -> bool:
        mean = vertices.mean(axis=0)
        E1 = vertices[0, 0] + vertices[1, 0] - 2.0 * mean[0]
        E2 = vertices[0, 1] + vertices[1, 1] - 2.0 * mean[1]
        return abs(math.atan2(E2, E1)) > self.config.max_reference_angle

    def _target_motion(self, vertices, time, depth, camera_twist):
        """Eq. (velocity_errors_ekf): centroid rate minus ``L_hat nu_hat``."""
        previous = self.last
        dt = time - previous.time
        N = self.config.num_vertices
        rate = (np.sum(vertices, axis=0) - np.sum(previous.vertices, axis=0)) / (N * dt)
        if camera_twist is not None:
            rate = rate - _centroid_flow(
                0.5 * (vertices + previous.vertices),
                0.5 * (depth + previous.depth),
                camera_twist,
            )
        return np.tile(rate, N)


class _ExtractorMemory:
    """The extractor's abstract state: the tracker and the pending sample."""

    def __init__(self, tracker: ContourFeatureTracker):
        self.tracker = tracker
        # (time, roll, pitch, altitude, twist) sampled at the previous update.
        self.pending = None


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

    ``color_image`` is an ``ImageRgba8U`` (as :class:`DownwardCamera`'s);
    ``X_WB`` the body pose (an abstract ``RigidTransform``): its roll and
    pitch give the level-frame mapping and its height the depth.
    ``camera_twist`` (6) is the applied twist of the level camera V
    ``[vx, vy, vz, wx, wy, wz]`` [m/s, rad/s], zero when unconnected.

    ``vertices`` (2N) ``[x1, y1, x2, y2, ...]`` and ``state`` (4) ``[xbar,
    ybar, log(area), tan(a)]`` are in V's normalized coordinates; ``depth``
    (1) [m]; ``status`` (1) a :class:`model.status.FeatureStatus` code;
    ``target_motion`` (2N) the paper's ``ds/dt`` estimate [1/s]. All are
    discrete state, updated periodically at ``config.frame_rate`` (see the
    module docstring for the method and the reference-vertex rule).

    :class:`DownwardCamera` holds the frame it rendered at the previous
    sample time (its state), so with ``image_delay=1`` the extractor pairs
    each image with the pose and twist it sampled one period earlier, when
    the image was taken; use ``image_delay=0`` for an image computed at the
    sample time itself.

    Args:
        config: the :class:`ExtractorConfig`.
        intrinsics: the intrinsics the extractor believes (possibly wrong);
            the image size must match the camera's.
        image_delay: the image's age at each sample [periods], 0 or 1.
    """

    def __init__(
        self,
        config: ExtractorConfig | None = None,
        intrinsics: CameraIntrinsics | None = None,
        image_delay: int = 1,
    ):
        super().__init__()
        if image_delay not in (0, 1):
            raise ValueError(f"image_delay must be 0 or 1, got {image_delay!r}")
        self.image_delay = image_delay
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
        self._slices = {
            "vertices": slice(0, 2 * N),
            "state": slice(2 * N, 2 * N + 4),
            "depth": slice(2 * N + 4, 2 * N + 5),
            "status": slice(2 * N + 5, 2 * N + 6),
            "target_motion": slice(2 * N + 6, 4 * N + 6),
        }
        self._features_index = self.DeclareDiscreteState(
            BasicVector(_pack(tracker.last))
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            1.0 / self.config.frame_rate, 0.0, self._Update
        )
        self._outputs = {
            name: self.DeclareVectorOutputPort(
                name,
                piece.stop - piece.start,
                self._MakeCalc(piece),
                prerequisites_of_calc={self.xd_ticket()},
            )
            for name, piece in self._slices.items()
        }

    def get_color_image_input_port(self):
        return self._color_image

    def get_pose_input_port(self):
        return self._X_WB

    def get_camera_twist_input_port(self):
        return self._camera_twist

    def get_vertices_output_port(self):
        return self._outputs["vertices"]

    def get_state_output_port(self):
        return self._outputs["state"]

    def get_depth_output_port(self):
        return self._outputs["depth"]

    def get_status_output_port(self):
        return self._outputs["status"]

    def get_target_motion_output_port(self):
        return self._outputs["target_motion"]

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
        frame = memory.tracker.process(
            self._color_image.Eval(context),
            roll=roll,
            pitch=pitch,
            altitude=altitude,
            time=time,
            camera_twist=twist,
        )
        state.get_mutable_discrete_state(self._features_index).SetFromVector(
            _pack(frame)
        )


def _pack(frame: FeatureFrame):
    return np.concatenate(
        [
            frame.vertices.reshape(-1),
            frame.state,
            [frame.depth, float(frame.status)],
            frame.target_motion,
        ]
    )
