"""A coastline from a shoreline file: reading, smoothing, the sea polygon,
the start above the first point, and a closed-loop run over a hand-drawn
shore with the controller's defaults."""

import math
import pathlib

import numpy as np
import pytest

from diagrams.coastline import (
    DesiredCoastlineFrame,
    InitialCoastlineState,
    MakeCoastlineTrackingDiagram,
)
from diagrams.scenario_io import LoadScenario
from diagrams.simulation import RunScenario
from model.status import FeatureStatus
from vision.contours import CoastlineConfig, contour_at, waterline_at
from vision.shoreline import read_shoreline_file

REPOSITORY = pathlib.Path(__file__).resolve().parents[1]
COVE_SCENARIO = REPOSITORY / "scenarios" / "coastline_cove.yaml"
COVE = REPOSITORY / "scenarios" / "shorelines" / "cove.csv"


def _write(path, rows, header="x_m,y_m"):
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def _arc(tmp_path, radius=120.0, spacing=15.0, sweep=1.2):
    """A circular arc turning left (landward) sampled every ``spacing``."""
    angles = np.arange(0.0, sweep, spacing / radius)
    points = radius * np.stack([np.sin(angles), 1.0 - np.cos(angles)], axis=1)
    rows = [f"{x:.6f},{y:.6f}" for x, y in points]
    return _write(tmp_path / "arc.csv", rows), points, radius


def _signed_area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.mark.parametrize(
    "rows, header, message",
    [
        (["0,0", "10,0", "20,0", "30,0"], "x,y", "header must be 'x_m,y_m'"),
        (["0,0", "10,0", "20"], "x_m,y_m", "row 4: expected two finite numbers"),
        (["0,0", "10,nan", "20,0", "30,0"], "x_m,y_m", "row 3"),
        (["0,0", "10,0", "20,0"], "x_m,y_m", "at least 4 points"),
        (["0,0", "10,0", "10,0", "30,0"], "x_m,y_m", "row 4: the point repeats"),
    ],
)
def test_a_bad_file_is_refused_naming_it(tmp_path, rows, header, message):
    path = _write(tmp_path / "bad.csv", rows, header)
    with pytest.raises(ValueError, match=message) as error:
        CoastlineConfig(shoreline_file=str(path))
    assert "bad.csv" in str(error.value) and "\n" not in str(error.value)


def test_a_missing_or_self_crossing_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        CoastlineConfig(shoreline_file=str(tmp_path / "none.csv"))
    loop = ["0,0", "40,0", "40,40", "20,40", "20,-20", "20,-60"]
    path = _write(tmp_path / "loop.csv", loop)
    with pytest.raises(ValueError, match="crosses itself"):
        CoastlineConfig(shoreline_file=str(path))


def test_the_smoothed_shore_runs_through_the_points_equally_spaced(tmp_path):
    path, points, radius = _arc(tmp_path)
    config = CoastlineConfig(shoreline_file=str(path), waves=[], tide_amplitude=0.0)
    line = waterline_at(config, 0.0)
    steps = np.linalg.norm(np.diff(line.rest, axis=0), axis=1)
    np.testing.assert_allclose(steps, steps.mean(), rtol=1e-3)
    # On the file's stretch the curve is the circle the points lie on.
    on_file = (line.abscissa >= 0.0) & (line.abscissa <= line.abscissa[-1] - 100.0)
    center = np.array([0.0, radius])
    distance = np.linalg.norm(line.rest[on_file] - center, axis=1)
    np.testing.assert_allclose(distance, radius, atol=0.02)
    # Every point of the file is on the curve (the polyline of its samples).
    a, b = line.rest[:-1], line.rest[1:]
    for point in points:
        s = np.clip(np.sum((point - a) * (b - a), axis=1) / steps**2, 0.0, 1.0)
        gap = np.linalg.norm(a + s[:, None] * (b - a) - point, axis=1).min()
        assert gap < 0.01
    # The tangents are the curve's finite differences; the sea is on the
    # right of travel (away from the circle's centre, the land).
    secant = np.gradient(line.rest, axis=0)
    secant /= np.linalg.norm(secant, axis=1, keepdims=True)
    np.testing.assert_allclose(line.tangents, secant, atol=2e-3)
    outward = (line.rest[on_file] - center) / radius
    np.testing.assert_allclose(line.sea_normals[on_file], outward, atol=2e-3)
    # Past the ends the shore runs on straight for 100 m.
    assert line.abscissa[0] == pytest.approx(-100.0)
    before = line.abscissa < 0
    np.testing.assert_allclose(
        line.tangents[before], [[1.0, 0.0]] * before.sum(), atol=1e-3
    )


