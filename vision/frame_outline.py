"""One frame's outline in the level frame, with a region of interest.

Steps 1-3 of the tracker (vision/tracking.py): segment, take the largest
region's outline and check it (vision/quality.py, on the same mask and
contour), map it to the level frame V and clip it to the level window.

**Region of interest.** Segmenting the whole image costs the most of a
frame. With ``region_of_interest`` on, a frame after one with features is
segmented first in a box around the last region (its bounding box grown
by :data:`ROI_MARGIN` of its size, within :data:`ROI_MIN_MARGIN` and
:data:`ROI_MAX_MARGIN` mask pixels, on the segmentation's pixel grid).
The box's mask equals the whole image's wherever the opening cannot see
the box's cut edges, more than ``opening_size`` pixels inside them
(``INTER_AREA`` at an integer factor averages blocks that the grid keeps
whole), so a region inside that zone has the same contour point for
point. The whole image is segmented instead when the box would cover
more than :data:`ROI_MAX_FRACTION` of it, and as a fallback when the
box's region is lost, too small, covers the box, reaches within that band
of a cut edge (it moved or grew out of the box) or fails the quality
checks. What lies outside the box is not seen while its region holds: a
second, larger region appearing elsewhere is taken only after the
tracked one is lost.
"""

import cv2
import numpy as np

from model.camera import CameraIntrinsics
from model.clipping import fast_clip_polygon_to_box
from model.fast_polygon import fast_camera_to_level_points, level_rotation
from model.status import FeatureStatus
from vision.outline import (
    Outline,
    contour_outline,
    largest_contour,
    subpixel_outline,
)
from vision.quality import contour_quality
from vision.segmentation import SegmentationConfig, segment_region

__all__ = [
    "ROI_MARGIN",
    "ROI_MIN_MARGIN",
    "ROI_MAX_MARGIN",
    "ROI_MAX_FRACTION",
    "MIN_LEVEL_RAY_DEPTH",
    "FrameOutliner",
]

# A ray of C whose depth along V's optical axis is not above this (at unit
# depth in C) is not in front of the level camera: the frame is degenerate.
MIN_LEVEL_RAY_DEPTH = 1e-3

# The region of interest: the last region's bounding box grown on each side
# by this fraction of its size [-], at least ROI_MIN_MARGIN and at most
# ROI_MAX_MARGIN mask pixels [seg. px]; the whole image when the box would
# cover more than ROI_MAX_FRACTION of it [-].
ROI_MARGIN = 0.25
ROI_MIN_MARGIN = 12
ROI_MAX_MARGIN = 16
ROI_MAX_FRACTION = 0.85


def _all_close(a, b) -> bool:
    """``np.allclose(a, b)`` of finite float arrays of one shape (its test
    ``|a - b| <= atol + rtol |b|``, without its checks and infinities)."""
    return bool((np.abs(a - b) <= 1e-8 + 1e-5 * np.abs(b)).all())


