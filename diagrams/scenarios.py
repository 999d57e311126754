"""Typed scenarios for the closed-loop studies.

A scenario nests the configurations of every system in the loop and
Drake's ``SimulatorConfig`` and ``VisualizationConfig``.
:class:`SensingAndControlConfig` holds what both studies share (the camera,
the extractor, the faults, the controllers, the simulator, what is drawn);
:class:`CoastlineTrackingScenario` and :class:`DeformableTargetScenario`
add their vehicle, contour and goal. The YAML keys stay flat
(``mpc.horizon``, ``seed``): :mod:`diagrams.scenario_io` loads and saves
them. Invalid values raise ``ValueError`` naming the field.

Each fact has one source: the camera's intrinsics (``camera.intrinsics``,
with ``faults.calibration`` applied: :meth:`SensingAndControlConfig.
believed_intrinsics`) give the extractor's, the recorder's and the
barrier's geometry; ``mpc.dt`` is the control period of every controller.
"""

import dataclasses
import math

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from control.config import BarrierConfig, MpcConfig
from control.moments_ibvs import MomentsIbvsConfig
from control.policy import SearchConfig
from diagrams.drawing import MeshcatAndVideoConfig
from diagrams.faults import FaultsConfig
from model._validation import require
from model.camera import CameraIntrinsics
from systems.cascaded_pid import CascadedPidGains
from systems.quadrotor_plant import QuadrotorParams
from vision.contours import (
    DEFORMABLE_TARGET_PRESETS,
    CoastlineConfig,
    DeformableTargetConfig,
    deformable_target_preset,
)
from vision.rendering import DownwardCameraConfig
from vision.tracking import ExtractorConfig

__all__ = [
    "CONTROLLERS",
    "CLOSED_LOOP_SOLVER",
    "COASTLINE_WINDOW_INSET",
    "COASTLINE_TILT_REGION",
    "COASTLINE_TILT_SHARE",
    "MeshcatAndVideoConfig",
    "SensingAndControlConfig",
    "CoastlineTrackingScenario",
    "DeformableTargetScenario",
]

# The controllers a scenario may fly (SensingAndControlConfig.controller).
CONTROLLERS = ("vs_nmpc", "moments_nmpc", "moments_ibvs")

# The closed loops solve with the real-time Gauss-Newton iterations: IPOPT
# through Drake (limited-memory Hessian) has a p99 above the 50 ms control
# period (bench/README.md); it stays the reference the RTI is checked
# against, and ``--set mpc.solver=ipopt`` selects it.
CLOSED_LOOP_SOLVER = "rti"

# Inset of the extractor's level-frame window for the coastline, [x, y]
# [normalized]. A tilt moves the image's edges the most: its side edge, at
# x = 1.43 (55 degrees off axis), moves by tan(55) - tan(55 - roll), its top
# edge, at y = 0.95 (44 degrees), by tan(44) - tan(44 - pitch). With [0.65,
# 0.4] the window stays in view up to 17 degrees of roll, 14.6 of pitch and
# 9.7 of both at once ([0.5, 0.3] allowed 12, 10 and 6.6, less than holding
# against a 3 N wind or braking from the along-shore speed takes); beyond,
# the extractor reports the frame DEGENERATE. The sea region in it stays
# taller than wide.
COASTLINE_WINDOW_INSET = [0.65, 0.4]


def _closed_loop_mpc():
    return MpcConfig(solver=CLOSED_LOOP_SOLVER)


def _free_camera_simulator():
    return SimulatorConfig(
        integration_scheme="runge_kutta3", max_step_size=0.02, accuracy=1e-4
    )


