"""Deformable targets: closed, star-shaped blobs whose outline deforms,
rotates, translates and grows or shrinks, and five named presets (the
paper's five targets).
"""

import dataclasses
import math

import numpy as np

from model._validation import all_finite, require, require_finite_fields

__all__ = [
    "DeformableTargetConfig",
    "DEFORMABLE_TARGET_PRESETS",
    "deformable_target_preset",
    "deformable_target_at",
]


@dataclasses.dataclass
class DeformableTargetConfig:
    """A closed blob that deforms, rotates, translates and breathes.

    In polar form about its centre ``c(t) = center_W + velocity_W t``, with
    the outline rotated by ``psi(t) = orientation + rotation_rate t``::

        r(theta, t) = radius scale(t) (1 + sum_k a_k sin(k theta + phi_k
                                                        + w_k t))
        scale(t) = exp(growth_rate t) (1 + breathing_amplitude
                                       sin(2 pi t / breathing_period))

    for harmonics ``k = 2, 3, ...`` with amplitudes ``harmonic_amplitudes``,
    seeded phases ``phi_k`` and rates ``w_k = deformation_rate`` times a
    seeded factor in ``[0.5, 1.5]`` with a seeded sign.
    """

    seed: int = 0  # seeds the harmonics' phases and rates
    center_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0]
    )  # centre at t = 0 in W [m]
    velocity_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0]
    )  # translation in W [m/s]
    radius: float = 4.0  # mean radius at t = 0 [m]
    num_points: int = 180  # M, samples of the outline
    orientation: float = 0.0  # outline rotation at t = 0 [rad]
    rotation_rate: float = 0.0  # [rad/s]
    harmonic_amplitudes: list[float] = dataclasses.field(
        default_factory=lambda: [0.15, 0.08]
    )  # a_k for k = 2, 3, ... [fraction of the radius]
    deformation_rate: float = 0.5  # typical harmonic phase rate [rad/s]
    growth_rate: float = 0.0  # exponential growth (negative: shrink) [1/s]
    breathing_amplitude: float = 0.0  # [fraction of the radius]
    breathing_period: float = 10.0  # [s]

    def __post_init__(self):
        self.validate()

    def validate(self):
        owner = "DeformableTargetConfig"
        for name in ("center_W", "velocity_W"):
            value = getattr(self, name)
            require(
                len(value) == 2 and all_finite(value),
                owner,
                name,
                value,
                "two finite numbers",
            )
        require_finite_fields(
            self,
            owner,
            (
                "radius",
                "orientation",
                "rotation_rate",
                "deformation_rate",
                "growth_rate",
                "breathing_amplitude",
                "breathing_period",
            ),
        )
        require(self.radius > 0, owner, "radius", self.radius, "positive")
        require(
            self.breathing_period > 0,
            owner,
            "breathing_period",
            self.breathing_period,
            "positive",
        )
        require(
            0 <= self.breathing_amplitude < 0.9,
            owner,
            "breathing_amplitude",
            self.breathing_amplitude,
            "in [0, 0.9)",
        )
        require(
            int(self.num_points) == self.num_points and self.num_points >= 8,
            owner,
            "num_points",
            self.num_points,
            "an integer >= 8",
        )
        amplitudes = np.asarray(self.harmonic_amplitudes, dtype=float)
        require(
            all_finite(amplitudes) and np.sum(np.abs(amplitudes)) < 0.9,
            owner,
            "harmonic_amplitudes",
            self.harmonic_amplitudes,
            "finite with sum(|a_k|) < 0.9 (a star-shaped outline)",
        )
        highest = len(amplitudes) + 1
        require(
            self.num_points >= 8 * highest,
            owner,
            "num_points",
            self.num_points,
            f"at least 8 per period of the highest harmonic ({highest})",
        )


