"""The twist the NMPC's R term weighs departures from (``twist_reference``).

The paper's is zero. With ``MpcConfig.twist_reference = "target_motion"``
it is the least-R-norm command under which the centroid holds still
against the estimated target motion: a chasing controller then pays for
departing from the chase, not for the chase itself.
"""

import numpy as np

from model.fast_prediction import vertex_rollout

__all__ = ["holding_command"]

# The probe of each free twist component [m/s, rad/s]: the centroid's
# velocity is affine in the twist to first order over one step.
PROBE = 0.1


def holding_command(data, free, R, nu_max, dt):
    """The least-R-norm command ``U`` with ``G (U + ff) = -d``.

    ``G`` is the centroid's velocity per free twist component and ``d`` its
    velocity from the target's motion alone, each from one rollout step of
    the OCP's model.

    Args:
        data: the step's ``control.ocp_data.OcpData`` (vertices, depth, target
            motion, motion map, feed-forward).
        free: the free twist components' indices (``dof`` of them).
        R: ``(dof,)`` the diagonal of R; nu_max: ``(dof,)`` their limits.
        dt: the prediction step [s].

    Returns:
        ``(dof,)``, clipped to half the limits; zero where the rollout or
        the solve fails.
    """
    dof = len(free)
    twists = np.zeros((dof + 1, 6))
    twists[1:, free] = PROBE * np.eye(dof)
    if data.feed_forward is not None:
        twists += data.feed_forward
    try:
        means = [
            vertex_rollout(
                data.vertices,
                twist[None, :],
                data.depth,
                dt,
                data.target_motion,
                data.motion_map,
            )[1].mean(axis=0)
            for twist in twists
        ]
    except ValueError:
        return np.zeros(dof)
    start = data.vertices.mean(axis=0)
    drift = (means[0] - start) / dt
    G = (np.array(means[1:]) - means[0]).T / (PROBE * dt)
    R_inverse = 1.0 / R
    GRG = (G * R_inverse) @ G.T
    try:
        command = R_inverse * (G.T @ np.linalg.solve(GRG, -drift))
    except np.linalg.LinAlgError:
        return np.zeros(dof)
    if not np.all(np.isfinite(command)):
        return np.zeros(dof)
    return np.clip(command, -0.5 * nu_max, 0.5 * nu_max)
