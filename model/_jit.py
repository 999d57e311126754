"""Compiled kernels: numba's ``njit`` as the project uses it.

The closed loop's per-frame and per-step arithmetic that is a loop over
scalars (a polygon's clip, the plant's and the autopilot's derivatives)
is compiled by numba. Each kernel does its Python twin's floating-point
operations in the same order, and numba emits them without fused
multiply-adds or reassociation (``fastmath`` off), so a kernel's result
is its twin's to the bit; each kernel's test checks that
(tests/test_compiled_kernels.py). The NMPCs' horizons
(model/fast_horizon.py, model/fast_horizon_jacobian.py, and the
image-moment NMPC's model/fast_moments.py) are the exception: their numpy
forms go through BLAS and pairwise sums, which no loop reproduces, so
their kernels agree with them to rounding (tests/test_fast_horizon.py,
tests/test_fast_moments.py).

``cache=True`` keeps the machine code beside the source (``__pycache__``),
so only a process that finds no cached code compiles (about a second a
kernel); ``error_model="numpy"`` gives IEEE results where Python would
raise on a division by zero (a kernel's caller guards those cases as its
twin does).

A kernel calls only kernels of its own module: numba's cache checks a
kernel's own source file, so a caller cached against another file's older
kernel would be reloaded with that kernel's old machine code.
"""

import numba

__all__ = ["njit"]


def njit(function):
    """``function`` compiled in nopython mode, cached, without fastmath."""
    return numba.njit(cache=True, nogil=True, error_model="numpy")(function)
