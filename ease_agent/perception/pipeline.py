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
from ease_agent.perception.encoder import ATTENDED_SHAPES, STRIDE_16, EncoderConfig, FeatureEncoder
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

    @classmethod
    def for_encoder(cls, encoder: EncoderConfig) -> PerceptionConfig:
        """The predictor sized to the stage the encoder attends. On Lite0's stride-16 stage it
        predicts the change (`residual`): from its first frame its error is where the features
        moved, where a map-predicting one took over a thousand frames to learn its way there
        (`benchmarks/measure_lite0_focus_steering.py`)."""
        channels = ATTENDED_SHAPES[encoder.attended][0]
        if encoder.attended == STRIDE_16:
            predictor = PredictorConfig(channels=channels, hidden=channels, residual=True)
            return cls(encoder=encoder, predictor=predictor)
        return cls(encoder=encoder)

    def __post_init__(self) -> None:
        channels = ATTENDED_SHAPES[self.encoder.attended][0]
        if self.predictor.channels != channels:
            raise ValueError(f"the predictor reads the {self.encoder.attended} stage's {channels} channels, "
                             f"not {self.predictor.channels}")


#: The policy's attention grid (the Q-network takes alpha at the 7 x 7 of its features).
POLICY_GRID = 7
#: Attention before the predictor has made its first prediction: no cell stands out.
UNIFORM_ALPHA = torch.full((POLICY_GRID, POLICY_GRID), 1 / POLICY_GRID**2)


def on_policy_grid(alpha: torch.Tensor) -> torch.Tensor:
    """alpha summed into the policy's 7 x 7 cells (a finer stage's 14 x 14 in 2 x 2 blocks), so
    it stays a distribution over the same image regions as the features beside it."""
    rows, cols = alpha.shape
    if (rows, cols) == (POLICY_GRID, POLICY_GRID):
        return alpha
    if rows % POLICY_GRID or cols % POLICY_GRID:
        raise ValueError(f"a {rows} x {cols} attention does not pool onto the policy's "
                         f"{POLICY_GRID} x {POLICY_GRID}")
    blocks = alpha.reshape(POLICY_GRID, rows // POLICY_GRID, POLICY_GRID, cols // POLICY_GRID)
    return blocks.sum(dim=(1, 3))


@dataclass(frozen=True)
class PerceptionResult:
    frame: int
    features: torch.Tensor  # 320 x 7 x 7, for the policy
    error: float | None  # L_E; None on the first frame
    cell_error: torch.Tensor | None  # squared error per cell of the attended stage (7 x 7 or 14 x 14)
    attention: Attention | None
    boundary: Boundary | None
    keyframe: KeyframeSummary | None

    @property
    def alpha(self) -> torch.Tensor:
        """The attention for the policy, on its 7 x 7 grid: alpha, or uniform on the first frame
        of a stream. (`attention` keeps the attended stage's own grid, for the focus point.)"""
        return on_policy_grid(self.attention.alpha) if self.attention is not None else UNIFORM_ALPHA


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
        features, attended = self.encoder.encode_stages(image)
        return self.step_features(features[0], (width, height), image, stamp_ns,
                                  attended=None if attended is None else attended[0])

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
