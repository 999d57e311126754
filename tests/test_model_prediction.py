"""The coupled Euler prediction model."""

import numpy as np
import pytest
from conftest import random_polygon

from model.interaction import stacked_interaction_matrix
from model.polygon import polygon_state
from model.prediction import euler_step, rollout


def test_step_moves_vertices_and_state_consistently(rng):
    s = random_polygon(rng, 8)
    x = polygon_state(s)
    nu = np.array([0.2, -0.1, 0.05, 0.02, -0.03, 0.1])
    ds_dt = np.tile([0.01, -0.02], (8, 1))
    dt = 1e-4
    s_next, x_next = euler_step(s, x, nu, 3.0, dt, ds_dt)
    expected_s = (
        s + ((stacked_interaction_matrix(s, 3.0) @ nu).reshape(8, 2) + ds_dt) * dt
    )
    np.testing.assert_allclose(s_next, expected_s)
    # For a small step the propagated state is the state of the new vertices.
    np.testing.assert_allclose(x_next, polygon_state(s_next), atol=1e-7)


def test_rollout_shapes_and_first_step(rng):
    s = random_polygon(rng, 5)
    x = polygon_state(s)
    nus = rng.normal(size=(10, 6)) * 0.1
    s_traj, x_traj = rollout(s, x, nus, 2.0, 0.05)
    assert s_traj.shape == (11, 5, 2) and x_traj.shape == (11, 4)
    s1, x1 = euler_step(s, x, nus[0], 2.0, 0.05)
    np.testing.assert_allclose(s_traj[1], s1)
    np.testing.assert_allclose(x_traj[1], x1)
    _, x_paper = rollout(s, x, nus, 2.0, 0.05, g_form="paper")
    assert not np.allclose(x_paper[-1, 2], x_traj[-1, 2])
    np.testing.assert_allclose(x_paper[:, [0, 1, 3]], x_traj[:, [0, 1, 3]])


def test_bad_arguments_are_rejected(rng):
    s = random_polygon(rng, 5)
    x = polygon_state(s)
    with pytest.raises(ValueError, match="dt"):
        euler_step(s, x, np.zeros(6), 2.0, 0.0)
    with pytest.raises(ValueError, match="g_form"):
        euler_step(s, x, np.zeros(6), 2.0, 0.1, g_form="printed")
    with pytest.raises(ValueError, match="nus"):
        rollout(s, x, np.zeros((3, 4)), 2.0, 0.1)
