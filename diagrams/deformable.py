"""The paper's first study: a free camera tracks a deformable target.

::

    EvolvingContourSource --contour_W--> DownwardCamera --color_image-->
    ContourFeatureExtractor --vertices, x~, depth, status, ds/dt-->
    VisualServoMpcSystem --camera_twist--> FreeFlyingCamera --X_WB--> ...

The camera's roll and pitch are held at zero (the paper's "planar control
of an underactuated multirotor's motion"), so the camera is its own level
frame and the NMPC's twist drives it directly.
"""

import dataclasses

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from diagrams.ground import AddPlainGround
from diagrams.loop import AddMeshcat, AddSensingAndControl, ConfigureMeshcatView
from diagrams.scenarios import DeformableTargetScenario
from systems.contour_source import EvolvingContourSource
from systems.free_camera import FreeFlyingCamera
from systems.moments_ibvs import MomentsIbvs
from systems.quadrotor_geometry import QuadrotorGeometry
from vision.contours import num_contour_points

__all__ = ["DeformableTargetDiagram", "MakeDeformableTargetDiagram"]


@dataclasses.dataclass
class DeformableTargetDiagram:
    """What :func:`MakeDeformableTargetDiagram` returns."""

    diagram: object
    camera_body: FreeFlyingCamera
    source: EvolvingContourSource
    loggers: dict
    x_desired: np.ndarray
    initial_state: np.ndarray  # [x, y, z, roll, pitch, yaw] of the camera body
    recorder: object
    visualizer: object

    def CreateInitialContext(self):
        """A diagram context with the camera at :attr:`initial_state`."""
        context = self.diagram.CreateDefaultContext()
        self.camera_body.GetMyMutableContextFromRoot(context).SetContinuousState(
            self.initial_state
        )
        return context


def MakeDeformableTargetDiagram(
    scenario: DeformableTargetScenario,
    meshcat: Meshcat | None = None,
    *,
    record_video: bool = True,
) -> DeformableTargetDiagram:
    """Builds the free-camera loop of the paper's first study."""
    builder = DiagramBuilder()
    target = scenario.target_config()
    M = num_contour_points(target)
    source = builder.AddNamedSystem("target", EvolvingContourSource(target))
    body = builder.AddNamedSystem("free_camera", FreeFlyingCamera(hold_roll_pitch=True))
    x_desired = scenario.desired_state()
    # The classical law's goal: the same centroid, area and angle, with the
    # initial height as its depth Z*.
    depth = float(scenario.initial_pose[2])
    x_g, y_g = scenario.desired_centroid
    moments = MomentsIbvs(
        scenario.ibvs,
        [depth * x_g, depth * y_g, depth, scenario.desired_angle],
        depth,
        scenario.desired_area,
    )
    X_WB = body.get_pose_output_port()
    loop = AddSensingAndControl(
        builder,
        scenario,
        source.get_contour_output_port(),
        M,
        X_WB,
        x_desired,
        record_video=record_video,
        moments_ibvs=moments,
    )
    builder.Connect(
        loop.mpc.GetOutputPort("camera_twist"), body.get_camera_twist_input_port()
    )
    builder.Connect(
        loop.mpc.GetOutputPort("camera_twist"),
        loop.extractor.get_camera_twist_input_port(),
    )
    loggers = dict(loop.loggers)
    loggers["vehicle_state"] = LogVectorOutput(
        body.get_state_output_port(), builder, publish_period=0.05
    )
    loggers["vehicle_state"].set_name("log_vehicle_state")

    visualizer = None
    initial_state = np.asarray(scenario.initial_pose, dtype=float)
    if meshcat is not None:
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        QuadrotorGeometry.AddToBuilder(builder, X_WB, scene_graph, arm_length=0.25)
        AddPlainGround(scene_graph)
        visualizer = AddMeshcat(
            builder,
            scene_graph,
            meshcat,
            scenario,
            X_WB,
            source.get_contour_output_port(),
            M,
            closed_contour=True,
        )
        center = np.array([*target.center_W, 0.0])
        ConfigureMeshcatView(meshcat, center + [-14.0, -14.0, 16.0], center)
    diagram = builder.Build()
    diagram.set_name("deformable_target_tracking")
    return DeformableTargetDiagram(
        diagram=diagram,
        camera_body=body,
        source=source,
        loggers=loggers,
        x_desired=x_desired,
        initial_state=initial_state,
        recorder=loop.recorder,
        visualizer=visualizer,
    )
