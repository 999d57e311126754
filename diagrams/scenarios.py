"""Typed scenarios for the closed-loop studies, loadable from YAML.

A scenario nests the configurations of every system in the loop and
Drake's ``SimulatorConfig``. :func:`LoadScenario` layers a YAML file and a
YAML override string on the defaults (as manipulation's ``LoadScenario``),
then validates the whole tree: an unknown key, a value of the wrong type
or out of range raises ``ValueError`` naming the field.
"""

import dataclasses
import math
import pathlib
import typing

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import SimulatorConfig

from control.config import BarrierConfig, MpcConfig
from model.camera import CameraIntrinsics
from systems.cascaded_pid import CascadedPidGains
from systems.moments_ibvs import MomentsIbvsConfig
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
    "VisualizationConfig",
    "CoastlineTrackingScenario",
    "DeformableTargetScenario",
    "LoadScenario",
    "SaveScenario",
    "overrides_to_yaml",
]


def _require(condition, owner, field, value, what):
    if not condition:
        raise ValueError(f"{owner}.{field} must be {what}, got {value!r}")


@dataclasses.dataclass
class VisualizationConfig:
    """What the run draws and records (Meshcat and the camera video)."""

    publish_period: float = 0.05  # Meshcat drawing period [s]
    overlay_period: float = 0.1  # contour, footprint and trail period [s]
    trail_length: int = 300  # trail segments [-]
    contour_radius: float = 80.0  # draw the contour this near the drone [m]
    video_period: float = 0.1  # camera-view video frame period [s]
    video_scale: float = 0.5  # camera-view video image scale [-]

    def __post_init__(self):
        owner = "VisualizationConfig"
        for name in (
            "publish_period",
            "overlay_period",
            "contour_radius",
            "video_period",
        ):
            value = getattr(self, name)
            _require(math.isfinite(value) and value > 0, owner, name, value, "positive")
        _require(
            0 < self.video_scale <= 1,
            owner,
            "video_scale",
            self.video_scale,
            "in (0, 1]",
        )
        _require(
            int(self.trail_length) == self.trail_length and self.trail_length >= 1,
            owner,
            "trail_length",
            self.trail_length,
            "an integer >= 1",
        )


# The closed loops solve with the real-time Gauss-Newton iterations: IPOPT
# through Drake (limited-memory Hessian) has a p99 above the 50 ms control
# period (bench/README.md); it stays the reference the RTI is checked
# against, and ``--set mpc.solver=ipopt`` selects it.
CLOSED_LOOP_SOLVER = "rti"

# Inset of the extractor's level-frame window for the coastline
# [normalized]: a tilt of 14 degrees moves the view by about 0.25.
COASTLINE_WINDOW_INSET = 0.25


def _coastline_extractor():
    return ExtractorConfig(level_window_inset=COASTLINE_WINDOW_INSET)


def _coastline_mpc():
    # The sea region in view is large: the area bounds bracket half the
    # level window (1.7 normalized^2 at the authors' camera) with room on
    # both sides; the field of view of the barrier is the level window
    # (diagrams.loop computes it from the intrinsics). The NMPC
    # runs on the level camera with the drone's 4 DoF.
    return MpcConfig(
        barrier=BarrierConfig(
            gamma=[0.3, 0.2],
            area_bounds=[0.2, 3.2],
            delta=0.3,
        ),
        nu_max=[2.0, 2.0, 1.0, 0.5, 0.5, 0.5],
        solver=CLOSED_LOOP_SOLVER,
    )


def _deformable_target_mpc():
    # The free camera holds roll and pitch (dof 4). The authors' weights
    # leave the log-area error to decay over tens of seconds (Q_33 = 1,
    # R_vz = 300); this study weighs it as the centroid, as a target that
    # grows and shrinks needs.
    return MpcConfig(
        Q=[650.0, 650.0, 100.0, 180.0],
        P=[650.0, 650.0, 100.0, 180.0],
        R=[5.0, 10.0, 30.0, 5.0],
        solver=CLOSED_LOOP_SOLVER,
    )


