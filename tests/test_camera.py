"""The downward camera: clipping, projection, rendering, the system."""

import numpy as np
import pytest
from conftest import add_flying_camera
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageRgba8U

from model.camera import CameraIntrinsics
from model.clipping import clip_polygon_to_box, clip_polygon_to_half_space
from model.frames import R_BC
from systems.camera import DownwardCamera
from vision.contours import CoastlineConfig, contour_at, num_contour_points
from vision.rendering import (
    SAND_RGB,
    SEA_RGB,
    DownwardCameraConfig,
    GroundRenderer,
    project_ground_polygon,
)


def _area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def _square(center, half):
    c = np.asarray(center, dtype=float)
    return np.array(
        [
            c + [-half, -half, 0],
            c + [half, -half, 0],
            c + [half, half, 0],
            c + [-half, half, 0],
        ]
    )


def test_clipping():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    half = clip_polygon_to_half_space(square, 1.5 - square[:, 0])
    assert _area(half) == pytest.approx(3.0)
    assert clip_polygon_to_half_space(square, square[:, 0] - 5.0).shape == (0, 2)
    boxed = clip_polygon_to_box(square, (0.5, -1.0), (1.0, 1.0))
    assert _area(boxed) == pytest.approx(0.5)


def test_projection_of_a_square_below_a_level_camera():
    intrinsics = CameraIntrinsics()
    X_WC = RigidTransform(RotationMatrix(R_BC), [0.0, 0.0, 10.0])
    uv = project_ground_polygon(intrinsics, X_WC, _square([0, 0, 0], 1.0))
    side = 2.0 * intrinsics.fx / 10.0
    assert abs(_area(uv)) == pytest.approx(side**2)
    np.testing.assert_allclose(uv.mean(axis=0), [intrinsics.cx, intrinsics.cy])
    # A polygon far behind a tilted camera is clipped, never folded back.
    tilted = RigidTransform(
        RollPitchYaw(0.0, 0.6, 0.0).ToRotationMatrix().multiply(RotationMatrix(R_BC)),
        [0.0, 0.0, 10.0],
    )
    far = _square([1000.0, 0.0, 0.0], 200.0)  # ahead; the camera looks back
    assert project_ground_polygon(intrinsics, tilted, far).shape[0] == 0


def test_rendered_coverage_matches_the_projection():
    """Fill accuracy: area within 1 % (the fill dilates the edge by up to
    0.5 / supersampling px), centroid within 0.1 px."""
    renderer = GroundRenderer(DownwardCameraConfig())
    X_WC = RigidTransform(
        RollPitchYaw(0.1, -0.05, 0.4).ToRotationMatrix().multiply(RotationMatrix(R_BC)),
        [0.3, -0.2, 12.0],
    )
    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    ellipse = np.stack([3 * np.cos(theta), 1.5 * np.sin(theta), 0 * theta], axis=1)
    coverage = renderer.region_coverage(X_WC, ellipse)
    uv = project_ground_polygon(renderer.config.intrinsics, X_WC, ellipse)
    area = abs(_area(uv))
    assert coverage.sum() == pytest.approx(area, rel=1e-2)
    v, u = np.indices(coverage.shape) + 0.5
    center = np.array([(coverage * u).sum(), (coverage * v).sum()]) / coverage.sum()
    x, y = uv[:, 0], uv[:, 1]
    d = x * np.roll(y, -1) - np.roll(x, -1) * y
    expected = np.array(
        [np.sum((x + np.roll(x, -1)) * d), np.sum((y + np.roll(y, -1)) * d)]
    )
    np.testing.assert_allclose(center, expected / (6 * _area(uv)), atol=0.1)


def test_image_top_is_the_forward_direction_and_colours():
    renderer = GroundRenderer(DownwardCameraConfig(texture_contrast=0.0))
    X_WB = RigidTransform(RollPitchYaw(0, 0, 0), [0.0, 0.0, 10.0])
    # A target 4 m ahead (+x_B) and 3 m left (+y_B): upper left of the image.
    image = renderer.render(X_WB, _square([4.0, 3.0, 0.0], 0.5))
    assert image.shape == (480, 720, 4) and image.dtype == np.uint8
    v, u = np.nonzero(image[..., 2] > 140)
    assert u.mean() == pytest.approx(360 - 3.0 * 252.07 / 10, abs=0.5)
    assert v.mean() == pytest.approx(240 - 4.0 * 252.07 / 10, abs=0.5)
    np.testing.assert_array_equal(image[v[0], u[0], :3], SEA_RGB)
    np.testing.assert_array_equal(image[470, 710, :3], SAND_RGB)
    assert np.all(image[..., 3] == 255)


