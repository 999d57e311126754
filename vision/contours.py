"""Evolving contours on the ground plane: a coastline and deformable targets.

The paper tracks a coastline with waves and five deformable targets. Each
scenario here is a typed configuration with a ``seed``, and the contour at
time ``t`` is a pure function of ``(config, t)``:
:func:`contour_at` returns ``M`` points on the ground plane ``z = 0`` of the
world W (a closed polygon, ``M`` fixed per scenario) and their velocity.

- :class:`CoastlineConfig`: a shoreline of realistic shape over hundreds of
  metres (a seeded, fractal sum of sinusoids along a mean direction, or a
  polyline read from a CSV file), with travelling waves and a slow tide
  moving the waterline along its local normals. The waterline is an open
  curve; the tracked region is the sea, so the polygon is the waterline
  closed by two far-off corners on the sea side, big enough that the camera
  always sees it filled. :func:`waterline_at` gives the waterline itself,
  in the order of travel, with its tangents and sea-side normals. The
  shoreline file's reading and spline are ``vision/shoreline.py``'s.
- :class:`DeformableTargetConfig`: a closed, star-shaped blob whose outline
  deforms (time-varying shape harmonics), rotates, translates and grows or
  shrinks. :data:`DEFORMABLE_TARGET_PRESETS` names five of them. They live
  in ``vision/deformable_targets.py`` and are re-exported here.

The velocity of a contour point is that of the point at a fixed curve
parameter (the shoreline abscissa, or the blob's polar angle), the
derivative of :func:`contour_at` in time.
"""

import dataclasses
import functools
import math

import numpy as np

from model._validation import all_finite, require, require_finite_fields
from vision.deformable_targets import (
    DEFORMABLE_TARGET_PRESETS,
    DeformableTargetConfig,
    deformable_target_at,
    deformable_target_preset,
)
from vision.shoreline import MAX_FILE_SPACING, shoreline_curve

