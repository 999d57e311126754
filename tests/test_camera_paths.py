"""The closed loops' flat-colour camera gives the textured camera's state.

The flat path (``DownwardCameraConfig.texture = False``) renders the region
and the ground in flat colours blended by the pixel coverage; the textured
path warps the ground texture under them. On the same frames the extractor
must find the same polygon state: the centroid within 0.5 px, the area
within 1 %, the angle within 0.2 degrees. The coverage both share, summed
near the boundary only, is the sum of every sample's fill to the bit.
"""

import dataclasses
import math

import cv2
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from diagrams.scenarios import COASTLINE_WINDOW_INSET
from model.frames import R_BC
from vision.contours import CoastlineConfig, contour_at, deformable_target_preset
from vision.projection import _boundary_box, _inset_polygon, project_ground_polygon
from vision.rendering import (
    GRASS_RGB,
    TARGET_RGB,
    DownwardCameraConfig,
    GroundRenderer,
)
from vision.tracking import ContourFeatureTracker, ExtractorConfig


def _frames(scene):
    """``(config, extractor, [(X_WB, contour, t, roll, pitch, altitude)])``."""
    if scene == "coastline":
        contour = CoastlineConfig(seed=1)
        camera = DownwardCameraConfig(noise_std=0.0)
        extractor = ExtractorConfig(level_window_inset=list(COASTLINE_WINDOW_INSET))
        poses = []
        for k in range(8):
            t = 0.4 * k
            roll, pitch = 0.05 * math.sin(t), 0.04 * math.cos(0.7 * t)
            X_WB = RigidTransform(RollPitchYaw(roll, pitch, 0.3), [t, 0.0, 15.0])
            poses.append((X_WB, t, roll, pitch, 15.0))
    else:
        contour = deformable_target_preset("wobbling_amoeba")
        camera = DownwardCameraConfig(
            region_rgb=TARGET_RGB, background_rgb=GRASS_RGB, noise_std=0.0
        )
        extractor = ExtractorConfig()
        poses = []
        for k in range(8):
            t = 0.4 * k
            X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, 0.2 * t), [0.5, 0.2, 14.0])
            poses.append((X_WB, t, 0.0, 0.0, 14.0))
    return contour, camera, extractor, poses


def _states(contour, camera, extractor, poses):
    renderer = GroundRenderer(camera)
    tracker = ContourFeatureTracker(extractor)
    states = []
    for X_WB, t, roll, pitch, altitude in poses:
        image = renderer.render(X_WB, contour_at(contour, t)[0], t)
        frame = tracker.process(
            image, roll=roll, pitch=pitch, altitude=altitude, time=t
        )
        states.append(frame.state)
    return np.array(states)


@pytest.mark.parametrize("scene", ["coastline", "target"])
def test_flat_and_textured_cameras_give_the_same_state(scene):
    contour, camera, extractor, poses = _frames(scene)
    flat = _states(
        contour, dataclasses.replace(camera, texture=False), extractor, poses
    )
    textured = _states(
        contour, dataclasses.replace(camera, texture=True), extractor, poses
    )
    assert np.all(np.isfinite(flat)) and np.all(np.isfinite(textured))
    fx = camera.intrinsics.fx
    np.testing.assert_array_less(np.abs(flat[:, :2] - textured[:, :2]) * fx, 0.5)
    np.testing.assert_array_less(np.abs(np.expm1(flat[:, 2] - textured[:, 2])), 0.01)
    angle = np.degrees(np.abs(np.arctan(flat[:, 3]) - np.arctan(textured[:, 3])))
    np.testing.assert_array_less(angle, 0.2)


