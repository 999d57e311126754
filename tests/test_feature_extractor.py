"""The feature extractor: render-and-extract round trips, ordering, status.

Tolerances (720 x 480 px, f = 252.07 px, noise 3-4 levels, blur 0.7-0.8 px):

- round trip, deformable targets (level and rolled/pitched drone): centroid
  within 1 px, area within 3 %, angle a within 1 degree of the same
  polygon rule applied to the exact projection of the ground-truth contour
  (angle within 1.5 degrees for the small, far target);
- round trip, coastline (partial region): centroid 1 px, area 1 %, angle
  0.5 degree;
- wrong intrinsics (focal length and principal point): the error is the
  analytic one to 1e-9 (the extractor's map is a similarity of the image);
- evolving targets over 3 s at 30 Hz: the vertex order never shifts, the
  angle changes by at most 2 degrees a frame;
- target motion with a moving camera: within 10 % of the true image-plane
  velocity of the target (on average over 2 s).
"""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.sensors import ImageRgba8U

from model.camera import CameraIntrinsics
from model.frames import (
    R_BC,
    camera_to_level_points,
    level_camera_rotation_in_world,
)
from model.polygon import polygon_state
from model.status import FeatureStatus
from vision.contours import (
    CoastlineConfig,
    contour_at,
    deformable_target_preset,
)
from vision.outline import Outline
from vision.rendering import (
    GRASS_RGB,
    SEA_RGB,
    TARGET_RGB,
    DownwardCameraConfig,
    GroundRenderer,
    project_ground_polygon,
)
from vision.resampling import polygon_from_outline
from vision.tracking import ContourFeatureTracker, ExtractorConfig

F = CameraIntrinsics().fx

TARGET_CAMERA = DownwardCameraConfig(
    region_rgb=TARGET_RGB, background_rgb=GRASS_RGB, noise_std=3.0, blur_sigma=0.7
)
COAST_CAMERA = DownwardCameraConfig(noise_std=4.0, blur_sigma=0.8)


def _pose(rpy, p):
    return RigidTransform(RollPitchYaw(*rpy), p)


def _ground_truth(p_WP, X_WB, intrinsics=None, num_vertices=8):
    """The polygon rule applied to the exact projection of the contour."""
    intrinsics = intrinsics or CameraIntrinsics()
    X_WC = RigidTransform(
        X_WB.rotation().multiply(RotationMatrix(R_BC)), X_WB.translation()
    )
    uv = project_ground_polygon(intrinsics, X_WC, p_WP, margin=0.0)
    rpy = RollPitchYaw(X_WB.rotation())
    s_V = camera_to_level_points(
        intrinsics.pixel_to_normalized(uv), rpy.roll_angle(), rpy.pitch_angle()
    )
    vertices, _ = polygon_from_outline(Outline(s_V), num_vertices)
    return vertices, polygon_state(vertices)


def _extract(renderer, p_WP, X_WB, t=0.0, tracker=None):
    tracker = tracker or ContourFeatureTracker()
    rpy = RollPitchYaw(X_WB.rotation())
    return tracker.process(
        renderer.render(X_WB, p_WP, t),
        roll=rpy.roll_angle(),
        pitch=rpy.pitch_angle(),
        altitude=X_WB.translation()[2],
        time=t,
    )


def _errors(state, expected):
    """(centroid [px], area [%], angle [deg]) errors."""
    return (
        F * math.hypot(state[0] - expected[0], state[1] - expected[1]),
        100.0 * abs(math.exp(state[2] - expected[2]) - 1.0),
        abs(math.degrees(math.atan(state[3]) - math.atan(expected[3]))),
    )


@pytest.mark.parametrize("preset", ["rotating_star", "wobbling_amoeba"])
@pytest.mark.parametrize(
    "rpy, p",
    [
        ((0.0, 0.0, 0.3), [0.5, 0.3, 12.0]),
        ((0.15, -0.1, 0.7), [0.5, -0.8, 12.0]),  # rolled and pitched
        ((-0.1, 0.12, -1.2), [-0.3, 0.4, 20.0]),  # rolled and pitched, higher
    ],
)
def test_round_trip_deformable_target(preset, rpy, p):
    p_WP, _ = contour_at(deformable_target_preset(preset), 1.0)
    X_WB = _pose(rpy, p)
    frame = _extract(GroundRenderer(TARGET_CAMERA), p_WP, X_WB, 1.0)
    assert frame.status == FeatureStatus.VALID
    _, expected = _ground_truth(p_WP, X_WB)
    centroid, area, angle = _errors(frame.state, expected)
    assert centroid < 1.0 and area < 3.0 and angle < 1.5, (centroid, area, angle)
    assert frame.depth == pytest.approx(p[2])


