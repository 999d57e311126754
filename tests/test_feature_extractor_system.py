"""The feature extractor as a Drake system and the tracker's argument checks:
ports, image delay, sample rate, bad inputs, and regions too small or too
noisy to be valid."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import add_flying_camera
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageRgba8U
from test_feature_extractor import TARGET_CAMERA, F, _extract, _pose

from model.frames import R_BC
from model.status import FeatureStatus
from systems.feature_extractor import ContourFeatureExtractor
from vision.contours import (
    CoastlineConfig,
    contour_at,
    deformable_target_preset,
)
from vision.rendering import (
    GRASS_RGB,
    TARGET_RGB,
    DownwardCameraConfig,
    GroundRenderer,
)
from vision.tracking import ContourFeatureTracker, ExtractorConfig


def test_extractor_system_in_a_diagram():
    """Source -> camera -> extractor on a free camera: ports, delay, output."""
    scenario = CoastlineConfig(seed=2)
    builder = DiagramBuilder()
    nu_C = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, body, camera, twist = add_flying_camera(builder, scenario, nu_C)
    extractor = builder.AddSystem(ContourFeatureExtractor())
    builder.Connect(twist.get_output_port(), extractor.get_camera_twist_input_port())
    builder.Connect(body.get_pose_output_port(), extractor.get_pose_input_port())
    builder.Connect(
        camera.get_color_image_output_port(), extractor.get_color_image_input_port()
    )
    diagram = builder.Build()
    N = extractor.config.num_vertices
    sizes = {"vertices": 2 * N, "state": 4, "depth": 1, "status": 1}
    for name, size in sizes.items():
        assert extractor.GetOutputPort(name).size() == size
    assert extractor.GetOutputPort("target_motion").size() == 2 * N
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    body_context = body.GetMyMutableContextFromRoot(root)
    body_context.SetContinuousState([0.0, 0.0, 15.0, 0.0, 0.0, 0.3])
    simulator.AdvanceTo(1.0)
    context = extractor.GetMyContextFromRoot(root)
    status = extractor.get_status_output_port().Eval(context)[0]
    assert status == FeatureStatus.PARTIAL
    for port in ("vertices", "state", "depth", "target_motion"):
        assert np.all(np.isfinite(extractor.GetOutputPort(port).Eval(context)))
    assert extractor.get_depth_output_port().Eval(context)[0] == pytest.approx(15.0)
    # The update at t_k pairs the image rendered at t_(k-1) with the pose
    # sampled then: the extractor's last update (at 29/30 s) is a tracker fed
    # the frames of 0, 0, 1/30, ..., 28/30 s. Roll and pitch are held at
    # zero, so C is the level camera V and the twist in V is nu_C.
    renderer = GroundRenderer(DownwardCameraConfig())
    tracker = ContourFeatureTracker()
    R_WB = RollPitchYaw(0, 0, 0.3).ToRotationMatrix()
    v_W = R_WB.matrix() @ R_BC @ nu_C[:3]
    for j in [0, *range(29)]:
        t = j / 30.0
        X_WB = RigidTransform(R_WB, [t * v_W[0], t * v_W[1], 15.0])
        image = renderer.render(X_WB, contour_at(scenario, t)[0], t)
        expected = tracker.process(image, altitude=15.0, time=t, camera_twist=nu_C)
    vertices = extractor.get_vertices_output_port().Eval(context).reshape(-1, 2)
    assert F * np.abs(vertices - expected.vertices).max() < 0.05
    motion = extractor.get_target_motion_output_port().Eval(context)
    np.testing.assert_allclose(motion, expected.target_motion, atol=1e-3)


def test_extractor_system_without_image_delay_and_bad_arguments():
    """image_delay=0 pairs each image with the pose sampled with it."""
    p_WP, _ = contour_at(deformable_target_preset("pulsing_blob"), 0.0)
    X_WB = _pose((0.1, -0.05, 0.2), [0.2, 0.1, 12.0])
    image = ImageRgba8U(720, 480)
    image.mutable_data[:] = GroundRenderer(TARGET_CAMERA).render(X_WB, p_WP)
    extractor = ContourFeatureExtractor(image_delay=0)
    context = extractor.CreateDefaultContext()
    assert extractor.get_status_output_port().Eval(context)[0] == FeatureStatus.LOST
    assert np.all(np.isfinite(extractor.get_state_output_port().Eval(context)))
    extractor.get_color_image_input_port().FixValue(context, image)
    extractor.get_pose_input_port().FixValue(context, X_WB)
    simulator = Simulator(extractor, context)
    simulator.AdvanceTo(0.01)  # the update at t = 0, camera_twist unconnected
    expected = _extract(GroundRenderer(TARGET_CAMERA), p_WP, X_WB)
    assert extractor.get_status_output_port().Eval(context)[0] == FeatureStatus.VALID
    np.testing.assert_allclose(
        extractor.get_vertices_output_port().Eval(context),
        expected.vertices.reshape(-1),
        atol=1e-12,
    )
    assert extractor.get_depth_output_port().Eval(context)[0] == pytest.approx(12.0)
    with pytest.raises(ValueError, match="image_delay"):
        ContourFeatureExtractor(image_delay=2)


def test_extractor_samples_at_the_frame_rate_it_is_given():
    """The rate is the camera's, passed to the system, not a config field."""
    assert "frame_rate" not in {f.name for f in dataclasses.fields(ExtractorConfig)}
    p_WP, _ = contour_at(deformable_target_preset("pulsing_blob"), 0.0)
    X_WB = _pose((0.0, 0.0, 0.2), [0.2, 0.1, 12.0])
    image = ImageRgba8U(720, 480)
    image.mutable_data[:] = GroundRenderer(TARGET_CAMERA).render(X_WB, p_WP)
    for rate, last_sample in [(10.0, 0.2), (30.0, 7.0 / 30.0)]:
        extractor = ContourFeatureExtractor(image_delay=0, frame_rate=rate)
        assert extractor.frame_rate == rate
        context = extractor.CreateDefaultContext()
        extractor.get_color_image_input_port().FixValue(context, image)
        extractor.get_pose_input_port().FixValue(context, X_WB)
        Simulator(extractor, context).AdvanceTo(0.25)
        memory = context.get_abstract_state(0).get_value()
        assert memory.tracker.last.time == pytest.approx(last_sample)
    for bad in (0.0, -30.0, math.inf, math.nan, "30"):
        with pytest.raises(ValueError, match="frame_rate"):
            ContourFeatureExtractor(frame_rate=bad)


