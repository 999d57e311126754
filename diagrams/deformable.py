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
from pydrake.geometry import Meshcat
from pydrake.systems.framework import DiagramBuilder

from control.moments_ibvs import MomentsIbvs
from diagrams.faults import RequireFaultsSupported
from diagrams.ground import AddPlainGround
from diagrams.loop import (
    AddSensingAndControl,
    BuildClosedLoopDiagram,
    ClosedLoopDiagram,
    MeshcatScene,
)
from diagrams.scenarios import DeformableTargetScenario
from systems.contour_source import EvolvingContourSource
from systems.free_camera import FreeFlyingCamera
from vision.contours import num_contour_points

__all__ = ["DeformableTargetDiagram", "MakeDeformableTargetDiagram"]

# The drone drawn around the free camera [m].
_DRAWN_ARM_LENGTH = 0.25


@dataclasses.dataclass
class DeformableTargetDiagram(ClosedLoopDiagram):
    """What :func:`MakeDeformableTargetDiagram` returns; ``initial_state``
    is ``[x, y, z, roll, pitch, yaw]`` of the camera body."""

    camera_body: FreeFlyingCamera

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
    """Builds the free-camera loop of the paper's first study.

    Args:
        scenario: the typed scenario.
        meshcat: draw the camera body, the field, the target's outline,
            the camera's footprint and the trail there; headless if None.
        record_video: keep the camera's frames for a video.
    """
    RequireFaultsSupported(scenario, has_plant=False)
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
    twist = loop.controller.get_camera_twist_output_port()
    builder.Connect(twist, body.get_camera_twist_input_port())
    builder.Connect(twist, loop.extractor.get_camera_twist_input_port())

    center = np.array([*target.center_W, 0.0])
    diagram, loggers, visualizer = BuildClosedLoopDiagram(
        builder,
        "deformable_target_tracking",
        scenario,
        loop,
        body.get_state_output_port(),
        meshcat,
        MeshcatScene(
            X_WB_port=X_WB,
            contour_port=source.get_contour_output_port(),
            num_contour_points=M,
            closed_contour=True,
            arm_length=_DRAWN_ARM_LENGTH,
            add_ground=AddPlainGround,
            camera_in_world=center + [-14.0, -14.0, 16.0],
            target_in_world=center,
        ),
    )
    return DeformableTargetDiagram(
        diagram=diagram,
        source=source,
        loggers=loggers,
        x_desired=x_desired,
        initial_state=np.asarray(scenario.initial_pose, dtype=float),
        recorder=loop.recorder,
        visualizer=visualizer,
        camera_body=body,
    )
