"""Whether a segmented region is credible enough to give features.

The tracker (vision/tracking.py) takes the largest region of the
segmentation mask as the target. Two cases give a polygon whose features
are wrong although the pipeline finds one:

- **a tiny region**: its outline is quantised to the mask's pixels, so a
  region a few mask pixels across has an area off by tens of percent
  (measured: 17 % at 11 px, 6 % at 16 px, 3 % at 32 px for a square at
  ``downsample = 2``);
- **clutter**: pixel noise (or many small regions) fills the mask with
  region-coloured pixels, and the largest connected region is a chance
  blob among them.

:func:`region_quality` measures both on the mask and
:meth:`RegionQuality.problem` says which, if either, applies: the tracker
then reports the frame ``LOST``.
"""

import dataclasses

import cv2

from vision.outline import largest_contour
from vision.segmentation import SegmentationConfig, segment_region

__all__ = [
    "MIN_REGION_WIDTH",
    "MAX_CLUTTER",
    "RegionQuality",
    "contour_quality",
    "region_quality",
]

# The region's narrowest extent, the short side of its minimum-area
# rectangle, must reach this [segmentation px]: one pixel of quantisation
# is then at most an eighth of it (area errors below 7 % measured).
MIN_REGION_WIDTH = 8.0

# Region-coloured pixels outside the region, per pixel inside it, above
# which the region is not the mask's dominant part [-]. A clean frame
# measures 0; half the pixels replaced by noise measures 9 to 20.
MAX_CLUTTER = 1.0


@dataclasses.dataclass
class RegionQuality:
    """The measures of the mask's largest region (segmentation pixels)."""

    width: float  # pixels across the region's minimum-area rectangle [seg. px]
    region_pixels: float  # about the pixels of the region [seg. px]
    mask_pixels: int  # region-coloured pixels in the whole mask [seg. px]

    @property
    def clutter(self) -> float:
        """Mask pixels outside the region per pixel inside it [-]."""
        outside = max(self.mask_pixels - self.region_pixels, 0.0)
        return outside / self.region_pixels if self.region_pixels > 0 else 0.0

    def problem(self) -> str | None:
        """Why the region gives no features, or None if it may."""
        if self.width < MIN_REGION_WIDTH:
            return (
                f"the region is {self.width:.1f} segmentation px across, below "
                f"MIN_REGION_WIDTH = {MIN_REGION_WIDTH}"
            )
        if self.clutter > MAX_CLUTTER:
            return (
                f"the mask holds {self.clutter:.1f} region-coloured pixels "
                f"outside the region per pixel inside, above MAX_CLUTTER = "
                f"{MAX_CLUTTER}"
            )
        return None


def region_quality(image, segmentation: SegmentationConfig) -> RegionQuality:
    """Measures the largest region of the image's segmentation mask.

    The region is the one vision/outline.py outlines (the largest outer
    contour). Its width counts pixels across its minimum-area rectangle
    (the rectangle through the boundary pixels' centres, plus one); its
    pixel count is about the area that contour encloses plus half its
    length and one (Pick's theorem), so a clean region measures no
    clutter.

    Args:
        image: an ``(h, w, 3|4)`` uint8 RGB(A) array.
        segmentation: the :class:`SegmentationConfig` the tracker uses.

    Returns:
        The :class:`RegionQuality`; all zero for an empty mask.
    """
    mask = segment_region(image, segmentation)
    return contour_quality(largest_contour(mask), cv2.countNonZero(mask))


def contour_quality(contour, mask_pixels: int) -> RegionQuality:
    """:func:`region_quality` of a mask whose largest contour
    (``vision.outline.largest_contour``) and nonzero count are known.

    Args:
        contour: the mask's largest outer contour, or None for none.
        mask_pixels: the mask's nonzero pixels.

    Returns:
        The :class:`RegionQuality`; all zero without a contour.
    """
    if contour is None:
        return RegionQuality(width=0.0, region_pixels=0.0, mask_pixels=0)
    (_, _), (side_a, side_b), _ = cv2.minAreaRect(contour)
    region_pixels = (
        cv2.contourArea(contour) + 0.5 * cv2.arcLength(contour, closed=True) + 1.0
    )
    return RegionQuality(
        width=float(min(side_a, side_b)) + 1.0,
        region_pixels=float(region_pixels),
        mask_pixels=int(mask_pixels),
    )
