"""A shoreline file: a CSV polyline read, smoothed by a cubic spline and
resampled equally in arc length, the shore running on straight past its
ends (see :class:`vision.contours.CoastlineConfig`, ``shoreline_file``).
"""

import dataclasses
import functools
import pathlib

import numpy as np
from scipy import interpolate

from model._validation import all_finite

__all__ = [
    "MAX_FILE_SPACING",
    "ShorelineCurve",
    "read_shoreline_file",
    "shoreline_curve",
]

MAX_FILE_SPACING = 1.5  # [m] between resampled points of a shoreline file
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
        if len(values) != 2 or not all_finite(values):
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
class ShorelineCurve:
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
def _shoreline_curve_cached(path: str, mtime_ns: int, count: int) -> ShorelineCurve:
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
    return ShorelineCurve(points, tangents, abscissa)


def shoreline_curve(path: str, count: int) -> ShorelineCurve:
    """The shoreline file ``path`` smoothed and resampled at ``count``
    points (read again when the file changes).

    Raises:
        ValueError: naming the file, as :func:`read_shoreline_file`, or if
            the smoothed shoreline crosses itself.
    """
    resolved = pathlib.Path(path)
    mtime = resolved.stat().st_mtime_ns if resolved.is_file() else 0
    return _shoreline_curve_cached(str(resolved), mtime, int(count))
