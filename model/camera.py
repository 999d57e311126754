"""Pinhole camera intrinsics and the pixel <-> normalized image maps.

The paper's eq. (1): ``x = (u - c_u) / a_x``, ``y = (v - c_v) / a_y``.
Pixel ``u`` grows to the right and ``v`` downwards, with the origin at the
upper-left corner of the image, so normalized ``x`` is along the camera's
x axis (right) and ``y`` along its y axis (down).

Pixel coordinates are continuous: pixel ``(i, j)`` covers ``[i, i + 1) x
[j, j + 1)``, so its centre is at ``(i + 0.5, j + 0.5)``. Drake's
``CameraInfo`` puts the centre of pixel ``(0, 0)`` at ``(0, 0)``: its
principal point is half a pixel less than ours (:meth:`CameraIntrinsics.
to_camera_info`, :meth:`CameraIntrinsics.from_camera_info`).
"""

import dataclasses
import math

import numpy as np
from pydrake.systems.sensors import CameraInfo

__all__ = [
    "AUTHORS_FOCAL_PX",
    "CameraIntrinsics",
    "project_points",
]

# The focal length of the authors' simulated camera (720 x 480 px).
AUTHORS_FOCAL_PX = 252.07

# Our principal point minus Drake's CameraInfo's for the same camera [px].
_DRAKE_PIXEL_CENTRE_OFFSET = 0.5


@dataclasses.dataclass
class CameraIntrinsics:
    """Pinhole intrinsics. The defaults are the authors' 720 x 480 camera.

    Raises ``ValueError`` naming the field if a value is not finite, a size
    is not a positive integer or a focal length is not positive.
    """

    width: int = 720  # [px]
    height: int = 480  # [px]
    fx: float = AUTHORS_FOCAL_PX  # focal length along u, a_x [px]
    fy: float = AUTHORS_FOCAL_PX  # focal length along v, a_y [px]
    cx: float = 360.0  # principal point u, c_u [px]
    cy: float = 240.0  # principal point v, c_v [px]

    def __post_init__(self):
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value <= 0:
                raise ValueError(
                    f"CameraIntrinsics.{name} must be a positive integer, got {value!r}"
                )
            setattr(self, name, int(value))
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(
                    f"CameraIntrinsics.{name} must be finite, got {value!r}"
                )
        for name in ("fx", "fy"):
            if getattr(self, name) <= 0:
                raise ValueError(
                    f"CameraIntrinsics.{name} must be positive, "
                    f"got {getattr(self, name)!r}"
                )

    def pixel_to_normalized(self, uv):
        """Maps pixel coordinates ``(..., 2)`` to normalized ``(x, y)``."""
        uv = np.asarray(uv)
        return np.stack(
            [(uv[..., 0] - self.cx) / self.fx, (uv[..., 1] - self.cy) / self.fy],
            axis=-1,
        )

    def normalized_to_pixel(self, s):
        """Maps normalized coordinates ``(..., 2)`` to pixels ``(u, v)``."""
        s = np.asarray(s)
        return np.stack(
            [s[..., 0] * self.fx + self.cx, s[..., 1] * self.fy + self.cy],
            axis=-1,
        )

    def normalized_bounds(self):
        """The image borders in normalized coordinates.

        Returns:
            ``(x_min, x_max, y_min, y_max)``: the normalized coordinates of
            pixel edges ``u = 0``, ``u = width``, ``v = 0``, ``v = height``.
        """
        return (
            -self.cx / self.fx,
            (self.width - self.cx) / self.fx,
            -self.cy / self.fy,
            (self.height - self.cy) / self.fy,
        )

    def field_of_view(self, inset=0.0):
        """The image, or a window inset from its borders, in normalized
        coordinates.

        Args:
            inset: distance of the window's edges inside the image borders
                [normalized]: one value, or ``[x, y]`` for the side and the
                top and bottom edges; ``0 <= inset`` and small enough to leave
                a window.

        Returns:
            ``[x_min, x_max, y_min, y_max]`` as a list of floats.
        """
        x_min, x_max, y_min, y_max = self.normalized_bounds()
        pair = np.broadcast_to(np.asarray(inset, dtype=float), (2,))
        if not (np.all(np.isfinite(pair)) and np.all(pair >= 0)):
            raise ValueError(f"inset must be finite and non-negative, got {inset!r}")
        dx, dy = float(pair[0]), float(pair[1])
        if not (x_min + dx < x_max - dx and y_min + dy < y_max - dy):
            raise ValueError(
                f"inset {inset!r} leaves no window of the "
                f"{self.width} x {self.height} px image"
            )
        return [x_min + dx, x_max - dx, y_min + dy, y_max - dy]

    def camera_matrix(self):
        """The 3 x 3 matrix K of OpenCV's convention."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]]
        )

    def to_camera_info(self) -> CameraInfo:
        """The same camera as Drake's ``CameraInfo`` (pixel centres at
        integer coordinates: the principal point moves by half a pixel).

        Raises:
            ValueError: naming ``cx`` or ``cy`` if the principal point is
                outside the image, which ``CameraInfo`` does not accept.
        """
        center = {}
        for name, size in (("cx", self.width), ("cy", self.height)):
            value = getattr(self, name) - _DRAKE_PIXEL_CENTRE_OFFSET
            if not 0 < value < size:
                raise ValueError(
                    f"CameraIntrinsics.{name} must be inside the image for "
                    f"CameraInfo, got {getattr(self, name)!r}"
                )
            center[name] = value
        return CameraInfo(
            width=self.width,
            height=self.height,
            focal_x=self.fx,
            focal_y=self.fy,
            center_x=center["cx"],
            center_y=center["cy"],
        )

    @classmethod
    def from_camera_info(cls, info: CameraInfo) -> "CameraIntrinsics":
        """The intrinsics of Drake's ``CameraInfo`` (its principal point
        moved by half a pixel to this module's convention)."""
        return cls(
            width=info.width(),
            height=info.height(),
            fx=info.focal_x(),
            fy=info.focal_y(),
            cx=info.center_x() + _DRAKE_PIXEL_CENTRE_OFFSET,
            cy=info.center_y() + _DRAKE_PIXEL_CENTRE_OFFSET,
        )


def project_points(p_CP):
    """Projects points given in the camera frame C onto the normalized plane.

    Args:
        p_CP: ``(M, 3)`` positions of points P in C [m].

    Returns:
        ``(s, Z)``: ``(M, 2)`` normalized coordinates and ``(M,)`` depths
        ``Z`` along the optical axis [m]. Points behind the camera get a
        non-positive ``Z``; callers decide what to do with them.
    """
    p_CP = np.asarray(p_CP)
    Z = p_CP[:, 2]
    return p_CP[:, :2] / Z[:, None], Z
