"""The sub-pixel outline (vision/outline.py): the compiled kernel against
its numpy form to the bit, its edge points against the true contour's
projection, and its continuity under a shift of a fraction of a pixel.
"""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from model.frames import R_BC
from vision.contours import CoastlineConfig, contour_at, deformable_target_preset
from vision.outline import (
    _subpixel_points,
    contour_outline,
    largest_contour,
    subpixel_outline,
)
from vision.projection import project_ground_polygon
from vision.rendering import DownwardCameraConfig, GroundRenderer
from vision.segmentation import SegmentationConfig, segment_region
from vision.tracking import ContourFeatureTracker, ExtractorConfig


def _numpy_subpixel_points(contour, pixels, segmentation, shape):
    """_subpixel_points in numpy: runs by np.arange, scores as block sums,
    the choices as masks."""
    d = segmentation.downsample
    height, width = shape
    a = contour.astype(np.int64)
    b = np.roll(a, -1, axis=0)
    steps = np.maximum(np.abs(b - a).max(axis=1), 1)
    dense = np.concatenate(
        [
            a[k] + np.sign(b[k] - a[k]) * np.arange(steps[k])[:, None]
            for k in range(len(a))
        ]
    )
    x, y = dense[:, 0], dense[:, 1]
    after, before = np.roll(dense, -1, axis=0), np.roll(dense, 1, axis=0)
    twice_area = np.sum(x * after[:, 1] - after[:, 0] * y)
    orientation = 1 if twice_area >= 0 else -1
    nx = orientation * (after[:, 1] - before[:, 1])
    ny = -orientation * (after[:, 0] - before[:, 0])
    use_x = (np.abs(nx) >= np.abs(ny)) & (nx != 0)
    sx = np.where(use_x, np.sign(nx), 0)
    sy = np.where(~use_x & (ny != 0), np.sign(ny), 0)
    qx, qy = x + sx, y + sy
    border = ((sx != 0) | (sy != 0)) & (
        (qx < 0) | (qy < 0) | (qx >= width) | (qy >= height)
    )
    score = pixels[..., segmentation.channel_plus].astype(np.int64) - pixels[
        ..., segmentation.channel_minus
    ].astype(np.int64)
    blocks = score[: d * height, : d * width].reshape(height, d, width, d).sum((1, 3))
    inside = blocks[y, x] / (d * d)
    outside = blocks[np.clip(qy, 0, height - 1), np.clip(qx, 0, width - 1)] / (d * d)
    level = segmentation.threshold + 0.5
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(
            inside > outside,
            np.minimum(np.maximum((inside - level) / (inside - outside), 0.0), 1.0),
            0.5,
        )
    t = np.where((sx == 0) & (sy == 0), 0.0, t)
    points = np.column_stack([d * (x + 0.5 + t * sx), d * (y + 0.5 + t * sy)])
    edge_x = np.where(x == 0, 0.0, d * np.where(x == width - 1, x + 1.0, x + 0.5))
    edge_y = np.where(y == 0, 0.0, d * np.where(y == height - 1, y + 1.0, y + 0.5))
    points[border] = np.column_stack([edge_x, edge_y])[border]
    on_grid = np.where(sx != 0, y % segmentation.outline_spacing == 0, False) | (
        (sx == 0) & (x % segmentation.outline_spacing == 0)
    )
    corner = ((x == 0) | (x == width - 1)) & ((y == 0) | (y == height - 1))
    inner = np.roll(border, 1) & np.roll(border, -1)
    keep = np.where(border, corner | ~inner, on_grid)
    return points if keep.sum() < 3 else points[keep]


def _frames(scene, count):
    """``(image, contour in W, X_WC, renderer)`` of a scene from a drone."""
    if scene == "coastline":
        config = DownwardCameraConfig()
        source = CoastlineConfig(seed=2)
    else:
        config = DownwardCameraConfig(region_rgb=[40, 90, 200])
        source = deformable_target_preset("wobbling_amoeba")
    renderer = GroundRenderer(config)
    rng = np.random.default_rng(5)
    for k in range(count):
        t = 0.5 * k
        X_WB = RigidTransform(
            RotationMatrix.MakeZRotation(rng.uniform(-1, 1))
            @ RotationMatrix.MakeXRotation(rng.normal(0, 0.05)),
            [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(12, 16)],
        )
        X_WC = RigidTransform(
            X_WB.rotation().multiply(RotationMatrix(R_BC)), X_WB.translation()
        )
        p_WP = contour_at(source, t)[0]
        yield renderer.render(X_WB, p_WP, t), p_WP, X_WC, renderer


