"""Run folders: checked before the run, written safely, summary last."""

import json
import os

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from control.config import STATS_FIELDS
from diagrams.outputs import RUN_FILES, RunFolder, WriteRunOutputs
from diagrams.scenarios import CoastlineTrackingScenario
from diagrams.simulation import FEATURE_COLUMNS, RunSimulation
from model.barriers import StateBarrierParams
from model.camera import CameraIntrinsics
from model.status import FeatureStatus
from systems.quadrotor_plant import QuadrotorState


def _constant_run(status: FeatureStatus, duration=1.0, stop_requested=None):
    """A run of constant logs: features, a status, twist, stats, a state."""
    builder = DiagramBuilder()
    loggers = {}
    values = {
        "features": [0.0, 0.0, np.log(0.5), 0.0],
        "status": [float(status)],
        "camera_twist": np.zeros(6),
        "mpc_stats": np.zeros(len(STATS_FIELDS)),
        "vehicle_state": np.r_[0.0, 0.0, 10.0, np.zeros(9)],
    }
    for key, value in values.items():
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value)))
        loggers[key] = LogVectorOutput(source.get_output_port(), builder, 0.05)
    return RunSimulation(
        builder.Build(),
        loggers,
        duration,
        np.array([0.1, 0.0, np.log(0.6), 0.0]),
        CameraIntrinsics(),
        StateBarrierParams(),
        progress=False,
        stop_requested=stop_requested,
    )


def _strict_json(path):
    """The JSON of ``path``, refusing NaN and Infinity literals."""

    def refuse(constant):
        raise ValueError(f"{constant} in {path.name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_a_folder_is_refused_if_a_file_unwritable_or_holding_a_run(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        RunFolder(tmp_path / "file")
    with pytest.raises(ValueError, match="not writable"):
        RunFolder(tmp_path / "file" / "below")
    run = tmp_path / "run"
    RunFolder(run)
    (run / "summary.json").write_text("{}")
    (run / ".camera_view.mp4.partial").write_text("")
    (run / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="holds an earlier run .*--overwrite"):
        RunFolder(run)
    folder = RunFolder(run, overwrite=True)
    assert sorted(os.listdir(run)) == ["notes.txt"], "only the run's files go"
    assert folder.earlier_run_files() == []
    assert set(RUN_FILES) >= {"summary.json", "camera_view.mp4", "replay.html"}


def test_files_appear_only_when_complete(tmp_path):
    folder = RunFolder(tmp_path)
    with pytest.raises(RuntimeError), folder.Writing("data", "data.npz") as path:
        path.write_text("half")
        assert not (tmp_path / "data.npz").exists()
        raise RuntimeError("the writer failed")
    assert os.listdir(tmp_path) == []
    with folder.Writing("data", "data.npz") as path:
        path.write_text("whole")
    assert os.listdir(tmp_path) == ["data.npz"]
    assert folder.written == {"data": tmp_path / "data.npz"}


def test_no_valid_frame_fails_and_the_summary_is_strict_json(tmp_path):
    result = _constant_run(FeatureStatus.LOST)
    assert result.outcome == "failed"
    assert result.termination == "no frame had a valid target"
    written = WriteRunOutputs(RunFolder(tmp_path), result, CoastlineTrackingScenario())
    assert written.status == "failed"
    summary = _strict_json(tmp_path / "summary.json")
    assert summary["status"] == "failed"
    assert summary["final_centroid_u"] is None
    assert summary["tail_mean_abs_area"] is None
    assert summary["units"]["tail_mean_abs_centroid_u"] == "px"
    assert summary["files"] == sorted(os.listdir(tmp_path))


def test_data_names_every_column_and_unit(tmp_path):
    result = _constant_run(FeatureStatus.VALID)
    assert result.outcome == "completed"
    WriteRunOutputs(RunFolder(tmp_path), result, CoastlineTrackingScenario())
    data = np.load(tmp_path / "data.npz")
    assert tuple(data["features_columns"]) == FEATURE_COLUMNS
    assert tuple(data["mpc_stats_columns"]) == STATS_FIELDS
    assert tuple(data["vehicle_state_columns"]) == QuadrotorState.get_fields()
    assert tuple(data["camera_twist_columns"]) == ("vx", "vy", "vz", "wx", "wy", "wz")
    assert data["status_names"][FeatureStatus.PARTIAL] == "PARTIAL"
    units = json.loads(str(data["units"]))
    assert units["vehicle_state"][:4] == ["m", "m", "m", "rad"]
    assert units["vehicle_state"][9] == "rad/s"
    for name in data.files:
        if not name.endswith(("_columns", "_names")) and name != "units":
            assert name in units, name
            if data[name].ndim == 2:
                assert len(data[f"{name}_columns"]) == data[name].shape[1], name
    # The distance to the field-of-view edge, in margins: x~ = 0 is the
    # view's centre, far inside.
    assert np.all(data["error_fov_margins"][1:] > 1.0)
    summary = _strict_json(tmp_path / "summary.json")
    assert summary["status"] == "completed" and summary["min_fov_margins"] > 1.0


def test_a_stop_request_ends_the_run_between_steps():
    requests = iter([None, None, "interrupted by SIGTERM"])
    result = _constant_run(
        FeatureStatus.VALID, duration=5.0, stop_requested=lambda: next(requests)
    )
    assert result.outcome == "interrupted"
    assert result.termination == "interrupted by SIGTERM"
    assert result.summary["simulated_time"] == pytest.approx(1.0)
    assert result.times[-1] == pytest.approx(1.0)
