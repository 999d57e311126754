"""Pieces both closed-loop diagrams share: sensing, NMPC, loggers, Meshcat.

The sensing and control chain of the paper (section "Implementation
Details"): contour -> :class:`DownwardCamera` -> :class:`ContourFeatureExtractor`
-> :class:`VisualServoMpcSystem`, with the loggers the figures need.
"""

import dataclasses

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from control.moments_ibvs import MomentsIbvs
from systems.camera import DownwardCamera
from systems.camera_view_recorder import CameraViewRecorder
from systems.feature_extractor import ContourFeatureExtractor
from systems.meshcat_overlay import SceneOverlay
from systems.moments_ibvs import MomentsIbvsSystem
from systems.vs_nmpc import VisualServoMpcSystem

__all__ = [
    "ControllerFieldOfView",
    "SensingAndControl",
    "AddSensingAndControl",
    "AddMeshcat",
    "ConfigureMeshcatView",
]


@dataclasses.dataclass
class SensingAndControl:
    """The systems and loggers :func:`AddSensingAndControl` added."""

    camera: DownwardCamera
    extractor: ContourFeatureExtractor
    mpc: VisualServoMpcSystem | MomentsIbvsSystem  # the controller
    loggers: dict
    recorder: CameraViewRecorder | None


def ControllerFieldOfView(scenario) -> list[float]:
    """The field of view of the controller's L1 barrier: the extractor's
    level window, in the normalized coordinates of the intrinsics the
    extractor believes."""
    return scenario.extractor_intrinsics.field_of_view(
        scenario.extractor.level_window_inset
    )


def AddSensingAndControl(
    builder: DiagramBuilder,
    scenario,
    contour_port,
    num_contour_points: int,
    X_WB_port,
    x_desired: np.ndarray,
    record_video: bool = True,
    moments_ibvs: MomentsIbvs | None = None,
) -> SensingAndControl:
    """Adds camera, extractor, controller, the desired state and the loggers.

    The controller is ``scenario.controller``: the paper's NMPC
    (``"vs_nmpc"``), or the classical moment IBVS (``"moments_ibvs"``, whose
    law ``moments_ibvs`` the caller builds from the desired view). The
    camera and the extractor take their seeds from ``scenario.seed``.
    The caller connects the extractor's ``camera_twist`` input (the twist
    actually applied) and the NMPC's outputs to the vehicle.
    """
    camera_config = dataclasses.replace(scenario.camera, seed=scenario.seed)
    camera = builder.AddNamedSystem(
        "camera", DownwardCamera(num_contour_points, camera_config)
    )
    builder.Connect(contour_port, camera.get_contour_input_port())
    builder.Connect(X_WB_port, camera.get_pose_input_port())
    extractor = builder.AddNamedSystem(
        "feature_extractor",
        ContourFeatureExtractor(scenario.extractor, scenario.extractor_intrinsics),
    )
    builder.Connect(
        camera.get_color_image_output_port(), extractor.get_color_image_input_port()
    )
    builder.Connect(X_WB_port, extractor.get_pose_input_port())
    N = scenario.extractor.num_vertices
    period = 1.0 / scenario.mpc_rate
    field_of_view = ControllerFieldOfView(scenario)
    if scenario.controller == "moments_ibvs":
        if moments_ibvs is None:
            raise ValueError("controller 'moments_ibvs' needs its MomentsIbvs law")
        mpc = builder.AddNamedSystem(
            "moments_ibvs",
            MomentsIbvsSystem(
                moments_ibvs, N, scenario.mpc.barrier.params(field_of_view), period
            ),
        )
        for name in ("vertices", "status"):
            builder.Connect(extractor.GetOutputPort(name), mpc.GetInputPort(name))
    else:
        mpc = builder.AddNamedSystem(
            "vs_nmpc",
            VisualServoMpcSystem(scenario.mpc, N, field_of_view=field_of_view),
        )
        for name in ("vertices", "state", "depth", "status", "target_motion"):
            builder.Connect(extractor.GetOutputPort(name), mpc.GetInputPort(name))
        desired = builder.AddNamedSystem("x_desired", ConstantVectorSource(x_desired))
        builder.Connect(desired.get_output_port(), mpc.GetInputPort("x_desired"))

    loggers = {}
    for key, port in (
        ("features", extractor.GetOutputPort("state")),
        ("status", extractor.GetOutputPort("status")),
        ("camera_twist", mpc.GetOutputPort("camera_twist")),
        ("mpc_stats", mpc.GetOutputPort("stats")),
    ):
        loggers[key] = LogVectorOutput(port, builder, publish_period=period)
        loggers[key].set_name(f"log_{key}")

    recorder = None
    if record_video:
        recorder = builder.AddNamedSystem(
            "camera_view_recorder",
            CameraViewRecorder(
                N,
                scenario.extractor_intrinsics,
                period=scenario.visualization.video_period,
                scale=scenario.visualization.video_scale,
            ),
        )
        builder.Connect(
            camera.get_color_image_output_port(), recorder.GetInputPort("color_image")
        )
        builder.Connect(
            extractor.GetOutputPort("vertices"), recorder.GetInputPort("vertices")
        )
        builder.Connect(
            extractor.GetOutputPort("status"), recorder.GetInputPort("status")
        )
        builder.Connect(X_WB_port, recorder.GetInputPort("X_WB"))
    return SensingAndControl(camera, extractor, mpc, loggers, recorder)


def AddMeshcat(
    builder,
    scene_graph,
    meshcat: Meshcat,
    scenario,
    X_WB_port,
    contour_port,
    num_contour_points,
    closed_contour: bool,
):
    """Adds the visualizer and the overlays; returns the visualizer."""
    visualization = scenario.visualization
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder,
        scene_graph,
        meshcat,
        MeshcatVisualizerParams(publish_period=visualization.publish_period),
    )
    overlay = builder.AddNamedSystem(
        "scene_overlay",
        SceneOverlay(
            meshcat,
            num_contour_points,
            scenario.camera.intrinsics,
            period=visualization.overlay_period,
            radius=visualization.contour_radius,
            trail_length=visualization.trail_length,
            closed_contour=closed_contour,
        ),
    )
    builder.Connect(X_WB_port, overlay.GetInputPort("X_WB"))
    builder.Connect(contour_port, overlay.GetInputPort("contour_W"))
    return visualizer


def ConfigureMeshcatView(meshcat: Meshcat, camera_in_world, target_in_world):
    """Lights for a scene hundreds of metres wide, no grid, a far camera."""
    meshcat.SetProperty("/Lights/AmbientLight/<object>", "intensity", 2.5)
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Cameras/default/rotated/<object>", "far", 5000.0)
    meshcat.SetProperty("/Cameras/default/rotated/<object>", "near", 0.5)
    meshcat.SetCameraPose(
        np.asarray(camera_in_world, float), np.asarray(target_in_world, float)
    )
