"""Static ground geometry for the visualisation: land, sea, a plain field.

Registered with ``SceneGraph`` (illustration role) so ``MeshcatVisualizer``
draws it. The sea is a mesh written as an OBJ file: strips from the
waterline at ``t = 0`` to the far sea side, which is a valid triangulation
because the waterline is a graph over the shoreline's abscissa. The
animated waterline itself is drawn by :class:`systems.meshcat_overlay.
SceneOverlay`.
"""

from __future__ import annotations

import pathlib
import tempfile

import numpy as np
from pydrake.geometry import (
    Box,
    GeometryInstance,
    MakePhongIllustrationProperties,
    Mesh,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix

from vision.contours import CoastlineConfig, shoreline_extent, waterline_at

__all__ = ["AddCoastlineGround", "AddPlainGround", "write_sea_obj"]

_SAND_RGBA = [0.86, 0.78, 0.58, 1.0]
_SEA_RGBA = [0.12, 0.38, 0.62, 1.0]
_FIELD_RGBA = [0.42, 0.5, 0.38, 1.0]


def write_sea_obj(config: CoastlineConfig, path: pathlib.Path, z: float = 0.0):
    """Writes the sea at ``t = 0`` as a triangulated OBJ; returns ``path``.

    A strip from the waterline out to sea along the normal of the shore's
    chord, as wide as half ``sea_extent``.
    """
    waterline = waterline_at(config, 0.0).points
    if not config.sea_on_left:
        waterline = waterline[::-1]  # the sea on the left of the strip
    chord = waterline[-1] - waterline[0]
    normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
    far = waterline + (config.sea_extent * 0.5) * normal
    vertices = np.vstack([waterline, far])
    n = waterline.shape[0]
    lines = [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y in vertices]
    for i in range(n - 1):
        # Counter-clockwise seen from above: normals point up.
        a, b, c, d = i + 1, i + 2, n + i + 2, n + i + 1
        lines.append(f"f {a} {b} {c}")
        lines.append(f"f {a} {c} {d}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _anchor(scene_graph, source_id, X_WG, shape, name, rgba):
    instance = GeometryInstance(X_WG, shape, name)
    instance.set_illustration_properties(MakePhongIllustrationProperties(rgba))
    scene_graph.RegisterAnchoredGeometry(source_id, instance)


def AddCoastlineGround(
    scene_graph: SceneGraph,
    config: CoastlineConfig,
    directory: str | pathlib.Path | None = None,
):
    """Registers sand (a slab under everything) and the sea mesh.

    Args:
        directory: where the sea's OBJ is written; a new temporary folder
            if None (kept for the life of the process).

    Returns:
        The source id of the ground geometry.
    """
    directory = pathlib.Path(directory or tempfile.mkdtemp(prefix="vs_nmpc_ground_"))
    directory.mkdir(parents=True, exist_ok=True)
    source_id = scene_graph.RegisterSource("ground")
    center, direction, length = shoreline_extent(config)
    size = length + config.sea_extent
    _anchor(
        scene_graph,
        source_id,
        RigidTransform(
            RotationMatrix.MakeZRotation(direction),
            [center[0], center[1], -0.35],
        ),
        Box(size, size, 0.1),
        "land",
        _SAND_RGBA,
    )
    sea = write_sea_obj(config, directory / "sea.obj", z=0.0)
    _anchor(scene_graph, source_id, RigidTransform(), Mesh(str(sea)), "sea", _SEA_RGBA)
    return source_id


def AddPlainGround(scene_graph: SceneGraph, size: float = 200.0):
    """Registers a plain field under a deformable target."""
    source_id = scene_graph.RegisterSource("ground")
    _anchor(
        scene_graph,
        source_id,
        RigidTransform([0, 0, -0.35]),
        Box(size, size, 0.1),
        "field",
        _FIELD_RGBA,
    )
    return source_id
