"""The downward camera's image of the ground: a pure renderer.

The camera sits at the body origin, mounted by ``R_BC`` (model/frames.py):
its image top is the drone's forward direction. The ground is the plane
``z = 0`` of W; the contour (a closed polygon on it, see
``vision/contours.py``) bounds the *region* (the sea, or a target), the
rest is *background* (land, or the ground around a target). Both are drawn
in distinct colours with a texture fixed to the ground, so the image moves
as the camera does.

Rendering (:class:`GroundRenderer`, the pure core of
``systems/camera.py``'s ``DownwardCamera``):

1. express the contour in C, clip it to the near plane ``Z >= near``
   (Sutherland-Hodgman, model/clipping.py, so points behind a tilted camera
   never fold back), project it with the true intrinsics and clip it to the
   image (plus a margin) in pixels (vision/projection.py);
2. fill it with ``cv2.fillPoly`` at ``supersampling^2`` sub-pixel offsets
   and add the fills: an anti-aliased coverage whose edge is within about
   ``0.5 / supersampling`` px of the true one;
3. with ``texture`` on, warp two seeded, periodic texture tiles onto the
   image through the ground-to-image homography and blend them by the
   coverage; with it off (the closed loops' fast path), blend the two flat
   colours by the coverage, in 8-bit arithmetic;
4. optionally blur (Gaussian, ``blur_sigma``) and add Gaussian noise seeded
   by ``(seed, frame index)``, so a seed reproduces every frame exactly
   (the fast path takes each frame's noise at a seeded offset in one
   precomputed noise field).

The extractor needs the region's pixels, not a photograph: the fast path
gives it the same features (tests/test_camera.py compares the two) at a
fraction of the cost (bench/loop_bench.py).

Pixel coordinates are continuous, with pixel ``(i, j)`` covering ``[i, i+1)
x [j, j+1)`` (as ``CameraIntrinsics.normalized_bounds``); OpenCV's integer
coordinates are pixel centres, ``u_cv = u - 0.5``.
"""

import dataclasses
import math

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from model._validation import require
from model.camera import CameraIntrinsics
from model.frames import R_BC
from vision.projection import (
    _boundary_box,
    _inset_polygon,
    _sample_offsets,
    project_ground_polygon,
)

__all__ = [
    "SEA_RGB",
    "SAND_RGB",
    "TARGET_RGB",
    "GRASS_RGB",
    "DownwardCameraConfig",
    "project_ground_polygon",
    "GroundRenderer",
]

# Colours [R, G, B] of the coastline (sea region, sand background) and of a
# deformable target (a dark-blue slick on grass). The extractor's default
# segmentation (blue minus red) separates both pairs.
SEA_RGB = [30, 95, 150]
SAND_RGB = [194, 178, 128]
TARGET_RGB = [40, 50, 160]
GRASS_RGB = [95, 130, 60]

_ROTATION_BC = RotationMatrix(R_BC)


def _is_rgb(value) -> bool:
    return len(value) == 3 and all(int(v) == v and 0 <= v <= 255 for v in value)


