"""A free-flying camera tracks a deformable target: the paper's first study.

The camera's roll and pitch are held at zero (the planar motion of an
underactuated multirotor) while the visual-servoing NMPC drives the
target's polygon state (centroid, log-area, orientation) to the desired
one. Five targets are available (--target): pulsing_blob, rotating_star,
drifting_ellipse, wobbling_amoeba, spreading_spill.

Writes to the output folder (refused if it holds an earlier run, unless
--overwrite): replay.html, errors.png, path_3d.png, camera_view.mp4,
data.npz, scenario.yaml and, last, summary.json, as
examples/track_coastline.py does; the same exit codes.

Examples:
    python examples/track_deformable_target.py --target rotating_star
    python examples/track_deformable_target.py --duration 5 --no-meshcat
    python examples/track_deformable_target.py --set desired_area=0.8
"""

import sys

from diagrams.cli import (
    ExampleArgumentParser,
    LoadAndRunExample,
    add_common_arguments,
)
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.scenarios import DeformableTargetScenario
from vision.contours import DEFORMABLE_TARGET_PRESETS


def main(argv=None):
    parser = ExampleArgumentParser(__doc__)
    parser.add_argument(
        "--target",
        choices=sorted(DEFORMABLE_TARGET_PRESETS),
        help="the deformable target (default: the scenario's, "
        f"{DeformableTargetScenario().target_preset})",
    )
    add_common_arguments(parser, "output/deformable_target", DeformableTargetScenario)
    args = parser.parse_args(argv)
    return LoadAndRunExample(
        args,
        DeformableTargetScenario,
        MakeDeformableTargetDiagram,
        lambda scenario: f"deformable target '{scenario.target_preset}' (free camera)",
        [f"target_preset: {args.target}"] if args.target else [],
    )


if __name__ == "__main__":
    sys.exit(main())
