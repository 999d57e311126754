"""The controller's policy around its solver: warm start, fallback and
the search for a target out of view.

Reliability rules (docs/design.md): a solve that fails, raises, hits its
caps, or returns a non-finite or out-of-bounds plan is a failure whatever
the solver says. The controller then applies the shifted previous plan,
and after ``max_consecutive_failures`` of those a zero (hover) twist, and
forgets its warm start. :class:`PlanMemory` keeps that memory between
control steps. With no target in view at all, a controller hovers (the
paper) or, given a :class:`SearchConfig` speed, searches for it
(:class:`TargetSearch`).
"""

import dataclasses
import math

import numpy as np

from model._validation import require

__all__ = ["PlanMemory", "SearchConfig", "TargetSearch"]


@dataclasses.dataclass
class SearchConfig:
    """What a controller does while no target is in view.

    ``speed`` 0 hovers, as the paper's controller does. A positive speed
    moves the camera in its image plane, at that speed, towards where the
    target was last seen (the direction of its image centroid then) or, if
    it was never seen, towards the side of the image where the desired
    view has it (the coastline's sea), until it is back in view.
    """

    speed: float = 0.0  # [m/s]

    def __post_init__(self):
        require(
            isinstance(self.speed, int | float)
            and math.isfinite(self.speed)
            and 0 <= self.speed <= 5,
            "SearchConfig",
            "speed",
            self.speed,
            "in [0, 5] m/s",
        )


class TargetSearch:
    """The search twist of :class:`SearchConfig` for one desired view.

    Args:
        config: the speed.
        desired_xy: the desired view's image centroid [normalized].
    """

    # A centroid nearer the image centre than this gives no direction.
    MIN_OFFSET = 0.05  # [normalized]

    def __init__(self, config: SearchConfig, desired_xy):
        self.config = config
        self.desired_xy = np.asarray(desired_xy, dtype=float).reshape(2)

    def twist(self, last_seen_xy=None):
        """``(6,)`` the level camera twist towards the target, or None (no
        direction, or speed 0: hover)."""
        if self.config.speed <= 0:
            return None
        for where in (last_seen_xy, self.desired_xy):
            if where is None:
                continue
            where = np.asarray(where, dtype=float)
            distance = float(np.linalg.norm(where))
            if np.all(np.isfinite(where)) and distance > self.MIN_OFFSET:
                nu = np.zeros(6)
                nu[:2] = self.config.speed * where / distance
                return nu
        return None


class PlanMemory:
    """The last good plan, its age and the failures since.

    Args:
        horizon: n [steps]; dof: free twist components per step.
        max_consecutive_failures: shifted-plan fallbacks before hover.
    """

    def __init__(self, horizon: int, dof: int, max_consecutive_failures: int):
        self._horizon, self._dof = horizon, dof
        self._max_failures = max_consecutive_failures
        self.reset()

    def reset(self):
        """Forgets the plan, the failure count and the applied twist."""
        self._plan = None  # last good (n, dof) plan of free components
        self._age = 0  # control steps since it was computed
        self.failures = 0
        # (dof,) free components of the twist applied last.
        self.applied = np.zeros(self._dof)

    def step(self):
        """Marks the start of a control step (the plan ages by one)."""
        self._age += 1

    def accept(self, plan):
        """Keeps a fresh solution as the warm start."""
        self._plan, self._age, self.failures = plan, 0, 0

    def zero(self):
        """The ``(n, dof)`` hover plan."""
        return np.zeros((self._horizon, self._dof))

    def shifted(self):
        """The last plan shifted to now (its last twist repeated), or None
        when there is none or it is older than the horizon."""
        if self._plan is None or self._age >= self._horizon:
            return None
        age = self._age
        return np.vstack([self._plan[age:], np.repeat(self._plan[-1:], age, axis=0)])

    def fail(self):
        """Counts a failure; returns the shifted plan while fallbacks are
        allowed, else None (hover)."""
        self.failures += 1
        shifted = self.shifted()
        if shifted is None or self.failures > self._max_failures:
            return None
        return shifted