@dataclasses.dataclass
class DownwardCameraConfig:
    """The camera's optics, frame rate and rendering.

    Raises ``ValueError`` naming the field for an invalid value.
    """

    intrinsics: CameraIntrinsics = dataclasses.field(
        default_factory=CameraIntrinsics
    )  # the true intrinsics and image size
    frame_rate: float = 30.0  # [Hz]
    region_rgb: list[int] = dataclasses.field(
        default_factory=lambda: list(SEA_RGB)
    )  # inside the contour [0-255]
    background_rgb: list[int] = dataclasses.field(
        default_factory=lambda: list(SAND_RGB)
    )  # outside the contour [0-255]
    texture_contrast: float = 0.2  # peak relative brightness change [fraction]
    texture_scale: float = 1.0  # size of the ground texture's blobs [m]
    noise_std: float = 0.0  # sensor noise, standard deviation [0-255 levels]
    blur_sigma: float = 0.0  # Gaussian blur, 0 for none [px]
    supersampling: int = 4  # fill resolution factor for anti-aliasing [-]
    # The ground's texture (True), or flat region and background colours
    # (False: the fast path, for the control loop).
    texture: bool = True
    near_distance: float = 0.05  # near clipping plane along the optical axis [m]
    seed: int = 0  # seeds the textures and the noise

    def __post_init__(self):
        owner = "DownwardCameraConfig"
        require(
            isinstance(self.intrinsics, CameraIntrinsics),
            owner,
            "intrinsics",
            type(self.intrinsics).__name__,
            "a CameraIntrinsics",
        )
        for name in ("region_rgb", "background_rgb"):
            value = getattr(self, name)
            require(_is_rgb(value), owner, name, value, "three integers in [0, 255]")
        for name in ("frame_rate", "texture_scale", "near_distance"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, owner, name, value, "positive")
        for name in ("noise_std", "blur_sigma"):
            value = getattr(self, name)
            require(
                math.isfinite(value) and value >= 0, owner, name, value, "non-negative"
            )
        require(
            0 <= self.texture_contrast < 1,
            owner,
            "texture_contrast",
            self.texture_contrast,
            "in [0, 1)",
        )
        require(
            isinstance(self.texture, bool), owner, "texture", self.texture, "a bool"
        )
        require(
            int(self.supersampling) == self.supersampling
            and 1 <= self.supersampling <= 8,
            owner,
            "supersampling",
            self.supersampling,
            "an integer in [1, 8]",
        )


def _periodic_noise_tile(rng, size: int, blob_texels: float):
    """A ``(size, size)`` float32 tile of smooth noise in ``[-1, 1]`` that
    repeats seamlessly (low-pass filtered in the Fourier domain)."""
    white = rng.standard_normal((size, size))
    frequency = np.fft.fftfreq(size)
    f2 = frequency[:, None] ** 2 + frequency[None, :] ** 2
    smooth = np.real(
        np.fft.ifft2(np.fft.fft2(white) * np.exp(-2 * (np.pi * blob_texels) ** 2 * f2))
    )
    return (smooth / np.max(np.abs(smooth))).astype(np.float32)