@dataclasses.dataclass
class SensingAndControlConfig:
    """What both closed-loop studies share: camera, extractor, faults,
    controllers, simulator and drawing.

    ``camera.intrinsics`` are the camera's true intrinsics, the one source
    of the image geometry: the extractor, the recorder, the desired view
    and the controller's barrier use them with ``faults.calibration``
    applied (:meth:`believed_intrinsics`). ``mpc.dt`` is the control
    period of whichever controller runs. Raises ``ValueError`` naming the
    field.
    """

    duration: float = 20.0  # simulated time [s]
    # Seeds the contour's shape and motion and the camera's texture and
    # noise (it overrides their own seeds).
    seed: int = 0
    # The true camera, its intrinsics the one source of the image geometry;
    # flat colours by default (the loop's fast path: the extractor needs
    # the region's pixels, not the ground's texture; set camera.texture for
    # the textured image).
    camera: DownwardCameraConfig = dataclasses.field(
        default_factory=lambda: DownwardCameraConfig(texture=False)
    )
    extractor: ExtractorConfig = dataclasses.field(default_factory=ExtractorConfig)
    # Injected faults; none by default.
    faults: FaultsConfig = dataclasses.field(default_factory=FaultsConfig)
    # The paper's NMPC. Its prediction step ``mpc.dt`` [s] is the control
    # period of every controller (the NMPC's solve, the IBVS's update) and
    # the sampling period of the control-signal logs.
    mpc: MpcConfig = dataclasses.field(default_factory=_closed_loop_mpc)
    # "vs_nmpc" (the paper's), "moments_nmpc" (the image-moment NMPC the
    # paper compares against, with ``mpc``'s weights) or "moments_ibvs"
    # (the classical moment IBVS).
    controller: str = "vs_nmpc"
    # The moment IBVS's gains and limits; it runs every ``mpc.dt``.
    ibvs: MomentsIbvsConfig = dataclasses.field(default_factory=MomentsIbvsConfig)
    # With no target in view, every controller hovers (speed 0, the
    # paper's) or searches for it (control.policy.SearchConfig).
    search: SearchConfig = dataclasses.field(default_factory=SearchConfig)
    simulator: SimulatorConfig = dataclasses.field(
        default_factory=_free_camera_simulator
    )
    visualization: MeshcatAndVideoConfig = dataclasses.field(
        default_factory=MeshcatAndVideoConfig
    )

    def __post_init__(self):
        owner = type(self).__name__
        require(
            self.controller in CONTROLLERS,
            owner,
            "controller",
            self.controller,
            f"one of {CONTROLLERS}",
        )
        require(
            math.isfinite(self.duration) and self.duration > 0,
            owner,
            "duration",
            self.duration,
            "positive",
        )
        require(
            int(self.seed) == self.seed and self.seed >= 0,
            owner,
            "seed",
            self.seed,
            "a non-negative integer",
        )
        try:
            self.controller_field_of_view()
        except ValueError as error:
            raise ValueError(f"{owner}.extractor.level_window_inset: {error}") from None

    def believed_intrinsics(self) -> CameraIntrinsics:
        """The intrinsics the image pipeline believes: the camera's, with
        the calibration error of ``faults.calibration``."""
        return self.faults.calibration.apply(self.camera.intrinsics)

    def controller_field_of_view(self) -> list[float]:
        """The field of view of the controller's L1 barrier: the
        extractor's level window in the believed normalized coordinates,
        ``[x_min, x_max, y_min, y_max]``."""
        return self.believed_intrinsics().field_of_view(
            self.extractor.level_window_inset
        )


def _coastline_extractor():
    return ExtractorConfig(level_window_inset=list(COASTLINE_WINDOW_INSET))


def _coastline_mpc():
    # The sea region in view is large: the area bounds bracket half the
    # level window (1.2 normalized^2 of its 2.4 at the authors' camera)
    # with room on both sides; the field of view of the barrier is the level
    # window (SensingAndControlConfig.controller_field_of_view). The NMPC
    # runs on the level camera with the drone's 4 DoF. The weights are per
    # unit time, chosen by examples/tune_coastline.py (docs/design.md,
    # "Weights per unit time"); R_vy, on the along-shore twist, is 10 times
    # R_vx so that the NMPC steers the waterline across the image rather
    # than braking the flight along it. The prediction includes the
    # autopilot's lag (the PID's shaping, 0.4 s, and its velocity loop); an
    # infeasible start is steered back by the relaxed OCP; the orientation
    # error is the angle's (docs/design.md, "The orientation error").
    # scenarios/coastline_authors.yaml keeps the paper's numbers and model.
    return MpcConfig(
        Q=[52000.0, 1000.0, 2000.0, 7200.0],
        P=[5200.0, 100.0, 200.0, 720.0],
        R=[50.0, 1000.0, 2000.0, 50.0],
        angle_error="angle",
        weighting="per_time",
        actuation_time_constant=0.5,
        recovery=True,
        barrier=BarrierConfig(
            gamma=[0.25, 0.15],
            area_bounds=[0.15, 2.25],
            delta=0.25,
        ),
        nu_max=[2.0, 2.0, 1.0, 0.5, 0.5, 0.5],
        solver=CLOSED_LOOP_SOLVER,
    )


