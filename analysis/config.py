"""The configuration the verification studies check the paper's claims on.

The paper's lemmas are stated for the OCP of eq. (initial_ocp): weights
``Q, R, P``, input limits, the step ``dt``, the horizon ``n``, the depth
``z`` and the constraint set (field of view, area bounds). The studies
take all of these from the NMPC's own ``MpcConfig`` (nested here), so they
check the configuration the controller actually runs, plus the scene: the
depth and the desired polygon.
"""

import dataclasses

import numpy as np

from control.config import FREE_TWIST_COMPONENTS, MpcConfig
from model.camera import CameraIntrinsics
from model.polygon import polygon_state

__all__ = ["VerificationConfig", "desired_polygon"]


def desired_polygon(N: int = 4, radius: float = 0.5, phase: float = 0.3):
    """The desired N-gon: regular, centred, counter-clockwise [normalized].

    With ``phase = 0.3`` rad the reference vertices 0 and 1 give
    ``|x_1 + x_2 - 2 xbar|`` well away from zero for ``N >= 3``.
    """
    angles = phase + 2.0 * np.pi * np.arange(N) / N
    return radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@dataclasses.dataclass
class VerificationConfig:
    """The OCP whose claims are checked, and the scene.

    Raises ``ValueError`` naming the field for a bad value.
    """

    mpc: MpcConfig = dataclasses.field(default_factory=MpcConfig)
    # The camera whose image bounds the L1 barrier's field of view.
    intrinsics: CameraIntrinsics = dataclasses.field(default_factory=CameraIntrinsics)
    depth: float = 10.0  # z, depth of the target plane [m]
    vertex_count: int = 4  # N of the desired polygon
    desired_radius: float = 0.5  # circumradius of the desired polygon [normalized]

    def __post_init__(self):
        if not (np.isfinite(self.depth) and self.depth > 0):
            raise ValueError(
                f"VerificationConfig.depth must be positive, got {self.depth!r}"
            )
        if int(self.vertex_count) != self.vertex_count or self.vertex_count < 3:
            raise ValueError(
                f"VerificationConfig.vertex_count must be an integer >= 3, "
                f"got {self.vertex_count!r}"
            )
        if not (np.isfinite(self.desired_radius) and self.desired_radius > 0):
            raise ValueError(
                f"VerificationConfig.desired_radius must be positive, "
                f"got {self.desired_radius!r}"
            )

    @property
    def dt(self) -> float:
        """The prediction step [s]."""
        return float(self.mpc.dt)

    @property
    def horizon(self) -> int:
        """The prediction horizon n [steps]."""
        return int(self.mpc.horizon)

    @property
    def free_components(self) -> tuple[int, ...]:
        """Indices of ``nu`` the drone moves (the others are zero)."""
        return FREE_TWIST_COMPONENTS[self.mpc.dof]

    @property
    def barriers(self):
        """The NMPC's ``StateBarrierParams`` (margins and field of view)."""
        return self.mpc.barrier.params(self.intrinsics.field_of_view())

    @property
    def Q(self) -> np.ndarray:
        """Diagonal of Q, ``(4,)``."""
        return np.asarray(self.mpc.Q, dtype=float)

    @property
    def P(self) -> np.ndarray:
        """Diagonal of P, ``(4,)``."""
        return np.asarray(self.mpc.P, dtype=float)

    @property
    def R(self) -> np.ndarray:
        """Diagonal of R over all six twist components, ``(6,)``.

        The NMPC weighs only the free components; the others are zero in
        every plan, and get the largest configured weight here, which
        makes no difference to any cost.
        """
        R = np.full(6, float(np.max(self.mpc.R)))
        R[list(self.free_components)] = self.mpc.R
        return R

    @property
    def nu_max(self) -> np.ndarray:
        """Twist limits, ``(6,)`` [m/s, rad/s]."""
        return np.asarray(self.mpc.nu_max, dtype=float)

    def desired_vertices(self):
        """The desired polygon, ``(N, 2)`` [normalized]."""
        return desired_polygon(self.vertex_count, self.desired_radius)

    def x_desired(self):
        """x~ of the desired polygon."""
        return polygon_state(self.desired_vertices())
