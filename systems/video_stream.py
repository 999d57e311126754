"""An H.264 MP4 video written frame by frame (FFmpeg's libx264 through
PyAV), which any browser plays; the camera-view recorder's output stream.
"""

from __future__ import annotations

import fractions
import math
import pathlib

import av
import numpy as np

__all__ = [
    "VIDEO_CODECS",
    "VideoStream",
]

# H.264 encoders, in order of preference (PyAV's bundled FFmpeg has libx264).
VIDEO_CODECS = ("libx264", "libopenh264")


class VideoStream:
    """An H.264 MP4 video written frame by frame.

    Args:
        path: the file to write (MP4, whatever its suffix).
        width, height: the frame size [px], even (H.264's 4:2:0 chroma).
        frame_rate: frames per second [Hz].

    Raises:
        ValueError: for an odd or non-positive size or a non-positive rate.
        RuntimeError: if no H.264 encoder (:data:`VIDEO_CODECS`) is
            available.
    """

    def __init__(self, path: str | pathlib.Path, width: int, height: int, frame_rate):
        if width <= 0 or height <= 0 or width % 2 or height % 2:
            raise ValueError(f"the frame size must be even, got {width} x {height}")
        if not (math.isfinite(frame_rate) and frame_rate > 0):
            raise ValueError(f"frame_rate must be positive, got {frame_rate!r}")
        codec = next((c for c in VIDEO_CODECS if c in av.codecs_available), None)
        if codec is None:
            raise RuntimeError(f"no H.264 encoder: none of {VIDEO_CODECS} in PyAV")
        self.path = pathlib.Path(path)
        self.size = (width, height)
        self.frame_count = 0
        self._container = av.open(
            str(self.path), mode="w", format="mp4", options={"movflags": "+faststart"}
        )
        rate = fractions.Fraction(frame_rate).limit_denominator(1001)
        self._stream = self._container.add_stream(codec, rate=rate)
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = "yuv420p"
        # No look-ahead and no B-frames: each frame leaves the encoder as it
        # comes, which holds less memory (16 MB against 27 MB measured).
        self._stream.options = {
            "crf": "23",
            "preset": "veryfast",
            "tune": "zerolatency",
        }

    @property
    def closed(self) -> bool:
        """Whether :meth:`Close` has finalised the file."""
        return self._container is None

    def Write(self, rgb: np.ndarray):
        """Encodes one ``(height, width, 3)`` uint8 RGB frame.

        Raises:
            ValueError: for a frame of another size, or after :meth:`Close`.
        """
        if self.closed:
            raise ValueError(f"the video {self.path} is closed")
        if rgb.shape != (self.size[1], self.size[0], 3) or rgb.dtype != np.uint8:
            raise ValueError(
                f"a frame must be {self.size[1]} x {self.size[0]} x 3 uint8, got "
                f"{rgb.dtype} {rgb.shape}"
            )
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frame_count += 1

    def Close(self) -> int:
        """Flushes the encoder and finalises the file (once); returns the
        number of frames written."""
        if not self.closed:
            for packet in self._stream.encode():
                self._container.mux(packet)
            self._container.close()
            self._container = None
        return self.frame_count