@pytest.mark.parametrize("t", [2.0, 7.0])
@pytest.mark.parametrize(
    "rpy, p",
    [
        ((0.0, 0.0, 0.3), [0.0, 0.0, 15.0]),
        ((0.15, -0.1, 0.7), [0.0, -3.0, 15.0]),
        ((0.0, 0.0, 2.0), [10.0, -5.0, 10.0]),
    ],
)
def test_round_trip_coastline_is_partial(t, rpy, p):
    p_WP, _ = contour_at(CoastlineConfig(seed=3), t)
    X_WB = _pose(rpy, p)
    frame = _extract(GroundRenderer(COAST_CAMERA), p_WP, X_WB, t)
    assert frame.status == FeatureStatus.PARTIAL
    assert frame.status.has_features
    _, expected = _ground_truth(p_WP, X_WB)
    centroid, area, angle = _errors(frame.state, expected)
    assert centroid < 1.0 and area < 1.0 and angle < 0.5, (centroid, area, angle)


def test_rolled_and_pitched_drone_sees_the_level_polygon():
    """Same place, two attitudes: the level-frame features agree."""
    p_WP, _ = contour_at(deformable_target_preset("drifting_ellipse"), 0.0)
    renderer = GroundRenderer(TARGET_CAMERA)
    level = _extract(renderer, p_WP, _pose((0, 0, 0.4), [0.3, 0.2, 12.0]))
    tilted = _extract(renderer, p_WP, _pose((0.2, -0.15, 0.4), [0.3, 0.2, 12.0]))
    raw = ContourFeatureTracker().process(
        renderer.render(_pose((0.2, -0.15, 0.4), [0.3, 0.2, 12.0]), p_WP),
        altitude=12.0,
    )
    centroid, area, angle = _errors(tilted.state, level.state)
    assert centroid < 1.0 and area < 3.0 and angle < 1.0
    # Without the level-frame mapping the centroid is far off (> 50 px).
    assert _errors(raw.state, level.state)[0] > 50.0


def test_wrong_intrinsics_error_is_the_analytic_one():
    p_WP, _ = contour_at(deformable_target_preset("spreading_spill"), 2.0)
    image = GroundRenderer(TARGET_CAMERA).render(_pose((0, 0, 0.2), [0, 0, 12]), p_WP)
    true = CameraIntrinsics()
    wrong = dataclasses.replace(true, fx=1.05 * true.fx, fy=1.05 * true.fy, cx=366.0)
    exact = ContourFeatureTracker(intrinsics=true).process(image, altitude=12.0)
    biased = ContourFeatureTracker(intrinsics=wrong).process(image, altitude=12.0)
    # x' = (f x + c - c') / f': the centroid shifts and scales, the area
    # scales by (f / f')^2 and tan(a) is unchanged.
    expected = np.array(
        [
            (true.fx * exact.state[0] + true.cx - wrong.cx) / wrong.fx,
            (true.fy * exact.state[1] + true.cy - wrong.cy) / wrong.fy,
            exact.state[2] + 2.0 * math.log(true.fx / wrong.fx),
            exact.state[3],
        ]
    )
    np.testing.assert_allclose(biased.state, expected, atol=1e-9)
    assert abs(biased.state[2] - exact.state[2]) > 0.09  # the effect is real


def _best_cyclic_shift(vertices, previous):
    errors = [
        np.abs(np.roll(vertices, -k, axis=0) - previous).max()
        for k in range(vertices.shape[0])
    ]
    return int(np.argmin(errors))


@pytest.mark.parametrize(
    "preset, yaw_rate",
    [("rotating_star", 0.0), ("wobbling_amoeba", 0.2), ("spreading_spill", -0.15)],
)
def test_vertex_order_is_consistent_over_an_evolving_target(preset, yaw_rate):
    config = deformable_target_preset(preset)
    renderer = GroundRenderer(TARGET_CAMERA)
    tracker = ContourFeatureTracker()
    nu_V = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -yaw_rate])  # yaw about -z_V
    previous, angles = None, []
    for k in range(90):
        t = k / 30.0
        X_WB = _pose((0, 0, 0.2 + yaw_rate * t), [0.5, 0.2, 14.0])
        image = renderer.render(X_WB, contour_at(config, t)[0], t)
        frame = tracker.process(image, altitude=14.0, time=t, camera_twist=nu_V)
        assert frame.status == FeatureStatus.VALID and not frame.reanchored
        assert Outline(frame.vertices).area > 0  # positive orientation
        if previous is not None:
            assert _best_cyclic_shift(frame.vertices, previous) == 0
            assert F * np.abs(frame.vertices - previous).max() < 6.0
        previous = frame.vertices
        angles.append(math.degrees(math.atan(frame.state[3])))
    assert np.max(np.abs(np.diff(angles))) < 2.0


