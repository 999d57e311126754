"""The scenario's ``faults:`` section: YAML, named errors, and the wiring."""

import pytest
from pydrake.common.yaml import yaml_dump_typed

from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.faults import FaultsConfig
from diagrams.scenario_io import LoadScenario, SaveScenario
from diagrams.scenarios import CoastlineTrackingScenario, DeformableTargetScenario

EVERY_FAULT = """
faults:
  image:
    dropped: {rate: 0.1, burst_length: 2}
    stale: {rate: 0.05}
    stale_age: 3
    blank: {rate: 0.02, burst_length: 4}
    latency: 0.1
    occlusions:
    - {start: 2.0, duration: 0.5}
    - {start: 6.0, duration: 1.5}
  depth: {scale: 1.3}
  gusts:
    schedule:
    - {start: 1.0, duration: 2.0, peak_force_W: [0.0, 3.0, 0.0]}
    rate: 0.1
    peak_force: 2.0
  turbulence: {force_std: [1.0, 1.0, 0.2], correlation_time: 0.8}
  solver:
    failure: {rate: 0.1, burst_length: 3}
    exception: {rate: 0.05}
    outages:
    - {start: 4.0, duration: 1.0}
"""


def test_every_fault_is_off_by_default():
    faults = FaultsConfig()
    assert not faults.image.active and not faults.depth.active
    assert not faults.gusts.active and not faults.turbulence.active
    assert not faults.solver.active
    built = MakeCoastlineTrackingDiagram(
        CoastlineTrackingScenario(), record_video=False
    )
    names = {system.get_name() for system in built.diagram.GetSystems()}
    assert "image_faults" not in names and "depth_error" not in names
    assert "wind" in names


def test_the_section_round_trips_through_yaml(tmp_path):
    scenario = LoadScenario(data=EVERY_FAULT)
    faults = scenario.faults
    assert faults.image.dropped.burst_length == 2
    assert faults.image.occlusions[1].duration == 1.5
    assert faults.gusts.schedule[0].peak_force_W == [0.0, 3.0, 0.0]
    assert faults.solver.outages[0].start == 4.0
    path = tmp_path / "faults.yaml"
    SaveScenario(scenario, path)
    loaded = LoadScenario(filename=path)
    assert yaml_dump_typed(loaded) == yaml_dump_typed(scenario)
    assert loaded.faults == faults


@pytest.mark.parametrize(
    "document, field",
    [
        ("image: {dropped: {rate: 1.5}}", "ImageFaultsConfig.dropped.rate"),
        ("image: {blank: {burst_length: 0}}", "ImageFaultsConfig.blank.burst_length"),
        ("image: {stale_age: 0}", "ImageFaultsConfig.stale_age"),
        ("image: {latency: -0.1}", "ImageFaultsConfig.latency"),
        (
            "image: {occlusions: [{start: 1.0, duration: 0.0}]}",
            r"ImageFaultsConfig.occlusions\[0\].duration",
        ),
        ("depth: {scale: 0.0}", "DepthErrorConfig.scale"),
        (
            "gusts: {schedule: [{peak_force_W: [1.0, 2.0]}]}",
            r"GustsConfig.schedule\[0\].peak_force_W",
        ),
        ("turbulence: {force_std: [1.0, -1.0, 0.0]}", "TurbulenceConfig.force_std"),
        ("solver: {exception: {rate: -0.2}}", "SolverFaultsConfig.exception.rate"),
        (
            "solver: {outages: [{start: -1.0}]}",
            r"SolverFaultsConfig.outages\[0\].start",
        ),
        ("image: {droped: {rate: 0.1}}", "faults.image.droped is not a field"),
    ],
)
def test_bad_values_are_named(document, field):
    with pytest.raises(ValueError, match=field):
        LoadScenario(data=f"faults: {{{document}}}")


def test_the_factory_wires_every_fault():
    scenario = LoadScenario(data=EVERY_FAULT)
    built = MakeCoastlineTrackingDiagram(scenario, record_video=True)
    diagram = built.diagram
    image_faults = diagram.GetSubsystemByName("image_faults")
    extractor = diagram.GetSubsystemByName("feature_extractor")
    assert image_faults.schedule.latency_frames == 3
    # The extractor and the recorder see the delivered image.
    for system in (extractor, built.recorder):
        source = diagram.connection_map()[
            (system, system.get_color_image_input_port().get_index())
        ]
        assert source == (image_faults, 0)
    wind = diagram.GetSubsystemByName("wind")
    assert wind.turbulence is not None and wind.gusts.config.rate == 0.1
    context = built.CreateInitialContext()
    depth = diagram.GetSubsystemByName("vs_nmpc").get_depth_input_port()
    measured = extractor.get_depth_output_port().Eval(
        extractor.GetMyContextFromRoot(context)
    )[0]
    received = depth.Eval(depth.get_system().GetMyContextFromRoot(context))[0]
    assert received == pytest.approx(1.3 * measured)


@pytest.mark.parametrize(
    "scenario_type, document, message",
    [
        (
            DeformableTargetScenario,
            "faults: {turbulence: {force_std: [1.0, 0.0, 0.0]}}",
            "faults.turbulence needs a quadrotor plant",
        ),
        (
            CoastlineTrackingScenario,
            "controller: moments_ibvs\nfaults: {depth: {scale: 2.0}}",
            "faults.depth applies to the predictive controllers",
        ),
        (
            DeformableTargetScenario,
            "controller: moments_ibvs\nfaults: {solver: {failure: {rate: 0.1}}}",
            "faults.solver applies to the predictive controllers",
        ),
    ],
)
def test_a_fault_the_diagram_cannot_honour_is_an_error(
    scenario_type, document, message
):
    scenario = LoadScenario(data=document, scenario_type=scenario_type)
    make = (
        MakeDeformableTargetDiagram
        if scenario_type is DeformableTargetScenario
        else MakeCoastlineTrackingDiagram
    )
    with pytest.raises(ValueError, match=message):
        make(scenario, record_video=False)


def test_image_faults_apply_to_the_free_camera_study():
    scenario = LoadScenario(
        data="faults: {image: {blank: {rate: 0.2}}}",
        scenario_type=DeformableTargetScenario,
    )
    built = MakeDeformableTargetDiagram(scenario, record_video=False)
    assert built.diagram.HasSubsystemNamed("image_faults")
