"""Policies that need no learned model, the paper's comparison rows and bounds:

- `OraclePid`: a PID on the twin's true bearing and distance (the upper bound: it cannot lose
  the person unless its actions are too coarse to follow).
- `TrackerPid`: OpenCV's MIL tracker (the paper's "MIL+PID" row), initialised on the person's
  true box in the first frame, then a PID on the tracked box's centre (bearing) and height
  (distance: a box twice as tall is half as far as it was at the start).
- `HogPid` (`detector_pid.py`): OpenCV's HOG people detector on every frame and the same PID; no
  ground truth at all, not even the first box.
- `RandomPolicy`: a uniformly random primitive each step (the lower bound).
- `StopPolicy`: never moves (the floor a tracker must clear: a person who wanders about in front
  of a still camera stays in view for a while).

All choose among the same seven primitives as the learned policies: the PID's (v, w) is turned
into the nearest primitive, with each axis normalised by the largest primitive speed on it.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from ease_agent.control.steering import PidConfig, Steering, bearing_of
from sim_twin.task.primitives import INDEX, PRIMITIVES

STOP = INDEX["stop"]


class OraclePid(Steering):
    name = "oracle_pid"
    needs_frames = False  # the truth alone: the twin need not render for it

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        self.reset()

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        return self.steer(float(info["bearing"]), float(info["distance"]), bool(info.get("bumper")))


class TrackerPid(Steering):
    """MIL+PID. When the tracker reports a failure it stops until the tracker finds the box again.

    That rule is kept because it is what the paper's row does, and it seldom matters: OpenCV's
    MIL reports a box on (almost) every frame, right or wrong, so MIL+PID fails by drifting onto
    the background and steering after it, not by stopping."""

    name = "mil_pid"
    needs_frames = True

    def __init__(self, config: PidConfig | None = None) -> None:
        super().__init__(config)
        self._tracker: Any = None
        self._start_height = self._start_distance = 0.0
        #: Frames on which the tracker reported a failure (and the robot stopped), this episode.
        self.failures = 0

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        self.reset()
        self.failures = 0
        box = info.get("box")
        if box is None:
            raise ValueError("MIL+PID needs the person in view in the first frame (its box is None)")
        x0, y0, x1, y1 = box
        self._tracker = cv2.TrackerMIL.create()
        self._tracker.init(_bgr(frame), (int(x0), int(y0), max(1, int(x1 - x0)), max(1, int(y1 - y0))))
        self._start_height, self._start_distance = max(1.0, y1 - y0), float(info["distance"])

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        found, (x, y, w, h) = self._tracker.update(_bgr(frame))
        if not found or h <= 0:
            self.failures += 1
            return STOP
        bearing = bearing_of(x + w / 2, frame.shape[1])
        distance = self._start_distance * self._start_height / h
        return self.steer(bearing, distance)


class StopPolicy:
    """Always the "stop" primitive."""

    name = "stop"
    needs_frames = False

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        pass

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        return STOP


class RandomPolicy:
    name = "random"
    needs_frames = False

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def begin(self, frame: np.ndarray, info: dict[str, Any]) -> None:
        pass

    def act(self, frame: np.ndarray, info: dict[str, Any]) -> int:
        return int(self._rng.integers(0, len(PRIMITIVES)))


def _bgr(frame: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR)
