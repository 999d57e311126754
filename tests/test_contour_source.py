"""The evolving contour scenarios and their source system."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from systems.contour_source import EvolvingContourSource
from vision.contours import (
    DEFORMABLE_TARGET_PRESETS,
    CoastlineConfig,
    DeformableTargetConfig,
    WaveTrain,
    contour_at,
    deformable_target_preset,
    num_contour_points,
)

SCENARIOS = [CoastlineConfig(seed=1)] + [
    deformable_target_preset(name) for name in DEFORMABLE_TARGET_PRESETS
]


def _signed_area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.mark.parametrize("config", SCENARIOS, ids=lambda c: type(c).__name__)
def test_velocity_is_the_time_derivative_and_shape_is_fixed(config):
    M = num_contour_points(config)
    for t in (0.0, 3.7, 41.0):
        p, v = contour_at(config, t)
        assert p.shape == v.shape == (M, 3)
        assert np.all(p[:, 2] == 0.0) and np.all(v[:, 2] == 0.0)
        h = 1e-5
        finite_difference = (
            contour_at(config, t + h)[0] - contour_at(config, t - h)[0]
        ) / (2 * h)
        np.testing.assert_allclose(v, finite_difference, atol=1e-6)
        assert _signed_area(p) > 0  # counter-clockwise seen from above


def test_five_distinct_presets_that_evolve():
    assert len(DEFORMABLE_TARGET_PRESETS) >= 5
    outlines = [contour_at(c, 2.0)[0] for c in DEFORMABLE_TARGET_PRESETS.values()]
    for i in range(len(outlines)):
        for j in range(i):
            if outlines[i].shape == outlines[j].shape:
                assert np.abs(outlines[i] - outlines[j]).max() > 0.5
    for config in DEFORMABLE_TARGET_PRESETS.values():
        change = np.abs(contour_at(config, 1.0)[0] - contour_at(config, 0.0)[0]).max()
        assert change > 0.05  # [m] in one second
    # A preset is a copy: editing it leaves the table alone.
    copy = deformable_target_preset("rotating_star")
    copy.radius = 99.0
    assert DEFORMABLE_TARGET_PRESETS["rotating_star"].radius != 99.0
    with pytest.raises(ValueError, match="rotating_star"):
        deformable_target_preset("no_such_target")


def test_deformable_target_motion_parameters():
    base = DeformableTargetConfig(harmonic_amplitudes=[], deformation_rate=0.0)
    circle = contour_at(base, 0.0)[0][:, :2]
    np.testing.assert_allclose(np.linalg.norm(circle, axis=1), base.radius)
    moving = dataclasses.replace(base, velocity_W=[1.0, -2.0], growth_rate=0.1)
    p = contour_at(moving, 2.0)[0][:, :2]
    np.testing.assert_allclose(p.mean(axis=0), [2.0, -4.0], atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(p - [2.0, -4.0], axis=1), base.radius * np.exp(0.2)
    )


def test_coastline_is_realistic_and_moves():
    config = CoastlineConfig(seed=5)
    p0, v0 = contour_at(config, 0.0)
    waterline = p0[:-2, :2]
    # Hundreds of metres of shoreline, bays and headlands of metres to tens.
    assert np.ptp(waterline[:, 0]) >= 500.0
    offset = waterline[:, 1]
    assert 3.0 < offset.std() < 30.0
    slope = np.diff(offset) / np.diff(waterline[:, 0])
    assert np.abs(slope).std() < 1.5
    # The sea corners are far out on the sea side (the left of +x is +y).
    assert np.all(p0[-2:, 1] >= 900.0)
    # Waves move the waterline every frame, by centimetres to decimetres.
    p1, _ = contour_at(config, 1 / 30)
    step = np.abs(p1[:-2] - p0[:-2]).max()
    assert 0.005 < step < 0.5
    assert np.all(v0[-2:] == 0.0)
    # The tide moves it by its amplitude over a quarter period.
    still = dataclasses.replace(config, waves=[])
    quarter = contour_at(still, still.tide_period / 4)[0][:-2, 1]
    np.testing.assert_allclose(
        quarter - contour_at(still, 0.0)[0][:-2, 1], -still.tide_amplitude, atol=1e-9
    )


@pytest.mark.parametrize("config", SCENARIOS, ids=lambda c: type(c).__name__)
def test_seed_reproduces_the_scenario(config):
    same = dataclasses.replace(config)
    other = dataclasses.replace(config, seed=config.seed + 100)
    np.testing.assert_array_equal(contour_at(config, 5.0)[0], contour_at(same, 5.0)[0])
    assert np.abs(contour_at(config, 5.0)[0] - contour_at(other, 5.0)[0]).max() > 0.01


def test_yaml_round_trip():
    config = CoastlineConfig(
        seed=7, waves=[WaveTrain(amplitude=0.8, wavelength=30.0, period=7.0)]
    )
    text = yaml_dump_typed(config)
    loaded = yaml_load_typed(schema=CoastlineConfig, data=text)
    assert loaded == config
    target = yaml_load_typed(
        schema=DeformableTargetConfig, data="radius: 2.5\nharmonic_amplitudes: [0.2]"
    )
    assert target.radius == 2.5 and target.harmonic_amplitudes == [0.2]


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: CoastlineConfig(length=-1.0), "length"),
        (lambda: CoastlineConfig(num_waterline_points=50), "num_waterline_points"),
        (lambda: CoastlineConfig(sea_extent=20.0), "sea_extent"),
        (lambda: CoastlineConfig(center_W=[0.0]), "center_W"),
        (
            lambda: CoastlineConfig(waves=[WaveTrain(period=0.0)]),
            r"waves\[0\].period",
        ),
        (lambda: DeformableTargetConfig(radius=0.0), "radius"),
        (
            lambda: DeformableTargetConfig(harmonic_amplitudes=[0.5, 0.5]),
            "harmonic_amplitudes",
        ),
        (lambda: DeformableTargetConfig(num_points=4), "num_points"),
        (lambda: DeformableTargetConfig(velocity_W=[np.nan, 0]), "velocity_W"),
    ],
)
def test_invalid_configuration_names_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_source_system_ports_and_values():
    config = deformable_target_preset("spreading_spill")
    source = EvolvingContourSource(config)
    M = num_contour_points(config)
    assert source.num_input_ports() == 0
    contour = source.get_contour_output_port()
    velocity = source.get_contour_velocity_output_port()
    assert contour.get_name() == "contour_W" and contour.size() == 3 * M
    assert velocity.get_name() == "contour_velocity_W" and velocity.size() == 3 * M
    context = source.CreateDefaultContext()
    context.SetTime(12.5)
    p, v = contour_at(config, 12.5)
    np.testing.assert_array_equal(contour.Eval(context), p.reshape(-1))
    np.testing.assert_array_equal(velocity.Eval(context), v.reshape(-1))
    with pytest.raises(TypeError):
        EvolvingContourSource(object())


def test_a_coasts_rest_geometry_is_kept_per_shape_and_cannot_be_changed():
    # The generated coast's time-invariant geometry is computed once per
    # shape: a field of the shape changes it, the waves and the time do
    # not, and the shared arrays are read-only.
    from vision.contours import waterline_at

    config = CoastlineConfig(seed=4)
    first = waterline_at(config, 0.0)
    later = waterline_at(config, 3.0)
    assert later.rest is first.rest
    assert not np.array_equal(later.points, first.points)
    with pytest.raises(ValueError):
        first.rest[0, 0] = 0.0
    for field, value in (
        ("shape_amplitude", 12.0),
        ("seed", 5),
        ("direction", 0.3),
        ("num_waterline_points", 1201),
    ):
        changed = waterline_at(dataclasses.replace(config, **{field: value}), 0.0)
        assert changed.rest.shape != first.rest.shape or not np.allclose(
            changed.rest, first.rest
        ), field
    # Changing a kept config in place (as a study might) is seen too.
    config.shape_amplitude = 2.0
    assert not np.allclose(waterline_at(config, 0.0).rest, first.rest)
    # And the kept geometry is the one computed afresh.
    from vision import contours

    contours._REST_GEOMETRY.clear()
    np.testing.assert_array_equal(
        waterline_at(CoastlineConfig(seed=4), 3.0).points, later.points
    )
