"""OpenCV's default HOG people detector (Dalal & Triggs' linear SVM, shipped with OpenCV 4:
`cv2.HOGDescriptor_getDefaultPeopleDetector()`, no download), tuned for the twin's frames.

OpenCV 5 moved HOG into opencv-contrib, so the project pins opencv-python-headless below 5.

Settings for the 224 x 224 frames, measured on 40 frames each of the room, urban and office:
`upscale` 1.5 first enlarges the frame (the 64 x 128 window's smallest person is 121 px, nearer
than 2.8 m: at 1.0 the person was found in 22 of 40 room frames, at 1.5 in 39 of 40); `padding`
16 lets a window overhang the frame (head or feet cut off); a person seen by a single window
counts (grouping that needed two found 34 of 40; no false detections either way); `win_stride`
8 and `scale` 1.05 (4, or 1.1, cost twice as much, or lost 5 of 40).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

WINDOW_W, WINDOW_H = 64, 128


@dataclass(frozen=True)
class HogConfig:
    win_stride: int = 8  # px between windows on a level
    scale: float = 1.05  # pyramid step (OpenCV's default)
    upscale: float = 1.5  # the frame is enlarged by this first
    padding: int = 16  # px around each level, so windows may overhang the frame
    hit_threshold: float = 0.0  # SVM score of a hit
    group_eps: float = 0.2  # OpenCV's similarity of two boxes

    def __post_init__(self) -> None:
        if self.win_stride < 1 or self.scale <= 1.0 or self.upscale <= 0 or self.padding < 0:
            raise ValueError("win_stride must be at least 1 px, scale above 1, upscale positive, "
                             "padding >= 0")


@dataclass(frozen=True)
class Detection:
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 in frame pixels: the window, margins and all
    score: float  # the best SVM score in its group
    hits: int  # windows grouped into it

    @property
    def centre_x(self) -> float:
        return (self.box[0] + self.box[2]) / 2

    @property
    def height(self) -> float:
        return self.box[3] - self.box[1]


def group(boxes: np.ndarray, scores: np.ndarray, eps: float) -> list[Detection]:
    """Similar hits (x, y, w, h) merged into one detection each, best first, keeping a person seen
    by one window: OpenCV's groupRectangles drops groups of `threshold` or fewer hits (and at 0
    returns the hits ungrouped), so every hit goes in twice and the threshold is 1."""
    rects = [tuple(int(round(v)) for v in box) for box in boxes]
    merged, _ = cv2.groupRectangles(rects * 2, 1, eps)
    centres = boxes[:, :2] + boxes[:, 2:] / 2
    found = []
    for x, y, w, h in np.reshape(merged, (-1, 4)):
        # The hits it stands for: those whose centre lies in it (its score is their best).
        inside = ((centres[:, 0] >= x) & (centres[:, 0] <= x + w)
                  & (centres[:, 1] >= y) & (centres[:, 1] <= y + h))
        best = float(scores[inside].max()) if inside.any() else 0.0
        box = (float(x), float(y), float(x + w), float(y + h))
        found.append(Detection(box, best, max(1, int(inside.sum()))))
    return sorted(found, key=lambda d: -d.score)


class HogPeopleDetector:
    """People in an RGB frame (see the module's docstring)."""

    def __init__(self, config: HogConfig | None = None) -> None:
        self.config = config or HogConfig()
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())

    def detect(self, frame_rgb: np.ndarray) -> list[Detection]:
        """Every person found in the frame, best first."""
        config = self.config
        image = cv2.cvtColor(np.ascontiguousarray(frame_rgb), cv2.COLOR_RGB2BGR)
        if config.upscale != 1.0:
            size = (round(image.shape[1] * config.upscale), round(image.shape[0] * config.upscale))
            image = cv2.resize(image, size, interpolation=cv2.INTER_LINEAR)
        boxes, weights = self._hog.detectMultiScale(
            image, hitThreshold=config.hit_threshold, winStride=(config.win_stride, config.win_stride),
            padding=(config.padding, config.padding), scale=config.scale, groupThreshold=0)
        if len(boxes) == 0:
            return []
        return group(np.asarray(boxes, float) / config.upscale, np.ravel(weights), config.group_eps)
