"""Records the camera's view, with the extracted and desired polygons.

Each frame is drawn (:func:`draw_camera_view`) and handed at once to an
H.264 encoder (``systems/video_stream.py``'s :class:`VideoStream`) that
writes an MP4 any browser plays: nothing is kept in memory but the frame
being drawn, and the file is finalised by :meth:`VideoStream.Close`
whenever the run ends, an interrupted one included.
"""

from __future__ import annotations

import math
import pathlib

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from model.camera import CameraIntrinsics
from model.frames import level_to_camera_points
from model.polygon import polygon_area
from model.status import FeatureStatus
from systems.video_stream import VideoStream

__all__ = [
    "CameraViewRecorder",
    "desired_polygon",
    "draw_camera_view",
]

_STATUS_COLOURS = {
    FeatureStatus.VALID: (40, 230, 40),
    FeatureStatus.PARTIAL: (40, 200, 255),
    FeatureStatus.LOST: (255, 60, 60),
    FeatureStatus.DEGENERATE: (255, 160, 0),
}
_DESIRED_COLOUR = (255, 255, 255)
_REFERENCE_COLOUR = (255, 0, 255)
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def desired_polygon(vertices: np.ndarray, x_desired: np.ndarray) -> np.ndarray:
    """The polygon moved, scaled and turned to the desired polygon state.

    The similarity that takes the vertex mean to ``(xbar, ybar)_des``, the
    area to ``exp(x~_3 des)`` and the reference angle ``a`` to
    ``atan(x~_4 des)``: the polygon the controller drives the extracted
    one towards, of the same shape.

    Args:
        vertices: ``(N, 2)`` normalized vertices (reference vertices first).
        x_desired: ``(4,)`` the desired ``[xbar, ybar, log(area), tan(a)]``.

    Returns:
        ``(N, 2)`` normalized vertices.
    """
    vertices = np.asarray(vertices, dtype=float)
    mean = vertices.mean(axis=0)
    E = vertices[0] + vertices[1] - 2.0 * mean
    angle = math.atan(x_desired[3]) - math.atan2(E[1], E[0])
    scale = math.sqrt(math.exp(x_desired[2]) / polygon_area(vertices))
    c, s = math.cos(angle), math.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    return (vertices - mean) @ (scale * rotation).T + np.asarray(x_desired[:2])


def _pixel_points(uv) -> np.ndarray | None:
    """``(K, 1, 2)`` int32 pixel points for OpenCV, None if any is not
    finite; far points are clipped (OpenCV draws the visible part)."""
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(uv)):
        return None
    return np.round(np.clip(uv, -1e5, 1e5)).astype(np.int32).reshape(-1, 1, 2)


def _dashed_polygon(image, points, colour, dash=6):
    """A closed dashed polyline through ``(K, 1, 2)`` pixel points."""
    closed = np.concatenate([points[:, 0], points[:1, 0]]).astype(float)
    for start, end in zip(closed[:-1], closed[1:], strict=True):
        length = float(np.hypot(*(end - start)))
        for a in np.arange(0.0, length, 2 * dash):
            b = min(a + dash, length)
            p = start + (end - start) * (a / max(length, 1e-9))
            q = start + (end - start) * (b / max(length, 1e-9))
            cv2.line(
                image,
                tuple(int(v) for v in np.round(p)),
                tuple(int(v) for v in np.round(q)),
                colour,
                1,
                cv2.LINE_AA,
            )


def _cross(image, centre, colour, size=6):
    x, y = (int(v) for v in centre)
    cv2.line(image, (x - size, y), (x + size, y), colour, 2, cv2.LINE_AA)
    cv2.line(image, (x, y - size), (x, y + size), colour, 2, cv2.LINE_AA)


