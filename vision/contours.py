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
  in the order of travel, with its tangents and sea-side normals.
- :class:`DeformableTargetConfig`: a closed, star-shaped blob whose outline
  deforms (time-varying shape harmonics), rotates, translates and grows or
  shrinks. :data:`DEFORMABLE_TARGET_PRESETS` names five of them.

The velocity of a contour point is that of the point at a fixed curve
parameter (the shoreline abscissa, or the blob's polar angle), the
derivative of :func:`contour_at` in time.
"""

import dataclasses
import functools
import math
import pathlib

import numpy as np
from scipy import interpolate

from model._validation import require

__all__ = [
    "WaveTrain",
    "CoastlineConfig",
    "Waterline",
    "read_shoreline_file",
    "waterline_at",
    "shoreline_extent",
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
        if self.shoreline_file:
            spacing = _shoreline_curve(
                self.shoreline_file, self.num_waterline_points
            ).spacing
            require(
                spacing <= _MAX_FILE_SPACING,
                owner,
                "num_waterline_points",
                self.num_waterline_points,
                f"enough to resample {self.shoreline_file!r} every "
                f"{_MAX_FILE_SPACING} m or less (spacing {spacing:.3g} m)",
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


_MAX_FILE_SPACING = 1.5  # [m] between resampled points of a shoreline file
_FILE_END_EXTENSION = 100.0  # straight shore past a file's ends [m]


def read_shoreline_file(path: str | pathlib.Path) -> np.ndarray:
    """The ``(K, 2)`` points of a shoreline CSV (header ``x_m,y_m``) [m].

    Raises:
        ValueError: naming the file, for a missing file, a wrong header, a
            row that is not two finite numbers, fewer than 4 points, or two
            consecutive points closer than 1 mm.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        what = "is not a file" if path.exists() else "does not exist"
        raise ValueError(f"coastline.shoreline_file {str(path)!r} {what}")
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"coastline.shoreline_file {str(path)!r}: {error}") from None
    rows = [line.strip() for line in lines if line.strip()]
    header = [name.strip() for name in rows[0].split(",")] if rows else []
    if header != ["x_m", "y_m"]:
        raise ValueError(
            f"coastline.shoreline_file {str(path)!r}: the header must be "
            f"'x_m,y_m', got {rows[0] if rows else ''!r}"
        )
    points = []
    for number, row in enumerate(rows[1:], start=2):
        try:
            values = [float(value) for value in row.split(",")]
        except ValueError:
            values = []
        if len(values) != 2 or not _finite(values):
            raise ValueError(
                f"coastline.shoreline_file {str(path)!r}, row {number}: "
                f"expected two finite numbers x_m,y_m, got {row!r}"
            )
        points.append(values)
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if points.shape[0] < 4:
        raise ValueError(
            f"coastline.shoreline_file {str(path)!r}: at least 4 points are "
            f"needed, got {points.shape[0]}"
        )
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if np.any(steps < 1e-3):
        row = int(np.argmax(steps < 1e-3)) + 3
        raise ValueError(
            f"coastline.shoreline_file {str(path)!r}, row {row}: the point "
            "repeats the one before it"
        )
    return points


@dataclasses.dataclass(frozen=True)
class _ShorelineCurve:
    """A shoreline file, smoothed and resampled (at rest)."""

    points: np.ndarray  # (K, 2), equally spaced along the curve [m]
    tangents: np.ndarray  # (K, 2) unit, along the direction of travel
    abscissa: np.ndarray  # (K,) arc length from the file's first point [m]

    @property
    def spacing(self) -> float:
        return float(self.abscissa[1] - self.abscissa[0])

    @property
    def length(self) -> float:
        """The file's polyline's length, smoothed [m]."""
        return float(self.abscissa[-1] - self.abscissa[0] - 2 * _FILE_END_EXTENSION)


