"""The image pipeline's pure cores, below the Drake systems.

- ``contours``: the evolving ground contours (coastline, deformable
  targets) as pure functions of time;
- ``shoreline``: a shoreline file read, smoothed and resampled;
- ``deformable_targets``: the deformable targets and their presets;
- ``rendering``: the downward camera's image of the ground;
- ``segmentation``, ``outline``, ``resampling``: from an image to the
  paper's ``N`` ordered vertices;
- ``target_motion``: the target's own image motion (the paper's raw
  estimate);
- ``tracking``: the per-frame feature tracker that chains them.

Modules here import ``model`` and libraries (numpy, OpenCV, ``pydrake``
value types), never ``systems`` or ``diagrams``.
"""

__all__ = [
    "contours",
    "deformable_targets",
    "outline",
    "rendering",
    "resampling",
    "segmentation",
    "shoreline",
    "target_motion",
    "tracking",
]
