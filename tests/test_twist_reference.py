"""The twist R weighs against (MpcConfig.twist_reference)."""

import numpy as np
import pytest
from conftest import square

from control.config import MpcConfig
from control.mpc import VisualServoMpc
from model.polygon import polygon_state
from model.prediction import euler_step

X_DESIRED = polygon_state(square([0.0, 0.0], 0.3, 0.0))
DEPTH = 8.0
# A target drifting steadily across the image [1/s]: following it takes
# about 0.4 m/s at this depth.
DRIFT = np.tile([0.02, -0.05], (4, 1))


def _steady_error(twist_reference):
    """The centroid's error after 12 s of a kinematic closed loop on the
    true model (model.prediction) with the paper's weights."""
    mpc = VisualServoMpc(MpcConfig(solver="rti", twist_reference=twist_reference))
    s, dt = square((0.1, -0.1), 0.3, 0.0), mpc.config.dt
    for _ in range(round(12.0 / dt)):
        nu, stats = mpc.solve(s, DEPTH, X_DESIRED, DRIFT)
        assert stats.success
        for _ in range(10):
            s, _ = euler_step(s, np.zeros(4), nu, DEPTH, dt / 10, DRIFT)
    return np.abs(polygon_state(s)[:2] - X_DESIRED[:2]), nu


def test_a_drifting_target_is_followed_without_the_offset():
    offset, nu_zero = _steady_error("zero")
    # The paper's R on the twist itself leaves the tracker behind the
    # target (the R-weighted tracking twist balances a steady error).
    assert offset.max() > 0.02
    error, nu = _steady_error("target_motion")
    assert error.max() < 0.05 * offset.max()
    # Both follow the target: the twist that cancels its drift.
    np.testing.assert_allclose(nu[:2], DEPTH * DRIFT[0], rtol=0.05)


def test_the_reference_holds_the_centroid_still_under_the_true_model():
    mpc = VisualServoMpc(MpcConfig(twist_reference="target_motion"))
    ocp = mpc._ocp
    s = square((0.2, -0.15), 0.25, 0.3)
    data = ocp.make_data(s, DEPTH, X_DESIRED, DRIFT)
    data.state = polygon_state(s)
    command = ocp._twist_reference(data)
    twist = np.zeros(6)
    twist[ocp.free] = command
    h = 1e-4
    moved, _ = euler_step(s, np.zeros(4), twist, DEPTH, h, DRIFT)
    velocity = (moved.mean(axis=0) - s.mean(axis=0)) / h
    np.testing.assert_allclose(velocity, 0.0, atol=1e-9)
    # Without a target motion, or with the paper's choice, it is zero.
    assert not np.any(ocp._twist_reference(ocp.make_data(s, DEPTH, X_DESIRED)))
    paper = VisualServoMpc(MpcConfig())._ocp
    assert not np.any(paper._twist_reference(paper.make_data(s, DEPTH, X_DESIRED)))


def test_an_unknown_twist_reference_is_refused():
    with pytest.raises(ValueError, match="twist_reference.*'hover'"):
        MpcConfig(twist_reference="hover")
