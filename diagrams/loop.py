"""Pieces both closed-loop diagrams share: sensing, control, loggers, Meshcat.

The sensing and control chain of the paper (section "Implementation
Details"): contour -> :class:`DownwardCamera` -> :class:`ContourFeatureExtractor`
-> :class:`VisualServoMpcSystem` (or the :class:`MomentsIbvsSystem`), with
the loggers the figures need (:func:`AddSensingAndControl`); and the tail
of every factory: the vehicle's logger, the Meshcat scene, the build and
the name (:func:`BuildClosedLoopDiagram`).
"""

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, SceneGraph
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    VectorLogSink,
)

from control.moments_ibvs import MomentsIbvs
from control.moments_nmpc import MomentGoal
from control.policy import TargetSearch
from diagrams.faults import AddDepthError, AddImageFaults, AddSolverFaults
from diagrams.scenarios import SensingAndControlConfig
from systems.camera import DownwardCamera
from systems.camera_view_recorder import CameraViewRecorder
from systems.capture_pose import CapturePose
from systems.contour_source import EvolvingContourSource
from systems.feature_extractor import ContourFeatureExtractor
from systems.meshcat_overlay import SceneOverlay
from systems.moments_ibvs import MomentsIbvsSystem
from systems.moments_nmpc import MomentsNmpcSystem
from systems.quadrotor_geometry import QuadrotorGeometry
from systems.vs_nmpc import VisualServoMpcSystem

__all__ = [
    "VEHICLE_LOG_PERIOD",
    "SensingAndControl",
    "AddSensingAndControl",
    "MeshcatScene",
    "ClosedLoopDiagram",
    "BuildClosedLoopDiagram",
]

# Sampling period of the vehicle's state, for the path figure [s].
VEHICLE_LOG_PERIOD = 0.05


@dataclasses.dataclass
class SensingAndControl:
    """The systems and loggers :func:`AddSensingAndControl` added."""

    camera: DownwardCamera
    extractor: ContourFeatureExtractor
    # The paper's NMPC, or a moment controller in its place.
    controller: VisualServoMpcSystem | MomentsNmpcSystem | MomentsIbvsSystem
    # Keyed "features", "status", "camera_twist", "mpc_stats".
    loggers: dict[str, VectorLogSink]
    recorder: CameraViewRecorder | None  # None without video


