"""Contract of the image faults: the pure schedule and the ImageFaults system."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource
from pydrake.systems.sensors import ImageRgba8U

from control.faults import FaultRateConfig, SeededFaultProcess, TimeWindowConfig
from diagrams.coastline import InitialCoastlineState
from diagrams.scenarios import CoastlineTrackingScenario
from model.camera import CameraIntrinsics
from model.status import FeatureStatus
from systems.camera import DownwardCamera
from systems.contour_source import EvolvingContourSource
from systems.feature_extractor import ContourFeatureExtractor
from systems.image_faults import (
    FrameFault,
    ImageFaults,
    ImageFaultSchedule,
    ImageFaultsConfig,
)
from vision.contours import num_contour_points
from vision.rendering import DownwardCameraConfig

RATE = 30.0
# A tiny camera for the synthetic frames: 8 x 6 pixels.
TINY = DownwardCameraConfig(
    intrinsics=CameraIntrinsics(fx=4.0, fy=4.0, cx=4.0, cy=3.0, width=8, height=6),
    frame_rate=RATE,
)


class _FrameCounter(LeafSystem):
    """Stands in for DownwardCamera's timing: its state is the frame taken
    at the last sample (and at initialization), which encodes its index."""

    def __init__(self):
        super().__init__()
        blank = ImageRgba8U(8, 6)
        self._index = self.DeclareAbstractState(AbstractValue.Make(blank))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1 / RATE, 0.0, self._Take)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Take)
        self.DeclareStateOutputPort("color_image", self._index)

    def _Take(self, context, state):
        index = round(context.get_time() * RATE)
        image = ImageRgba8U(8, 6)
        image.mutable_data[..., 0] = index % 256
        image.mutable_data[..., 1] = index // 256
        image.mutable_data[..., 2:] = 255
        state.get_mutable_abstract_state(self._index).set_value(image)


def _decode(image) -> int:
    """The frame index an image encodes; -1 for a black one."""
    data = image.data
    if data[0, 0, 2] == 0:
        return -1
    return int(data[0, 0, 0]) + 256 * int(data[0, 0, 1])


class _Receiver(LeafSystem):
    """Samples its image as ContourFeatureExtractor does: a periodic
    unrestricted update at the frame rate. ``received[k]`` is the frame
    index it got at sample ``k`` (it pairs it with the pose of ``k - 1``)."""

    def __init__(self):
        super().__init__()
        self.received = []
        self._image = self.DeclareAbstractInputPort(
            "color_image", AbstractValue.Make(ImageRgba8U(8, 6))
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(1 / RATE, 0.0, self._Sample)

    def _Sample(self, context, state):
        self.received.append(_decode(self._image.Eval(context)))


def _receive(config: ImageFaultsConfig, seed=0, frames=300):
    builder = DiagramBuilder()
    camera = builder.AddSystem(_FrameCounter())
    faults = builder.AddSystem(ImageFaults(config, TINY, seed))
    pose = builder.AddSystem(ConstantValueSource(AbstractValue.Make(RigidTransform())))
    receiver = builder.AddSystem(_Receiver())
    builder.Connect(camera.get_output_port(), faults.get_color_image_input_port())
    builder.Connect(pose.get_output_port(), faults.get_pose_input_port())
    builder.Connect(faults.get_color_image_output_port(), receiver.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo((frames - 0.5) / RATE)
    return faults.schedule, np.array(receiver.received)


def test_ports_and_sizes():
    system = ImageFaults(ImageFaultsConfig(latency=0.1), TINY, 0)
    assert system.num_input_ports() == 2 and system.num_output_ports() == 1
    assert system.get_color_image_input_port().get_name() == "color_image"
    assert system.get_pose_input_port().get_name() == "X_WB"
    assert system.get_color_image_output_port().get_name() == "color_image"
    image = system.get_color_image_output_port().Allocate().get_value()
    assert (image.width(), image.height()) == (8, 6)


def test_without_faults_the_receiver_gets_the_frame_of_its_pairing():
    _, received = _receive(ImageFaultsConfig(), frames=60)
    # Sample k gets frame k - 1 (the extractor's image_delay = 1).
    np.testing.assert_array_equal(received[1:], np.arange(59))


@pytest.mark.parametrize("latency, frames", [(0.05, 2), (0.1, 3), (0.2, 6)])
def test_latency_is_measured_in_whole_frames(latency, frames):
    schedule, received = _receive(ImageFaultsConfig(latency=latency), frames=90)
    assert schedule.latency_frames == frames
    k = np.arange(1, 90)
    # Sample k pairs with frame k - 1 and gets frame k - 1 - D (frame 0
    # until there is one that old).
    np.testing.assert_array_equal(received[1:], np.maximum(k - 1 - frames, 0))


def test_dropped_frames_repeat_the_last_delivered_at_the_seeded_rate():
    config = ImageFaultsConfig(dropped=FaultRateConfig(rate=0.3))
    schedule, received = _receive(config, seed=4, frames=900)
    faults = schedule.faults(899)
    dropped = faults[1:] == FrameFault.DROPPED
    got = received[2:]
    np.testing.assert_array_equal(got[dropped], received[1:-1][dropped])
    np.testing.assert_array_equal(got[~dropped], np.arange(1, 899)[~dropped])
    assert np.mean(dropped) == pytest.approx(0.3, abs=0.04)


def test_stale_frames_are_older_by_their_age():
    config = ImageFaultsConfig(stale=FaultRateConfig(rate=0.2), stale_age=4)
    schedule, received = _receive(config, seed=2, frames=300)
    index = np.arange(299)  # the frame sample k + 1 pairs with
    stale = schedule.faults(299) == FrameFault.STALE
    expected = np.where(stale, np.maximum(index - 4, 0), index)
    np.testing.assert_array_equal(received[1:], expected)
    assert 0.1 < np.mean(stale) < 0.3


def test_blank_frames_are_black_and_seeded():
    config = ImageFaultsConfig(blank=FaultRateConfig(rate=0.6, burst_length=5))
    schedule, received = _receive(config, seed=1, frames=300)
    blank = schedule.faults(299) == FrameFault.BLANK
    np.testing.assert_array_equal(received[1:] == -1, blank)
    _, again = _receive(config, seed=1, frames=300)
    _, other = _receive(config, seed=2, frames=300)
    np.testing.assert_array_equal(again, received)
    assert not np.array_equal(other, received)


def test_schedule_rates_and_bursts_over_many_frames():
    for rate, burst in ((0.1, 1), (0.3, 1), (0.6, 1), (0.3, 8)):
        process = SeededFaultProcess(FaultRateConfig(rate, burst), 7, 11)
        hits = process.hits(20000)
        assert np.mean(hits) == pytest.approx(rate, abs=0.02)
        # Every run of hits is at least a burst long.
        edges = np.flatnonzero(np.diff(np.concatenate([[0], hits, [0]])))
        runs = edges[1::2] - edges[::2]
        assert runs.min() >= burst
    # The answer for one frame does not depend on the order of questions.
    process = SeededFaultProcess(FaultRateConfig(0.3, 4), 7, 11)
    late_first = [process.hit(k) for k in (5000, 3, 4999)]
    fresh = SeededFaultProcess(FaultRateConfig(0.3, 4), 7, 11)
    assert late_first == [fresh.hit(k) for k in (5000, 3, 4999)]


def test_precedence_blank_then_dropped_then_stale():
    config = ImageFaultsConfig(
        dropped=FaultRateConfig(rate=0.5),
        stale=FaultRateConfig(rate=0.5),
        blank=FaultRateConfig(rate=0.5),
    )
    schedule = ImageFaultSchedule(config, RATE, 3)
    faults = schedule.faults(4000)
    blank = SeededFaultProcess(config.blank, 3, 13).hits(4000)
    dropped = SeededFaultProcess(config.dropped, 3, 11).hits(4000)
    np.testing.assert_array_equal(faults == FrameFault.BLANK, blank)
    np.testing.assert_array_equal(faults == FrameFault.DROPPED, dropped & ~blank)


def _coastline_pipeline(config: ImageFaultsConfig, seconds: float):
    """Camera, ImageFaults and extractor over the coast at the initial pose;
    returns ``(schedule, status after each sample)``."""
    scenario = CoastlineTrackingScenario()
    coastline = dataclasses.replace(scenario.coastline, seed=0)
    state = InitialCoastlineState(scenario)
    X_WB = RigidTransform(state[:3])
    builder = DiagramBuilder()
    source = builder.AddSystem(EvolvingContourSource(coastline))
    camera = builder.AddSystem(
        DownwardCamera(num_contour_points(coastline), scenario.camera)
    )
    pose = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_WB)))
    faults = builder.AddSystem(ImageFaults(config, camera.config, 0))
    extractor = builder.AddSystem(
        ContourFeatureExtractor(
            scenario.extractor, scenario.believed_intrinsics(), frame_rate=RATE
        )
    )
    builder.Connect(source.get_contour_output_port(), camera.get_contour_input_port())
    for port in (
        camera.get_pose_input_port(),
        faults.get_pose_input_port(),
        extractor.get_pose_input_port(),
    ):
        builder.Connect(pose.get_output_port(), port)
    builder.Connect(
        camera.get_color_image_output_port(), faults.get_color_image_input_port()
    )
    builder.Connect(
        faults.get_color_image_output_port(), extractor.get_color_image_input_port()
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = extractor.GetMyContextFromRoot(simulator.get_mutable_context())
    status = []
    for k in range(round(seconds * RATE)):
        simulator.AdvanceTo((k + 0.5) / RATE)
        status.append(int(extractor.get_status_output_port().Eval(context)[0]))
    return faults.schedule, np.array(status)


def test_occlusion_windows_hide_the_target_for_their_frames():
    windows = [TimeWindowConfig(0.2, 0.3), TimeWindowConfig(0.7, 0.1)]
    schedule, status = _coastline_pipeline(ImageFaultsConfig(occlusions=windows), 1.0)
    # After sample k the extractor has processed frame k - 1.
    occluded = np.array([schedule.occluded(max(k - 1, 0)) for k in range(30)])
    assert occluded.sum() == 9 + 3
    lost = status == FeatureStatus.LOST
    np.testing.assert_array_equal(lost, occluded)


def test_blank_frames_make_the_extractor_report_lost():
    config = ImageFaultsConfig(blank=FaultRateConfig(rate=0.4, burst_length=2))
    schedule, status = _coastline_pipeline(config, 0.8)
    blank = np.array(
        [schedule.fault(max(k - 1, 0)) == FrameFault.BLANK for k in range(24)]
    )
    assert 0 < blank.sum() < 24
    np.testing.assert_array_equal(status == FeatureStatus.LOST, blank)
