"""The camera driver as its own process, publishing a generated video file."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import Topic

pytestmark = pytest.mark.integration
FPS, FRAMES, SIZE = 20.0, 30, (64, 48)


@pytest.fixture
def video(tmp_path: Path) -> Path:
    """Frames whose brightness is their index, so order and content can be checked."""
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, SIZE)
    assert writer.isOpened()
    for index in range(FRAMES):
        writer.write(np.full((SIZE[1], SIZE[0], 3), 5 + index * 8, dtype=np.uint8))
    writer.release()
    return path


def camera_config(tmp_path: Path, source: Path, encoding: str = "raw") -> Path:
    config = tmp_path / "camera.toml"
    config.write_text(f'[camera]\nsource = "{source}"\nwidth = {SIZE[0]}\nheight = {SIZE[1]}\n'
                      f'fps = {FPS}\nencoding = "{encoding}"\n')
    return config


def test_frames_from_a_video_file_are_published_at_its_rate(video, tmp_path, start_driver, profile) -> None:
    with Node("viewer", profile=profile) as node:
        frames = node.subscribe(Topic.CAMERA_COLOR, capacity=512)
        status = node.subscribe(Topic.CAMERA_STATUS, newest_only=True)
        driver = start_driver("camera", camera_config(tmp_path, video))
        first = frames.recv(timeout=30)
        assert first is not None, driver.stderr_text()
        received = [first]
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            if (item := frames.recv(timeout=0.5)) is not None:
                received.append(item)
        report = status.recv(timeout=3)
    images = [r.message for r in received]
    assert all((m.width, m.height, m.encoding) == (64, 48, "rgb8") for m in images)
    seqs = [m.header.seq for m in images]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    stamps = [m.header.stamp_ns for m in images]
    assert stamps == sorted(stamps)
    rate = (len(images) - 1) / ((stamps[-1] - stamps[0]) / 1e9)
    assert rate == pytest.approx(FPS, rel=0.25)
    assert report is not None and report.message.rate_hz == pytest.approx(FPS, rel=0.25)
    brightness = [int(m.to_array().mean()) for m in images[:5]]
    steps = {(b - a) % (FRAMES * 8) for a, b in zip(brightness, brightness[1:], strict=False)}
    assert steps <= set(range(6, 11))  # consecutive frames of the clip, in order (JPEG-rounded)


def test_jpeg_frames_go_to_their_own_topic(video, tmp_path, start_driver, profile) -> None:
    with Node("viewer", profile=profile) as node:
        jpeg = node.subscribe(Topic.CAMERA_COLOR_JPEG)
        start_driver("camera", camera_config(tmp_path, video, "jpeg"))
        item = jpeg.recv(timeout=30)
    assert item is not None and item.message.data[:3] == b"\xff\xd8\xff"
    decoded = cv2.imdecode(np.frombuffer(item.message.data, np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (48, 64, 3)


def test_a_camera_that_cannot_open_is_a_clear_error(tmp_path, start_driver) -> None:
    driver = start_driver("camera", camera_config(tmp_path, tmp_path / "missing.avi"))
    assert driver.process.wait(30) == 3
    assert "video file" in driver.stderr_text() and "does not exist" in driver.stderr_text()


def test_a_camera_that_stops_is_reported_and_reconnected(video, tmp_path, start_driver, profile) -> None:
    config = tmp_path / "camera.toml"
    config.write_text(f'[camera]\nsource = "{video}"\nwidth = 64\nheight = 48\nfps = {FPS}\n'
                      'loop = false\nreconnect_period_s = 0.5\n')
    with Node("viewer", profile=profile) as node:
        status = node.subscribe(Topic.CAMERA_STATUS, newest_only=True)
        frames = node.subscribe(Topic.CAMERA_COLOR, newest_only=True)
        start_driver("camera", config)
        assert frames.recv(timeout=30) is not None
        # The clip ends after 1.5 s: the driver reports it and opens the source again.
        deadline, seen = time.monotonic() + 20, set()
        while time.monotonic() < deadline and not {"disconnected", "reconnected"} <= seen:
            item = status.recv(timeout=1.5)
            if item is None:
                continue
            if item.message.state.value == "disconnected" and item.message.faults:
                seen.add("disconnected")
            if item.message.counters["reconnects"] >= 1 and item.message.state.value == "running":
                seen.add("reconnected")
        assert seen == {"disconnected", "reconnected"}
        assert frames.recv(timeout=5) is not None  # frames flow again
