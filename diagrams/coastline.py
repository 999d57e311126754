"""The paper's coastline study as a Drake diagram.

::

    EvolvingContourSource --contour_W--> DownwardCamera --color_image-->
    ContourFeatureExtractor --vertices, x~, depth, status, ds/dt-->
    VisualServoMpcSystem --heading_command (+ forward feed-forward)-->
    CascadedPidController --propeller_force--> QuadrotorPlant --X_WB--> ...

The NMPC works in the level camera frame (the extractor maps the points);
its twist is mapped to the heading frame for the autopilot (the paper's
"Multirotor Low-Level Control"), and the forward speed along the coast is
added there as a feed-forward. The extractor is told the twist the level
camera actually made (from the plant's state) for its target-motion
estimate.
"""

import dataclasses
import math

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource

from control.moments_ibvs import MomentsIbvs
from diagrams.faults import AddWind, RequireFaultsSupported
from diagrams.ground import AddCoastlineGround
from diagrams.loop import (
    AddSensingAndControl,
    BuildClosedLoopDiagram,
    ClosedLoopDiagram,
    MeshcatScene,
)
from diagrams.scenarios import CoastlineTrackingScenario
from model.frames import heading_command_to_level_twist
from systems.cascaded_pid import CascadedPidController
from systems.contour_source import EvolvingContourSource
from systems.level_camera_twist import LevelCameraTwist
from systems.quadrotor_plant import QuadrotorPlant
from systems.vs_nmpc import VisualServoMpcSystem
from vision.contours import contour_at, num_contour_points, waterline_at
from vision.rendering import GroundRenderer
from vision.tracking import ContourFeatureTracker, FeatureFrame

__all__ = [
    "CoastlineTrackingDiagram",
    "DesiredCoastlineFeatures",
    "DesiredCoastlineFrame",
    "InitialCoastlineState",
    "MakeCoastlineTrackingDiagram",
]


@dataclasses.dataclass
class CoastlineTrackingDiagram(ClosedLoopDiagram):
    """What :func:`MakeCoastlineTrackingDiagram` returns; ``initial_state``
    is the plant's."""

    plant: QuadrotorPlant
    pid: CascadedPidController
    # The autopilot's shaped velocity reference at the start, in H [m/s].
    initial_reference_H: np.ndarray

    def CreateInitialContext(self):
        """A diagram context with the plant at :attr:`initial_state` and the
        autopilot's reference at :attr:`initial_reference_H` (its
        integrators at zero)."""
        context = self.diagram.CreateDefaultContext()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        plant_context.SetContinuousState(self.initial_state)
        pid_state = np.zeros(12)
        pid_state[:3] = self.initial_reference_H
        pid_context = self.pid.GetMyMutableContextFromRoot(context)
        pid_context.SetContinuousState(pid_state)
        return context


def _seeded_coastline(scenario):
    return dataclasses.replace(scenario.coastline, seed=scenario.seed)


def DesiredCoastlineFrame(scenario: CoastlineTrackingScenario) -> FeatureFrame:
    """What the extractor reports at the desired view.

    The desired view: a straight, calm coast straight up the image (the
    drone's heading along the shore), the waterline ``waterline_offset``
    from the image centre, the sea on the image's left (on its right over
    a shoreline file, whose sea is on the right of travel), seen level from
    ``altitude``. Rendering that view with the camera's intrinsics and
    extracting it with the believed ones gives x~_des in the extractor's
    own conventions (vertex mean, reference vertices).

    Raises:
        ValueError: naming ``altitude`` and ``waterline_offset`` if that
            view shows no features.
    """
    # A straight coast along W's -x has its sea at y < 0, on the right of
    # a drone heading along +x.
    straight = dataclasses.replace(
        scenario.coastline,
        shoreline_file="",
        direction=0.0 if scenario.coastline.sea_on_left else math.pi,
        center_W=[0.0, 0.0],
        waves=[],
        shape_amplitude=0.0,
        tide_amplitude=0.0,
    )
    points, _ = contour_at(straight, 0.0)
    h = scenario.altitude
    # Camera x is -y_B: the waterline y_W = 0 is at image x = y_drone / h.
    X_WB = RigidTransform([0.0, scenario.waterline_offset * h, h])
    camera = dataclasses.replace(scenario.camera, noise_std=0.0, blur_sigma=0.0)
    image = GroundRenderer(camera).render(X_WB, points, 0.0)
    tracker = ContourFeatureTracker(scenario.extractor, scenario.believed_intrinsics())
    frame = tracker.process(image, 0.0, 0.0, h)
    if not frame.status.has_features:
        raise ValueError(
            f"the desired coastline view gives no features ({frame.status.name}); "
            f"check altitude={h!r} and waterline_offset={scenario.waterline_offset!r}"
        )
    return frame


def DesiredCoastlineFeatures(scenario: CoastlineTrackingScenario) -> np.ndarray:
    """The desired polygon state x~_des (:func:`DesiredCoastlineFrame`)."""
    return DesiredCoastlineFrame(scenario).state


