"""Evolving contours on the ground plane: a coastline and deformable targets.

The paper tracks a coastline with waves and five deformable targets. Each
scenario here is a typed configuration with a ``seed``, and the contour at
time ``t`` is a pure function of ``(config, t)``:
:func:`contour_at` returns ``M`` points on the ground plane ``z = 0`` of the
world W (a closed polygon, ``M`` fixed per scenario) and their velocity.

- :class:`CoastlineConfig`: a shoreline of realistic shape over hundreds of
  metres (a seeded, fractal sum of sinusoids along a mean direction), with
  travelling waves and a slow tide moving the waterline. The waterline is an
  open curve; the tracked region is the sea, so the polygon is the waterline
  closed by two far-off corners on the sea side, big enough that the camera
  always sees it filled.
- :class:`DeformableTargetConfig`: a closed, star-shaped blob whose outline
  deforms (time-varying shape harmonics), rotates, translates and grows or
  shrinks. :data:`DEFORMABLE_TARGET_PRESETS` names five of them.

The velocity of a contour point is that of the point at a fixed curve
parameter (the shoreline abscissa, or the blob's polar angle), the
derivative of :func:`contour_at` in time.
"""

import dataclasses
import math

import numpy as np

from model._validation import require

__all__ = [
    "WaveTrain",
    "CoastlineConfig",
    "DeformableTargetConfig",
    "DEFORMABLE_TARGET_PRESETS",
    "deformable_target_preset",
    "num_contour_points",
    "contour_at",
]


def _finite(value) -> bool:
    return bool(np.all(np.isfinite(np.asarray(value, dtype=float))))


@dataclasses.dataclass
class WaveTrain:
    """One train of travelling waves, seen as the swash of the waterline.

    The waterline moves seaward by ``amplitude * sin(k_s xi - 2 pi t / period
    + phase)``, with ``xi`` the abscissa along the shore and ``k_s = (2 pi /
    wavelength) sin(direction)`` the wave number along the shore: waves that
    arrive obliquely run along the beach.
    """

    amplitude: float = 1.0  # horizontal run-up of the waterline [m]
    wavelength: float = 40.0  # wavelength offshore [m]
    period: float = 8.0  # wave period [s]
    direction: float = 0.5  # propagation angle from the shore normal [rad]

    def validate(self, owner: str = "WaveTrain"):
        for name in ("amplitude", "wavelength", "period", "direction"):
            require(
                _finite(getattr(self, name)), owner, name, getattr(self, name), "finite"
            )
        require(self.amplitude >= 0, owner, "amplitude", self.amplitude, "non-negative")
        require(self.wavelength > 0, owner, "wavelength", self.wavelength, "positive")
        require(self.period > 0, owner, "period", self.period, "positive")


def _default_waves():
    return [
        WaveTrain(amplitude=1.2, wavelength=45.0, period=9.0, direction=0.45),
        WaveTrain(amplitude=0.5, wavelength=18.0, period=5.0, direction=-0.8),
    ]


