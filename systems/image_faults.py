"""Image faults between the camera and the feature extractor.

:class:`ImageFaults` sits between ``DownwardCamera``'s ``color_image``
output and ``ContourFeatureExtractor``'s ``color_image`` input. Its output
is the camera's current frame, or a faulted one, chosen by the pure
:class:`ImageFaultSchedule`; it keeps the frames it needs as state,
updated at the camera's frame rate. Frame ``c`` is the camera's frame
taken at ``c / frame_rate``; the frame *delivered* at ``c`` is what the
extractor receives while the camera holds frame ``c``. The faults, all
off by default (:class:`ImageFaultsConfig`):

- **occlusion windows**: a frame taken inside a window shows the ground
  without the target (the camera's renderer, its texture and noise, with
  no region): the target is out of view; the extractor reports LOST.
- **latency** ``L``: frame ``c`` delivers the frame taken ``D =
  round(L * frame_rate)`` frames earlier. The extractor does not know: it
  pairs what it receives with the roll, pitch, altitude, twist and time
  of frame ``c`` (``image_delay=1``: the sample one period before its
  update, when frame ``c`` was taken). So the fault is a late image *and*
  a wrong pairing: the level-frame mapping uses an attitude ``D`` frames
  newer than the image, and the target-motion estimate stamps the image
  ``D`` frames late. (The image of ``t - L`` paired with the pose of ``t -
  L`` would be a correct, only delayed, measurement.) Before frame ``D``
  the oldest frame kept is delivered (the vehicle starts at rest).
- **stale frames** (a rate, in bursts): frame ``c`` delivers the frame
  ``stale_age`` frames older than it would otherwise (latency included),
  again paired with the pose of frame ``c``.
- **dropped frames** (a rate, in bursts): frame ``c`` is not delivered;
  the extractor's input keeps the frame delivered last, as a frame
  grabber that holds its last buffer, and the extractor processes it
  again with the newer pose. The extractor has no "no new frame" input,
  so a drop cannot be told from a repeated frame; the repeated frame
  freezes the features while the camera moves, and the target-motion
  estimate reads the camera's own motion as target motion of the
  opposite sign. A dropped frame 0 is delivered (there is none before).
- **blank frames** (a rate, in bursts): an all-black frame (the extractor
  reports LOST).

Precedence at one frame: blank, then dropped, then stale; occlusion
changes what the camera took, before any of them. Each rate draws from
its own stream with the scenario's seed
(:class:`control.faults.SeededFaultProcess`), so a seed reproduces every
frame.
"""

import copy
import dataclasses
import enum
import math
import numbers

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from control.faults import (
    FaultRateConfig,
    FaultStream,
    SeededFaultProcess,
    TimeWindowConfig,
    check_rates,
    check_windows,
)
from model._validation import require
from vision.rendering import DownwardCameraConfig, GroundRenderer

__all__ = ["FrameFault", "ImageFaultsConfig", "ImageFaultSchedule", "ImageFaults"]


# The system keeps every frame a delivery may need (a 720 x 480 RGBA frame
# is 1.4 MB): the latency and the stale age are capped.
_MAX_LATENCY = 1.0  # [s]
_MAX_HISTORY_FRAMES = 30  # [frames]


class FrameFault(enum.IntEnum):
    """What happened to a delivered frame (occlusion aside)."""

    NONE = 0
    DROPPED = 1
    STALE = 2
    BLANK = 3