def test_noise_and_texture_are_seeded():
    p_WP, _ = contour_at(CoastlineConfig(), 0.0)
    X_WB = RigidTransform(RollPitchYaw(0.05, 0.0, 0.3), [0.0, 0.0, 15.0])
    config = DownwardCameraConfig(noise_std=5.0, blur_sigma=0.8, seed=3)
    a = GroundRenderer(config).render(X_WB, p_WP, 1.0)
    b = GroundRenderer(config).render(X_WB, p_WP, 1.0)
    np.testing.assert_array_equal(a, b)
    next_frame = GroundRenderer(config).render(X_WB, p_WP, 1.0 + 1 / 30)
    assert np.any(a != next_frame)  # the noise changes every frame
    config.seed = 4
    other = GroundRenderer(config).render(X_WB, p_WP, 1.0)
    assert np.abs(a.astype(int) - other).mean() > 1.0
    noise = a.astype(float) - GroundRenderer(
        DownwardCameraConfig(blur_sigma=0.8, seed=3)
    ).render(X_WB, p_WP, 1.0)
    assert np.std(noise[..., :3]) == pytest.approx(5.0, rel=0.1)


def test_invalid_configuration_names_the_field():
    for kwargs, field in [
        ({"frame_rate": 0.0}, "frame_rate"),
        ({"region_rgb": [0, 0, 300]}, "region_rgb"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"supersampling": 0}, "supersampling"),
    ]:
        with pytest.raises(ValueError, match=field):
            DownwardCameraConfig(**kwargs)
    with pytest.raises(ValueError, match="num_contour_points"):
        DownwardCamera(2)


def test_camera_system_renders_at_its_frame_rate():
    scenario = CoastlineConfig(seed=1)
    builder = DiagramBuilder()
    nu_C = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    _, body, camera, _ = add_flying_camera(builder, scenario, nu_C)
    diagram = builder.Build()
    port = camera.get_color_image_output_port()
    assert port.get_name() == "color_image"
    assert camera.get_pose_input_port().get_name() == "X_WB"
    assert camera.get_contour_input_port().size() == 3 * num_contour_points(scenario)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    body.GetMyMutableContextFromRoot(root).SetContinuousState([0, 0, 15, 0, 0, 0])
    context = camera.GetMyContextFromRoot(root)
    simulator.Initialize()
    first = port.Eval(context)
    assert isinstance(first, ImageRgba8U)
    assert (first.width(), first.height()) == (720, 480)
    expected = GroundRenderer(camera.config).render(
        RigidTransform([0.0, 0.0, 15.0]), contour_at(scenario, 0.0)[0], 0.0
    )
    np.testing.assert_array_equal(first.data, expected)
    simulator.AdvanceTo(0.02)  # between samples: the frame of t = 0
    np.testing.assert_array_equal(port.Eval(context).data, expected)
    sample = 1.0 / 30.0
    simulator.AdvanceTo(sample)
    X_WB = body.get_pose_output_port().Eval(body.GetMyContextFromRoot(root))
    assert X_WB.translation()[2] == pytest.approx(15.0)
    assert np.linalg.norm(X_WB.translation()[:2]) == pytest.approx(2.0 * sample)
    simulator.AdvanceTo(0.04)  # after the sample at 1/30 s
    assert np.any(port.Eval(context).data != expected)
    # The frame of the sample at 1/30 s: the pose and contour of then,
    # rendered when the port is evaluated later.
    expected = GroundRenderer(camera.config).render(
        X_WB, contour_at(scenario, sample)[0], sample
    )
    np.testing.assert_array_equal(port.Eval(context).data, expected)


@pytest.mark.parametrize("texture", [False, True])
def test_rendering_into_an_array_gives_the_same_image(texture):
    renderer = GroundRenderer(
        DownwardCameraConfig(texture=texture, noise_std=3.0, blur_sigma=0.7)
    )
    X_WB = RigidTransform(RollPitchYaw(0.02, -0.03, 0.4), [1.0, 0.5, 15.0])
    contour = contour_at(CoastlineConfig(seed=2), 0.5)[0]
    out = np.full((480, 720, 4), 7, np.uint8)
    assert renderer.render(X_WB, contour, 0.5, out=out) is out
    np.testing.assert_array_equal(out, renderer.render(X_WB, contour, 0.5))
    with pytest.raises(ValueError, match="out must be"):
        renderer.render(X_WB, contour, 0.5, out=np.zeros((480, 720, 3), np.uint8))
