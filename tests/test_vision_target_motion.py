"""The raw target-motion estimate of eq. (velocity_errors_ekf) and its memory."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform

from diagrams.scenarios import CoastlineTrackingScenario
from model.frames import level_camera_twist_from_state
from model.interaction import point_interaction_matrix
from vision.contours import DeformableTargetConfig, contour_at
from vision.rendering import GRASS_RGB, TARGET_RGB, DownwardCameraConfig, GroundRenderer
from vision.target_motion import (
    RawTargetMotion,
    TargetMotionConfig,
    image_flow,
    raw_target_motion,
)
from vision.tracking import ContourFeatureTracker

RNG = np.random.default_rng(7)
NU = np.array([0.3, -0.2, 0.1, 0.05, -0.04, 0.2])


def _polygon(offset=(0.0, 0.0), scale=0.2, n=6):
    angle = 2.0 * np.pi * np.arange(n) / n
    return np.asarray(offset) + scale * np.stack([np.cos(angle), np.sin(angle)], axis=1)


def _mean_point_flow(s, Z, nu):
    """Rows 1-2 of g times nu, written out: the mean of the points' flows."""
    x, y = s[:, 0], s[:, 1]
    vx, vy, vz, wx, wy, wz = nu
    return np.array(
        [
            -vx / Z
            + x.mean() * vz / Z
            + (x * y).mean() * wx
            - (1.0 + (x * x).mean()) * wy
            + y.mean() * wz,
            -vy / Z
            + y.mean() * vz / Z
            + (1.0 + (y * y).mean()) * wx
            - (x * y).mean() * wy
            - x.mean() * wz,
        ]
    )


def test_image_flow_is_the_point_interaction_matrix_times_the_twist():
    s = RNG.uniform(-0.8, 0.8, (5, 2))
    flow = image_flow(s, 7.0, NU)
    expected = [point_interaction_matrix(x, y, 7.0) @ NU for x, y in s]
    np.testing.assert_allclose(flow, expected, rtol=1e-14, atol=1e-15)


def test_raw_estimate_is_the_centroid_rate_minus_the_camera_flow():
    previous = _polygon((0.1, -0.05)) + RNG.normal(0.0, 0.01, (6, 2))
    current = previous + [0.02, 0.01] + RNG.normal(0.0, 0.002, (6, 2))
    dt, Z0, Z1 = 1.0 / 30.0, 12.0, 12.4
    rate = (current.mean(axis=0) - previous.mean(axis=0)) / dt
    expected = rate - _mean_point_flow(0.5 * (current + previous), 0.5 * (Z0 + Z1), NU)
    estimate = raw_target_motion(current, previous, dt, Z1, Z0, NU)
    np.testing.assert_allclose(estimate, expected, rtol=1e-12, atol=1e-14)
    # Without a twist it is the plain finite difference.
    np.testing.assert_allclose(
        raw_target_motion(current, previous, dt, Z1, Z0), rate, rtol=1e-14
    )


def test_a_static_target_under_a_moving_camera_has_no_motion_of_its_own():
    """Points moved by the camera's flow alone: the estimate is near zero
    (second order in the step)."""
    previous, Z, dt = _polygon((0.05, 0.1)), 10.0, 1e-3
    current = previous + dt * image_flow(previous, Z, NU)
    estimate = raw_target_motion(current, previous, dt, Z, Z, NU)
    assert np.abs(estimate).max() < 1e-3 * np.abs(image_flow(previous, Z, NU)).max()


@pytest.mark.parametrize("dt", [0.0, -0.1, np.nan, np.inf])
def test_bad_interval_raises(dt):
    with pytest.raises(ValueError, match="dt"):
        raw_target_motion(_polygon(), _polygon(), dt, 10.0, 10.0)


