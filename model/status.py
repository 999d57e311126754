"""Feature-status codes shared by the image extractor and the controller.

The extractor reports one code a frame on its ``status`` output; the NMPC
reads it on its ``status`` input. A lost target is a status, never an
exception (see docs/design.md, "Reliability rules").
"""

from __future__ import annotations

import enum

__all__ = ["FeatureStatus"]


class FeatureStatus(enum.IntEnum):
    """What the extractor found in the current frame."""

    # A polygon fully inside the image: the features are valid.
    VALID = 0
    # The region touches the image border (normal for a coastline): the
    # features are valid, computed on the clipped region.
    PARTIAL = 1
    # Nothing found, or the region is too small: no features.
    LOST = 2
    # A polygon was found but its state is not defined (area below
    # model.polygon.MIN_AREA or a singular angle denominator).
    DEGENERATE = 3

    @property
    def has_features(self) -> bool:
        """True when the vertices and the state may be used."""
        return self in (FeatureStatus.VALID, FeatureStatus.PARTIAL)