def test_camera_yaw_turns_the_angle_feature_and_reanchoring_is_flagged():
    """A rigid target under a yawing camera: a follows the yaw (as g
    predicts) until |a| passes 60 degrees, where it re-anchors."""
    config = dataclasses.replace(
        deformable_target_preset("drifting_ellipse"),
        velocity_W=[0.0, 0.0],
        rotation_rate=0.0,
        deformation_rate=0.0,
    )
    renderer = GroundRenderer(TARGET_CAMERA)
    tracker = ContourFeatureTracker()
    yaw_rate = 0.6
    nu_V = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -yaw_rate])
    p_WP = contour_at(config, 0.0)[0]
    angles, flags = [], []
    for k in range(75):
        t = k / 30.0
        image = renderer.render(_pose((0, 0, yaw_rate * t), [0.0, 0.0, 12.0]), p_WP)
        frame = tracker.process(image, altitude=12.0, time=t, camera_twist=nu_V)
        angles.append(math.degrees(math.atan(frame.state[3])))
        flags.append(frame.reanchored)
    steps = np.diff(angles)
    flags = np.array(flags[1:])
    assert flags.any()
    assert np.all(np.abs(steps[~flags]) < 2.0)
    assert np.all(np.abs(steps[flags]) > 20.0)
    assert np.max(np.abs(angles)) < 62.0  # never near the singularity
    # Before the first re-anchoring, a turned with the camera to 5 %.
    first = int(np.argmax(flags))
    turned = angles[first] - angles[0]
    assert turned == pytest.approx(math.degrees(yaw_rate * first / 30.0), rel=0.05)


def test_target_leaving_the_view_is_partial_then_lost_and_holds():
    config = dataclasses.replace(
        deformable_target_preset("drifting_ellipse"),
        velocity_W=[0.0, 9.0],
        deformation_rate=0.0,
    )
    renderer = GroundRenderer(TARGET_CAMERA)
    tracker = ContourFeatureTracker()
    X_WB = _pose((0, 0, 0), [0.0, 0.0, 10.0])
    statuses, frames = [], []
    for k in range(75):
        t = k / 30.0
        frame = tracker.process(
            renderer.render(X_WB, contour_at(config, t)[0], t), altitude=10.0, time=t
        )
        statuses.append(frame.status)
        frames.append(frame)
        for value in (frame.vertices, frame.state, frame.target_motion):
            assert np.all(np.isfinite(value))
    codes = [int(s) for s in statuses]
    assert codes[0] == FeatureStatus.VALID and codes[-1] == FeatureStatus.LOST
    assert FeatureStatus.PARTIAL in statuses
    assert codes == sorted(codes)  # valid, then partial, then lost
    last_with = max(i for i, s in enumerate(statuses) if s.has_features)
    np.testing.assert_array_equal(frames[-1].vertices, frames[last_with].vertices)
    np.testing.assert_array_equal(frames[-1].state, frames[last_with].state)


