"""A small interval type with outward rounding, vectorised over boxes.

An :class:`Interval` holds numpy arrays ``lo`` and ``hi`` of one shape: one
interval per element, so that many sub-boxes are bounded in one pass. Each
operation returns an interval that contains every value the exact real
operation takes on its operands:

- ``+ - * /`` are correctly rounded in IEEE 754 arithmetic (error at most
  half an ulp), so moving each bound one ulp outwards (``np.nextafter``)
  keeps the true result inside;
- ``exp`` and ``log`` come from the platform's libm, whose error is below
  one ulp for glibc; bounds are moved :data:`TRANSCENDENTAL_ULPS` ulps
  outwards, a margin over that;
- a division by an interval that contains zero gives ``[-inf, inf]``, and
  ``log`` of an interval that reaches zero gives ``-inf`` below.

This is what the certified upper bounds of :mod:`analysis.lipschitz` are
built on: evaluate a Jacobian entry's expression on the interval box, and
its true range over the box lies inside the result.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Interval", "TRANSCENDENTAL_ULPS"]

# Outward margin of exp and log, in ulps (glibc documents < 1 ulp).
TRANSCENDENTAL_ULPS = 4


def _down(a, steps=1):
    for _ in range(steps):
        a = np.nextafter(a, -np.inf)
    return a


def _up(a, steps=1):
    for _ in range(steps):
        a = np.nextafter(a, np.inf)
    return a


class Interval:
    """Closed intervals ``[lo, hi]``, elementwise over numpy arrays.

    Args:
        lo: lower bounds, broadcast with ``hi`` to one shape.
        hi: upper bounds, ``lo <= hi``; ``lo`` if None (a degenerate, exact
            interval).

    Raises:
        ValueError: if a bound is NaN or ``lo > hi`` somewhere.
    """

    __array_priority__ = 1000  # numpy scalars defer to Interval operators

    def __init__(self, lo, hi=None):
        lo = np.asarray(lo, dtype=float)
        hi = lo if hi is None else np.asarray(hi, dtype=float)
        lo, hi = np.broadcast_arrays(lo, hi)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ValueError(f"invalid interval bounds lo={lo!r}, hi={hi!r}")
        self.lo = lo.copy()
        self.hi = hi.copy()

    @staticmethod
    def _coerce(other):
        return other if isinstance(other, Interval) else Interval(other)

    @property
    def shape(self):
        """The common shape of ``lo`` and ``hi``."""
        return self.lo.shape

    def magnitude(self):
        """``max(|lo|, |hi|)``: an upper bound of ``|x|`` over the interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def mignitude(self):
        """A lower bound of ``|x|``: zero where the interval contains 0."""
        return np.where(
            (self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(abs(self.lo), abs(self.hi))
        )

    def __repr__(self):
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    # ------------------------------------------------------ arithmetic

    def __neg__(self):
        return Interval(-self.hi, -self.lo)

    def __pos__(self):
        return self

    def __add__(self, other):
        other = self._coerce(other)
        return Interval(_down(self.lo + other.lo), _up(self.hi + other.hi))

    __radd__ = __add__

    def __sub__(self, other):
        other = self._coerce(other)
        return Interval(_down(self.lo - other.hi), _up(self.hi - other.lo))

    def __rsub__(self, other):
        return self._coerce(other) - self

    def __mul__(self, other):
        other = self._coerce(other)
        with np.errstate(invalid="ignore"):
            products = np.stack(
                [
                    self.lo * other.lo,
                    self.lo * other.hi,
                    self.hi * other.lo,
                    self.hi * other.hi,
                ]
            )
        # 0 * inf is NaN; the product of a zero bound with anything is 0.
        products = np.where(np.isnan(products), 0.0, products)
        return Interval(_down(products.min(axis=0)), _up(products.max(axis=0)))

    __rmul__ = __mul__

    def reciprocal(self):
        """``1 / x``; ``[-inf, inf]`` where the interval contains zero."""
        straddles = (self.lo <= 0) & (self.hi >= 0)
        with np.errstate(divide="ignore"):
            lo = np.where(straddles, -np.inf, _down(1.0 / self.hi))
            hi = np.where(straddles, np.inf, _up(1.0 / self.lo))
        return Interval(lo, hi)

    def __truediv__(self, other):
        return self * self._coerce(other).reciprocal()

    def __rtruediv__(self, other):
        return self._coerce(other) * self.reciprocal()

    def __pow__(self, exponent):
        n = int(exponent)
        if n != exponent:
            raise ValueError(f"Interval powers must be integers, got {exponent!r}")
        if n < 0:
            return (self**-n).reciprocal()
        if n == 0:
            return Interval(np.ones_like(self.lo))
        lo_n, hi_n = self.lo**n, self.hi**n
        if n % 2 == 1:
            return Interval(_down(lo_n), _up(hi_n))
        straddles = (self.lo <= 0) & (self.hi >= 0)
        lo = np.where(straddles, 0.0, _down(np.minimum(lo_n, hi_n)))
        return Interval(lo, _up(np.maximum(lo_n, hi_n)))

    def __abs__(self):
        return Interval(self.mignitude(), self.magnitude())

    # ------------------------------------------------------ functions

    def exp(self):
        """``exp(x)``, monotone."""
        k = TRANSCENDENTAL_ULPS
        with np.errstate(over="ignore"):
            return Interval(
                np.maximum(_down(np.exp(self.lo), k), 0.0), _up(np.exp(self.hi), k)
            )

    def log(self):
        """``log(x)``; bounds at or below zero give ``-inf`` (and NaN-free
        ``-inf`` above if the whole interval is non-positive)."""
        k = TRANSCENDENTAL_ULPS
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(self.lo > 0, _down(np.log(self.lo), k), -np.inf)
            hi = np.where(self.hi > 0, _up(np.log(self.hi), k), -np.inf)
        return Interval(lo, hi)

    def sqrt(self):
        """``sqrt(x)`` of the non-negative part (correctly rounded)."""
        return Interval(
            _down(np.sqrt(np.maximum(self.lo, 0.0))),
            _up(np.sqrt(np.maximum(self.hi, 0.0))),
        )

    def minimum(self, other):
        """Elementwise ``min(x, y)``.

        Args:
            other: ``y``, an interval or numbers.
        """
        other = self._coerce(other)
        return Interval(np.minimum(self.lo, other.lo), np.minimum(self.hi, other.hi))

    def maximum(self, other):
        """Elementwise ``max(x, y)``.

        Args:
            other: ``y``, an interval or numbers.
        """
        other = self._coerce(other)
        return Interval(np.maximum(self.lo, other.lo), np.maximum(self.hi, other.hi))
