"""The body pose at the capture time of a late image.

An image that reaches the extractor ``D`` frames after it was taken must be
paired with the attitude and altitude of *its* capture time: the level-frame
mapping rotates the image by the roll and pitch it was taken at, and a
pose ``D`` frames newer turns the vehicle's own tilting (several degrees in
a tenth of a second of a turn) into image motion of the target. A system
that knows its images' latency (their capture times) pairs them so;
:class:`CapturePose` gives the extractor that pose.
"""

import numbers

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from model._validation import check_rate

__all__ = ["CapturePose"]


class CapturePose(LeafSystem):
    """The pose ``D`` frames ago, sampled at the camera's frame rate.

    .. pydrake_system::

        name: CapturePose
        input_ports:
        - X_WB
        output_ports:
        - X_WB_captured

    ``X_WB`` (abstract ``RigidTransform``) is the body pose now;
    ``X_WB_captured`` the pose sampled at frame ``c - D`` when read at
    frame ``c`` (at its sample time, before this system's update), the
    oldest sample while fewer than ``D`` are kept, and the input itself
    before the first sample: what ``systems.image_faults.ImageFaults``
    delivers with a latency of ``D`` frames, so that the extractor, which
    pairs an image with the pose it read one frame earlier, pairs each
    image with the pose it was taken at. The samples are abstract state,
    emptied by an initialization event.

    Args:
        frames: ``D``, the latency in frames, a positive integer.
        frame_rate: the camera's frame rate [Hz], positive.
    """

    def __init__(self, frames: int, frame_rate: float):
        super().__init__()
        if isinstance(frames, bool) or not (
            isinstance(frames, numbers.Integral) and frames >= 1
        ):
            raise ValueError(f"frames must be an integer >= 1, got {frames!r}")
        self.frames = int(frames)
        self.frame_rate = check_rate(frame_rate)
        self._X_WB = self.DeclareAbstractInputPort(
            "X_WB", AbstractValue.Make(RigidTransform())
        )
        # The last D samples, oldest first.
        self._samples = self.DeclareAbstractState(AbstractValue.Make(()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            1.0 / self.frame_rate, 0.0, self._Update
        )
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Initialize)
        self._captured = self.DeclareAbstractOutputPort(
            "X_WB_captured",
            lambda: AbstractValue.Make(RigidTransform()),
            self._CalcCaptured,
        )

    def get_pose_input_port(self):
        """The ``X_WB`` input port (abstract ``RigidTransform``)."""
        return self._X_WB

    def get_captured_pose_output_port(self):
        """The ``X_WB_captured`` output port (abstract ``RigidTransform``)."""
        return self._captured

    def _Initialize(self, context, state):
        state.get_mutable_abstract_state(self._samples).set_value(())

    def _Update(self, context, state):
        samples = context.get_abstract_state(self._samples).get_value()
        pose = RigidTransform(self._X_WB.Eval(context))
        state.get_mutable_abstract_state(self._samples).set_value(
            (*samples, pose)[-self.frames :]
        )

    def _CalcCaptured(self, context, output):
        samples = context.get_abstract_state(self._samples).get_value()
        pose = samples[0] if samples else self._X_WB.Eval(context)
        output.set_value(RigidTransform(pose))
