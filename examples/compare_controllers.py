"""The paper's comparison: its VS-NMPC against the image-moment baselines.

Runs the coastline study with each controller over several seeds (waves,
shoreline shape, textures and noise differ per seed) on a Dask cluster (a
local one by default, or --scheduler ADDRESS), and reports per controller
the mean, standard deviation, minimum and maximum over the seeds of each
run's mean absolute error over its second half (centroid along u and v
[px], normalised area, angle [deg]), as the paper's statistics figure,
with the mean along-shore speed [m/s], the mean altitude error [m] and the
controllers' solve times.

The controllers: the paper's VS-NMPC (vs_nmpc), the image-moment NMPC of
Burlacu et al. it compares against (moments_nmpc, control/moments_nmpc.py)
and the classical image-moment IBVS of Tahri and Chaumette (moments_ibvs).

With --targets, the same comparison on the deformable-target study (the
free-flying camera) instead: every run of each named target preset, the
statistics per target and controller.

Besides the four errors, each run reports the flight's task metrics: the
fraction of frames with a valid target, the control steps that hovered,
recovered (the relaxed OCP) or searched for the target, the frames that
lost it or had its centroid out of the field of view after the first
sighting (fov_exits), the fraction of frames inside a barrier's margin and
the max altitude error.

Writes to the output folder: rows/ (one Parquet row per run, so a re-run
resumes), comparison.json (every run's metrics under "runs", the
statistics under "summary") and comparison.png.

Examples:
    python examples/compare_controllers.py
    python examples/compare_controllers.py --seeds 0 1 2 --duration 15
    python examples/compare_controllers.py --scheduler tcp://host:8786
    python examples/compare_controllers.py --targets drifting_ellipse \\
        --controllers vs_nmpc moments_ibvs --seeds 0 1 2
"""

import argparse
import json
import math
import sys

from diagrams.scenarios import CONTROLLERS
from studies.cli import HelpFormatter, add_study_arguments
from studies.runner import RunStudy
from studies.sessions import Session
from studies.statistics import SaveBarFigure, Summarise
from vision.contours import DEFORMABLE_TARGET_PRESETS

# The runs' metrics: the paper's four errors, then the flight's.
METRICS = {
    "centroid_u": "centroid u [px]",
    "centroid_v": "centroid v [px]",
    "area": "normalised area [-]",
    "angle": "angle [deg]",
    "along_shore_speed": "along-shore speed [m/s]",
    "altitude_error": "altitude error [m]",
}
FIGURE_LABELS = {
    "centroid_u": "centroid error along u [px]",
    "centroid_v": "centroid error along v [px]",
    "area": "normalised area error",
    "angle": "angle error [deg]",
    "along_shore_speed": "speed along the shore [m/s]",
    "altitude_error": "altitude error [m]",
}
TASK = {
    "altitude_error_max": "max altitude error [m]",
    "valid_fraction": "frames with a valid target [-]",
    "hovers": "hover steps",
    "recoveries": "recovery steps",
    "searches": "search steps",
    "fov_exits": "frames out of view",
    "barrier_margin_fraction": "frames inside a barrier margin [-]",
}
TIMES = {
    "solve_time_median": "solve time median [s]",
    "solve_time_p99": "solve time p99 [s]",
}
# The deformable study has no shore and no altitude to hold.
COASTLINE_ONLY = ("along_shore_speed", "altitude_error", "altitude_error_max")
CONTROLLER_NAMES = {
    "vs_nmpc": "VS-NMPC (the paper's)",
    "moments_nmpc": "image-moment NMPC",
    "moments_ibvs": "image-moment IBVS",
}


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def Sessions(controllers, seeds, duration, overrides, targets=()) -> list[Session]:
    """The comparison's sessions, controller by controller: the coastline,
    or each deformable target of ``targets``."""
    if targets:
        return [
            Session(
                diagram="deformable",
                overrides=[f"target_preset={target}", *overrides],
                controller=controller,
                seed=seed,
                duration=duration,
            )
            for target in targets
            for controller in controllers
            for seed in seeds
        ]
    return [
        Session(
            diagram="coastline",
            overrides=list(overrides),
            controller=controller,
            seed=seed,
            duration=duration,
        )
        for controller in controllers
        for seed in seeds
    ]


def _metrics(deformable: bool) -> dict:
    names = {**METRICS, **TASK, **TIMES}
    if deformable:
        names = {k: v for k, v in names.items() if k not in COASTLINE_ONLY}
    return names


