"""The coastline autopilot's joint roll-pitch region (control/cascaded_pid.py,
diagrams/scenarios.py): inside what the level window tolerates, and what
it does in a steady wind."""

import math

import numpy as np

from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenario_io import LoadScenario, overrides_to_yaml
from diagrams.scenarios import (
    COASTLINE_TILT_REGION,
    COASTLINE_TILT_SHARE,
    CoastlineTrackingScenario,
)
from diagrams.simulation import RunScenario
from vision.tracking import ContourFeatureTracker


def test_the_region_lies_inside_what_the_window_tolerates():
    scenario = CoastlineTrackingScenario()
    pid = scenario.pid
    outliner = ContourFeatureTracker(scenario.extractor).outliner
    roll_max, pitch_max, q = COASTLINE_TILT_REGION
    assert (pid.tilt_region_roll, pid.tilt_region_pitch, pid.tilt_region_exponent) == (
        COASTLINE_TILT_SHARE * roll_max,
        COASTLINE_TILT_SHARE * pitch_max,
        q,
    )
    # Every point of the autopilot's region, out to its boundary and the
    # per-axis limit, keeps the window in view; the fitted region itself
    # reaches the window's limits (past them by 5 %, the frame is lost).
    for theta in np.linspace(0.0, 2.0 * math.pi, 721):
        c, s = math.cos(theta), math.sin(theta)
        scale = (abs(c) ** q + abs(s) ** q) ** (-1.0 / q)  # onto the boundary
        roll = float(
            np.clip(pid.tilt_region_roll * scale * c, -pid.max_tilt, pid.max_tilt)
        )
        pitch = pid.tilt_region_pitch * scale * s
        assert outliner.window_in_view(roll, pitch), (roll, pitch)
    assert not outliner.window_in_view(1.05 * roll_max, 0.0)
    assert not outliner.window_in_view(0.0, 1.05 * pitch_max)
    both = math.radians(9.7) * 1.05
    assert not outliner.window_in_view(both, both)


def test_a_steady_wind_from_the_sea_keeps_the_frames_valid():
    # 3 N across the shore takes 11.5 degrees of roll; the along-shore
    # pitch on top of it takes frames out of view without the joint region
    # (measured on seed 0: 74 % valid over 8 s, 99.4 % with it).
    def valid_fraction(overrides):
        scenario = LoadScenario(
            data=overrides_to_yaml(["duration=8.0", "wind_W=[0, -3, 0.0]", *overrides])
        )
        built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
        result = RunScenario(built, scenario, progress=False)
        assert result.termination == "completed"
        return result.summary["valid_fraction"]

    assert valid_fraction([]) >= 0.98
    assert valid_fraction(["pid.tilt_region_pitch=.inf"]) < 0.9
