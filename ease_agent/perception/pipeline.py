"""`Perception`: what the runtime calls once per frame. Image in; L_E, alpha, u_t, a boundary
if one was confirmed, and the closed segment's keyframe if one closed, out. Works on frames
from the bus or from a recorded video alike."""

from __future__ import annotations

import copy
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import torch

from ease_agent.perception.boundaries import Boundary, BoundaryDetector, DetectorConfig
from ease_agent.perception.encoder import EncoderConfig, FeatureEncoder
from ease_agent.perception.error_map import DEFAULT_TAU, Attention, attention
from ease_agent.perception.predictor import EventPredictor, PredictorConfig
from ease_agent.perception.summary import KeyframeSummary, Summariser


@dataclass(frozen=True)
class PerceptionConfig:
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    predictor: PredictorConfig = field(default_factory=PredictorConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    tau: float = DEFAULT_TAU
    learn: bool = True


#: Attention before the predictor has made its first prediction: no cell stands out.
UNIFORM_ALPHA = torch.full((7, 7), 1 / 49)


@dataclass(frozen=True)
class PerceptionResult:
    frame: int
    features: torch.Tensor  # 320 x 7 x 7, for the policy
    error: float | None  # L_E; None on the first frame
    cell_error: torch.Tensor | None  # 7 x 7 squared error per grid cell
    attention: Attention | None
    boundary: Boundary | None
    keyframe: KeyframeSummary | None

    @property
    def alpha(self) -> torch.Tensor:
        """The attention for the policy: alpha, or uniform on the first frame of a stream."""
        return self.attention.alpha if self.attention is not None else UNIFORM_ALPHA


class Perception:
    def __init__(self, config: PerceptionConfig | None = None) -> None:
        self.config = config or PerceptionConfig()
        self.encoder = FeatureEncoder(self.config.encoder)
        self.predictor = EventPredictor(self.config.predictor)
        self.detector = BoundaryDetector(self.config.detector)
        self.summariser = Summariser()
        self.frame = -1

    def stream(self) -> Perception:
        """Perception of another stream of frames (a second training environment): the same
        encoder and predictor weights, learning together, with its own sequence, boundary
        detector and open segment."""
        other = copy.copy(self)
        other.predictor = self.predictor.stream()
        other.reset()
        return other

    def reset(self) -> None:
        """Start a new stream: forget the sequence, the detector's window and the open segment;
        keep what the models learnt."""
        self.predictor.reset()
        self.detector = BoundaryDetector(self.config.detector)
        self.summariser = Summariser()
        self.frame = -1

    def finish(self) -> KeyframeSummary | None:
        """The stream ended: the keyframe of the segment still open (each segment has one)."""
        return self.summariser.close_segment(self.frame + 1)

    def calibrate(self, frames: Iterable[np.ndarray]) -> int:
        """For random encoder weights: re-estimate batch-norm statistics on frames like these."""
        return self.encoder.recalibrate_batchnorm(frames)

    def step(self, image: np.ndarray, stamp_ns: int = 0) -> PerceptionResult:
        height, width = image.shape[:2]
        return self.step_features(self.encoder.encode(image)[0], (width, height), image, stamp_ns)

    def step_features(self, features: torch.Tensor, size: tuple[int, int], image: np.ndarray | None = None,
                      stamp_ns: int = 0, attended: torch.Tensor | None = None) -> PerceptionResult:
        """The same for a frame already encoded elsewhere (a training environment's own process
        runs the frozen encoder): `size` is the frame's (width, height), for u_t in pixels.
        Without the image there are boundaries but no keyframes. `attended`: the feature map the
        predictor learns on and the attention comes from, when it is not `features` (an earlier,
        finer stage of the encoder: `benchmarks/measure_focus_signals.py`)."""
        self.frame += 1
        scored = self.predictor.step(features if attended is None else attended, learn=self.config.learn)
        if scored is None:
            return PerceptionResult(self.frame, features, None, None, None, None, None)
        width, height = size
        focus = attention(scored.cell_error, width, height, self.config.tau)
        boundary = self.detector.update(scored.total_error, self.frame)
        keyframe = None
        if image is not None:
            keyframe = self.summariser.close_segment(boundary.frame) if boundary else None
            self.summariser.observe(self.frame, stamp_ns, scored.total_error, image)
        return PerceptionResult(self.frame, features, scored.total_error, scored.cell_error, focus, boundary,
                                keyframe)
