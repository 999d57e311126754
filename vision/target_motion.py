"""The target's own image motion: the paper's raw estimate.

The paper's eq. (velocity_errors_ekf) estimates the target-motion term
``ds/dt`` of the feature dynamics as the finite-differenced vertex mean
minus the motion the camera caused::

    [xbar_dot, ybar_dot] = (sbar(t) - sbar(t - dt)) / dt - L_hat nu_hat

with ``L_hat`` the mean of the vertices' interaction matrices
(model/interaction.py; rows 1-2 of g) and ``nu_hat`` the camera's twist.
The same centroid motion is given to every vertex, as the paper does.

:func:`raw_target_motion` is the formula; :class:`RawTargetMotion` holds
the previous polygon between frames. The paper itself suggests a proper
estimator in place of the raw difference: one belongs beside these, with
the same ``reset`` / ``interrupt`` / ``update`` interface.
"""

import numpy as np

from model.interaction import stacked_interaction_matrix

__all__ = [
    "image_flow",
    "raw_target_motion",
    "centroid_response",
    "uniform_material_motion",
    "RawTargetMotion",
]


def image_flow(s, Z, nu):
    """The image velocities ``L(s_j, Z) nu`` the camera's twist causes.

    Args:
        s: ``(N, 2)`` normalized image points.
        Z: their common depth [m], positive.
        nu: ``(6,)`` camera twist ``[vx, vy, vz, wx, wy, wz]`` [m/s, rad/s].

    Returns:
        ``(N, 2)`` image velocities of the points [1/s].
    """
    return (stacked_interaction_matrix(s, Z) @ np.asarray(nu, dtype=float)).reshape(
        -1, 2
    )


def raw_target_motion(
    vertices,
    previous_vertices,
    dt,
    depth,
    previous_depth,
    camera_twist=None,
    motion_map=None,
):
    """Eq. (velocity_errors_ekf): the centroid's rate minus ``L_hat nu_hat``.

    ``L_hat nu_hat`` is the mean image velocity the camera's twist gives
    the vertices at the midpoint of the two polygons and depths; for a
    polygon the window cuts, the velocity of its vertices
    (``model.clipped_region``: ``K L nu``).

    Args:
        vertices: ``(N, 2)`` vertices at ``t`` [normalized].
        previous_vertices: ``(N, 2)`` vertices at ``t - dt`` [normalized].
        dt: the interval between the two polygons [s], positive.
        depth, previous_depth: the vertices' depth at ``t`` and ``t - dt``
            [m], positive.
        camera_twist: ``(6,)`` the camera's twist over the interval [m/s,
            rad/s]; None for none removed.
        motion_map: the ``(2N, 2N)`` vertex motion map, or None.

    Returns:
        ``(2,)`` the centroid's own image velocity [1/s].

    Raises:
        ValueError: if ``dt`` is not positive and finite.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    vertices = np.asarray(vertices, dtype=float)
    previous_vertices = np.asarray(previous_vertices, dtype=float)
    N = vertices.shape[0]
    rate = (np.sum(vertices, axis=0) - np.sum(previous_vertices, axis=0)) / (N * dt)
    if camera_twist is None:
        return rate
    flow = image_flow(
        0.5 * (vertices + previous_vertices),
        0.5 * (depth + previous_depth),
        camera_twist,
    )
    if motion_map is not None:
        flow = (np.asarray(motion_map, dtype=float) @ flow.reshape(-1)).reshape(N, 2)
    return rate - np.mean(flow, axis=0)


def centroid_response(motion_map, num_vertices: int):
    """``M``: the ``(2, 2)`` centroid velocity that a uniform material
    velocity ``m`` of the contour gives the polygon, ``mean(K tile(m))``
    (the identity without a motion map)."""
    if motion_map is None:
        return np.eye(2)
    K = np.asarray(motion_map, dtype=float)
    return K.reshape(num_vertices, 2, num_vertices, 2).sum(axis=2).mean(axis=0)


def uniform_material_motion(centroid_velocity, motion_map, num_vertices: int):
    """The ``(2N,)`` per-vertex ``ds/dt``: the uniform material velocity of
    the contour that moves the centroid at ``centroid_velocity``, in the
    least-squares sense (a direction that does not move the centroid, such
    as along a coast the window cuts, gets none)."""
    M = centroid_response(motion_map, num_vertices)
    m = np.linalg.lstsq(M, np.asarray(centroid_velocity, float), rcond=1e-3)[0]
    return np.tile(m, num_vertices)


class RawTargetMotion:
    """The paper's raw target-motion estimate, with its memory.

    The estimate is updated between two consecutive polygons with the same
    reference vertices and held otherwise: after :meth:`interrupt` (a frame
    without features), on a re-anchored polygon and when time has not
    advanced. Before any update it is zero.

    Args:
        num_vertices: ``N``.
    """

    def __init__(self, num_vertices: int):
        self.num_vertices = int(num_vertices)
        self.reset()

    def reset(self):
        """Forgets every polygon; the estimate is zero."""
        self.estimate = np.zeros(2 * self.num_vertices)
        self._previous = None  # (vertices, depth, time)

    def interrupt(self):
        """A frame without features: the next polygon starts a new pair."""
        self._previous = None

    def update(
        self,
        vertices,
        depth,
        time,
        camera_twist=None,
        reanchored=False,
        motion_map=None,
    ):
        """Takes the polygon of a new frame.

        Args:
            vertices: ``(N, 2)`` vertices [normalized].
            depth: their depth [m], positive.
            time: when the image was taken [s].
            camera_twist: ``(6,)`` the camera's twist since the previous
                frame [m/s, rad/s]; None for none removed.
            reanchored: the reference vertices were re-chosen on this frame.
            motion_map: the ``(2N, 2N)`` vertex motion map of a polygon the
                window cuts, or None.

        Returns:
            ``(2N,)`` the estimate ``ds/dt``, the centroid's motion for every
            vertex [1/s].
        """
        previous = self._previous
        if previous is not None and not reanchored and time > previous[2]:
            rate = raw_target_motion(
                vertices,
                previous[0],
                time - previous[2],
                depth,
                previous[1],
                camera_twist,
                motion_map,
            )
            self.estimate = uniform_material_motion(rate, motion_map, self.num_vertices)
        self._previous = (vertices, depth, time)
        return self.estimate
