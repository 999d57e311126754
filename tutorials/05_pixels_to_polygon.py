# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 5. From pixels to the polygon: edges between pixels
#
# Tutorial 1 starts from a polygon. This one starts from the camera's image
# and follows the extractor (`vision/tracking.py`) to the polygon, to show
# one choice that decides how well the closed loop behaves: where, between
# pixels, the region's edge is put.
#
# The extractor segments the image at half resolution (blue minus red
# above a threshold), takes the largest region's contour
# (`cv2.findContours`), turns it into an outline in continuous pixel
# coordinates, maps it to the level camera, clips it to the level window
# and resamples it to $N$ vertices, whose state $\tilde x$ the NMPC
# steers. The contour is a chain of *pixel centres*: a pixel is in or out.
# Two outlines are made of it (`vision/outline.py`):
#
# - the **pixel outline** (`segmentation.subpixel: false`): the contour's
#   `cv2.approxPolyDP` vertices, moved out by half a pixel;
# - the **sub-pixel outline** (the default): for each boundary pixel, the
#   point where the score crosses the threshold between it and its
#   neighbour outside, by linear interpolation of the two pixels' scores.
#   The camera blends the two colours by how much of each pixel the region
#   covers (anti-aliasing), so the score says where, inside the pixel, the
#   edge lies.
#
# This tutorial renders a coastline, compares both outlines with the
# contour's exact projection, then moves the camera by steps of a tenth
# of a pixel and watches $\tilde x$.

# %%
import dataclasses

import matplotlib.pyplot as plt
import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from diagrams.scenarios import CoastlineTrackingScenario
from model.frames import R_BC
from vision.contours import contour_at
from vision.outline import contour_outline, largest_contour, subpixel_outline
from vision.projection import project_ground_polygon
from vision.rendering import GroundRenderer
from vision.segmentation import segment_region
from vision.tracking import ContourFeatureTracker

scenario = CoastlineTrackingScenario()
camera = scenario.camera
segmentation = scenario.extractor.segmentation
renderer = GroundRenderer(camera)
p_WP, _ = contour_at(scenario.coastline, 0.0)  # the shore, in the world


def camera_pose(x):
    """The drone 15 m up at ``x`` along the world's x, yawed 0.3 rad."""
    return RigidTransform(RollPitchYaw(0.0, 0.0, 0.3), [x, 0.0, 15.0])


X_WB = camera_pose(0.0)
image = renderer.render(X_WB, p_WP, 0.0)
mask = segment_region(image, segmentation)
print("image", image.shape, "mask", mask.shape, "sea fraction", np.mean(mask > 0))

# %% [markdown]
# ## 1. Two outlines against the true edge
#
# The exact edge is the shore projected into the image
# (`project_ground_polygon`, the camera's own projection). Each outline's
# points are measured by their distance to it, away from the image border.

# %%
contour = largest_contour(mask)
pixel_points, _ = contour_outline(
    contour, mask.shape, segmentation.downsample, segmentation.outline_tolerance
)
subpixel_points, _ = subpixel_outline(contour, image, segmentation, mask.shape)
X_WC = RigidTransform(
    X_WB.rotation().multiply(RotationMatrix(R_BC)), X_WB.translation()
)
true_edge = project_ground_polygon(camera.intrinsics, X_WC, p_WP, 0.05)


