"""The closed loops' flat-colour camera gives the textured camera's state.

The flat path (``DownwardCameraConfig.texture = False``) renders the region
and the ground in flat colours blended by the pixel coverage; the textured
path warps the ground texture under them. On the same frames the extractor
must find the same polygon state: the centroid within 0.5 px, the area
within 1 %, the angle within 0.2 degrees.
"""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from diagrams.scenarios import COASTLINE_WINDOW_INSET
from vision.contours import CoastlineConfig, contour_at, deformable_target_preset
from vision.rendering import GRASS_RGB, TARGET_RGB, DownwardCameraConfig, GroundRenderer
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
