"""Rendered frames of the two scenes, as the benchmarks and the tests see
them: ``GroundRenderer`` images with sensor noise (3 levels) and blur
(0.7 px).
"""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from vision.contours import contour_at, deformable_target_preset
from vision.rendering import GRASS_RGB, TARGET_RGB, DownwardCameraConfig, GroundRenderer

__all__ = ["TARGET_ALTITUDE", "TARGET_YAW_RATE", "noisy_renderer", "target_frames"]

# The camera's height above the deformable target [m] and its yaw rate
# [rad/s] in :func:`target_frames`.
TARGET_ALTITUDE = 14.0
TARGET_YAW_RATE = 0.2


def noisy_renderer(**camera) -> GroundRenderer:
    """A renderer with the frames' sensor noise and blur.

    Args:
        **camera: other :class:`DownwardCameraConfig` fields.

    Returns:
        The renderer.
    """
    return GroundRenderer(DownwardCameraConfig(noise_std=3.0, blur_sigma=0.7, **camera))


def target_frames(count: int, jump_every: int = 0) -> list[tuple[np.ndarray, float]]:
    """Frames of the wobbling amoeba at 30 Hz under a level camera yawing at
    ``TARGET_YAW_RATE``, ``TARGET_ALTITUDE`` above it.

    Args:
        count: how many frames.
        jump_every: with a positive value the camera jumps sideways by 4 m
            (and back) that many frames apart; 0 for no jumps.

    Returns:
        ``[(image, t)]``: each RGB image and its time [s].
    """
    config = deformable_target_preset("wobbling_amoeba")
    renderer = noisy_renderer(region_rgb=TARGET_RGB, background_rgb=GRASS_RGB)
    frames = []
    for k in range(count):
        t = k / 30.0
        shift = 4.0 * (k // jump_every % 2) if jump_every else 0.0
        X_WB = RigidTransform(
            RollPitchYaw(0.0, 0.0, TARGET_YAW_RATE * t),
            [0.5 + shift, 0.2, TARGET_ALTITUDE],
        )
        frames.append((renderer.render(X_WB, contour_at(config, t)[0], t), t))
    return frames
