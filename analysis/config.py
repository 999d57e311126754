"""The configuration the verification studies check the paper's claims on.

The paper's lemmas are stated for the OCP of eq. (initial_ocp): weights
``Q, R, P``, input limits, the step ``dt``, the horizon ``n``, the depth
``z`` and the constraint set (field of view, area bounds). The studies
take all of these from the NMPC's own ``MpcConfig`` (nested here), so they
check the configuration the controller actually runs, plus the scene (the
depth and the desired polygon) and the vehicle whose plant and cascaded
PID are linearised at hover.
"""

import dataclasses

import numpy as np

from control.config import FREE_TWIST_COMPONENTS, MpcConfig
from model.barriers import StateBarrierParams
from model.camera import CameraIntrinsics
from model.polygon import polygon_state
from systems.cascaded_pid import CascadedPidGains
from systems.quadrotor_plant import QuadrotorParams

__all__ = ["VerificationConfig", "desired_polygon"]


def desired_polygon(N: int = 4, radius: float = 0.5, phase: float = 0.3):
    """A regular N-gon, centred, counter-clockwise in image axes.

    With ``phase = 0.3`` rad the reference vertices 0 and 1 give
    ``|x_1 + x_2 - 2 xbar|`` well away from zero for ``N >= 3``.

    Args:
        N: vertex count.
        radius: circumradius [normalized].
        phase: angle of the first vertex [rad].

    Returns:
        The ``(N, 2)`` vertices [normalized].
    """
    angles = phase + 2.0 * np.pi * np.arange(N) / N
    return radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@dataclasses.dataclass
class VerificationConfig:
    """The OCP whose claims are checked, the scene and the vehicle.

    Raises:
        ValueError: naming the field, for a bad value.
    """

    # What this configuration is; the report names it in its opening lines.
    name: str = "the NMPC's MpcConfig defaults"
    mpc: MpcConfig = dataclasses.field(default_factory=MpcConfig)
    # The camera whose image bounds the L1 barrier's field of view.
    intrinsics: CameraIntrinsics = dataclasses.field(default_factory=CameraIntrinsics)
    # Inset of the barrier's field of view from the image borders (the
    # extractor's level window), [x, y] [normalized].
    field_of_view_inset: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0]
    )
    depth: float = 10.0  # z, depth of the target plane [m]
    vertex_count: int = 4  # N of the desired polygon
    desired_radius: float = 0.5  # circumradius of the desired polygon [normalized]
    # The vehicle linearised at hover with its cascaded PID.
    vehicle: QuadrotorParams = dataclasses.field(default_factory=QuadrotorParams.iris)
    pid: CascadedPidGains = dataclasses.field(default_factory=CascadedPidGains)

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

    @staticmethod
    def from_coastline_scenario(scenario, name: str) -> "VerificationConfig":
        """The configuration a coastline scenario flies.

        Args:
            scenario: a ``diagrams.scenarios.CoastlineTrackingScenario``
                (read only through its fields, so that ``analysis`` does not
                import ``diagrams``).
            name: what the configuration is, for the report (e.g. the
                scenario's file name).

        Returns:
            The scenario's ``mpc``, its ``altitude`` as the depth, the
            intrinsics its extractor believes and its level window (the
            barrier's field of view), its vehicle and PID gains; the desired
            polygon keeps its defaults.
        """
        return VerificationConfig(
            name=name,
            mpc=dataclasses.replace(scenario.mpc),
            intrinsics=scenario.believed_intrinsics(),
            field_of_view_inset=list(scenario.extractor.level_window_inset),
            depth=float(scenario.altitude),
            vehicle=dataclasses.replace(scenario.quadrotor),
            pid=dataclasses.replace(scenario.pid),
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
    def barriers(self) -> StateBarrierParams:
        """The NMPC's barrier parameters, on the camera's field of view."""
        return self.mpc.barrier.params(
            self.intrinsics.field_of_view(self.field_of_view_inset)
        )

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

    def desired_vertices(self) -> np.ndarray:
        """The desired polygon, ``(N, 2)`` [normalized]."""
        return desired_polygon(self.vertex_count, self.desired_radius)

    def x_desired(self) -> np.ndarray:
        """x~ of the desired polygon, ``(4,)``."""
        return polygon_state(self.desired_vertices())
