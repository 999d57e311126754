"""The fault matrix: how robust is the coastline tracking to each fault?

Runs the coastline study (the NMPC, 1.5 m/s along a wavy shore) with each
fault of the scenario's ``faults:`` section (and the steady ``wind_W``)
at three levels, over several seeds, in parallel processes, and writes
to the output folder:

- ``fault_matrix.csv``: one row a run, appended as soon as it finishes; a
  re-run skips the runs already there (same scenario hash), so a study
  resumes. Columns: ``fault``, ``level``, ``seed``, ``completed`` (the
  simulation reached its duration), ``success`` (below), ``fov_violations``
  (control samples with valid features whose centroid is outside the
  barrier's field of view; 0 expected), ``mean_u``, ``mean_v`` [px],
  ``mean_area`` [-], ``mean_angle`` [deg] (mean absolute errors over the
  last third of the run, valid samples only), ``hovers`` (control periods
  with the hover twist), ``reacquire_time`` [s] (after each occlusion
  window or burst of blank frames ends, the time until the extractor's
  features are valid again, at the control period; the mean over the
  events; empty without such events, ``inf`` if never), then
  ``valid_fraction``, ``searches`` (control periods flying the search
  twist towards the last sighting), ``failed_solves``, ``termination``, ``wall_time``
  [s], ``scenario_hash`` and ``error`` (a run that raised).
- ``fault_matrix.png``: the success rate, the last-third mean |u| and |v|
  and the valid fraction of each fault and level.

A run is a **success** when it completed, its features were valid in at
least 95 % of the control samples, and its last-third mean |u| and |v|
are both at most 25 px (the nominal run: about 18 px each).

Levels: dropped, stale and blank frames 10 / 30 / 60 %; latency 50 / 100 /
200 ms, unknown to the controller and known to it
(``latency_compensated``: ``mpc.measurement_latency``); one occlusion of
0.5 / 2 / 5 s from 30 % of the run; focal length -10 / +10 / +20 %; depth
x0.5 / x1.5 / x2; steady wind of 3 / 6 / 9 N from land and from the sea;
random gusts (0.2 a second, 2 s long) of 3 / 6 / 9 N; turbulence of
1 / 2 / 4 N (standard deviation on each horizontal axis, 1 s correlation
time); solver failures 10 / 30 % and one 1 s outage from 30 % of the run;
solver exceptions 10 / 30 % and 30 % in bursts of 10 solves. ``--quick``
runs the middle level of each fault, one seed, 8 s.

Each run is :func:`run_session`, a top-level function of plain arguments
that returns the row as a dict, so any process pool or cluster can run it.

Examples:
    python examples/fault_matrix.py --quick
    python examples/fault_matrix.py --seeds 0 1 --duration 20
    python examples/fault_matrix.py --faults latency occlusion --workers 2
"""

import argparse
import concurrent.futures
import csv
import hashlib
import math
import multiprocessing
import os
import pathlib
import sys
import time

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from control.config import STATS_FIELDS
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenario_io import LoadScenario, overrides_to_yaml
from diagrams.scenarios import CoastlineTrackingScenario
from diagrams.simulation import RunScenario
from model.status import FeatureStatus
from studies.fault_table import (
    COLUMNS,
    MAX_MEAN_CENTROID_ERROR,
    MIN_VALID_FRACTION,
    cell,
    plot,
    print_table,
    read_rows,
    summarise,
)
from studies.sessions import FallbackCounts
from systems.image_faults import FrameFault, ImageFaultSchedule
from vision.contours import shoreline_extent


