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

Writes to the output folder: rows/ (one Parquet row per run, so a re-run
resumes), comparison.json (every run's metrics under "runs", the
statistics under "summary") and comparison.png.

Examples:
    python examples/compare_controllers.py
    python examples/compare_controllers.py --seeds 0 1 2 --duration 15
    python examples/compare_controllers.py --scheduler tcp://host:8786
"""

import argparse
import json
import math
import pathlib
import sys

from diagrams.scenarios import CONTROLLERS
from studies.cli import HelpFormatter, add_cluster_arguments
from studies.runner import RunStudy
from studies.sessions import Session
from studies.statistics import SaveBarFigure, Summarise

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
TIMES = {
    "solve_time_median": "solve time median [s]",
    "solve_time_p99": "solve time p99 [s]",
}
CONTROLLER_NAMES = {
    "vs_nmpc": "VS-NMPC (the paper's)",
    "moments_nmpc": "image-moment NMPC",
    "moments_ibvs": "image-moment IBVS",
}


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def Sessions(controllers, seeds, duration, overrides) -> list[Session]:
    """The comparison's coastline sessions, controller by controller."""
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


def SummaryTable(rows, controllers) -> dict:
    """``{controller: {metric: {mean, std, min, max}}}`` over the runs."""
    summary = Summarise(rows, "controller", list(METRICS) + list(TIMES))
    table = {}
    for controller in controllers:
        if controller not in summary.index:
            continue
        table[controller] = {
            metric: {
                statistic: _finite_or_none(
                    float(summary.loc[controller, (metric, statistic)])
                )
                for statistic in ("mean", "std", "min", "max")
            }
            for metric in list(METRICS) + list(TIMES)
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
    add_cluster_arguments(parser)
    parser.add_argument(
        "--output-dir",
        type=pathlib.Path,
        default=pathlib.Path("output/comparison"),
        help="where rows, comparison.json and comparison.png are written",
    )
    args = parser.parse_args(argv)
    sessions = Sessions(args.controllers, args.seeds, args.duration, args.set)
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
    table = SummaryTable(rows, args.controllers)
    runs = [
        {key: _finite_or_none(value) for key, value in row.items()}
        for row in rows.sort_values(["controller", "seed"]).to_dict("records")
    ]
    (args.output_dir / "comparison.json").write_text(
        json.dumps({"runs": runs, "summary": table}, indent=2) + "\n"
    )
    summary = Summarise(rows, "controller", list(METRICS))
    summary = summary.loc[[c for c in args.controllers if c in summary.index]]
    SaveBarFigure(
        summary,
        FIGURE_LABELS,
        args.output_dir / "comparison.png",
        f"Coastline tracking, {len(args.seeds)} seeds x {args.duration:g} s: "
        f"mean |error| over the second half of each run",
        group_labels=CONTROLLER_NAMES,
        columns=3,
    )
    print(
        f"{len(args.seeds)} seeds x {args.duration:g} s, coastline "
        f"({report.ran} run now, {report.skipped} found done); mean |error| "
        f"over each run's second half, then over seeds:"
    )
    print("| controller | quantity | mean | std | min | max |")
    print("|---|---|---|---|---|---|")
    for controller, stats in table.items():
        for name, label in {**METRICS, **TIMES}.items():
            s = stats[name]
            if s["mean"] is None:
                continue
            print(
                f"| {controller} | {label} | {s['mean']:.4g} | {s['std']:.3g} | "
                f"{s['min']:.4g} | {s['max']:.4g} |"
            )
    failed = rows[(rows["status"] != "ok") | (rows["termination"] != "completed")]
    for row in failed.itertuples():
        print(f"run {row.controller} seed {row.seed}: {row.error or row.termination}")
    print(
        f"wrote {args.output_dir / 'comparison.json'}, "
        f"{args.output_dir / 'comparison.png'}"
    )
    return 1 if len(failed) else 0


if __name__ == "__main__":
    sys.exit(main())
