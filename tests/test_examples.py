"""Smoke runs of the examples: every promised file, and the replay renders."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from browser import chromium, screenshot

from diagrams.scenario_io import LoadScenario
from diagrams.scenarios import DeformableTargetScenario

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
PROMISED = [
    "replay.html",
    "errors.png",
    "path_3d.png",
    "camera_view.mp4",
    "data.npz",
    "summary.json",
    "scenario.yaml",
]


def _run_example(name, *args, timeout=300):
    return subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=True,
    )


@pytest.fixture(scope="module")
def coastline_output(tmp_path_factory):
    output = tmp_path_factory.mktemp("coastline")
    run = _run_example(
        "track_coastline.py", "--duration", "1.5", "--output-dir", str(output)
    )
    return output, run


def test_coastline_smoke_run_writes_every_promised_file(coastline_output):
    output, run = coastline_output
    for name in PROMISED:
        path = output / name
        assert path.is_file() and path.stat().st_size > 0, name
    assert "Meshcat: http" in run.stdout
    summary = json.loads((output / "summary.json").read_text())
    assert summary["termination"] == "completed"
    assert summary["simulated_time"] == pytest.approx(1.5)
    data = np.load(output / "data.npz")
    assert data["features"].shape[1] == 4
    assert data["vehicle_state"].shape[1] == 12
    assert np.all(np.isfinite(data["vehicle_state"]))
    # The scenario as run reloads, with the --duration override.
    scenario = LoadScenario(filename=output / "scenario.yaml")
    assert scenario.duration == 1.5


@pytest.mark.skipif(chromium() is None, reason="needs chromium (.ci/run installs it)")
def test_replay_renders_a_non_blank_canvas_in_chromium(coastline_output):
    output, _ = coastline_output
    image = screenshot(output / "replay.html", budget_ms=1000).astype(float)
    assert image.reshape(-1, 3).std(axis=0).max() > 20
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    sea = (b > 120) & (b > r + 60)
    sand = (r > 150) & (g > 130) & (b < r - 20)
    assert sea.mean() > 0.02, "no sea drawn"
    assert sand.mean() > 0.02, "no land drawn"


def test_deformable_target_example_headless(tmp_path):
    _run_example(
        "track_deformable_target.py",
        "--target", "rotating_star",
        "--duration", "1.0",
        "--no-meshcat",
        "--seed", "4",
        "--output-dir", str(tmp_path),
    )  # fmt: skip
    for name in PROMISED:
        assert (tmp_path / name).is_file() == (name != "replay.html"), name
    scenario = LoadScenario(
        filename=tmp_path / "scenario.yaml", scenario_type=DeformableTargetScenario
    )
    assert scenario.target_preset == "rotating_star" and scenario.seed == 4


@pytest.mark.parametrize(
    "name", ["track_coastline.py", "track_deformable_target.py", "print_model.py"]
)
def test_help_prints_the_docstring(name):
    run = _run_example(name, "--help", timeout=60)
    assert "usage:" in run.stdout
    assert "Example" in run.stdout


def test_bad_override_fails_with_the_field_named(tmp_path):
    run = subprocess.run(
        [sys.executable, str(EXAMPLES / "track_coastline.py"), "--no-meshcat",
         "--set", "mpc.horizon=0", "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode != 0
    assert "MpcConfig.horizon" in run.stderr


def test_print_model_prints_the_state():
    run = _run_example("print_model.py", "--vertices", "5", timeout=60)
    assert "state x~" in run.stdout
    assert "row 3 ratio" in run.stdout


def test_controller_comparison_smoke_run(tmp_path):
    run = _run_example(
        "compare_controllers.py", "--seeds", "0", "--duration", "2.0",
        "--output-dir", str(tmp_path),
    )  # fmt: skip
    report = json.loads((tmp_path / "comparison.json").read_text())
    controllers = {"vs_nmpc", "moments_nmpc", "moments_ibvs"}
    assert {r["controller"] for r in report["runs"]} == controllers
    assert all(r["termination"] == "completed" for r in report["runs"])
    for controller in controllers:
        assert np.isfinite(report["summary"][controller]["centroid_u"]["mean"])
    assert (tmp_path / "comparison.png").stat().st_size > 0
    assert "| moments_ibvs | angle [deg] |" in run.stdout
    # The task metrics, per run.
    for name in (
        "along_shore_speed",
        "altitude_error",
        "altitude_error_max",
        "valid_fraction",
        "hovers",
        "recoveries",
        "fov_exits",
        "barrier_margin_fraction",
    ):
        assert all(name in r for r in report["runs"]), name
    altitude = {r["controller"]: r["altitude_error"] for r in report["runs"]}
    # The NMPCs hold the altitude; the IBVS steers the area with vz, which
    # a window-cut sea does not have, and sinks (measured 1.1 m in these
    # 2 s, 3.7 m over 30 s: README).
    assert altitude["vs_nmpc"] < 1.0 and altitude["moments_nmpc"] < 1.0
    assert altitude["moments_ibvs"] > 0.5


def test_controller_comparison_on_a_deformable_target(tmp_path):
    run = _run_example(
        "compare_controllers.py", "--targets", "drifting_ellipse",
        "--controllers", "vs_nmpc", "moments_ibvs", "--seeds", "0",
        "--duration", "1.0", "--output-dir", str(tmp_path),
    )  # fmt: skip
    report = json.loads((tmp_path / "comparison.json").read_text())
    assert {(r["target_preset"], r["controller"]) for r in report["runs"]} == {
        ("drifting_ellipse", "vs_nmpc"),
        ("drifting_ellipse", "moments_ibvs"),
    }
    assert set(report["summary"]) == {
        "drifting_ellipse/vs_nmpc",
        "drifting_ellipse/moments_ibvs",
    }
    assert "along_shore_speed" not in report["summary"]["drifting_ellipse/vs_nmpc"]
    assert "| drifting_ellipse/moments_ibvs | angle [deg] |" in run.stdout