def _legend(image, status: FeatureStatus):
    """The key to the drawing, bottom right, on a darkened band."""
    colour = _STATUS_COLOURS[status]
    rows = [
        ("line", colour, f"extracted polygon ({status.name})"),
        ("dash", _DESIRED_COLOUR, "desired polygon"),
        ("dot", colour, "extracted centroid"),
        ("cross", _DESIRED_COLOUR, "desired centroid"),
        ("dot", _REFERENCE_COLOUR, "reference vertices 1, 2"),
    ]
    line_height, font_scale, width = 13, 0.36, 190
    top = max(image.shape[0] - line_height * len(rows) - 6, 0)
    left = max(image.shape[1] - width, 0)
    band = image[top:, left:]
    band[:] = (0.45 * band).astype(np.uint8)
    for i, (kind, row_colour, text) in enumerate(rows):
        y = top + 4 + line_height * i + line_height // 2
        x = left + 6
        if kind == "line":
            cv2.line(image, (x, y), (x + 18, y), row_colour, 2, cv2.LINE_AA)
        elif kind == "dash":
            for dx in (0, 10):
                cv2.line(
                    image, (x + dx, y), (x + dx + 6, y), row_colour, 1, cv2.LINE_AA
                )
        elif kind == "dot":
            cv2.circle(image, (x + 9, y), 3, row_colour, -1, cv2.LINE_AA)
        else:
            _cross(image, (x + 9, y), row_colour, size=4)
        cv2.putText(
            image,
            text,
            (x + 24, y + 4),
            _FONT,
            font_scale,
            (235, 235, 235),
            1,
            cv2.LINE_AA,
        )


def draw_camera_view(
    rgb: np.ndarray,
    time: float,
    status: FeatureStatus,
    extracted_uv: np.ndarray | None,
    desired_uv: np.ndarray | None,
    desired_centroid_uv: np.ndarray | None,
) -> np.ndarray:
    """Draws the polygons, centroids, legend and time on a camera frame.

    Args:
        rgb: ``(h, w, 3)`` uint8 frame, drawn on in place.
        time: the frame's time [s].
        status: the extractor's status (the extracted polygon's colour).
        extracted_uv: ``(N, 2)`` pixel vertices of the extracted polygon
            (reference vertices first), or None without features.
        desired_uv: ``(N, 2)`` pixel vertices of the desired polygon
            (:func:`desired_polygon`), or None.
        desired_centroid_uv: ``(2,)`` pixel position of the desired
            centroid, or None.

    Returns:
        ``rgb``.
    """
    colour = _STATUS_COLOURS[status]
    desired = None if desired_uv is None else _pixel_points(desired_uv)
    if desired is not None:
        _dashed_polygon(rgb, desired, _DESIRED_COLOUR)
    extracted = None if extracted_uv is None else _pixel_points(extracted_uv)
    if extracted is not None:
        cv2.polylines(rgb, [extracted], True, colour, 2, cv2.LINE_AA)
        mean = _pixel_points(np.mean(extracted[:, 0], axis=0))
        cv2.circle(rgb, tuple(mean[0, 0]), 4, colour, -1, cv2.LINE_AA)
        cv2.circle(rgb, tuple(extracted[0, 0]), 4, _REFERENCE_COLOUR, -1, cv2.LINE_AA)
        cv2.circle(rgb, tuple(extracted[1, 0]), 4, _REFERENCE_COLOUR, 1, cv2.LINE_AA)
    centre = None if desired_centroid_uv is None else _pixel_points(desired_centroid_uv)
    if centre is not None:
        _cross(rgb, centre[0, 0], _DESIRED_COLOUR)
    cv2.putText(
        rgb, f"t = {time:6.2f} s", (8, 18), _FONT, 0.5, (255, 255, 255), 1, cv2.LINE_AA
    )
    _legend(rgb, status)
    return rgb