def test_tracker_rejects_a_bad_camera_twist():
    tracker = ContourFeatureTracker()
    black = np.zeros((480, 720, 4), np.uint8)
    for bad in ([0.0] * 5, [0.0, 0.0, np.nan, 0.0, 0.0, 0.0]):
        with pytest.raises(ValueError, match="camera_twist"):
            tracker.process(black, camera_twist=bad)


def test_tracker_refuses_non_finite_time_and_non_positive_altitude():
    image = np.zeros((480, 720, 3), np.uint8)
    tracker = ContourFeatureTracker()
    for kwargs, error, name in (
        ({"time": math.nan}, ValueError, "time"),
        ({"roll": math.inf}, ValueError, "roll"),
        ({"altitude": 0.0}, ValueError, "altitude"),
        ({"altitude": -3.0}, ValueError, "altitude"),
        ({"pitch": "0"}, TypeError, "pitch"),
    ):
        with pytest.raises(error, match=name):
            tracker.process(image, **kwargs)
    # A NaN altitude keeps the last depth, as documented.
    assert tracker.process(image, altitude=math.nan).depth == tracker.last.depth


def _square_image(side, rng):
    """A target-coloured square of ``side`` px on grass, with noise."""
    image = np.empty((480, 720, 3), np.float64)
    image[:] = GRASS_RGB
    top, left = 240 - side // 2, 360 - side // 2
    image[top : top + side, left : left + side] = TARGET_RGB
    image += rng.normal(0.0, 3.0, image.shape)
    return np.clip(image, 0, 255).astype(np.uint8)