def _first_self_crossing(points: np.ndarray) -> tuple[int, int] | None:
    """Indices ``(i, j)`` of two non-adjacent segments of the open polyline
    that cross, or None; vectorised over the segment pairs."""

    def side(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (
            q[..., 1] - p[..., 1]
        ) * (r[..., 0] - p[..., 0])

    a, b = points[:-1], points[1:]
    for i in range(a.shape[0] - 2):
        c, d = a[i + 2 :], b[i + 2 :]
        s1 = side(a[i], b[i], c) * side(a[i], b[i], d)
        s2 = side(c, d, a[i]) * side(c, d, b[i])
        hits = np.flatnonzero((s1 < 0) & (s2 < 0))
        if hits.size:
            return i, i + 2 + int(hits[0])
    return None


@functools.lru_cache(maxsize=16)
def _shoreline_curve_cached(path: str, mtime_ns: int, count: int) -> _ShorelineCurve:
    del mtime_ns  # part of the key only: a changed file is read again
    raw = read_shoreline_file(path)
    chord = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(raw, axis=0), axis=1))]
    )
    spline, _ = interpolate.splprep(raw.T, u=chord, k=3, s=0)
    # Arc length of the spline on a fine grid, then equal-arc resampling.
    fine = np.linspace(chord[0], chord[-1], 20 * max(count, raw.shape[0]))
    fine_points = np.stack(interpolate.splev(fine, spline), axis=1)
    arc = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(fine_points, axis=0), axis=1))]
    )
    length = float(arc[-1])
    # Beyond its ends the shore runs on straight along its end tangents, so
    # that a camera over the first point sees a shore, not the file's end.
    extension = _FILE_END_EXTENSION
    abscissa = np.linspace(-extension, length + extension, count)
    inside = np.clip(abscissa, 0.0, length)
    u = np.interp(inside, arc, fine)
    points = np.stack(interpolate.splev(u, spline), axis=1)
    derivative = np.stack(interpolate.splev(u, spline, der=1), axis=1)
    tangents = derivative / np.linalg.norm(derivative, axis=1, keepdims=True)
    beyond = (abscissa - inside)[:, None]
    points += beyond * tangents
    crossing = _first_self_crossing(points)
    if crossing is not None:
        raise ValueError(
            f"coastline.shoreline_file {path!r}: the smoothed shoreline crosses "
            f"itself near {np.round(points[crossing[0]], 1).tolist()} m"
        )
    return _ShorelineCurve(points, tangents, abscissa)


def _shoreline_curve(path: str, count: int) -> _ShorelineCurve:
    resolved = pathlib.Path(path)
    mtime = resolved.stat().st_mtime_ns if resolved.is_file() else 0
    return _shoreline_curve_cached(str(resolved), mtime, int(count))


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


def _waterline_offsets(config: CoastlineConfig, xi: np.ndarray, t: float):
    """``(d, dd/dt)``: the waves and the tide, seaward, at abscissae ``xi``."""
    offset = np.zeros_like(xi)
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
    return offset, rate


def waterline_at(config: CoastlineConfig, t: float) -> Waterline:
    """The coastline's waterline at time ``t`` (:class:`Waterline`)."""
    if not math.isfinite(t):
        raise ValueError(f"t must be finite, got {t!r}")
    if config.shoreline_file:
        curve = _shoreline_curve(config.shoreline_file, config.num_waterline_points)
        rest, tangents = curve.points, curve.tangents
        # Land on the left of travel: the sea is on the right.
        sea_normals = np.stack([tangents[:, 1], -tangents[:, 0]], axis=1)
        xi = curve.abscissa
        moves = sea_normals
    else:
        k, amplitude, phase = _coastline_shape_terms(config)
        xi = np.linspace(
            -config.length / 2, config.length / 2, config.num_waterline_points
        )
        tangent = np.array([math.cos(config.direction), math.sin(config.direction)])
        normal = np.array([-tangent[1], tangent[0]])
        shape = np.sin(np.outer(xi, k) + phase) @ amplitude
        center = np.asarray(config.center_W, dtype=float)
        rest = center + np.outer(xi, tangent) + np.outer(shape, normal)
        moves = np.tile(normal, (xi.size, 1))
        tangents = np.gradient(rest, axis=0)
        tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
        sea_normals = np.stack([-tangents[:, 1], tangents[:, 0]], axis=1)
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
    curve = _shoreline_curve(config.shoreline_file, config.num_waterline_points)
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
