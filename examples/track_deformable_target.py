"""A free-flying camera tracks a deformable target: the paper's first study.

The camera's roll and pitch are held at zero (the planar motion of an
underactuated multirotor) while the visual-servoing NMPC drives the
target's polygon state (centroid, log-area, orientation) to the desired
one. Five targets are available (--target): pulsing_blob, rotating_star,
drifting_ellipse, wobbling_amoeba, spreading_spill.

Writes to the output folder: replay.html, errors.png, path_3d.png,
camera_view.mp4, data.npz, summary.json and scenario.yaml.

Examples:
    python examples/track_deformable_target.py --target rotating_star
    python examples/track_deformable_target.py --duration 5 --no-meshcat
    python examples/track_deformable_target.py --set desired_area=0.8
"""

import argparse
import sys

from pydrake.geometry import StartMeshcat

from diagrams.cli import add_common_arguments, print_summary, scenario_overrides
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.outputs import WriteRunOutputs
from diagrams.scenarios import DeformableTargetScenario, LoadScenario
from diagrams.simulation import RunScenario
from systems.contour_source import DEFORMABLE_TARGET_PRESETS, contour_at


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--target",
        choices=sorted(DEFORMABLE_TARGET_PRESETS),
        help="the deformable target (default: the scenario's)",
    )
    add_common_arguments(parser, "output/deformable_target")
    args = parser.parse_args(argv)
    overrides = scenario_overrides(args)
    if args.target:
        overrides.append(f"target_preset: {args.target}")
    scenario = LoadScenario(
        filename=args.scenario, data=overrides, scenario_type=DeformableTargetScenario
    )
    meshcat = None
    if not args.no_meshcat:
        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}")
    built = MakeDeformableTargetDiagram(
        scenario, meshcat, record_video=not args.no_video
    )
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
        title=f"deformable target '{scenario.target_preset}' (free camera)",
    )
    print_summary(result, written)
    return 0 if result.termination == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
