"""The faults a scenario injects: the ``faults:`` section, and its wiring.

Every fault is off by default. Each is a typed config nested in
:class:`FaultsConfig` and reaches the loop through a Drake system or an
option of one, added by the functions here, which the diagram factories
call; nothing is patched:

- ``calibration`` (:class:`CalibrationErrorConfig`): the intrinsics the
  image pipeline believes, given to the extractor, the recorder and the
  barrier (``SensingAndControlConfig.believed_intrinsics``).
- ``image`` (:class:`systems.image_faults.ImageFaultsConfig`): dropped,
  stale and blank frames, latency and occlusion windows, through an
  :class:`systems.image_faults.ImageFaults` between the camera and the
  extractor (:func:`AddImageFaults`).
- ``depth`` (:class:`DepthErrorConfig`): a factor on the depth the NMPC
  receives, through a ``Gain`` (:func:`AddDepthError`).
- ``gusts`` and ``turbulence`` (:mod:`systems.wind`): forces on the
  quadrotor beside the scenario's steady ``wind_W``, through a
  :class:`systems.wind.WindDisturbance` (:func:`AddWind`).
- ``solver`` (:class:`control.faults.SolverFaultsConfig`): NMPC solves
  that fail or raise, at a rate and in outages, through the
  :class:`control.faults.SolverFaultInjector` the controller consults
  (:func:`AddSolverFaults`).

The seeded faults take the scenario's ``seed``, each with its own stream
(:class:`control.faults.FaultStream`), so a seed reproduces a run bit for
bit. A fault the diagram cannot honour (wind on the free camera, depth or
solver faults on the moment IBVS, which has neither) is an error
(:func:`RequireFaultsSupported`), never ignored.
"""

import dataclasses
import math
import numbers
from typing import TYPE_CHECKING

from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import Gain

from control.faults import SolverFaultInjector, SolverFaultsConfig
from control.mpc import PredictiveController
from model._validation import require
from model.camera import CameraIntrinsics
from systems.camera import DownwardCamera
from systems.image_faults import ImageFaults, ImageFaultsConfig
from systems.wind import GustsConfig, TurbulenceConfig, WindDisturbance

if TYPE_CHECKING:
    from diagrams.scenarios import CoastlineTrackingScenario, SensingAndControlConfig

__all__ = [
    "CalibrationErrorConfig",
    "DepthErrorConfig",
    "FaultsConfig",
    "RequireFaultsSupported",
    "AddImageFaults",
    "AddDepthError",
    "AddWind",
    "AddSolverFaults",
]


def _is_finite_pair(values) -> bool:
    return len(values) == 2 and all(
        isinstance(v, int | float) and math.isfinite(v) for v in values
    )


@dataclasses.dataclass
class CalibrationErrorConfig:
    """How the intrinsics the extractor believes differ from the camera's.

    The believed focal lengths are the camera's times ``focal_scale``; the
    believed principal point is the camera's plus
    ``principal_point_offset``. The image size is the camera's.
    """

    # Believed / true focal length [a_x, a_y] [-].
    focal_scale: list[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0])
    # Believed - true principal point [c_u, c_v] [px].
    principal_point_offset: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0]
    )

    def __post_init__(self):
        owner = "CalibrationErrorConfig"
        require(
            _is_finite_pair(self.focal_scale) and min(self.focal_scale) > 0,
            owner,
            "focal_scale",
            self.focal_scale,
            "two positive finite factors [x, y]",
        )
        require(
            _is_finite_pair(self.principal_point_offset),
            owner,
            "principal_point_offset",
            self.principal_point_offset,
            "two finite offsets [u, v] in px",
        )

    def apply(self, intrinsics: CameraIntrinsics) -> CameraIntrinsics:
        """The intrinsics believed for a camera whose true ones are given."""
        return dataclasses.replace(
            intrinsics,
            fx=intrinsics.fx * self.focal_scale[0],
            fy=intrinsics.fy * self.focal_scale[1],
            cx=intrinsics.cx + self.principal_point_offset[0],
            cy=intrinsics.cy + self.principal_point_offset[1],
        )


@dataclasses.dataclass
class DepthErrorConfig:
    """The depth the NMPC receives is the extractor's times ``scale``."""

    scale: float = 1.0  # received / measured depth [-], 1 for none

    def __post_init__(self):
        require(
            isinstance(self.scale, numbers.Real)
            and not isinstance(self.scale, bool)
            and math.isfinite(self.scale)
            and self.scale > 0,
            "DepthErrorConfig",
            "scale",
            self.scale,
            "a positive finite factor",
        )

    @property
    def active(self) -> bool:
        """True when the depth is scaled."""
        return self.scale != 1.0