@pytest.mark.parametrize("noise_std", [0.0, 6.0])
def test_flat_image_is_the_coverage_blend_of_the_two_colours(noise_std):
    # The flat path's lookup table and saturating 8-bit noise, against the
    # blend written out in floating point: round(b + (r - b) c / 255), plus
    # the rounded noise, clipped to [0, 255] (a region colour near both ends
    # of the range, so that the noise saturates).
    config = DownwardCameraConfig(
        texture=False, noise_std=noise_std, seed=3, region_rgb=[2, 95, 253]
    )
    renderer = GroundRenderer(config)
    contour, _ = contour_at(CoastlineConfig(seed=1), 0.0)
    X_WB = RigidTransform(RollPitchYaw(0.03, -0.02, 0.4), [1.0, 0.5, 15.0])
    t = 0.6
    image = renderer.render(X_WB, contour, t)
    X_WC = RigidTransform(
        X_WB.rotation().multiply(RotationMatrix(R_BC)), X_WB.translation()
    )
    coverage = np.rint(255.0 * renderer.region_coverage(X_WC, contour))
    b = np.array(config.background_rgb, float)
    r = np.array(config.region_rgb, float)
    clean = GroundRenderer(dataclasses.replace(config, noise_std=0.0)).render(
        X_WB, contour, t
    )
    expected = np.rint(b + (r - b) * coverage[..., None] / 255.0)
    assert np.array_equal(clean[..., :3], expected)
    assert 0.05 < np.mean(coverage == 255) < 0.95  # the coast is in view
    assert np.all(image[..., 3] == 255)
    if noise_std > 0:
        h, w = image.shape[:2]
        m = GroundRenderer._NOISE_MARGIN
        noise = np.round(
            noise_std * np.random.default_rng([3, 2]).standard_normal((h + m, w + m, 3))
        )
        dy, dx = np.random.default_rng([3, 1, renderer.frame_index(t)]).integers(
            0, m + 1, size=2
        )
        expected = np.clip(expected + noise[dy : dy + h, dx : dx + w], 0, 255)
        assert np.array_equal(image[..., :3], expected)
        assert np.any(image[..., :3] != clean[..., :3])
        assert np.any(expected == 0) and np.any(expected == 255)


def _coverage_of_every_sample(renderer, X_WC, p_WP):
    """The coverage as the supersampled fills of the whole image, summed
    (the definition :meth:`GroundRenderer._coverage` computes near the
    boundary only)."""
    config = renderer.config
    intrinsics, s = config.intrinsics, config.supersampling
    uv = project_ground_polygon(
        intrinsics, X_WC, p_WP, config.near_distance, margin=4.0
    )
    shape = (intrinsics.height, intrinsics.width)
    coverage = np.zeros(shape, np.uint8)
    inset = _inset_polygon(uv, 0.5) - 0.5
    offsets = (np.arange(s) + 0.5) / s - 0.5
    for dx in offsets:
        for dy in offsets:
            sample = np.zeros(shape, np.uint8)
            points = np.round((inset + [dx, dy]) * 16.0).astype(np.int32)
            cv2.fillPoly(sample, [points], 256 // (s * s), cv2.LINE_8, shift=4)
            coverage = cv2.add(coverage, sample)
    return coverage


@pytest.mark.parametrize("scene", ["coastline", "target"])
def test_the_coverage_is_every_samples_fill_summed(scene):
    rng = np.random.default_rng(7)
    renderer = GroundRenderer(DownwardCameraConfig(texture=False))
    boxed = 0
    for k in range(40):
        if scene == "coastline":
            contour = CoastlineConfig(seed=k % 4)
        else:
            contour = deformable_target_preset(
                ["wobbling_amoeba", "rotating_star", "pulsing_blob"][k % 3]
            )
        p_WP = contour_at(contour, 0.3 * k)[0]
        rpy = RollPitchYaw(rng.normal(0, 0.15), rng.normal(0, 0.15), rng.uniform(-3, 3))
        X_WB = RigidTransform(
            rpy, [rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(5, 25)]
        )
        X_WC = RigidTransform(
            X_WB.rotation().multiply(RotationMatrix(R_BC)), X_WB.translation()
        )
        coverage = renderer._coverage(X_WC, p_WP)
        assert np.array_equal(coverage, _coverage_of_every_sample(renderer, X_WC, p_WP))
        uv = project_ground_polygon(
            renderer.config.intrinsics, X_WC, p_WP, 0.05, margin=4.0
        )
        boxed += _boundary_box(uv, coverage.shape, 4.0) is not None
    assert boxed >= 20  # most frames took the boxed path
