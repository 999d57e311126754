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
# # 2. Composing a diagram
#
# Every piece of the paper's loop is a Drake system with named ports
# (`systems/`, one system per file; `docs/api.md` lists them all with their
# ports). This tutorial wires them by hand, one at a time, and simulates
# after each step:
#
# 1. the quadrotor plant and its autopilot (the paper's *Multirotor
#    Low-Level Control*: cascaded P/PID velocity loops) under a constant
#    velocity command;
# 2. a contour on the ground and the downward camera that renders it;
# 3. the feature extractor, which turns the image into the polygon state
#    $\tilde x$;
# 4. the visual-servoing NMPC, which closes the loop. For this last step a
#    kinematic free-flying camera replaces the quadrotor, as in the paper's
#    first study (deformable targets, roll and pitch held at zero);
# 5. the same loop from the project's factory,
#    `diagrams.deformable.MakeDeformableTargetDiagram`.
#
# Ports are reached through their accessors (`get_state_output_port()`,
# ...), never by index, so a diagram reads as the data flow it is.

# %%
import math
import os

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import SVG, display
from pydrake.geometry import StartMeshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from control.config import STATS_FIELDS, MpcConfig
from diagrams.api_guide import diagram_svg
from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.scenarios import DeformableTargetScenario
from diagrams.simulation import RunScenario
from model.camera import CameraIntrinsics
from model.status import FeatureStatus
from systems.camera import DownwardCamera
from systems.cascaded_pid import CascadedPidController
from systems.contour_source import EvolvingContourSource
from systems.feature_extractor import ContourFeatureExtractor
from systems.free_camera import FreeFlyingCamera
from systems.quadrotor_plant import QuadrotorPlant, QuadrotorState
from systems.vs_nmpc import VisualServoMpcSystem
from vision.contours import DeformableTargetConfig, deformable_target_preset
from vision.rendering import SEA_RGB, DownwardCameraConfig
from vision.tracking import ExtractorConfig

# A browser is never required: Meshcat starts only outside CI.
meshcat = None if os.environ.get("CI") else StartMeshcat()

# %% [markdown]
# ## 1. The plant and its autopilot
#
# `QuadrotorPlant` has Drake's `QuadrotorPlant` layout (state
# `[x, y, z, roll, pitch, yaw, xdot, ..., yawdot]`, four propeller forces
# in), with the paper's 3DR Iris by default. `CascadedPidController` takes a
# velocity command `[vx, vy, vz]` in the *heading* frame H (yaw only) and a
# yaw rate, reads the plant's state and outputs the propeller forces. A
# `ConstantVectorSource` gives the command: 1 m/s forward, a gentle climb,
# a slow turn.

# %%
builder = DiagramBuilder()
plant = builder.AddNamedSystem("quadrotor", QuadrotorPlant())
pid = builder.AddNamedSystem("cascaded_pid", CascadedPidController())
velocity_command = np.array([1.0, 0.0, 0.2, 0.3])  # [m/s, m/s, m/s, rad/s]
command = builder.AddNamedSystem(
    "velocity_command", ConstantVectorSource(velocity_command)
)
builder.Connect(command.get_output_port(), pid.get_velocity_command_input_port())
builder.Connect(plant.get_state_output_port(), pid.get_state_input_port())
builder.Connect(
    pid.get_propeller_force_output_port(), plant.get_propeller_force_input_port()
)
state_log = LogVectorOutput(plant.get_state_output_port(), builder, 0.02)
flight = builder.Build()
flight.set_name("plant_pid_and_command")
display(SVG(diagram_svg(flight)))

# %% [markdown]
# A `Simulator` advances the diagram from a context in which the drone
# hovers 10 m up (the plant's state; the autopilot's integrators start at
# zero). The wind input `disturbance_force_W` is optional and left
# unconnected: no wind.

# %%
context = flight.CreateDefaultContext()
hover = QuadrotorState(np.zeros(12))
hover.z = 10.0
plant.GetMyMutableContextFromRoot(context).SetContinuousState(hover[:])
simulator = Simulator(flight, context)
simulator.AdvanceTo(8.0)
log = state_log.FindLog(context)
t, states = log.sample_times(), log.data().T

