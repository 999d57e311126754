"""The examples as programs: one-line errors, reruns, signals, exit codes."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import av
import numpy as np
import pytest
from conftest import EXAMPLES, load_example

SCENARIOS = pathlib.Path(__file__).resolve().parents[1] / "scenarios"


def _command(name, *args):
    return [sys.executable, str(EXAMPLES / f"{name}.py"), *args]


@pytest.mark.parametrize("name", ["track_coastline", "track_deformable_target"])
def test_every_flag_has_help_and_its_default(name, capsys):
    with pytest.raises(SystemExit):
        load_example(name).main(["--help"])
    text = capsys.readouterr().out.split("options:")[1]
    entries = [e for e in text.split("\n  -") if e.strip() and "--help" not in e]
    assert len(entries) >= 9
    for entry in entries:
        assert "default" in entry, entry


@pytest.mark.parametrize(
    "name, arguments, message",
    [
        ("track_coastline", ["--set", "forward_speed"], "needs KEY=VALUE"),
        ("track_coastline", ["--set", "mpc.horizon=true"], "must be an integer"),
        ("track_coastline", ["--set", "mpc.horzion=3"], "did you mean 'horizon'"),
        ("track_coastline", ["--set", "coastline.seed=5"], "top-level seed"),
        ("track_coastline", ["--scenario", "nowhere.yaml"], "does not exist"),
        ("track_coastline", ["--duration", "soon"], "--duration: invalid float"),
        (
            "track_deformable_target",
            ["--scenario", str(SCENARIOS / "coastline_windy.yaml")],
            "examples/track_coastline.py runs those",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(name, arguments, message, capsys, tmp_path):
    try:
        code = load_example(name).main([*arguments, "--output-dir", str(tmp_path)])
    except SystemExit as exit:  # argparse's own errors
        code = exit.code
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert message in err


def test_debug_prints_the_traceback(capsys, tmp_path):
    main = load_example("track_coastline").main
    assert main(["--set", "mpc.horizon=0", "--output-dir", str(tmp_path), "--debug"])
    err = capsys.readouterr().err
    assert "Traceback" in err and "error: " in err


def test_no_valid_frame_exits_non_zero(tmp_path, capsys):
    """A target never in view: status failed, nulls, exit 1."""
    code = load_example("track_deformable_target").main(
        ["--duration", "0.5", "--no-meshcat", "--no-video", "--output-dir",
         str(tmp_path), "--set", "initial_pose=[80.0, 80.0, 9.0, 0.0, 0.0, 0.0]"]
    )  # fmt: skip
    assert code == 1
    assert "no frame had a valid target" in capsys.readouterr().err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["final_centroid_u"] is None


def test_a_rerun_never_mixes_files_with_an_earlier_run(tmp_path):
    first = subprocess.run(
        _command("track_coastline", "--duration", "0.5", "--output-dir", str(tmp_path)),
        capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    assert "Meshcat: http" in first.stdout
    earlier = set(os.listdir(tmp_path))
    assert {"camera_view.mp4", "replay.html", "summary.json"} <= earlier
    again = _command(
        "track_coastline", "--duration", "0.5", "--no-meshcat", "--no-video",
        "--output-dir", str(tmp_path),
    )  # fmt: skip
    refused = subprocess.run(again, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2
    assert "holds an earlier run" in refused.stderr
    assert set(os.listdir(tmp_path)) == earlier
    subprocess.run(
        [*again, "--overwrite"], capture_output=True, timeout=300, check=True
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert sorted(os.listdir(tmp_path)) == summary["files"]
    assert "camera_view.mp4" not in summary["files"]
    assert "replay.html" not in summary["files"]
    assert summary["simulated_time"] == pytest.approx(0.5)


def test_sigterm_stops_the_run_and_writes_what_was_simulated(tmp_path):
    process = subprocess.Popen(
        _command(
            "track_coastline", "--duration", "30", "--no-meshcat",
            "--output-dir", str(tmp_path),
        ),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 240
    try:
        # Progress lines ("simulated 3.5 / 30.0 s") come every 3 s or so.
        for line in process.stderr:
            if line.startswith("simulated") and float(line.split()[1]) >= 3.0:
                break
            assert time.monotonic() < deadline, "no progress"
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=120)
    finally:
        process.kill()
    assert process.returncode == 128 + signal.SIGTERM
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["termination"] == "interrupted by SIGTERM"
    assert 3.0 <= summary["simulated_time"] < 30.0
    data = np.load(tmp_path / "data.npz")
    assert data["times"][-1] == pytest.approx(summary["simulated_time"], abs=0.05)
    assert np.all(np.isfinite(data["vehicle_state"]))
    with av.open(str(tmp_path / "camera_view.mp4")) as video:
        assert video.duration / 1e6 == pytest.approx(summary["simulated_time"], abs=0.3)
    assert not list(tmp_path.glob(".*.partial"))