@dataclasses.dataclass
class ImageFaultsConfig:
    """Faults of the images the extractor receives; the defaults inject none.

    Raises ``ValueError`` naming the field for an invalid value.
    """

    # Frames not delivered (the last delivered one is repeated) [-].
    dropped: FaultRateConfig = dataclasses.field(default_factory=FaultRateConfig)
    # Frames replaced by an older one [-].
    stale: FaultRateConfig = dataclasses.field(default_factory=FaultRateConfig)
    stale_age: int = 5  # how much older a stale frame is [frames]
    # Frames delivered all black [-].
    blank: FaultRateConfig = dataclasses.field(default_factory=FaultRateConfig)
    # Age of every delivered frame, rounded to whole frames [s].
    latency: float = 0.0
    # Windows of time in which the camera does not see the target [s].
    occlusions: list[TimeWindowConfig] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        owner = "ImageFaultsConfig"
        check_rates(self, owner, ("dropped", "stale", "blank"))
        require(
            isinstance(self.stale_age, numbers.Integral)
            and not isinstance(self.stale_age, bool)
            and 1 <= self.stale_age <= _MAX_HISTORY_FRAMES,
            owner,
            "stale_age",
            self.stale_age,
            f"an integer in [1, {_MAX_HISTORY_FRAMES}] [frames]",
        )
        require(
            isinstance(self.latency, numbers.Real)
            and math.isfinite(self.latency)
            and 0 <= self.latency <= _MAX_LATENCY,
            owner,
            "latency",
            self.latency,
            f"in [0, {_MAX_LATENCY}] s",
        )
        check_windows(self.occlusions, owner, "occlusions")

    @property
    def active(self) -> bool:
        """True when any frame may be faulted."""
        return (
            self.dropped.active
            or self.stale.active
            or self.blank.active
            or self.latency > 0
            or bool(self.occlusions)
        )


class ImageFaultSchedule:
    """The pure core of :class:`ImageFaults`: which frame is delivered.

    Args:
        config: the :class:`ImageFaultsConfig` (copied).
        frame_rate: the camera's frame rate [Hz].
        seed: the scenario's seed.
    """

    def __init__(self, config: ImageFaultsConfig, frame_rate: float, seed: int):
        require(
            isinstance(frame_rate, numbers.Real)
            and math.isfinite(frame_rate)
            and frame_rate > 0,
            "ImageFaultSchedule",
            "frame_rate",
            frame_rate,
            "positive [Hz]",
        )
        self.config = copy.deepcopy(config)
        self.frame_rate = float(frame_rate)
        self.latency_frames = int(math.floor(config.latency * self.frame_rate + 0.5))
        stale_frames = config.stale_age if config.stale.active else 0
        # Frames older than the current one that a delivery may need.
        self.history_length = self.latency_frames + stale_frames
        self._processes = [
            (fault, SeededFaultProcess(rate, seed, stream))
            for fault, rate, stream in (
                (FrameFault.BLANK, config.blank, FaultStream.BLANK_FRAMES),
                (FrameFault.DROPPED, config.dropped, FaultStream.DROPPED_FRAMES),
                (FrameFault.STALE, config.stale, FaultStream.STALE_FRAMES),
            )
        ]
        self._black = None

    def fault(self, index: int) -> FrameFault:
        """The fault of the frame delivered at ``index`` (>= 0)."""
        for fault, process in self._processes:
            if process.hit(index):
                return fault
        return FrameFault.NONE

    def faults(self, count: int) -> np.ndarray:
        """``(count,)`` :class:`FrameFault` codes of frames ``0 .. count-1``."""
        return np.array([self.fault(k) for k in range(count)], dtype=int)

    def occluded(self, index: int) -> bool:
        """True when the camera's frame ``index`` is taken in an occlusion."""
        t = index / self.frame_rate
        return any(window.contains(t) for window in self.config.occlusions)

    def deliver(self, index, current, history, last_delivered):
        """The image delivered at frame ``index``.

        Args:
            index: the frame (>= 0).
            current: the camera's frame ``index`` (occlusion applied).
            history: the earlier frames, newest first (``history[i]`` is
                frame ``index - 1 - i``), at most :attr:`history_length`.
            last_delivered: the image delivered at ``index - 1``, or None.

        Returns:
            One of the given images, or a read-only black one (opaque) of
            the same shape.
        """
        fault = self.fault(index)
        if fault == FrameFault.BLANK:
            if self._black is None or self._black.shape != current.shape:
                self._black = np.zeros_like(current)
                self._black[..., 3:] = 255
                self._black.flags.writeable = False
            return self._black
        if fault == FrameFault.DROPPED and last_delivered is not None:
            return last_delivered
        age = self.latency_frames
        if fault == FrameFault.STALE:
            age += self.config.stale_age
        if age == 0 or not history:
            return current
        return history[min(age, len(history)) - 1]


class _DeliveryMemory:
    """The system's abstract state. Its images are read-only, so a copy
    of the memory shares them."""

    def __init__(self):
        self.updates = 0  # periodic updates done
        self.history = ()  # earlier camera frames, newest first
        self.last_delivered = None  # the image delivered before the update
        self.X_WB = None  # the pose when the current frame was taken

    def __deepcopy__(self, memo):
        return copy.copy(self)