class CameraViewRecorder(LeafSystem):
    """Draws the camera's frames with the extracted and desired polygons and
    streams them to a video.

    .. pydrake_system::

        name: CameraViewRecorder
        input_ports:
        - color_image
        - vertices
        - status
        - X_WB
        output_ports: []

    Ports:
        color_image: the camera's ``ImageRgba8U``.
        vertices: ``2N`` the extractor's level-frame normalized vertices;
            they are mapped back into the tilted camera with the body
            attitude from ``X_WB`` and drawn with the extractor's
            intrinsics. The reference vertices 0 and 1 are marked.
        status: ``1`` a :class:`model.status.FeatureStatus` code (the
            polygon's colour).
        X_WB: the body pose in W (abstract ``RigidTransform``).

    A frame is drawn every ``period``, the first at ``t = period``: at
    ``t = 0`` the extractor's outputs are still those before its first
    update (``LOST``). Frames go to the stream :meth:`StartStream` opened
    (none before); the latest is kept in :attr:`last_frame` and the time
    and status of each in :attr:`frame_log`. The desired polygon and
    centroid are drawn once :meth:`SetDesiredState` is given x~_des.

    Args:
        vertex_count: N.
        intrinsics: the intrinsics the extractor believes.
        period: recording period [s]; the video plays at ``1 / period``
            frames per second, in real time.
        scale: image scale of the video frames (sizes rounded to even).

    Raises:
        ValueError: if ``period`` is not positive or ``scale`` not in
            (0, 1].
    """

    def __init__(
        self,
        vertex_count: int,
        intrinsics: CameraIntrinsics,
        period: float = 0.1,
        scale: float = 0.5,
    ):
        super().__init__()
        if not period > 0 or not 0 < scale <= 1:
            raise ValueError(
                f"period must be positive and scale in (0, 1], got {period!r}, "
                f"{scale!r}"
            )
        self._intrinsics = intrinsics
        self._period = period
        self._scale = scale
        self._size = tuple(
            max(2, 2 * round(scale * n / 2))
            for n in (intrinsics.width, intrinsics.height)
        )
        self._image = self.DeclareAbstractInputPort(
            "color_image", AbstractValue.Make(ImageRgba8U())
        )
        self._vertices = self.DeclareVectorInputPort("vertices", 2 * vertex_count)
        self._status = self.DeclareVectorInputPort("status", 1)
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self._x_desired = None
        self._stream: VideoStream | None = None
        self.last_frame: np.ndarray | None = None
        self.frame_log: list[tuple[float, FeatureStatus]] = []
        self.DeclarePeriodicPublishEvent(period, period, self._Record)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """The intrinsics the vertices are drawn with."""
        return self._intrinsics

    @property
    def frame_size(self) -> tuple[int, int]:
        """``(width, height)`` of the video frames [px]."""
        return self._size

    @property
    def frame_rate(self) -> float:
        """Video frames per second [Hz]."""
        return 1.0 / self._period

    def get_color_image_input_port(self):
        return self._image

    def get_vertices_input_port(self):
        return self._vertices

    def get_status_input_port(self):
        return self._status

    def get_pose_input_port(self):
        return self._X_WB

    def SetDesiredState(self, x_desired):
        """Draws the desired polygon and centroid for this ``(4,)`` x~_des."""
        x_desired = np.asarray(x_desired, dtype=float)
        if x_desired.shape != (4,) or not np.all(np.isfinite(x_desired)):
            raise ValueError(f"x_desired must be 4 finite numbers, got {x_desired!r}")
        self._x_desired = x_desired

    def StartStream(self, path: str | pathlib.Path) -> VideoStream:
        """Streams the frames drawn from now on to an MP4 at ``path``."""
        self.FinishStream()
        width, height = self._size
        self._stream = VideoStream(path, width, height, self.frame_rate)
        return self._stream

    def FinishStream(self) -> int:
        """Finalises the stream's file (if one is open); returns its frame
        count (0 without a stream)."""
        if self._stream is None:
            return 0
        count = self._stream.Close()
        self._stream = None
        return count

    def _to_pixels(self, s_V, roll, pitch):
        s_C = level_to_camera_points(np.atleast_2d(s_V), roll, pitch)
        return self._intrinsics.normalized_to_pixel(s_C) * self._scale

    def _Record(self, context):
        image = self._image.Eval(context)
        if image.width() == 0:
            return
        rgb = cv2.resize(
            np.ascontiguousarray(image.data[:, :, :3]),
            self._size,
            interpolation=cv2.INTER_AREA,
        )
        status = FeatureStatus(int(round(self._status.Eval(context)[0])))
        rpy = RollPitchYaw(self._X_WB.Eval(context).rotation())
        roll, pitch = rpy.roll_angle(), rpy.pitch_angle()
        s_V = self._vertices.Eval(context).reshape(-1, 2)
        extracted = desired = centre = None
        if status.has_features:
            extracted = self._to_pixels(s_V, roll, pitch)
        if self._x_desired is not None:
            centre = self._to_pixels(self._x_desired[:2], roll, pitch)[0]
            if status.has_features:
                desired = self._to_pixels(
                    desired_polygon(s_V, self._x_desired), roll, pitch
                )
        time = context.get_time()
        draw_camera_view(rgb, time, status, extracted, desired, centre)
        if self._stream is not None:
            self._stream.Write(rgb)
        self.last_frame = rgb
        self.frame_log.append((time, status))
