"""The target's own image motion: the paper's raw estimate, and a filter.

The paper's eq. (velocity_errors_ekf) estimates the target-motion term
``ds/dt`` of the feature dynamics as the finite-differenced vertex mean
minus the motion the camera caused::

    [xbar_dot, ybar_dot] = (sbar(t) - sbar(t - dt)) / dt - L_hat nu_hat

with ``L_hat`` the mean of the vertices' interaction matrices
(model/interaction.py; rows 1-2 of g) and ``nu_hat`` the camera's twist.
The same centroid motion is given to every vertex, as the paper does.

:func:`raw_target_motion` is the formula; :class:`RawTargetMotion` holds
the previous polygon between frames. The paper itself suggests "an
advanced target motion estimation module" in place of the raw difference:
:class:`FilteredTargetMotion` is a Kalman filter of the contour's own
motion from the centroid's positions, with the motion the camera caused
(through the vertex motion map of a window-cut polygon) as a known input.
Both have the same ``reset`` / ``interrupt`` / ``update`` interface, and
:class:`TargetMotionConfig` picks one.
"""

import copy
import dataclasses
import math

import numpy as np

from model._validation import require
from model.fast_polygon import fast_point_flow

__all__ = [
    "image_flow",
    "raw_target_motion",
    "centroid_response",
    "uniform_material_motion",
    "RawTargetMotion",
    "TargetMotionConfig",
    "FilteredTargetMotion",
    "NoTargetMotion",
    "make_target_motion",
]


def image_flow(s, Z, nu):
    """The image velocities ``L(s_j, Z) nu`` the camera's twist causes.

    Args:
        s: ``(N, 2)`` normalized image points.
        Z: their common depth [m], positive.
        nu: ``(6,)`` camera twist ``[vx, vy, vz, wx, wy, wz]`` [m/s, rad/s].

    Returns:
        ``(N, 2)`` image velocities of the points [1/s]: ``(L nu).reshape(-1,
        2)`` with ``L = model.interaction.stacked_interaction_matrix(s, Z)``,
        by its float fast path ``model.fast_polygon.fast_point_flow``.
    """
    return fast_point_flow(np.asarray(s, dtype=float), Z, nu)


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
    # The mean over the vertices as numpy's mean computes it: sum, divide.
    blocks = np.add.reduce(K.reshape(num_vertices, 2, num_vertices, 2), axis=2)
    return np.add.reduce(blocks, axis=0) / num_vertices


def uniform_material_motion(centroid_velocity, motion_map, num_vertices: int):
    """The ``(2N,)`` per-vertex ``ds/dt``: the uniform material velocity of
    the contour that moves the centroid at ``centroid_velocity``, in the
    least-squares sense (a direction that does not move the centroid, such
    as along a coast the window cuts, gets none).

    Without a motion map ``M`` is the identity and the velocity is the
    centroid's (the least-squares solution, without the solver)."""
    velocity = np.asarray(centroid_velocity, float)
    if motion_map is None:
        out = np.empty((num_vertices, 2))
        out[:] = velocity
        return out.reshape(-1)  # np.tile(velocity, num_vertices)
    M = centroid_response(motion_map, num_vertices)
    out = np.empty((num_vertices, 2))
    out[:] = np.linalg.lstsq(M, velocity, rcond=0.1)[0]
    return out.reshape(-1)  # np.tile(m, num_vertices)


@dataclasses.dataclass(frozen=True)
class _Polygon:
    """One frame's polygon, as the estimators remember it."""

    vertices: np.ndarray  # (N, 2) [normalized]
    depth: float  # [m]
    time: float  # [s]
    motion_map: np.ndarray | None  # (2N, 2N), or None for material points


