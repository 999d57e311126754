"""The configuration the verification studies check the paper's claims on.

The paper's lemmas are stated for the OCP of eq. (initial_ocp): weights
``Q, R, P``, input limits, the step ``dt``, the horizon ``n``, the depth
``z`` and the constraint set (field of view, area bounds). This module
gathers them in one typed dataclass, built from the NMPC's ``MpcConfig``
by :func:`verification_config_from_mpc` so that the studies check the
configuration the controller actually runs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from model.barriers import StateBarrierParams
from model.polygon import polygon_state

__all__ = [
    "VerificationConfig",
    "desired_polygon",
    "verification_config_from_mpc",
]


def desired_polygon(N: int = 4, radius: float = 0.5, phase: float = 0.3):
    """The desired N-gon: regular, centred, counter-clockwise [normalized].

    With ``phase = 0.3`` rad the reference vertices 0 and 1 give
    ``|x_1 + x_2 - 2 xbar|`` well away from zero for ``N >= 3``.
    """
    angles = phase + 2.0 * np.pi * np.arange(N) / N
    return radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@dataclasses.dataclass
class VerificationConfig:
    """Weights, limits and sets of the OCP whose claims are checked.

    Raises ``ValueError`` naming the field for a bad value.
    """

    dt: float = 0.05  # prediction step [s]
    horizon: int = 10  # n, prediction steps
    depth: float = 10.0  # z, depth of the target plane [m]
    Q: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)  # diag of Q [1]
    R: tuple[float, ...] = (0.1,) * 6  # diag of R [(s/m)^2, (s/rad)^2]
    P: tuple[float, ...] = (10.0, 10.0, 10.0, 10.0)  # diag of P [1]
    nu_max: tuple[float, ...] = (1.0, 1.0, 1.0, 0.5, 0.5, 0.5)  # [m/s, rad/s]
    barriers: StateBarrierParams = dataclasses.field(
        default_factory=StateBarrierParams
    )
    vertex_count: int = 4  # N of the desired polygon
    desired_radius: float = 0.5  # circumradius of the desired polygon [normalized]
    free_components: tuple[int, ...] = (0, 1, 2, 5)  # nu indices the drone moves

    def __post_init__(self):
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"VerificationConfig.dt must be positive, got {self.dt!r}")
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(
                f"VerificationConfig.horizon must be a positive integer, "
                f"got {self.horizon!r}"
            )
        if not (np.isfinite(self.depth) and self.depth > 0):
            raise ValueError(
                f"VerificationConfig.depth must be positive, got {self.depth!r}"
            )
        for name, size in (("Q", 4), ("R", 6), ("P", 4), ("nu_max", 6)):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (size,) or not np.all(value > 0):
                raise ValueError(
                    f"VerificationConfig.{name} must be {size} positive numbers, "
                    f"got {getattr(self, name)!r}"
                )
        if self.vertex_count < 3:
            raise ValueError(
                f"VerificationConfig.vertex_count must be >= 3, "
                f"got {self.vertex_count!r}"
            )

    def desired_vertices(self):
        """The desired polygon, ``(N, 2)`` [normalized]."""
        return desired_polygon(self.vertex_count, self.desired_radius)

    def x_desired(self):
        """x~ of the desired polygon."""
        return polygon_state(self.desired_vertices())


def verification_config_from_mpc(mpc_config, depth: float, **overrides):
    """A :class:`VerificationConfig` with the weights and limits of an NMPC.

    Parameters
    ----------
    mpc_config : systems.vs_nmpc.MpcConfig
        The controller's configuration: its ``dt``, ``horizon``, ``Q``,
        ``R``, ``P``, input limits and barrier parameters are used.
    depth : float
        The depth of the target plane [m].
    overrides
        Further :class:`VerificationConfig` fields.
    """
    return VerificationConfig(
        dt=float(mpc_config.dt),
        horizon=int(mpc_config.horizon),
        depth=depth,
        Q=tuple(np.diag(np.atleast_2d(mpc_config.Q)) if np.ndim(mpc_config.Q) == 2
                else mpc_config.Q),
        R=tuple(np.diag(np.atleast_2d(mpc_config.R)) if np.ndim(mpc_config.R) == 2
                else mpc_config.R),
        P=tuple(np.diag(np.atleast_2d(mpc_config.P)) if np.ndim(mpc_config.P) == 2
                else mpc_config.P),
        nu_max=tuple(mpc_config.nu_max),
        barriers=mpc_config.barriers,
        **overrides,
    )
