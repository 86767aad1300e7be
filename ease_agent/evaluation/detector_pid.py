"""HOG+PID: a people detector and the baselines' PID, with no ground truth at all.

On every frame OpenCV's default HOG people detector (`hog.py`) finds people. The first time it
finds any, the policy takes the largest, the more central preferred (whoever stands nearest in
front: who a user would mean); from then on, the detection whose box centre is nearest the box
it chose last (so it stays with one person among several, as long as they do not cross). From
that box, through a pinhole camera with the twin's D435 field of view (`baselines.focal_px`):

- bearing: the angle of the box's centre column;
- distance: f H / h, with h the box's height in pixels and H the height of a detection window
  in metres: an assumed person height of 1.7 m times 1.2, the window's height per person
  measured on twin frames (at the true distance a window spans 2.04 m, median of 39 frames of
  the room; Dalal & Triggs' margins alone would say 1.33).

The PID (`Steering`, as the oracle's and MIL's) turns that into a primitive. When a frame has no
detection the policy holds on to its last estimate for `hold_frames` frames (1 s: the PID keeps
turning the way the person was going, which is where they left the view) and then stops, until
it sees someone again. `info` (the twin's truth) is never read.

Cost: about 26 ms per 224 x 224 frame on one core here (docs/evaluation.md); the twin renders a
frame in about 15 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ease_agent.control.steering import PidConfig, Steering, bearing_of, focal_px
from ease_agent.evaluation.baselines import STOP
from ease_agent.evaluation.hog import Detection, HogConfig, HogPeopleDetector


@dataclass(frozen=True)
class HogPidConfig:
    detector: HogConfig = field(default_factory=HogConfig)
    pid: PidConfig = field(default_factory=PidConfig)
    person_height_m: float = 1.7  # assumed
    window_per_person: float = 1.2  # a detection window's height over the person's, measured in the twin
    hold_frames: int = 30  # frames without a detection acted on with the last estimate, then stop

    def __post_init__(self) -> None:
        if self.person_height_m <= 0 or self.window_per_person <= 0 or self.hold_frames < 0:
            raise ValueError("person height and window ratio must be positive, hold_frames at least 0")


def first_choice(detections: list[Detection], width: int) -> Detection:
    """The largest detection, the more central preferred: height, less up to half of it for a
    centre at the frame's edge."""
    return max(detections, key=lambda d: d.height * (1 - 0.5 * abs(d.centre_x - width / 2) / (width / 2)))


def nearest(detections: list[Detection], last: Detection) -> Detection:
    """The detection whose box centre is nearest the last chosen one's."""
    def gap(d: Detection) -> float:
        return math.hypot(d.centre_x - last.centre_x, (d.box[1] + d.box[3] - last.box[1] - last.box[3]) / 2)
    return min(detections, key=gap)


class HogPid(Steering):
    name = "hog_pid"
    needs_frames = True

    def __init__(self, config: HogPidConfig | None = None) -> None:
        self.settings = config or HogPidConfig()
        super().__init__(self.settings.pid)
        self.detector = HogPeopleDetector(self.settings.detector)
        self._last: Detection | None = None
        self._estimate: tuple[float, float] | None = None  # bearing, distance
        self._misses = 0
        #: Frames with no detection this episode, and frames with more than one: how the detector fared.
        self.frames_without = 0
        self.frames_with_several = 0

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        self.reset()
        self._last, self._estimate, self._misses = None, None, 0
        self.frames_without = self.frames_with_several = 0

    def choose(self, detections: list[Detection], width: int) -> Detection | None:
        if not detections:
            return None
        self.frames_with_several += len(detections) > 1
        return first_choice(detections, width) if self._last is None else nearest(detections, self._last)

    def estimate(self, box: Detection, width: int) -> tuple[float, float]:
        """(bearing, distance) of the person in this box."""
        window_m = self.settings.person_height_m * self.settings.window_per_person
        return bearing_of(box.centre_x, width), focal_px(width) * window_m / max(box.height, 1.0)

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        width = frame.shape[1]
        chosen = self.choose(self.detector.detect(frame), width)
        if chosen is None:
            self.frames_without += 1
            self._misses += 1
            if self._estimate is None or self._misses > self.settings.hold_frames:
                if self._misses == self.settings.hold_frames + 1:
                    self.reset()  # a stale derivative would kick when someone is seen again
                return STOP
            return self.steer(*self._estimate)
        self._last, self._misses = chosen, 0
        self._estimate = self.estimate(chosen, width)
        return self.steer(*self._estimate)
