"""The image pipeline's pure cores, below the Drake systems.

- ``contours``: the evolving ground contours (coastline, deformable
  targets) as pure functions of time;
- ``rendering``: the downward camera's image of the ground.

Modules here import ``model`` and libraries (numpy, OpenCV, ``pydrake``
value types), never ``systems`` or ``diagrams``.
"""

__all__ = ["contours", "rendering"]
