"""The coastline loop's robustness checks, each against its pass mark.

Runs the default coastline scenario and five variants of it on the study
runner (a local Dask cluster by default, or --scheduler ADDRESS), seed by
seed, and checks each against its mark:

- ``long``: 120 s; the mean |u| and |v| over the last 20 s under 15 px,
  and L2 (the area barrier) never 0.
- ``inland``: the start 25 m landward of the desired view (no sea in the
  image) and no yaw error; the sea in view within 10 s.
- ``delay``: every image 100 ms late (``faults.image.latency``), the
  loop told so (``mpc.measurement_latency``), as a system that reads its
  images' capture times would be: the extractor pairs each image with the
  pose it was taken at and the NMPC rolls the polygon forward to now
  (docs/design.md, "Measurement latency"); and
- ``wind``: a constant 3 N wind from the sea, landward: each of the four
  mean errors (second half) at most twice the default run's (``default``,
  the same seed and duration).
- ``half_step``: the control period and prediction step halved (0.025 s)
  and the horizon doubled (the same 0.5 s): each of the four mean errors
  (second half) within 10 % of the default run's (of 1 px, 0.01, 0.2 deg
  where the default's error is below those), as weights per unit time
  promise.
- ``shoreline``: 60 s over the hand-drawn shore of
  ``scenarios/coastline_cove.yaml``; the shore in view (frames with
  features) in at least 95 % of frames, mean |u| and |v| (second half)
  under 25 px.

Writes ``checks.csv`` (one row per variant and seed, with every figure the
marks use) and ``checks.md`` (the table with PASS or FAIL per mark) to the
output folder, and the runs' rows to its ``rows/``, so a re-run resumes.
Exit code 1 if a mark is failed.

Examples:
    python examples/coastline_checks.py
    python examples/coastline_checks.py --seeds 0 1 2 --duration 30
    python examples/coastline_checks.py --variants default delay
"""

import argparse
import dataclasses
import math
import pathlib
import sys

import pandas as pd

from studies.cli import HelpFormatter, RunStudyRows, add_study_arguments
from studies.runner import PrepareSession
from studies.sessions import Session
from vision.contours import CoastlineConfig, shoreline_extent

REPOSITORY = pathlib.Path(__file__).resolve().parents[1]
ERRORS = ("centroid_u", "centroid_v", "area", "angle")
# Below these the errors are compared absolutely [px, px, -, deg].
NOISE_FLOOR = {"centroid_u": 1.0, "centroid_v": 1.0, "area": 0.01, "angle": 0.2}


def _wind_from_the_sea(force: float) -> str:
    """The override of a landward wind of ``force`` [N] on the default
    coast (the sea on the left of its direction)."""
    _, direction, _ = shoreline_extent(CoastlineConfig())
    landward = [math.sin(direction), -math.cos(direction)]
    return f"wind_W=[{force * landward[0]:.6g}, {force * landward[1]:.6g}, 0.0]"


def Variants(duration: float) -> dict[str, Session]:
    """The checks' sessions for seed 0, by variant (replace ``seed``)."""
    cove = str(REPOSITORY / "scenarios" / "coastline_cove.yaml")
    return {
        "default": Session(duration=duration),
        "long": Session(duration=120.0),
        "inland": Session(
            duration=duration,
            overrides=["initial_lateral_error=25.0", "initial_yaw_error=0.0"],
        ),
        # The controller believes the latency the images have.
        "delay": Session(
            duration=duration,
            overrides=["faults.image.latency=0.1", "mpc.measurement_latency=0.1"],
        ),
        "wind": Session(duration=duration, overrides=[_wind_from_the_sea(3.0)]),
        "half_step": Session(
            duration=duration, overrides=["mpc.dt=0.025", "mpc.horizon=20"]
        ),
        "shoreline": Session(scenario_file=cove, duration=60.0),
    }