yaw = states[:, 5]
# The world velocity seen in the heading frame: rotate it by -yaw.
v_H = np.column_stack(
    [
        np.cos(yaw) * states[:, 6] + np.sin(yaw) * states[:, 7],
        -np.sin(yaw) * states[:, 6] + np.cos(yaw) * states[:, 7],
        states[:, 8],
    ]
)
fig, axes = plt.subplots(1, 3, figsize=(13, 3.5))
for k, label in enumerate(["vx_H", "vy_H", "vz"]):
    axes[0].plot(t, v_H[:, k], label=label)
    axes[0].axhline(velocity_command[k], color=f"C{k}", ls=":", lw=0.8)
axes[0].set(xlabel="t [s]", ylabel="[m/s]", title="velocity in H (dotted: command)")
axes[0].legend()
axes[1].plot(t, np.degrees(states[:, 3]), label="roll")
axes[1].plot(t, np.degrees(states[:, 4]), label="pitch")
axes[1].plot(t, np.degrees(states[:, 11]), label="yaw rate [deg/s]")
axes[1].set(xlabel="t [s]", ylabel="[deg]", title="attitude")
axes[1].legend()
axes[2].plot(states[:, 0], states[:, 1])
axes[2].set(xlabel="x [m]", ylabel="y [m]", title="path in W", aspect="equal")
plt.tight_layout()
plt.show()

# %% [markdown]
# The autopilot tracks the command: after its shaping and the velocity
# loop's settling, the velocity in H is the command, the yaw rate too. The
# drone pitches nose down (positive pitch in Drake's roll-pitch-yaw) just
# enough to fly forward against its drag, and rolls left (negative roll)
# into its left turn, as a positive yaw rate is.

# %%
settled = t > 5.0
np.testing.assert_allclose(v_H[settled].mean(axis=0), velocity_command[:3], atol=0.05)
np.testing.assert_allclose(states[settled, 11].mean(), velocity_command[3], atol=0.02)
assert states[-1, 2] > hover.z + 1.0  # it climbed
assert np.all(np.abs(states[:, 3:5]) < math.radians(30))  # within max_tilt
assert states[settled, 4].min() > 0 and states[settled, 3].max() < 0

# %% [markdown]
# ## 2. A contour and the camera
#
# `EvolvingContourSource` outputs the target's outline on the ground,
# `contour_W` ($M$ points in W, a function of time). `DownwardCamera`
# renders it, from the body pose `X_WB`, into an `ImageRgba8U` on its
# `color_image` port, at its frame rate. The camera's pose comes from a
# `FreeFlyingCamera`, a kinematic body that integrates a twist commanded in
# the camera frame C (x right, y down, z along the optical axis); with
# `hold_roll_pitch=True` it moves as the paper's free camera, level.
#
# First a still target (no deformation) and a camera sliding right at
# 0.5 m/s, 9 m above the ground.

# %%
intrinsics = CameraIntrinsics()
camera_config = DownwardCameraConfig(intrinsics=intrinsics, texture=False)
still_target = DeformableTargetConfig(radius=3.0, deformation_rate=0.0)
slide = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])  # camera twist in C
start_pose = [0.0, 0.0, 9.0, 0.0, 0.0, 0.0]  # body [x, y, z, roll, pitch, yaw]


def add_camera_and_target(builder, target_config):
    """Adds the target, the free camera and the downward camera, wired."""
    source = builder.AddNamedSystem("target", EvolvingContourSource(target_config))
    body = builder.AddNamedSystem("free_camera", FreeFlyingCamera(hold_roll_pitch=True))
    camera = builder.AddNamedSystem(
        "camera", DownwardCamera(source.num_points, camera_config)
    )
    builder.Connect(source.get_contour_output_port(), camera.get_contour_input_port())
    builder.Connect(body.get_pose_output_port(), camera.get_pose_input_port())
    return source, body, camera


builder = DiagramBuilder()
source, body, camera = add_camera_and_target(builder, still_target)
twist = builder.AddNamedSystem("camera_twist", ConstantVectorSource(slide))
builder.Connect(twist.get_output_port(), body.get_camera_twist_input_port())
seeing = builder.Build()
display(SVG(diagram_svg(seeing)))


