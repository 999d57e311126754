"""The closed-loop diagrams: scenarios, factories and short runs."""

import dataclasses
import pathlib

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Integrator, LogVectorOutput

from diagrams.coastline import (
    DesiredCoastlineFeatures,
    DesiredCoastlineFrame,
    InitialCoastlineState,
    MakeCoastlineTrackingDiagram,
)
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.scenario_io import LoadScenario, SaveScenario, overrides_to_yaml
from diagrams.scenarios import (
    CoastlineTrackingScenario,
    DeformableTargetScenario,
    SensingAndControlConfig,
)
from diagrams.simulation import RunScenario, RunSimulation
from model.barriers import StateBarrierParams
from model.camera import CameraIntrinsics
from model.status import FeatureStatus


def _run(built, scenario):
    return RunScenario(built, scenario, progress=False)


def _mean_abs(series, mask):
    return float(np.nanmean(np.abs(series[mask])))


@pytest.fixture(scope="module")
def coastline_run():
    scenario = LoadScenario(data="duration: 12.0")
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    return scenario, built, _run(built, scenario)


def test_coastline_diagram_is_wired_and_named(coastline_run):
    _, built, _ = coastline_run
    diagram = built.diagram
    assert diagram.get_name() == "coastline_tracking"
    for name in (
        "coastline",
        "quadrotor",
        "cascaded_pid",
        "camera",
        "feature_extractor",
        "vs_nmpc",
        "level_camera_twist",
    ):
        assert diagram.HasSubsystemNamed(name), name
    assert set(built.loggers) == {
        "features",
        "status",
        "camera_twist",
        "mpc_stats",
        "vehicle_state",
    }


def test_coastline_run_keeps_the_sea_in_view_and_converges(coastline_run):
    """12 s along the coast at 1.5 m/s, from 5 m landward and 17 degrees of
    yaw: the errors fall, and end within the bounds below."""
    scenario, _, result = coastline_run
    assert result.termination == "completed"
    assert result.summary["simulated_time"] == pytest.approx(12.0)
    # The sea stays in view: the normal status of a coastline is PARTIAL.
    # In the first second the drone banks hard (up to ~17 degrees) to take
    # up the 5 m and the yaw, and a few frames are DEGENERATE (the tilted
    # image does not cover the level window; the NMPC holds its plan).
    # The barriers are never reached.
    settled = result.times > 1.5
    assert np.all(result.status[settled] == FeatureStatus.PARTIAL)
    assert np.mean(result.status == FeatureStatus.PARTIAL) > 0.9
    assert result.summary["min_L1"] > 0.5
    assert result.summary["min_L2"] > 0.5
    # The NMPC solved every step it had features for.
    has_features = result.status == FeatureStatus.PARTIAL
    assert np.all(result.mpc_stats[has_features & settled, 0] == 1.0)
    e = result.errors
    first = int(np.flatnonzero(np.isfinite(e.centroid_u))[0])
    late = result.times > 8.0
    assert _mean_abs(e.centroid_u, late) < 0.2 * abs(e.centroid_u[first])
    assert _mean_abs(e.angle, late) < 0.5 * abs(e.angle[first])
    # Bounds on the last third (measured: 7.3 px, 0.065, 2.9 deg).
    assert result.summary["tail_mean_abs_centroid_u"] < 10.0
    assert result.summary["tail_mean_abs_area"] < 0.15
    assert result.summary["tail_mean_abs_angle"] < 3.0
    # It flew along the coast, at its altitude.
    path = result.vehicle_state
    assert path[-1, 0] - path[0, 0] > 12.0
    assert np.all(np.abs(path[:, 2] - scenario.altitude) < 1.0)
    assert np.all(np.isfinite(path))


def test_desired_and_initial_coastline_state(coastline_run):
    scenario, built, _ = coastline_run
    desired = DesiredCoastlineFeatures(scenario)
    np.testing.assert_allclose(built.x_desired, desired)
    # The window polygon (corners, crossings, arc samples): the sea is on the
    # image's left, the vertex mean on the waterline's row middle, and the
    # reference vertices on the straight waterline (x = 0) above the middle.
    frame = DesiredCoastlineFrame(scenario)
    assert desired[0] < -0.15 and abs(desired[1]) < 1e-6
    np.testing.assert_allclose(frame.vertices[:2, 0], 0.0, atol=1e-3)
    assert np.all(frame.vertices[:2, 1] < 0) and desired[3] < 0
    # The paper's polygon (the clipped outline resampled as a whole): the
    # straight waterline is aligned.
    whole = dataclasses.replace(
        scenario,
        extractor=dataclasses.replace(scenario.extractor, window_polygon=False),
    )
    desired = DesiredCoastlineFeatures(whole)
    assert desired[0] < -0.15 and abs(desired[1]) < 1e-6 and abs(desired[3]) < 1e-6
    state = InitialCoastlineState(scenario)
    assert state[2] == scenario.altitude
    assert state[5] == pytest.approx(scenario.initial_yaw_error)
    # Moving the waterline right in the image grows the sea region.
    shifted = dataclasses.replace(scenario, waterline_offset=0.2)
    assert DesiredCoastlineFeatures(shifted)[2] > desired[2]


