"""The paper's statistics, reproduced at scale on a Dask cluster.

Three studies, each a list of seeded sessions (studies/runner.py):

  targets    the 5 deformable targets x K sessions with the VS-NMPC (free
             camera): the paper's statistics figure of the deformable-target
             study (K = 10 as the paper's 50 sessions);
  coastline  K sessions each of the VS-NMPC, the image-moment NMPC of
             Burlacu et al. and the classical image-moment IBVS on the
             coastline (K = 25 as the paper's): the comparison figure;
  compute    the refresh rate (solves per second of the controller's own
             compute) and the memory (the controller's peak allocation in a
             solve) of the VS-NMPC against the image-moment NMPC over the
             coastline sessions: the paper's computational figure. Its
             sessions are the coastline study's, so after that study it
             runs nothing new. With the coastline or this study, the first
             --memory-sessions seeds of both NMPCs also run each in a fresh
             local process, for the peak resident set of a process that
             ran nothing else (studies/memory.py; memory.csv).

Writes to the output folder: rows/ (one Parquet row per session: a re-run
resumes, a killed run loses only the sessions in flight), STUDY.csv and
STUDY.png for each study, memory.csv, and claims.md: each claim of the paper's
comparison, the number measured here and the verdict that follows from it
(studies/claims.py).

Examples:
    python examples/paper_statistics.py --study all
    python examples/paper_statistics.py --study coastline --sessions 3 --duration 20
    python examples/paper_statistics.py --study all --scheduler tcp://host:8786
"""

import argparse
import pathlib
import sys
import time

import pandas as pd

from studies.claims import (
    ClaimsMarkdown,
    MemoryClaims,
    RefreshRateClaim,
    SteadyStateErrorClaim,
    SuperiorityClaims,
)
from studies.cli import HelpFormatter, add_study_arguments
from studies.memory import MemoryProbes
from studies.runner import PrepareSession, RunStudy
from studies.sessions import ERROR_METRICS, Session
from studies.statistics import SaveBarFigure, Summarise
from studies.table import ResultTable
from vision.contours import DEFORMABLE_TARGET_PRESETS

STUDIES = ("targets", "coastline", "compute")
# Sessions per target (targets) and per controller (coastline, compute),
# as the paper's.
DEFAULT_SESSIONS = {"targets": 10, "coastline": 25, "compute": 25}
COASTLINE_CONTROLLERS = ("vs_nmpc", "moments_nmpc", "moments_ibvs")
COMPUTE_CONTROLLERS = ("vs_nmpc", "moments_nmpc")
CONTROLLER_NAMES = {
    "vs_nmpc": "VS-NMPC (the paper's)",
    "moments_nmpc": "image-moment NMPC",
    "moments_ibvs": "image-moment IBVS",
}
ERROR_LABELS = {
    "centroid_u": "centroid error along u [px]",
    "centroid_v": "centroid error along v [px]",
    "area": "normalised area error",
    "angle": "angle error [deg]",
}
FLIGHT_LABELS = {
    "along_shore_speed": "speed along the shore [m/s]",
    "altitude_error": "altitude error [m]",
}
COMPUTE_LABELS = {
    "refresh_rate": "refresh rate [solves/s]",
    "controller_peak_memory_kib": "peak allocation in a solve, median [KiB]",
}
ALL_TARGETS = "all targets"


def StudySessions(study: str, sessions: int, duration: float | None) -> list[Session]:
    """The sessions of one study, seeds 0 .. sessions - 1; a coastline
    study's seed by seed, each seed's controllers in turn, so that the
    controllers' solve times meet the machine's slow and fast spells
    alike (the refresh-rate claim compares them)."""
    if study == "targets":
        return [
            Session(
                diagram="deformable",
                overrides=[f"target_preset={preset}"],
                controller="vs_nmpc",
                seed=seed,
                duration=duration,
            )
            for preset in DEFORMABLE_TARGET_PRESETS
            for seed in range(sessions)
        ]
    controllers = COASTLINE_CONTROLLERS if study == "coastline" else COMPUTE_CONTROLLERS
    return [
        Session(diagram="coastline", controller=c, seed=seed, duration=duration)
        for seed in range(sessions)
        for c in controllers
    ]


