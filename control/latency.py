"""Measurement-latency compensation: the polygon rolled forward to now.

A camera image reaches the controller ``d`` seconds after it was taken
(exposure, transfer, extraction). The NMPC's prediction starts from the
measurement as if it were taken now, so with a latency its every plan
starts from where the polygon *was*: the loop acts on old news, its phase
lags and its error grows. The standard remedy (a Smith predictor, a
delay-compensated MPC) is to predict the measurement forward over the
latency with the model and the inputs known to have acted meanwhile, and
to start the optimisation from that prediction.

:func:`compensate_latency` does that with the prediction model the OCP
itself uses (:func:`model.fast_prediction.vertex_rollout`: the paper's
Euler step of the point flow, with the target motion ``ds_dt`` and the
clipped region's vertex motion map ``K``), over the twists the camera made
in the last ``d`` seconds, one a control period. The depth follows
``Z' = -vz`` (a level camera over flat ground), which the OCP's horizon
holds constant. With ``d = 0`` the measurement is returned unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from model.fast_prediction import vertex_rollout

__all__ = ["history_length", "latency_steps", "compensate_latency"]

# A latency within this fraction of a whole number of control periods is
# that whole number (the steps of 0.1 s at 0.05 s are two, not three).
_STEP_TOLERANCE = 1e-9


def history_length(latency: float, dt: float) -> int:
    """The twists :func:`compensate_latency` needs: ``ceil(latency / dt)``.

    Args:
        latency: the measurement's age [s], non-negative.
        dt: the control period [s], positive.

    Returns:
        The number of control periods the latency spans, a partial one
        counted whole; 0 for no latency.
    """
    if not (math.isfinite(latency) and latency >= 0):
        raise ValueError(f"latency must be finite and >= 0, got {latency!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive, got {dt!r}")
    if latency == 0:
        return 0
    return max(1, math.ceil(latency / dt - _STEP_TOLERANCE))


def latency_steps(latency: float, dt: float) -> np.ndarray:
    """The integration steps over the latency, oldest first [s].

    The image was taken at ``t - latency``, inside the control period whose
    twist is the oldest of the history; that twist acts for the part of its
    period after the image, the newer ones for whole periods. So the first
    step is the partial one, ``latency - (m - 1) dt`` in ``(0, dt]``, and
    the ``m - 1`` others are ``dt`` (``m`` of :func:`history_length`).

    Returns:
        ``(m,)`` positive steps summing to ``latency``; empty for none.
    """
    m = history_length(latency, dt)
    steps = np.full(m, float(dt))
    if m:
        steps[0] = latency - (m - 1) * dt
        if steps[0] <= _STEP_TOLERANCE * dt:  # rounding of a whole multiple
            steps[0] = dt
    return steps


def compensate_latency(
    vertices,
    depth: float,
    twists,
    latency: float,
    dt: float,
    ds_dt=None,
    motion_map=None,
):
    """The measured polygon predicted over its latency, to the present.

    Integrates the OCP's vertex dynamics (one Euler step of
    ``model.fast_prediction.vertex_rollout`` a control period, the first
    step partial, see :func:`latency_steps`) from the measured vertices
    under the twists the camera made since the image was taken, with the
    depth updated by ``Z' = -vz`` after every step.

    Args:
        vertices: ``(N, 2)`` measured vertices, normalized, as of
            ``t - latency``.
        depth: the measured common depth Z [m], positive.
        twists: ``(m, 6)`` the camera twists ``[vx, vy, vz, wx, wy, wz]``
            in the (level) camera frame [m/s, rad/s] of the last ``m``
            control periods, oldest first, each held over its period (the
            command applied plus the feed-forward, or the twist measured at
            its start); only the last :func:`history_length` are used, and
            there must be at least that many.
        latency: the measurement's age [s], non-negative.
        dt: the control period [s], positive.
        ds_dt: ``(N, 2)`` the target's own image motion [1/s], held over
            the latency, or None.
        motion_map: the ``(2N, 2N)`` vertex motion map of a clipped polygon
            (``model.clipped_region.vertex_motion_map``), or None for
            material vertices.

    Returns:
        ``(vertices (N, 2), depth)`` predicted at ``t``; the inputs
        themselves (not copies) when ``latency`` is 0. They may be
        non-finite for extreme data; the caller checks them.

    Raises:
        ValueError: too few twists, malformed shapes, or a depth outside
            ``model._validation.DEPTH_RANGE`` along the way.
    """
    steps = latency_steps(latency, dt)
    if steps.size == 0:
        return vertices, depth
    s = np.asarray(vertices, dtype=float)
    if s.ndim != 2 or s.shape[1] != 2:
        raise ValueError(f"vertices must be (N, 2), got shape {s.shape}")
    nus = np.asarray(twists, dtype=float)
    if nus.ndim != 2 or nus.shape[1] != 6 or nus.shape[0] < steps.size:
        raise ValueError(
            f"twists must be (m, 6) with m >= {steps.size} for a latency of "
            f"{latency!r} s at dt = {dt!r} s, got shape {nus.shape}"
        )
    if ds_dt is not None:
        ds_dt = np.asarray(ds_dt, dtype=float)
        if ds_dt.shape != s.shape:
            raise ValueError(
                f"ds_dt must have the shape of vertices {s.shape}, got {ds_dt.shape}"
            )
    Z = float(depth)
    for nu, h in zip(nus[-steps.size :], steps, strict=True):
        s = vertex_rollout(s, nu[None, :], Z, float(h), ds_dt, motion_map)[1]
        Z -= float(nu[2]) * float(h)
    return s, Z
