"""Command-line plumbing the closed-loop examples share."""

import argparse
import pathlib
from collections.abc import Callable

from pydrake.geometry import Meshcat

from diagrams.loop import ClosedLoopDiagram
from diagrams.outputs import WriteRunOutputs
from diagrams.scenario_io import overrides_to_yaml
from diagrams.scenarios import SensingAndControlConfig
from diagrams.simulation import RunScenario, SimulationResult
from vision.contours import contour_at

__all__ = [
    "add_common_arguments",
    "scenario_overrides",
    "print_summary",
    "RunExample",
]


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


def scenario_overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides, then ``--duration`` and ``--seed``."""
    assignments = list(args.set)
    if args.duration is not None:
        assignments.append(f"duration={args.duration!r}")
    if args.seed is not None:
        assignments.append(f"seed={args.seed}")
    return overrides_to_yaml(assignments)


def print_summary(result: SimulationResult, written: dict[str, pathlib.Path]):
    """Prints the run's outcome, errors and the files written."""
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


def RunExample(
    make_diagram: Callable[..., ClosedLoopDiagram],
    scenario: SensingAndControlConfig,
    args: argparse.Namespace,
    meshcat: Meshcat | None,
    title: str,
) -> int:
    """Builds, runs and writes one closed-loop example; returns its exit code.

    Args:
        make_diagram: ``MakeCoastlineTrackingDiagram`` or
            ``MakeDeformableTargetDiagram``.
        scenario: the loaded scenario.
        args: the parsed :func:`add_common_arguments` flags.
        meshcat: the example's Meshcat (started in its ``main()``), or None.
        title: the figures' title.
    """
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}")
    built = make_diagram(scenario, meshcat, record_video=not args.no_video)
    result = RunScenario(built, scenario)
    contour_end, _ = contour_at(built.source.config, result.summary["simulated_time"])
    written = WriteRunOutputs(
        args.output_dir,
        result,
        scenario,
        meshcat=meshcat,
        visualizer=built.visualizer,
        recorder=built.recorder,
        contour_W=contour_end,
        title=title,
    )
    print_summary(result, written)
    return 0 if result.termination == "completed" else 1