@pytest.mark.parametrize(
    "spacing, downsample, channels",
    [(1, 2, 4), (2, 2, 4), (5, 2, 4), (2, 1, 3), (3, 3, 3)],
)
@pytest.mark.parametrize("scene", ["coastline", "target"])
def test_the_kernel_is_its_numpy_form_to_the_bit(scene, spacing, downsample, channels):
    segmentation = SegmentationConfig(outline_spacing=spacing, downsample=downsample)
    for image, *_ in _frames(scene, 6):
        image = np.ascontiguousarray(image[..., :channels])
        mask = segment_region(image, segmentation)
        contour = largest_contour(mask)[:, 0, :]
        fast = _subpixel_points(
            np.ascontiguousarray(contour),
            image,
            downsample,
            segmentation.channel_plus,
            segmentation.channel_minus,
            segmentation.threshold + 0.5,
            *mask.shape,
            spacing,
        )
        assert fast.shape[0] >= 3
        assert np.array_equal(
            fast, _numpy_subpixel_points(contour, image, segmentation, mask.shape)
        )


def _distances_to_polygon(points, polygon):
    """Each point's distance to the closed polygon's edges."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    ab = b - a
    t = np.clip(
        np.einsum("pkd,kd->pk", points[:, None, :] - a[None], ab)
        / np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-300),
        0.0,
        1.0,
    )
    nearest = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1)


@pytest.mark.parametrize("scene", ["coastline", "target"])
def test_edge_points_lie_on_the_projected_contour(scene):
    # The anti-aliased edge's threshold crossing, against the contour's exact
    # projection: 0.15-0.2 px off on average (measured; the threshold sits
    # off the two colours' midpoint by 0.07 of a mask pixel), where the
    # pixel outline (miter-corrected pixel centres, approxPolyDP) is off by
    # 0.7 px.
    segmentation = SegmentationConfig()
    errors, pixel_errors = [], []
    for image, p_WP, X_WC, renderer in _frames(scene, 6):
        uv = project_ground_polygon(renderer.config.intrinsics, X_WC, p_WP, 0.05)
        mask = segment_region(image, segmentation)
        contour = largest_contour(mask)
        points, _ = subpixel_outline(contour, image, segmentation, mask.shape)
        h, w = image.shape[:2]
        interior = (
            (points[:, 0] > 1) & (points[:, 0] < w - 1)
            & (points[:, 1] > 1) & (points[:, 1] < h - 1)
        )  # fmt: skip
        errors.append(_distances_to_polygon(points[interior], uv))
        outline, _ = contour_outline(
            contour, mask.shape, 2, segmentation.outline_tolerance
        )
        inner = (
            (outline[:, 0] > 1) & (outline[:, 0] < w - 1)
            & (outline[:, 1] > 1) & (outline[:, 1] < h - 1)
        )  # fmt: skip
        pixel_errors.append(_distances_to_polygon(outline[inner], uv))
    errors, pixel_errors = np.concatenate(errors), np.concatenate(pixel_errors)
    assert errors.size > 200
    assert np.mean(errors) < 0.25 and np.percentile(errors, 99) < 0.7
    assert np.mean(errors) < 0.4 * np.mean(pixel_errors)


def _states(scene, shift, subpixel):
    """The tracker's states on frames of ``scene`` whose camera is moved
    ``shift`` metres along x (about ``shift fx / Z`` px)."""
    segmentation = SegmentationConfig(subpixel=subpixel)
    tracker = ContourFeatureTracker(ExtractorConfig(segmentation=segmentation))
    states = []
    for image, p_WP, X_WC, renderer in _frames(scene, 1):
        for k in range(12):
            X = RigidTransform(
                X_WC.rotation(), X_WC.translation() + [0.02 * k + shift, 0.0, 0.0]
            )
            X_WB = RigidTransform(
                X.rotation().multiply(RotationMatrix(R_BC).inverse()), X.translation()
            )
            image = renderer.render(X_WB, p_WP, 0.0)
            altitude = X.translation()[2]
            frame = tracker.process(image, roll=0.0, pitch=0.0, altitude=altitude)
            states.append(frame.state)
    return np.array(states)


@pytest.mark.parametrize("scene", ["coastline", "target"])
def test_a_hundredth_of_a_pixel_moves_the_state_by_about_that(scene):
    # 1 mm at 12-16 m is 0.016-0.021 px: the sub-pixel state moves by
    # about that (measured: the centroid at most 0.03-0.04 px, the area
    # 0.02-0.1 %), the pixel outline's by 3-5 times more.
    fx = DownwardCameraConfig().intrinsics.fx
    largest = {}
    for subpixel in (True, False):
        base = _states(scene, 0.0, subpixel)
        moved = _states(scene, 0.001, subpixel)
        assert np.all(np.isfinite(base)) and np.all(np.isfinite(moved))
        largest[subpixel] = (
            np.max(np.abs(moved[:, :2] - base[:, :2])) * fx,
            np.max(np.abs(np.expm1(moved[:, 2] - base[:, 2]))),
        )
    (centroid, area), (pixel_centroid, pixel_area) = largest[True], largest[False]
    assert centroid < 0.06 and area < 2e-3
    assert centroid < 0.5 * pixel_centroid and area < 0.5 * pixel_area