def snapshots(diagram, body, camera, times):
    """The camera's images at ``times`` [s], from ``start_pose``."""
    context = diagram.CreateDefaultContext()
    body.GetMyMutableContextFromRoot(context).SetContinuousState(start_pose)
    simulator = Simulator(diagram, context)
    images = []
    for time in times:
        simulator.AdvanceTo(time)
        image = camera.get_color_image_output_port().Eval(
            camera.GetMyContextFromRoot(context)
        )
        images.append(np.array(image.data[:, :, :3]))
    return images


times = [0.0, 1.0, 2.0]
images = snapshots(seeing, body, camera, times)


def region_centroid_u(image):
    """The mean column of the target's pixels [px]."""
    rows, columns = np.nonzero(np.all(image == SEA_RGB, axis=2))
    return columns.mean() + 0.5


fig, axes = plt.subplots(1, 3, figsize=(13, 3))
for ax, time, image in zip(axes, times, images, strict=True):
    ax.imshow(image)
    ax.axvline(region_centroid_u(image), color="w", ls="--")
    ax.set_title(f"t = {time:.0f} s: u_mean = {region_centroid_u(image):.1f} px")
    ax.axis("off")
plt.show()

# %% [markdown]
# The camera moves right (+x of C), so the target moves left in the image,
# by $f_x\, v_x t / Z$ pixels: $252 \times 0.5 \times 2 / 9 \approx 28$ px in
# two seconds, as the point interaction matrix of tutorial 1 says.

# %%
shift = region_centroid_u(images[0]) - region_centroid_u(images[-1])
expected = intrinsics.fx * slide[0] * times[-1] / start_pose[2]
print(f"target moved {shift:.1f} px left; the model says {expected:.1f} px")
assert abs(shift - expected) < 0.05 * expected
assert np.all(images[0] == images[0][0, 0], axis=2).mean() < 0.95  # target seen

# %% [markdown]
# ## 3. The feature extractor
#
# `ContourFeatureExtractor` samples the image at the camera's rate,
# segments the region, resamples its outline into $N$ vertices with a
# consistent order and reference vertices, and outputs, among others,
# `vertices` ($2N$), `state` ($\tilde x$), `depth` and `status` (a
# `FeatureStatus`). It needs the pose (for the level-frame mapping and the
# depth) and, optionally, the twist the camera made (for its estimate of
# the target's own motion). Loggers record its vector outputs.

# %%
extractor_config = ExtractorConfig(num_vertices=8)
builder = DiagramBuilder()
source, body, camera = add_camera_and_target(builder, still_target)
twist = builder.AddNamedSystem("camera_twist", ConstantVectorSource(slide))
builder.Connect(twist.get_output_port(), body.get_camera_twist_input_port())
extractor = builder.AddNamedSystem(
    "feature_extractor",
    ContourFeatureExtractor(
        extractor_config, intrinsics, frame_rate=camera_config.frame_rate
    ),
)
builder.Connect(
    camera.get_color_image_output_port(), extractor.get_color_image_input_port()
)
builder.Connect(body.get_pose_output_port(), extractor.get_pose_input_port())
builder.Connect(twist.get_output_port(), extractor.get_camera_twist_input_port())
period = 1.0 / camera_config.frame_rate
feature_log = LogVectorOutput(extractor.get_state_output_port(), builder, period)
status_log = LogVectorOutput(extractor.get_status_output_port(), builder, period)
vertices_log = LogVectorOutput(extractor.get_vertices_output_port(), builder, period)
sensing = builder.Build()
display(SVG(diagram_svg(sensing)))

context = sensing.CreateDefaultContext()
body.GetMyMutableContextFromRoot(context).SetContinuousState(start_pose)
Simulator(sensing, context).AdvanceTo(2.0)
feature_times = feature_log.FindLog(context).sample_times()
features = feature_log.FindLog(context).data().T
status = status_log.FindLog(context).data()[0]
last_vertices = vertices_log.FindLog(context).data()[:, -1].reshape(-1, 2)
last_image = camera.get_color_image_output_port().Eval(
    camera.GetMyContextFromRoot(context)
)