class _PolygonPairEstimator:
    """The estimators' shared memory and ``reset`` / ``interrupt`` /
    ``update`` interface.

    Each frame's polygon is kept; a polygon that follows the previous one
    with the same reference vertices and a later time makes a pair, and the
    subclass's :meth:`_pair` updates the estimate from it. Any other
    polygon (the first, the first after :meth:`interrupt`, a re-anchored
    one, or one whose time has not advanced) goes to :meth:`_start`
    instead. Before any update the estimate is zero.

    Args:
        num_vertices: ``N``.
    """

    # The attributes changed in place; the others (the configuration, the
    # estimate and the kept polygon) are only ever replaced whole, so a copy
    # shares them. A subclass names its own.
    _CHANGED_IN_PLACE: tuple[str, ...] = ()

    def __init__(self, num_vertices: int):
        self.num_vertices = int(num_vertices)
        self.reset()

    def __deepcopy__(self, memo):
        """A copy that goes on apart from the original (Drake clones the
        extractor's state at every update; see :data:`_CHANGED_IN_PLACE`)."""
        clone = object.__new__(type(self))  # copy.copy, without reduce
        clone.__dict__.update(self.__dict__)
        for name in self._CHANGED_IN_PLACE:
            setattr(clone, name, copy.deepcopy(getattr(self, name), memo))
        return clone

    def reset(self):
        """Forgets every polygon; the estimate is zero."""
        self.estimate = np.zeros(2 * self.num_vertices)
        self._previous = None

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
            ``(2N,)`` the estimate ``ds/dt`` [1/s].
        """
        polygon = _Polygon(np.asarray(vertices, dtype=float), depth, time, motion_map)
        previous, self._previous = self._previous, polygon
        if previous is None or reanchored or not time > previous.time:
            self._start(polygon)
        else:
            self.estimate = self._pair(previous, polygon, camera_twist)
        return self.estimate

    def _start(self, polygon: _Polygon):
        """A polygon that starts a new pair; the estimate is held."""

    def _pair(self, previous: _Polygon, polygon: _Polygon, camera_twist):
        """The new ``(2N,)`` estimate from two consecutive polygons."""
        raise NotImplementedError


class RawTargetMotion(_PolygonPairEstimator):
    """The paper's raw target-motion estimate, with its memory.

    The estimate is updated between two consecutive polygons with the same
    reference vertices and held otherwise: after :meth:`interrupt` (a frame
    without features), on a re-anchored polygon and when time has not
    advanced. Before any update it is zero. :meth:`update` returns the
    centroid's motion for every vertex.

    Args:
        num_vertices: ``N``.
    """

    def _pair(self, previous: _Polygon, polygon: _Polygon, camera_twist):
        rate = raw_target_motion(
            polygon.vertices,
            previous.vertices,
            polygon.time - previous.time,
            polygon.depth,
            previous.depth,
            camera_twist,
            polygon.motion_map,
        )
        return uniform_material_motion(rate, polygon.motion_map, self.num_vertices)


ESTIMATORS = ("filtered", "raw", "none")


@dataclasses.dataclass
class TargetMotionConfig:
    """Which estimate of the target's own motion the extractor reports,
    and the filter's noise model.

    Raises ``ValueError`` naming the field for an invalid value.
    """

    # "filtered" (FilteredTargetMotion), "raw" (the paper's eq.
    # velocity_errors_ekf) or "none" (zero).
    estimator: str = "filtered"
    # Standard deviation of the measured vertex mean [normalized].
    position_noise: float = 0.002
    # Spectral density of the centroid's motion the model does not explain
    # (outline changes, model error) [normalized^2/s].
    model_noise: float = 1e-4
    # Spectral density of the target motion's rate of change (the
    # acceleration's random walk) [normalized^2/s^5].
    acceleration_noise: float = 0.02
    # Time constant with which the motion estimate forgets (a Gauss-Markov
    # velocity and acceleration), so that what is never observed stays
    # bounded [s].
    correlation_time: float = 20.0

    def __post_init__(self):
        owner = "TargetMotionConfig"
        require(
            self.estimator in ESTIMATORS,
            owner,
            "estimator",
            self.estimator,
            f"one of {ESTIMATORS}",
        )
        for name in (
            "position_noise",
            "model_noise",
            "acceleration_noise",
            "correlation_time",
        ):
            value = getattr(self, name)
            require(
                isinstance(value, int | float) and math.isfinite(value) and value > 0,
                owner,
                name,
                value,
                "positive and finite",
            )


class FilteredTargetMotion(_PolygonPairEstimator):
    """A Kalman filter of the target's own image motion.

    The filter runs on the image-plane velocity of the paper's eq.
    (velocity_errors_ekf): the state is the vertex mean ``p`` (2), the
    centroid's own velocity ``d`` (2: what the target's motion, not the
    camera's, does to it) and its rate ``r`` (2). Between frames, over
    ``dt``::

        p' = p + dt (c + d) + dt^2 / 2 r,   d' = d + dt r,   r' = r,

    with ``c`` the centroid's velocity the camera's twist causes (the mean
    of ``K L(s) nu``, ``K`` the vertex motion map of a window-cut polygon);
    ``d`` and ``r`` forget with the correlation time. The measurement is the
    vertex mean. The estimate handed on is the contour's uniform material
    velocity that moves the centroid at ``d``
    (:func:`uniform_material_motion`). A frame without features, or a
    polygon whose reference vertices were re-chosen, restarts ``p`` at the
    next measurement and keeps ``d`` and ``r``. :meth:`update` returns the
    contour's uniform material velocity for every vertex.

    Args:
        num_vertices: ``N``.
        config: the noise model.
    """

    # The state and covariance are replaced whole at every update and
    # restart, never changed in place: a copy shares them.
    _CHANGED_IN_PLACE = ()

    def __init__(self, num_vertices: int, config: TargetMotionConfig | None = None):
        self.config = dataclasses.replace(config or TargetMotionConfig())
        super().__init__(num_vertices)

    def reset(self):
        """Forgets everything; the estimate is zero."""
        super().reset()
        # The x and y axes are independent and share one covariance: the
        # state is held per axis, rows [p, d, r] of (3, 2), and the
        # covariance of one axis as the 3 x 3 P3 (the 6-state covariance is
        # P3 kron I2).
        self._x = np.zeros((3, 2))
        self._P3 = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]

    @property
    def centroid_velocity(self) -> np.ndarray:
        """The filtered ``d``, the centroid's own velocity [1/s]."""
        return self._x[1].copy()

    @staticmethod
    def _mean(polygon: _Polygon):
        vertices = polygon.vertices
        # The mean, bit for bit (np.add.reduce: ndarray.sum, no wrapper).
        return np.add.reduce(vertices, axis=0) / vertices.shape[0]

    def _start(self, polygon: _Polygon):
        """Restarts ``p`` at the polygon's vertex mean (a new state and
        covariance, the old ones left as they were: a copy shares them)."""
        x = self._x.copy()
        x[0] = self._mean(polygon)
        self._x = x
        (_, _, _), (_, P11, P12), (_, P21, P22) = self._P3
        self._P3 = [
            [self.config.position_noise**2, 0.0, 0.0],
            [0.0, P11, P12],
            [0.0, P21, P22],
        ]

    def _pair(self, previous: _Polygon, polygon: _Polygon, camera_twist):
        config = self.config
        dt = polygon.time - previous.time
        N = self.num_vertices
        # The camera's part, at the previous polygon.
        cx = cy = 0.0
        if camera_twist is not None:
            flow = image_flow(previous.vertices, previous.depth, camera_twist)
            flow = flow.reshape(-1)
            if previous.motion_map is not None:
                flow = np.asarray(previous.motion_map) @ flow
            # The mean, as numpy's mean computes it: sum, divide.
            cx, cy = (np.add.reduce(flow.reshape(N, 2), axis=0) / N).tolist()
        decay = math.exp(-dt / config.correlation_time)
        # F3 = [[1, dt, dt^2/2], [0, decay, dt decay], [0, 0, decay]] and
        # Q3 = diag(model_noise dt, [[q dt^3/3, q dt^2/2], [q dt^2/2, q dt]]).
        f01, f02, f12 = dt, 0.5 * dt * dt, dt * decay
        q = config.acceleration_noise
        (px, py), (dx, dy), (rx, ry) = self._x.tolist()
        # The prediction x = F3 [p, d, r] + [dt c, 0, 0], per axis.
        x0x = px + f01 * dx + f02 * rx + dt * cx
        x0y = py + f01 * dy + f02 * ry + dt * cy
        x1x, x1y = decay * dx + f12 * rx, decay * dy + f12 * ry
        x2x, x2y = decay * rx, decay * ry
        # P = F3 P3 F3^T + Q3.
        (a00, a01, a02), (_, a11, a12), (_, _, a22) = self._P3
        b00 = a00 + f01 * a01 + f02 * a02
        b01 = a01 + f01 * a11 + f02 * a12
        b02 = a02 + f01 * a12 + f02 * a22
        b11, b12, b22 = decay * a11 + f12 * a12, decay * a12 + f12 * a22, decay * a22
        P00 = b00 + f01 * b01 + f02 * b02 + config.model_noise * dt
        P01 = decay * b01 + f12 * b02
        P02 = decay * b02
        P11 = decay * b11 + f12 * b12 + q * dt**3 / 3.0
        P12 = decay * b12 + q * dt**2 / 2.0
        P22 = decay * b22 + q * dt
        # Measurement of the vertex mean: gain P[:, 0] / S.
        S = P00 + config.position_noise**2
        g0, g1, g2 = P00 / S, P01 / S, P02 / S
        mean_x, mean_y = self._mean(polygon).tolist()
        ix, iy = mean_x - x0x, mean_y - x0y  # the innovation
        self._x = np.array(
            [
                [x0x + g0 * ix, x0y + g0 * iy],
                [x1x + g1 * ix, x1y + g1 * iy],
                [x2x + g2 * ix, x2y + g2 * iy],
            ]
        )
        self._P3 = [
            [P00 - g0 * P00, P01 - g0 * P01, P02 - g0 * P02],
            [P01 - g0 * P01, P11 - g1 * P01, P12 - g1 * P02],
            [P02 - g0 * P02, P12 - g1 * P02, P22 - g2 * P02],
        ]
        return uniform_material_motion(self._x[1], polygon.motion_map, N)


class NoTargetMotion(RawTargetMotion):
    """No estimate: the target's own motion is taken as zero."""

    def update(self, *args, **kwargs):
        """Ignores the polygon; returns the zero estimate."""
        return self.estimate


def make_target_motion(num_vertices: int, config: TargetMotionConfig):
    """The estimator that ``config.estimator`` names."""
    if config.estimator == "filtered":
        return FilteredTargetMotion(num_vertices, config)
    if config.estimator == "raw":
        return RawTargetMotion(num_vertices)
    return NoTargetMotion(num_vertices)
