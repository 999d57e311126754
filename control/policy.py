"""The controller's policy around its solver: warm start and fallback.

Reliability rules (docs/design.md): a solve that fails, raises, hits its
caps, or returns a non-finite or out-of-bounds plan is a failure whatever
the solver says. The controller then applies the shifted previous plan,
and after ``max_consecutive_failures`` of those a zero (hover) twist, and
forgets its warm start. :class:`PlanMemory` keeps that memory between
control steps.
"""

import numpy as np

__all__ = ["PlanMemory"]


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
