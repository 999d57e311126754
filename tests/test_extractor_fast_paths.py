"""The extractor's fast paths equal their slow paths.

Tolerances:

- float fast paths of model functions (model/fast_polygon.py, the box
  clip): equal to the generic function to 1e-12 (relative, 1e-15 absolute),
  with the same exception and message where the generic one raises;
- the region outline, the window polygon (on Python floats), the per-axis
  target-motion filter: equal to their first forms (tests/slow_paths.py)
  to 1e-12 (the scalar steps bit for bit: tests/test_extractor_exact_paths.py);
  the quality of the tracker's own mask and contour: equal to the image's;
- the region of interest: on rendered frames of both scenes, including
  frames where the region jumps, the same statuses and vertex kinds, and
  a polygon state within 0.5 px (centroid), 1 % (area) and 0.2 degree
  (angle) of the whole-image tracker (measured: identical).
"""

import copy
import dataclasses
import math

import cv2
import numpy as np
import pytest
from conftest import (
    WINDOW_LOWER,
    WINDOW_UPPER,
    clipped_random_regions,
    random_polygon,
)
from pydrake.math import RigidTransform, RollPitchYaw
from slow_paths import (
    ReferenceFilteredTargetMotion,
    reference_region_outline,
    reference_window_in_view,
    reference_window_polygon,
)

from model.camera import CameraIntrinsics
from model.clipped_region import vertex_motion_map
from model.fast_motion_map import fast_vertex_motion_map
from model.fast_polygon import (
    fast_area_and_centroid,
    fast_area_centroid,
    fast_camera_to_level_points,
    fast_point_flow,
    fast_polygon_state,
    fast_signed_area,
    level_rotation,
)
from model.frames import R_BC, camera_to_level_points, rotation_rpy
from model.interaction import stacked_interaction_matrix
from model.polygon import area_centroid, polygon_state, signed_area
from vision.contours import CoastlineConfig, contour_at
from vision.frame_outline import FrameOutliner
from vision.outline import largest_contour, region_outline
from vision.quality import contour_quality, region_quality
from vision.sample_frames import noisy_renderer, target_frames
from vision.segmentation import SegmentationConfig, segment_region
from vision.target_motion import (
    FilteredTargetMotion,
    TargetMotionConfig,
    uniform_material_motion,
)
from vision.tracking import ContourFeatureTracker, ExtractorConfig
from vision.window_polygon import window_polygon

F = CameraIntrinsics().fx
TIGHT = {"rtol": 1e-12, "atol": 1e-15}
WINDOW = ExtractorConfig(level_window_inset=[0.5, 0.3])


def _outcome(call, *args):
    """``("ok", value)`` or ``("raises", type, message)`` of a call."""
    try:
        return ("ok", call(*args))
    except (ValueError, TypeError) as error:
        return ("raises", type(error), str(error))


def _assert_same(fast, generic):
    assert fast[0] == generic[0], (fast, generic)
    if fast[0] == "ok":
        np.testing.assert_allclose(fast[1], generic[1], **TIGHT)
    else:
        assert fast[1:] == generic[1:]


def _polygons(rng):
    """Simple, clockwise, self-intersecting, collinear, degenerate and
    malformed polygons."""
    for N in (3, 4, 5, 8, 12):
        for clockwise in (False, True):
            yield random_polygon(rng, N, clockwise)
        bowtie = random_polygon(rng, N)
        yield bowtie[[1, 0, *range(2, N)]]
        yield rng.uniform(-1.0, 1.0, (N, 2))  # often self-intersecting
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    yield square
    yield np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])  # collinear
    yield np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])  # no area
    yield np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0], [0.5, 1.0]])  # folded
    yield np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])  # bowtie
    yield np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1e-7]])  # E1 ~ 0
    yield np.array([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]])
    yield np.array([[0.0, 0.0], [2e6, 0.0], [0.0, 1.0]])
    yield np.array([[0.0, 0.0], [1.0, 0.0]])


def test_polygon_fast_paths_equal_the_generic_functions(rng):
    for s in _polygons(rng):
        for fast, generic in (
            (fast_signed_area, signed_area),
            (fast_area_centroid, area_centroid),
            (fast_polygon_state, polygon_state),
        ):
            _assert_same(_outcome(fast, s), _outcome(generic, s))
        _assert_same(
            _outcome(lambda s: fast_area_and_centroid(s)[0], s),
            _outcome(signed_area, s),
        )
        both = _outcome(fast_area_and_centroid, s)
        if both[0] == "ok" and both[1][1] is not None:
            np.testing.assert_allclose(both[1][1], area_centroid(s), **TIGHT)
        else:  # the centroid is None where area_centroid raises
            assert _outcome(area_centroid, s)[0] == "raises"


