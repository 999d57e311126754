"""Contract of the wind: gusts, turbulence and the WindDisturbance system."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.wind import (
    GaussMarkovTurbulence,
    GustConfig,
    GustField,
    GustsConfig,
    TurbulenceConfig,
    WindDisturbance,
)


def _force(system, t):
    simulator = Simulator(system)
    simulator.AdvanceTo(t)
    context = simulator.get_context()
    return system.get_force_output_port().Eval(context)


def test_ports_and_the_steady_wind():
    wind = WindDisturbance([1.0, -2.0, 0.5])
    assert wind.num_input_ports() == 0 and wind.num_output_ports() == 1
    assert wind.get_force_output_port().get_name() == "force_W"
    assert wind.get_force_output_port().size() == 3
    context = wind.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 0
    for t in (0.0, 3.7):
        context.SetTime(t)
        np.testing.assert_array_equal(
            wind.get_force_output_port().Eval(context), [1.0, -2.0, 0.5]
        )
    with pytest.raises(ValueError, match="WindDisturbance.steady_W"):
        WindDisturbance([1.0, math.nan, 0.0])


def test_a_scheduled_gust_has_the_one_minus_cosine_shape():
    gust = GustConfig(start=1.0, duration=2.0, peak_force_W=[0.0, 4.0, 0.0])
    wind = WindDisturbance([0.5, 0.0, 0.0], GustsConfig(schedule=[gust]))
    context = wind.CreateDefaultContext()
    for t, share in ((0.99, 0.0), (1.5, 0.5), (2.0, 1.0), (2.5, 0.5), (3.0, 0.0)):
        context.SetTime(t)
        f = wind.get_force_output_port().Eval(context)
        np.testing.assert_allclose(f, [0.5, 4.0 * share, 0.0], atol=1e-12)


def test_random_gusts_arrive_at_their_rate_with_their_peak():
    config = GustsConfig(rate=0.25, peak_force=3.0, duration=2.0)
    field = GustField(config, seed=5)
    gusts = [g for slot in range(2000) for g in field.random_gusts(slot)]
    # 4000 s at 0.25 gusts per second.
    assert len(gusts) == pytest.approx(1000, rel=0.1)
    for start, peak in gusts[:20]:
        assert np.linalg.norm(peak) == pytest.approx(3.0) and peak[2] == 0.0
        assert 0.0 <= start < 4000.0
    # At the middle of a gust that overlaps no other, its peak.
    starts = np.array([start for start, _ in gusts])
    alone = [g for g in gusts if np.sum(np.abs(starts - g[0]) < config.duration) == 1]
    for start, peak in alone[:5]:
        np.testing.assert_allclose(field.force(start + 1.0), peak, atol=1e-9)
    # A pure function of time and seed.
    again = GustField(config, seed=5)
    times = np.linspace(0.0, 60.0, 301)
    np.testing.assert_array_equal(
        [again.force(t) for t in times[::-1]][::-1], [field.force(t) for t in times]
    )
    other = GustField(config, seed=6)
    assert not np.array_equal(
        [other.force(t) for t in times], [field.force(t) for t in times]
    )


def test_turbulence_has_its_standard_deviation_and_correlation_time():
    config = TurbulenceConfig(
        force_std=[2.0, 1.0, 0.0], correlation_time=0.5, sample_period=0.05
    )
    samples = GaussMarkovTurbulence(config, seed=3).samples(40000)
    assert np.all(samples[:, 2] == 0.0)
    np.testing.assert_allclose(samples[:, :2].std(axis=0), [2.0, 1.0], rtol=0.05)
    x = samples[:, 0]
    lag = round(0.5 / 0.05)  # one correlation time: exp(-1)
    correlation = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.05)


def test_the_system_holds_the_seeded_turbulence_bit_for_bit():
    config = TurbulenceConfig(force_std=[1.0, 1.0, 0.5], sample_period=0.02)
    core = GaussMarkovTurbulence(config, seed=9).samples(51)
    wind = WindDisturbance([0.0, 1.0, 0.0], turbulence=config, seed=9)
    for k in (0, 1, 17, 50):
        # Between samples k and k + 1 the force holds x_k.
        f = _force(wind, (k + 0.5) * 0.02)
        np.testing.assert_array_equal(f, [0.0, 1.0, 0.0] + core[k])
    different = WindDisturbance([0.0, 1.0, 0.0], turbulence=config, seed=10)
    assert not np.array_equal(_force(different, 0.51), _force(wind, 0.51))


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: GustsConfig(rate=-1.0), "GustsConfig.rate"),
        (lambda: GustsConfig(duration=0.0), "GustsConfig.duration"),
        (
            lambda: GustsConfig(schedule=[GustConfig(peak_force_W=[1.0])]),
            r"GustsConfig.schedule\[0\].peak_force_W",
        ),
        (lambda: TurbulenceConfig(force_std=[1, -1, 0]), "TurbulenceConfig.force_std"),
        (
            lambda: TurbulenceConfig(correlation_time=0.0),
            "TurbulenceConfig.correlation_time",
        ),
    ],
)
def test_bad_wind_values_are_named(make, field):
    with pytest.raises(ValueError, match=field):
        make()