# Before its first frame the extractor reports LOST (and zeros): keep the
# frames with features.
seen = np.isin(status, [FeatureStatus.VALID, FeatureStatus.PARTIAL])
fig, axes = plt.subplots(1, 2, figsize=(12, 3.5))
for k, label in enumerate(["xbar", "ybar", "log(area)", "tan(a)"]):
    axes[0].plot(feature_times[seen], features[seen, k], label=label)
axes[0].set(xlabel="t [s]", title="the extractor's state x~")
axes[0].legend()
pixels = intrinsics.normalized_to_pixel(np.vstack([last_vertices, last_vertices[:1]]))
axes[1].imshow(last_image.data[:, :, :3])
axes[1].plot(pixels[:, 0], pixels[:, 1], "y.-")
axes[1].plot(pixels[:2, 0], pixels[:2, 1], "mo", label="reference vertices")
axes[1].set_title("the extracted polygon at t = 2 s")
axes[1].legend(loc="lower right", fontsize=8)
axes[1].axis("off")
plt.tight_layout()
plt.show()

# %% [markdown]
# The whole target is in view, so each frame is `VALID`, and its vertices
# are material points: the vertex mean moves as a point does,
# $\dot{\bar x} = -v_x / Z$, while the area and the angle stay, within the
# few per cent that the outline's pixels make them flicker.

# %%
valid = feature_times > 0.1
assert np.all(status[valid] == FeatureStatus.VALID)
slope = np.polyfit(feature_times[valid], features[valid, 0], 1)[0]
print(f"d xbar/dt = {slope:.4f} /s; -vx/Z = {-slide[0] / start_pose[2]:.4f} /s")
np.testing.assert_allclose(slope, -slide[0] / start_pose[2], rtol=0.05)
assert np.ptp(features[valid, 2]) < 0.05 and np.ptp(features[valid, 3]) < 0.05

# %% [markdown]
# ## 4. Closing the loop with the NMPC
#
# `VisualServoMpcSystem` solves the paper's OCP once a control period
# (`MpcConfig.dt`) from the extractor's outputs and the desired state
# `x_desired`, and holds the first twist of the plan on `camera_twist`.
# That twist drives the free camera and tells the extractor what the camera
# did. The target now deforms and breathes (the `pulsing_blob` preset),
# and the camera starts off to the side and yawed.
#
# The weights are those of the project's deformable-target scenario; the
# solver is the real-time Gauss-Newton iteration (`"rti"`). The barrier's
# field of view is the image's, from the camera's intrinsics.

# %%
mpc_config = MpcConfig(
    Q=[650.0, 650.0, 100.0, 180.0],
    P=[650.0, 650.0, 100.0, 180.0],
    R=[5.0, 10.0, 30.0, 5.0],
    solver="rti",
)
x_desired = np.array([0.0, 0.0, math.log(0.6), 0.0])
start_pose = [2.0, -1.5, 9.0, 0.0, 0.0, 0.4]

builder = DiagramBuilder()
source, body, camera = add_camera_and_target(
    builder, deformable_target_preset("pulsing_blob")
)
extractor = builder.AddNamedSystem(
    "feature_extractor",
    ContourFeatureExtractor(
        extractor_config, intrinsics, frame_rate=camera_config.frame_rate
    ),
)
nmpc = builder.AddNamedSystem(
    "vs_nmpc",
    VisualServoMpcSystem(
        mpc_config,
        extractor_config.num_vertices,
        field_of_view=intrinsics.field_of_view(),
    ),
)
desired = builder.AddNamedSystem("x_desired", ConstantVectorSource(x_desired))
builder.Connect(
    camera.get_color_image_output_port(), extractor.get_color_image_input_port()
)
builder.Connect(body.get_pose_output_port(), extractor.get_pose_input_port())
for output, input_ in (
    (extractor.get_vertices_output_port(), nmpc.get_vertices_input_port()),
    (extractor.get_state_output_port(), nmpc.get_state_input_port()),
    (extractor.get_depth_output_port(), nmpc.get_depth_input_port()),
    (extractor.get_status_output_port(), nmpc.get_status_input_port()),
    (extractor.get_target_motion_output_port(), nmpc.get_target_motion_input_port()),
    (desired.get_output_port(), nmpc.get_x_desired_input_port()),
    (nmpc.get_camera_twist_output_port(), body.get_camera_twist_input_port()),
    (nmpc.get_camera_twist_output_port(), extractor.get_camera_twist_input_port()),
):
    builder.Connect(output, input_)