def AddSensingAndControl(
    builder: DiagramBuilder,
    scenario: SensingAndControlConfig,
    contour_port: OutputPort,
    num_contour_points: int,
    X_WB_port: OutputPort,
    x_desired: np.ndarray,
    record_video: bool = True,
    moments_ibvs: MomentsIbvs | None = None,
) -> SensingAndControl:
    """Adds camera, extractor, controller, the desired state and the loggers.

    The controller is ``scenario.controller``: the paper's NMPC
    (``"vs_nmpc"``), the image-moment NMPC (``"moments_nmpc"``, with
    ``scenario.mpc``'s weights and the goal of ``moments_ibvs``) or the
    classical moment IBVS (``"moments_ibvs"``, whose law ``moments_ibvs``
    the caller builds from the desired view); each runs, and its outputs
    are logged, every ``scenario.mpc.dt``. The
    camera renders with ``scenario.camera.intrinsics``; the extractor, the
    recorder and the controller's barrier use the believed intrinsics
    (``scenario.believed_intrinsics()``). The camera and the extractor take
    their seeds from ``scenario.seed``. The image, depth and solver faults
    of ``scenario.faults`` are wired here by :mod:`diagrams.faults` (the
    extractor and the recorder receive the faulted image). With a believed
    image latency (``scenario.mpc.measurement_latency``) of ``D >= 1``
    camera frames the extractor reads the pose of its images' capture time
    (:class:`systems.capture_pose.CapturePose`, named ``capture_pose``),
    as a system that knows its images' capture times pairs them. The
    caller connects the extractor's camera-twist input (the twist actually
    applied) and the controller's outputs to the vehicle.

    Args:
        builder: where the systems are added.
        scenario: the scenario's sensing and control part.
        contour_port: the contour in W, ``3 M`` values [m].
        num_contour_points: M.
        X_WB_port: the body pose in W (abstract ``RigidTransform``).
        x_desired: ``(4,)`` the NMPC's desired polygon state.
        record_video: add a :class:`CameraViewRecorder`.
        moments_ibvs: the moment IBVS law of the desired view, needed for
            ``"moments_ibvs"`` and ``"moments_nmpc"``.

    Raises:
        ValueError: for ``"moments_ibvs"`` or ``"moments_nmpc"`` without
            ``moments_ibvs``.
    """
    believed = scenario.believed_intrinsics()
    period = scenario.mpc.dt
    camera_config = dataclasses.replace(scenario.camera, seed=scenario.seed)
    camera = builder.AddNamedSystem(
        "camera", DownwardCamera(num_contour_points, camera_config)
    )
    builder.Connect(contour_port, camera.get_contour_input_port())
    builder.Connect(X_WB_port, camera.get_pose_input_port())
    extractor = builder.AddNamedSystem(
        "feature_extractor",
        ContourFeatureExtractor(
            scenario.extractor, believed, frame_rate=scenario.camera.frame_rate
        ),
    )
    image_port = AddImageFaults(builder, scenario, camera, X_WB_port)
    builder.Connect(image_port, extractor.get_color_image_input_port())
    frame_rate = scenario.camera.frame_rate
    # Whole frames, rounded as systems.image_faults rounds the injected one.
    latency_frames = math.floor(scenario.mpc.measurement_latency * frame_rate + 0.5)
    pose_port = X_WB_port
    if latency_frames >= 1:
        capture = builder.AddNamedSystem(
            "capture_pose", CapturePose(latency_frames, frame_rate)
        )
        builder.Connect(X_WB_port, capture.get_pose_input_port())
        pose_port = capture.get_captured_pose_output_port()
    builder.Connect(pose_port, extractor.get_pose_input_port())
    N = scenario.extractor.num_vertices
    field_of_view = scenario.controller_field_of_view()
    if scenario.controller in ("moments_ibvs", "moments_nmpc") and moments_ibvs is None:
        raise ValueError(
            f"controller {scenario.controller!r} needs the MomentsIbvs law of "
            f"the desired view"
        )
    # Every controller searches alike for a target out of view.
    search = TargetSearch(scenario.search, np.asarray(x_desired)[:2])
    if scenario.controller == "moments_ibvs":
        controller = builder.AddNamedSystem(
            "moments_ibvs",
            MomentsIbvsSystem(
                moments_ibvs,
                N,
                scenario.mpc.barrier.params(field_of_view),
                period,
                search=search,
            ),
        )
    elif scenario.controller == "moments_nmpc":
        # The moment goal is the IBVS law's: the desired view's features.
        goal = MomentGoal(
            list(moments_ibvs.desired),
            moments_ibvs.desired_depth,
            moments_ibvs.desired_area,
        )
        controller = builder.AddNamedSystem(
            "moments_nmpc",
            MomentsNmpcSystem(
                scenario.mpc, N, goal, field_of_view=field_of_view, search=search
            ),
        )
        builder.Connect(
            AddDepthError(builder, scenario, extractor.get_depth_output_port()),
            controller.get_depth_input_port(),
        )
        AddSolverFaults(scenario, controller.mpc)
    else:
        controller = builder.AddNamedSystem(
            "vs_nmpc",
            VisualServoMpcSystem(
                scenario.mpc, N, field_of_view=field_of_view, search=search
            ),
        )
        builder.Connect(
            extractor.get_state_output_port(), controller.get_state_input_port()
        )
        builder.Connect(
            AddDepthError(builder, scenario, extractor.get_depth_output_port()),
            controller.get_depth_input_port(),
        )
        AddSolverFaults(scenario, controller.mpc)
        builder.Connect(
            extractor.get_target_motion_output_port(),
            controller.get_target_motion_input_port(),
        )
        builder.Connect(
            extractor.get_vertex_kinds_output_port(),
            controller.get_vertex_kinds_input_port(),
        )
        builder.Connect(
            extractor.get_vertex_tangents_output_port(),
            controller.get_vertex_tangents_input_port(),
        )
        desired = builder.AddNamedSystem("x_desired", ConstantVectorSource(x_desired))
        builder.Connect(
            desired.get_output_port(), controller.get_x_desired_input_port()
        )
    builder.Connect(
        extractor.get_vertices_output_port(), controller.get_vertices_input_port()
    )
    builder.Connect(
        extractor.get_status_output_port(), controller.get_status_input_port()
    )

    loggers = {}
    for key, port in (
        ("features", extractor.get_state_output_port()),
        ("status", extractor.get_status_output_port()),
        ("camera_twist", controller.get_camera_twist_output_port()),
        ("mpc_stats", controller.get_stats_output_port()),
    ):
        loggers[key] = LogVectorOutput(port, builder, publish_period=period)
        loggers[key].set_name(f"log_{key}")

    recorder = None
    if record_video:
        recorder = builder.AddNamedSystem(
            "camera_view_recorder",
            CameraViewRecorder(
                N,
                believed,
                period=scenario.visualization.video_period,
                scale=scenario.visualization.video_scale,
            ),
        )
        builder.Connect(image_port, recorder.get_color_image_input_port())
        builder.Connect(
            extractor.get_vertices_output_port(), recorder.get_vertices_input_port()
        )
        builder.Connect(
            extractor.get_status_output_port(), recorder.get_status_input_port()
        )
        builder.Connect(X_WB_port, recorder.get_pose_input_port())
    return SensingAndControl(camera, extractor, controller, loggers, recorder)


