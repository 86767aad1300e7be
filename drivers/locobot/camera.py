"""The camera driver: OpenCV capture in, newest frames out as foxglove images.

A grab thread reads frames as they come and keeps only the newest (with its capture time); the
publishing loop sends each new one once, so a slow network never builds a backlog. A video file
plays at the configured rate (and loops, for tests and demos). When the camera disappears the
driver keeps trying to reopen it and says so in its status.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from dataclasses import dataclass

import cv2
import numpy as np

from drivers.locobot.config import CameraConfig
from drivers.locobot.errors import DeviceRefused
from firmware_bridge.bus.messages import CompressedImage, DriverState, DriverStatus, Header, RawImage
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic
from robot_core.rate import RateMeter
from robot_core.status import StatusPublisher

log = logging.getLogger(__name__)
FAILED_READS_BEFORE_RECONNECT = 10


@dataclass(frozen=True)
class Frame:
    pixels: np.ndarray  # BGR, as OpenCV delivers
    stamp_ns: int


def _is_file(source: str | int) -> bool:
    return isinstance(source, str) and not source.startswith("/dev/")


class CameraDriver:
    def __init__(self, node: Node, config: CameraConfig) -> None:
        if config.encoding not in ("raw", "jpeg"):
            raise DeviceRefused(f"camera encoding must be 'raw' or 'jpeg', not {config.encoding!r}")
        self.node = node
        self.config = config
        self.is_file = _is_file(config.source)
        if self.is_file and not os.path.exists(str(config.source)):
            raise DeviceRefused(f"video file {config.source} does not exist")
        topic = Topic.CAMERA_COLOR if config.encoding == "raw" else Topic.CAMERA_COLOR_JPEG
        self._frames_out = node.publisher(topic)
        self.status = StatusPublisher(node, Topic.CAMERA_STATUS)
        self._capture: cv2.VideoCapture | None = None
        self._newest: Frame | None = None
        self._fresh = threading.Condition()
        self._stop = threading.Event()
        self.state = DriverState.STARTING
        self.counters = {"frames": 0, "reconnects": 0, "failed_reads": 0, "grabbed": 0}
        self.rate = RateMeter()
        self._seq = 0
        self._fault = ""
        if not self._open():
            raise DeviceRefused(f"cannot open camera {config.source!r}: is it plugged in, and not in "
                                "use by another program? (for a USB camera, your user needs the "
                                "'video' group)")
        self._grabber = threading.Thread(target=self._grab, name="camera-grab", daemon=True)
        self._grabber.start()

    def _open(self) -> bool:
        capture = cv2.VideoCapture(self.config.source)
        if not capture.isOpened():
            capture.release()
            return False
        if not self.is_file:
            capture.set(cv2.CAP_PROP_FRAME_WIDTH, self.config.width)
            capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self.config.height)
            capture.set(cv2.CAP_PROP_FPS, self.config.fps)
            capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # keep the newest, not a queue of old ones
        self._capture = capture
        self.state = DriverState.RUNNING
        self._fault = ""
        return True

    def _grab(self) -> None:
        period = 1.0 / self.config.fps
        next_tick = time.monotonic()
        failures = 0
        while not self._stop.is_set():
            if self._capture is None:
                if self._stop.wait(self.config.reconnect_period_s):
                    return
                if self._open():
                    self.counters["reconnects"] += 1
                    log.info("camera %s is back", self.config.source)
                continue
            ok, pixels = self._capture.read()
            if not ok and self.is_file and self.config.loop:
                self._capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
                ok, pixels = self._capture.read()
            if not ok:
                failures += 1
                self.counters["failed_reads"] += 1
                if failures >= FAILED_READS_BEFORE_RECONNECT:
                    self._lost()
                    failures = 0
                else:
                    time.sleep(0.01)
                continue
            failures = 0
            self.counters["grabbed"] += 1
            with self._fresh:
                self._newest = Frame(pixels, time.time_ns())
                self._fresh.notify()
            if self.is_file:  # a file has no clock of its own: play it at the camera's rate
                next_tick += period
                delay = next_tick - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
                else:
                    next_tick = time.monotonic()

    def _lost(self) -> None:
        self._fault = f"camera {self.config.source!r} stopped delivering frames; reconnecting"
        log.warning(self._fault)
        if self._capture is not None:
            self._capture.release()
        self._capture = None
        self.state = DriverState.DISCONNECTED

    def _message(self, frame: Frame) -> RawImage | CompressedImage:
        pixels = frame.pixels
        if pixels.shape[1] != self.config.width or pixels.shape[0] != self.config.height:
            pixels = cv2.resize(pixels, (self.config.width, self.config.height), interpolation=cv2.INTER_AREA)
        header = Header(stamp_ns=frame.stamp_ns, seq=self._seq)
        if self.config.encoding == "jpeg":
            ok, encoded = cv2.imencode(".jpg", pixels, [cv2.IMWRITE_JPEG_QUALITY, self.config.jpeg_quality])
            if not ok:
                raise RuntimeError("JPEG encoding failed")
            return CompressedImage(header=header, format="jpeg", data=encoded.tobytes())
        return RawImage.from_array(cv2.cvtColor(pixels, cv2.COLOR_BGR2RGB), header=header)

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            with self._fresh:
                self._fresh.wait_for(lambda: self._newest is not None or stop.is_set(), timeout=0.2)
                frame, self._newest = self._newest, None
            now = time.monotonic()
            if frame is not None:
                # The capture time and our own sequence go out as they are (keep_header).
                self._frames_out.publish(self._message(frame), keep_header=True)
                self._seq += 1
                self.counters["frames"] += 1
                self.rate.tick(now)
            self._publish_status(now)

    def _publish_status(self, now: float, force: bool = False) -> None:
        self.status.publish(now, lambda: DriverStatus(
            driver="camera", state=self.state, rate_hz=self.rate.rate_hz(now), counters=dict(self.counters),
            faults=(self._fault,) if self._fault else (),
            detail=f"{self.config.source} {self.config.width}x{self.config.height} "
                   f"at {self.config.fps:g} fps ({self.config.encoding})"), force)

    def shutdown(self) -> None:
        self._stop.set()
        self._grabber.join(2.0)
        if self._capture is not None:
            self._capture.release()
        self.state = DriverState.DISCONNECTED
        self._publish_status(time.monotonic(), force=True)