def test_memory_updates_between_consecutive_polygons_and_holds_otherwise():
    N = 6
    motion = RawTargetMotion(N)
    np.testing.assert_array_equal(motion.estimate, np.zeros(2 * N))
    first, second = _polygon(), _polygon((0.03, 0.0))
    # The first polygon has no predecessor: zero.
    np.testing.assert_array_equal(motion.update(first, 10.0, 0.0), np.zeros(2 * N))
    estimate = motion.update(second, 10.0, 0.1, NU)
    expected = raw_target_motion(second, first, 0.1, 10.0, 10.0, NU)
    np.testing.assert_allclose(estimate, np.tile(expected, N), rtol=1e-14)
    # Held: re-anchored, time not advancing, and after an interruption.
    third = _polygon((0.5, 0.0))
    assert motion.update(third, 10.0, 0.2, NU, reanchored=True) is estimate
    assert motion.update(third, 10.0, 0.2, NU) is estimate
    motion.interrupt()
    assert motion.update(_polygon((0.9, 0.0)), 10.0, 0.3, NU) is estimate
    # The pair after an interruption counts again.
    moved = motion.update(_polygon((0.91, 0.0)), 10.0, 0.4)
    np.testing.assert_allclose(moved[:2], [0.1, 0.0], rtol=1e-9)
    motion.reset()
    np.testing.assert_array_equal(motion.estimate, np.zeros(2 * N))


# ------------------------------------------------------------- the filter

TARGET_CAMERA = DownwardCameraConfig(
    region_rgb=TARGET_RGB,
    background_rgb=GRASS_RGB,
    noise_std=3.0,
    blur_sigma=0.7,
    texture=False,
)


def _filtered_target_run(center_and_velocity, duration, Z=12.0):
    """Estimates of a target moving on the ground under a still camera,
    and the true image velocity of its centroid [1/s]."""
    tracker = ContourFeatureTracker()
    renderer = GroundRenderer(TARGET_CAMERA)
    shape = DeformableTargetConfig(
        radius=3.0, harmonic_amplitudes=[0.1, 0.05], deformation_rate=0.2
    )
    X_WB = RigidTransform([0.0, 0.0, Z])
    estimates, truths = [], []
    for k in range(int(duration * 30)):
        t = k / 30
        center, velocity = center_and_velocity(t)
        p_WP, _ = contour_at(dataclasses.replace(shape, center_W=list(center)), t)
        frame = tracker.process(
            renderer.render(X_WB, p_WP, t), altitude=Z, time=t, camera_twist=np.zeros(6)
        )
        estimates.append(frame.target_motion[:2])
        # With zero yaw, image x is -y_W and image y is -x_W.
        truths.append(np.array([-velocity[1], -velocity[0]]) / Z)
    return np.array(estimates), np.array(truths)


