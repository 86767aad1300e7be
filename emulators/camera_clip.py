"""A synthetic camera clip for the emulated robot: a bright square sweeping across a gradient."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def write_clip(path: Path, width: int, height: int, fps: float, seconds: float = 4.0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (width, height))
    if not writer.isOpened():
        raise RuntimeError(f"cannot write a video clip to {path}")
    frames = max(1, round(fps * seconds))
    rows = np.linspace(40, 160, height, dtype=np.uint8)[:, None, None]
    background = np.broadcast_to(rows, (height, width, 3)).copy()
    side = max(4, min(width, height) // 5)
    for index in range(frames):
        frame = background.copy()
        x = int((width - side) * index / max(1, frames - 1))
        frame[height // 2 - side // 2 : height // 2 + side // 2, x : x + side] = (40, 200, 240)
        writer.write(frame)
    writer.release()
    return path