@dataclasses.dataclass
class CoastlineConfig:
    """A shoreline with waves and tide; the sea is on its left.

    The mean shoreline passes through ``center_W`` along ``direction`` (the
    tangent ``t = [cos, sin]`` in W); the sea lies along the normal ``n =
    [-sin, cos]`` (left of ``t``). The waterline is ``p(xi) = center_W + xi t
    + d(xi, t) n`` for ``xi`` in ``[-length/2, length/2]``, with ``d`` the sum
    of a static fractal shape, the wave trains and the tide.
    """

    seed: int = 0  # seeds the shape's amplitudes and phases, and the waves'
    center_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0]
    )  # a point of the mean shoreline in W [m]
    direction: float = 0.0  # mean shoreline direction, from W's x axis [rad]
    length: float = 600.0  # extent of the modelled shoreline [m]
    num_waterline_points: int = 601  # samples of the waterline (M - 2)
    sea_extent: float = 1000.0  # distance of the far sea-side corners [m]
    shape_amplitude: float = 8.0  # amplitude of the longest shape component [m]
    shape_longest_wavelength: float = 300.0  # [m]
    shape_shortest_wavelength: float = 6.0  # [m]
    shape_components: int = 24  # log-spaced wavelengths between the two
    shape_spectral_exponent: float = 1.0  # amplitude ~ wavelength^exponent
    waves: list[WaveTrain] = dataclasses.field(default_factory=_default_waves)
    tide_amplitude: float = 4.0  # horizontal tidal excursion of the waterline [m]
    tide_period: float = 44714.0  # [s] (the semi-diurnal M2 tide)
    tide_phase: float = 0.0  # [rad]

    def __post_init__(self):
        self.validate()

    def validate(self):
        owner = "CoastlineConfig"
        require(
            len(self.center_W) == 2 and _finite(self.center_W),
            owner,
            "center_W",
            self.center_W,
            "two finite numbers",
        )
        for name in (
            "direction",
            "length",
            "sea_extent",
            "shape_amplitude",
            "shape_longest_wavelength",
            "shape_shortest_wavelength",
            "shape_spectral_exponent",
            "tide_amplitude",
            "tide_period",
            "tide_phase",
        ):
            require(
                _finite(getattr(self, name)), owner, name, getattr(self, name), "finite"
            )
        for name in (
            "length",
            "sea_extent",
            "shape_shortest_wavelength",
            "tide_period",
        ):
            require(
                getattr(self, name) > 0, owner, name, getattr(self, name), "positive"
            )
        for name in ("shape_amplitude", "tide_amplitude"):
            require(
                getattr(self, name) >= 0,
                owner,
                name,
                getattr(self, name),
                "non-negative",
            )
        require(
            self.shape_longest_wavelength >= self.shape_shortest_wavelength,
            owner,
            "shape_longest_wavelength",
            self.shape_longest_wavelength,
            "at least shape_shortest_wavelength",
        )
        require(
            int(self.shape_components) == self.shape_components
            and self.shape_components >= 1,
            owner,
            "shape_components",
            self.shape_components,
            "a positive integer",
        )
        require(
            int(self.num_waterline_points) == self.num_waterline_points
            and self.num_waterline_points >= 2,
            owner,
            "num_waterline_points",
            self.num_waterline_points,
            "an integer >= 2",
        )
        spacing = self.length / (self.num_waterline_points - 1)
        require(
            spacing <= self.shape_shortest_wavelength / 4,
            owner,
            "num_waterline_points",
            self.num_waterline_points,
            f"enough to sample shape_shortest_wavelength "
            f"{self.shape_shortest_wavelength} m at 4 points or more "
            f"(spacing {spacing:.3g} m)",
        )
        for i, wave in enumerate(self.waves):
            wave.validate(f"{owner}.waves[{i}]")
        require(
            self.sea_extent > 2 * _max_waterline_offset(self),
            owner,
            "sea_extent",
            self.sea_extent,
            "more than twice the waterline's largest excursion "
            f"({_max_waterline_offset(self):.3g} m)",
        )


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
                len(value) == 2 and _finite(value),
                owner,
                name,
                value,
                "two finite numbers",
            )
        for name in (
            "radius",
            "orientation",
            "rotation_rate",
            "deformation_rate",
            "growth_rate",
            "breathing_amplitude",
            "breathing_period",
        ):
            require(
                _finite(getattr(self, name)), owner, name, getattr(self, name), "finite"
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
            _finite(amplitudes) and np.sum(np.abs(amplitudes)) < 0.9,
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


def num_contour_points(config: CoastlineConfig | DeformableTargetConfig) -> int:
    """``M``, the fixed number of contour points of a scenario."""
    if isinstance(config, CoastlineConfig):
        return config.num_waterline_points + 2
    if isinstance(config, DeformableTargetConfig):
        return config.num_points
    raise TypeError(f"not a contour scenario: {type(config).__name__}")


def _coastline_shape_terms(config: CoastlineConfig):
    """Seeded ``(wave numbers, amplitudes, phases)`` of the static shape."""
    rng = np.random.default_rng([config.seed, 0])
    wavelengths = np.geomspace(
        config.shape_longest_wavelength,
        config.shape_shortest_wavelength,
        config.shape_components,
    )
    relative = (wavelengths / config.shape_longest_wavelength) ** (
        config.shape_spectral_exponent
    )
    amplitudes = (
        config.shape_amplitude
        * relative
        * rng.uniform(0.5, 1.5, config.shape_components)
    )
    phases = rng.uniform(0.0, 2.0 * np.pi, config.shape_components)
    return 2.0 * np.pi / wavelengths, amplitudes, phases


def _max_waterline_offset(config: CoastlineConfig) -> float:
    """A bound on ``|d(xi, t)|``, the waterline's distance from the mean [m]."""
    _, amplitudes, _ = _coastline_shape_terms(config)
    return float(
        np.sum(amplitudes)
        + sum(w.amplitude for w in config.waves)
        + config.tide_amplitude
    )


def _coastline(config: CoastlineConfig, t: float):
    k, amplitude, phase = _coastline_shape_terms(config)
    xi = np.linspace(-config.length / 2, config.length / 2, config.num_waterline_points)
    offset = np.sin(np.outer(xi, k) + phase) @ amplitude
    rate = np.zeros_like(xi)
    wave_phases = np.random.default_rng([config.seed, 1]).uniform(
        0.0, 2.0 * np.pi, len(config.waves)
    )
    for wave, wave_phase in zip(config.waves, wave_phases, strict=True):
        k_shore = 2.0 * np.pi / wave.wavelength * math.sin(wave.direction)
        omega = 2.0 * np.pi / wave.period
        argument = k_shore * xi - omega * t + wave_phase
        offset += wave.amplitude * np.sin(argument)
        rate += -omega * wave.amplitude * np.cos(argument)
    # A rising tide (positive sine) moves the waterline landward.
    omega_tide = 2.0 * np.pi / config.tide_period
    offset -= config.tide_amplitude * math.sin(omega_tide * t + config.tide_phase)
    rate -= (
        config.tide_amplitude
        * omega_tide
        * math.cos(omega_tide * t + config.tide_phase)
    )
    tangent = np.array([math.cos(config.direction), math.sin(config.direction)])
    normal = np.array([-tangent[1], tangent[0]])
    center = np.asarray(config.center_W, dtype=float)
    waterline = center + np.outer(xi, tangent) + np.outer(offset, normal)
    sea_corners = np.array(
        [
            center + xi[-1] * tangent + config.sea_extent * normal,
            center + xi[0] * tangent + config.sea_extent * normal,
        ]
    )
    points = np.concatenate([waterline, sea_corners])
    velocity = np.concatenate([np.outer(rate, normal), np.zeros((2, 2))])
    return points, velocity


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


def _deformable_target(config: DeformableTargetConfig, t: float):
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


def contour_at(config: CoastlineConfig | DeformableTargetConfig, t: float):
    """The scenario's contour at time ``t`` and its velocity.

    Args:
        config: a :class:`CoastlineConfig` or :class:`DeformableTargetConfig`.
        t: time [s].

    Returns:
        ``(p_WP, v_WP)``: ``(M, 3)`` points on the ground ``z = 0`` in W [m]
        and their velocities in W [m/s]. The polygon's vertices turn
        counter-clockwise seen from above (from W's +x towards +y).
    """
    if not math.isfinite(t):
        raise ValueError(f"t must be finite, got {t!r}")
    if isinstance(config, CoastlineConfig):
        points, velocity = _coastline(config, t)
    elif isinstance(config, DeformableTargetConfig):
        points, velocity = _deformable_target(config, t)
    else:
        raise TypeError(f"not a contour scenario: {type(config).__name__}")
    zeros = np.zeros((points.shape[0], 1))
    return np.hstack([points, zeros]), np.hstack([velocity, zeros])