def SummaryTable(rows, controllers, deformable: bool = False) -> dict:
    """``{group: {metric: {mean, std, min, max}}}`` over the runs; a group
    is a controller, or ``target/controller`` for the deformable study."""
    names = list(_metrics(deformable))
    if deformable:
        rows = rows.assign(group=rows["target_preset"] + "/" + rows["controller"])
        groups = [
            f"{target}/{controller}"
            for target in dict.fromkeys(rows["target_preset"])
            for controller in controllers
        ]
    else:
        rows = rows.assign(group=rows["controller"])
        groups = list(controllers)
    summary = Summarise(rows, "group", names)
    table = {}
    for group in groups:
        if group not in summary.index:
            continue
        table[group] = {
            metric: {
                statistic: _finite_or_none(
                    float(summary.loc[group, (metric, statistic)])
                )
                for statistic in ("mean", "std", "min", "max")
            }
            for metric in names
        }
    return table


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="the runs' seeds"
    )
    parser.add_argument(
        "--duration", type=float, default=20.0, help="simulated time of a run [s]"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override for every run; repeatable",
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        choices=CONTROLLERS,
        default=list(CONTROLLERS),
        help="the controllers compared",
    )
    parser.add_argument(
        "--targets",
        nargs="+",
        choices=list(DEFORMABLE_TARGET_PRESETS),
        default=[],
        help="compare on these deformable targets instead of the coastline",
    )
    add_study_arguments(
        parser,
        "output/comparison",
        "where rows, comparison.json and comparison.png are written",
    )
    args = parser.parse_args(argv)
    deformable = bool(args.targets)
    sessions = Sessions(
        args.controllers, args.seeds, args.duration, args.set, args.targets
    )
    report = RunStudy(
        sessions,
        args.output_dir,
        scheduler=args.scheduler,
        workers=args.processes,
        name="comparison",
    )
    rows = report.rows
    if report.interrupted:
        print(
            f"interrupted by {report.interrupted}: {len(rows)} of "
            f"{report.sessions} runs are in {args.output_dir / 'rows'}; run the "
            f"same command again to resume"
        )
        return 1
    table = SummaryTable(rows, args.controllers, deformable)
    order = ["target_preset", "controller", "seed"]
    runs = [
        {key: _finite_or_none(value) for key, value in row.items()}
        for row in rows.sort_values(order).to_dict("records")
    ]
    (args.output_dir / "comparison.json").write_text(
        json.dumps({"runs": runs, "summary": table}, indent=2) + "\n"
    )
    figure = {k: v for k, v in FIGURE_LABELS.items() if k in _metrics(deformable)}
    if deformable:
        grouped = rows.assign(group=rows["target_preset"] + "/" + rows["controller"])
        summary = Summarise(grouped, "group", list(figure))
        summary = summary.loc[[g for g in table if g in summary.index]]
        labels = {g: g.replace("/", "\n") for g in table}
        what = f"Deformable targets ({', '.join(args.targets)})"
    else:
        summary = Summarise(rows, "controller", list(figure))
        summary = summary.loc[[c for c in args.controllers if c in summary.index]]
        labels = CONTROLLER_NAMES
        what = "Coastline tracking"
    SaveBarFigure(
        summary,
        figure,
        args.output_dir / "comparison.png",
        f"{what}, {len(args.seeds)} seeds x {args.duration:g} s: "
        f"mean |error| over the second half of each run",
        group_labels=labels,
        columns=3 if len(figure) > 4 else 2,
    )
    study = "deformable targets" if deformable else "coastline"
    print(
        f"{len(args.seeds)} seeds x {args.duration:g} s, {study} "
        f"({report.ran} run now, {report.skipped} found done); mean |error| "
        f"over each run's second half, then over seeds:"
    )
    print("| runs | quantity | mean | std | min | max |")
    print("|---|---|---|---|---|---|")
    for group, stats in table.items():
        for name, label in _metrics(deformable).items():
            s = stats[name]
            if s["mean"] is None:
                continue
            print(
                f"| {group} | {label} | {s['mean']:.4g} | {s['std']:.3g} | "
                f"{s['min']:.4g} | {s['max']:.4g} |"
            )
    failed = rows[(rows["status"] != "ok") | (rows["termination"] != "completed")]
    for row in failed.itertuples():
        what = f"{row.target_preset} " if row.target_preset else ""
        print(
            f"run {what}{row.controller} seed {row.seed}: "
            f"{row.error or row.termination}"
        )
    print(
        f"wrote {args.output_dir / 'comparison.json'}, "
        f"{args.output_dir / 'comparison.png'}"
    )
    return 1 if len(failed) else 0


if __name__ == "__main__":
    sys.exit(main())
