"""Closed-loop coastline tracking: the paper's coastline study.

A quadrotor (3DR Iris class) with a downward camera flies along a wavy,
tidal coastline at a forward feed-forward speed while the visual-servoing
NMPC keeps the sea in view at the desired image configuration (waterline
straight up the image, the sea region at the desired centroid, area and
orientation). The loop: contour source -> camera -> OpenCV feature
extractor -> NMPC (barrier costs) -> heading-frame velocity command ->
cascaded P/PID -> quadrotor plant.

Writes to the output folder: replay.html (self-contained Meshcat replay),
errors.png and path_3d.png (the paper's figures), camera_view.mp4 (the
camera's view with the extracted polygon), data.npz (all time series),
summary.json (final errors) and scenario.yaml (the scenario as run).

Examples:
    python examples/track_coastline.py
    python examples/track_coastline.py --duration 10 --no-meshcat
    python examples/track_coastline.py --set forward_speed=2.5 --set seed=3
    python examples/track_coastline.py --scenario scenarios/coastline_windy.yaml
    python examples/track_coastline.py --scenario scenarios/coastline_miscalibrated.yaml
"""

import argparse
import sys

from pydrake.geometry import StartMeshcat

from diagrams.cli import RunExample, add_common_arguments, scenario_overrides
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenario_io import LoadScenario
from diagrams.scenarios import CoastlineTrackingScenario


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_common_arguments(parser, "output/coastline")
    args = parser.parse_args(argv)
    scenario = LoadScenario(
        filename=args.scenario,
        data=scenario_overrides(args),
        scenario_type=CoastlineTrackingScenario,
    )
    meshcat = None if args.no_meshcat else StartMeshcat()
    return RunExample(
        MakeCoastlineTrackingDiagram,
        scenario,
        args,
        meshcat,
        "coastline tracking (VS-NMPC with barrier costs)",
    )


if __name__ == "__main__":
    sys.exit(main())