def test_level_mapping_fast_path_equals_the_generic_one(rng):
    points = rng.uniform(-1.4, 1.4, (50, 2))
    for roll, pitch in [(0.0, 0.0), (0.2, -0.1), (-0.5, 0.4), (1.2, 0.3)]:
        R_VC = R_BC.T @ rotation_rpy(roll, pitch, 0.0) @ R_BC
        np.testing.assert_allclose(level_rotation(roll, pitch), R_VC, **TIGHT)
        for min_depth in (None, 1e-3):
            _assert_same(
                _outcome(fast_camera_to_level_points, points, roll, pitch, min_depth),
                _outcome(camera_to_level_points, points, roll, pitch, min_depth),
            )


def test_outliners_pixel_map_is_the_intrinsics(rng):
    intrinsics = CameraIntrinsics(fx=301.5, fy=288.25, cx=351.7, cy=247.1)
    outliner = FrameOutliner(SegmentationConfig(), intrinsics, None, 100.0, 0.995)
    uv = rng.uniform(0.0, 720.0, (30, 2))
    np.testing.assert_array_equal(
        (uv - outliner._center) / outliner._focal, intrinsics.pixel_to_normalized(uv)
    )


def test_window_check_equals_its_first_form(rng):
    intrinsics = CameraIntrinsics()
    tracker = ContourFeatureTracker(WINDOW)
    outcomes = set()
    attitudes = rng.uniform(-0.5, 0.5, (300, 2)).tolist() + [[1.5, 0.0], [0.0, -1.6]]
    for roll, pitch in attitudes:
        fast = tracker.outliner.window_in_view(roll, pitch)
        slow = reference_window_in_view(intrinsics, tracker._window, roll, pitch)
        assert fast == slow, (roll, pitch)
        outcomes.add(fast)
    assert outcomes == {True, False}


def test_point_flow_fast_path_equals_the_stacked_interaction_matrix(rng):
    for count in (1, 2, 9, 40):  # scalar and numpy arithmetic
        s = rng.uniform(-1.0, 1.0, (count, 2))
        for Z in (0.5, 7.0, 40.0):
            nu = rng.normal(0.0, 1.0, 6)
            expected = (stacked_interaction_matrix(s, Z) @ nu).reshape(-1, 2)
            np.testing.assert_allclose(fast_point_flow(s, Z, nu), expected, **TIGHT)
    with pytest.raises(ValueError, match="depth"):
        fast_point_flow(s, -1.0, nu)


def _coast_frames(count, inset=(0.5, 0.3)):
    """Rendered coastline frames ``(image, roll, pitch)`` from a drifting,
    rolling drone."""
    config = CoastlineConfig(seed=1)
    renderer = noisy_renderer()
    frames = []
    for k in range(count):
        t = k / 10.0
        roll, pitch = 0.08 * math.sin(t), 0.06 * math.cos(0.7 * t)
        X_WB = RigidTransform(RollPitchYaw(roll, pitch, 0.3 * t), [t, 0.3 * t, 15.0])
        frames.append((renderer.render(X_WB, contour_at(config, t)[0], t), roll, pitch))
    return frames


def _target_frames(count, jump_every=0):
    """Rendered deformable-target frames ``(image, roll, pitch)`` under a
    level, yawing camera (:func:`vision.sample_frames.target_frames`)."""
    return [(image, 0.0, 0.0) for image, _ in target_frames(count, jump_every)]


def test_window_polygon_equals_its_loop_form_on_rendered_coast_frames():
    tracker = ContourFeatureTracker(WINDOW)
    lower, upper = tracker._window
    tested = 0
    for image, roll, pitch in _coast_frames(12):
        status, outline, cut = tracker.outliner.find(image, roll, pitch)
        assert status.has_features and cut
        for N in (4, 6, 8, 12):
            fast = window_polygon(outline.points, lower, upper, N)
            slow = reference_window_polygon(outline.points, lower, upper, N)
            assert (fast is None) == (slow is None)
            if fast is None:
                continue
            tested += 1
            np.testing.assert_allclose(fast.vertices, slow.vertices, **TIGHT)
            np.testing.assert_array_equal(fast.kinds, slow.kinds)
            np.testing.assert_allclose(fast.tangents, slow.tangents, **TIGHT)
            np.testing.assert_allclose(
                fast_vertex_motion_map(fast.kinds, fast.tangents),
                vertex_motion_map(slow.kinds, slow.tangents),
                **TIGHT,
            )
    assert tested >= 30


