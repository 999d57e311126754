"""Benchmark: the feature extractor's per-frame time on 720 x 480 frames.

Renders ``--frames`` frames of each scene up front with ``GroundRenderer``
(a coastline seen from a drifting, slightly tilted drone, and a deformable
target under a yawing camera; noise 3 levels, blur 0.7 px), then times
``ContourFeatureTracker.process`` alone (``time.perf_counter_ns`` around
the call), cycling through the frames ``--repeats`` times so each call sees
a new, cache-cold image, as in a simulation. Each pass is one flight over
the frames: the tracker is reset, outside the clock, before the first, so
the pass does not start with the jump from the last frame back to the
first, which no flight makes. A flight's first frame (the whole image
segmented, the reference rule's anchor, the motion filter's start, and
the first call after another variant's pass) comes once in a closed-loop
flight of 900 frames but once in 120 here: the tracker rows are over the
frames after it, and it has a row of its own. Prints the median and p99 per
scene, for the default configuration and for variants side by side:

- the default on 4 frames only (cache-warm: the image was just rendered,
  as when the extractor follows the camera in a diagram);
- the default after a jump: before each frame, outside the clock, the
  tracker sees the frame half the sequence away, so the region of interest
  misses where the region has moved out of its box, and the whole image is
  segmented after it (what the default pays on a frame where the region
  left its box; the last column counts the misses);
- the default without its region of interest (``region_of_interest``
  off: the whole image segmented every frame);
- the coastline scenario's extractor (``diagrams.scenarios``, the level
  window inset [0.5, 0.3] and its window polygon), as the closed loop
  drives it;
- ``downsample`` 1, 2 (default) and 4 (segmentation resolution);
- the pixel outline (``subpixel`` off: the contour's ``approxPolyDP``
  vertices at 1 px, the previous default) and the same with every vertex
  (``outline_tolerance`` 0);
- the stages of the default pipeline: segmentation (``segment_region``)
  and outline (``subpixel_outline``); the default's row less these is the
  rest (normalize, level, resample, state, motion);
- a peer: the image moments a plain OpenCV pipeline gives (full-resolution
  ``inRange``-style threshold and ``cv2.moments``), what the paper's
  moment-based baseline computes.

A last table (``--flight-duration``, 30 s; 0 for none) replays a default
closed-loop coastline run: the scenario's own extractor (level window and
window polygon) on every flat-camera frame of that flight in order, each
just rendered as in the diagram, with its region of interest's tries and
misses: the extractor as the closed loop drives it. Each frame is
rendered from the logged pose and twist nearest after its time (the log
is at the control rate, 20 Hz, the frames at 30 Hz), so the frames are
the flight's to within a control step, not to the bit.

The variants take turns, a pass over the frames each, so that a slow
spell of a shared machine falls on all of them alike rather than on the
variant that happened to be running.

The CPU columns are the calling thread's CPU time around the same calls
(``time.thread_time_ns``): on a shared machine they leave out the time
the thread waited for a core, which the wall times include. The "best
pass p99" column is the p99 over the frames of each frame's fastest call
in the ``--repeats`` passes: every pass does the same work on a frame, so
its fastest is that frame's time with the least interference from the
machine's other load, and the p99 over frames is the spread of the work
itself (a quiet machine's p99, which the plain p99 approaches as the
machine quiets).

The last column counts, for the tracker rows, the timed calls that tried
a region of interest and those where it missed.

Goal: p99 under 0.5 ms a frame. Run: ``python bench/extractor_bench.py``.
"""

import argparse
import dataclasses
import math
import time

import cv2
import numpy as np
from _machine import machine_line
from pydrake.math import RigidTransform, RollPitchYaw

from diagrams.scenarios import COASTLINE_WINDOW_INSET
from vision.contours import CoastlineConfig, contour_at
from vision.outline import largest_contour, subpixel_outline
from vision.rendering import GroundRenderer
from vision.sample_frames import (
    TARGET_ALTITUDE,
    TARGET_YAW_RATE,
    noisy_renderer,
    target_frames,
)
from vision.segmentation import SegmentationConfig, segment_region
from vision.tracking import ContourFeatureTracker, ExtractorConfig

