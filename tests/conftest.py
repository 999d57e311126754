"""Shared fixtures: random polygons in either orientation."""

import numpy as np
import pytest


def random_polygon(rng, N, clockwise=False, scale=0.3, center=(0.05, -0.03)):
    """A star-shaped simple polygon with N vertices, normalized coordinates.

    Reference vertices 0 and 1 are chosen well away from the angle
    feature's singularity by construction (the first two angles are close
    together, so their midpoint is off the centroid in x).
    """
    angles = np.sort(rng.uniform(0.4, 2 * np.pi - 0.4, N - 2))
    angles = np.concatenate([[-0.25, 0.25], angles])
    radii = scale * rng.uniform(0.6, 1.0, N)
    s = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    s += np.asarray(center)
    return s[::-1].copy() if clockwise else s


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


# The plant's and the autopilot's tests (tests/test_quadrotor_plant.py,
# tests/test_cascaded_pid.py, tests/test_fast_loop.py).


def angular_velocity_in_body_reference(rpy, rpyDt):
    """``w_WB_B = E(roll, pitch) rpyDt``, written out."""
    sr, cr = np.sin(rpy[0]), np.cos(rpy[0])
    sp, cp = np.sin(rpy[1]), np.cos(rpy[1])
    return np.array(
        [
            rpyDt[0] - sp * rpyDt[2],
            cr * rpyDt[1] + sr * cp * rpyDt[2],
            -sr * rpyDt[1] + cr * cp * rpyDt[2],
        ]
    )


@pytest.fixture
def full_quadrotor_params():
    """A vehicle with every term of the dynamics: full inertia, drag on
    each axis (the Iris's rotor limits)."""
    from model.quadrotor import QuadrotorParams

    return QuadrotorParams(
        inertia_xy=0.001,
        inertia_xz=-0.0005,
        inertia_yz=0.0003,
        drag_x=0.3,
        drag_y=0.2,
        drag_z=0.1,
    )
