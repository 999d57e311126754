"""The NMPC's actuation lag starts from the measured twist less the
feed-forward: the lag acts on the command, and the feed-forward (the
coastline's forward flight) is added to the command downstream."""

import numpy as np
import pytest
from conftest import square

from control.config import MpcConfig
from control.mpc import VisualServoMpc
from model.polygon import polygon_state

FEED_FORWARD = np.array([0.0, -1.5, 0.0, 0.0, 0.0, 0.0])
X_DESIRED = np.array([0.0, 0.0, np.log(0.16), 0.1])


def _solve(measured, feed_forward=FEED_FORWARD, time_constant=0.3):
    s = square((0.05, -0.04), 0.2, 0.15)
    mpc = VisualServoMpc(MpcConfig(solver="rti", actuation_time_constant=time_constant))
    nu, stats = mpc.solve(
        s,
        8.0,
        X_DESIRED,
        x_tilde=polygon_state(s),
        measured_twist=measured,
        feed_forward=feed_forward,
    )
    assert stats.status == "solved"
    return nu


def test_a_vehicle_at_the_feed_forward_has_no_command_to_lag_from():
    # A fresh controller without a measurement starts the lag from the
    # command applied last, zero. A vehicle measured flying at exactly the
    # feed-forward is the same vehicle: the same twist, to the bit.
    np.testing.assert_array_equal(_solve(FEED_FORWARD), _solve(None))


def test_the_measured_twist_still_moves_the_plan():
    # Less the feed-forward, what the vehicle does beyond it is the lag's
    # start, and changes the plan.
    extra = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.abs(_solve(FEED_FORWARD + extra) - _solve(FEED_FORWARD)).max() > 1e-3


@pytest.mark.parametrize("measured", [FEED_FORWARD, None])
def test_without_a_lag_the_measured_twist_does_not_matter(measured):
    np.testing.assert_array_equal(
        _solve(measured, time_constant=0.0), _solve(None, time_constant=0.0)
    )