def test_deformable_target_run_converges():
    scenario = LoadScenario(
        data="duration: 8.0", scenario_type=DeformableTargetScenario
    )
    built = MakeDeformableTargetDiagram(scenario, record_video=False)
    assert built.diagram.get_name() == "deformable_target_tracking"
    result = _run(built, scenario)
    assert result.termination == "completed"
    after_start = result.times > 0.2
    assert np.all(result.status[after_start] == FeatureStatus.VALID)
    e = result.errors
    early = (result.times > 0.1) & (result.times < 1.0)
    late = result.times > 6.0
    for name in ("centroid_u", "centroid_v"):
        series = getattr(e, name)
        assert _mean_abs(series, late) < 0.2 * _mean_abs(series, early), name
    # Measured: about 1 px at the end from 48 px; the breathing blob keeps
    # the area error near its breathing amplitude.
    assert result.summary["tail_mean_abs_centroid_u"] < 5.0
    assert result.summary["tail_mean_abs_centroid_v"] < 5.0
    # Roll and pitch held at zero all along.
    np.testing.assert_array_equal(result.vehicle_state[:, 3:5], 0.0)


def test_scenarios_round_trip_through_yaml(tmp_path):
    for scenario_type in (CoastlineTrackingScenario, DeformableTargetScenario):
        scenario = scenario_type()
        scenario.seed = 5
        scenario.mpc.horizon = 12
        path = tmp_path / f"{scenario_type.__name__}.yaml"
        SaveScenario(scenario, path)
        loaded = LoadScenario(filename=path, scenario_type=scenario_type)
        # (SimulatorConfig has no __eq__: compare the YAML.)
        assert yaml_dump_typed(loaded) == yaml_dump_typed(scenario)
        assert loaded.seed == 5 and loaded.mpc.horizon == 12


