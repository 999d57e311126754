"""Studies: sessions, the result table, the Dask runner (resume, an
existing cluster, a clean stop on SIGTERM), the claims and the paper's
statistics example."""

import dataclasses
import math
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import threading
import time
import types

import numpy as np
import pandas as pd
import pytest
from conftest import load_example
from distributed import LocalCluster

from studies.claims import (
    VERDICTS,
    MemoryClaims,
    RefreshRateClaim,
    SteadyStateErrorClaim,
    SuperiorityClaims,
)
from studies.memory import MemoryProbes
from studies.runner import RunStudy
from studies.sessions import (
    NON_REPRODUCIBLE_FIELDS,
    RunSession,
    Session,
    SessionRow,
    SolveProbe,
)
from studies.table import ResultTable

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _target_session(seed=0, controller="vs_nmpc", overrides=()):
    """A 2 s session on the drifting ellipse."""
    return Session(
        diagram="deformable",
        overrides=["target_preset=drifting_ellipse", *overrides],
        controller=controller,
        seed=seed,
        duration=2.0,
    )


def _row(session_id="a", status="ok", **metrics):
    return SessionRow(
        session_id=session_id,
        diagram="coastline",
        scenario_file="",
        overrides="[]",
        controller="vs_nmpc",
        seed=0,
        target_preset="",
        scenario_hash="0" * 64,
        status=status,
        **metrics,
    )


# ------------------------------------------------------------ sessions


def test_same_seed_reproduces_the_session_bit_for_bit():
    first, second = RunSession(_target_session(3)), RunSession(_target_session(3))
    assert first.status == "ok" and first.termination == "completed", first.error
    a, b = dataclasses.asdict(first), dataclasses.asdict(second)
    for name in NON_REPRODUCIBLE_FIELDS:
        a.pop(name), b.pop(name)
    assert a == b
    assert first.solves > 10 and first.memory_traced_solves >= 2
    assert first.refresh_rate > 0 and first.controller_peak_memory > 0
    assert np.isnan(first.along_shore_speed)  # coastline only
    other = RunSession(_target_session(4))
    assert other.scenario_hash != first.scenario_hash
    assert other.centroid_u != first.centroid_u


def test_the_probes_figure_is_not_moved_by_another_threads_allocation():
    # A solve that allocates 200 kB; during one traced solve another thread
    # allocates 2 MB, as a Dask worker's own threads do during some solves.
    class FakeMpc:
        def __init__(self):
            self.calls = 0

        def solve(self):
            self.calls += 1
            buffer = bytearray(200_000)
            if self.calls == 6:
                other = threading.Thread(target=lambda: bytearray(2_000_000))
                other.start()
                other.join()
            del buffer
            return np.zeros(6), types.SimpleNamespace(solve_time=1e-3)

    mpc = FakeMpc()
    probe = SolveProbe(mpc, trace_every=2)
    for _ in range(12):
        mpc.solve()
    median, largest = probe.PeakMemory()
    assert len(probe.peaks) == 6 and len(probe.times) == 6
    assert 200_000 <= median < 210_000
    assert largest >= 2_000_000
    assert all(map(math.isnan, SolveProbe(FakeMpc(), trace_every=2).PeakMemory()))


def test_memory_probes_run_each_session_in_its_own_process_and_resume(tmp_path):
    sessions = [_target_session(0), _target_session(0, controller="moments_nmpc")]
    path = tmp_path / "memory.csv"
    report = MemoryProbes(sessions, path, processes=1)
    rows = report.rows
    assert report.measured == 2 and not report.interrupted
    assert list(rows["status"]) == ["ok", "ok"], list(rows["error"])
    assert list(rows["controller"]) == ["vs_nmpc", "moments_nmpc"]
    assert rows["pid"].nunique() == 2 and os.getpid() not in set(rows["pid"])
    # Drake, OpenCV and numba are in before the session starts.
    assert (rows["process_start_rss"] > 100 * 2**20).all()
    assert (rows["process_peak_rss"] >= rows["process_start_rss"]).all()
    written = path.stat().st_mtime_ns
    again = MemoryProbes(sessions, path, processes=2)
    assert again.measured == 0 and path.stat().st_mtime_ns == written
    assert list(again.rows["process_peak_rss"]) == list(rows["process_peak_rss"])
    with pytest.raises(ValueError, match="processes must be an integer >= 1, got 0"):
        MemoryProbes(sessions, path, processes=0)


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"diagram": "ocean"}, "Session.diagram"),
        ({"controller": "pid"}, "Session.controller"),
        ({"seed": -1}, "Session.seed"),
        ({"duration": 0.0}, "Session.duration"),
        ({"memory_trace_every": 1}, "Session.memory_trace_every"),
    ],
)
def test_bad_session_names_the_field(changes, field):
    with pytest.raises(ValueError, match=field):
        Session(**changes)


