"""The classical alternative: image-based visual servoing on image moments.

The paper compares its NMPC against image-moment schemes (its refs.
burlacu2014predictive and chaumette2004image). This is the classical law
those build on: the features ``s = [x_n, y_n, a_n, alpha]`` of Tahri and
Chaumette (2005) (``model.moments``), whose interaction matrix for a
downward camera over a plane parallel to the image is ``-I`` in ``(vx, vy,
vz, wz)``, so the exponential-decrease law ``nu = -lambda L^+ (s - s*)`` is

    vx = lambda (x_n - x_n*),  vy = lambda (y_n - y_n*),
    vz = lambda (a_n - a_n*),  wz = lambda_w (alpha - alpha*),

saturated at the twist limits. It has no model of the target's motion and
no constraint handling: a proportional law on the error, which leaves a
steady error on a moving target (the paper's finding for the image-moment
scheme).
"""

import dataclasses
import math

import numpy as np

from control.config import check_twist_limits
from model._validation import check_depth
from model.moments import moment_features, polygon_moments

__all__ = ["MomentsIbvsConfig", "MomentsIbvs"]


@dataclasses.dataclass
class MomentsIbvsConfig:
    """Gains and limits of :class:`MomentsIbvs`."""

    gain: float = 0.5  # lambda of x_n, y_n, a_n [1/s]
    yaw_gain: float = 0.5  # lambda_w of alpha [1/s]
    # Twist limits [vx, vy, vz, wx, wy, wz] [m/s, rad/s]; the twist is
    # scaled down as a whole to respect them (its direction is kept).
    nu_max: list[float] = dataclasses.field(
        default_factory=lambda: [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]
    )

    def __post_init__(self):
        for name in ("gain", "yaw_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"MomentsIbvsConfig.{name} must be positive, got {value!r}"
                )
        check_twist_limits("MomentsIbvsConfig", self.nu_max)


class MomentsIbvs:
    """The classical moment-based IBVS law (pure; no Drake system).

    Args:
        config: gains and limits.
        desired_features: ``[x_n*, y_n*, a_n*, alpha*]``; see
            :meth:`DesiredFeatures`.
        desired_depth: ``Z*`` [m]; with ``desired_area`` it defines
            ``a_n`` (``model.moments.moment_features``).
        desired_area: ``a*`` [normalized^2].
    """

    def __init__(
        self, config: MomentsIbvsConfig, desired_features, desired_depth, desired_area
    ):
        self.config = dataclasses.replace(config)
        self.desired = np.asarray(desired_features, dtype=float)
        if self.desired.shape != (4,) or not np.all(np.isfinite(self.desired)):
            raise ValueError(
                f"desired_features must be 4 finite values, got {desired_features!r}"
            )
        check_depth(float(desired_depth), "desired_depth")
        if not (math.isfinite(desired_area) and desired_area > 0):
            raise ValueError(f"desired_area must be positive, got {desired_area!r}")
        self.desired_depth = float(desired_depth)
        self.desired_area = float(desired_area)

    @staticmethod
    def DesiredFeatures(desired_vertices, desired_depth):
        """``(features, area)`` of the desired view's polygon."""
        area = abs(polygon_moments(desired_vertices)[0])
        return moment_features(desired_vertices, desired_depth, area), area

    def twist(self, vertices) -> np.ndarray:
        """The ``(6,)`` twist in the (level) camera frame for the vertices.

        Raises ``ValueError`` for a degenerate polygon.
        """
        s = moment_features(vertices, self.desired_depth, self.desired_area)
        e = s - self.desired
        # alpha is defined modulo pi.
        e[3] = (e[3] + math.pi / 2) % math.pi - math.pi / 2
        nu = np.zeros(6)
        nu[[0, 1, 2]] = self.config.gain * e[:3]
        nu[5] = self.config.yaw_gain * e[3]
        limit = np.asarray(self.config.nu_max, dtype=float)
        peak = float(np.max(np.abs(nu) / limit))
        # 1 - 1e-9: strictly inside the limits, as the NMPC's twists are.
        return nu * ((1.0 - 1e-9) / peak) if peak >= 1.0 - 1e-9 else nu