def test_waves_move_the_shore_along_its_normals_and_the_sea_is_ccw(tmp_path):
    path, _, _ = _arc(tmp_path)
    config = CoastlineConfig(shoreline_file=str(path))
    for t in (0.0, 4.1, 17.0):
        line = waterline_at(config, t)
        displacement = line.points - line.rest
        along = np.sum(displacement * line.tangents, axis=1)
        np.testing.assert_allclose(along, 0.0, atol=1e-9)
        h = 1e-5
        finite_difference = (
            contour_at(config, t + h)[0] - contour_at(config, t - h)[0]
        ) / (2 * h)
        p, v = contour_at(config, t)
        np.testing.assert_allclose(v, finite_difference, atol=1e-6)
        assert _signed_area(p[:, :2]) > 0  # counter-clockwise seen from above
        # The sea side: a point 30 m off the shore's middle to its right is
        # inside the polygon, one 30 m to its left is not.
        import cv2

        middle = len(line.points) // 2
        polygon = p[:, :2].astype(np.float32)
        sea = line.rest[middle] + 30.0 * line.sea_normals[middle]
        land = line.rest[middle] - 30.0 * line.sea_normals[middle]
        assert cv2.pointPolygonTest(polygon, tuple(map(float, sea)), False) > 0
        assert cv2.pointPolygonTest(polygon, tuple(map(float, land)), False) < 0


def test_a_relative_file_is_taken_from_the_scenario_folder(tmp_path):
    path, _, _ = _arc(tmp_path)
    (tmp_path / "sub").mkdir()
    scenario_file = tmp_path / "sub" / "arc.yaml"
    scenario_file.write_text("coastline:\n  shoreline_file: ../arc.csv\n")
    scenario = LoadScenario(filename=scenario_file)
    assert scenario.coastline.shoreline_file == str(path.resolve())


def test_the_drone_starts_above_the_first_point_heading_along_it():
    scenario = LoadScenario(filename=COVE_SCENARIO)
    first = read_shoreline_file(COVE)[0]
    state = InitialCoastlineState(scenario)
    line = waterline_at(scenario.coastline, 0.0)
    i = int(np.argmin(np.abs(line.abscissa)))
    # initial_lateral_error landward (the land is on the left of travel),
    # from the waterline (the rest shore moved by the waves at t = 0).
    offset = state[:2] - first
    waves = line.points[i] - line.rest[i]
    assert offset @ line.sea_normals[i] == pytest.approx(
        waves @ line.sea_normals[i] - scenario.initial_lateral_error, abs=0.1
    )
    assert abs(offset @ line.tangents[i]) < 0.02
    heading = math.atan2(line.tangents[i][1], line.tangents[i][0])
    assert state[5] == pytest.approx(heading + scenario.initial_yaw_error, abs=0.01)
    assert state[2] == scenario.altitude
    # The desired view mirrors the generated coast's: the sea on the right.
    mirrored = DesiredCoastlineFrame(scenario).state
    generated = DesiredCoastlineFrame(LoadScenario()).state
    np.testing.assert_allclose(mirrored[0], -generated[0], atol=1e-6)
    np.testing.assert_allclose(mirrored[1:], generated[1:], atol=1e-6)


def test_the_default_controller_follows_a_hand_drawn_shore():
    """20 s of scenarios/coastline_cove.yaml, the controller's defaults: the
    shore in view in nearly every frame and the centroid error small once
    the start's 5 m and 17 degrees are taken up."""
    scenario = LoadScenario(filename=COVE_SCENARIO, data="duration: 20.0")
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    result = RunScenario(built, scenario)
    assert result.termination == "completed"
    in_view = np.isin(result.status, [FeatureStatus.PARTIAL, FeatureStatus.VALID])
    assert np.mean(in_view) > 0.95
    assert result.summary["min_L1"] > 0.5 and result.summary["min_L2"] > 0.5
    late = result.times > 8.0
    assert np.nanmean(np.abs(result.errors.centroid_u[late])) < 25.0
    assert np.nanmean(np.abs(result.errors.centroid_v[late])) < 25.0
    # It travelled along the shore, at its altitude.
    line = waterline_at(scenario.coastline, 0.0)
    start, end = result.vehicle_state[0, :2], result.vehicle_state[-1, :2]
    progress = [
        line.abscissa[np.argmin(np.linalg.norm(line.rest - p, axis=1))]
        for p in (start, end)
    ]
    assert progress[1] - progress[0] > 20.0
    assert np.all(np.abs(result.vehicle_state[:, 2] - scenario.altitude) < 1.0)