def StudyRows(table: ResultTable, sessions: list[Session]) -> pd.DataFrame:
    """The rows of these sessions found in the table (finished or failed)."""
    ids = {PrepareSession(s).session_id for s in sessions}
    rows = table.Read()
    return rows[rows["session_id"].isin(ids)].reset_index(drop=True)


def _ordered(summary: pd.DataFrame, order) -> pd.DataFrame:
    return summary.loc[[g for g in order if g in summary.index]]


def SaveStudyFigure(study: str, rows: pd.DataFrame, path: pathlib.Path, count: int):
    """The study's figure (the paper's bar plots) from its rows."""
    if study == "targets":
        everything = rows.assign(target_preset=ALL_TARGETS)
        summary = Summarise(
            pd.concat([rows, everything]), "target_preset", ERROR_LABELS
        )
        SaveBarFigure(
            _ordered(summary, [*DEFORMABLE_TARGET_PRESETS, ALL_TARGETS]),
            ERROR_LABELS,
            path,
            f"Deformable targets, VS-NMPC: mean |error| over the second half "
            f"of each session ({count} sessions per target)",
        )
    elif study == "coastline":
        labels = {**ERROR_LABELS, **FLIGHT_LABELS}
        summary = Summarise(rows, "controller", labels)
        SaveBarFigure(
            _ordered(summary, COASTLINE_CONTROLLERS),
            labels,
            path,
            f"Coastline tracking: mean |error| over the second half of each "
            f"session ({count} sessions per controller)",
            group_labels=CONTROLLER_NAMES,
            columns=3,
        )
    else:
        scaled = rows.assign(
            controller_peak_memory_kib=rows["controller_peak_memory"] / 1024,
        )
        summary = Summarise(scaled, "controller", COMPUTE_LABELS)
        SaveBarFigure(
            _ordered(summary, COMPUTE_CONTROLLERS),
            COMPUTE_LABELS,
            path,
            f"Computation on the coastline ({count} sessions per controller)",
            centre="median",
            group_labels=CONTROLLER_NAMES,
            columns=3,
        )


