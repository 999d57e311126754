"""Writing a run's results: replay, figures, video, data, scenario."""

import json
import pathlib

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer

from diagrams.figures import SavePaperFigures
from diagrams.scenario_io import SaveScenario
from diagrams.scenarios import SensingAndControlConfig
from diagrams.simulation import SimulationResult
from systems.camera_view_recorder import CameraViewRecorder

__all__ = ["WriteRunOutputs"]


def WriteRunOutputs(
    output_dir: str | pathlib.Path,
    result: SimulationResult,
    scenario: SensingAndControlConfig,
    *,
    meshcat: Meshcat | None = None,
    visualizer: MeshcatVisualizer | None = None,
    recorder: CameraViewRecorder | None = None,
    contour_W: np.ndarray | None = None,
    title: str = "",
) -> dict[str, pathlib.Path]:
    """Writes everything a run produced into ``output_dir``.

    Files: ``scenario.yaml`` (reloadable with ``LoadScenario``),
    ``data.npz`` (every time series), ``summary.json`` (final and
    tail-mean errors, termination, wall time), ``errors.png`` and
    ``path_3d.png`` (the paper's figures), ``camera_view.mp4`` (or ``.gif``)
    if a recorder is given, and ``replay.html`` (a self-contained Meshcat
    replay) if Meshcat recorded the run.

    Returns:
        The written files, keyed by kind.
    """
    output_dir = pathlib.Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    written["scenario"] = output_dir / "scenario.yaml"
    SaveScenario(scenario, written["scenario"])
    written["data"] = output_dir / "data.npz"
    np.savez_compressed(written["data"], **result.as_arrays())
    written["summary"] = output_dir / "summary.json"
    summary = dict(result.summary, termination=result.termination)
    written["summary"].write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    errors_png, path_png = SavePaperFigures(result, output_dir, contour_W, title)
    written["errors_figure"], written["path_figure"] = errors_png, path_png
    if recorder is not None and recorder.frames:
        written["video"] = recorder.Save(output_dir / "camera_view")
    if meshcat is not None and visualizer is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
        written["replay"] = output_dir / "replay.html"
        written["replay"].write_text(meshcat.StaticHtml())
    return written
