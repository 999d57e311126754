"""The classical alternative: polygon moments and the moment IBVS law."""

import math

import cv2
import numpy as np
import pytest
from conftest import random_polygon
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from control.config import STATS_FIELDS, Fallback
from control.moments_ibvs import MomentsIbvs, MomentsIbvsConfig
from model.barriers import StateBarrierParams
from model.interaction import stacked_interaction_matrix
from model.moments import moment_features, polygon_moments
from model.status import FeatureStatus
from systems.moments_ibvs import MomentsIbvsSystem


@pytest.mark.parametrize("N", [3, 8, 40])
def test_moments_match_opencv(rng, N):
    s = random_polygon(rng, N)
    scale = 1e4  # OpenCV's contour moments, on a scaled copy
    M = cv2.moments((s * scale).astype(np.float32).reshape(-1, 1, 2))
    expected = [
        M["m00"] / scale**2,
        M["m10"] / scale**3,
        M["m01"] / scale**3,
        M["m20"] / scale**4,
        M["m11"] / scale**4,
        M["m02"] / scale**4,
    ]
    np.testing.assert_allclose(polygon_moments(s), expected, rtol=1e-5, atol=1e-12)


def test_features_of_a_rectangle_by_hand():
    # A 0.4 x 0.2 rectangle centred at (0.1, -0.05), long side along x.
    s = np.array([[-0.1, -0.15], [0.3, -0.15], [0.3, 0.05], [-0.1, 0.05]])
    features = moment_features(s, desired_depth=10.0, desired_area=0.08)
    np.testing.assert_allclose(features, [1.0, -0.5, 10.0, 0.0], atol=1e-12)
    # Rotated by 30 degrees about its centre: alpha = 30 degrees.
    c, sn = math.cos(math.pi / 6), math.sin(math.pi / 6)
    center = np.array([0.1, -0.05])
    rotated = (s - center) @ np.array([[c, sn], [-sn, c]]) + center
    assert moment_features(rotated, 10.0, 0.08)[3] == pytest.approx(math.pi / 6)
    # Half the area at the same depth reads as a camera sqrt(2) higher.
    assert moment_features(s * math.sqrt(0.5), 10.0, 0.08)[2] == pytest.approx(
        10.0 * math.sqrt(2.0)
    )


def test_features_move_as_the_decoupled_interaction_matrix_says(rng):
    """For a plane parallel to the image, x_n, y_n, a_n change at -vx, -vy,
    -vz and alpha at -wz (Tahri and Chaumette 2005)."""
    s = random_polygon(rng, 12, scale=0.2)
    Z = 8.0
    area = abs(polygon_moments(s)[0])
    for column, index in ((0, 0), (1, 1), (2, 2), (5, 3)):
        nu = np.zeros(6)
        nu[column] = 1.0
        h = 1e-5
        ds = (stacked_interaction_matrix(s, Z) @ nu).reshape(s.shape)
        rate = (
            moment_features(s + h * ds, Z, area) - moment_features(s - h * ds, Z, area)
        ) / (2 * h)
        assert rate[index] == pytest.approx(-1.0, rel=2e-2), column


def _law(gain=0.5):
    s = np.array([[-0.1, -0.15], [0.3, -0.15], [0.3, 0.05], [-0.1, 0.05]])
    desired, area = MomentsIbvs.DesiredFeatures(s, 10.0)
    return MomentsIbvs(
        MomentsIbvsConfig(gain=gain, yaw_gain=gain), desired, 10.0, area
    ), s


def test_law_is_zero_at_the_goal_and_corrects_each_error():
    law, s = _law()
    np.testing.assert_allclose(law.twist(s), 0.0, atol=1e-12)
    # Target to the right in the image: move right (vx > 0).
    assert law.twist(s + [0.02, 0.0])[0] > 0
    # Target smaller: descend (vz > 0 along the optical axis).
    assert law.twist(0.9 * (s - s.mean(0)) + s.mean(0))[2] > 0
    nu = law.twist(s + [0.0, 0.03])
    assert nu[1] > 0 and nu[3] == nu[4] == 0.0


def test_law_respects_the_limits_and_wraps_the_angle():
    law, s = _law(gain=100.0)
    nu = law.twist(s + [0.5, 0.3])
    assert np.all(np.abs(nu) < law.config.nu_max)
    # A half turn is the same orientation for the second moments.
    center = s.mean(axis=0)
    turned = 2 * center - s
    assert law.twist(turned)[5] == pytest.approx(0.0, abs=1e-9)


def test_bad_configuration_and_goal_are_named():
    with pytest.raises(ValueError, match="gain"):
        MomentsIbvsConfig(gain=0.0)
    with pytest.raises(ValueError, match="nu_max"):
        MomentsIbvsConfig(nu_max=[1.0, 1.0])
    with pytest.raises(ValueError, match="desired_features"):
        MomentsIbvs(MomentsIbvsConfig(), [0, 0, np.nan, 0], 10.0, 0.1)
    with pytest.raises(ValueError, match="desired_depth"):
        MomentsIbvs(MomentsIbvsConfig(), [0, 0, 1, 0], -1.0, 0.1)


@pytest.mark.parametrize("status", [FeatureStatus.PARTIAL, FeatureStatus.LOST])
def test_system_ports_and_lost_target(status):
    law, s = _law()
    builder = DiagramBuilder()
    system = builder.AddSystem(MomentsIbvsSystem(law, 4, StateBarrierParams()))
    vertices = builder.AddSystem(ConstantVectorSource((s + [0.05, 0]).reshape(-1)))
    code = builder.AddSystem(ConstantVectorSource([float(status)]))
    builder.Connect(vertices.get_output_port(), system.GetInputPort("vertices"))
    builder.Connect(code.get_output_port(), system.GetInputPort("status"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.06)
    context = system.GetMyContextFromRoot(simulator.get_context())
    twist = system.GetOutputPort("camera_twist").Eval(context)
    stats = system.GetOutputPort("stats").Eval(context)
    heading = system.GetOutputPort("heading_command").Eval(context)
    assert stats.shape == (len(STATS_FIELDS),) and heading.shape == (4,)
    if status == FeatureStatus.LOST:
        np.testing.assert_array_equal(twist, 0.0)
        assert stats[STATS_FIELDS.index("fallback")] == Fallback.HOVER
    else:
        np.testing.assert_allclose(twist, law.twist(s + [0.05, 0]))
        assert stats[STATS_FIELDS.index("success")] == 1.0
        # Image right is the drone's right: vy_H = -vx_C.
        assert heading[1] == pytest.approx(-twist[0])