def distances(points, polygon):
    """Each point's distance to the closed polygon's edges [px]."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    ab = b - a
    t = np.einsum("pkd,kd->pk", points[:, None] - a[None], ab)
    t = np.clip(t / np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-300), 0.0, 1.0)
    return np.min(np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=2), 1)


def inside_image(points):
    h, w = image.shape[:2]
    x, y = points[:, 0], points[:, 1]
    return points[(x > 1) & (x < w - 1) & (y > 1) & (y < h - 1)]


errors = {
    "pixel outline": distances(inside_image(pixel_points), true_edge),
    "sub-pixel outline": distances(inside_image(subpixel_points), true_edge),
}
for name, e in errors.items():
    print(f"{name:18s} {e.size:4d} points, mean {e.mean():.3f} px, max {e.max():.3f}")

fig, ax = plt.subplots(figsize=(7, 4))
ax.imshow(image[..., :3])
ax.plot(*np.vstack([true_edge, true_edge[:1]]).T, "w-", lw=1, label="true edge")
ax.plot(*pixel_points.T, "r.-", ms=4, lw=0.8, label="pixel outline")
ax.plot(*subpixel_points.T, "c.", ms=3, label="sub-pixel outline")
centre = inside_image(subpixel_points)[len(inside_image(subpixel_points)) // 2]
ax.set_xlim(centre[0] - 12, centre[0] + 12)
ax.set_ylim(centre[1] + 8, centre[1] - 8)
ax.legend(fontsize=8, loc="lower right")
ax.set_title("24 px of the shore, close up")
plt.show()

# %%
assert errors["sub-pixel outline"].mean() < 0.25
assert errors["sub-pixel outline"].mean() < 0.4 * errors["pixel outline"].mean()

# %% [markdown]
# The pixel outline is off by most of a pixel: its points are pixel
# centres, and `approxPolyDP` keeps some and drops others. The sub-pixel
# points sit a fifth of a pixel from the edge on average (the threshold is not
# quite the midpoint of the two colours, which puts them a little inside).
# Nothing in the extractor knows the true edge: the difference is all in
# where the outline is put between the pixels the segmentation gives.

# %% [markdown]
# ## 2. Moving the camera by a tenth of a pixel
#
# At 15 m one pixel is 6 cm on the ground. Move the drone 3 mm at a time
# (0.05 px) across 30 cm and extract the whole state each time, with the
# coastline scenario's extractor (level window and all), once per outline.

# %%
shifts = np.arange(0.0, 0.3, 0.003)


def states(subpixel):
    """x~ at each shift, with the pixel or the sub-pixel outline."""
    config = dataclasses.replace(
        scenario.extractor,
        segmentation=dataclasses.replace(segmentation, subpixel=subpixel),
    )
    tracker = ContourFeatureTracker(config)
    out = []
    for x in shifts:
        frame = renderer.render(camera_pose(x), p_WP, 0.0)
        out.append(tracker.process(frame, roll=0.0, pitch=0.0, altitude=15.0).state)
    return np.array(out)


fx = camera.intrinsics.fx
runs = {"pixel outline": states(False), "sub-pixel outline": states(True)}
fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
roughness = {}
for name, x_tilde in runs.items():
    u = x_tilde[:, 0] * fx  # the vertex mean along u [px]
    angle = np.degrees(np.arctan(x_tilde[:, 3]))
    # What is left after a straight line: the jumps.
    u_left = u - np.polyval(np.polyfit(shifts, u, 1), shifts)
    roughness[name] = (np.std(u_left), np.max(np.abs(np.diff(angle))))
    axes[0].plot(100 * shifts, u - u[0], ".-", ms=3, label=name)
    axes[1].plot(100 * shifts, angle - angle[0], ".-", ms=3, label=name)
axes[0].set_ylabel("vertex mean along u, from the start [px]")
axes[1].set_ylabel("angle, from the start [deg]")
for ax in axes:
    ax.set_xlabel("camera moved [cm]")
    ax.legend(fontsize=8)
plt.tight_layout()
plt.show()
for name, (u_std, angle_step) in roughness.items():
    print(
        f"{name:18s} u off a line: {u_std:.3f} px; "
        f"largest angle step {angle_step:.3f} deg"
    )

# %%
assert roughness["sub-pixel outline"][0] < 0.5 * roughness["pixel outline"][0]
assert roughness["sub-pixel outline"][1] < roughness["pixel outline"][1]

# %% [markdown]
# The sub-pixel state moves with the camera; the pixel state moves in
# steps, and its angle jumps where `approxPolyDP` changes its choice of
# vertices. The controller takes every step for a motion of the scene and
# answers it. In the closed loop the jumps made a flight's errors depend on
# the rounding of the arithmetic: one weight changed by a part in 1e13
# moved its mean errors by up to 3.6 %; with the sub-pixel edges, by about
# 1 % (`bench/loop_bench.py --rounding-spread`; docs/design.md,
# "Sub-pixel edges").
#
# Things to try: a textured ground (`camera.texture = True`: the texture
# changes the colours near the edge), image noise (`camera.noise_std`), or
# `outline_spacing` (one edge point every so many mask rows).
