"""Seeded fault processes, and the solver's fault injector.

:class:`SeededFaultProcess` says which events of a counted sequence (the
camera's frames, the controller's solves) a rate-based fault hits. Bursts
start independently at each event with probability ``q`` and hit
``burst_length`` consecutive events; overlapping bursts merge, so an event
is hit when a burst started at it or at one of the ``burst_length - 1``
events before it::

    P(hit) = 1 - (1 - q)^burst_length = rate,
    q = 1 - (1 - rate)^(1 / burst_length).

The start draws are counter-based: the draws of events ``[1024 b, 1024 (b
+ 1))`` are the uniforms of ``numpy.random.default_rng([seed, stream,
b])``, so whether event ``k`` is hit depends on ``(seed, stream, k)`` only,
not on the order of the questions or on what else was drawn, and a seed
reproduces a run bit for bit. Events before the first are drawn too, so
``P(hit) = rate`` from event 0 on. Every fault has its own stream
(:class:`FaultStream`).

:class:`SolverFaultInjector` is what :class:`control.mpc.PredictiveController`
consults before each solve (:meth:`~control.mpc.PredictiveController.inject_faults`):
it makes solves fail (a failed :class:`~control.ocp_data.SolverOutcome`, as a
solver that gives up) or raise (:class:`InjectedSolverException`), at a
rate with bursts and in outage windows (:class:`SolverFaultsConfig`). The
controller handles both as it handles a real failure: the shifted previous
plan, then hover (control/policy.py).
"""

import dataclasses
import enum
import numbers

import numpy as np

from control.ocp_data import SolverOutcome
from model._validation import is_real, require

__all__ = [
    "FaultStream",
    "FaultRateConfig",
    "TimeWindowConfig",
    "SeededFaultProcess",
    "SolverFaultsConfig",
    "InjectedSolverException",
    "SolverFaultInjector",
    "check_config_list",
    "check_rates",
    "check_time_span",
    "check_windows",
]


class FaultStream(enum.IntEnum):
    """The random stream of each seeded fault, combined with the seed.

    The camera's renderer draws from streams 0 (textures) and 1 (noise);
    these start at 11 so no fault shares a stream with it.
    """

    DROPPED_FRAMES = 11
    STALE_FRAMES = 12
    BLANK_FRAMES = 13
    SOLVER_FAILURE = 21
    SOLVER_EXCEPTION = 22
    GUSTS = 31
    TURBULENCE = 32


def _is_count(value, minimum: int) -> bool:
    return (
        isinstance(value, numbers.Integral)
        and not isinstance(value, bool)
        and value >= minimum
    )


@dataclasses.dataclass
class FaultRateConfig:
    """A rate-based fault: the fraction of events it hits, in bursts.

    Validated by the config that holds it, which names it (as
    ``ImageFaultsConfig.dropped.rate``), and by :class:`SeededFaultProcess`.
    """

    rate: float = 0.0  # fraction of the events hit [-], 0 for off
    burst_length: int = 1  # consecutive events each burst hits, at least [-]

    def validate(self, owner: str):
        """Raises ``ValueError`` naming ``owner.field`` for a bad value."""
        require(
            is_real(self.rate) and 0 <= self.rate <= 1,
            owner,
            "rate",
            self.rate,
            "a fraction in [0, 1]",
        )
        require(
            _is_count(self.burst_length, 1),
            owner,
            "burst_length",
            self.burst_length,
            "an integer >= 1",
        )

    @property
    def active(self) -> bool:
        """True when the fault hits any event."""
        return self.rate > 0


def check_rates(config, owner: str, fields):
    """Validates the :class:`FaultRateConfig` fields ``fields`` of
    ``config``, naming ``owner.field`` in the error."""
    for field in fields:
        value = getattr(config, field)
        require(
            isinstance(value, FaultRateConfig),
            owner,
            field,
            value,
            "a FaultRateConfig",
        )
        value.validate(f"{owner}.{field}")


def check_time_span(start, duration, owner: str):
    """Validates ``owner.start`` (finite, >= 0) and ``owner.duration``
    (finite, positive), in seconds: the span of a window or of a gust."""
    require(is_real(start) and start >= 0, owner, "start", start, "finite and >= 0 [s]")
    require(
        is_real(duration) and duration > 0,
        owner,
        "duration",
        duration,
        "finite and positive [s]",
    )


@dataclasses.dataclass
class TimeWindowConfig:
    """A window of time: from ``start`` for ``duration``.

    Validated by the config whose list holds it (:func:`check_windows`).
    """

    start: float = 0.0  # [s]
    duration: float = 1.0  # [s]

    def validate(self, owner: str):
        """Raises ``ValueError`` naming ``owner.field`` for a bad value."""
        check_time_span(self.start, self.duration, owner)

    def contains(self, t: float) -> bool:
        """True for ``start <= t < start + duration``."""
        return self.start <= t < self.start + self.duration


def check_windows(windows, owner: str, field: str):
    """Validates ``owner.field``, a list of :class:`TimeWindowConfig`.

    Raises:
        ValueError: naming ``owner.field[i].start`` (or ``duration``) of the
            first bad window.
    """
    check_config_list(windows, TimeWindowConfig, owner, field, "a list of windows")