def Marks(variant: str, row, default) -> list[tuple[str, float, float, bool]]:
    """``(mark, figure, bound, passed)`` for one run of a variant."""
    marks = []
    if variant == "long":
        for name in ("centroid_u_last_20s", "centroid_v_last_20s"):
            marks.append((f"{name} < 15 px", row[name], 15.0, row[name] < 15.0))
        marks.append(("min_L2 > 0", row["min_L2"], 0.0, row["min_L2"] > 0.0))
    elif variant == "inland":
        time = row["first_view_time"]
        marks.append(("first_view_time < 10 s", time, 10.0, time < 10.0))
    elif variant in ("delay", "wind") and default is not None:
        for name in ERRORS:
            bound = 2.0 * default[name]
            marks.append(
                (f"{name} <= 2x default", row[name], bound, row[name] <= bound)
            )
    elif variant == "half_step" and default is not None:
        for name in ERRORS:
            # Relative, but an error at the noise floor (v is zero by
            # construction on a straight shore) is compared absolutely.
            difference = abs(row[name] - default[name])
            change = difference / max(abs(default[name]), NOISE_FLOOR[name])
            marks.append((f"{name} within 10 % of default", change, 0.1, change <= 0.1))
    elif variant == "shoreline":
        fraction = row["valid_fraction"]
        marks.append(("valid_fraction >= 0.95", fraction, 0.95, fraction >= 0.95))
        for name in ("centroid_u", "centroid_v"):
            marks.append((f"{name} < 25 px", row[name], 25.0, row[name] < 25.0))
    return marks


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds")
    parser.add_argument(
        "--duration",
        type=float,
        default=30.0,
        help="simulated time of the default, inland, delay and wind runs [s]",
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=list(Variants(1.0)),
        default=None,
        help="run only these variants (the delay and wind marks need default); "
        "all if omitted",
    )
    add_study_arguments(parser, "output/coastline_checks", "the study folder")
    args = parser.parse_args(argv)
    if args.duration <= 0 or not math.isfinite(args.duration):
        parser.error(f"--duration must be positive, got {args.duration}")
    variants = Variants(args.duration)
    if args.variants is not None:
        variants = {name: variants[name] for name in variants if name in args.variants}
    sessions = {
        (name, seed): dataclasses.replace(session, seed=seed)
        for name, session in variants.items()
        for seed in args.seeds
    }
    rows = RunStudyRows(sessions.values(), args, "checks")
    table, failed = [], False
    for seed in args.seeds:
        found = {}
        for name in variants:
            session_id = PrepareSession(sessions[(name, seed)]).session_id
            if session_id in rows.index and rows.loc[session_id, "status"] == "ok":
                found[name] = rows.loc[session_id]
        for name in variants:
            if name not in found:
                table.append(dict(variant=name, seed=seed, mark="run", passed=False))
                failed = True
                continue
            for mark, figure, bound, passed in Marks(
                name, found[name], found.get("default")
            ):
                table.append(
                    dict(
                        variant=name,
                        seed=seed,
                        mark=mark,
                        figure=float(figure),
                        bound=float(bound),
                        passed=bool(passed),
                    )
                )
                failed |= not passed
            if name == "default":
                for metric in ERRORS:
                    table.append(
                        dict(
                            variant=name,
                            seed=seed,
                            mark=f"{metric} (the reference)",
                            figure=float(found[name][metric]),
                            passed=True,
                        )
                    )
    frame = pd.DataFrame(table)
    frame.to_csv(args.output_dir / "checks.csv", index=False)
    lines = [
        f"# Coastline checks: seeds {args.seeds}",
        "",
        "| variant | seed | mark | figure | bound | result |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in frame.iterrows():
        figure = "" if pd.isna(r.get("figure")) else f"{r['figure']:.4g}"
        bound = "" if pd.isna(r.get("bound")) else f"{r['bound']:.4g}"
        result = "PASS" if r["passed"] else "FAIL"
        if str(r["mark"]).endswith("(the reference)"):
            result = ""
        lines.append(
            f"| {r['variant']} | {r['seed']} | {r['mark']} | {figure} | {bound} "
            f"| {result} |"
        )
    (args.output_dir / "checks.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