@dataclasses.dataclass
class CoastlineTrackingScenario:
    """The paper's coastline study: the quadrotor follows a wavy shore.

    The drone flies along the coast at ``forward_speed`` (a feed-forward of
    the velocity command, as in the paper) while the NMPC keeps the sea in
    view at the desired image configuration: the waterline straight up the
    image, ``waterline_offset`` from its centre, seen from ``altitude``.
    The desired polygon state is what the extractor reports for that view
    of a straight coast (``diagrams.coastline.DesiredCoastlineFeatures``).
    """

    duration: float = 30.0  # [s]
    # Seeds the coastline's shape and waves and the camera's texture and
    # noise (it overrides their own seeds).
    seed: int = 0
    coastline: CoastlineConfig = dataclasses.field(default_factory=CoastlineConfig)
    quadrotor: QuadrotorParams = dataclasses.field(default_factory=QuadrotorParams.iris)
    pid: CascadedPidGains = dataclasses.field(default_factory=CascadedPidGains)
    camera: DownwardCameraConfig = dataclasses.field(
        default_factory=DownwardCameraConfig
    )
    extractor: ExtractorConfig = dataclasses.field(default_factory=_coastline_extractor)
    # What the extractor believes; the camera's true intrinsics by default.
    extractor_intrinsics: CameraIntrinsics = dataclasses.field(
        default_factory=CameraIntrinsics
    )
    mpc: MpcConfig = dataclasses.field(default_factory=_coastline_mpc)
    mpc_rate: float = 20.0  # NMPC solve rate [Hz]
    # "vs_nmpc" (the paper's) or "moments_ibvs" (the classical alternative).
    controller: str = "vs_nmpc"
    ibvs: MomentsIbvsConfig = dataclasses.field(
        default_factory=lambda: MomentsIbvsConfig(nu_max=[2.0, 2.0, 1.0, 0.5, 0.5, 0.5])
    )
    altitude: float = 15.0  # initial and desired height above the water [m]
    waterline_offset: float = 0.0  # desired waterline image x [normalized]
    forward_speed: float = 1.5  # feed-forward along the coast [m/s]
    initial_along_shore: float = -60.0  # start, along the shore from centre [m]
    initial_lateral_error: float = 5.0  # start, landward of the goal [m]
    initial_yaw_error: float = 0.3  # start, yaw from the shore's direction [rad]
    wind_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0]
    )  # constant disturbance force on the drone, in W [N]
    simulator: SimulatorConfig = dataclasses.field(
        default_factory=lambda: SimulatorConfig(
            integration_scheme="runge_kutta3", max_step_size=0.01, accuracy=1e-3
        )
    )
    visualization: VisualizationConfig = dataclasses.field(
        default_factory=VisualizationConfig
    )

    def __post_init__(self):
        _validate_common(self, "CoastlineTrackingScenario")
        owner = "CoastlineTrackingScenario"
        _require(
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
            _require(math.isfinite(value), owner, name, value, "finite")
        _require(
            abs(self.waterline_offset) < 0.8,
            owner,
            "waterline_offset",
            self.waterline_offset,
            "inside the image, |x| < 0.8",
        )
        _require(
            len(self.wind_W) == 3 and np.all(np.isfinite(self.wind_W)),
            owner,
            "wind_W",
            self.wind_W,
            "3 finite forces [N]",
        )


@dataclasses.dataclass
class DeformableTargetScenario:
    """The paper's first study: a free-flying camera (roll and pitch held at
    zero) tracks a deforming target on the ground."""

    duration: float = 20.0  # [s]
    seed: int = 0  # seeds the target's deformation and the camera (overrides)
    # One of DEFORMABLE_TARGET_PRESETS; "" to use ``target`` as given.
    target_preset: str = "pulsing_blob"
    target: DeformableTargetConfig = dataclasses.field(
        default_factory=DeformableTargetConfig
    )
    camera: DownwardCameraConfig = dataclasses.field(
        default_factory=DownwardCameraConfig
    )
    extractor: ExtractorConfig = dataclasses.field(default_factory=ExtractorConfig)
    extractor_intrinsics: CameraIntrinsics = dataclasses.field(
        default_factory=CameraIntrinsics
    )
    mpc: MpcConfig = dataclasses.field(default_factory=_deformable_target_mpc)
    mpc_rate: float = 20.0  # NMPC solve rate [Hz]
    # "vs_nmpc" (the paper's) or "moments_ibvs" (the classical alternative).
    controller: str = "vs_nmpc"
    ibvs: MomentsIbvsConfig = dataclasses.field(default_factory=MomentsIbvsConfig)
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
    simulator: SimulatorConfig = dataclasses.field(
        default_factory=lambda: SimulatorConfig(
            integration_scheme="runge_kutta3", max_step_size=0.02, accuracy=1e-4
        )
    )
    visualization: VisualizationConfig = dataclasses.field(
        default_factory=VisualizationConfig
    )

    def __post_init__(self):
        _validate_common(self, "DeformableTargetScenario")
        owner = "DeformableTargetScenario"
        if self.target_preset:
            _require(
                self.target_preset in DEFORMABLE_TARGET_PRESETS,
                owner,
                "target_preset",
                self.target_preset,
                f"one of {sorted(DEFORMABLE_TARGET_PRESETS)} or ''",
            )
        _require(
            len(self.desired_centroid) == 2,
            owner,
            "desired_centroid",
            self.desired_centroid,
            "[x, y]",
        )
        _require(
            math.isfinite(self.desired_area) and self.desired_area > 0,
            owner,
            "desired_area",
            self.desired_area,
            "positive",
        )
        _require(
            abs(self.desired_angle) < math.pi / 3,
            owner,
            "desired_angle",
            self.desired_angle,
            "within 60 degrees of 0",
        )
        _require(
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


def _validate_common(scenario, owner):
    _require(
        scenario.controller in ("vs_nmpc", "moments_ibvs"),
        owner,
        "controller",
        scenario.controller,
        "'vs_nmpc' or 'moments_ibvs'",
    )
    _require(
        math.isfinite(scenario.duration) and scenario.duration > 0,
        owner,
        "duration",
        scenario.duration,
        "positive",
    )
    _require(
        int(scenario.seed) == scenario.seed and scenario.seed >= 0,
        owner,
        "seed",
        scenario.seed,
        "a non-negative integer",
    )
    _require(
        math.isfinite(scenario.mpc_rate) and scenario.mpc_rate > 0,
        owner,
        "mpc_rate",
        scenario.mpc_rate,
        "positive",
    )
    if hasattr(scenario, "altitude"):
        _require(
            math.isfinite(scenario.altitude) and scenario.altitude > 1,
            owner,
            "altitude",
            scenario.altitude,
            "above 1 m",
        )
    for name in ("width", "height"):
        _require(
            getattr(scenario.extractor_intrinsics, name)
            == getattr(scenario.camera.intrinsics, name),
            owner,
            f"extractor_intrinsics.{name}",
            getattr(scenario.extractor_intrinsics, name),
            f"the camera's image {name}",
        )


def _revalidate(obj):
    """Rebuilds every nested dataclass so each ``__post_init__`` runs (YAML
    loading sets fields without it)."""
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        return obj
    changes = {
        field.name: _revalidate(getattr(obj, field.name))
        for field in dataclasses.fields(obj)
        if field.init
    }
    return type(obj)(**changes)


def _field_types(schema) -> dict:
    """Field name -> type of a dataclass or of a Drake config struct."""
    if dataclasses.is_dataclass(schema):
        return typing.get_type_hints(schema)
    return {field.name: field.type for field in getattr(schema, "__fields__", ())}


def _check_document(node, schema, path: str):
    """Names the first unknown key or wrongly typed value of a YAML tree.

    pydrake's loader says that a string is no float, but not where; this
    walk over the parsed document and the scenario's schema says where.
    """
    if schema is float or schema is int:
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise ValueError(f"{path} must be a number, got {node!r}")
        if schema is int and isinstance(node, float) and not node.is_integer():
            raise ValueError(f"{path} must be an integer, got {node!r}")
        return
    if schema is bool:
        if not isinstance(node, bool):
            raise ValueError(f"{path} must be true or false, got {node!r}")
        return
    if schema is str:
        if not isinstance(node, str):
            raise ValueError(f"{path} must be a string, got {node!r}")
        return
    if typing.get_origin(schema) is list:
        if not isinstance(node, list):
            raise ValueError(f"{path} must be a list, got {node!r}")
        (item,) = typing.get_args(schema)
        for i, value in enumerate(node):
            _check_document(value, item, f"{path}[{i}]")
        return
    fields = _field_types(schema)
    if fields:
        if not isinstance(node, dict):
            raise ValueError(f"{path} must be a mapping of fields, got {node!r}")
        for key, value in node.items():
            if key not in fields:
                raise ValueError(
                    f"{path}.{key} is not a field of {schema.__name__}; "
                    f"its fields are {sorted(fields)}"
                )
            _check_document(value, fields[key], f"{path}.{key}")


def _load_document(scenario, text: str, origin: str):
    tree = yaml.safe_load(text)
    if tree is None:
        return scenario
    _check_document(tree, type(scenario), f"{type(scenario).__name__} ({origin})")
    return yaml_load_typed(data=text, defaults=scenario)


def LoadScenario(
    *,
    filename: str | pathlib.Path | None = None,
    data: str | list[str] | None = None,
    scenario_type=CoastlineTrackingScenario,
):
    """The default scenario, overridden by a YAML file, then YAML strings.

    Args:
        filename: a YAML file of the scenario's fields (any subset).
        data: a YAML string, or a list of them applied in order (as
            :func:`overrides_to_yaml` makes from ``KEY=VALUE`` overrides).
        scenario_type: :class:`CoastlineTrackingScenario` or
            :class:`DeformableTargetScenario`.

    Raises:
        ValueError: naming the field, for an unknown key, a value of the
            wrong type or out of range, or a missing file.
    """
    scenario = scenario_type()
    if filename is not None:
        path = pathlib.Path(filename)
        if not path.is_file():
            raise ValueError(f"scenario file {str(path)!r} does not exist")
        scenario = _load_document(scenario, path.read_text(), str(path))
    for document in [data] if isinstance(data, str) else data or []:
        scenario = _load_document(scenario, document, "overrides")
    return _revalidate(scenario)


def SaveScenario(scenario, filename: str | pathlib.Path):
    """Writes the scenario as YAML that :func:`LoadScenario` reads back."""
    pathlib.Path(filename).write_text(yaml_dump_typed(scenario))


def overrides_to_yaml(assignments: list[str]) -> list[str]:
    """``["mpc.horizon=12", "seed=3"]`` -> YAML documents for LoadScenario.

    Values are YAML scalars or flow sequences (``wind_W=[1, 0, 0]``). An
    argument without ``=`` is taken as a YAML document itself. The
    ``KEY=VALUE`` assignments make one nested document, applied last.
    """
    documents, tree = [], {}
    for assignment in assignments:
        if "=" not in assignment:
            documents.append(assignment)
            continue
        key, value = assignment.split("=", 1)
        parts = key.strip().split(".")
        if not all(parts):
            raise ValueError(f"bad override key {key!r} in {assignment!r}")
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"override {assignment!r} conflicts with another")
        node[parts[-1]] = value.strip()

    def emit(node, indent):
        lines = []
        for key, value in node.items():
            if isinstance(value, dict):
                lines.append(f"{' ' * indent}{key}:")
                lines.extend(emit(value, indent + 2))
            else:
                lines.append(f"{' ' * indent}{key}: {value}")
        return lines

    if tree:
        documents.append("\n".join(emit(tree, 0)))
    return documents
