"""Input checks shared by the model's functions.

Numeric checks (finiteness, signs) apply to float data only: symbolic and
autodiff arrays are checked for shape, and their values are the caller's.
"""

from __future__ import annotations

import numpy as np

__all__ = ["as_points", "check_depth", "is_numeric", "require"]


def is_numeric(a) -> bool:
    """True for arrays of plain numbers (not ``AutoDiffXd`` or symbolic)."""
    return np.asarray(a).dtype != object


def as_points(s, name: str = "s", min_count: int = 1):
    """Returns ``s`` as an ``(N, 2)`` array, or raises ``ValueError``."""
    s = np.asarray(s)
    if s.ndim != 2 or s.shape[1] != 2:
        raise ValueError(
            f"{name} must be an (N, 2) array of image points, got shape {s.shape}"
        )
    if s.shape[0] < min_count:
        raise ValueError(
            f"{name} must have at least {min_count} points, got {s.shape[0]}"
        )
    if is_numeric(s):
        s = s.astype(float, copy=False)
        if not np.all(np.isfinite(s)):
            bad = np.argwhere(~np.isfinite(s))[0]
            raise ValueError(
                f"{name} has a non-finite coordinate at {tuple(bad)}: {s[tuple(bad)]!r}"
            )
    return s


def check_depth(Z, name: str = "Z"):
    """Raises ``ValueError`` unless a numeric depth is finite and positive."""
    if is_numeric(Z):
        Z_array = np.asarray(Z, dtype=float)
        if not np.all(np.isfinite(Z_array)) or np.any(Z_array <= 0):
            raise ValueError(
                f"{name} (depth along the optical axis) must be finite and "
                f"positive, got {Z!r}"
            )
    return Z


def require(condition, owner: str, field: str, value, what: str):
    """Raises ``ValueError("{owner}.{field} must be {what}, got {value!r}")``
    unless ``condition`` holds: the one-line error of every configuration
    check."""
    if not condition:
        raise ValueError(f"{owner}.{field} must be {what}, got {value!r}")