def test_tiny_regions_and_noise_are_not_valid(rng):
    """11-13 px squares (area off by up to 31 %) and a target under 50 %
    pixel noise were VALID; a 40 px square and 20 % noise stay VALID."""
    for side in (11, 12, 13):
        frame = ContourFeatureTracker().process(_square_image(side, rng), altitude=10.0)
        assert frame.status == FeatureStatus.LOST, side
    frame = ContourFeatureTracker().process(_square_image(40, rng), altitude=10.0)
    assert frame.status == FeatureStatus.VALID
    p_WP, _ = contour_at(deformable_target_preset("pulsing_blob"), 0.0)
    clean = GroundRenderer(TARGET_CAMERA).render(_pose((0, 0, 0), [0, 0, 12]), p_WP)
    statuses = {}
    for fraction in (0.2, 0.5):
        statuses[fraction] = []
        for seed in range(20):
            noise = np.random.default_rng(seed)
            image = clean[:, :, :3].copy()
            replaced = noise.random(image.shape[:2]) < fraction
            image[replaced] = noise.integers(0, 256, (int(replaced.sum()), 3))
            frame = ContourFeatureTracker().process(image, altitude=12.0)
            statuses[fraction].append(frame.status)
    assert all(s == FeatureStatus.VALID for s in statuses[0.2])
    assert not any(s.has_features for s in statuses[0.5])


def test_a_copied_extractor_memory_goes_on_apart_from_the_original():
    # Drake clones the abstract state with copy.deepcopy at every update:
    # the tracker is copied, the pending sample (replaced whole) shared.
    import copy

    from systems.feature_extractor import _ExtractorMemory

    p_WP, _ = contour_at(deformable_target_preset("pulsing_blob"), 0.0)
    renderer = GroundRenderer(TARGET_CAMERA)
    images = [
        renderer.render(_pose((0.0, 0.0, 0.1 * k), [0.02 * k, 0.0, 12.0]), p_WP)
        for k in range(4)
    ]
    memory, truth = _ExtractorMemory(ContourFeatureTracker()), ContourFeatureTracker()
    memory.pending = (0.0, 0.0, 0.0, 12.0, np.zeros(6))
    for tracker in (memory.tracker, truth):
        tracker.process(images[0], altitude=12.0, time=0.0)
    clone = copy.deepcopy(memory)
    assert clone.tracker is not memory.tracker and clone.pending is memory.pending
    clone.tracker.process(images[3], altitude=12.0, time=1.0)
    clone.pending = None
    for k in (1, 2):
        a = memory.tracker.process(images[k], altitude=12.0, time=k / 30.0)
        b = truth.process(images[k], altitude=12.0, time=k / 30.0)
        assert a.status == b.status and a.status.has_features
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.target_motion, b.target_motion)
    assert memory.pending == (0.0, 0.0, 0.0, 12.0, memory.pending[4])


def test_extractor_reads_its_image_in_place_and_leaves_it_as_it_was():
    # The update reads the input's image in place: its features are those
    # of the tracker on a copy, bit for bit, and the image is intact.
    p_WP, _ = contour_at(deformable_target_preset("pulsing_blob"), 0.0)
    X_WB = _pose((0.1, -0.05, 0.2), [0.2, 0.1, 12.0])
    image = ImageRgba8U(720, 480)
    image.mutable_data[:] = GroundRenderer(TARGET_CAMERA).render(X_WB, p_WP)
    pixels = image.data.copy()
    extractor = ContourFeatureExtractor(image_delay=0)
    context = extractor.CreateDefaultContext()
    extractor.get_color_image_input_port().FixValue(context, image)
    extractor.get_pose_input_port().FixValue(context, X_WB)
    Simulator(extractor, context).AdvanceTo(0.05)  # updates at 0 and 1/30 s
    tracker = ContourFeatureTracker()
    rpy = RollPitchYaw(X_WB.rotation())
    for t in (0.0, 1.0 / 30.0):
        frame = tracker.process(
            pixels.copy(),
            roll=rpy.roll_angle(),
            pitch=rpy.pitch_angle(),
            altitude=12.0,
            time=t,
        )
    np.testing.assert_array_equal(
        extractor.get_vertices_output_port().Eval(context), frame.vertices.reshape(-1)
    )
    np.testing.assert_array_equal(
        extractor.get_target_motion_output_port().Eval(context), frame.target_motion
    )
    fixed = extractor.get_color_image_input_port().Eval(context)
    np.testing.assert_array_equal(fixed.data, pixels)