def test_empty_black_full_and_wrong_images():
    tracker = ContourFeatureTracker()
    black = np.zeros((480, 720, 4), np.uint8)
    frame = tracker.process(black, altitude=5.0)
    assert frame.status == FeatureStatus.LOST
    assert np.all(np.isfinite(frame.state)) and np.all(np.isfinite(frame.vertices))
    all_sea = np.empty((480, 720, 3), np.uint8)
    all_sea[:] = SEA_RGB
    assert tracker.process(all_sea).status == FeatureStatus.LOST
    drake_image = ImageRgba8U(720, 480)
    assert tracker.process(drake_image).status == FeatureStatus.LOST
    with pytest.raises(ValueError, match="empty"):
        tracker.process(np.zeros((0, 0, 4), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        tracker.process(np.zeros((480, 720, 4), np.float32))
    with pytest.raises(ValueError, match="640 x 480"):
        tracker.process(np.zeros((480, 640, 4), np.uint8))
    with pytest.raises(TypeError, match="list"):
        tracker.process([[0, 0, 0]])
    with pytest.raises(ValueError, match="num_vertices"):
        ExtractorConfig(num_vertices=2)


def test_degenerate_and_lost_frames_hold_the_last_features():
    p_WP, _ = contour_at(deformable_target_preset("pulsing_blob"), 0.0)
    renderer = GroundRenderer(TARGET_CAMERA)
    tracker = ContourFeatureTracker()
    good = _extract(renderer, p_WP, _pose((0, 0, 0), [0, 0, 12]), tracker=tracker)
    assert good.status == FeatureStatus.VALID
    # Rolled past the horizon: image rays behind the level camera.
    image = renderer.render(_pose((0, 0, 0), [0, 0, 12]), p_WP)
    frame = tracker.process(image, roll=1.5, altitude=12.0, time=1 / 30)
    assert frame.status == FeatureStatus.DEGENERATE
    np.testing.assert_array_equal(frame.state, good.state)
    # A region below min_region_area (200 px^2 here) is lost.
    small = ContourFeatureTracker(ExtractorConfig(min_region_area=1e6))
    assert small.process(image, altitude=12.0).status == FeatureStatus.LOST


def test_motion_estimate_recovers_the_target_velocity_with_a_moving_camera():
    """A rigid drifting target and a level camera translating and yawing."""
    v_W = np.array([0.4, -0.25])
    config = dataclasses.replace(
        deformable_target_preset("drifting_ellipse"),
        velocity_W=list(v_W),
        rotation_rate=0.0,
        deformation_rate=0.0,
    )
    renderer = GroundRenderer(TARGET_CAMERA)
    compensated, uncompensated = ContourFeatureTracker(), ContourFeatureTracker()
    altitude, yaw_rate = 12.0, 0.2
    nu_V = np.array([0.3, -0.2, 0.0, 0.0, 0.0, -yaw_rate])  # level camera twist
    p0 = np.array([0.0, 0.0])
    estimates, truth, raw = [], [], []
    for k in range(60):
        t = k / 30.0
        yaw = yaw_rate * t
        R_WV = level_camera_rotation_in_world(yaw)
        # The camera's position integrates R_WV v_V (closed form for yaw).
        v_H = R_BC @ nu_V[:3]
        c, s = math.sin(yaw) / yaw_rate, (1 - math.cos(yaw)) / yaw_rate
        p = p0 + np.array([c * v_H[0] - s * v_H[1], s * v_H[0] + c * v_H[1]])
        X_WB = _pose((0, 0, yaw), [p[0], p[1], altitude])
        image = renderer.render(X_WB, contour_at(config, t)[0], t)
        frame = compensated.process(image, altitude=altitude, time=t, camera_twist=nu_V)
        naive = uncompensated.process(image, altitude=altitude, time=t)
        if k >= 2:
            estimates.append(frame.target_motion[:2])
            raw.append(naive.target_motion[:2])
            # A ground point moving at v_W moves in V at R_VW v_W / Z.
            truth.append((R_WV.T[:2, :2] @ v_W) / altitude)
    estimates, truth = np.array(estimates), np.array(truth)
    assert np.all(np.isfinite(estimates))
    error = np.linalg.norm(estimates.mean(axis=0) - truth.mean(axis=0))
    assert error < 0.1 * np.linalg.norm(truth.mean(axis=0)), error
    # Without the camera's own motion removed the estimate is far off.
    raw_error = np.linalg.norm(np.mean(raw, axis=0) - truth.mean(axis=0))
    assert raw_error > 0.5 * np.linalg.norm(truth.mean(axis=0))
    # The same centroid motion for every vertex, as the paper does.
    np.testing.assert_array_equal(
        frame.target_motion.reshape(-1, 2), np.tile(frame.target_motion[:2], (8, 1))
    )


def test_seeded_pipeline_reproduces_exactly():
    config = CoastlineConfig(seed=11)
    camera = DownwardCameraConfig(noise_std=5.0, seed=4)
    X_WB = _pose((0.05, 0.02, 0.3), [0.0, 0.0, 15.0])
    frames = [
        _extract(GroundRenderer(camera), contour_at(config, 3.0)[0], X_WB, 3.0)
        for _ in range(2)
    ]
    np.testing.assert_array_equal(frames[0].vertices, frames[1].vertices)
    other = _extract(
        GroundRenderer(camera), contour_at(CoastlineConfig(seed=12), 3.0)[0], X_WB, 3.0
    )
    assert np.abs(other.vertices - frames[0].vertices).max() * F > 1.0