def test_window_polygon_equals_its_loop_form_on_clipped_random_regions(rng):
    """Regions across corners and edges of the window: corners inside,
    several arcs, arcs of rows and of columns, too many corners."""
    lower, upper = WINDOW_LOWER, WINDOW_UPPER
    found = set()
    for clipped in clipped_random_regions(rng, 150):
        for N in (4, 6, 8, 12):
            fast = window_polygon(clipped, lower, upper, N)
            slow = reference_window_polygon(clipped, lower, upper, N)
            assert (fast is None) == (slow is None)
            if fast is None:
                continue
            found |= set(fast.kinds.tolist())
            np.testing.assert_allclose(fast.vertices, slow.vertices, **TIGHT)
            np.testing.assert_array_equal(fast.kinds, slow.kinds)
            np.testing.assert_allclose(fast.tangents, slow.tangents, **TIGHT)
    assert found == {1, 2, 3, 4, 5}  # every kind but MATERIAL


def test_motion_map_fast_path_equals_the_generic_one_for_any_kinds(rng):
    for _ in range(40):
        N = int(rng.integers(3, 12))
        kinds = rng.integers(0, 6, N)
        angle = rng.uniform(0.0, 2.0 * np.pi, N)
        tangents = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        tangents[0] = [1.0, 1e-3]  # a shallow crossing, capped
        np.testing.assert_allclose(
            fast_vertex_motion_map(kinds, tangents),
            vertex_motion_map(kinds, tangents),
            **TIGHT,
        )


def test_per_axis_filter_equals_the_six_state_filter(rng):
    """Polygons drifting under a twist, with and without a motion map, with
    re-anchorings, interruptions and a repeated time."""
    config = TargetMotionConfig(estimator="filtered")
    fast, slow = (
        FilteredTargetMotion(6, config),
        ReferenceFilteredTargetMotion(6, config),
    )
    base = random_polygon(rng, 6, scale=0.2)
    K = vertex_motion_map(np.array([4, 2, 1, 1, 2, 4]), np.tile([0.3, 0.954], (6, 1)))
    time = 0.0
    for k in range(80):
        time += 1 / 30 if k != 40 else 0.0
        vertices = base + 0.01 * k * np.array([1.0, -0.5]) + rng.normal(0, 1e-3, (6, 2))
        kwargs = {
            "camera_twist": None if k % 11 == 3 else rng.normal(0.0, 0.3, 6),
            "reanchored": k % 17 == 5,
            "motion_map": K if k >= 50 else None,
        }
        if k % 23 == 22:
            fast.interrupt()
            slow.interrupt()
        a = fast.update(vertices, 10.0, time, **kwargs)
        b = slow.update(vertices, 10.0, time, **kwargs)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(
            fast.centroid_velocity, slow.centroid_velocity, rtol=1e-12, atol=1e-14
        )
    velocity = rng.normal(0.0, 1.0, 2)
    np.testing.assert_allclose(
        uniform_material_motion(velocity, None, 5),
        np.tile(np.linalg.lstsq(np.eye(2), velocity, rcond=0.1)[0], 5),
        **TIGHT,
    )


def test_region_outline_equals_its_first_form(rng):
    """Rendered masks of both scenes, random blobs, a full and an empty
    mask, with and without approxPolyDP."""
    segmentation = SegmentationConfig()
    masks = [
        segment_region(image, segmentation)
        for image, _, _ in _coast_frames(3) + _target_frames(3)
    ]
    for _ in range(20):
        blobs = (rng.random((60, 90)) < 0.5).astype(np.uint8) * 255
        masks.append(cv2.morphologyEx(blobs, cv2.MORPH_OPEN, np.ones((3, 3))))
    masks += [np.full((40, 60), 255, np.uint8), np.zeros((40, 60), np.uint8)]
    for mask in masks:
        for downsample, approximation in ((2, 1.0), (1, 0.0), (4, 2.0)):
            fast = region_outline(mask, downsample, approximation)
            slow = reference_region_outline(mask, downsample, approximation)
            assert (fast is None) == (slow is None)
            if fast is not None:
                np.testing.assert_allclose(fast[0], slow[0], **TIGHT)
                assert fast[1] == slow[1]


def test_quality_of_the_trackers_mask_equals_the_image_quality(rng):
    segmentation = SegmentationConfig()
    images = [image for image, _, _ in _coast_frames(2) + _target_frames(2)]
    noisy = images[-1][:, :, :3].copy()
    replaced = rng.random(noisy.shape[:2]) < 0.5
    noisy[replaced] = rng.integers(0, 256, (int(replaced.sum()), 3))
    images += [noisy, np.zeros((480, 720, 3), np.uint8)]
    for image in images:
        mask = segment_region(image, segmentation)
        fast = contour_quality(largest_contour(mask), cv2.countNonZero(mask))
        assert dataclasses.asdict(fast) == dataclasses.asdict(
            region_quality(image, segmentation)
        )


