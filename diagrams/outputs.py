"""Writing a run's folder safely: replay, figures, video, data, scenario.

A :class:`RunFolder` is checked before anything is simulated: a path that
is a file, a folder that cannot be written or one that holds an earlier
run (any of :data:`RUN_FILES`) is refused with a one-line ``ValueError``,
unless ``overwrite`` is set: then the earlier run's files are deleted
first, so no file of it is left beside the new run's. Every file is
written under a temporary name (``.<name>.partial``) and renamed into
place when complete; :func:`WriteRunOutputs` writes ``summary.json`` last,
with the run's ``status`` (``completed``, ``interrupted`` or ``failed``),
why it ended, the units of its values and the files written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import pathlib
import tempfile

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer

from diagrams.figures import SaveErrorFigure, SavePathFigure
from diagrams.scenario_io import SaveScenario
from diagrams.scenarios import SensingAndControlConfig
from diagrams.simulation import SUMMARY_UNITS, SimulationResult
from systems.camera_view_recorder import CameraViewRecorder

__all__ = ["RUN_FILES", "RunFolder", "WrittenRun", "WriteRunOutputs", "json_safe"]

# The files a run writes (the GIF: what earlier versions wrote where no MP4
# encoder was found). Any of them, or of their temporary names, in a folder
# means it holds a run.
RUN_FILES = (
    "scenario.yaml",
    "data.npz",
    "errors.png",
    "path_3d.png",
    "camera_view.mp4",
    "camera_view.gif",
    "replay.html",
    "summary.json",
)


def _temporary_name(name: str) -> str:
    return f".{name}.partial"


def json_safe(value):
    """``value`` with every non-finite float replaced by None and numpy
    scalars and arrays by Python numbers and lists (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class RunFolder:
    """A run's output folder, checked and cleared before the run.

    Args:
        path: the folder; created if missing.
        overwrite: replace an earlier run found there (its files are
            deleted now) instead of refusing the folder.

    Raises:
        ValueError: one line naming the folder, if it is a file, cannot be
            created or written, or holds an earlier run and ``overwrite``
            is not set.
    """

    def __init__(self, path: str | pathlib.Path, *, overwrite: bool = False):
        self.path = pathlib.Path(path)
        self.written: dict[str, pathlib.Path] = {}
        if self.path.exists() and not self.path.is_dir():
            raise ValueError(f"output folder '{self.path}' is a file, not a folder")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            probe, probe_path = tempfile.mkstemp(dir=self.path, prefix=".write-probe-")
            os.close(probe)
            os.unlink(probe_path)
        except OSError as error:
            raise ValueError(
                f"output folder '{self.path}' is not writable: {error.strerror}"
            ) from None
        earlier = self.earlier_run_files()
        if earlier and not overwrite:
            names = ", ".join(path.name for path in earlier)
            raise ValueError(
                f"output folder '{self.path}' holds an earlier run ({names}): "
                "overwrite it (--overwrite) or choose another folder"
            )
        for path in earlier:
            path.unlink()

    def earlier_run_files(self) -> list[pathlib.Path]:
        """The files of a run (:data:`RUN_FILES`, finished or partial) in
        the folder."""
        names = [n for name in RUN_FILES for n in (name, _temporary_name(name))]
        return [self.path / n for n in names if (self.path / n).is_file()]

    def temporary_path(self, name: str) -> pathlib.Path:
        """Where ``name`` is written until :meth:`Commit` renames it."""
        return self.path / _temporary_name(name)

    def Commit(self, kind: str, name: str) -> pathlib.Path:
        """Renames the complete temporary file of ``name`` into place."""
        final = self.path / name
        os.replace(self.temporary_path(name), final)
        self.written[kind] = final
        return final

    def Discard(self, name: str):
        """Deletes the temporary file of ``name``, if any."""
        self.temporary_path(name).unlink(missing_ok=True)

    @contextlib.contextmanager
    def Writing(self, kind: str, name: str):
        """Yields the temporary path of ``name``; renames it into place if
        the block succeeds, deletes it if it raises."""
        try:
            yield self.temporary_path(name)
        except BaseException:
            self.Discard(name)
            raise
        self.Commit(kind, name)


@dataclasses.dataclass
class WrittenRun:
    """What :func:`WriteRunOutputs` wrote, and the status it recorded."""

    files: dict[str, pathlib.Path]  # keyed by kind ("data", "video", ...)
    status: str  # "completed", "interrupted" or "failed"
    termination: str  # why the run ended (or which file failed)


def _save_arrays(path: pathlib.Path, arrays: dict, units: dict):
    with open(path, "wb") as file:
        np.savez_compressed(file, **arrays, units=np.array(json.dumps(units)))


def WriteRunOutputs(
    folder: RunFolder,
    result: SimulationResult,
    scenario: SensingAndControlConfig,
    *,
    meshcat: Meshcat | None = None,
    visualizer: MeshcatVisualizer | None = None,
    recorder: CameraViewRecorder | None = None,
    contour_W: np.ndarray | None = None,
    title: str = "",
) -> WrittenRun:
    """Writes everything a run produced into its folder, ``summary.json``
    last.

    Files: ``scenario.yaml`` (reloadable with ``LoadScenario``),
    ``data.npz`` (every time series, each 2-D array ``X`` with its column
    names in ``X_columns``, the units of all in ``units``, a JSON string),
    ``errors.png`` and ``path_3d.png`` (the paper's figures),
    ``camera_view.mp4`` if the recorder streamed frames into
    ``folder.temporary_path("camera_view.mp4")`` (it is finalised here),
    ``replay.html`` (a self-contained Meshcat replay) if Meshcat recorded
    the run, and ``summary.json``: ``status``, ``termination``, the values
    of ``result.summary`` (None where undefined), their ``units``, the
    ``files`` written and any ``output_errors`` (a file that could not be
    written makes the status ``failed``).

    Returns:
        The :class:`WrittenRun`.
    """
    output_errors = {}

    def attempt(kind, write):
        try:
            write()
        except Exception as error:  # one output failing must not lose the rest
            output_errors[kind] = f"{type(error).__name__}: {error}"

    def scenario_file():
        with folder.Writing("scenario", "scenario.yaml") as path:
            SaveScenario(scenario, path)

    def data_file():
        with folder.Writing("data", "data.npz") as path:
            _save_arrays(path, result.as_arrays(), result.units())

    def error_figure():
        with folder.Writing("errors_figure", "errors.png") as path:
            SaveErrorFigure(result, path, title)

    def path_figure():
        with folder.Writing("path_figure", "path_3d.png") as path:
            SavePathFigure(result, path, contour_W, title)

    def video():
        if recorder.FinishStream() > 0:
            folder.Commit("video", "camera_view.mp4")
        else:
            folder.Discard("camera_view.mp4")

    def replay():
        visualizer.StopRecording()
        visualizer.PublishRecording()
        with folder.Writing("replay", "replay.html") as path:
            path.write_text(meshcat.StaticHtml())

    attempt("scenario", scenario_file)
    attempt("data", data_file)
    attempt("errors_figure", error_figure)
    attempt("path_figure", path_figure)
    if recorder is not None:
        attempt("video", video)
    if meshcat is not None and visualizer is not None:
        attempt("replay", replay)
    status, termination = result.outcome, result.termination
    if output_errors and status == "completed":
        status = "failed"
        termination = "writing " + ", ".join(sorted(output_errors)) + " failed"
    summary = {
        "status": status,
        "termination": termination,
        **result.summary,
        "units": SUMMARY_UNITS,
        "files": sorted([*(p.name for p in folder.written.values()), "summary.json"]),
    }
    if output_errors:
        summary["output_errors"] = output_errors
    with folder.Writing("summary", "summary.json") as path:
        path.write_text(
            json.dumps(json_safe(summary), indent=2, allow_nan=False) + "\n"
        )
    return WrittenRun(dict(folder.written), status, termination)
