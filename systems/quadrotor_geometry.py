"""The quadrotor drawn from primitives and registered with ``SceneGraph``.

Drake's own ``QuadrotorGeometry`` loads a mesh that is downloaded at run
time; this one needs no files: a body box, two arms of the "+" frame, four
rotor discs, a nose marker (forward is ``+x_B``) and the downward camera.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Cylinder,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

__all__ = ["QuadrotorGeometry"]

_BODY_RGBA = [0.15, 0.15, 0.18, 1.0]
_ARM_RGBA = [0.35, 0.35, 0.4, 1.0]
_ROTOR_RGBA = [0.9, 0.9, 0.95, 0.6]
_NOSE_RGBA = [0.9, 0.1, 0.1, 1.0]
_CAMERA_RGBA = [0.1, 0.3, 0.9, 1.0]


class QuadrotorGeometry(LeafSystem):
    """Poses the primitive drone in ``SceneGraph`` from the body pose.

    .. pydrake_system::

        name: QuadrotorGeometry
        input_ports:
        - X_WB
        output_ports:
        - geometry_pose

    ``X_WB`` is an abstract ``RigidTransform`` (the plant's or the free
    camera's ``X_WB`` output); ``geometry_pose`` is a ``FramePoseVector``
    for ``SceneGraph``'s source pose port. :meth:`AddToBuilder` adds and
    wires it.

    Args:
        scene_graph: where the geometry is registered.
        arm_length: centre to rotor [m].
        name: the geometry source and frame name.

    Raises:
        ValueError: if ``arm_length`` is not finite and positive.
    """

    def __init__(
        self, scene_graph: SceneGraph, arm_length: float = 0.25, name: str = "quadrotor"
    ):
        super().__init__()
        if not np.isfinite(arm_length) or arm_length <= 0:
            raise ValueError(f"arm_length must be positive, got {arm_length!r}")
        self.source_id = scene_graph.RegisterSource(name)
        self.frame_id = scene_graph.RegisterFrame(
            self.source_id, GeometryFrame(f"{name}_body")
        )
        self._RegisterParts(scene_graph, arm_length, name)
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self._geometry_pose = self.DeclareAbstractOutputPort(
            "geometry_pose",
            lambda: AbstractValue.Make(FramePoseVector()),
            self._CalcGeometryPose,
        )

    def get_pose_input_port(self):
        return self._X_WB

    def get_geometry_pose_output_port(self):
        return self._geometry_pose

    def _RegisterParts(self, scene_graph, L, name):
        parts = [
            ("body", Box(0.45 * L, 0.3 * L, 0.12 * L), [0, 0, 0], _BODY_RGBA),
            ("arm_x", Box(2 * L, 0.06 * L, 0.04 * L), [0, 0, 0], _ARM_RGBA),
            ("arm_y", Box(0.06 * L, 2 * L, 0.04 * L), [0, 0, 0], _ARM_RGBA),
            ("nose", Sphere(0.07 * L), [0.3 * L, 0, 0.04 * L], _NOSE_RGBA),
            (
                "camera",
                Box(0.12 * L, 0.12 * L, 0.08 * L),
                [0, 0, -0.09 * L],
                _CAMERA_RGBA,
            ),
        ]
        for i, (x, y) in enumerate([(L, 0), (0, L), (-L, 0), (0, -L)]):
            parts.append(
                (
                    f"rotor_{i}",
                    Cylinder(0.45 * L, 0.01 * L),
                    [x, y, 0.05 * L],
                    _ROTOR_RGBA,
                )
            )
        for part, shape, p_BG, rgba in parts:
            instance = GeometryInstance(
                RigidTransform(np.asarray(p_BG, dtype=float)), shape, f"{name}_{part}"
            )
            instance.set_illustration_properties(MakePhongIllustrationProperties(rgba))
            scene_graph.RegisterGeometry(self.source_id, self.frame_id, instance)

    def _CalcGeometryPose(self, context, output):
        output.get_mutable_value().set_value(self.frame_id, self._X_WB.Eval(context))

    @staticmethod
    def AddToBuilder(
        builder, X_WB_port, scene_graph, arm_length=0.25, name="quadrotor"
    ):
        """Adds the geometry and wires ``X_WB_port`` -> it -> SceneGraph.

        Args:
            builder: the ``DiagramBuilder`` that holds ``scene_graph``.
            X_WB_port: an output port of an abstract ``RigidTransform``.
            scene_graph: where the geometry is registered.
            arm_length: centre to rotor [m].
            name: the geometry source and frame name; the system is
                ``{name}_geometry``.

        Returns:
            The added :class:`QuadrotorGeometry`.
        """
        geometry = builder.AddNamedSystem(
            f"{name}_geometry", QuadrotorGeometry(scene_graph, arm_length, name)
        )
        builder.Connect(X_WB_port, geometry.get_pose_input_port())
        builder.Connect(
            geometry.get_geometry_pose_output_port(),
            scene_graph.get_source_pose_port(geometry.source_id),
        )
        return geometry
