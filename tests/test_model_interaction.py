"""The point interaction matrix against the standard formula."""

import numpy as np
import pytest

from model.interaction import point_interaction_matrix, stacked_interaction_matrix


def test_point_matrix_matches_hand_computed_values():
    # x = 0.2, y = -0.1, Z = 2: computed by hand from Chaumette and
    # Hutchinson (2006), eq. (11).
    expected = np.array(
        [
            [-0.5, 0.0, 0.1, -0.02, -1.04, -0.1],
            [0.0, -0.5, -0.05, 1.01, 0.02, -0.2],
        ]
    )
    np.testing.assert_allclose(
        point_interaction_matrix(0.2, -0.1, 2.0), expected, atol=1e-15
    )


def test_stacked_matrix_interleaves_point_rows(rng):
    s = rng.uniform(-1, 1, (5, 2))
    L = stacked_interaction_matrix(s, 3.0)
    assert L.shape == (10, 6)
    for j, (x, y) in enumerate(s):
        np.testing.assert_allclose(
            L[2 * j : 2 * j + 2], point_interaction_matrix(x, y, 3.0)
        )


def test_stacked_matrix_accepts_per_point_depths(rng):
    s = rng.uniform(-1, 1, (3, 2))
    Z = np.array([1.0, 2.0, 4.0])
    L = stacked_interaction_matrix(s, Z)
    np.testing.assert_allclose(L[0::2, 0], -1.0 / Z)


def test_matrix_predicts_the_motion_of_a_projected_point(rng):
    # A world point seen by a moving camera: finite-differenced projection.
    P = np.array([0.3, -0.2, 2.5])
    nu = rng.normal(size=6) * 0.3
    h = 1e-6

    def project(t):
        # Camera moves with twist nu: in C the point moves by -v - w x P.
        v, w = nu[:3], nu[3:]
        P_t = P + t * (-v - np.cross(w, P))
        return P_t[:2] / P_t[2]

    s_dot = (project(h) - project(-h)) / (2 * h)
    L = point_interaction_matrix(P[0] / P[2], P[1] / P[2], P[2])
    np.testing.assert_allclose(L @ nu, s_dot, atol=1e-8)


@pytest.mark.parametrize("Z", [0.0, -1.0, np.nan, np.inf])
def test_bad_depth_is_rejected(Z):
    with pytest.raises(ValueError, match="Z"):
        stacked_interaction_matrix(np.zeros((3, 2)), Z)


def test_bad_points_are_rejected():
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        stacked_interaction_matrix(np.zeros((3, 3)), 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        stacked_interaction_matrix(np.array([[0.0, np.nan]]), 1.0)
