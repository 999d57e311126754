"""Shared fixtures: random polygons in either orientation, rectangles and
the NMPC closed loops' weights; a flying camera over a contour in a
diagram; the example programs as modules."""

import importlib.util
import pathlib

import numpy as np
import pytest
from pydrake.systems.primitives import ConstantVectorSource

from systems.camera import DownwardCamera
from systems.contour_source import EvolvingContourSource
from systems.free_camera import FreeFlyingCamera
from vision.contours import num_contour_points

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"

# Weights for the NMPC closed-loop tests (the VS-NMPC's and the image-moment
# NMPC's): the authors' Q and R (dof 4), with more weight on log(area) and
# less on vz, so that the area converges within the test (with Q_33 = 1 and
# R_vz = 300 the area error decays over tens of seconds).
TEST_Q = (650.0, 650.0, 100.0, 180.0)
TEST_R4 = (5.0, 10.0, 30.0, 5.0)


def load_example(name: str):
    """The module of ``examples/<name>.py``, loaded from its file (examples/
    is no package), so that a test can call its ``main``."""
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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


# The window the window-polygon tests cut regions with [normalized].
WINDOW_LOWER, WINDOW_UPPER = np.array([-0.5, -0.4]), np.array([0.6, 0.3])


def clipped_random_regions(rng, count):
    """Random regions clipped to the window ``WINDOW_LOWER``..``WINDOW_UPPER``
    (corners inside, several arcs, arcs of rows and of columns; every third
    a thin band cut on two sides), those with at least 3 vertices left."""
    from model.clipping import fast_clip_polygon_to_box

    for k in range(count):
        center = rng.uniform([-0.9, -0.7], [1.0, 0.7])
        region = random_polygon(rng, int(rng.integers(5, 30)), scale=0.7, center=center)
        if k % 3 == 0:
            region = region * [2.5, 0.3]
        clipped = fast_clip_polygon_to_box(region, WINDOW_LOWER, WINDOW_UPPER)
        if clipped.shape[0] >= 3:
            yield clipped


def rectangle(center, half_x, half_y, angle):
    """A rectangle's 4 vertices, counter-clockwise, turned by ``angle``;
    vertices 0 and 1 on its right edge (tan(a) = tan(angle))."""
    base = np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float) * [half_x, half_y]
    c, s = np.cos(angle), np.sin(angle)
    return base @ np.array([[c, -s], [s, c]]).T + np.asarray(center)


def square(center, half, angle):
    """A square: :func:`rectangle` with equal sides."""
    return rectangle(center, half, half, angle)


def add_flying_camera(builder, contour, nu_C):
    """Adds a contour source of ``contour``, a free camera with roll and
    pitch held flying at the constant camera twist ``nu_C`` (6) and a
    :class:`DownwardCamera` on it, connected.

    Returns:
        ``(source, body, camera, twist)``, ``twist`` the constant source.
    """
    source = builder.AddSystem(EvolvingContourSource(contour))
    body = builder.AddSystem(FreeFlyingCamera(hold_roll_pitch=True))
    camera = builder.AddSystem(DownwardCamera(num_contour_points(contour)))
    twist = builder.AddSystem(ConstantVectorSource(nu_C))
    builder.Connect(twist.get_output_port(), body.get_camera_twist_input_port())
    builder.Connect(body.get_pose_output_port(), camera.get_pose_input_port())
    builder.Connect(source.get_contour_output_port(), camera.get_contour_input_port())
    return source, body, camera, twist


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
