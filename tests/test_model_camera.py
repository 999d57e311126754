"""CameraIntrinsics beside Drake's CameraInfo: the same camera both ways."""

import math

import numpy as np
import pytest
from pydrake.systems.sensors import CameraInfo

from model.camera import CameraIntrinsics


def test_camera_info_round_trip():
    intrinsics = CameraIntrinsics(
        width=640, height=400, fx=300.0, fy=280.0, cx=330.25, cy=190.5
    )
    info = intrinsics.to_camera_info()
    assert (info.width(), info.height()) == (640, 400)
    assert (info.focal_x(), info.focal_y()) == (300.0, 280.0)
    assert CameraIntrinsics.from_camera_info(info) == intrinsics


def test_camera_info_centres_pixels_on_integers():
    # Drake's centred camera has its principal point at (w/2 - 0.5, h/2 - 0.5):
    # the image centre, which is (w/2, h/2) here.
    info = CameraInfo(width=720, height=480, fov_y=1.2)
    intrinsics = CameraIntrinsics.from_camera_info(info)
    assert (intrinsics.cx, intrinsics.cy) == (360.0, 240.0)
    x_min, x_max, y_min, y_max = intrinsics.field_of_view()
    assert x_min == pytest.approx(-x_max) and y_min == pytest.approx(-y_max)
    assert 2 * math.atan(y_max) == pytest.approx(info.fov_y())
    assert 2 * math.atan(x_max) == pytest.approx(info.fov_x())
    # K is the same but for the half-pixel shift of the principal point.
    K = intrinsics.camera_matrix()
    np.testing.assert_allclose(
        info.intrinsic_matrix(), K - np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]])
    )


def test_principal_point_outside_the_image_is_named():
    with pytest.raises(ValueError, match="CameraIntrinsics.cx"):
        CameraIntrinsics(cx=-3.0).to_camera_info()
    with pytest.raises(ValueError, match="CameraIntrinsics.cy"):
        CameraIntrinsics(cy=480.5).to_camera_info()