def _coastline_ibvs():
    return MomentsIbvsConfig(nu_max=[2.0, 2.0, 1.0, 0.5, 0.5, 0.5])


# The roll-pitch region the coastline's level window tolerates, fitted
# through its 17 degrees of roll, 14.6 of pitch and 9.7 of both at once
# ((|roll| / 17)^1.5 + (|pitch| / 14.6)^1.5 = 0.97 there), and the share of
# it the autopilot's desired tilt may use.
COASTLINE_TILT_REGION = (math.radians(17.0), math.radians(14.6), 1.5)
COASTLINE_TILT_SHARE = 0.95


def _coastline_pid():
    # The autopilot's tilt limit inside what the level window tolerates: a
    # hard turn saturates the tilt instead of turning the frames
    # DEGENERATE. 3 N of wind takes 11.5 degrees of roll to hold, and
    # braking or speeding up along the shore on top of it took the frames
    # out (docs/design.md, "The tilt the window tolerates"), so roll and
    # pitch together stay in 95 % of the window's region, the pitch cut
    # first.
    roll, pitch, exponent = COASTLINE_TILT_REGION
    return CascadedPidGains(
        max_tilt=math.radians(13.75),
        tilt_region_roll=COASTLINE_TILT_SHARE * roll,
        tilt_region_pitch=COASTLINE_TILT_SHARE * pitch,
        tilt_region_exponent=exponent,
    )


def _quadrotor_simulator():
    # RK3 at a fixed 1/60 s, the loop's event grid (30 Hz camera, 20 Hz
    # control): the fastest hover mode (-51 /s) at h lambda = -0.86; within
    # 2e-4 m and 1e-4 rad of a 1e-10 accurate solution over 20 s, with a
    # third of the derivative evaluations of the error-controlled RK3 at
    # 1e-3 it replaced (tests/test_fast_loop.py, bench/loop_bench.py).
    return SimulatorConfig(
        integration_scheme="runge_kutta3",
        max_step_size=1.0 / 60.0,
        use_error_control=False,
    )


@dataclasses.dataclass
class CoastlineTrackingScenario(SensingAndControlConfig):
    """The paper's coastline study: the quadrotor follows a wavy shore.

    The drone flies along the coast at ``forward_speed`` (a feed-forward of
    the velocity command, as in the paper) while the NMPC keeps the sea in
    view at the desired image configuration: the waterline straight up the
    image, ``waterline_offset`` from its centre, seen from ``altitude``.
    The desired polygon state is what the extractor reports for that view
    of a straight coast (``diagrams.coastline.DesiredCoastlineFeatures``).
    """

    duration: float = 30.0  # simulated time [s]
    # The sea region is clipped to the level window.
    extractor: ExtractorConfig = dataclasses.field(default_factory=_coastline_extractor)
    mpc: MpcConfig = dataclasses.field(default_factory=_coastline_mpc)
    ibvs: MomentsIbvsConfig = dataclasses.field(default_factory=_coastline_ibvs)
    # Out of view, fly towards the sea's side of the desired view.
    search: SearchConfig = dataclasses.field(
        default_factory=lambda: SearchConfig(speed=2.0)
    )
    simulator: SimulatorConfig = dataclasses.field(default_factory=_quadrotor_simulator)
    coastline: CoastlineConfig = dataclasses.field(default_factory=CoastlineConfig)
    quadrotor: QuadrotorParams = dataclasses.field(default_factory=QuadrotorParams.iris)
    pid: CascadedPidGains = dataclasses.field(default_factory=_coastline_pid)
    altitude: float = 15.0  # initial and desired height above the water [m]
    waterline_offset: float = 0.0  # desired waterline image x [normalized]
    forward_speed: float = 1.5  # feed-forward along the coast [m/s]
    # Start along the generated shore from its centre [m]; a shoreline
    # file starts at its first point.
    initial_along_shore: float = -60.0
    initial_lateral_error: float = 5.0  # start, landward of the goal [m]
    initial_yaw_error: float = 0.3  # start, yaw from the shore's direction [rad]
    wind_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0]
    )  # constant disturbance force on the drone, in W [N]

    def __post_init__(self):
        super().__post_init__()
        owner = "CoastlineTrackingScenario"
        require(
            math.isfinite(self.altitude) and self.altitude > 1,
            owner,
            "altitude",
            self.altitude,
            "above 1 m",
        )
        require(
            math.isfinite(self.forward_speed) and abs(self.forward_speed) < 10,
            owner,
            "forward_speed",
            self.forward_speed,
            "finite, |v| < 10 m/s",
        )
        for name in (
            "waterline_offset",
            "initial_along_shore",
            "initial_lateral_error",
            "initial_yaw_error",
        ):
            value = getattr(self, name)
            require(math.isfinite(value), owner, name, value, "finite")
        require(
            abs(self.waterline_offset) < 0.8,
            owner,
            "waterline_offset",
            self.waterline_offset,
            "inside the image, |x| < 0.8",
        )
        require(
            len(self.wind_W) == 3 and np.all(np.isfinite(self.wind_W)),
            owner,
            "wind_W",
            self.wind_W,
            "3 finite forces [N]",
        )