def _read_only_copy(array):
    array = np.array(array, copy=True)
    array.flags.writeable = False
    return array


class ImageFaults(LeafSystem):
    """Delivers the camera's frames with the faults of the scenario.

    .. pydrake_system::

        name: ImageFaults
        input_ports:
        - color_image
        - X_WB
        output_ports:
        - color_image

    ``color_image`` (in) is the camera's ``ImageRgba8U``
    (``DownwardCamera``'s: its state, rendered at each frame); ``X_WB`` the
    body pose (an abstract ``RigidTransform``), used only to render the
    ground of an occluded frame. ``color_image`` (out) is the delivered
    ``ImageRgba8U`` of the same size (see the module for the faults).

    The system updates at the camera's ``frame_rate`` with offset 0, as
    the camera does, and counts its updates: between them the camera holds
    frame ``max(updates - 1, 0)``, the frame the output delivers for; the
    update keeps that frame (occlusion applied), the image delivered and
    the pose, for the next frames. The output depends on the camera's
    current image and that state only, so the system adds no delay of its
    own.

    Args:
        config: the :class:`ImageFaultsConfig`.
        camera: the camera's :class:`vision.rendering.DownwardCameraConfig`
            (its seed included): the frame rate, the image size and the
            renderer of occluded frames.
        seed: the scenario's seed, which seeds the fault rates.
    """

    def __init__(
        self, config: ImageFaultsConfig, camera: DownwardCameraConfig, seed: int
    ):
        super().__init__()
        self.schedule = ImageFaultSchedule(config, camera.frame_rate, seed)
        self.config = self.schedule.config
        self._renderer = GroundRenderer(camera) if config.occlusions else None
        intrinsics = camera.intrinsics
        model = AbstractValue.Make(ImageRgba8U(intrinsics.width, intrinsics.height))
        self._image_in = self.DeclareAbstractInputPort("color_image", model)
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        self._memory_index = self.DeclareAbstractState(
            AbstractValue.Make(_DeliveryMemory())
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            1.0 / camera.frame_rate, 0.0, self._Update
        )
        self._image_out = self.DeclareAbstractOutputPort(
            "color_image",
            lambda: model.Clone(),
            self._CalcImage,
            prerequisites_of_calc={
                self._image_in.ticket(),
                self._X_WB.ticket(),
                self.abstract_state_ticket(self._memory_index),
            },
        )

    def get_color_image_input_port(self):
        """The camera's ``color_image`` input port (abstract ``ImageRgba8U``)."""
        return self._image_in

    def get_pose_input_port(self):
        """The ``X_WB`` input port (abstract ``RigidTransform``)."""
        return self._X_WB

    def get_color_image_output_port(self):
        """The delivered ``color_image`` output port (abstract ``ImageRgba8U``)."""
        return self._image_out

    def _Current(self, context, memory):
        """``(index, the camera's current frame with occlusion applied)``."""
        index = max(memory.updates - 1, 0)
        if self._renderer is not None and self.schedule.occluded(index):
            X_WB = memory.X_WB if memory.X_WB is not None else self._X_WB.Eval(context)
            image = self._renderer.render(
                X_WB, np.zeros((0, 3)), index / self.schedule.frame_rate
            )
            image.flags.writeable = False
            return index, image
        return index, _read_only_copy(self._image_in.Eval(context).data)

    def _Deliver(self, context, memory):
        index, current = self._Current(context, memory)
        image = self.schedule.deliver(
            index, current, memory.history, memory.last_delivered
        )
        return current, image

    def _CalcImage(self, context, output):
        memory = context.get_abstract_state(self._memory_index).get_value()
        _, image = self._Deliver(context, memory)
        output.get_mutable_value().mutable_data[:] = image

    def _Update(self, context, state):
        memory = context.get_abstract_state(self._memory_index).get_value()
        current, delivered = self._Deliver(context, memory)
        updated = copy.copy(memory)
        updated.updates = memory.updates + 1
        length = self.schedule.history_length
        updated.history = ((current,) + memory.history)[:length]
        updated.last_delivered = delivered
        updated.X_WB = self._X_WB.Eval(context) if self._renderer else None
        state.get_mutable_abstract_state(self._memory_index).set_value(updated)