__all__ = ["main"]


def render_scene(scene: str, frames: int):
    """``[(image, roll, pitch, altitude, time, twist_V)]`` of one scene."""
    samples = []
    if scene == "coastline":
        config = CoastlineConfig(seed=1)
        renderer = noisy_renderer()
        for k in range(frames):
            t = k / 30.0
            roll, pitch = 0.05 * math.sin(t), 0.04 * math.cos(0.7 * t)
            X_WB = RigidTransform(RollPitchYaw(roll, pitch, 0.3), [t, 0.0, 15.0])
            image = renderer.render(X_WB, contour_at(config, t)[0], t)
            samples.append((image, roll, pitch, 15.0, t, np.zeros(6)))
    else:
        # The camera's z axis points down: its yaw rate is -TARGET_YAW_RATE.
        twist = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -TARGET_YAW_RATE])
        for image, t in target_frames(frames):
            samples.append((image, 0.0, 0.0, TARGET_ALTITUDE, t, twist))
    return samples


def time_interleaved(runs, passes: int):
    """Per-call wall times and thread CPU times [ms] of each ``call(sample,
    repeat)`` of ``runs`` (``(call, samples, repeats, prepare)``), in
    ``passes`` rounds: each round runs every call's share of its repeats
    (about ``repeats / passes`` passes over its samples) in turn, so that a
    slow spell of a shared machine, which lasts seconds, falls on each
    alike. ``prepare(k, repeat)``, if not None, runs before the call on
    sample ``k``, outside the clock. Returns ``[(times, cpu)]``, each
    ``(repeats, len(samples))``."""
    for call, samples, _, _ in runs:
        for sample in samples[:5]:
            call(sample, -1)
    results = [
        (np.empty((repeats, len(samples))), np.empty((repeats, len(samples))))
        for _, samples, repeats, _ in runs
    ]
    for round_ in range(passes):
        for (call, samples, repeats, prepare), (times, cpu) in zip(
            runs, results, strict=True
        ):
            # This round's repeats: every repeat falls in one round.
            first, end = round_ * repeats // passes, (round_ + 1) * repeats // passes
            for repeat in range(first, end):
                for k, sample in enumerate(samples):
                    if prepare is not None:
                        prepare(k, repeat)
                    start_cpu = time.thread_time_ns()
                    start = time.perf_counter_ns()
                    call(sample, repeat)
                    times[repeat, k] = time.perf_counter_ns() - start
                    cpu[repeat, k] = time.thread_time_ns() - start_cpu
    return [(times * 1e-6, cpu * 1e-6) for times, cpu in results]