def _deformable_target_mpc():
    # The free camera holds roll and pitch (dof 4). The authors' weights
    # leave the log-area error to decay over tens of seconds (Q_33 = 1,
    # R_vz = 300); a target that grows and shrinks needs it weighed above
    # the centroid. (Q_33, R_vz) = (3000, 10) is the best of (1000, 10),
    # (3000, 10) and (1000, 30) on the five targets, seed 0: a mean
    # normalised area error of 0.021 against 0.11 with (100, 30). The
    # centroid's weight is 1500, not the authors' 650: with R centred on
    # the following twist, the approach from 48 px ends within 1 px in
    # 6 s (3 px with 650).
    return MpcConfig(
        Q=[1500.0, 1500.0, 3000.0, 180.0],
        P=[1500.0, 1500.0, 3000.0, 180.0],
        R=[5.0, 10.0, 10.0, 5.0],
        # A drifting target is followed without a steady offset
        # (docs/design.md, "The twist R weighs").
        twist_reference="target_motion",
        solver=CLOSED_LOOP_SOLVER,
    )


@dataclasses.dataclass
class DeformableTargetScenario(SensingAndControlConfig):
    """The paper's first study: a free-flying camera (roll and pitch held at
    zero) tracks a deforming target on the ground."""

    mpc: MpcConfig = dataclasses.field(default_factory=_deformable_target_mpc)
    # One of DEFORMABLE_TARGET_PRESETS; "" to use ``target`` as given.
    target_preset: str = "pulsing_blob"
    target: DeformableTargetConfig = dataclasses.field(
        default_factory=DeformableTargetConfig
    )
    # Desired image configuration: centroid [normalized], area
    # [normalized^2], angle a of the reference vertices [rad].
    desired_centroid: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0]
    )
    desired_area: float = 0.6
    desired_angle: float = 0.0
    # Initial camera pose: [x, y, z, roll, pitch, yaw] of the body in W
    # [m, rad]; roll and pitch are held.
    initial_pose: list[float] = dataclasses.field(
        default_factory=lambda: [2.0, -1.5, 9.0, 0.0, 0.0, 0.4]
    )

    def __post_init__(self):
        super().__post_init__()
        owner = "DeformableTargetScenario"
        if self.target_preset:
            require(
                self.target_preset in DEFORMABLE_TARGET_PRESETS,
                owner,
                "target_preset",
                self.target_preset,
                f"one of {sorted(DEFORMABLE_TARGET_PRESETS)} or ''",
            )
        require(
            len(self.desired_centroid) == 2,
            owner,
            "desired_centroid",
            self.desired_centroid,
            "[x, y]",
        )
        require(
            math.isfinite(self.desired_area) and self.desired_area > 0,
            owner,
            "desired_area",
            self.desired_area,
            "positive",
        )
        require(
            abs(self.desired_angle) < math.pi / 3,
            owner,
            "desired_angle",
            self.desired_angle,
            "within 60 degrees of 0",
        )
        require(
            len(self.initial_pose) == 6
            and np.all(np.isfinite(self.initial_pose))
            and self.initial_pose[2] > 0,
            owner,
            "initial_pose",
            self.initial_pose,
            "[x, y, z > 0, roll, pitch, yaw], finite",
        )

    def target_config(self) -> DeformableTargetConfig:
        """The target to track: the preset (if named), with the seed."""
        base = (
            deformable_target_preset(self.target_preset)
            if self.target_preset
            else self.target
        )
        return dataclasses.replace(base, seed=self.seed)

    def desired_state(self) -> np.ndarray:
        """x~_des = [xbar, ybar, log(area), tan(a)]."""
        return np.array(
            [
                *self.desired_centroid,
                math.log(self.desired_area),
                math.tan(self.desired_angle),
            ]
        )