feature_log = LogVectorOutput(extractor.get_state_output_port(), builder, mpc_config.dt)
status_log = LogVectorOutput(extractor.get_status_output_port(), builder, mpc_config.dt)
twist_log = LogVectorOutput(nmpc.get_camera_twist_output_port(), builder, mpc_config.dt)
stats_log = LogVectorOutput(nmpc.get_stats_output_port(), builder, mpc_config.dt)
closed_loop = builder.Build()
closed_loop.set_name("hand_built_deformable_loop")
display(SVG(diagram_svg(closed_loop)))

context = closed_loop.CreateDefaultContext()
body.GetMyMutableContextFromRoot(context).SetContinuousState(start_pose)
Simulator(closed_loop, context).AdvanceTo(8.0)
loop_times = feature_log.FindLog(context).sample_times()
errors = feature_log.FindLog(context).data().T - x_desired
twists = twist_log.FindLog(context).data().T
stats = stats_log.FindLog(context).data().T
seen = status_log.FindLog(context).data()[0] == FeatureStatus.VALID

fig, axes = plt.subplots(1, 2, figsize=(12, 3.5))
for k, label in enumerate(["xbar", "ybar", "log(area)", "tan(a)"]):
    axes[0].plot(loop_times[seen], errors[seen, k], label=label)
axes[0].axhline(0, color="k", lw=0.5)
axes[0].set(xlabel="t [s]", title="x~ - x~_des")
axes[0].legend()
for k, label in zip((0, 1, 2, 5), ("vx", "vy", "vz", "wz"), strict=True):
    axes[1].plot(loop_times, twists[:, k], label=label)
axes[1].set(xlabel="t [s]", title="the NMPC's twist [m/s, rad/s]")
axes[1].legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# The centroid converges to the image centre and the orientation error
# stays small; the area follows the breathing target as closely as the
# weights allow. The `stats` output (its layout is
# `control.config.STATS_FIELDS`) says the NMPC solved at every step.

# %%
assert np.all(seen[loop_times > 0.1])
early = (loop_times > 0.1) & (loop_times < 0.5)
late = loop_times > 6.0
for k, name in ((0, "xbar"), (1, "ybar")):
    before, after = np.abs(errors[early, k]).mean(), np.abs(errors[late, k]).mean()
    print(f"|{name} error|: {before:.3f} early, {after:.4f} late")
    assert after < 0.2 * before, name
assert np.abs(errors[loop_times > 0.1, 3]).max() < 0.05
success = stats[loop_times > 0.1, STATS_FIELDS.index("success")]
assert success.mean() == 1.0

# %% [markdown]
# ## 5. The same loop from the factory
#
# `MakeDeformableTargetDiagram` builds this loop from a typed scenario
# (`DeformableTargetScenario`: the target, the camera, the extractor, the
# NMPC's configuration, the simulator), adds the loggers the figures need
# and, given a Meshcat, the drone, the ground, the contour and the camera's
# footprint. Its systems carry the names used above. Outside CI, the cell
# below also runs it and publishes a Meshcat replay (open the URL printed
# by `StartMeshcat`).

# %%
scenario = DeformableTargetScenario(duration=8.0)
built = MakeDeformableTargetDiagram(scenario, meshcat, record_video=False)
factory_names = {system.get_name() for system in built.diagram.GetSystems()}
hand_built_names = {system.get_name() for system in closed_loop.GetSystems()}
print("systems of the factory's diagram:", sorted(factory_names))
if meshcat is not None:
    RunScenario(built, scenario)
    built.visualizer.PublishRecording()

# %%
# Our systems (the loggers keep Drake's default names) are the factory's.
ours = {name for name in hand_built_names if not name.startswith("drake/")}
assert ours == {
    "target",
    "free_camera",
    "camera",
    "feature_extractor",
    "vs_nmpc",
    "x_desired",
}
assert ours <= factory_names, ours - factory_names
np.testing.assert_allclose(built.x_desired, x_desired)
