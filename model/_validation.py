"""Input checks shared by the model's functions.

Numeric checks (finiteness, signs, magnitudes) apply to float data only:
symbolic and autodiff arrays are checked for shape, and their values are
the caller's. An object array of plain numbers is numeric data and is
checked as such; complex numbers, strings and booleans are refused.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

__all__ = [
    "MAX_NORMALIZED_COORDINATE",
    "DEPTH_RANGE",
    "all_finite",
    "as_points",
    "check_depth",
    "check_fast_depth",
    "check_motion_map",
    "check_rate",
    "is_numeric",
    "is_real",
    "require",
    "require_finite_fields",
    "require_number_fields",
]

# The largest |coordinate| of an image point [normalized]: a ray 1e6 times
# further sideways than forward (within 6e-5 degrees of 90), beyond any
# camera's view. The bound keeps every polynomial of the model (degree 4 in
# the image moments) far from overflow.
MAX_NORMALIZED_COORDINATE = 1e6

# The depths the model accepts [m]: 1 um to 1000 km. Outside, 1/Z and its
# products with the coordinates leave the range of useful floats.
DEPTH_RANGE = (1e-6, 1e6)

# Array kinds of real numbers: float, signed and unsigned integers.
_REAL_KINDS = "fiu"


def all_finite(value) -> bool:
    """True if every entry of ``value`` is a finite number."""
    return bool(np.all(np.isfinite(np.asarray(value, dtype=float))))


def is_numeric(a) -> bool:
    """True for arrays of plain numbers (not ``AutoDiffXd`` or symbolic)."""
    return np.asarray(a).dtype != object


def is_real(value) -> bool:
    """True for a finite real number (not a boolean): a configuration scalar."""
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


def check_rate(value, name: str = "frame_rate") -> float:
    """``value`` as a float; ``ValueError`` naming ``name`` unless it is a
    positive, finite real number (a rate [Hz])."""
    if not (is_real(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite [Hz], got {value!r}")
    return float(value)


def _as_real_array(a, name: str):
    """``a`` as an array: float for numbers, object for symbolic or
    autodiff values; ``TypeError`` naming ``name`` for anything else."""
    a = np.asarray(a)
    if a.dtype == object:
        if all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in a.flat):
            return a.astype(float)
        for v in a.flat:
            if isinstance(v, bool | complex | str | bytes) or v is None:
                raise TypeError(
                    f"{name} must hold real numbers, got {type(v).__name__} {v!r}"
                )
        return a
    if a.dtype.kind not in _REAL_KINDS:
        raise TypeError(f"{name} must hold real numbers, got dtype {a.dtype}")
    return a.astype(float, copy=False)


def as_points(s, name: str = "s", min_count: int = 1):
    """Returns ``s`` as an ``(N, 2)`` array, or raises.

    Raises:
        TypeError: for complex, string or boolean values.
        ValueError: for another shape, fewer than ``min_count`` points, a
            non-finite coordinate or one beyond
            :data:`MAX_NORMALIZED_COORDINATE`.
    """
    s = _as_real_array(s, name)
    if s.ndim != 2 or s.shape[1] != 2:
        raise ValueError(
            f"{name} must be an (N, 2) array of image points, got shape {s.shape}"
        )
    if s.shape[0] < min_count:
        raise ValueError(
            f"{name} must have at least {min_count} points, got {s.shape[0]}"
        )
    if is_numeric(s):
        if not np.isfinite(s).all():
            bad = np.argwhere(~np.isfinite(s))[0]
            raise ValueError(
                f"{name} has a non-finite coordinate at {tuple(int(i) for i in bad)}: "
                f"{float(s[tuple(bad)])!r}"
            )
        if s.size and np.abs(s).max() > MAX_NORMALIZED_COORDINATE:
            bad = np.unravel_index(np.argmax(np.abs(s)), s.shape)
            raise ValueError(
                f"{name} has a coordinate beyond MAX_NORMALIZED_COORDINATE = "
                f"{MAX_NORMALIZED_COORDINATE:g} at {tuple(int(i) for i in bad)}: "
                f"{float(s[bad])!r}"
            )
    return s


def check_depth(Z, name: str = "Z"):
    """Raises unless a numeric depth is finite and within :data:`DEPTH_RANGE`.

    Raises:
        TypeError: for complex, string or boolean values.
        ValueError: for a depth that is not finite, not positive or outside
            :data:`DEPTH_RANGE`.
    """
    Z_array = _as_real_array(Z, name)
    if is_numeric(Z_array):
        low, high = DEPTH_RANGE
        if (
            not np.all(np.isfinite(Z_array))
            or np.any(Z_array < low)
            or np.any(Z_array > high)
        ):
            raise ValueError(
                f"{name} (depth along the optical axis) must be finite and "
                f"positive, in [{low:g}, {high:g}] m, got {Z!r}"
            )
    return Z


def check_fast_depth(Z, name: str = "Z"):
    """:func:`check_depth` for the float-only functions, cheap for a float
    in range (they run in the NMPC's inner loop)."""
    if not (isinstance(Z, float) and DEPTH_RANGE[0] <= Z <= DEPTH_RANGE[1]):
        check_depth(Z, name)


def check_motion_map(motion_map, N):
    """A ``(2N, 2N)`` vertex motion map as a float array (None stays None),
    or ``ValueError``."""
    if motion_map is None:
        return None
    K = np.asarray(motion_map, dtype=float)
    if K.shape != (2 * N, 2 * N) or not np.all(np.isfinite(K)):
        raise ValueError(
            f"motion_map must be a finite ({2 * N}, {2 * N}) array for {N} "
            f"vertices, got shape {K.shape}"
        )
    return K


def require(condition, owner: str, field: str, value, what: str):
    """Raises ``ValueError("{owner}.{field} must be {what}, got {value!r}")``
    unless ``condition`` holds: the one-line error of every configuration
    check."""
    if not condition:
        raise ValueError(f"{owner}.{field} must be {what}, got {value!r}")


def require_finite_fields(config, owner: str, names):
    """:func:`require` that each field ``names`` of ``config`` is finite."""
    for name in names:
        value = getattr(config, name)
        require(all_finite(value), owner, name, value, "finite")


def require_number_fields(config, owner: str, infinite_allowed=()):
    """:func:`require` that every field of the dataclass ``config`` is an
    ``int`` or ``float``, not NaN, and finite unless it is named in
    ``infinite_allowed``."""
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        number = isinstance(value, int | float) and not math.isnan(value)
        if field.name in infinite_allowed:
            require(number, owner, field.name, value, "a number")
        else:
            require(number and math.isfinite(value), owner, field.name, value, "finite")