__all__ = [
    "WaveTrain",
    "CoastlineConfig",
    "Waterline",
    "waterline_at",
    "shoreline_extent",
    "DeformableTargetConfig",
    "DEFORMABLE_TARGET_PRESETS",
    "deformable_target_preset",
    "num_contour_points",
    "contour_at",
]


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
        require_finite_fields(
            self,
            owner,
            ("amplitude", "wavelength", "period", "direction"),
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
    """A shoreline with waves and tide.

    Generated (``shoreline_file`` empty): the mean shoreline passes through
    ``center_W`` along ``direction`` (the tangent ``t = [cos, sin]`` in W);
    the sea lies along the normal ``n = [-sin, cos]`` (left of ``t``). The
    waterline is ``p(xi) = center_W + xi t + d(xi, t) n`` for ``xi`` in
    ``[-length/2, length/2]``, with ``d`` the sum of a static fractal shape,
    the wave trains and the tide.

    From a file: ``shoreline_file`` is a CSV with the header ``x_m,y_m`` and
    one point per row in W [m], in the direction of travel, with the land on
    the left of it (so the sea on its right). Sparse points are fine (one
    every 10-20 m): the source passes a cubic spline through them and
    resamples it at ``num_waterline_points`` points equally spaced in arc
    length, the shore running on straight for 100 m past each end (a camera
    over the first point sees a shore, not its end). The waves and the tide
    move each point along the curve's local sea-side normal, ``xi`` being
    the arc length from the first point; ``center_W``, ``direction``,
    ``length`` and the ``shape_*`` fields are not used.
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
    shoreline_file: str = ""  # CSV of the shoreline, land on the left [m]

    def __post_init__(self):
        self.validate()

    @property
    def sea_on_left(self) -> bool:
        """Whether the sea is on the left of the direction of travel (the
        generated coast) or on its right (a shoreline file)."""
        return not self.shoreline_file

    def validate(self):
        owner = "CoastlineConfig"
        require(
            isinstance(self.shoreline_file, str),
            owner,
            "shoreline_file",
            self.shoreline_file,
            "a file name (a string)",
        )
        require(
            len(self.center_W) == 2 and all_finite(self.center_W),
            owner,
            "center_W",
            self.center_W,
            "two finite numbers",
        )
        require_finite_fields(
            self,
            owner,
            (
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
            ),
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
        for name, minimum, what in (
            ("shape_components", 1, "a positive integer"),
            ("num_waterline_points", 2, "an integer >= 2"),
        ):
            value = getattr(self, name)
            require(int(value) == value and value >= minimum, owner, name, value, what)
        if self.shoreline_file:
            spacing = shoreline_curve(
                self.shoreline_file, self.num_waterline_points
            ).spacing
            require(
                spacing <= MAX_FILE_SPACING,
                owner,
                "num_waterline_points",
                self.num_waterline_points,
                f"enough to resample {self.shoreline_file!r} every "
                f"{MAX_FILE_SPACING} m or less (spacing {spacing:.3g} m)",
            )
        else:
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
    """A bound on ``|d(xi, t)|``, the waterline's distance from its rest
    position [m]."""
    shape = 0.0
    if not config.shoreline_file:
        shape = float(np.sum(_coastline_shape_terms(config)[1]))
    return float(shape + sum(w.amplitude for w in config.waves) + config.tide_amplitude)


@dataclasses.dataclass(frozen=True)
class Waterline:
    """A coastline's waterline at one time, in the direction of travel.

    Attributes:
        points: ``(K, 2)`` points in W [m], ``K = num_waterline_points``.
        velocity: ``(K, 2)`` their velocities in W [m/s].
        rest: ``(K, 2)`` the waterline without waves and tide [m].
        tangents: ``(K, 2)`` unit tangents of the waterline at rest, along
            the direction of travel.
        sea_normals: ``(K, 2)`` unit normals of the waterline at rest,
            towards the sea. (The waves and the tide move a shoreline
            file's points along these; the generated coast's, along the
            normal of its mean direction.)
        abscissa: ``(K,)`` the along-shore coordinate ``xi`` [m].
    """

    points: np.ndarray
    velocity: np.ndarray
    rest: np.ndarray
    tangents: np.ndarray
    sea_normals: np.ndarray
    abscissa: np.ndarray


@functools.lru_cache(maxsize=64)
def _wave_phases(seed: int, count: int):
    """The waves' phases of a coast's seed, ``(count,)`` [rad], read-only."""
    phases = np.random.default_rng([seed, 1]).uniform(0.0, 2.0 * np.pi, count)
    phases.flags.writeable = False
    return phases


def _waterline_offsets(config: CoastlineConfig, xi: np.ndarray, t: float):
    """``(d, dd/dt)``: the waves and the tide, seaward, at abscissae ``xi``."""
    offset = np.zeros_like(xi)
    rate = np.zeros_like(xi)
    wave_phases = _wave_phases(config.seed, len(config.waves))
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
    return offset, rate


# The generated coasts' rest geometry, by the fields it depends on (a few
# scenarios at a time; the arrays are read-only, as they are shared).
_REST_GEOMETRY: dict[tuple, tuple] = {}
_REST_GEOMETRY_SIZE = 8


def _generated_rest_geometry(config: CoastlineConfig):
    """``(rest, tangents, sea_normals, xi, moves)`` of a generated coast:
    what does not change with time, computed once per shape."""
    key = (
        config.seed,
        config.direction,
        config.length,
        config.num_waterline_points,
        tuple(float(c) for c in config.center_W),
        config.shape_amplitude,
        config.shape_longest_wavelength,
        config.shape_shortest_wavelength,
        config.shape_components,
        config.shape_spectral_exponent,
    )
    cached = _REST_GEOMETRY.get(key)
    if cached is not None:
        return cached
    k, amplitude, phase = _coastline_shape_terms(config)
    xi = np.linspace(-config.length / 2, config.length / 2, config.num_waterline_points)
    tangent = np.array([math.cos(config.direction), math.sin(config.direction)])
    normal = np.array([-tangent[1], tangent[0]])
    shape = np.sin(np.outer(xi, k) + phase) @ amplitude
    center = np.asarray(config.center_W, dtype=float)
    rest = center + np.outer(xi, tangent) + np.outer(shape, normal)
    moves = np.tile(normal, (xi.size, 1))
    tangents = np.gradient(rest, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    sea_normals = np.stack([-tangents[:, 1], tangents[:, 0]], axis=1)
    geometry = (rest, tangents, sea_normals, xi, moves)
    for array in geometry:
        array.flags.writeable = False
    if len(_REST_GEOMETRY) >= _REST_GEOMETRY_SIZE:
        _REST_GEOMETRY.pop(next(iter(_REST_GEOMETRY)))
    _REST_GEOMETRY[key] = geometry
    return geometry


def waterline_at(config: CoastlineConfig, t: float) -> Waterline:
    """The coastline's waterline at time ``t`` (:class:`Waterline`)."""
    if not math.isfinite(t):
        raise ValueError(f"t must be finite, got {t!r}")
    if config.shoreline_file:
        curve = shoreline_curve(config.shoreline_file, config.num_waterline_points)
        rest, tangents = curve.points, curve.tangents
        # Land on the left of travel: the sea is on the right.
        sea_normals = np.stack([tangents[:, 1], -tangents[:, 0]], axis=1)
        xi = curve.abscissa
        moves = sea_normals
    else:
        rest, tangents, sea_normals, xi, moves = _generated_rest_geometry(config)
    offset, rate = _waterline_offsets(config, xi, t)
    return Waterline(
        points=rest + offset[:, None] * moves,
        velocity=rate[:, None] * moves,
        rest=rest,
        tangents=tangents,
        sea_normals=sea_normals,
        abscissa=xi,
    )


def shoreline_extent(config: CoastlineConfig):
    """``(center_W, direction, length)``: the shoreline's mean frame, the
    chord of a file's polyline or the generated coast's own fields."""
    if not config.shoreline_file:
        return (
            np.asarray(config.center_W, dtype=float),
            float(config.direction),
            float(config.length),
        )
    curve = shoreline_curve(config.shoreline_file, config.num_waterline_points)
    chord = curve.points[-1] - curve.points[0]
    return (
        np.mean(curve.points, axis=0),
        math.atan2(chord[1], chord[0]),
        float(curve.abscissa[-1] - curve.abscissa[0]),
    )


def _coastline(config: CoastlineConfig, t: float):
    waterline = waterline_at(config, t)
    points, velocity = waterline.points, waterline.velocity
    rest = waterline.rest
    if not config.sea_on_left:
        # Walk a waterline with the sea on its right backwards, so the sea
        # is on the left of the polygon's boundary (counter-clockwise).
        points, velocity, rest = points[::-1], velocity[::-1], rest[::-1]
    # The sea-side corners, fixed, off both ends along the chord's normal.
    chord = rest[-1] - rest[0]
    seaward = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
    sea_corners = np.array(
        [
            rest[-1] + config.sea_extent * seaward,
            rest[0] + config.sea_extent * seaward,
        ]
    )
    points = np.concatenate([points, sea_corners])
    velocity = np.concatenate([velocity, np.zeros((2, 2))])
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
        points, velocity = deformable_target_at(config, t)
    else:
        raise TypeError(f"not a contour scenario: {type(config).__name__}")
    zeros = np.zeros((points.shape[0], 1))
    return np.hstack([points, zeros]), np.hstack([velocity, zeros])
