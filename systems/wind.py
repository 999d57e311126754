"""Wind on the quadrotor: steady, gusts and turbulence, one force in W.

:class:`WindDisturbance` feeds ``QuadrotorPlant``'s ``disturbance_force_W``
input with

    f_W(t) = steady_W + gusts(t) + turbulence(t)   [N].

- **steady**: a constant force (the coastline scenario's ``wind_W``).
- **gusts** (:class:`GustsConfig`, pure core :class:`GustField`): pulses of
  the one-minus-cosine shape ``f = F / 2 (1 - cos(2 pi (t - t0) / d))``
  for ``t0 <= t < t0 + d``, zero outside; a schedule of given gusts
  (:class:`GustConfig`), and seeded random gusts: arrivals at ``rate``
  per second (a Poisson process), each ``duration`` long, with a
  horizontal peak force of ``peak_force`` in a uniformly drawn direction.
  The random gusts that start in ``[k d, (k + 1) d)`` are drawn from
  ``numpy.random.default_rng([seed, FaultStream.GUSTS, k])``, so the
  field is a pure function of time and seed.
- **turbulence** (:class:`TurbulenceConfig`, pure core
  :class:`GaussMarkovTurbulence`): on each axis of W, a first-order
  Gauss-Markov process sampled every ``sample_period`` ``h`` and held::

      x_k = a x_(k-1) + sqrt(1 - a^2) sigma w_k,   a = exp(-h / T),

  with ``w_k`` standard normal from ``default_rng([seed,
  FaultStream.TURBULENCE, k])`` and ``x_0 = sigma w_0``: stationary from
  the start, standard deviation ``sigma`` (``force_std``), autocorrelation
  ``exp(-|tau| / T)`` (``correlation_time``), so a spectrum flat up to
  about ``1 / (2 pi T)`` Hz and falling 20 dB a decade above: white noise
  shaped by a first-order filter, the form of the Dryden model's
  longitudinal component.
"""

import dataclasses
import math
import numbers

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from control.faults import FaultStream, check_config_list, check_time_span
from model._validation import is_real, require

__all__ = [
    "GustConfig",
    "GustsConfig",
    "TurbulenceConfig",
    "GustField",
    "GaussMarkovTurbulence",
    "WindDisturbance",
]


def _is_force(value) -> bool:
    return isinstance(value, list | tuple | np.ndarray) and (
        len(value) == 3 and all(is_real(v) for v in value)
    )


@dataclasses.dataclass
class GustConfig:
    """One scheduled gust; validated by the :class:`GustsConfig` that
    holds it."""

    start: float = 0.0  # [s]
    duration: float = 2.0  # [s]
    peak_force_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0]
    )  # the force at mid-gust, in W [N]

    def validate(self, owner: str):
        """Raises ``ValueError`` naming ``owner.field`` for a bad value."""
        check_time_span(self.start, self.duration, owner)
        require(
            _is_force(self.peak_force_W),
            owner,
            "peak_force_W",
            self.peak_force_W,
            "3 finite forces [N]",
        )


@dataclasses.dataclass
class GustsConfig:
    """Gusts: a schedule and seeded random ones; the defaults add none.

    Raises ``ValueError`` naming the field for an invalid value.
    """

    schedule: list[GustConfig] = dataclasses.field(default_factory=list)
    rate: float = 0.0  # random gusts per second, 0 for none [1/s]
    peak_force: float = 0.0  # horizontal peak force of a random gust [N]
    duration: float = 2.0  # of a random gust [s]

    def __post_init__(self):
        owner = "GustsConfig"
        check_config_list(
            self.schedule, GustConfig, owner, "schedule", "a list of GustConfig"
        )
        for name in ("rate", "peak_force"):
            value = getattr(self, name)
            require(
                is_real(value) and value >= 0, owner, name, value, "finite and >= 0"
            )
        require(
            is_real(self.duration) and self.duration > 0,
            owner,
            "duration",
            self.duration,
            "finite and positive [s]",
        )

    @property
    def active(self) -> bool:
        """True when any gust blows."""
        random = self.rate > 0 and self.peak_force > 0
        return random or any(np.any(g.peak_force_W) for g in self.schedule)


@dataclasses.dataclass
class TurbulenceConfig:
    """Turbulence: a Gauss-Markov force per axis; the defaults add none.

    Raises ``ValueError`` naming the field for an invalid value.
    """

    # Stationary standard deviation on each axis of W [N].
    force_std: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    correlation_time: float = 1.0  # T [s]
    sample_period: float = 0.02  # h, the process's step, held between [s]

    def __post_init__(self):
        owner = "TurbulenceConfig"
        require(
            _is_force(self.force_std) and min(self.force_std) >= 0,
            owner,
            "force_std",
            self.force_std,
            "3 finite forces >= 0 [N]",
        )
        for name in ("correlation_time", "sample_period"):
            value = getattr(self, name)
            require(is_real(value) and value > 0, owner, name, value, "positive [s]")

    @property
    def active(self) -> bool:
        """True when the turbulence is not zero."""
        return bool(np.any(self.force_std))


def _pulse(t, start, duration):
    """The one-minus-cosine shape, 0 to 1 to 0 over ``[start, start + d)``."""
    if not start <= t < start + duration:
        return 0.0
    return 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - start) / duration))