def test_overrides_layer_on_file(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text("seed: 3\nmpc:\n  horizon: 14\n")
    scenario = LoadScenario(
        filename=path,
        data=overrides_to_yaml(["mpc.horizon=8", "wind_W=[1.0, 0.0, 0.0]"]),
    )
    assert scenario.seed == 3
    assert scenario.mpc.horizon == 8
    assert scenario.wind_W == [1.0, 0.0, 0.0]


@pytest.mark.parametrize(
    "document, field",
    [
        ("mpc:\n  horzion: 3\n", "mpc.horzion"),
        ("mpc:\n  horizon: 0\n", "MpcConfig.horizon"),
        ("camera:\n  frame_rate: fast\n", "camera.frame_rate"),
        ("altitude: -3\n", "altitude"),
        ("wind_W: [1.0, a, 0.0]\n", "wind_W[1]"),
        ("coastline:\n  waves:\n  - {amplitude: -1.0}\n", "waves[0].amplitude"),
        (
            "faults:\n  calibration:\n    focal_scale: [1.0, -1.0]\n",
            "CalibrationErrorConfig.focal_scale",
        ),
    ],
)
def test_bad_scenario_file_names_the_field(tmp_path, document, field):
    path = tmp_path / "bad.yaml"
    path.write_text(document)
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        LoadScenario(filename=path)


def test_missing_scenario_file_is_named(tmp_path):
    with pytest.raises(ValueError, match="nowhere.yaml"):
        LoadScenario(filename=tmp_path / "nowhere.yaml")


def test_run_stops_with_a_reason_on_non_finite_state():
    # An integrator fed +inf: its state is non-finite after the first step
    # (a fixed-step integrator; error control would shrink the step first).
    builder = DiagramBuilder()
    blow_up = builder.AddSystem(ConstantVectorSource(np.full(4, np.inf)))
    integrator = builder.AddSystem(Integrator(4))
    builder.Connect(blow_up.get_output_port(), integrator.get_input_port())
    loggers = {
        key: LogVectorOutput(integrator.get_output_port(), builder)
        for key in ("features", "vehicle_state")
    }
    for key, size in (("status", 1), ("camera_twist", 6), ("mpc_stats", 8)):
        source = builder.AddSystem(ConstantVectorSource(np.zeros(size)))
        loggers[key] = LogVectorOutput(source.get_output_port(), builder)
    diagram = builder.Build()
    fixed_step = SimulatorConfig(
        integration_scheme="explicit_euler",
        max_step_size=0.01,
        use_error_control=False,
    )
    result = RunSimulation(
        diagram,
        loggers,
        5.0,
        np.zeros(4),
        CameraIntrinsics(),
        StateBarrierParams(),
        fixed_step,
        progress=False,
    )
    assert result.termination.startswith("non-finite state")
    assert result.summary["simulated_time"] < 0.1
    with pytest.raises(ValueError, match="duration"):
        RunSimulation(
            diagram,
            loggers,
            -1.0,
            np.zeros(4),
            CameraIntrinsics(),
            StateBarrierParams(),
        )


def _coastline_with(*documents):
    scenario = LoadScenario(data=list(documents))
    built = MakeCoastlineTrackingDiagram(scenario, record_video=True)
    return scenario, built


def test_barrier_and_extractor_follow_the_camera_intrinsics():
    """One source: the camera's intrinsics, with the calibration error,
    give the extractor's, the recorder's and the barrier's geometry."""
    inset = CoastlineTrackingScenario().extractor.level_window_inset
    default_fov = CameraIntrinsics().field_of_view(inset)
    narrow = "camera:\n  intrinsics:\n    fx: 300.0\n    fy: 300.0\n"
    miscalibrated = (
        "faults:\n  calibration:\n    focal_scale: [1.1, 0.9]\n"
        "    principal_point_offset: [4.0, -3.0]\n"
    )
    for documents in ([narrow], [narrow, miscalibrated]):
        scenario, built = _coastline_with(*documents)
        believed = scenario.believed_intrinsics()
        fov = built.diagram.GetSubsystemByName("vs_nmpc").mpc.barrier.fov_bounds
        np.testing.assert_allclose(fov, believed.field_of_view(inset))
        assert not np.allclose(fov, default_fov)
        extractor = built.diagram.GetSubsystemByName("feature_extractor")
        assert extractor.intrinsics == believed
        assert built.recorder.intrinsics == believed
        camera = built.diagram.GetSubsystemByName("camera")
        assert camera.config.intrinsics == scenario.camera.intrinsics
    # The calibration error moves the field of view from the camera's.
    assert believed != scenario.camera.intrinsics
    assert believed.fx == pytest.approx(330.0) and believed.cy == 237.0
    assert not np.allclose(fov, scenario.camera.intrinsics.field_of_view(inset))


@pytest.mark.parametrize("controller", ["vs_nmpc", "moments_ibvs"])
def test_every_controller_runs_at_the_prediction_step(controller):
    scenario = LoadScenario(
        data=["mpc:\n  dt: 0.1\n", f"controller: {controller}\n"],
        scenario_type=DeformableTargetScenario,
    )
    built = MakeDeformableTargetDiagram(scenario, record_video=False)
    system = built.diagram.GetSubsystemByName(controller)
    period = system.GetUniquePeriodicDiscreteUpdateAttribute().period_sec()
    assert period == scenario.mpc.dt == 0.1


@pytest.mark.parametrize(
    "document, field",
    [
        ("mpc_rate: 20.0\n", "mpc_rate is not a field"),
        ("extractor_intrinsics:\n  fx: 250.0\n", "extractor_intrinsics is not a field"),
        (
            "faults:\n  calibration:\n    principal_point_offset: [1.0]\n",
            "CalibrationErrorConfig.principal_point_offset",
        ),
        ("faults:\n  wind: 3.0\n", "faults.wind is not a field"),
        (
            "visualization:\n  meshcat:\n    publish_contacts: true\n",
            "MeshcatAndVideoConfig.meshcat.publish_contacts",
        ),
        (
            "visualization:\n  meshcat:\n    publish_period: 0.0\n",
            "MeshcatAndVideoConfig.meshcat.publish_period",
        ),
        (
            # A long focal length: 0.5 leaves no window of the narrow view.
            "camera:\n  intrinsics: {fx: 600.0, fy: 600.0}\n"
            "extractor:\n  level_window_inset: [0.5, 0.5]\n",
            "extractor.level_window_inset",
        ),
    ],
)
def test_shared_sections_name_the_bad_field(document, field):
    for scenario_type in (CoastlineTrackingScenario, DeformableTargetScenario):
        with pytest.raises(ValueError, match=field):
            LoadScenario(data=document, scenario_type=scenario_type)


def test_both_scenarios_share_the_sensing_and_control_fields():
    shared = {f.name for f in dataclasses.fields(SensingAndControlConfig)}
    assert "mpc_rate" not in shared and "extractor_intrinsics" not in shared
    for scenario_type in (CoastlineTrackingScenario, DeformableTargetScenario):
        assert issubclass(scenario_type, SensingAndControlConfig)
        assert shared <= {f.name for f in dataclasses.fields(scenario_type)}
    # Subclasses change defaults, not the fields: the coastline's window.
    assert min(CoastlineTrackingScenario().extractor.level_window_inset) > 0
    assert max(DeformableTargetScenario().extractor.level_window_inset) == 0


SCENARIO_FILES = sorted(
    (pathlib.Path(__file__).resolve().parents[1] / "scenarios").glob("*.yaml")
)


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda path: path.name)
def test_every_scenario_file_loads_and_round_trips(path, tmp_path):
    scenario_type = (
        DeformableTargetScenario
        if path.name.startswith("deformable")
        else CoastlineTrackingScenario
    )
    scenario = LoadScenario(filename=path, scenario_type=scenario_type)
    SaveScenario(scenario, tmp_path / "saved.yaml")
    saved = LoadScenario(filename=tmp_path / "saved.yaml", scenario_type=scenario_type)
    assert yaml_dump_typed(saved) == yaml_dump_typed(scenario)