class FrameOutliner:
    """Finds a frame's outline in V, remembering where the region was.

    Args:
        segmentation: the :class:`SegmentationConfig`.
        intrinsics: the intrinsics the extractor believes.
        window: ``(lower, upper)`` corners of the level window, or None.
        min_region_area: smaller regions are lost [px^2].
        max_coverage: a larger image fraction is lost [-].
        region_of_interest: segment around the last region first.
    """

    def __init__(
        self,
        segmentation: SegmentationConfig,
        intrinsics: CameraIntrinsics,
        window,
        min_region_area: float,
        max_coverage: float,
        region_of_interest: bool = True,
    ):
        self.segmentation = segmentation
        self.intrinsics = intrinsics
        self.window = window
        self.min_region_area = min_region_area
        self.max_coverage = max_coverage
        self.region_of_interest = region_of_interest
        d = segmentation.downsample
        self._shape = (intrinsics.height // d, intrinsics.width // d)
        # CameraIntrinsics.pixel_to_normalized as (uv - center) / focal.
        self._center = np.array([intrinsics.cx, intrinsics.cy])
        self._focal = np.array([intrinsics.fx, intrinsics.fy])
        x_min, x_max, y_min, y_max = intrinsics.normalized_bounds()
        self._image_corners = np.array(
            [[x_min, y_min], [x_max, y_min], [x_max, y_max], [x_min, y_max]]
        )
        self._image_corners_list = self._image_corners.tolist()
        self._window_corners = None
        if window is not None:
            lower, upper = window
            self._window_corners = np.array(
                [lower, [upper[0], lower[1]], upper, [lower[0], upper[1]]],
                dtype=float,
            )
            self._window_corners_list = self._window_corners.tolist()
        self.reset()

    def reset(self):
        """Forgets the last region: the next frame is segmented whole."""
        self.box = None  # (x0, y0, x1, y1) of the last region [mask px]
        self.used_box = None  # the box the last frame was found in, or None

    def find(self, image, roll: float, pitch: float):
        """``(status, Outline in V, cut)`` of one frame: the outline is None
        without features; ``cut`` says the level window cut it."""
        found = self._region_in_box(image) if self.box is not None else None
        self.used_box = None if found is None else found[3]
        if found is None:
            found = self._region_in_image(image)
        status, contour, count, _ = found
        self.box = None
        if status is not None:
            return status, None, False
        segmentation = self.segmentation
        if segmentation.subpixel:
            outlined = subpixel_outline(contour, image, segmentation, self._shape)
        else:
            outlined = contour_outline(
                contour,
                self._shape,
                segmentation.downsample,
                segmentation.outline_tolerance,
            )
        if outlined is None:
            return FeatureStatus.LOST, None, False
        status, outline, cut = self._level(outlined, roll, pitch)
        if status.has_features:
            # The box's region passed the checks on the box's mask already.
            if self.used_box is None and contour_quality(contour, count).problem():
                return FeatureStatus.LOST, None, False
            x, y, w, h = cv2.boundingRect(contour)
            self.box = (x, y, x + w, y + h)
        return status, outline, cut

    def _lost(self, count: int, size: int) -> bool:
        d = self.segmentation.downsample
        return count * d**2 < self.min_region_area or count > self.max_coverage * size

    def _region_in_image(self, image):
        """``(status or None, contour, count, None)`` of the whole image."""
        mask = segment_region(image, self.segmentation)
        count = cv2.countNonZero(mask)
        if self._lost(count, mask.size):
            return FeatureStatus.LOST, None, count, None
        contour = largest_contour(mask)
        if contour is None:
            return FeatureStatus.LOST, None, count, None
        return None, contour, count, None

    def roi(self):
        """The region of interest ``(x0, y0, x1, y1)`` around the last
        region [mask px], or None for the whole image."""
        if not self.region_of_interest or self.box is None:
            return None
        height, width = self._shape
        x0, y0, x1, y1 = self.box
        mx = min(max(ROI_MIN_MARGIN, int(ROI_MARGIN * (x1 - x0))), ROI_MAX_MARGIN)
        my = min(max(ROI_MIN_MARGIN, int(ROI_MARGIN * (y1 - y0))), ROI_MAX_MARGIN)
        x0, y0 = max(0, x0 - mx), max(0, y0 - my)
        x1, y1 = min(width, x1 + mx), min(height, y1 + my)
        if (x1 - x0) * (y1 - y0) > ROI_MAX_FRACTION * width * height:
            return None
        return x0, y0, x1, y1

    def _region_in_box(self, image):
        """``(None, contour, count, roi)`` of the region of interest, or
        None when the whole image must be segmented."""
        roi = self.roi()
        if roi is None:
            return None
        x0, y0, x1, y1 = roi
        mask = segment_region(image, self.segmentation, roi)
        count = cv2.countNonZero(mask)
        if self._lost(count, mask.size):
            return None
        contour = largest_contour(mask)
        if contour is None:
            return None
        x, y, w, h = cv2.boundingRect(contour)
        # The zone where the box's mask is the image's: the opening sees
        # opening_size pixels across a cut edge.
        band = self.segmentation.opening_size
        height, width = self._shape
        if (
            (x0 > 0 and x < band)
            or (y0 > 0 and y < band)
            or (x1 < width and x + w > x1 - x0 - band)
            or (y1 < height and y + h > y1 - y0 - band)
        ):
            return None
        if contour_quality(contour, count).problem():
            return None
        return None, contour + np.array([x0, y0], dtype=contour.dtype), count, roi

    def _level(self, outlined, roll, pitch):
        """``(status, Outline in V, cut)`` of a pixel outline."""
        outline_px, touches = outlined
        s_C = (outline_px - self._center) / self._focal
        tilted = roll != 0.0 or pitch != 0.0
        if tilted:
            try:
                s_C = fast_camera_to_level_points(
                    s_C, roll, pitch, min_depth=MIN_LEVEL_RAY_DEPTH
                )
            except ValueError:
                return FeatureStatus.DEGENERATE, None, False
        cut = False
        if self.window is not None:
            lower, upper = self.window
            if tilted and not self.window_in_view(roll, pitch):
                # The tilted image no longer covers the window: its border
                # would be taken for the region's.
                return FeatureStatus.DEGENERATE, None, False
            clipped = fast_clip_polygon_to_box(s_C, lower, upper)
            if clipped.shape[0] < 3:
                return FeatureStatus.LOST, None, False
            cut = clipped.shape[0] != s_C.shape[0] or not _all_close(clipped, s_C)
            touches = touches or cut
            s_C = clipped
        try:
            outline = Outline(s_C)
        except ValueError:
            return FeatureStatus.DEGENERATE, None, False
        status = FeatureStatus.PARTIAL if touches else FeatureStatus.VALID
        return status, outline, cut

    def window_in_view(self, roll: float, pitch: float) -> bool:
        """True when the image, seen from the level camera at this attitude,
        covers the whole level window."""
        # The image corners' rays in V (fast_camera_to_level_points on four
        # points, in scalar arithmetic); one not in front: not in view.
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = level_rotation(
            roll, pitch
        ).tolist()
        corners = []
        for x, y in self._image_corners_list:
            depth = r20 * x + r21 * y + r22
            if not depth > MIN_LEVEL_RAY_DEPTH:
                return False
            corners.append(
                ((r00 * x + r01 * y + r02) / depth, (r10 * x + r11 * y + r12) / depth)
            )
        # Inside a convex quadrilateral: on the same side of every edge.
        edges = [
            (corners[(k + 1) % 4][0] - x, corners[(k + 1) % 4][1] - y)
            for k, (x, y) in enumerate(corners)
        ]
        for px, py in self._window_corners_list:
            cross = [
                ex * (py - y) - ey * (px - x)
                for (ex, ey), (x, y) in zip(edges, corners, strict=True)
            ]
            if not (all(c > 0 for c in cross) or all(c < 0 for c in cross)):
                return False
        return True