@dataclasses.dataclass
class MeshcatScene:
    """What a factory shows in Meshcat: the drone at ``X_WB``, its ground,
    the contour (with the camera's footprint and the trail) and the view."""

    X_WB_port: OutputPort  # the body pose in W (abstract RigidTransform)
    contour_port: OutputPort  # the contour in W, 3 M values [m]
    num_contour_points: int  # M
    closed_contour: bool  # a target's closed outline, or an open shore
    arm_length: float  # of the drone drawn [m]
    add_ground: Callable[[SceneGraph], object]  # registers the ground
    camera_in_world: np.ndarray  # Meshcat's camera position in W [m]
    target_in_world: np.ndarray  # the point it looks at, in W [m]


@dataclasses.dataclass
class ClosedLoopDiagram:
    """What both factories return; each adds its vehicle."""

    diagram: Diagram
    source: EvolvingContourSource
    # VectorLogSinks keyed as diagrams.simulation.RunSimulation expects.
    loggers: dict[str, VectorLogSink]
    x_desired: np.ndarray  # the desired polygon state x~
    initial_state: np.ndarray  # the vehicle's initial continuous state
    recorder: CameraViewRecorder | None  # None without video
    visualizer: MeshcatVisualizer | None  # None when headless


def _AddMeshcat(
    builder: DiagramBuilder,
    meshcat: Meshcat,
    scenario: SensingAndControlConfig,
    scene: MeshcatScene,
) -> MeshcatVisualizer:
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    QuadrotorGeometry.AddToBuilder(
        builder, scene.X_WB_port, scene_graph, arm_length=scene.arm_length
    )
    scene.add_ground(scene_graph)
    visualization = scenario.visualization
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, visualization.meshcat_visualizer_params()
    )
    overlay = builder.AddNamedSystem(
        "scene_overlay",
        SceneOverlay(
            meshcat,
            scene.num_contour_points,
            scenario.camera.intrinsics,
            period=visualization.overlay_period,
            radius=visualization.contour_radius,
            trail_length=visualization.trail_length,
            closed_contour=scene.closed_contour,
        ),
    )
    builder.Connect(scene.X_WB_port, overlay.get_pose_input_port())
    builder.Connect(scene.contour_port, overlay.get_contour_input_port())
    # Lights for a scene hundreds of metres wide, no grid, a far camera.
    meshcat.SetProperty("/Lights/AmbientLight/<object>", "intensity", 2.5)
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Cameras/default/rotated/<object>", "far", 5000.0)
    meshcat.SetProperty("/Cameras/default/rotated/<object>", "near", 0.5)
    meshcat.SetCameraPose(
        np.asarray(scene.camera_in_world, float),
        np.asarray(scene.target_in_world, float),
    )
    return visualizer


def BuildClosedLoopDiagram(
    builder: DiagramBuilder,
    name: str,
    scenario: SensingAndControlConfig,
    loop: SensingAndControl,
    vehicle_state_port: OutputPort,
    meshcat: Meshcat | None,
    scene: MeshcatScene,
) -> tuple[Diagram, dict[str, VectorLogSink], MeshcatVisualizer | None]:
    """Logs the vehicle, draws the scene in Meshcat, builds and names.

    Args:
        builder: the factory's builder, with ``loop`` added.
        name: the diagram's name.
        scenario: the scenario's sensing and control part.
        loop: what :func:`AddSensingAndControl` added.
        vehicle_state_port: the vehicle's state, logged every
            :data:`VEHICLE_LOG_PERIOD` as ``"vehicle_state"``.
        meshcat: draw ``scene`` there; headless if None.
        scene: what Meshcat shows.

    Returns:
        ``(diagram, loggers, visualizer)``: the built diagram, every logger
        (the loop's and the vehicle's) and the ``MeshcatVisualizer`` (None
        when headless).
    """
    loggers = dict(loop.loggers)
    loggers["vehicle_state"] = LogVectorOutput(
        vehicle_state_port, builder, publish_period=VEHICLE_LOG_PERIOD
    )
    loggers["vehicle_state"].set_name("log_vehicle_state")
    visualizer = None
    if meshcat is not None:
        visualizer = _AddMeshcat(builder, meshcat, scenario, scene)
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram, loggers, visualizer