# ------------------------------------------------------------ the table


def test_table_writes_whole_rows_and_ignores_half_written_ones(tmp_path):
    table = ResultTable(tmp_path)
    assert table.Read().empty and table.Statuses() == {}
    table.Write(_row("a", centroid_u=1.5))
    table.Write(_row("b", status="failed", error="boom"))
    # What a run killed in the middle of a write leaves.
    (table.rows_folder / ".c.parquet.tmp").write_bytes(b"PAR1 half a row")
    rows = table.Read()
    assert list(rows["session_id"]) == ["a", "b"]
    assert rows.loc[0, "centroid_u"] == 1.5 and math.isnan(rows.loc[1, "centroid_u"])
    assert table.Statuses() == {"a": "ok", "b": "failed"}
    table.Write(_row("b", centroid_u=2.0))  # a re-run replaces the row
    assert table.Statuses()["b"] == "ok"
    assert table.RemoveTemporaryFiles() == 1
    names = sorted(p.name for p in table.rows_folder.iterdir())
    assert names == ["a.parquet", "b.parquet"]


# ------------------------------------------------------------ the runner


def test_runner_on_an_existing_cluster_records_failures_and_goes_on(tmp_path):
    sessions = [_target_session(seed) for seed in (0, 1)]
    sessions.append(_target_session(0, controller="moments_nmpc"))
    # Loads, but the image-moment NMPC refuses 6 DoF on the worker.
    broken = _target_session(
        0,
        controller="moments_nmpc",
        overrides=["mpc.dof=6", "mpc.R=[5, 10, 30, 20, 20, 5]"],
    )
    # Does not load at all.
    unloadable = _target_session(0, overrides=["mpc.horizon=0"])
    with LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        report = RunStudy(
            [*sessions, broken, unloadable],
            tmp_path,
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    assert (report.sessions, report.ran, report.failed) == (5, 5, 2)
    ok = report.rows[report.rows["status"] == "ok"]
    assert len(ok) == 3 and set(ok["termination"]) == {"completed"}
    failed = report.rows[report.rows["status"] == "failed"]
    assert any("MpcConfig.dof" in e for e in failed["error"])
    assert any("MpcConfig.horizon" in e for e in failed["error"])
    assert len(report.rows) == 5
    for metric in ("centroid_u", "angle", "refresh_rate", "valid_fraction"):
        assert np.all(np.isfinite(ok[metric])), metric


# Three short sessions, then the script's own ending (argv[1]: its output).
_THREE_SESSIONS = """
import sys
from studies.sessions import Session

SESSIONS = [
    Session(diagram="deformable", overrides=["target_preset=rotating_star"],
            seed=seed, duration=2.0)
    for seed in range(3)
]
"""
STOPPABLE_STUDY = _THREE_SESSIONS + textwrap.dedent(
    """
    from studies.runner import RunStudy

    if __name__ == "__main__":
        report = RunStudy(SESSIONS, sys.argv[1], workers=1, progress=False)
        print(f"ran {report.ran} skipped {report.skipped}")
        sys.exit(3 if report.interrupted else 0)
    """
)
STOPPABLE_PROBES = _THREE_SESSIONS + textwrap.dedent(
    """
    from studies.memory import MemoryProbes

    if __name__ == "__main__":
        report = MemoryProbes(SESSIONS, sys.argv[1], processes=1)
        print(f"measured {report.measured} of {len(report.rows)}")
        sys.exit(3 if report.interrupted else 0)
    """
)


def _stopped_after_the_first(tmp_path, script_text, output, started):
    """Runs the script on ``output`` until ``started()``, stops it by
    SIGTERM and checks it said so (exit 3); returns the command and its
    environment, to run it again."""
    script = tmp_path / "script.py"
    script.write_text(script_text)
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    command = [sys.executable, str(script), str(output)]
    process = subprocess.Popen(
        command, env=environment, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 120
    while not started() and time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 3, stderr
    return command, environment


def test_sigterm_keeps_every_finished_row_and_the_next_run_resumes(tmp_path):
    folder = tmp_path / "study"
    table = ResultTable(folder)
    command, environment = _stopped_after_the_first(
        tmp_path, STOPPABLE_STUDY, folder, lambda: bool(table.RowFiles())
    )
    finished = table.RowFiles()
    assert 1 <= len(finished) < 3
    for path in finished:
        assert pd.read_parquet(path).loc[0, "status"] == "ok"
    run = subprocess.run(
        command, env=environment, capture_output=True, text=True, timeout=180
    )
    assert run.returncode == 0, run.stderr
    assert f"ran {3 - len(finished)} skipped {len(finished)}" in run.stdout
    assert set(table.Read()["status"]) == {"ok"} and len(table.RowFiles()) == 3


def test_sigterm_keeps_every_finished_memory_probe_and_the_next_run_resumes(
    tmp_path,
):
    path = tmp_path / "memory.csv"
    command, environment = _stopped_after_the_first(
        tmp_path, STOPPABLE_PROBES, path, path.exists
    )
    finished = pd.read_csv(path)
    assert 1 <= len(finished) < 3 and set(finished["status"]) == {"ok"}
    run = subprocess.run(
        command, env=environment, capture_output=True, text=True, timeout=180
    )
    assert run.returncode == 0, run.stderr
    assert f"measured {3 - len(finished)} of 3" in run.stdout
    assert len(pd.read_csv(path)) == 3


# ------------------------------------------------------------ the claims


def _rows(vs, moments, column):
    """Rows of the two NMPCs with the given per-seed values of a column."""
    records = []
    for controller, values in (("vs_nmpc", vs), ("moments_nmpc", moments)):
        for seed, value in enumerate(values):
            records.append(
                dict(controller=controller, seed=seed, status="ok", **{column: value})
            )
    return pd.DataFrame(records)


def test_claims_follow_from_the_numbers():
    refresh = RefreshRateClaim(_rows([300, 310], [100, 98], "refresh_rate"), "f")
    assert refresh.verdict == "reproduced" and "ratio 3.0" in refresh.measured
    assert RefreshRateClaim(_rows([150], [100], "refresh_rate"), "f").verdict == (
        "partly"
    )
    assert RefreshRateClaim(_rows([90], [100], "refresh_rate"), "f").verdict == (
        "refuted"
    )
    column = "controller_peak_memory"
    memory = MemoryClaims(_rows([80.0], [100.0], column), "f")[0]
    assert memory.verdict == "reproduced" and "20.0 % less" in memory.measured
    assert MemoryClaims(_rows([120.0], [100.0], column), "f")[0].verdict == "refuted"
    # The resident-set figure comes from the fresh processes' rows alone.
    assert MemoryClaims(_rows([1.0], [1.0], column), "f")[1].verdict == "not measured"
    fresh = _rows([430e6, 440e6], [500e6, 510e6], "process_peak_rss")
    resident = MemoryClaims(_rows([1.0], [1.0], column), "f", fresh)[1]
    assert resident.verdict == "partly" and "13.9 % less" in resident.measured
    errors = pd.concat(
        [
            _rows([1.0, 1.1, 0.9], [3.0, 5.0, 1.0], "centroid_u"),
            _rows([1.0, 1.1, 0.9], [3.0, 3.02, 2.98], "centroid_v"),
        ]
    )
    errors = errors.groupby(["controller", "seed", "status"], as_index=False).first()
    verdicts = [c.verdict for c in SuperiorityClaims(errors, "f")]
    # Lower mean and std on u; lower mean, higher std on v; no area, angle.
    assert verdicts == ["reproduced", "partly", "not measured", "not measured"]
    offsets = _rows([0.5, -0.4, 0.3], [2.0, 2.5, 3.0], "angle_bias")
    offsets["centroid_u_bias"] = [0.1, 0.2, -0.1, -1.0, 1.0, 0.5]
    steady = SteadyStateErrorClaim(offsets, "f")
    # The angle's offset is consistent, the centroid's sign is not.
    assert steady.verdict == "partly" and set(VERDICTS) >= {steady.verdict}


# ------------------------------------------------------------ the example


def test_paper_statistics_runs_and_a_second_call_runs_nothing(tmp_path, capsys):
    example = load_example("paper_statistics")
    argv = ["--study", "coastline", "--sessions", "2", "--duration", "5"]
    argv += ["--memory-sessions", "1"]
    argv += ["--processes", "2", "--output-dir", str(tmp_path)]
    assert example.main(argv) == 0
    out = capsys.readouterr().out
    assert "coastline: 6 sessions, 0 found done, 6 run (0 failed)" in out
    assert "memory: 2 fresh-process sessions, 2 run" in out
    for name in ("coastline.csv", "coastline.png", "claims.md", "memory.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = pd.read_csv(tmp_path / "coastline.csv")
    assert sorted(rows["controller"].unique()) == [
        "moments_ibvs",
        "moments_nmpc",
        "vs_nmpc",
    ]
    assert np.all(np.isfinite(rows["along_shore_speed"]))
    assert np.all(rows["along_shore_speed"] > 0.5)
    claims = (tmp_path / "claims.md").read_text()
    table = [line for line in claims.splitlines() if line.startswith("| The")]
    assert len(table) == 8
    # The compute claims come from the coastline study's NMPC sessions.
    assert all(any(f"**{v}**" in line for v in VERDICTS[:3]) for line in table), table
    written = {p: p.stat().st_mtime_ns for p in ResultTable(tmp_path).RowFiles()}
    assert example.main(argv) == 0
    assert "6 found done, 0 run" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in written} == written
