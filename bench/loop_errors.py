"""The closed loop's errors on its fast paths against the slow path's, seed
by seed.

``bench/loop_bench.py`` compares the paths' errors on one seed. The last
part of a run's errors is sensitive to rounding (the slow path alone,
perturbed at the level of rounding, moves up to 3.6 %: its
``--rounding-spread``), so one seed says little about whether a fast path
changes the errors. This program runs the default coastline scenario on
each seed with each of three paths (the default, the same with the numpy
horizon, and the slow path: textured camera, error-controlled RK3, numpy
horizon) as a study (studies/runner.py: Dask, one row per run, resumable),
and prints, for the study metrics (mean |error| over each run's second
half):

1. each seed's errors on each path and their relative difference to the
   slow path's on the same seed;
2. over the seeds: each path's mean, the mean's relative difference to
   the slow path's, and the median and largest of the per-seed
   differences.

The rows stay in ``--output-dir``, and a run there resumes: a run that
finds a row of its session (scenario and seed) does not run it again, so
after a change of the code give a new folder.

Example:
    python bench/loop_errors.py --seeds 0 1 2 3 4 5 6 7 8 9 --processes 2
"""

import argparse
import json
import sys

import numpy as np
from _machine import machine_line
from loop_bench import ERRORS as METRICS
from loop_bench import NUMPY_HORIZON, ROUNDING_FLOOR, SLOW_PATH

from studies.cli import HelpFormatter, RunStudyRows, add_study_arguments
from studies.sessions import Session

PATHS = {"default": [], "numpy horizon": NUMPY_HORIZON, "slow": SLOW_PATH}
SLOW = "slow"


def _difference(value, peer):
    """``|value - peer| / max(|peer|, ROUNDING_FLOOR)`` [%]."""
    return 100.0 * abs(value - peer) / max(abs(peer), ROUNDING_FLOOR)


def Sessions(seeds, duration):
    """One session per path and seed."""
    return [
        Session(overrides=list(overrides), seed=seed, duration=duration)
        for seed in seeds
        for overrides in PATHS.values()
    ]


def ErrorsBySeed(rows, duration):
    """``{path: {seed: {metric: value}}}`` of a study's ok rows of runs of
    ``duration`` [s]."""
    labels = {json.dumps(overrides): label for label, overrides in PATHS.items()}
    errors = {label: {} for label in PATHS}
    for row in rows.to_dict("records"):
        label = labels.get(row["overrides"])
        if label is None or row["status"] != "ok" or row["duration"] != duration:
            continue
        errors[label][int(row["seed"])] = {m: float(row[m]) for m in METRICS}
    return errors


def PrintTables(errors, seeds):
    """The per-seed table and the summary over the seeds."""
    fast = [label for label in PATHS if label != SLOW]
    seeds = [s for s in seeds if all(s in errors[label] for label in PATHS)]
    print("## Each seed: errors and their difference to the slow path's\n")
    header = " | ".join(
        f"{m} {label}" if label == SLOW else f"{m} {label} (vs slow)"
        for m in METRICS
        for label in PATHS
    )
    print(f"| seed | {header} |")
    print("|---|" + "---|" * (len(METRICS) * len(PATHS)))
    differences = {(label, m): [] for label in fast for m in METRICS}
    for seed in seeds:
        cells = []
        for m in METRICS:
            peer = errors[SLOW][seed][m]
            for label in PATHS:
                value = errors[label][seed][m]
                if label == SLOW:
                    cells.append(f"{value:.4g}")
                    continue
                difference = _difference(value, peer)
                differences[label, m].append(difference)
                cells.append(f"{value:.4g} ({difference:.1f} %)")
        print(f"| {seed} | " + " | ".join(cells) + " |")
    print(f"\n## Over the {len(seeds)} seeds\n")
    print(
        "| metric | path | mean | mean vs slow's mean | per-seed difference, "
        "median | per-seed difference, largest |"
    )
    print("|---|---|---|---|---|---|")
    for m in METRICS:
        slow_mean = np.mean([errors[SLOW][s][m] for s in seeds])
        for label in PATHS:
            mean = np.mean([errors[label][s][m] for s in seeds])
            if label == SLOW:
                print(f"| {m} | {label} | {mean:.4g} | - | - | - |")
                continue
            per_seed = np.array(differences[label, m])
            print(
                f"| {m} | {label} | {mean:.4g} | {_difference(mean, slow_mean):.1f} % "
                f"| {np.nanmedian(per_seed):.1f} % | {np.nanmax(per_seed):.1f} % |"
            )
    missing = sorted(set(s for label in PATHS for s in errors[label]) - set(seeds))
    if missing:
        print(f"\nseeds left out (a path's run failed or is missing): {missing}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=list(range(10)), help="the seeds"
    )
    parser.add_argument(
        "--duration", type=float, default=30.0, help="simulated time of a run [s]"
    )
    add_study_arguments(parser, "output/loop_errors", "where the rows are written")
    args = parser.parse_args(argv)
    if any(seed < 0 for seed in args.seeds):
        parser.error(f"--seeds must be non-negative, got {args.seeds}")
    if not args.duration > 0:
        parser.error(f"--duration must be positive, got {args.duration}")
    rows = RunStudyRows(Sessions(args.seeds, args.duration), args, "loop errors")
    errors = ErrorsBySeed(rows.reset_index(), args.duration)
    print(f"loop errors: {machine_line()}\n")
    PrintTables(errors, args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