class TrackerCall:
    """A tracker timed on a scene's frames: ``call(sample, repeat)`` is one
    ``process``; :meth:`flight` and :meth:`after_jump` are the two ways to
    ``prepare`` a call (see :func:`time_interleaved`), and count, outside
    the clock, the calls that tried a region of interest and those where it
    missed (the whole image segmented after it)."""

    def __init__(self, config: ExtractorConfig, samples=()):
        self.tracker = ContourFeatureTracker(config)
        self.samples = samples
        self.tried = self.missed = 0
        self._trying = None  # the next timed call will try a box

    def __call__(self, sample, repeat):
        image, roll, pitch, altitude, t, twist = sample
        self.tracker.process(
            image,
            roll=roll,
            pitch=pitch,
            altitude=altitude,
            time=t + 100.0 * (repeat + 1),
            camera_twist=twist,
        )

    def count(self):
        """Adds the last timed call to the counts (its box, if it tried)."""
        if self._trying:
            self.tried += 1
            self.missed += self.tracker.outliner.used_box is None
        self._trying = None

    def flight(self, k, repeat):
        """Each pass a flight of its own: reset before its first frame."""
        self.count()
        if k == 0:
            self.tracker.reset()
        self._trying = self.tracker.outliner.roi() is not None

    def after_jump(self, k, repeat):
        """The tracker has just seen the frame half the sequence away."""
        self.count()
        self(self.samples[(k + len(self.samples) // 2) % len(self.samples)], repeat)
        self._trying = self.tracker.outliner.roi() is not None


def moments_peer(sample, repeat):
    """Plain OpenCV image moments at full resolution (centroid, area)."""
    image = sample[0]
    score = cv2.subtract(cv2.extractChannel(image, 2), cv2.extractChannel(image, 0))
    _, mask = cv2.threshold(score, 40, 255, cv2.THRESH_BINARY)
    moments = cv2.moments(mask, binaryImage=True)
    return moments["m10"] / max(moments["m00"], 1.0), moments["m00"]


def along_flight(duration: float):
    """Each frame's time [ms] of the coastline scenario's own tracker on the
    flat camera's frames of a default closed-loop run of ``duration`` s (its
    logged poses and twists, the coastline at each frame's time), in the
    run's order, each frame just rendered as in the diagram; with the
    counts of its region of interest's tries and misses."""
    from diagrams.coastline import MakeCoastlineTrackingDiagram
    from diagrams.scenario_io import LoadScenario, overrides_to_yaml
    from diagrams.simulation import RunScenario

    scenario = LoadScenario(data=overrides_to_yaml([f"duration={duration!r}"]))
    result = RunScenario(
        MakeCoastlineTrackingDiagram(scenario, record_video=False),
        scenario,
        progress=False,
    )
    renderer = GroundRenderer(scenario.camera)
    tracker = ContourFeatureTracker(scenario.extractor, scenario.believed_intrinsics())
    intrinsics = scenario.camera.intrinsics
    image = np.zeros((intrinsics.height, intrinsics.width, 4), np.uint8)
    vehicle_times, twist_times = result.vehicle_times, result.times
    frame_rate = scenario.camera.frame_rate
    count = int(vehicle_times[-1] * frame_rate) + 1
    times, tried, missed = np.empty(count), 0, 0
    for k in range(count):
        t = k / frame_rate
        state = result.vehicle_state[
            min(np.searchsorted(vehicle_times, t), len(vehicle_times) - 1)
        ]
        twist = result.camera_twist[
            min(np.searchsorted(twist_times, t), len(twist_times) - 1)
        ]
        X_WB = RigidTransform(RollPitchYaw(state[3:6]), state[0:3])
        renderer.render(X_WB, contour_at(scenario.coastline, t)[0], t, out=image)
        trying = tracker.outliner.roi() is not None
        start = time.perf_counter_ns()
        tracker.process(
            image,
            roll=state[3],
            pitch=state[4],
            altitude=state[2],
            time=t,
            camera_twist=twist,
        )
        times[k] = 1e-6 * (time.perf_counter_ns() - start)
        tried += trying
        missed += trying and tracker.outliner.used_box is None
    print(
        f"\nThe coastline scenario's extractor along a default run's flight "
        f"({duration:g} s, {count} frames)\n"
    )
    print("| median ms | p99 ms | max ms | region of interest tried / missed |")
    print("|---|---|---|---|")
    print(
        f"| {np.median(times):.3f} | {np.percentile(times, 99):.3f} "
        f"| {times.max():.3f} | {tried} / {missed} |"
    )


def _outline(image, segmentation):
    """The default's first two stages: the mask and its sub-pixel outline."""
    mask = segment_region(image, segmentation)
    contour = largest_contour(mask)
    if contour is None:
        return None
    return subpixel_outline(contour, image, segmentation, mask.shape)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=120, help="frames a scene")
    parser.add_argument("--repeats", type=int, default=10, help="passes over them")
    parser.add_argument(
        "--flight-duration",
        type=float,
        default=30.0,
        help="the closed-loop run whose frames the last table replays [s] "
        "(30; 0: none)",
    )
    args = parser.parse_args(argv)
    if not args.flight_duration >= 0:
        parser.error(f"--flight-duration must be 0 or more, got {args.flight_duration}")

    default = ExtractorConfig()
    segmentation = default.segmentation
    trackers = {
        "default (downsample 2, sub-pixel edges)": default,
        "no region of interest": dataclasses.replace(default, region_of_interest=False),
        "coastline scenario's (level window, window polygon)": ExtractorConfig(
            level_window_inset=list(COASTLINE_WINDOW_INSET)
        ),
        "downsample 1": dataclasses.replace(
            default, segmentation=dataclasses.replace(segmentation, downsample=1)
        ),
        "downsample 4": dataclasses.replace(
            default, segmentation=SegmentationConfig(downsample=4, opening_size=1)
        ),
        "pixel outline (approxPolyDP 1 px)": dataclasses.replace(
            default, segmentation=dataclasses.replace(segmentation, subpixel=False)
        ),
        "pixel outline, every vertex": dataclasses.replace(
            default,
            segmentation=dataclasses.replace(
                segmentation, subpixel=False, outline_tolerance=0.0
            ),
        ),
    }
    stages = {
        "stage: segmentation": lambda s, r: segment_region(s[0], segmentation),
        "stage: segmentation + outline": lambda s, r: _outline(s[0], segmentation),
        "peer: full-res threshold + cv2.moments": moments_peer,
    }

    def scene_runs(samples):
        """``[(name, call, samples, prepare)]`` of one scene, the default
        first, then its cache-warm and after-jump forms."""
        runs = []
        for name, config in trackers.items():
            call = TrackerCall(config, samples)
            runs.append((name, call, samples, call.flight))
        warm = TrackerCall(default, samples[:4])
        runs.insert(1, ("default, cache-warm (4 frames)", warm, samples[:4], None))
        jump = TrackerCall(default, samples)
        runs.insert(
            2,
            (
                "default, after a jump of half the frames",
                jump,
                samples,
                jump.after_jump,
            ),
        )
        runs += [(name, call, samples, None) for name, call in stages.items()]
        return runs

    print(
        f"extractor bench: {args.frames} frames x {args.repeats} passes, 720 x 480, "
        f"{machine_line()}, OpenCV {cv2.__version__}"
    )
    print(
        "| scene | variant | median ms | p99 ms | best pass p99 ms | max ms "
        "| CPU median ms | CPU p99 ms | region of interest tried / missed |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for scene in ("coastline", "target"):
        samples = render_scene(scene, args.frames)
        runs = scene_runs(samples)
        timed = time_interleaved(
            [
                (
                    call,
                    frames,
                    args.repeats * max(1, len(samples) // len(frames)),
                    prepare,
                )
                for _, call, frames, prepare in runs
            ],
            args.repeats,
        )
        first_frames = []
        for (name, call, _, prepare), (times, cpu) in zip(runs, timed, strict=True):
            boxes = "-"
            if prepare is not None:
                call.count()
                boxes = f"{call.tried} / {call.missed}"
            if prepare is not None and prepare == call.flight:
                if call is runs[0][1]:
                    first_frames = [(times[:, :1], cpu[:, :1])]
                times, cpu = times[:, 1:], cpu[:, 1:]
            print(_row(scene, name, times, cpu, boxes))
        for times, cpu in first_frames:
            print(_row(scene, "default, a flight's first frame", times, cpu, "-"))
    if args.flight_duration > 0:
        along_flight(args.flight_duration)


def _row(scene, name, times, cpu, boxes):
    """One table row of ``(repeats, frames)`` wall and CPU times [ms]."""
    best = times.min(axis=0)
    return (
        f"| {scene} | {name} | {np.median(times):.3f} | "
        f"{np.percentile(times, 99):.3f} | {np.percentile(best, 99):.3f} | "
        f"{times.max():.3f} | {np.median(cpu):.3f} | "
        f"{np.percentile(cpu, 99):.3f} | {boxes} |"
    )


if __name__ == "__main__":
    main()