@dataclasses.dataclass
class FaultsConfig:
    """Every fault of a run; the defaults inject none.

    A new fault is a new field here, a config whose defaults mean "off",
    and a function below that wires it.
    """

    # The error of the intrinsics the image pipeline believes.
    calibration: CalibrationErrorConfig = dataclasses.field(
        default_factory=CalibrationErrorConfig
    )
    # Dropped, stale and blank frames, latency and occlusions.
    image: ImageFaultsConfig = dataclasses.field(default_factory=ImageFaultsConfig)
    # A factor on the depth the NMPC receives.
    depth: DepthErrorConfig = dataclasses.field(default_factory=DepthErrorConfig)
    # Gusts on the quadrotor (the steady wind is the scenario's wind_W).
    gusts: GustsConfig = dataclasses.field(default_factory=GustsConfig)
    # Turbulence on the quadrotor.
    turbulence: TurbulenceConfig = dataclasses.field(default_factory=TurbulenceConfig)
    # NMPC solves that fail or raise.
    solver: SolverFaultsConfig = dataclasses.field(default_factory=SolverFaultsConfig)


def RequireFaultsSupported(scenario: "SensingAndControlConfig", *, has_plant: bool):
    """Raises for a fault the diagram cannot honour.

    Args:
        scenario: the scenario.
        has_plant: the vehicle is a ``QuadrotorPlant`` (a force input);
            False for the kinematic free camera.

    Raises:
        ValueError: naming the fault: gusts or turbulence without a plant;
            a depth fault with the moment IBVS (it takes no depth), a solver
            fault with it (it solves nothing).
    """
    faults = scenario.faults
    if not has_plant:
        for name in ("gusts", "turbulence"):
            if getattr(faults, name).active:
                raise ValueError(
                    f"faults.{name} needs a quadrotor plant; this scenario's "
                    "vehicle is the kinematic free camera"
                )
    if scenario.controller == "moments_ibvs":
        for name in ("depth", "solver"):
            if getattr(faults, name).active:
                raise ValueError(
                    f"faults.{name} applies to the predictive controllers "
                    f"('vs_nmpc', 'moments_nmpc'), not to {scenario.controller!r}"
                )


def AddImageFaults(
    builder: DiagramBuilder,
    scenario: "SensingAndControlConfig",
    camera: DownwardCamera,
    X_WB_port: OutputPort,
) -> OutputPort:
    """The image the extractor receives: the camera's, through the faults.

    Adds an :class:`ImageFaults` named ``image_faults`` when
    ``scenario.faults.image`` injects any fault; otherwise adds nothing.

    Args:
        builder: where the system is added.
        scenario: its ``faults.image`` and ``seed``.
        camera: the camera (its config gives the rate, size and renderer).
        X_WB_port: the body pose (abstract ``RigidTransform``).

    Returns:
        The faulted ``color_image`` port, or the camera's.
    """
    if not scenario.faults.image.active:
        return camera.get_color_image_output_port()
    faults = builder.AddNamedSystem(
        "image_faults", ImageFaults(scenario.faults.image, camera.config, scenario.seed)
    )
    builder.Connect(
        camera.get_color_image_output_port(), faults.get_color_image_input_port()
    )
    builder.Connect(X_WB_port, faults.get_pose_input_port())
    return faults.get_color_image_output_port()


def AddDepthError(
    builder: DiagramBuilder,
    scenario: "SensingAndControlConfig",
    depth_port: OutputPort,
) -> OutputPort:
    """The depth the NMPC receives: the extractor's, times the factor.

    Adds a ``Gain`` named ``depth_error`` when ``faults.depth.scale != 1``.

    Returns:
        The scaled depth port (1) [m], or ``depth_port``.
    """
    depth = scenario.faults.depth
    if not depth.active:
        return depth_port
    gain = builder.AddNamedSystem("depth_error", Gain(depth.scale, 1))
    builder.Connect(depth_port, gain.get_input_port())
    return gain.get_output_port()


def AddWind(
    builder: DiagramBuilder,
    scenario: "CoastlineTrackingScenario",
    force_port: InputPort,
) -> WindDisturbance:
    """Adds the wind (``wind_W`` plus ``faults.gusts`` and
    ``faults.turbulence``) as a :class:`WindDisturbance` named ``wind``,
    connected to ``force_port`` (the plant's ``disturbance_force_W``)."""
    wind = builder.AddNamedSystem(
        "wind",
        WindDisturbance(
            scenario.wind_W,
            scenario.faults.gusts,
            scenario.faults.turbulence,
            scenario.seed,
        ),
    )
    builder.Connect(wind.get_force_output_port(), force_port)
    return wind


def AddSolverFaults(
    scenario: "SensingAndControlConfig", controller: PredictiveController
) -> SolverFaultInjector | None:
    """Makes ``controller`` consult a :class:`SolverFaultInjector` before
    each solve when ``faults.solver`` injects any fault.

    Args:
        scenario: its ``faults.solver``, ``mpc.dt`` (which times the
            outages) and ``seed``.
        controller: the NMPC's pure controller (``VisualServoMpcSystem.mpc``).

    Returns:
        The injector, or None.
    """
    config = scenario.faults.solver
    if not config.active:
        return None
    injector = SolverFaultInjector(config, scenario.mpc.dt, scenario.seed)
    controller.inject_faults(injector)
    return injector