def check_config_list(items, item_type: type, owner: str, field: str, what: str):
    """Validates ``owner.field``, a list (``what`` in the error) of
    ``item_type`` configs, each by its ``validate("owner.field[i]")``."""
    require(isinstance(items, list), owner, field, items, what)
    for i, item in enumerate(items):
        require(
            isinstance(item, item_type),
            owner,
            f"{field}[{i}]",
            item,
            f"a {item_type.__name__}",
        )
        item.validate(f"{owner}.{field}[{i}]")


class SeededFaultProcess:
    """Which events a :class:`FaultRateConfig` hits (see the module).

    Args:
        config: the rate and burst length (copied).
        seed: the scenario's seed, a non-negative integer.
        stream: the fault's :class:`FaultStream`.
    """

    _BLOCK = 1024

    def __init__(self, config: FaultRateConfig, seed: int, stream: FaultStream):
        require(
            _is_count(seed, 0), "SeededFaultProcess", "seed", seed, "an integer >= 0"
        )
        config.validate("SeededFaultProcess.config")
        self.config = dataclasses.replace(config)
        self.seed = int(seed)
        self.stream = FaultStream(stream)
        B = self.config.burst_length
        # The start probability of a burst at each event.
        self.start_probability = 1.0 - (1.0 - self.config.rate) ** (1.0 / B)
        self._blocks = {}

    def _uniform(self, draw: int) -> float:
        block, offset = divmod(draw, self._BLOCK)
        if block not in self._blocks:
            rng = np.random.default_rng([self.seed, int(self.stream), block])
            self._blocks[block] = rng.random(self._BLOCK)
        return self._blocks[block][offset]

    def hit(self, index: int) -> bool:
        """True when event ``index`` (>= 0) is hit."""
        if self.config.rate <= 0:
            return False
        # Draw d is the start of a burst at event d - (burst_length - 1).
        return any(
            self._uniform(draw) < self.start_probability
            for draw in range(index, index + self.config.burst_length)
        )

    def hits(self, count: int) -> np.ndarray:
        """``(count,)`` booleans: which of events ``0 .. count - 1`` are hit."""
        return np.array([self.hit(k) for k in range(count)], dtype=bool)


@dataclasses.dataclass
class SolverFaultsConfig:
    """Faults of the NMPC's solver; the defaults inject none.

    Solves are counted from the controller's reset (the simulation's
    start): solve ``k`` is the ``k``-th call of the solver. An outage
    window covers the solves ``k`` with ``k * period`` inside it, which is
    simulated time while the controller solves every period (the target in
    view, as from the first period of the closed loops); control periods
    without a solve (target lost) do not advance the count.
    """

    # Solves that report failure (the solver gives up) [-].
    failure: FaultRateConfig = dataclasses.field(default_factory=FaultRateConfig)
    # Solves that raise InjectedSolverException [-].
    exception: FaultRateConfig = dataclasses.field(default_factory=FaultRateConfig)
    # Windows of solver time in which every solve fails.
    outages: list[TimeWindowConfig] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        owner = "SolverFaultsConfig"
        check_rates(self, owner, ("failure", "exception"))
        check_windows(self.outages, owner, "outages")

    @property
    def active(self) -> bool:
        """True when any solve may fail."""
        return self.failure.active or self.exception.active or bool(self.outages)


class InjectedSolverException(RuntimeError):
    """What a solve hit by :attr:`SolverFaultsConfig.exception` raises."""


class SolverFaultInjector:
    """Decides, solve by solve, whether the solver fails or raises.

    Precedence: an outage, then an exception, then a failure.

    Args:
        config: the :class:`SolverFaultsConfig` (copied).
        period: the control period [s], which times the outage windows.
        seed: the scenario's seed.
    """

    def __init__(self, config: SolverFaultsConfig, period: float, seed: int):
        require(
            is_real(period) and period > 0,
            "SolverFaultInjector",
            "period",
            period,
            "positive [s]",
        )
        self.config = dataclasses.replace(config)
        self.period = float(period)
        self._failure = SeededFaultProcess(
            config.failure, seed, FaultStream.SOLVER_FAILURE
        )
        self._exception = SeededFaultProcess(
            config.exception, seed, FaultStream.SOLVER_EXCEPTION
        )
        self.reset()

    def reset(self):
        """Back to solve 0 (the controller's reset calls it)."""
        self.solves = 0

    def fault(self, index: int) -> str:
        """``"outage"``, ``"exception"``, ``"failure"`` or ``""`` for solve
        ``index``."""
        t = index * self.period
        if any(window.contains(t) for window in self.config.outages):
            return "outage"
        if self._exception.hit(index):
            return "exception"
        if self._failure.hit(index):
            return "failure"
        return ""

    def consult(self, U0) -> SolverOutcome | None:
        """Called right before a solve from the warm start ``U0``.

        Returns:
            None to solve, or the failed :class:`SolverOutcome` (plan
            ``U0``, no iterations) to use instead.

        Raises:
            InjectedSolverException: for a solve the exception fault hits.
        """
        index = self.solves
        self.solves += 1
        fault = self.fault(index)
        if fault == "exception":
            raise InjectedSolverException(f"injected solver exception at solve {index}")
        if fault:
            return SolverOutcome(U0, False, 0, f"injected {fault} at solve {index}")
        return None
