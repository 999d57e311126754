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

from diagrams.cli import RunExample, add_common_arguments, scenario_overrides
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.scenario_io import LoadScenario
from diagrams.scenarios import DeformableTargetScenario
from vision.contours import DEFORMABLE_TARGET_PRESETS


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
    meshcat = None if args.no_meshcat else StartMeshcat()
    return RunExample(
        MakeDeformableTargetDiagram,
        scenario,
        args,
        meshcat,
        f"deformable target '{scenario.target_preset}' (free camera)",
    )


if __name__ == "__main__":
    sys.exit(main())
