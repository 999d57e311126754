"""The primitive drone, the Meshcat overlays and the replay in a browser."""

import numpy as np
import pytest
from browser import chromium, screenshot
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, MeshcatVisualizer, Role, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from model.camera import CameraIntrinsics
from systems.camera_view_recorder import CameraViewRecorder
from systems.meshcat_overlay import SceneOverlay, camera_footprint_W
from systems.quadrotor_geometry import QuadrotorGeometry


def test_footprint_of_a_level_camera_is_the_image_rectangle_scaled_by_height():
    intrinsics = CameraIntrinsics()
    X_WB = RigidTransform([3.0, -2.0, 10.0])
    corners = camera_footprint_W(X_WB, intrinsics)
    x_min, x_max, y_min, y_max = intrinsics.normalized_bounds()
    # Camera x is -y_B (= -y_W at zero yaw), camera y is -x_W.
    np.testing.assert_allclose(corners[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.ptp(corners[:, 1]), 10 * (x_max - x_min))
    np.testing.assert_allclose(np.ptp(corners[:, 0]), 10 * (y_max - y_min))
    np.testing.assert_allclose(corners[0], corners[-1])
    # Image top-left (x_min, y_min) is ahead (+x_W) and to the left (+y_W).
    assert corners[0, 0] > 3.0 and corners[0, 1] > -2.0


def test_footprint_moves_backward_when_pitching_nose_down():
    intrinsics = CameraIntrinsics()
    level = camera_footprint_W(RigidTransform([0, 0, 10.0]), intrinsics)
    # Positive pitch about y_B tilts the nose down, so the belly camera
    # looks backwards.
    tilted = camera_footprint_W(
        RigidTransform(RollPitchYaw(0, 0.2, 0), [0, 0, 10.0]), intrinsics
    )
    assert tilted[:4, 0].mean() < level[:4, 0].mean() - 1.0


def _scene(meshcat):
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph())
    pose = builder.AddSystem(
        ConstantValueSource(
            AbstractValue.Make(RigidTransform(RollPitchYaw(0.1, 0, 0.3), [0, 0, 8.0]))
        )
    )
    geometry = QuadrotorGeometry.AddToBuilder(
        builder, pose.get_output_port(), scene_graph, arm_length=0.25
    )
    contour = np.column_stack(
        [np.linspace(-30, 30, 50), 3 * np.sin(np.linspace(0, 6, 50)), np.zeros(50)]
    )
    source = builder.AddSystem(ConstantVectorSource(contour.reshape(-1)))
    overlay = builder.AddSystem(SceneOverlay(meshcat, 50, CameraIntrinsics()))
    builder.Connect(pose.get_output_port(), overlay.get_input_port(0))
    builder.Connect(source.get_output_port(), overlay.get_input_port(1))
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    return builder.Build(), scene_graph, geometry


def test_drone_geometry_is_registered_and_posed():
    meshcat = Meshcat()
    diagram, scene_graph, geometry = _scene(meshcat)
    context = diagram.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    ids = inspector.GetGeometries(geometry.frame_id, Role.kIllustration)
    # Body, two arms, nose, camera and four rotors.
    assert len(ids) == 9
    poses = geometry.get_output_port(0).Eval(geometry.GetMyContextFromRoot(context))
    np.testing.assert_allclose(poses.value(geometry.frame_id).translation(), [0, 0, 8])
    with pytest.raises(ValueError, match="arm_length"):
        QuadrotorGeometry(SceneGraph(), arm_length=-1.0)


def test_overlay_draws_contour_and_footprint():
    meshcat = Meshcat()
    diagram, _, _ = _scene(meshcat)
    context = diagram.CreateDefaultContext()
    diagram.ForcedPublish(context)
    assert meshcat.HasPath("/overlay/contour/0")
    assert meshcat.HasPath("/overlay/footprint/3")
    assert meshcat.HasPath("/drake/visualizer")


@pytest.mark.skipif(chromium() is None, reason="needs chromium (.ci/run installs it)")
def test_static_html_renders_a_non_blank_canvas(tmp_path):
    meshcat = Meshcat()
    diagram, _, _ = _scene(meshcat)
    context = diagram.CreateDefaultContext()
    meshcat.SetCameraPose([-15.0, -15.0, 25.0], [0.0, 0.0, 0.0])
    diagram.ForcedPublish(context)
    html = tmp_path / "replay.html"
    html.write_text(meshcat.StaticHtml())
    # A small scene: a full-size window, for the thin contour to show.
    image = screenshot(html, size=(1000, 700)).astype(float)
    # Not one flat colour, and the yellow contour shows.
    assert image.reshape(-1, 3).std(axis=0).max() > 20
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    yellow = (r > 150) & (g > 130) & (b < 80)
    green = (g > 100) & (r < 60) & (b < 60)
    assert yellow.mean() > 1e-3
    assert green.mean() > 1e-3


def test_overlay_and_recorder_ports_are_held_by_accessors():
    overlay = SceneOverlay(Meshcat(), 50, CameraIntrinsics())
    assert overlay.get_pose_input_port() is overlay.GetInputPort("X_WB")
    assert overlay.get_contour_input_port() is overlay.GetInputPort("contour_W")
    assert overlay.get_contour_input_port().size() == 150
    intrinsics = CameraIntrinsics(fx=300.0)
    recorder = CameraViewRecorder(6, intrinsics)
    for accessor, name in (
        (recorder.get_color_image_input_port, "color_image"),
        (recorder.get_vertices_input_port, "vertices"),
        (recorder.get_status_input_port, "status"),
        (recorder.get_pose_input_port, "X_WB"),
    ):
        assert accessor() is recorder.GetInputPort(name), name
    assert recorder.get_vertices_input_port().size() == 12
    assert recorder.intrinsics == intrinsics
