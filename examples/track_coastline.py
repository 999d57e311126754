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
"""

import argparse
import pathlib
import sys

from pydrake.geometry import StartMeshcat

from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.outputs import WriteRunOutputs
from diagrams.scenarios import (
    CoastlineTrackingScenario,
    LoadScenario,
    overrides_to_yaml,
)
from diagrams.simulation import RunSimulation
from systems.contour_source import contour_at


def add_common_arguments(parser: argparse.ArgumentParser, default_output: str):
    """The flags both closed-loop examples share."""
    parser.add_argument("--scenario", type=pathlib.Path, help="a scenario YAML file")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field (dotted keys, e.g. mpc.horizon=12), "
        "or give a YAML string; repeatable",
    )
    parser.add_argument("--duration", type=float, help="simulated time [s]")
    parser.add_argument("--seed", type=int, help="the scenario's seed")
    parser.add_argument(
        "--output-dir",
        type=pathlib.Path,
        default=pathlib.Path(default_output),
        help=f"where results are written (default {default_output})",
    )
    parser.add_argument(
        "--no-meshcat", action="store_true", help="no Meshcat server, no replay"
    )
    parser.add_argument(
        "--no-video", action="store_true", help="do not record the camera's view"
    )


def scenario_overrides(args) -> list[str]:
    """The ``--set`` overrides, then ``--duration`` and ``--seed``."""
    assignments = list(args.set)
    if args.duration is not None:
        assignments.append(f"duration={args.duration!r}")
    if args.seed is not None:
        assignments.append(f"seed={args.seed}")
    return overrides_to_yaml(assignments)


def print_summary(result, written):
    summary = result.summary
    print(f"termination: {result.termination}")
    print(
        f"simulated {summary['simulated_time']:.1f} s in {result.wall_time:.1f} s "
        f"of wall time"
    )
    print(
        "tail-mean |error| (last third): "
        f"u {summary['tail_mean_abs_centroid_u']:.1f} px, "
        f"v {summary['tail_mean_abs_centroid_v']:.1f} px, "
        f"area {summary['tail_mean_abs_area']:.3f}, "
        f"angle {summary['tail_mean_abs_angle']:.2f} deg"
    )
    print(
        "final error: "
        f"u {summary['final_centroid_u']:.1f} px, "
        f"v {summary['final_centroid_v']:.1f} px, "
        f"area {summary['final_area']:.3f}, "
        f"angle {summary['final_angle']:.2f} deg"
    )
    for kind, path in written.items():
        print(f"wrote {kind}: {path}")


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
    meshcat = None
    if not args.no_meshcat:
        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}")
    built = MakeCoastlineTrackingDiagram(
        scenario, meshcat, record_video=not args.no_video
    )
    if built.visualizer is not None:
        built.visualizer.StartRecording(set_transforms_while_recording=True)
    result = RunSimulation(
        built.diagram,
        built.loggers,
        scenario.duration,
        built.x_desired,
        scenario.camera.intrinsics,
        scenario.mpc.barrier,
        scenario.simulator,
        context=built.CreateInitialContext(),
    )
    contour_end, _ = contour_at(built.source.config, result.summary["simulated_time"])
    written = WriteRunOutputs(
        args.output_dir,
        result,
        scenario,
        meshcat=meshcat,
        visualizer=built.visualizer,
        recorder=built.recorder,
        contour_W=contour_end,
        title="coastline tracking (VS-NMPC with barrier costs)",
    )
    print_summary(result, written)
    return 0 if result.termination == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
