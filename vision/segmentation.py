"""Segmentation: the tracked region told from the background, with OpenCV.

The image is averaged down to ``1/downsample`` resolution (``INTER_AREA``),
each pixel is scored by ``channel_plus - channel_minus`` (saturating), the
score is thresholded and the mask opened morphologically.
"""

import dataclasses
import functools
import math

import cv2
import numpy as np
from pydrake.systems.sensors import ImageRgba8U

from model._validation import require
from model.camera import CameraIntrinsics

__all__ = ["SegmentationConfig", "as_rgb_image", "segment_region"]


@dataclasses.dataclass
class SegmentationConfig:
    """How the tracked region is told from the background.

    The region is where ``image[channel_plus] - image[channel_minus] >
    threshold``; the defaults (blue minus red) separate the camera's sea
    from sand and its target from grass.

    Raises ``ValueError`` naming the field for an invalid value.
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
            value = getattr(self, name)
            require(value in (0, 1, 2), owner, name, value, "0, 1 or 2")
        require(
            self.channel_plus != self.channel_minus,
            owner,
            "channel_minus",
            self.channel_minus,
            "different from channel_plus",
        )
        require(
            int(self.threshold) == self.threshold and 0 <= self.threshold < 255,
            owner,
            "threshold",
            self.threshold,
            "an integer in [0, 255)",
        )
        require(
            math.isfinite(self.outline_tolerance) and self.outline_tolerance >= 0,
            owner,
            "outline_tolerance",
            self.outline_tolerance,
            "non-negative",
        )
        for name in ("downsample", "opening_size"):
            value = getattr(self, name)
            require(
                int(value) == value and 1 <= value <= 16,
                owner,
                name,
                value,
                "an integer in [1, 16]",
            )


def as_rgb_image(image, intrinsics: CameraIntrinsics):
    """The image as an ``(h, w, 3 or 4)`` uint8 array, or a clear error.

    Args:
        image: an ``ImageRgba8U`` or an ``(h, w, 3|4)`` uint8 RGB(A) array.
        intrinsics: the intrinsics whose image size the image must have.

    Raises:
        TypeError: if ``image`` is neither an ``ImageRgba8U`` nor an array.
        ValueError: if it is empty, not uint8 RGB(A) or of the wrong size.
    """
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


@functools.lru_cache(maxsize=16)
def _square_kernel(size: int) -> np.ndarray:
    """The ``(size, size)`` opening kernel of ones (read-only, shared)."""
    kernel = np.ones((size, size), np.uint8)
    kernel.flags.writeable = False
    return kernel


def segment_region(image, segmentation: SegmentationConfig):
    """The region's binary mask at ``1/downsample`` resolution.

    Args:
        image: an ``(h, w, 3|4)`` uint8 RGB(A) array.
        segmentation: the :class:`SegmentationConfig`.

    Returns:
        An ``(h // downsample, w // downsample)`` uint8 mask, 255 inside the
        region and 0 outside.
    """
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
        kernel = _square_kernel(segmentation.opening_size)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    return mask
