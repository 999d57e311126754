"""The study runner: a list of sessions on a ``dask.distributed`` cluster.

:func:`RunStudy` loads each session's scenario where the study runs (its
YAML and hash identify the session), skips the sessions whose row is
already in the study folder with status ``ok``, and submits the others to
a :class:`distributed.Client`: a :class:`distributed.LocalCluster` of one
single-threaded worker *process* per core by default (IPOPT's linear
solvers are not thread-safe), or an existing cluster given by the address
of its scheduler. Each session's row is written as soon as it finishes
(:class:`studies.table.ResultTable`); a session that raises is a row with
its error and the study goes on; a tqdm bar counts the sessions.

SIGTERM and SIGINT stop a study cleanly: the pending sessions are
cancelled, the cluster it started is closed, the finished rows stay, and
running the same study in the same folder resumes it.

To spread a study over machines, start a scheduler and workers (each with
this project installed, one thread per worker)::

    dask scheduler                       # prints tcp://HOST:8786
    dask worker tcp://HOST:8786 --nworkers 4 --nthreads 1

and pass the address (``scheduler="tcp://HOST:8786"``, or ``--scheduler``
in the examples). The scenario travels with the session as YAML, so the
workers need no scenario files; the rows are written where the study runs.
"""

import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import pathlib
import signal
import threading

import dask
import pandas as pd
from distributed import Client, LocalCluster, as_completed
from tqdm import tqdm

from diagrams.scenario_io import ScenarioYaml
from studies.sessions import (
    FailedRow,
    LoadSessionScenario,
    RunSession,
    ScenarioHash,
    Session,
    SessionId,
)
from studies.table import ResultTable

__all__ = [
    "SCHEDULER_TIMEOUT",
    "PreparedSession",
    "StudyReport",
    "PrepareSession",
    "StudyClient",
    "Interrupted",
    "StopOnSignals",
    "RunStudy",
]


# How long a client waits for a scheduler given by address [s].
SCHEDULER_TIMEOUT = 20.0


@dataclasses.dataclass
class PreparedSession:
    """A session with its loaded scenario, ready to submit."""

    session: Session
    session_id: str
    # The scenario's YAML, or None if it did not load (see error).
    scenario_yaml: str | None
    scenario_hash: str = ""  # ScenarioHash of the scenario, "" if none
    error: str = ""  # why the scenario did not load


@dataclasses.dataclass
class StudyReport:
    """What :func:`RunStudy` did."""

    folder: pathlib.Path
    sessions: int  # in the study
    skipped: int  # whose row was already there, status ok
    ran: int  # rows written by this run
    failed: int  # of those, failed
    interrupted: str  # "" or the signal that stopped the run
    rows: pd.DataFrame  # the study's rows found in the folder


def PrepareSession(session: Session) -> PreparedSession:
    """Loads a session's scenario and names the session by its hash; a
    scenario that does not load makes a session that fails at once."""
    try:
        scenario = LoadSessionScenario(session)
    except Exception as error:  # a bad session is a failed row, not an abort
        spec = json.dumps(dataclasses.asdict(session), sort_keys=True)
        digest = hashlib.sha256(spec.encode()).hexdigest()
        return PreparedSession(
            session, SessionId(session, digest), None, error=str(error)
        )
    scenario_hash = ScenarioHash(scenario)
    return PreparedSession(
        session,
        SessionId(session, scenario_hash),
        ScenarioYaml(scenario),
        scenario_hash,
    )


