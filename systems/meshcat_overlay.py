"""Meshcat overlays that move in a recording: contour, footprint, trail.

Meshcat records transforms and properties, not new objects, so each
polyline here is a fixed pool of unit boxes, each placed, stretched (the
``scale`` property) and shown or hidden at every publish; the recording
then replays the evolving contour, the camera's footprint on the ground
and the drone's trail.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Meshcat, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from model.camera import CameraIntrinsics
from model.frames import R_BC

__all__ = ["AnimatedPolyline", "SceneOverlay", "camera_footprint_W"]


class AnimatedPolyline:
    """A pool of ``capacity`` segments under ``path``, redrawn on demand.

    A slot whose segment has not changed sends nothing, so a recording
    holds only what moved.

    Args:
        meshcat: where to draw.
        path: the Meshcat path of the pool.
        capacity: the number of segments.
        rgba: their colour.
        width: their square cross-section's side [m].
    """

    def __init__(
        self, meshcat: Meshcat, path: str, capacity: int, rgba: Rgba, width: float = 0.1
    ):
        self._meshcat = meshcat
        self._path = path
        self.capacity = capacity
        self._shown = np.zeros(capacity, dtype=bool)
        self._drawn = np.full((capacity, 6), np.nan)
        self._next = 0
        self._last_point = None
        for i in range(capacity):
            meshcat.SetObject(f"{path}/{i}", Box(1.0, width, width), rgba)
            meshcat.SetProperty(f"{path}/{i}", "visible", False)

    def Draw(self, points: np.ndarray, time: float | None = None):
        """Draws the polyline through ``points`` ``(K, 3)``, truncated to
        the capacity; the other slots are hidden."""
        points = np.asarray(points, dtype=float)
        count = 0
        if points.shape[0] >= 2:
            a, b = points[:-1], points[1:]
            lengths = np.linalg.norm(b - a, axis=1)
            keep = np.flatnonzero(lengths > 1e-9)[: self.capacity]
            for count, k in enumerate(keep, start=1):
                self._DrawSegment(count - 1, a[k], b[k], time)
        for i in range(count, self.capacity):
            if self._shown[i]:
                self._meshcat.SetProperty(f"{self._path}/{i}", "visible", False, time)
                self._shown[i] = False
                self._drawn[i] = np.nan

    def Append(self, point: np.ndarray, time: float | None = None):
        """Extends a trail to ``point``, reusing the oldest slot when full."""
        point = np.asarray(point, dtype=float)
        if (
            self._last_point is not None
            and np.linalg.norm(point - self._last_point) > 1e-9
        ):
            self._DrawSegment(self._next, self._last_point, point, time)
            self._next = (self._next + 1) % self.capacity
        self._last_point = point

    def _DrawSegment(self, i, a, b, time):
        segment = np.concatenate([a, b])
        if np.array_equal(segment, self._drawn[i]):
            return
        self._drawn[i] = segment
        path = f"{self._path}/{i}"
        length = float(np.linalg.norm(b - a))
        x_axis = (b - a) / length
        # Any frame with x along the segment.
        helper = (
            np.array([0.0, 0.0, 1.0])
            if abs(x_axis[2]) < 0.9
            else np.array([1.0, 0.0, 0.0])
        )
        y_axis = np.cross(helper, x_axis)
        y_axis /= np.linalg.norm(y_axis)
        z_axis = np.cross(x_axis, y_axis)
        R = RotationMatrix(np.column_stack([x_axis, y_axis, z_axis]))
        self._meshcat.SetTransform(path, RigidTransform(R, 0.5 * (a + b)), time)
        self._meshcat.SetProperty(path, "scale", [length, 1.0, 1.0], time)
        if not self._shown[i]:
            self._meshcat.SetProperty(path, "visible", True, time)
            self._shown[i] = True


def camera_footprint_W(
    X_WB: RigidTransform, intrinsics: CameraIntrinsics, ground_z: float = 0.0
) -> np.ndarray:
    """Corners where the image's corner rays meet the ground.

    Args:
        X_WB: the body pose in W; the camera is mounted by ``R_BC``.
        intrinsics: the camera's.
        ground_z: the ground's height in W [m].

    Returns:
        ``(5, 3)`` points in W [m], a closed loop (the first corner
        repeated); rays that do not reach the ground are cut at 100 m.
    """
    x_min, x_max, y_min, y_max = intrinsics.normalized_bounds()
    rays_C = np.array(
        [[x_min, y_min, 1], [x_max, y_min, 1], [x_max, y_max, 1], [x_min, y_max, 1]]
    )
    R_WC = X_WB.rotation().matrix() @ R_BC
    p_WC = X_WB.translation()
    rays_W = rays_C @ R_WC.T
    corners = []
    for ray in rays_W:
        t = (ground_z - p_WC[2]) / ray[2] if ray[2] < -1e-6 else np.inf
        t = min(t, 100.0 / np.linalg.norm(ray))
        corners.append(p_WC + t * ray)
    corners.append(corners[0])
    return np.array(corners)


class SceneOverlay(LeafSystem):
    """Draws the contour near the drone, the camera footprint and a trail.

    .. pydrake_system::

        name: SceneOverlay
        input_ports:
        - X_WB
        - contour_W
        output_ports: []

    Ports:
        X_WB: the body pose in W (abstract ``RigidTransform``).
        contour_W: the contour, ``3 M`` values ``[x_1, y_1, z_1, ...]`` in
            W [m].

    Args:
        meshcat: where to draw.
        contour_points: M.
        intrinsics: the camera's true intrinsics, for the footprint.
        period: drawing period [s].
        radius: contour points farther than this from the drone, on the
            ground, are not drawn [m].
        trail_length: number of trail segments.
        closed_contour: draw the contour as a closed loop (a target) or
            open (a coastline).
    """

    def __init__(
        self,
        meshcat: Meshcat,
        contour_points: int,
        intrinsics: CameraIntrinsics,
        period: float = 0.1,
        radius: float = 60.0,
        trail_length: int = 200,
        closed_contour: bool = False,
    ):
        super().__init__()
        self._meshcat = meshcat
        self._intrinsics = intrinsics
        self._radius = radius
        self._closed = closed_contour
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self._contour_W = self.DeclareVectorInputPort("contour_W", 3 * contour_points)
        self._contour = AnimatedPolyline(
            meshcat,
            "/overlay/contour",
            min(contour_points, 400),
            Rgba(1.0, 0.95, 0.2, 1.0),
            width=0.5,
        )
        self._footprint = AnimatedPolyline(
            meshcat, "/overlay/footprint", 4, Rgba(0.2, 1.0, 0.3, 1.0), width=0.3
        )
        self._trail = AnimatedPolyline(
            meshcat,
            "/overlay/trail",
            trail_length,
            Rgba(1.0, 0.3, 0.8, 1.0),
            width=0.2,
        )
        self.DeclarePeriodicPublishEvent(period, 0.0, self._Draw)
        self.DeclareForcedPublishEvent(self._Draw)

    def get_pose_input_port(self):
        return self._X_WB

    def get_contour_input_port(self):
        return self._contour_W

    def _Draw(self, context):
        t = context.get_time()
        X_WB = self._X_WB.Eval(context)
        p_WB = X_WB.translation()
        contour = self._contour_W.Eval(context).reshape(-1, 3)
        if self._closed:
            contour = np.vstack([contour, contour[:1]])
        near = np.linalg.norm(contour[:, :2] - p_WB[:2], axis=1) < self._radius
        # Draw the longest run of consecutive near points (one polyline).
        self._contour.Draw(_longest_run(contour, near) + [0, 0, 0.05], t)
        self._footprint.Draw(
            camera_footprint_W(X_WB, self._intrinsics) + [0, 0, 0.05], t
        )
        self._trail.Append(p_WB, t)


def _longest_run(points, mask):
    best, start, best_range = 0, None, (0, 0)
    for i, flag in enumerate(np.append(mask, False)):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            if i - start > best:
                best, best_range = i - start, (start, i)
            start = None
    return points[best_range[0] : best_range[1]]