class GustField:
    """The gusts' force at any time: the pure core of the gusts.

    Args:
        config: the :class:`GustsConfig` (copied).
        seed: the scenario's seed, a non-negative integer.
    """

    def __init__(self, config: GustsConfig, seed: int):
        self.config = dataclasses.replace(config)
        self.seed = int(seed)
        self._slots = {}

    def random_gusts(self, slot: int):
        """``[(start [s], peak force in W (3,) [N]), ...]`` of the random
        gusts starting in ``[slot d, (slot + 1) d)``."""
        if slot < 0 or self.config.rate <= 0 or self.config.peak_force <= 0:
            return []
        if slot not in self._slots:
            d = self.config.duration
            rng = np.random.default_rng([self.seed, int(FaultStream.GUSTS), slot])
            count = rng.poisson(self.config.rate * d)
            starts = (slot + rng.random(count)) * d
            angles = rng.uniform(0.0, 2.0 * math.pi, count)
            F = self.config.peak_force
            self._slots[slot] = [
                (float(s), F * np.array([math.cos(a), math.sin(a), 0.0]))
                for s, a in zip(starts, angles, strict=True)
            ]
        return self._slots[slot]

    def force(self, t: float) -> np.ndarray:
        """The gusts' force at time ``t`` [s], ``(3,)`` in W [N]."""
        f = np.zeros(3)
        for gust in self.config.schedule:
            f += _pulse(t, gust.start, gust.duration) * np.asarray(gust.peak_force_W)
        d = self.config.duration
        slot = math.floor(t / d)
        for k in (slot - 1, slot):
            for start, peak in self.random_gusts(k):
                f += _pulse(t, start, d) * peak
        return f


class GaussMarkovTurbulence:
    """The turbulence's samples: the pure core of the turbulence.

    Args:
        config: the :class:`TurbulenceConfig` (copied).
        seed: the scenario's seed, a non-negative integer.
    """

    def __init__(self, config: TurbulenceConfig, seed: int):
        self.config = dataclasses.replace(config)
        self.seed = int(seed)
        self.sigma = np.asarray(config.force_std, dtype=float)
        self.a = math.exp(-config.sample_period / config.correlation_time)

    def white(self, k: int) -> np.ndarray:
        """``w_k``, three standard normal draws."""
        rng = np.random.default_rng([self.seed, int(FaultStream.TURBULENCE), k])
        return rng.standard_normal(3)

    def initial(self) -> np.ndarray:
        """``x_0 = sigma w_0`` [N]."""
        return self.sigma * self.white(0)

    def step(self, x, k: int) -> np.ndarray:
        """``x_k`` from ``x_(k-1)`` [N]."""
        a = self.a
        return a * np.asarray(x) + math.sqrt(1.0 - a * a) * self.sigma * self.white(k)

    def samples(self, count: int) -> np.ndarray:
        """``(count, 3)``: ``x_0 .. x_(count-1)`` [N]."""
        x = [self.initial()]
        for k in range(1, count):
            x.append(self.step(x[-1], k))
        return np.array(x[:count]).reshape(count, 3)


class WindDisturbance(LeafSystem):
    """The wind's force on the quadrotor, in W.

    .. pydrake_system::

        name: WindDisturbance
        output_ports:
        - force_W

    ``force_W`` (3) is ``steady_W + gusts(t) + x_k`` [N] (see the module),
    for ``QuadrotorPlant``'s ``disturbance_force_W``. The turbulence ``x_k``
    is discrete state, updated every ``sample_period`` from ``t = h`` on
    (``k = round(t / h)``) and held between; without turbulence the system
    has no state. A float-only source: the plant, not the wind, is what
    analysis linearizes.

    Args:
        steady_W: the steady force, 3 finite values in W [N].
        gusts: the :class:`GustsConfig`; None for none.
        turbulence: the :class:`TurbulenceConfig`; None for none.
        seed: the scenario's seed, a non-negative integer.

    Raises:
        ValueError: for a ``steady_W`` that is not 3 finite numbers or a
            bad seed.
    """

    def __init__(
        self,
        steady_W=(0.0, 0.0, 0.0),
        gusts: GustsConfig | None = None,
        turbulence: TurbulenceConfig | None = None,
        seed: int = 0,
    ):
        super().__init__()
        require(
            _is_force(steady_W),
            "WindDisturbance",
            "steady_W",
            steady_W,
            "3 finite forces [N]",
        )
        require(
            isinstance(seed, numbers.Integral)
            and not isinstance(seed, bool)
            and seed >= 0,
            "WindDisturbance",
            "seed",
            seed,
            "an integer >= 0",
        )
        self.steady_W = np.asarray(steady_W, dtype=float).copy()
        self.gusts = GustField(gusts or GustsConfig(), seed)
        self.turbulence = None
        # A steady wind is computed once a context: the force is evaluated
        # at every derivative evaluation of the plant (tests/test_fast_loop.py).
        prerequisites = {self.time_ticket()} if self.gusts.config.active else set()
        if turbulence is not None and turbulence.active:
            self.turbulence = GaussMarkovTurbulence(turbulence, seed)
            self._turbulence_index = self.DeclareDiscreteState(
                BasicVector(self.turbulence.initial())
            )
            h = turbulence.sample_period
            self.DeclarePeriodicDiscreteUpdateEvent(h, h, self._Step)
            prerequisites.add(self.discrete_state_ticket(self._turbulence_index))
        self._force_W = self.DeclareVectorOutputPort(
            "force_W",
            3,
            self._CalcForce,
            prerequisites_of_calc=prerequisites or {self.nothing_ticket()},
        )

    def get_force_output_port(self):
        """The ``force_W`` output port (3) [N]."""
        return self._force_W

    def _CalcForce(self, context, output):
        f = self.steady_W + self.gusts.force(context.get_time())
        if self.turbulence is not None:
            f = f + context.get_discrete_state(self._turbulence_index).value()
        output.SetFromVector(f)

    def _Step(self, context, discrete_state):
        k = round(context.get_time() / self.turbulence.config.sample_period)
        x = context.get_discrete_state(self._turbulence_index).value()
        discrete_state.set_value(self._turbulence_index, self.turbulence.step(x, k))