def AvailableCores() -> int:
    """The cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@contextlib.contextmanager
def StudyClient(scheduler: str | None = None, workers: int | None = None):
    """A ``distributed.Client``: on the scheduler at ``scheduler``, or on a
    ``LocalCluster`` of ``workers`` single-threaded processes (default one
    per core) that is closed with the client.

    Raises:
        ValueError: for a worker count below 1, or a scheduler that does
            not answer within ``SCHEDULER_TIMEOUT``.
    """
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except OSError as error:
            raise ValueError(
                f"no Dask scheduler answers at {scheduler!r}: {error}"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    workers = AvailableCores() if workers is None else workers
    if isinstance(workers, bool) or not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    with (
        # Without the workers' statistical profiler: a thread that samples
        # every 10 ms costs a core's time and allocates during the solves
        # whose allocations the sessions trace (studies.sessions.SolveProbe).
        dask.config.set({"distributed.worker.profile.enabled": False}),
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


class Interrupted(Exception):
    """A signal stopped the study."""


@contextlib.contextmanager
def StopOnSignals():
    """SIGTERM and SIGINT raise :class:`Interrupted` once (in the main
    thread); later ones are ignored while the study cleans up."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signals = (signal.SIGTERM, signal.SIGINT)

    def stop(signum, _frame):
        for s in signals:
            signal.signal(s, signal.SIG_IGN)
        raise Interrupted(signal.Signals(signum).name)

    previous = {s: signal.signal(s, stop) for s in signals}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def RunStudy(
    sessions: list[Session],
    folder: str | pathlib.Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    name: str = "study",
) -> StudyReport:
    """Runs the sessions not yet done in ``folder``; returns what it did.

    Args:
        sessions: the study; two sessions with one scenario are one.
        folder: the study folder (its ``rows/`` hold one file per session).
        scheduler: the address of a running scheduler, or None for a
            ``LocalCluster``.
        workers: the ``LocalCluster``'s processes (default one per core);
            ignored with ``scheduler``.
        progress: show a tqdm bar of the sessions (on stderr).
        name: the bar's label.

    A row whose status is ``failed`` is run again; SIGTERM or SIGINT stop
    the run (``StudyReport.interrupted``) with every finished row kept.
    """
    table = ResultTable(folder)
    table.RemoveTemporaryFiles()
    prepared = {}
    for session in sessions:
        entry = PrepareSession(session)
        prepared.setdefault(entry.session_id, entry)
    statuses = table.Statuses()
    pending = [e for i, e in prepared.items() if statuses.get(i) != "ok"]
    skipped = len(prepared) - len(pending)
    ran = failed = 0
    interrupted = ""
    bar = tqdm(
        total=len(prepared),
        initial=skipped,
        desc=name,
        unit="session",
        disable=not progress,
    )

    def record(entry, row):
        nonlocal ran, failed
        row.session_id = entry.session_id
        table.Write(row)
        ran += 1
        if row.status != "ok":
            failed += 1
            bar.write(f"{row.session_id}: failed: {row.error}")
        bar.update()

    try:
        with StopOnSignals():
            for entry in [e for e in pending if e.scenario_yaml is None]:
                record(entry, FailedRow(entry.session, entry.error))
            runnable = [e for e in pending if e.scenario_yaml is not None]
            if runnable:
                with StudyClient(scheduler, workers) as client:
                    futures = {
                        client.submit(
                            RunSession,
                            e.session,
                            e.scenario_yaml,
                            key=f"session-{e.session_id}",
                            pure=False,
                        ): e
                        for e in runnable
                    }
                    try:
                        for future in as_completed(futures):
                            entry = futures[future]
                            try:
                                row = future.result()
                            except Exception as error:  # a lost worker
                                row = FailedRow(
                                    entry.session,
                                    f"{type(error).__name__}: {error}",
                                    entry.scenario_hash,
                                )
                            record(entry, row)
                    finally:
                        client.cancel(list(futures))
    except (Interrupted, KeyboardInterrupt) as stop:
        interrupted = str(stop) or "SIGINT"
    finally:
        bar.close()
    rows = table.Read()
    rows = rows[rows["session_id"].isin(prepared)].reset_index(drop=True)
    return StudyReport(
        folder=table.folder,
        sessions=len(prepared),
        skipped=skipped,
        ran=ran,
        failed=failed,
        interrupted=interrupted,
        rows=rows,
    )
