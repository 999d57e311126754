"""The example instances of the API guide: how to build each Drake system
of ``systems/`` from small arguments (``N`` vertices, ``M`` contour
points), so that ``diagrams/api_guide.py`` can read its ports.
"""

from __future__ import annotations

import functools

from pydrake.geometry import Meshcat, SceneGraph

from control.config import MpcConfig
from control.moments_ibvs import MomentsIbvs, MomentsIbvsConfig
from control.moments_nmpc import MomentGoal
from model.barriers import StateBarrierParams
from model.camera import CameraIntrinsics
from systems.camera import DownwardCamera
from systems.camera_view_recorder import CameraViewRecorder
from systems.capture_pose import CapturePose
from systems.cascaded_pid import CascadedPidController
from systems.contour_source import EvolvingContourSource
from systems.feature_extractor import ContourFeatureExtractor
from systems.free_camera import FreeFlyingCamera
from systems.held_twist import HeldTwistController
from systems.image_faults import ImageFaults, ImageFaultsConfig
from systems.level_camera_twist import LevelCameraTwist
from systems.meshcat_overlay import SceneOverlay
from systems.moments_ibvs import MomentsIbvsSystem
from systems.moments_nmpc import MomentsNmpcSystem
from systems.quadrotor_geometry import QuadrotorGeometry
from systems.quadrotor_plant import QuadrotorPlant
from systems.vs_nmpc import VisualServoMpcSystem
from systems.wind import WindDisturbance
from vision.contours import DeformableTargetConfig
from vision.rendering import DownwardCameraConfig
from vision.tracking import ExtractorConfig

__all__ = ["EXAMPLE_SYSTEMS"]


@functools.cache
def _meshcat() -> Meshcat:
    """One Meshcat for the systems that draw (no browser is needed)."""
    return Meshcat()


def _held_twist(N, M):
    """The base of the controllers, with the outputs it declares for them
    and the two inputs its search reads."""
    controller = HeldTwistController(0.05)
    controller.DeclareHeldOutputs(
        controller.DeclareVectorInputPort("vertices", 2 * N),
        controller.DeclareVectorInputPort("status", 1),
    )
    return controller


def _moments_ibvs(N, M):
    """The classical moment IBVS, its goal 10 m above a 0.6 area."""
    law = MomentsIbvs(MomentsIbvsConfig(), [0.0, 0.0, 10.0, 0.0], 10.0, 0.6)
    return MomentsIbvsSystem(law, N, StateBarrierParams())


# How to build each system of systems/ for the guide, from N and M.
EXAMPLE_SYSTEMS = {
    "systems.camera.DownwardCamera": lambda N, M: DownwardCamera(M),
    "systems.camera_view_recorder.CameraViewRecorder": lambda N, M: CameraViewRecorder(
        N, CameraIntrinsics()
    ),
    "systems.capture_pose.CapturePose": lambda N, M: CapturePose(3, 30.0),
    "systems.cascaded_pid.CascadedPidController": lambda N, M: CascadedPidController(),
    "systems.contour_source.EvolvingContourSource": lambda N, M: EvolvingContourSource(
        DeformableTargetConfig(num_points=M)
    ),
    "systems.feature_extractor.ContourFeatureExtractor": lambda N, M: (
        ContourFeatureExtractor(ExtractorConfig(num_vertices=N))
    ),
    "systems.free_camera.FreeFlyingCamera": lambda N, M: FreeFlyingCamera(),
    "systems.held_twist.HeldTwistController": _held_twist,
    "systems.image_faults.ImageFaults": lambda N, M: ImageFaults(
        ImageFaultsConfig(), DownwardCameraConfig(), seed=0
    ),
    "systems.level_camera_twist.LevelCameraTwist": lambda N, M: LevelCameraTwist(),
    "systems.meshcat_overlay.SceneOverlay": lambda N, M: SceneOverlay(
        _meshcat(), M, CameraIntrinsics()
    ),
    "systems.moments_ibvs.MomentsIbvsSystem": _moments_ibvs,
    "systems.moments_nmpc.MomentsNmpcSystem": lambda N, M: MomentsNmpcSystem(
        MpcConfig(solver="rti"), N, MomentGoal([0.0, 0.0, 10.0, 0.0], 10.0, 0.6)
    ),
    "systems.quadrotor_geometry.QuadrotorGeometry": lambda N, M: QuadrotorGeometry(
        SceneGraph()
    ),
    "systems.quadrotor_plant.QuadrotorPlant": lambda N, M: QuadrotorPlant(),
    "systems.vs_nmpc.VisualServoMpcSystem": lambda N, M: VisualServoMpcSystem(
        MpcConfig(solver="rti"), N
    ),
    "systems.wind.WindDisturbance": lambda N, M: WindDisturbance(),
}