DEFORMABLE_TARGET_PRESETS: dict[str, DeformableTargetConfig] = {
    # Target 1: a slowly pulsing, gently lobed blob, nearly still.
    "pulsing_blob": DeformableTargetConfig(
        seed=1,
        radius=4.0,
        harmonic_amplitudes=[0.12, 0.06],
        deformation_rate=0.4,
        breathing_amplitude=0.15,
        breathing_period=8.0,
    ),
    # Target 2: a rotating four-armed star.
    "rotating_star": DeformableTargetConfig(
        seed=2,
        radius=4.5,
        harmonic_amplitudes=[0.0, 0.0, 0.3],
        deformation_rate=0.1,
        rotation_rate=0.15,
    ),
    # Target 3: an elongated blob drifting across the ground.
    "drifting_ellipse": DeformableTargetConfig(
        seed=3,
        radius=4.0,
        harmonic_amplitudes=[0.3, 0.05],
        deformation_rate=0.2,
        velocity_W=[0.4, 0.2],
        rotation_rate=0.05,
    ),
    # Target 4: an amoeba whose many lobes change quickly.
    "wobbling_amoeba": DeformableTargetConfig(
        seed=4,
        radius=3.5,
        harmonic_amplitudes=[0.12, 0.1, 0.08, 0.06],
        deformation_rate=1.2,
        velocity_W=[0.15, -0.1],
    ),
    # Target 5: a spreading spill: grows, drifts and deforms.
    "spreading_spill": DeformableTargetConfig(
        seed=5,
        radius=3.0,
        harmonic_amplitudes=[0.18, 0.1, 0.05],
        deformation_rate=0.3,
        growth_rate=0.02,
        velocity_W=[0.2, 0.1],
        rotation_rate=-0.05,
    ),
}


def deformable_target_preset(name: str) -> DeformableTargetConfig:
    """A copy of the named preset of :data:`DEFORMABLE_TARGET_PRESETS`."""
    if name not in DEFORMABLE_TARGET_PRESETS:
        raise ValueError(
            f"unknown deformable target preset {name!r}; choose one of "
            f"{sorted(DEFORMABLE_TARGET_PRESETS)}"
        )
    return dataclasses.replace(DEFORMABLE_TARGET_PRESETS[name])


def _harmonic_terms(config: DeformableTargetConfig):
    """Seeded ``(orders, phases, rates)`` of the shape harmonics."""
    count = len(config.harmonic_amplitudes)
    rng = np.random.default_rng([config.seed, 2])
    phases = rng.uniform(0.0, 2.0 * np.pi, count)
    rates = (
        config.deformation_rate
        * rng.uniform(0.5, 1.5, count)
        * rng.choice([-1.0, 1.0], count)
    )
    return np.arange(2, count + 2), phases, rates


def deformable_target_at(config: DeformableTargetConfig, t: float):
    """``(points, velocity)``: the outline's ``(M, 2)`` points in W [m] at
    time ``t`` and their velocities [m/s], at fixed polar angles."""
    orders, phases, rates = _harmonic_terms(config)
    amplitudes = np.asarray(config.harmonic_amplitudes, dtype=float)
    theta = np.linspace(0.0, 2.0 * np.pi, config.num_points, endpoint=False)
    argument = np.outer(theta, orders) + phases + rates * t
    shape = 1.0 + np.sin(argument) @ amplitudes
    shape_rate = np.cos(argument) @ (amplitudes * rates)
    omega_b = 2.0 * np.pi / config.breathing_period
    breathing = 1.0 + config.breathing_amplitude * math.sin(omega_b * t)
    growth = math.exp(config.growth_rate * t)
    scale = growth * breathing
    scale_rate = growth * (
        config.growth_rate * breathing
        + config.breathing_amplitude * omega_b * math.cos(omega_b * t)
    )
    r = config.radius * scale * shape
    r_rate = config.radius * (scale_rate * shape + scale * shape_rate)
    psi = config.orientation + config.rotation_rate * t
    direction = np.stack([np.cos(theta + psi), np.sin(theta + psi)], axis=1)
    perpendicular = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    center = (
        np.asarray(config.center_W, float) + np.asarray(config.velocity_W, float) * t
    )
    points = center + r[:, None] * direction
    velocity = (
        np.asarray(config.velocity_W, float)
        + r_rate[:, None] * direction
        + (config.rotation_rate * r)[:, None] * perpendicular
    )
    return points, velocity
