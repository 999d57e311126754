"""The paper's figures (matplotlib, PNG) from a :class:`SimulationResult`.

As the paper's Figs. (cam_targ_6), (coast_nmpc): the centroid errors along
u and v [px], the area error and the angle error [deg]; in place of the
paper's constraint values L1 and L2, which stay at 1 until a barrier's
margin is entered, the distances those barriers act on, in units of their
margins (model/barriers.py's ``rho``): the centroid's to the nearest
field-of-view edge and the area's to the nearer area bound, with the
margin (``rho = 1``) and the boundary (``rho = 0``) drawn. Plus the
vehicle's 3-D path.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from diagrams.simulation import SimulationResult  # noqa: E402

__all__ = ["SaveErrorFigure", "SavePathFigure"]


def _margin_panel(ax, times, series, label):
    """A distance in margins, with the margin and the boundary drawn."""
    ax.plot(times, series, lw=1.2)
    ax.axhline(
        1.0, color="tab:orange", lw=1.0, ls="--", label="margin (barrier acts below)"
    )
    ax.axhline(0.0, color="tab:red", lw=1.0, label="boundary")
    finite = series[np.isfinite(series)]
    top = max(1.5, 1.1 * float(finite.max())) if finite.size else 1.5
    bottom = min(-0.1, 1.1 * float(finite.min())) if finite.size else -0.1
    ax.set_ylim(bottom, top)
    ax.set_ylabel(label)
    ax.legend(loc="upper right", fontsize=8)


def _save_png(fig, path) -> pathlib.Path:
    """Lays ``fig`` out, writes it to ``path`` as a PNG and closes it."""
    fig.tight_layout()
    path = pathlib.Path(path)
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
    return path


def SaveErrorFigure(result: SimulationResult, path, title: str = "") -> pathlib.Path:
    """The polygon-state errors and the barriers' distances, one PNG.

    Frames without features are gaps.
    """
    e = result.errors
    errors = [
        (e.centroid_u, "centroid error, horizontal (u) [px]"),
        (e.centroid_v, "centroid error, vertical (v) [px]"),
        (e.area, "area error [fraction of desired area]"),
        (e.angle, "orientation error [deg]"),
    ]
    fig, axes = plt.subplots(3, 2, figsize=(12, 10), sharex=True)
    for ax, (series, label) in zip(axes.flat[:4], errors, strict=True):
        ax.plot(result.times, series, lw=1.2)
        ax.axhline(0.0, color="grey", lw=0.8, ls="--")
        ax.set_ylabel(label)
    _margin_panel(
        axes.flat[4],
        result.times,
        e.fov_margins,
        "centroid to field-of-view edge [margins]",
    )
    _margin_panel(
        axes.flat[5],
        result.times,
        e.area_margins,
        "area to nearer area bound [margins]",
    )
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "polygon-state errors and distances to the constraints")
    return _save_png(fig, path)


def SavePathFigure(
    result: SimulationResult, path, contour_W: np.ndarray | None = None, title=""
) -> pathlib.Path:
    """The vehicle's 3-D path and its ground track, with the contour (at
    the end of the run) where the camera could have seen it."""
    p = result.vehicle_state[:, :3]
    p = p[np.all(np.isfinite(p), axis=1)]
    fig = plt.figure(figsize=(9, 6.5))
    ax = fig.add_subplot(projection="3d")
    if p.shape[0] == 0:
        ax.text2D(0.3, 0.5, "no vehicle samples", transform=ax.transAxes)
        p = np.zeros((1, 3))
    top = max(float(np.max(p[:, 2])), 1.0)
    margin = max(0.8 * top, 5.0)  # about a half footprint
    lower, upper = p[:, :2].min(axis=0) - margin, p[:, :2].max(axis=0) + margin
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
    ax.set_zlim(0.0, 1.2 * top)
    extent = np.array([upper[0] - lower[0], upper[1] - lower[1], 1.2 * top])
    ax.set_box_aspect(extent / extent.max())
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left")
    ax.set_title(title or "3-D path")
    return _save_png(fig, path)
