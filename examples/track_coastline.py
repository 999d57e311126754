"""Closed-loop coastline tracking: the paper's coastline study.

A quadrotor (3DR Iris class) with a downward camera flies along a wavy,
tidal coastline at a forward feed-forward speed while the visual-servoing
NMPC keeps the sea in view at the desired image configuration (waterline
straight up the image, the sea region at the desired centroid, area and
orientation). The loop: contour source -> camera -> OpenCV feature
extractor -> NMPC (barrier costs) -> heading-frame velocity command ->
cascaded P/PID -> quadrotor plant.

Writes to the output folder (refused if it holds an earlier run, unless
--overwrite): replay.html (self-contained Meshcat replay), errors.png and
path_3d.png (the paper's figures), camera_view.mp4 (H.264, the camera's
view with the extracted and desired polygons), data.npz (all time series,
with their column names and units), scenario.yaml (the scenario as run)
and, last, summary.json (status, final and tail-mean errors, with units).
Ctrl-C or SIGTERM stops the run and writes what was simulated.

Exit codes: 0 completed; 1 failed (see summary.json); 2 bad flag,
scenario, file or output folder; 128 + signal when interrupted.

Examples:
    python examples/track_coastline.py
    python examples/track_coastline.py --duration 10 --no-meshcat
    python examples/track_coastline.py --set forward_speed=2.5 --set seed=3
    python examples/track_coastline.py --scenario scenarios/coastline_windy.yaml
    python examples/track_coastline.py --scenario scenarios/coastline_miscalibrated.yaml
"""

import sys

from diagrams.cli import (
    ExampleArgumentParser,
    LoadAndRunExample,
    add_common_arguments,
)
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenarios import CoastlineTrackingScenario


def main(argv=None):
    parser = ExampleArgumentParser(__doc__)
    add_common_arguments(parser, "output/coastline", CoastlineTrackingScenario)
    args = parser.parse_args(argv)
    return LoadAndRunExample(
        args,
        CoastlineTrackingScenario,
        MakeCoastlineTrackingDiagram,
        lambda scenario: "coastline tracking (VS-NMPC with barrier costs)",
    )


if __name__ == "__main__":
    sys.exit(main())
