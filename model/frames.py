"""Frames: the downward camera's mounting, twist maps, the level frame.

Frames (monogram notation, as Drake):

- W, world: z up.
- B, body: x forward, y left, z up (as Drake's ``QuadrotorPlant``).
- H, heading: at the body origin, z along world z, x along the body's
  forward direction projected on the ground (yaw only).
- C, camera: x right, y down, z along the optical axis, looking down. The
  top of the image is the drone's forward direction.
- V, the paper's *level* (virtual) camera: at the camera's origin, with
  ``R_HV = R_BC``: the camera the drone would carry if roll and pitch were
  zero. Its optical axis is along gravity.

The camera sits at the body origin (``p_BC = 0``), as the paper assumes.

All functions are scalar-generic: angles and points may be ``float``,
``AutoDiffXd`` or ``Expression``. Rotations are Drake's
``RotationMatrix_[T]`` and ``RollPitchYaw_[T]``, with ``T`` from
:func:`scalar_type`.
"""

from __future__ import annotations

import numbers

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import RollPitchYaw_, RotationMatrix_
from pydrake.symbolic import Expression

__all__ = [
    "R_BC",
    "scalar_type",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "rotation_rpy",
    "camera_rotation_in_world",
    "level_camera_rotation_in_world",
    "camera_twist_to_body",
    "level_twist_to_heading_command",
    "heading_command_to_level_twist",
    "camera_to_level_points",
    "level_to_camera_points",
    "level_camera_twist_from_state",
]