def _measured_table(rows: pd.DataFrame, by: str, labels: dict, order) -> str:
    summary = _ordered(Summarise(rows, by, labels), order)
    lines = [
        f"| {by} | " + " | ".join(labels.values()) + " |",
        "|---|" + "---|" * len(labels),
    ]
    for group in summary.index:
        cells = []
        for metric in labels:
            s = summary.loc[group, metric]
            if not s["count"]:
                cells.append("-")
                continue
            cells.append(
                f"{s['mean']:.3g} +- {s['std']:.2g} [{s['min']:.3g}, {s['max']:.3g}]"
            )
        lines.append(f"| {group} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def MemorySessions(count: int, duration: float | None) -> list[Session]:
    """The fresh-process memory sessions: seeds 0 .. count - 1 of both
    NMPCs on the coastline, the controllers in turn."""
    return StudySessions("compute", count, duration)


def WriteClaims(
    path: pathlib.Path,
    table: ResultTable,
    sessions: int | None,
    duration,
    fresh: pd.DataFrame | None = None,
):
    """claims.md: the claims from the coastline and compute rows in the
    folder, and the measured statistics of every study found there.

    Args:
        sessions: ``--sessions`` (None for each study's default).
        duration: ``--duration`` (None for the scenarios' own).
        fresh: the fresh-process memory rows (studies.memory), or None.
    """
    rows = {
        study: StudyRows(
            table,
            StudySessions(study, sessions or DEFAULT_SESSIONS[study], duration),
        )
        for study in STUDIES
    }
    coastline, compute, targets = rows["coastline"], rows["compute"], rows["targets"]
    claims = [SteadyStateErrorClaim(coastline, "coastline.png")]
    claims += SuperiorityClaims(coastline, "coastline.png")
    claims += [RefreshRateClaim(compute, "compute.png")]
    claims += MemoryClaims(compute, "compute.png", fresh)
    length = "the scenarios' durations" if duration is None else f"{duration:g} s"
    preamble = (
        "# The paper's claims, measured\n\n"
        f"Sessions of {length}; {len(coastline)} coastline, {len(compute)} "
        f"compute and {len(targets)} deformable-target rows"
        + ("" if fresh is None else f", {len(fresh)} fresh-process memory rows")
        + ". The numbers are "
        "computed from the rows in rows/ (and memory.csv) by "
        "examples/paper_statistics.py, "
        "the verdicts by the rules "
        "of studies/claims.py. Errors are each session's mean |error| over "
        "the second half of its run, then mean +- std over sessions."
    )
    parts = [ClaimsMarkdown(claims, preamble)]
    error_labels = {k: f"{k} [{u}]" for k, u in ERROR_METRICS.items()}
    if len(coastline):
        parts.append(
            "## Coastline, every controller (mean +- std [min, max])\n\n"
            + _measured_table(
                coastline,
                "controller",
                {**error_labels, **FLIGHT_LABELS},
                COASTLINE_CONTROLLERS,
            )
        )
    if len(targets):
        parts.append(
            "## Deformable targets, VS-NMPC (mean +- std [min, max])\n\n"
            + _measured_table(
                targets, "target_preset", error_labels, DEFORMABLE_TARGET_PRESETS
            )
        )
    path.write_text("\n\n".join(parts) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument(
        "--study",
        choices=(*STUDIES, "all"),
        default="all",
        help="which study to run",
    )
    parser.add_argument(
        "--sessions",
        type=int,
        default=None,
        metavar="K",
        help="sessions per target (targets) or per controller (coastline, "
        f"compute); None for the paper's {DEFAULT_SESSIONS}",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time of a session [s]; None for the scenarios' own",
    )
    parser.add_argument(
        "--memory-sessions",
        type=int,
        default=3,
        metavar="M",
        help="seeds of each NMPC run in a fresh local process for the "
        "resident-set claim (with the coastline or compute study; 0: none)",
    )
    add_study_arguments(
        parser,
        "output/paper_statistics",
        "where rows, figures and claims.md are written",
    )
    args = parser.parse_args(argv)
    if args.sessions is not None and args.sessions < 1:
        parser.error(f"--sessions must be at least 1, got {args.sessions}")
    if args.memory_sessions < 0:
        parser.error(
            f"--memory-sessions must be at least 0, got {args.memory_sessions}"
        )
    selected = STUDIES if args.study == "all" else (args.study,)
    table = ResultTable(args.output_dir)
    exit_code = 0
    for study in selected:
        count = args.sessions or DEFAULT_SESSIONS[study]
        sessions = StudySessions(study, count, args.duration)
        start = time.perf_counter()
        report = RunStudy(
            sessions,
            args.output_dir,
            scheduler=args.scheduler,
            workers=args.processes,
            name=study,
        )
        print(
            f"{study}: {report.sessions} sessions, {report.skipped} found done, "
            f"{report.ran} run ({report.failed} failed) in "
            f"{time.perf_counter() - start:.0f} s"
        )
        if report.interrupted:
            print(
                f"interrupted by {report.interrupted}; run the same command "
                f"again to resume"
            )
            return 1
        exit_code |= int(report.failed > 0)
        report.rows.to_csv(args.output_dir / f"{study}.csv", index=False)
        figure = args.output_dir / f"{study}.png"
        SaveStudyFigure(study, report.rows, figure, count)
        print(f"wrote {args.output_dir / f'{study}.csv'}, {figure}")
    fresh = None
    if args.memory_sessions and {"coastline", "compute"} & set(selected):
        start = time.perf_counter()
        memory = MemoryProbes(
            MemorySessions(args.memory_sessions, args.duration),
            args.output_dir / "memory.csv",
            processes=args.processes,
        )
        fresh = memory.rows
        print(
            f"memory: {len(fresh)} fresh-process sessions, {memory.measured} run, "
            f"in {time.perf_counter() - start:.0f} s; wrote "
            f"{args.output_dir / 'memory.csv'}"
        )
        if memory.interrupted:
            print(
                f"interrupted by {memory.interrupted}; run the same command "
                f"again to resume"
            )
            return 1
    WriteClaims(
        args.output_dir / "claims.md", table, args.sessions, args.duration, fresh
    )
    print(f"wrote {args.output_dir / 'claims.md'}")
    return exit_code


if __name__ == "__main__":
    sys.exit(main())