@pytest.mark.parametrize(
    "override, message",
    [
        # A run that never finishes: refused at load, naming the field.
        ("simulator.max_step_size=0", "simulator.max_step_size must be finite"),
        ("simulator.accuracy=-1", "simulator.accuracy must be positive"),
        ("simulator.integration_scheme=euler", "integration_scheme must be one of"),
        # Sizes beyond their caps, with the reason.
        ("mpc.horizon=10000", "mpc.horizon must be at most 200, got 10000: one"),
        ("extractor.num_vertices=500", "num_vertices must be at most 64"),
        (
            "extractor.segmentation.outline_spacing=0",
            "outline_spacing must be an integer in",
        ),
        ("camera.intrinsics.width=20000", "width must be at most 4096"),
        # One-line messages that say what is wrong.
        ("mpc.horizon=true", "mpc.horizon must be an integer, got True"),
        ("mpc.horizon=2.5", "mpc.horizon must be an integer, got 2.5"),
        ("mpc.horzion=3", "did you mean 'horizon'"),
        ("coastline.seed=5", "coastline.seed = 5 would be overridden by the top"),
        ("forward_speed", "'forward_speed' needs KEY=VALUE"),
    ],
)
def test_scenario_errors_are_one_line_and_name_the_field(override, message):
    with pytest.raises(ValueError, match=message) as error:
        LoadScenario(data=overrides_to_yaml([override]))
    assert "\n" not in str(error.value)


def test_numbers_with_exponents_are_numbers(tmp_path):
    """PyYAML reads 1e3 and 1e-6 as strings; they are floats here."""
    scenario = LoadScenario(data=overrides_to_yaml(["duration=1e3", "seed=2e0"]))
    assert scenario.duration == 1000.0 and scenario.seed == 2
    path = tmp_path / "tolerance.yaml"
    path.write_text("mpc: {horizon: 1.2e1, tolerance: 1e-6}\n")
    scenario = LoadScenario(filename=path)
    assert scenario.mpc.horizon == 12 and scenario.mpc.tolerance == 1e-6


def test_yaml_syntax_errors_name_the_line_and_scenario_files_their_program(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("seed: 1\nmpc:\n  horizon: [3,\n")
    with pytest.raises(ValueError, match="broken.yaml, line 4"):
        LoadScenario(filename=path)
    coastline_file = SCENARIO_FILES[0].parent / "coastline_windy.yaml"
    with pytest.raises(ValueError, match="examples/track_coastline.py runs those"):
        LoadScenario(filename=coastline_file, scenario_type=DeformableTargetScenario)


def test_a_section_seed_agreeing_with_the_seed_loads_and_is_not_saved(tmp_path):
    scenario = LoadScenario(data=overrides_to_yaml(["coastline.seed=5", "seed=5"]))
    assert scenario.seed == 5
    SaveScenario(scenario, tmp_path / "saved.yaml")
    text = (tmp_path / "saved.yaml").read_text()
    assert text.count("seed:") == 1 and "seed: 5" in text
    assert LoadScenario(filename=tmp_path / "saved.yaml").seed == 5