def test_region_of_interest_mask_is_the_images_inside_its_band():
    segmentation = SegmentationConfig()
    image = _target_frames(1)[0][0]
    full = segment_region(image, segmentation)
    band = segmentation.opening_size - 1
    for x0, y0, x1, y1 in [(100, 60, 260, 190), (0, 0, 200, 120), (137, 73, 241, 175)]:
        d = segmentation.downsample
        crop = segment_region(image[y0 * d : y1 * d, x0 * d : x1 * d], segmentation)
        inner = (
            slice(band if y0 else 0, crop.shape[0] - band),
            slice(band if x0 else 0, crop.shape[1] - band),
        )
        np.testing.assert_array_equal(crop[inner], full[y0:y1, x0:x1][inner])


def _state_error(a, b):
    """Centroid [px], relative area [-] and angle [deg] differences."""
    return (
        F * float(np.hypot(*(a[:2] - b[:2]))),
        abs(math.expm1(a[2] - b[2])),
        abs(math.degrees(math.atan(a[3]) - math.atan(b[3]))),
    )


@pytest.mark.parametrize("scene", ["target", "target_jumps", "coastline"])
def test_region_of_interest_gives_the_whole_images_features(scene):
    if scene == "coastline":
        frames, config = _coast_frames(16), WINDOW
    else:
        frames = _target_frames(40, jump_every=7 if scene == "target_jumps" else 0)
        config = ExtractorConfig()
    with_roi = ContourFeatureTracker(config)
    whole = ContourFeatureTracker(dataclasses.replace(config, region_of_interest=False))
    used = fallbacks = 0
    twist = np.array([0.1, 0.0, 0.0, 0.0, 0.0, -0.2])
    for k, (image, roll, pitch) in enumerate(frames):
        kwargs = {"roll": roll, "pitch": pitch, "altitude": 14.0, "time": k / 30.0}
        had_roi = with_roi.outliner.roi() is not None
        a = with_roi.process(image, camera_twist=twist, **kwargs)
        b = whole.process(image, camera_twist=twist, **kwargs)
        used += with_roi.outliner.used_box is not None
        fallbacks += had_roi and with_roi.outliner.used_box is None
        assert a.status == b.status and a.reanchored == b.reanchored
        np.testing.assert_array_equal(a.vertex_kinds, b.vertex_kinds)
        centroid, area, angle = _state_error(a.state, b.state)
        assert centroid < 0.5 and area < 0.01 and angle < 0.2
        np.testing.assert_allclose(a.target_motion, b.target_motion, atol=1e-9)
    assert used >= len(frames) - 1 - (10 if scene == "target_jumps" else 0)
    if scene == "target_jumps":
        assert fallbacks >= 4  # each jump leaves the box


def test_region_of_interest_falls_back_on_clutter_and_lost_frames(rng):
    image = _target_frames(1)[0][0]
    outliner = ContourFeatureTracker().outliner
    assert isinstance(outliner, FrameOutliner)
    assert outliner.find(image, 0.0, 0.0)[0].has_features
    noisy = image[:, :, :3].copy()
    replaced = rng.random(noisy.shape[:2]) < 0.5
    noisy[replaced] = rng.integers(0, 256, (int(replaced.sum()), 3))
    assert not outliner.find(noisy, 0.0, 0.0)[0].has_features
    assert outliner.used_box is None and outliner.roi() is None
    assert outliner.find(image, 0.0, 0.0)[0].has_features
    assert not outliner.find(np.zeros_like(image), 0.0, 0.0)[0].has_features
    assert outliner.used_box is None and outliner.roi() is None


def _frame_fields(frame):
    return (
        frame.status,
        frame.reanchored,
        frame.vertices.tolist(),
        frame.state.tolist(),
        frame.target_motion.tolist(),
        frame.vertex_kinds.tolist(),
    )


def test_a_copied_tracker_goes_on_as_the_original_and_apart_from_it():
    # Drake clones the extractor's state with copy.deepcopy; the tracker's
    # own __deepcopy__ shares only what never changes.
    frames = _coast_frames(12)
    twist = np.array([0.1, 0.0, 0.0, 0.0, 0.0, -0.2])
    original = ContourFeatureTracker(WINDOW)

    def step(tracker, k):
        image, roll, pitch = frames[k]
        kwargs = {"roll": roll, "pitch": pitch, "altitude": 14.0, "time": k / 30.0}
        return _frame_fields(tracker.process(image, camera_twist=twist, **kwargs))

    truth = ContourFeatureTracker(WINDOW)
    expected = [step(truth, k) for k in range(12)]
    for k in range(6):
        step(original, k)
    clone = copy.deepcopy(original)
    # A clone run on other frames leaves the original as it was ...
    for k in (11, 10, 3):
        step(copy.deepcopy(original), k)
    # ... and the original and a clone go on as one tracker would have.
    for k in range(6, 12):
        assert step(original, k) == expected[k]
        assert step(clone, k) == expected[k]
