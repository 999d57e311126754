"""The clipped-region model against measurement: render, extract, twist.

For the coastline (the sea region the level window cuts) and for a fully
visible deformable target, the camera is moved by a small twist along
each direction; the change of every component of x~ measured by
rendering and extracting the two views (central difference) is compared
with the model's prediction ``g nu tau``: within 10 % or 0.02 absolute,
whichever is larger, at three poses each. The point model (every vertex a
material point, the paper's g) fails the same test on the coast.
"""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from diagrams.scenarios import COASTLINE_WINDOW_INSET
from model.clipped_region import clipped_feature_interaction_matrix
from model.frames import R_BC
from model.polygon import feature_interaction_matrix
from vision.contours import CoastlineConfig, contour_at, deformable_target_preset
from vision.rendering import GRASS_RGB, TARGET_RGB, DownwardCameraConfig, GroundRenderer
from vision.tracking import ContourFeatureTracker, ExtractorConfig

COAST_CAMERA = DownwardCameraConfig(noise_std=0.0, blur_sigma=0.0)
TARGET_CAMERA = DownwardCameraConfig(
    region_rgb=TARGET_RGB, background_rgb=GRASS_RGB, noise_std=0.0, blur_sigma=0.0
)
COAST_EXTRACTOR = ExtractorConfig(level_window_inset=list(COASTLINE_WINDOW_INSET))


def _unit(i):
    nu = np.zeros(6)
    nu[i] = 1.0
    return nu


# (label, twist [m/s, rad/s], duration [s]): about 15-25 px of image motion.
LEVEL_TWISTS = [
    ("vx", _unit(0), 1.0),
    ("vy", _unit(1), 1.0),
    ("vz", _unit(2), 1.5),
    ("wz", _unit(5), 0.1),
]
FREE_TWISTS = LEVEL_TWISTS + [("wx", _unit(3), 0.04), ("wy", _unit(4), 0.04)]


def _moved(X_WB, nu, tau):
    """The body pose after the camera C moves by the twist ``nu`` (in C)."""
    R_WC = X_WB.rotation().multiply(RotationMatrix(R_BC))
    w = np.asarray(nu[3:]) * tau
    angle = float(np.linalg.norm(w))
    dR = RotationMatrix(AngleAxis(angle, w / angle)) if angle > 0 else RotationMatrix()
    R_WB = R_WC.multiply(dR).multiply(RotationMatrix(R_BC).inverse())
    return RigidTransform(R_WB, X_WB.translation() + R_WC.multiply(nu[:3] * tau))


def _measured_and_predicted(p_WP, X_WB, camera, extractor, nu, tau, level):
    """``(measured, clipped model, point model)`` changes of x~."""
    renderer = GroundRenderer(camera)
    tracker = ContourFeatureTracker(extractor)
    frames = []
    for sign in (-1.0, 1.0):
        X = _moved(X_WB, nu, sign * tau / 2)
        rpy = RollPitchYaw(X.rotation())
        attitude = (rpy.roll_angle(), rpy.pitch_angle()) if level else (0.0, 0.0)
        frames.append(
            tracker.process(
                renderer.render(X, p_WP, 0.0),
                *attitude,
                altitude=X.translation()[2],
                time=sign * tau / 2,
                camera_twist=nu,
            )
        )
    assert all(f.status.has_features for f in frames)
    assert not frames[1].reanchored
    base = ContourFeatureTracker(extractor).process(
        renderer.render(X_WB, p_WP, 0.0), altitude=X_WB.translation()[2]
    )
    Z = X_WB.translation()[2]
    point = feature_interaction_matrix(base.vertices, Z) @ nu * tau
    K = base.motion_map
    clipped = (
        point
        if K is None
        else (clipped_feature_interaction_matrix(base.vertices, Z, K) @ nu * tau)
    )
    return frames[1].state - frames[0].state, clipped, point


def _within(measured, predicted):
    return np.abs(measured - predicted) <= np.maximum(0.1 * np.abs(predicted), 0.02)


# Poses where the waterline crosses the window's top and bottom edges away
# from its corners under every twist (the model is of one polygon kind:
# at (0, 0) the [0.65, 0.4] window's corner is on the waterline).
COAST_POSES = [
    RigidTransform(RollPitchYaw(0.0, 0.0, 0.0), [-2.0, 1.0, 15.0]),
    RigidTransform(RollPitchYaw(0.05, -0.04, 0.25), [20.0, -3.0, 14.0]),
    RigidTransform(RollPitchYaw(0.0, 0.0, -0.2), [-40.0, 4.0, 17.0]),
]
TARGET_POSES = [
    RigidTransform(RollPitchYaw(0.0, 0.0, 0.3), [0.5, 0.3, 12.0]),
    RigidTransform(RollPitchYaw(0.0, 0.0, -0.7), [1.0, -0.5, 14.0]),
    RigidTransform(RollPitchYaw(0.0, 0.0, 1.2), [-0.8, 0.4, 10.0]),
]


@pytest.mark.parametrize("pose", range(3))
def test_coast_moves_as_the_clipped_model_predicts(pose):
    p_WP, _ = contour_at(CoastlineConfig(seed=3), 2.0)
    point_model_fails = False
    for label, nu, tau in LEVEL_TWISTS:
        measured, clipped, point = _measured_and_predicted(
            p_WP, COAST_POSES[pose], COAST_CAMERA, COAST_EXTRACTOR, nu, tau, True
        )
        assert np.all(_within(measured, clipped)), (label, measured, clipped)
        point_model_fails |= not np.all(_within(measured, point))
    assert point_model_fails


@pytest.mark.parametrize("pose", range(3))
def test_visible_target_moves_as_the_papers_model_predicts(pose):
    p_WP, _ = contour_at(deformable_target_preset("wobbling_amoeba"), 1.0)
    for label, nu, tau in FREE_TWISTS:
        # The free camera's own frame (no level mapping), for wx and wy.
        measured, clipped, point = _measured_and_predicted(
            p_WP, TARGET_POSES[pose], TARGET_CAMERA, ExtractorConfig(), nu, tau, False
        )
        np.testing.assert_array_equal(clipped, point)
        assert np.all(_within(measured, clipped)), (label, measured, clipped)