def test_filter_recovers_a_constant_target_motion_under_pixel_noise():
    estimates, truths = _filtered_target_run(
        lambda t: ((0.3 * t, 0.2 * t), (0.3, 0.2)), duration=8.0
    )
    late = slice(len(estimates) // 2, None)
    error = np.linalg.norm(estimates[late].mean(axis=0) - truths[late].mean(axis=0))
    assert error < 0.1 * np.linalg.norm(truths[-1])


def test_filter_recovers_a_sinusoidal_target_motion_under_pixel_noise():
    w = 2 * np.pi / 8.0
    estimates, truths = _filtered_target_run(
        lambda t: ((0.8 * np.sin(w * t), 0.0), (0.8 * w * np.cos(w * t), 0.0)),
        duration=16.0,
    )
    late = slice(len(estimates) // 2, None)
    rms = np.sqrt(np.mean(np.sum((estimates[late] - truths[late]) ** 2, axis=1)))
    assert rms < 0.1 * 0.8 * w / 12.0


def test_filter_sees_no_motion_of_a_still_coast_flown_along():
    """Flying along a straight, calm coast at 1.5 m/s (its twist given):
    the window-cut sea region does not move, and the filter says so, where
    the paper's raw estimate with the point model reads vy / Z."""
    scenario = CoastlineTrackingScenario()
    coast = dataclasses.replace(
        scenario.coastline, waves=[], tide_amplitude=0.0, shape_amplitude=0.0
    )
    p_WP, _ = contour_at(coast, 0.0)
    camera = dataclasses.replace(
        scenario.camera, noise_std=25.0, blur_sigma=0.8, texture=True
    )
    twist = np.asarray(level_camera_twist_from_state(0.0, [1.5, 0.0, 0.0], 0.0))
    paper = dataclasses.replace(
        scenario.extractor,
        window_polygon=False,
        target_motion=TargetMotionConfig(estimator="raw"),
    )
    means = []
    for extractor in (scenario.extractor, paper):
        tracker = ContourFeatureTracker(extractor, scenario.believed_intrinsics())
        renderer = GroundRenderer(camera)
        estimates = []
        for k in range(120):
            t = k / 30
            X_WB = RigidTransform([-60.0 + 1.5 * t, 0.0, 15.0])
            frame = tracker.process(
                renderer.render(X_WB, p_WP, t),
                altitude=15.0,
                time=t,
                camera_twist=twist,
            )
            estimates.append(frame.target_motion[:2])
        means.append(np.mean(estimates[30:], axis=0))
    assert np.all(np.abs(means[0]) < 0.003)
    assert means[1][1] == pytest.approx(-1.5 / 15.0, abs=0.01)


def test_bad_target_motion_config_is_named():
    for field, value in (
        ("estimator", "kalman"),
        ("position_noise", 0.0),
        ("acceleration_noise", -1.0),
        ("correlation_time", float("inf")),
    ):
        with pytest.raises(ValueError, match=field):
            TargetMotionConfig(**{field: value})


def test_a_copied_filter_goes_on_as_the_original_and_apart_from_it():
    # Drake clones the extractor's state with copy.deepcopy; the filter's
    # own copy shares what is only replaced whole and copies the rest.
    import copy

    from vision.target_motion import FilteredTargetMotion

    def feed(estimator, k):
        offset = (0.01 * k + 0.002 * np.sin(k), -0.004 * k)
        return estimator.update(_polygon(offset), 14.0, k / 30.0, NU).tolist()

    truth, original = FilteredTargetMotion(6), FilteredTargetMotion(6)
    expected = [feed(truth, k) for k in range(12)]
    for k in range(6):
        feed(original, k)
    clone = copy.deepcopy(original)
    for k in (11, 10, 3):  # a clone run on other polygons ...
        feed(copy.deepcopy(original), k)
    for k in range(6, 12):  # ... leaves the original as it was
        assert feed(original, k) == expected[k]
        assert feed(clone, k) == expected[k]


def test_a_copied_filter_restarted_after_the_copy_leaves_the_original_as_it_was():
    # The filter's restart replaces its state and covariance whole, so a
    # copy shares them: a clone that restarts (an interruption, a
    # re-anchoring) must not change the original's.
    import copy

    from vision.target_motion import FilteredTargetMotion

    def feed(estimator, k):
        offset = (0.01 * k + 0.002 * np.sin(k), -0.004 * k)
        if k % 5 == 4:
            estimator.interrupt()
        return estimator.update(
            _polygon(offset), 14.0, k / 30.0, NU, reanchored=k % 7 == 6
        ).tolist() + [estimator._x.tolist(), copy.deepcopy(estimator._P3)]

    truth, original = FilteredTargetMotion(6), FilteredTargetMotion(6)
    expected = [feed(truth, k) for k in range(16)]
    for k in range(6):
        feed(original, k)
    clone = copy.deepcopy(original)
    for k in (9, 4, 13, 6):  # restarts in a clone, by either cause ...
        feed(copy.deepcopy(original), k)
    for k in range(6, 16):  # ... leave the original as it was
        assert feed(original, k) == expected[k]
        assert feed(clone, k) == expected[k]
