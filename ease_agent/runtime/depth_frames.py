"""The camera's depth frames (`camera/depth`), each paired with the colour frame it belongs to.

The D435 streams depth aligned to colour, and the twin and a depth camera's driver publish each
depth frame with its colour frame's stamp. The agent takes the newest colour frame; its depth is
the one of the same stamp, which the twin publishes first, so it has usually arrived. If it has
not, the agent waits for it a little (`wait_s`, well inside a frame), but only from a camera whose
depth has been coming (within `recent_s`): a camera without depth costs no wait. A frame without
its depth goes on without it: the controller then uses the image alone for that frame. A depth
frame that cannot be one (another encoding, another size than its colour frame) is refused with
a count and never fatal.
"""

from __future__ import annotations

import logging
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from firmware_bridge.bus.messages import RawImage
from firmware_bridge.bus.node import TopicSubscription

log = logging.getLogger(__name__)


@dataclass
class DepthCounters:
    paired: int = 0  # colour frames that had their depth
    unpaired: int = 0  # colour frames that went on without (none came in time)
    refused: int = 0  # depth frames that could not be one (encoding, size)


class DepthFrames:
    """Depth frames by stamp, the last few kept, for the colour frames to take theirs."""

    def __init__(self, subscription: TopicSubscription[RawImage], wait_s: float = 0.005,
                 keep: int = 4, recent_s: float = 1.0) -> None:
        self.subscription = subscription
        self.wait_s, self.keep, self.recent_s = wait_s, keep, recent_s
        self._held: OrderedDict[int, RawImage] = OrderedDict()
        self._last_came: float | None = None  # monotonic time of the last depth frame
        self.counters = DepthCounters()

    def _take(self, timeout: float) -> bool:
        """Move what has arrived into the held frames, waiting up to `timeout` for the first.
        Returns whether anything came."""
        came = False
        while (item := self.subscription.recv(timeout if not came else 0)) is not None:
            came = True
            self._held[item.message.header.stamp_ns] = item.message
            self._held.move_to_end(item.message.header.stamp_ns)
            while len(self._held) > self.keep:
                self._held.popitem(last=False)
        if came:
            self._last_came = time.monotonic()
        return came

    def _depth_is_coming(self) -> bool:
        return self._last_came is not None and time.monotonic() - self._last_came < self.recent_s

    def for_frame(self, frame: RawImage) -> np.ndarray | None:
        """The depth (H x W metres, 0 for no reading) of colour `frame`, or None where none came
        in time or the one that came was refused."""
        stamp = frame.header.stamp_ns
        self._take(0)
        deadline = time.monotonic() + self.wait_s
        # Wait only while what is held is older (a newer depth means this frame's will not come),
        # and only for a camera whose depth is coming.
        while stamp not in self._held and not any(s > stamp for s in self._held) and self._depth_is_coming():
            left = deadline - time.monotonic()
            if left <= 0 or not self._take(left):
                break
        depth = self._held.pop(stamp, None)
        if depth is None:
            self.counters.unpaired += 1
            return None
        try:
            metres = depth.depth_metres()
        except ValueError as exc:
            return self._refuse(str(exc))
        if metres.shape != (frame.height, frame.width):
            return self._refuse(f"depth is {depth.width}x{depth.height}, its colour frame "
                                f"{frame.width}x{frame.height}; they must be aligned")
        self.counters.paired += 1
        return metres

    def _refuse(self, why: str) -> None:
        self.counters.refused += 1
        if self.counters.refused <= 3:
            log.warning("depth frame refused: %s", why)
        return None
