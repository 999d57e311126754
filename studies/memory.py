"""A controller's resident memory: sessions run each in a fresh process.

The resident set of a study's worker at a session's end (the rows'
``process_rss``) is not a controller's figure: a worker process runs many
sessions, of every controller, and its resident set keeps what the ones
before took (the allocator seldom returns memory). With the controllers'
sessions in turn, both NMPCs' workers read the same (within 0.3 % in a
run of the paper's 50 sessions), while in the order controller by
controller they read 14 % apart, the later controller's the larger.

:func:`MemoryProbes` runs each session in a new spawned process, where
nothing ran before, and reads that process's resident set when the
session starts (the imports: Drake, OpenCV, numba, the package) and its
peak (``ru_maxrss``) at the end (a session that raised is a row with
status "failed" and the error's text). It runs a few at a time and keeps
the figures in a CSV file, so that a re-run measures only what it has
not.
"""

import dataclasses
import multiprocessing
import os
import pathlib
import resource
import signal

import pandas as pd
import psutil

from studies.sessions import RunSession, Session

__all__ = ["MEMORY_COLUMNS", "MemoryReport", "MemoryProbes"]

# The columns of a probe's row (and of the CSV file).
MEMORY_COLUMNS = (
    "session_id",
    "controller",
    "seed",
    "status",
    "error",
    "process_start_rss",  # after the imports, before the session [bytes]
    "process_peak_rss",  # the process's peak resident set [bytes]
    "pid",  # the process's id (one process a session)
)


@dataclasses.dataclass
class MemoryReport:
    """What :func:`MemoryProbes` did."""

    rows: pd.DataFrame  # the sessions' rows found in the file, of MEMORY_COLUMNS
    measured: int  # sessions run this time
    interrupted: str = ""  # the signal that stopped the run, "" if none


def _measure(session: Session) -> dict:
    """Runs in the fresh process: the session, and its process's memory."""
    start = psutil.Process().memory_info().rss
    row = RunSession(session)
    # ru_maxrss is in KiB (Linux).
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return dict(
        session_id=row.session_id,
        controller=row.controller,
        seed=row.seed,
        status=row.status,
        error=row.error,
        process_start_rss=float(start),
        process_peak_rss=float(peak),
        pid=os.getpid(),
    )


def _ignore_interrupts():
    """A probe process's signals: SIGINT (a terminal's Ctrl-C reaches the
    whole process group) is the parent's to handle, which then ends its
    probes by SIGTERM; a process started after the parent began ignoring
    signals would otherwise inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _pool(processes: int):
    """Worker processes that each run one task and exit (a fresh process a
    session), spawned so that none inherits this process's memory."""
    context = multiprocessing.get_context("spawn")
    return context.Pool(processes, _ignore_interrupts, maxtasksperchild=1)


def _write(rows: list, path: pathlib.Path):
    """The rows as CSV, written to a temporary name and renamed (a kill
    mid-write leaves the previous file)."""
    temporary = path.with_name(path.name + ".tmp")
    pd.DataFrame(rows, columns=list(MEMORY_COLUMNS)).to_csv(temporary, index=False)
    os.replace(temporary, path)


def MemoryProbes(
    sessions: list[Session], path: str | pathlib.Path, processes: int = 1
) -> MemoryReport:
    """Runs every session not yet in the CSV file at ``path`` with status
    "ok" in a fresh process, ``processes`` at a time, and writes the file
    after each session. SIGTERM or SIGINT stop the run
    (``MemoryReport.interrupted``) with every finished session kept.

    Raises:
        ValueError: for ``processes`` below 1.
    """
    if isinstance(processes, bool) or not (
        isinstance(processes, int) and processes >= 1
    ):
        raise ValueError(f"processes must be an integer >= 1, got {processes!r}")
    # Not in the probes' processes, which need none of it.
    from studies.runner import Interrupted, PrepareSession, StopOnSignals

    path = pathlib.Path(path)
    ids = [PrepareSession(s).session_id for s in sessions]
    rows = []
    if path.exists():
        done = pd.read_csv(path, keep_default_na=False)
        rows = done[done["status"] == "ok"].to_dict("records")
    measured = {row["session_id"] for row in rows}
    pending = [s for s, i in zip(sessions, ids, strict=True) if i not in measured]
    count, interrupted = 0, ""
    try:
        with StopOnSignals():
            if pending:
                with _pool(processes) as pool:
                    for row in pool.imap(_measure, pending):
                        rows.append(row)
                        count += 1
                        _write(rows, path)
    except (Interrupted, KeyboardInterrupt) as stop:
        interrupted = str(stop) or "SIGINT"
    table = pd.DataFrame(rows, columns=list(MEMORY_COLUMNS))
    table = table[table["session_id"].isin(ids)].reset_index(drop=True)
    return MemoryReport(table, count, interrupted)
