"""The image pipeline's pure cores, below the Drake systems.

- ``contours``: the evolving ground contours (coastline, deformable
  targets) as pure functions of time.

Modules here import ``model`` and libraries (numpy, OpenCV, ``pydrake``
value types), never ``systems`` or ``diagrams``.
"""

__all__ = ["contours"]