def InitialCoastlineState(scenario: CoastlineTrackingScenario) -> np.ndarray:
    """The plant's initial state: over the shore, ``initial_lateral_error``
    landward of the desired view, yawed by ``initial_yaw_error`` from the
    shore's direction, level, flying forward at ``forward_speed`` (the run
    starts in flight, as the paper's do).

    Over the generated coast, the start is at ``initial_along_shore`` from
    its centre; over a shoreline file, above its first point, heading along
    it.
    """
    coastline = _seeded_coastline(scenario)
    waterline = waterline_at(coastline, 0.0)
    if coastline.shoreline_file:
        # At the file's first point, abscissa 0 (between two samples).
        def at_start(values):
            return np.array(
                [np.interp(0.0, waterline.abscissa, column) for column in values.T]
            )

        point = at_start(waterline.points)
        tangent = at_start(waterline.tangents)
        tangent /= np.linalg.norm(tangent)
        normal = np.array([tangent[1], -tangent[0]])  # the sea on the right
    else:
        i = int(np.argmin(np.abs(waterline.abscissa - scenario.initial_along_shore)))
        point = waterline.points[i]
        # Along the generated coast's mean direction.
        tangent = np.array(
            [math.cos(coastline.direction), math.sin(coastline.direction)]
        )
        normal = np.array([-tangent[1], tangent[0]])
    # The desired view puts the waterline at image x = waterline_offset,
    # the drone seaward of it if the sea is on the image's left.
    side = 1.0 if coastline.sea_on_left else -1.0
    seaward = (
        side * scenario.waterline_offset * scenario.altitude
        - scenario.initial_lateral_error
    )
    p = point + seaward * normal
    state = np.zeros(12)
    state[:3] = [p[0], p[1], scenario.altitude]
    state[5] = math.atan2(tangent[1], tangent[0]) + scenario.initial_yaw_error
    state[6:8] = scenario.forward_speed * np.array(
        [math.cos(state[5]), math.sin(state[5])]
    )
    return state


def MakeCoastlineTrackingDiagram(
    scenario: CoastlineTrackingScenario,
    meshcat: Meshcat | None = None,
    *,
    record_video: bool = True,
) -> CoastlineTrackingDiagram:
    """Builds the coastline-tracking loop of the paper.

    Args:
        scenario: the typed scenario.
        meshcat: draw the drone, the ground, the waterline, the camera's
            footprint and the trail there; headless if None.
        record_video: keep the camera's frames for a video.
    """
    RequireFaultsSupported(scenario, has_plant=True)
    builder = DiagramBuilder()
    coastline = _seeded_coastline(scenario)
    M = num_contour_points(coastline)
    source = builder.AddNamedSystem("coastline", EvolvingContourSource(coastline))
    plant = builder.AddNamedSystem("quadrotor", QuadrotorPlant(scenario.quadrotor))
    pid = builder.AddNamedSystem(
        "cascaded_pid", CascadedPidController(scenario.quadrotor, scenario.pid)
    )
    builder.Connect(
        pid.get_propeller_force_output_port(), plant.get_propeller_force_input_port()
    )
    builder.Connect(plant.get_state_output_port(), pid.get_state_input_port())
    AddWind(builder, scenario, plant.get_disturbance_force_input_port())

    desired = DesiredCoastlineFrame(scenario)
    x_desired = desired.state
    features, area = MomentsIbvs.DesiredFeatures(desired.vertices, scenario.altitude)
    X_WB = plant.get_pose_output_port()
    loop = AddSensingAndControl(
        builder,
        scenario,
        source.get_contour_output_port(),
        M,
        X_WB,
        x_desired,
        record_video=record_video,
        moments_ibvs=MomentsIbvs(scenario.ibvs, features, scenario.altitude, area),
    )
    # Feed-forward along the coast, in the heading frame and in V.
    feed_forward_H = np.array([scenario.forward_speed, 0.0, 0.0, 0.0])
    command = builder.AddNamedSystem("velocity_command", Adder(2, 4))
    feed_forward = builder.AddNamedSystem(
        "feed_forward_H", ConstantVectorSource(feed_forward_H)
    )
    builder.Connect(
        loop.controller.get_heading_command_output_port(), command.get_input_port(0)
    )
    builder.Connect(feed_forward.get_output_port(), command.get_input_port(1))
    builder.Connect(command.get_output_port(), pid.get_velocity_command_input_port())
    # The extractor's target-motion estimate subtracts the motion the camera
    # actually made (the paper's nu_hat), measured from the plant's state.
    measured = builder.AddNamedSystem("level_camera_twist", LevelCameraTwist())
    builder.Connect(plant.get_state_output_port(), measured.get_input_port())
    builder.Connect(
        measured.get_output_port(), loop.extractor.get_camera_twist_input_port()
    )
    if isinstance(loop.controller, VisualServoMpcSystem):
        # The NMPC predicts with the twist the camera makes: its command,
        # lagged, plus the forward flight.
        builder.Connect(
            measured.get_output_port(), loop.controller.get_measured_twist_input_port()
        )
        feed_forward_V = builder.AddNamedSystem(
            "feed_forward_V",
            ConstantVectorSource(heading_command_to_level_twist(feed_forward_H)),
        )
        builder.Connect(
            feed_forward_V.get_output_port(),
            loop.controller.get_feed_forward_input_port(),
        )

    initial_state = InitialCoastlineState(scenario)
    start = initial_state[:3]
    heading = np.array([math.cos(initial_state[5]), math.sin(initial_state[5]), 0])
    diagram, loggers, visualizer = BuildClosedLoopDiagram(
        builder,
        "coastline_tracking",
        scenario,
        loop,
        plant.get_state_output_port(),
        meshcat,
        MeshcatScene(
            X_WB_port=X_WB,
            contour_port=source.get_contour_output_port(),
            num_contour_points=M,
            closed_contour=False,
            arm_length=scenario.quadrotor.arm_length,
            add_ground=lambda scene_graph: AddCoastlineGround(scene_graph, coastline),
            camera_in_world=start - 22 * heading + [0, 0, 22],
            target_in_world=start,
        ),
    )
    return CoastlineTrackingDiagram(
        diagram=diagram,
        source=source,
        loggers=loggers,
        x_desired=x_desired,
        initial_state=initial_state,
        recorder=loop.recorder,
        visualizer=visualizer,
        plant=plant,
        pid=pid,
        initial_reference_H=np.array([scenario.forward_speed, 0.0, 0.0]),
    )
