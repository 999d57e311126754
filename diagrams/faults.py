"""The faults a scenario injects: the ``faults:`` section of its YAML.

Every fault is off by default. Each is a typed config nested in
:class:`FaultsConfig`, applied by the factory that builds the system it
affects, never by patching a system. Today: a calibration error of the
intrinsics the image pipeline believes (:class:`CalibrationErrorConfig`).
"""

import dataclasses
import math

from model._validation import require
from model.camera import CameraIntrinsics

__all__ = ["CalibrationErrorConfig", "FaultsConfig"]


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
class FaultsConfig:
    """Every fault of a run; the defaults inject none.

    A new fault is a new field here, a config whose defaults mean "off".
    """

    # The error of the intrinsics the image pipeline believes.
    calibration: CalibrationErrorConfig = dataclasses.field(
        default_factory=CalibrationErrorConfig
    )
