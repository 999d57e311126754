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

import multiprocessing
import os
import pathlib
import resource

import pandas as pd
import psutil

from studies.sessions import RunSession, Session

__all__ = ["MEMORY_COLUMNS", "MemoryProbes"]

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


def _pool(processes: int):
    """Worker processes that each run one task and exit (a fresh process a
    session), spawned so that none inherits this process's memory."""
    context = multiprocessing.get_context("spawn")
    return context.Pool(processes, maxtasksperchild=1)


def MemoryProbes(
    sessions: list[Session], path: str | pathlib.Path, processes: int = 1
) -> pd.DataFrame:
    """Runs every session not yet in the CSV file at ``path`` with status
    "ok" in a fresh process, ``processes`` at a time; writes the file
    after each session (an interrupted run keeps the finished ones) and
    returns the rows of ``sessions``.

    Raises:
        ValueError: for ``processes`` below 1.
    """
    if isinstance(processes, bool) or not (
        isinstance(processes, int) and processes >= 1
    ):
        raise ValueError(f"processes must be an integer >= 1, got {processes!r}")
    from studies.runner import PrepareSession  # not in the probes' processes

    path = pathlib.Path(path)
    ids = [PrepareSession(s).session_id for s in sessions]
    rows = []
    if path.exists():
        done = pd.read_csv(path, keep_default_na=False)
        rows = done[done["status"] == "ok"].to_dict("records")
    measured = {row["session_id"] for row in rows}
    pending = [s for s, i in zip(sessions, ids, strict=True) if i not in measured]
    if pending:
        with _pool(processes) as pool:
            for row in pool.imap(_measure, pending):
                rows.append(row)
                pd.DataFrame(rows, columns=list(MEMORY_COLUMNS)).to_csv(
                    path, index=False
                )
    table = pd.DataFrame(rows, columns=list(MEMORY_COLUMNS))
    return table[table["session_id"].isin(ids)].reset_index(drop=True)