# Columns are the camera axes expressed in B: x_C = -y_B (right),
# y_C = -x_B (down in the image = backwards), z_C = -z_B (down).
R_BC = np.array(
    [
        [0.0, -1.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
    ]
)


def scalar_type(*values):
    """The Drake scalar type that holds every entry of ``values``.

    Args:
        values: scalars or arrays of ``float``, ``AutoDiffXd``,
            ``Expression`` or ``Variable``.

    Returns:
        ``AutoDiffXd`` if an entry is one, else ``Expression`` if an entry is
        not a real number, else ``float``: the ``T`` of
        ``RotationMatrix_[T]`` and ``RollPitchYaw_[T]``.
    """
    T = float
    for value in values:
        array = np.asarray(value)
        if array.dtype != object:
            continue
        for item in array.flat:
            if isinstance(item, AutoDiffXd):
                return AutoDiffXd
            if not isinstance(item, numbers.Real):
                T = Expression
    return T


def rotation_x(angle):
    """Rotation about x by ``angle`` [rad], as a 3 x 3 array.

    ``RotationMatrix_[T].MakeXRotation``; so are :func:`rotation_y` and
    :func:`rotation_z` about their axes.
    """
    return RotationMatrix_[scalar_type(angle)].MakeXRotation(angle).matrix()


def rotation_y(angle):
    """Rotation about y by ``angle`` [rad], as a 3 x 3 array."""
    return RotationMatrix_[scalar_type(angle)].MakeYRotation(angle).matrix()


def rotation_z(angle):
    """Rotation about z by ``angle`` [rad], as a 3 x 3 array."""
    return RotationMatrix_[scalar_type(angle)].MakeZRotation(angle).matrix()


def rotation_rpy(roll, pitch, yaw):
    """``R_WB`` of Drake's ``RollPitchYaw``: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    T = scalar_type(roll, pitch, yaw)
    return RollPitchYaw_[T](roll, pitch, yaw).ToRotationMatrix().matrix()


def camera_rotation_in_world(roll, pitch, yaw):
    """``R_WC = R_WB R_BC`` for a body at the given roll, pitch, yaw."""
    return rotation_rpy(roll, pitch, yaw) @ R_BC


def level_camera_rotation_in_world(yaw):
    """``R_WV = R_WH R_BC``: the level camera has the body's yaw only."""
    return rotation_z(yaw) @ R_BC


def camera_twist_to_body(nu_C):
    """Expresses a camera twist ``nu_C = [v, w]`` (in C) in the body frame.

    With the camera at the body origin the translational and angular parts
    both rotate by ``R_BC``.

    Returns:
        ``(6,)`` ``[v_B, w_B]``.
    """
    nu_C = np.asarray(nu_C)
    return np.concatenate([R_BC @ nu_C[:3], R_BC @ nu_C[3:]])


def level_twist_to_heading_command(nu_V):
    """Maps a level-camera twist to the velocity command of the autopilot.

    The level camera V is rigidly attached to the heading frame H
    (``R_HV = R_BC``), so its linear velocity is the drone's velocity in H
    and its rotation about its optical axis is the yaw rate, with opposite
    sign. Rotations of V about its x and y axes cannot be commanded to an
    underactuated multirotor and are dropped.

    Args:
        nu_V: ``(6,)`` twist ``[vx, vy, vz, wx, wy, wz]`` in V [m/s, rad/s].

    Returns:
        ``(4,)`` ``[vx_H, vy_H, vz_H, yaw_rate]`` [m/s, rad/s].
    """
    nu_V = np.asarray(nu_V)
    v_H = R_BC @ nu_V[:3]
    w_H = R_BC @ nu_V[3:]
    return np.array([v_H[0], v_H[1], v_H[2], w_H[2]], dtype=v_H.dtype)


def heading_command_to_level_twist(command_H):
    """The inverse of :func:`level_twist_to_heading_command` (wx = wy = 0)."""
    command_H = np.asarray(command_H)
    v_V = R_BC.T @ command_H[:3]
    w_V = R_BC.T @ np.array([0.0, 0.0, 1.0]) * command_H[3]
    return np.concatenate([v_V, w_V])


def _rotate_rays(R, s):
    s = np.asarray(s)
    rays = np.concatenate([s, np.ones((s.shape[0], 1))], axis=1) @ R.T
    return rays[:, :2] / rays[:, 2:3]


def camera_to_level_points(s_C, roll, pitch, min_depth=None):
    """The paper's level-frame mapping of image points.

    A point seen at normalized ``s_C`` by the camera of a drone at
    ``roll``, ``pitch`` (any yaw) is where the level camera V at the same
    place would see it: the ray ``[x, y, 1]`` is rotated by
    ``R_VC = R_BC^T R_HB R_BC`` with ``R_HB = Ry(pitch) Rx(roll)`` and
    re-projected. Points are assumed in front of both cameras.

    Args:
        s_C: ``(N, 2)`` normalized points in C.
        roll, pitch: the body attitude [rad].
        min_depth: for float data, the smallest depth along V's optical
            axis a unit-depth ray of C may have; None for no check.

    Returns:
        ``(N, 2)`` normalized points in V.

    Raises:
        ValueError: if ``min_depth`` is given and a ray is not in front of
            V by more than it.
    """
    R_HB = rotation_rpy(roll, pitch, 0.0)
    R_VC = R_BC.T @ R_HB @ R_BC
    if min_depth is not None:
        s = np.asarray(s_C, dtype=float)
        depth = s @ np.asarray(R_VC[2, :2], dtype=float) + float(R_VC[2, 2])
        if not np.min(depth, initial=np.inf) > min_depth:
            raise ValueError(
                f"a ray is not in front of the level camera: its depth "
                f"{float(np.min(depth))!r} is not above {min_depth!r}"
            )
    return _rotate_rays(R_VC, s_C)


def level_to_camera_points(s_V, roll, pitch):
    """The inverse of :func:`camera_to_level_points`."""
    R_HB = rotation_rpy(roll, pitch, 0.0)
    return _rotate_rays(R_BC.T @ R_HB.T @ R_BC, s_V)


def level_camera_twist_from_state(yaw, velocity_W, yaw_rate):
    """The twist of the level camera V of a vehicle, expressed in V.

    V moves with the body origin and turns with its yaw only, so its
    twist is the body's velocity and yaw rate, rotated into V:
    ``v_V = R_BC^T R_WH^T v_W`` and ``w_V = R_BC^T [0, 0, yaw_rate]``.

    Args:
        yaw: the body's yaw [rad].
        velocity_W: ``(3,)`` velocity of the body origin in W [m/s].
        yaw_rate: the yaw angle's rate [rad/s].

    Returns:
        ``(6,)`` ``[vx, vy, vz, wx, wy, wz]`` of V in V [m/s, rad/s].
    """
    v_H = rotation_z(yaw).T @ np.asarray(velocity_W)
    return heading_command_to_level_twist(
        np.array([v_H[0], v_H[1], v_H[2], yaw_rate], dtype=v_H.dtype)
    )
