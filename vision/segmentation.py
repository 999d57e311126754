"""Segmentation: the tracked region told from the background, with OpenCV.

The image is averaged down to ``1/downsample`` resolution (``INTER_AREA``),
each pixel is scored by ``channel_plus - channel_minus`` (saturating), the
score is thresholded and the mask opened morphologically.

For the default ``downsample`` 2 on an RGBA image the first three steps
run as one compiled pass (:func:`_scored_mask_2x2`): each 2 x 2 block's
two channels are summed in packed 16-bit lanes of its pixels' 32-bit
words and rounded as OpenCV's ``INTER_AREA`` does at a factor of 2,
``(sum + 2) >> 2``; the mask is OpenCV's to the bit
(tests/test_compiled_kernels.py), at a third of its time.
"""

import dataclasses
import functools
import math

import cv2
import numpy as np
from pydrake.systems.sensors import ImageRgba8U

from model._jit import njit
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
    # The outline: edges between pixels (vision/outline.py), one edge point
    # every outline_spacing rows or columns [seg. px]; or, with subpixel
    # false, the pixel contour's approxPolyDP vertices at outline_tolerance
    # (0 for all of them) [seg. px].
    subpixel: bool = True
    outline_spacing: int = 2
    outline_tolerance: float = 1.0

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
            isinstance(self.subpixel, bool),
            owner,
            "subpixel",
            self.subpixel,
            "true or false",
        )
        require(
            math.isfinite(self.outline_tolerance) and self.outline_tolerance >= 0,
            owner,
            "outline_tolerance",
            self.outline_tolerance,
            "non-negative",
        )
        for name in ("downsample", "opening_size", "outline_spacing"):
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


@njit
def _scored_mask_2x2(pixels, y0, y1, x0, x1, plus, minus, threshold):
    """The thresholded score of ``pixels[y0:y1, x0:x1]`` (RGBA as
    little-endian 32-bit words, even spans) averaged over 2 x 2 blocks:
    255 where ``avg(plus) - avg(minus) > threshold``, else 0."""
    height, width = (y1 - y0) // 2, (x1 - x0) // 2
    mask = np.empty((height, width), np.uint8)
    lanes, half = np.uint32(0x00FF00FF), np.uint32(0x00020002)
    byte = np.uint32(0xFF)
    # Channels 0 and 2 sum in the even word, 1 and 3 in the odd one, each
    # in its 16-bit lane; the shift also divides by 4.
    shift_plus = np.uint32(16 * (plus // 2) + 2)
    shift_minus = np.uint32(16 * (minus // 2) + 2)
    odd_plus, odd_minus = plus % 2 == 1, minus % 2 == 1
    for i in range(height):
        top = pixels[y0 + 2 * i, x0:x1]
        bottom = pixels[y0 + 2 * i + 1, x0:x1]
        for j in range(width):
            a, b = top[2 * j], top[2 * j + 1]
            c, d = bottom[2 * j], bottom[2 * j + 1]
            even = (a & lanes) + (b & lanes) + (c & lanes) + (d & lanes) + half
            odd = (
                ((a >> 8) & lanes)
                + ((b >> 8) & lanes)
                + ((c >> 8) & lanes)
                + ((d >> 8) & lanes)
                + half
            )
            p = ((odd if odd_plus else even) >> shift_plus) & byte
            m = ((odd if odd_minus else even) >> shift_minus) & byte
            mask[i, j] = 255 if np.int32(p) - np.int32(m) > threshold else 0
    return mask


def _compiled_pixels(image, segmentation: SegmentationConfig):
    """The image as ``(h, w)`` 32-bit words when the compiled pass applies
    (RGBA, C-contiguous, even size, downsample 2, little-endian), else
    None."""
    if (
        segmentation.downsample != 2
        or not np.little_endian
        or image.shape[2] != 4
        or image.shape[0] % 2
        or image.shape[1] % 2
        or not image.flags.c_contiguous
    ):
        return None
    return image.view(np.uint32)[..., 0]


def _opencv_scored_mask(image, segmentation: SegmentationConfig):
    """The thresholded score at ``1/downsample`` resolution, by OpenCV."""
    d = segmentation.downsample
    if d > 1:
        size = (image.shape[1] // d, image.shape[0] // d)
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    score = cv2.subtract(
        cv2.extractChannel(image, segmentation.channel_plus),
        cv2.extractChannel(image, segmentation.channel_minus),
    )
    _, mask = cv2.threshold(score, segmentation.threshold, 255, cv2.THRESH_BINARY)
    return mask


def segment_region(image, segmentation: SegmentationConfig, box=None):
    """The region's binary mask at ``1/downsample`` resolution.

    Args:
        image: an ``(h, w, 3|4)`` uint8 RGB(A) array.
        segmentation: the :class:`SegmentationConfig`.
        box: ``(x0, y0, x1, y1)`` in mask pixels to segment only that part
            of the image (``image[d y0 : d y1, d x0 : d x1]``), or None.

    Returns:
        An ``(h // downsample, w // downsample)`` uint8 mask (of the box's
        size with a box), 255 inside the region and 0 outside.
    """
    pixels = _compiled_pixels(image, segmentation)
    if pixels is None:
        if box is not None:
            d, (x0, y0, x1, y1) = segmentation.downsample, box
            image = image[d * y0 : d * y1, d * x0 : d * x1]
        mask = _opencv_scored_mask(image, segmentation)
    else:
        x0, y0, x1, y1 = box or (0, 0, image.shape[1] // 2, image.shape[0] // 2)
        mask = _scored_mask_2x2(
            pixels,
            2 * y0,
            2 * y1,
            2 * x0,
            2 * x1,
            segmentation.channel_plus,
            segmentation.channel_minus,
            segmentation.threshold,
        )
    if segmentation.opening_size > 1:
        kernel = _square_kernel(segmentation.opening_size)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    return mask