class GroundRenderer:
    """Renders what the downward camera sees.

    Args:
        config: the :class:`DownwardCameraConfig` (copied).
    """

    # Texels across one blob of the texture, and across the repeating tile.
    _TEXELS_PER_BLOB = 6.0
    _TILE_TEXELS = 256
    # Margin of the fast path's noise field around the image [px].
    _NOISE_MARGIN = 64

    def __init__(self, config: DownwardCameraConfig | None = None):
        self.config = dataclasses.replace(config or DownwardCameraConfig())
        intrinsics = self.config.intrinsics
        self._noise_field = None
        if not self.config.texture and self.config.noise_std > 0:
            m = self._NOISE_MARGIN
            noise = self.config.noise_std * np.random.default_rng(
                [self.config.seed, 2]
            ).standard_normal((intrinsics.height + m, intrinsics.width + m, 3))
            noise = np.round(noise)
            # Its positive and negative parts as RGBA (alpha untouched): a
            # saturating add of one and subtract of the other is
            # clip(rgb + noise, 0, 255), as only one of the two is non-zero.
            self._noise_field = tuple(
                np.concatenate(
                    [np.clip(sign * noise, 0, 255), np.zeros((*noise.shape[:2], 1))],
                    axis=2,
                ).astype(np.uint8)
                for sign in (1.0, -1.0)
            )
        # The flat colours as a lookup table from the 8-bit coverage to an
        # RGBA pixel (its four bytes as one int32, so one single-channel
        # lookup makes the image), each entry rounded as an 8-bit blend.
        ramp = np.arange(256, dtype=np.uint8)[None, :]
        colours = np.empty((256, 4), np.uint8)
        for k, (b, r) in enumerate(
            zip(self.config.background_rgb, self.config.region_rgb, strict=True)
        ):
            colours[:, k] = cv2.addWeighted(ramp, (r - b) / 255.0, ramp, 0.0, float(b))
        colours[:, 3] = 255
        self._flat_colours = colours.view(np.int32).reshape(1, 256)
        # The texture's two tiles, made on the first textured render (the
        # flat path needs none).
        self._tiles = None
        self._texel_size = self.config.texture_scale / self._TEXELS_PER_BLOB  # [m]
        self._contrast = np.float32(self.config.texture_contrast)

    def frame_index(self, t: float) -> int:
        """The index of the frame taken at time ``t`` [s] (seeds its noise)."""
        return int(round(t * self.config.frame_rate))

    def region_coverage(self, X_WC: RigidTransform, p_WP):
        """The ``(h, w)`` float32 fraction of each pixel inside the polygon."""
        return self._coverage(X_WC, p_WP).astype(np.float32) * np.float32(1.0 / 255.0)

    def _coverage(self, X_WC: RigidTransform, p_WP):
        """The coverage as ``(h, w)`` uint8, 255 for a pixel inside.

        ``supersampling`` ``s`` takes ``s x s`` samples a pixel: the polygon
        filled at the image's resolution ``s^2`` times, each shifted by a
        sub-pixel offset, and the fills added (each sample weighs 16/256).
        A fill sets every pixel the boundary touches, so each is inset by
        half a pixel first. The samples are filled and added only in the
        box around the boundary's edges in the image; elsewhere they all
        agree, and one fill gives their saturated sum.
        """
        intrinsics = self.config.intrinsics
        s = self.config.supersampling
        uv = project_ground_polygon(
            intrinsics, X_WC, p_WP, self.config.near_distance, margin=4.0
        )
        shape = (intrinsics.height, intrinsics.width)
        coverage = np.zeros(shape, np.uint8)
        if uv.shape[0] < 3:
            return coverage
        # OpenCV's integer pixel coordinates are the pixels' centres.
        inset = _inset_polygon(uv, 0.5) - 0.5
        weight = 256 // (s * s)
        # Every sample's polygon in OpenCV's fixed point (4 fractional bits).
        samples = np.round((inset + _sample_offsets(s)) * 16.0).astype(np.int32)
        # Away from the boundary every sample agrees (all 255 or all 0, as
        # the sum saturates): one fill there, the samples' sum only in the
        # box around the boundary's edges inside the image.
        box = _boundary_box(uv, shape, margin=4.0)
        if box is None:
            rows, columns = slice(0, shape[0]), slice(0, shape[1])
        else:
            cv2.fillPoly(coverage, [samples[0]], 255, lineType=cv2.LINE_8, shift=4)
            (x0, y0), (x1, y1) = box
            rows, columns = slice(y0, y1), slice(x0, x1)
            samples -= np.array([16 * x0, 16 * y0], np.int32)
        # Summed in a contiguous buffer, then written into the box.
        total = np.zeros(
            (rows.stop - rows.start, columns.stop - columns.start), np.uint8
        )
        sample = np.empty_like(total)
        for points in samples:
            sample[:] = 0
            cv2.fillPoly(sample, [points], weight, lineType=cv2.LINE_8, shift=4)
            cv2.add(total, sample, dst=total)
        coverage[rows, columns] = total
        return coverage

    def _texture(self, X_WC: RigidTransform):
        """``(h, w, 2)`` texture values of the ground seen at each pixel."""
        intrinsics = self.config.intrinsics
        R_CW = X_WC.rotation().inverse().matrix()
        p_CW_C = -R_CW @ X_WC.translation()
        # Ground (X, Y, 1) -> image, and texel -> ground, and OpenCV pixel
        # centres -> continuous pixels.
        H_image_ground = intrinsics.camera_matrix() @ np.column_stack(
            [R_CW[:, 0], R_CW[:, 1], p_CW_C]
        )
        ground_from_texel = np.diag([self._texel_size, self._texel_size, 1.0])
        continuous_from_cv = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1.0]])
        H_texel_from_cv = np.linalg.solve(
            H_image_ground @ ground_from_texel, continuous_from_cv
        )
        if self._tiles is None:
            rng = np.random.default_rng([self.config.seed, 0])
            self._tiles = np.stack(
                [
                    _periodic_noise_tile(rng, self._TILE_TEXELS, self._TEXELS_PER_BLOB)
                    for _ in range(2)
                ],
                axis=-1,
            )
        return cv2.warpPerspective(
            self._tiles,
            H_texel_from_cv,
            (intrinsics.width, intrinsics.height),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_WRAP,
        )

    def render(self, X_WB: RigidTransform, p_WP, t: float = 0.0, out=None):
        """The ``(h, w, 4)`` uint8 RGBA image at time ``t``.

        Args:
            X_WB: the body pose; the camera is at its origin, ``R_BC``.
            p_WP: ``(M, 3)`` contour vertices on the ground in W [m].
            t: time [s], which picks the frame's noise.
            out: an ``(h, w, 4)`` C-contiguous uint8 array to render into
                (returned), or None for a new one.

        Raises:
            ValueError: if ``out`` is not such an array.
        """
        intrinsics = self.config.intrinsics
        shape = (intrinsics.height, intrinsics.width, 4)
        if out is not None and not (
            isinstance(out, np.ndarray)
            and out.shape == shape
            and out.dtype == np.uint8
            and out.flags.c_contiguous
            and out.flags.writeable
        ):
            raise ValueError(
                f"out must be a writeable C-contiguous uint8 array of shape "
                f"{shape}, got {getattr(out, 'shape', type(out).__name__)}"
            )
        X_WC = RigidTransform(
            X_WB.rotation().multiply(_ROTATION_BC), X_WB.translation()
        )
        if not self.config.texture:
            return self._render_flat(X_WC, p_WP, t, out)
        coverage = self.region_coverage(X_WC, p_WP)
        texture = self._texture(X_WC)
        # Per channel k: background_k (1 + c T_b)(1 - a) + region_k (1 + c T_r) a.
        background = (1.0 + self._contrast * texture[..., 1]) * (1.0 - coverage)
        region = (1.0 + self._contrast * texture[..., 0]) * coverage
        rgb = cv2.merge(
            [
                cv2.addWeighted(background, b, region, r, 0.0)
                for b, r in zip(
                    self.config.background_rgb, self.config.region_rgb, strict=True
                )
            ]
        )
        if self.config.blur_sigma > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), self.config.blur_sigma)
        if self.config.noise_std > 0:
            rng = np.random.default_rng([self.config.seed, 1, self.frame_index(t)])
            rgb += np.float32(self.config.noise_std) * rng.standard_normal(
                rgb.shape, dtype=np.float32
            )
        # Round and saturate to [0, 255]; alpha is opaque.
        rgb = cv2.convertScaleAbs(cv2.max(rgb, 0.0))
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2RGBA, dst=out)

    def _render_flat(self, X_WC: RigidTransform, p_WP, t: float, out=None):
        """The fast path: flat colours by the coverage, 8-bit: a lookup
        table from coverage to RGBA, then blur and noise in saturating
        8-bit arithmetic (into ``out`` when given)."""
        coverage = self._coverage(X_WC, p_WP)
        height, width = coverage.shape
        blur = self.config.blur_sigma > 0
        pixels = None if out is None or blur else out.view(np.int32)[..., 0]
        rgba = cv2.LUT(coverage, self._flat_colours, dst=pixels).view(np.uint8)
        rgba = rgba.reshape(height, width, 4)
        if blur:
            # The alpha channel is 255 everywhere, and stays so blurred.
            rgba = cv2.GaussianBlur(rgba, (0, 0), self.config.blur_sigma, dst=out)
        if self._noise_field is not None:
            dy, dx = np.random.default_rng(
                [self.config.seed, 1, self.frame_index(t)]
            ).integers(0, self._NOISE_MARGIN + 1, size=2)
            positive, negative = (
                field[dy : dy + height, dx : dx + width] for field in self._noise_field
            )
            cv2.add(rgba, positive, dst=rgba)
            cv2.subtract(rgba, negative, dst=rgba)
        return rgba if out is None else out
