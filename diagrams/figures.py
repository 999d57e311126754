"""The paper's figures (matplotlib, PNG) from a :class:`SimulationResult`.

As the paper's Figs. (cam_targ_6), (coast_nmpc): centroid errors along u
and v [px], the normalised area error, the angle error [deg], and the two
constraint values L1 and L2; plus the vehicle's 3-D path.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from diagrams.simulation import SimulationResult  # noqa: E402

__all__ = ["SaveErrorFigure", "SavePathFigure", "SavePaperFigures"]


def SaveErrorFigure(result: SimulationResult, path, title: str = "") -> pathlib.Path:
    """The six panels of the paper's result figures, one PNG."""
    e = result.errors
    panels = [
        (e.centroid_u, "centroid error u [px]"),
        (e.centroid_v, "centroid error v [px]"),
        (e.area, "normalised area error [-]"),
        (e.angle, "angle error [deg]"),
        (e.L1, "L1 (field of view) [-]"),
        (e.L2, "L2 (area) [-]"),
    ]
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, (series, label) in zip(axes.flat, panels, strict=True):
        ax.plot(result.times, series, lw=1.2)
        if label.startswith("L"):
            ax.set_ylim(-0.05, 1.1)
            ax.axhline(1.0, color="grey", lw=0.8, ls="--")
        else:
            ax.axhline(0.0, color="grey", lw=0.8, ls="--")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "polygon-state errors and constraint values")
    fig.tight_layout()
    path = pathlib.Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def SavePathFigure(
    result: SimulationResult, path, contour_W: np.ndarray | None = None, title=""
) -> pathlib.Path:
    """The vehicle's 3-D path and its ground track, with the contour (at
    the end of the run) where the camera could have seen it."""
    p = result.vehicle_state[:, :3]
    margin = max(0.8 * float(np.max(p[:, 2])), 5.0)  # about a half footprint
    lower, upper = p[:, :2].min(axis=0) - margin, p[:, :2].max(axis=0) + margin
    fig = plt.figure(figsize=(9, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.8, label="vehicle")
    ax.plot(
        p[:, 0], p[:, 1], 0 * p[:, 2], lw=1, ls="--", color="grey", label="ground track"
    )
    ax.scatter(*p[0], color="green", label="start")
    ax.scatter(*p[-1], color="red", label="end")
    if contour_W is not None:
        c = np.asarray(contour_W).reshape(-1, 3)
        near = np.all((c[:, :2] >= lower) & (c[:, :2] <= upper), axis=1)
        ax.plot(
            c[near, 0],
            c[near, 1],
            c[near, 2],
            ".",
            ms=2,
            color="tab:cyan",
            label="contour (end)",
        )
    ax.set_xlim(lower[0], upper[0])
    ax.set_ylim(lower[1], upper[1])
    ax.set_zlim(0.0, 1.2 * float(np.max(p[:, 2])))
    extent = np.array(
        [upper[0] - lower[0], upper[1] - lower[1], 1.2 * float(np.max(p[:, 2]))]
    )
    ax.set_box_aspect(extent / extent.max())
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left")
    ax.set_title(title or "3-D path")
    fig.tight_layout()
    path = pathlib.Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def SavePaperFigures(
    result: SimulationResult, output_dir, contour_W=None, title=""
) -> list[pathlib.Path]:
    """Writes ``errors.png`` and ``path_3d.png`` into ``output_dir``."""
    output_dir = pathlib.Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    return [
        SaveErrorFigure(result, output_dir / "errors.png", title),
        SavePathFigure(result, output_dir / "path_3d.png", contour_W, title),
    ]