def fault_levels(duration: float, sea_normal_W) -> dict[str, list]:
    """Every fault's levels: ``{fault: [(level, overrides), ...]}``.

    Args:
        duration: the run's length [s]; the occlusion and the outage start
            at 30 % of it.
        sea_normal_W: the unit horizontal direction from land to sea.
    """
    start = round(0.3 * duration, 2)
    n = np.asarray(sea_normal_W, dtype=float)

    def rates(key):
        return [(f"{p}%", [f"faults.{key}.rate={p / 100}"]) for p in (10, 30, 60)]

    def wind(sign):
        return [
            (f"{F}N", [f"wind_W=[{sign * F * n[0]:.6g}, {sign * F * n[1]:.6g}, 0.0]"])
            for F in (3, 6, 9)
        ]

    return {
        "none": [("nominal", [])],
        "dropped_frames": rates("image.dropped"),
        "stale_frames": rates("image.stale"),
        "blank_frames": rates("image.blank"),
        "latency": [
            (f"{ms}ms", [f"faults.image.latency={ms / 1000}"]) for ms in (50, 100, 200)
        ],
        # The same latency, known to the controller (as from the images'
        # capture times): MpcConfig.measurement_latency.
        "latency_compensated": [
            (
                f"{ms}ms",
                [
                    f"faults.image.latency={ms / 1000}",
                    f"mpc.measurement_latency={ms / 1000}",
                ],
            )
            for ms in (50, 100, 200)
        ],
        "occlusion": [
            (
                f"{d}s",
                [f"faults.image.occlusions=[{{start: {start}, duration: {d}}}]"],
            )
            for d in (0.5, 2.0, 5.0)
        ],
        "focal_error": [
            (f"{p:+d}%", [f"faults.calibration.focal_scale=[{s}, {s}]"])
            for p, s in ((-10, 0.9), (10, 1.1), (20, 1.2))
        ],
        "depth_error": [
            (f"x{s}", [f"faults.depth.scale={s}"]) for s in (0.5, 1.5, 2.0)
        ],
        # Wind from land blows towards the sea.
        "wind_from_land": wind(+1.0),
        "wind_from_sea": wind(-1.0),
        "gusts": [
            (
                f"{F}N",
                [
                    "faults.gusts.rate=0.2",
                    "faults.gusts.duration=2.0",
                    f"faults.gusts.peak_force={F}",
                ],
            )
            for F in (3, 6, 9)
        ],
        "turbulence": [
            (f"{s}N", [f"faults.turbulence.force_std=[{s}, {s}, 0.0]"])
            for s in (1, 2, 4)
        ],
        "solver_failures": [
            ("10%", ["faults.solver.failure.rate=0.1"]),
            ("30%", ["faults.solver.failure.rate=0.3"]),
            (
                "1s_outage",
                [f"faults.solver.outages=[{{start: {start}, duration: 1.0}}]"],
            ),
        ],
        "solver_exceptions": [
            ("10%", ["faults.solver.exception.rate=0.1"]),
            ("30%", ["faults.solver.exception.rate=0.3"]),
            (
                "30%_bursts",
                [
                    "faults.solver.exception.rate=0.3",
                    "faults.solver.exception.burst_length=10",
                ],
            ),
        ],
    }


def _load(scenario_file, seed, duration, base_overrides, overrides):
    return LoadScenario(
        filename=scenario_file,
        data=overrides_to_yaml(
            list(base_overrides)
            + list(overrides)
            + [f"seed={seed}", f"duration={duration!r}"]
        ),
        scenario_type=CoastlineTrackingScenario,
    )


def scenario_hash(scenario) -> str:
    """The first 16 hex digits of the SHA-256 of the scenario's YAML."""
    return hashlib.sha256(yaml_dump_typed(scenario).encode()).hexdigest()[:16]


def _fault_ends(scenario, duration):
    """The times [s] at which an occlusion window or a burst of blank frames
    ends: the end of the window, the capture of the first frame after the
    burst."""
    image = scenario.faults.image
    ends = [w.start + w.duration for w in image.occlusions]
    if image.blank.active:
        schedule = ImageFaultSchedule(image, scenario.camera.frame_rate, scenario.seed)
        count = int(duration * schedule.frame_rate) + 1
        blank = schedule.faults(count) == FrameFault.BLANK
        last = np.flatnonzero(blank[:-1] & ~blank[1:])
        ends += list((last + 1) / schedule.frame_rate)
    return [t for t in ends if t < duration]


def session_metrics(result, scenario) -> dict:
    """The CSV row's measurements of one finished run (see the module)."""
    times, status = result.times, result.status
    valid = np.isin(status, [FeatureStatus.VALID, FeatureStatus.PARTIAL])
    x_min, x_max, y_min, y_max = scenario.controller_field_of_view()
    centroid = result.features[:, :2]
    outside = (
        (centroid[:, 0] < x_min)
        | (centroid[:, 0] > x_max)
        | (centroid[:, 1] < y_min)
        | (centroid[:, 1] > y_max)
    )
    # The first sample is the controller's state before its first update.
    after_start = times > 0
    stats = result.mpc_stats
    fallbacks = FallbackCounts(result)
    failed = after_start & valid & (stats[:, STATS_FIELDS.index("success")] == 0)
    waits = []
    for end in _fault_ends(scenario, float(times[-1]) if times.size else 0.0):
        later = np.flatnonzero((times >= end) & valid)
        waits.append(float(times[later[0]] - end) if later.size else math.inf)
    summary = result.summary
    row = {
        "completed": result.termination == "completed",
        "fov_violations": int(np.sum(valid & outside)),
        "mean_u": summary.get("tail_mean_abs_centroid_u", math.nan),
        "mean_v": summary.get("tail_mean_abs_centroid_v", math.nan),
        "mean_area": summary.get("tail_mean_abs_area", math.nan),
        "mean_angle": summary.get("tail_mean_abs_angle", math.nan),
        "hovers": fallbacks["hovers"],
        "reacquire_time": float(np.mean(waits)) if waits else math.nan,
        "valid_fraction": float(np.mean(valid)) if valid.size else 0.0,
        "searches": fallbacks["searches"],
        "failed_solves": int(np.sum(failed)),
        "termination": result.termination,
        "wall_time": result.wall_time,
    }
    row["success"] = bool(
        row["completed"]
        and row["valid_fraction"] >= MIN_VALID_FRACTION
        and row["mean_u"] <= MAX_MEAN_CENTROID_ERROR
        and row["mean_v"] <= MAX_MEAN_CENTROID_ERROR
    )
    return row


