"""Records the camera's view, with the extracted polygon drawn on it.

Frames are kept in memory at a reduced rate and size and written as an
MP4 (OpenCV's ``mp4v``) or, where no video encoder is available, an
animated GIF.
"""

from __future__ import annotations

import pathlib

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from model.camera import CameraIntrinsics
from model.frames import level_to_camera_points
from model.status import FeatureStatus

__all__ = ["CameraViewRecorder"]

_STATUS_COLOURS = {
    FeatureStatus.VALID: (40, 230, 40),
    FeatureStatus.PARTIAL: (40, 200, 255),
    FeatureStatus.LOST: (255, 60, 60),
    FeatureStatus.DEGENERATE: (255, 160, 0),
}


class CameraViewRecorder(LeafSystem):
    """Keeps the camera's frames with the polygon the extractor found.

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
            intrinsics. The first vertex is marked (the reference pair is
            vertices 0 and 1).
        status: ``1`` a :class:`model.status.FeatureStatus` code (the
            polygon's colour).
        X_WB: the body pose in W (abstract ``RigidTransform``).

    Args:
        vertex_count: N.
        intrinsics: the intrinsics the extractor believes.
        period: recording period [s].
        scale: image scale of the stored frames.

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
        self._image = self.DeclareAbstractInputPort(
            "color_image", AbstractValue.Make(ImageRgba8U())
        )
        self._vertices = self.DeclareVectorInputPort("vertices", 2 * vertex_count)
        self._status = self.DeclareVectorInputPort("status", 1)
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self.frames: list[np.ndarray] = []
        self.DeclarePeriodicPublishEvent(period, 0.0, self._Record)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """The intrinsics the vertices are drawn with."""
        return self._intrinsics

    def get_color_image_input_port(self):
        return self._image

    def get_vertices_input_port(self):
        return self._vertices

    def get_status_input_port(self):
        return self._status

    def get_pose_input_port(self):
        return self._X_WB

    def _Record(self, context):
        image = self._image.Eval(context)
        if image.width() == 0:
            return
        rgb = np.array(image.data[:, :, :3], copy=True)
        status = FeatureStatus(int(round(self._status.Eval(context)[0])))
        colour = _STATUS_COLOURS[status]
        if status.has_features:
            rpy = RollPitchYaw(self._X_WB.Eval(context).rotation())
            s_V = self._vertices.Eval(context).reshape(-1, 2)
            s_C = level_to_camera_points(s_V, rpy.roll_angle(), rpy.pitch_angle())
            uv = self._intrinsics.normalized_to_pixel(s_C)
            if np.all(np.isfinite(uv)):
                pts = np.round(uv).astype(np.int32).reshape(-1, 1, 2)
                cv2.polylines(rgb, [pts], True, colour, 2, cv2.LINE_AA)
                cv2.circle(rgb, tuple(pts[0, 0]), 6, (255, 0, 255), -1)
                cv2.circle(rgb, tuple(pts[1, 0]), 6, (255, 0, 255), 2)
        cv2.putText(
            rgb,
            f"t = {context.get_time():5.2f} s  {status.name}",
            (10, 24),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.7,
            colour,
            2,
            cv2.LINE_AA,
        )
        if self._scale != 1:
            rgb = cv2.resize(
                rgb, None, fx=self._scale, fy=self._scale, interpolation=cv2.INTER_AREA
            )
        self.frames.append(rgb)

    def Save(self, path: str | pathlib.Path) -> pathlib.Path:
        """Writes the frames; returns the file written (MP4, else GIF)."""
        path = pathlib.Path(path)
        if not self.frames:
            raise ValueError("no camera frames were recorded")
        height, width = self.frames[0].shape[:2]
        fps = 1.0 / self._period
        writer = cv2.VideoWriter(
            str(path.with_suffix(".mp4")),
            cv2.VideoWriter_fourcc(*"mp4v"),
            fps,
            (width, height),
        )
        if writer.isOpened():
            for frame in self.frames:
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            writer.release()
            return path.with_suffix(".mp4")
        from PIL import Image

        images = [Image.fromarray(frame) for frame in self.frames]
        images[0].save(
            path.with_suffix(".gif"),
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
        )
        return path.with_suffix(".gif")