def run_session(
    fault: str,
    level: str,
    seed: int,
    duration: float,
    overrides: list[str],
    base_overrides: list[str] = (),
    scenario_file: str | None = None,
) -> dict:
    """One run of the matrix; returns its CSV row (a dict of ``COLUMNS``).

    Args:
        fault, level: the row's labels.
        seed: the scenario's seed.
        duration: simulated time [s].
        overrides: the fault's ``KEY=VALUE`` scenario overrides.
        base_overrides: overrides of every run, applied first.
        scenario_file: a scenario YAML file under the overrides, or None.

    Returns:
        The row; a run that raised is a row with ``error`` set and
        ``completed`` false.
    """
    row = dict.fromkeys(COLUMNS, math.nan)
    row.update(fault=fault, level=level, seed=seed, error="")
    try:
        scenario = _load(scenario_file, seed, duration, base_overrides, overrides)
        row["scenario_hash"] = scenario_hash(scenario)
        built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
        result = RunScenario(built, scenario, progress=False)
        row.update(session_metrics(result, scenario))
    except Exception as error:  # a failing run is a row, not the study's end
        row.update(
            completed=False,
            success=False,
            termination="error",
            error=f"{type(error).__name__}: {error}",
        )
    return row


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="the middle level of each fault, the first seed, 8 s (default off)",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[0, 1, 2],
        help="the seeds of each level (default 0 1 2)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        help="simulated time of a run [s] (default 20, 8 with --quick)",
    )
    parser.add_argument(
        "--faults",
        nargs="+",
        metavar="FAULT",
        help="only these faults (default all: none, dropped_frames, ...)",
    )
    parser.add_argument("--scenario", help="a base scenario YAML file (default none)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario override of every run; repeatable (default none)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help=f"parallel processes (default {os.cpu_count() or 1}, the cores)",
    )
    parser.add_argument(
        "--output-dir",
        type=pathlib.Path,
        default=pathlib.Path("output/fault_matrix"),
        help="where results are written (default output/fault_matrix)",
    )
    parser.add_argument(
        "--fresh",
        action="store_true",
        help="discard an existing fault_matrix.csv instead of resuming it "
        "(default off)",
    )
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    duration = args.duration
    if duration is None:
        duration = 8.0 if args.quick else 20.0
    seeds = args.seeds[:1] if args.quick else args.seeds
    base = _load(args.scenario, seeds[0], duration, args.set, [])
    # The wind blows from the sea along the normal of the shore's chord.
    _, direction, _ = shoreline_extent(base.coastline)
    side = 1.0 if base.coastline.sea_on_left else -1.0
    levels = fault_levels(
        duration, [-side * math.sin(direction), side * math.cos(direction)]
    )
    if args.faults:
        unknown = sorted(set(args.faults) - set(levels))
        if unknown:
            parser.error(f"unknown faults {unknown}; the faults are {list(levels)}")
        levels = {name: levels[name] for name in args.faults}
    if args.quick:
        levels = {
            name: [options[len(options) // 2]] for name, options in levels.items()
        }

    args.output_dir.mkdir(parents=True, exist_ok=True)
    csv_path = args.output_dir / "fault_matrix.csv"
    if args.fresh:
        csv_path.unlink(missing_ok=True)
    done = {row["scenario_hash"] for row in read_rows(csv_path) if not row["error"]}
    tasks = []
    for fault, options in levels.items():
        for level, overrides in options:
            for seed in seeds:
                scenario = _load(args.scenario, seed, duration, args.set, overrides)
                if scenario_hash(scenario) not in done:
                    tasks.append((fault, level, seed, duration, overrides))
    print(
        f"{len(tasks)} runs of {duration:g} s to do ({len(done)} done), "
        f"{args.workers} processes"
    )
    start = time.perf_counter()
    new_file = not csv_path.is_file()
    with csv_path.open("a", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=COLUMNS)
        if new_file:
            writer.writeheader()
        # IPOPT's linear solvers are not thread-safe: runs are processes.
        with concurrent.futures.ProcessPoolExecutor(
            args.workers, mp_context=multiprocessing.get_context("spawn")
        ) as pool:
            futures = [
                pool.submit(run_session, *task, args.set, args.scenario)
                for task in tasks
            ]
            for count, future in enumerate(
                concurrent.futures.as_completed(futures), start=1
            ):
                row = future.result()
                writer.writerow({k: cell(row[k]) for k in COLUMNS})
                file.flush()
                print(
                    f"[{count}/{len(tasks)}] {row['fault']} {row['level']} "
                    f"seed {row['seed']}: success {row['success']}"
                    + (f" ({row['error']})" if row["error"] else "")
                )
    print(f"wall time {time.perf_counter() - start:.0f} s")
    rows = read_rows(csv_path)
    order = [(f, level) for f, options in levels.items() for level, _ in options]
    table = summarise(rows, order)
    plot(table, args.output_dir / "fault_matrix.png")
    print_table(table)
    print(f"wrote {csv_path}, {args.output_dir / 'fault_matrix.png'}")
    return 1 if any(row["error"] for row in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
