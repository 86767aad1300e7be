"""Pretraining the encoder in the twin: the stand-in for ImageNet weights on a machine that
cannot download them.

The paper's encoder is an ImageNet-pretrained EfficientNet-B0, frozen. A randomly initialised
one says where a person is only through motion against a still background (docs/control.md), so
a policy on it cannot learn to follow a person while the camera turns. Here the same network is
trained once on labelled twin renders to say, for each cell of its 7 x 7 feature grid, how much
of it shows a person (the twin's segmentation mask is the label); then it is frozen like the
paper's. EASE's own learning (the event predictor and the policy with the intrinsic reward)
stays label-free: labels touch only this one-off pretraining, as ImageNet's labels touch the
paper's encoder.

The result is a state-dict file in torchvision's layout (`features.*`), the same thing an
ImageNet file would be, so `EncoderConfig(weights=PATH)` loads either.
"""

from __future__ import annotations

import logging
import math
import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
import torchvision

from ease_agent.optim import adam
from ease_agent.perception.encoder import IMAGENET_MEAN, IMAGENET_STD
from firmware_bridge.bus.topics import FRAME_S
from sim_twin.task.primitives import PRIMITIVES

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PretrainConfig:
    scenarios: tuple[str, ...] = ("room", "city", "urban", "office")
    episodes: int = 64  # what the documented encoder was trained on (docs/control.md)
    frames_per_episode: int = 60  # labelled frames kept from each episode
    frame_stride: int = 3  # camera frames between kept ones (neighbours are near copies)
    held_out: float = 0.15  # share of episodes kept for validation
    epochs: int = 3
    batch: int = 32
    learning_rate: float = 1e-3
    #: The first blocks keep their seeded random weights: generic filters that do not need
    #: training, and the costliest part of a backward pass at full resolution.
    frozen_blocks: int = 2
    #: The person's start bearing range (rad): wide, so it is often at the edge or out of view.
    target_bearing: tuple[float, float] = (-1.2, 1.2)
    input_size: int = 224
    seed: int = 0


@dataclass
class LabelledFrames:
    images: np.ndarray  # N x S x S x 3 uint8
    occupancy: np.ndarray  # N x G x G float32 (G = 7 at 224): share of each cell showing a person
    episode: np.ndarray  # N: the episode each frame came from (the split is by episode)


@dataclass(frozen=True)
class PretrainScore:
    """Held-out figures: how well the encoder says whether and where a person is."""

    frames: int
    loss: float
    presence_accuracy: float  # person in view or not, per frame
    side_accuracy: float  # left or right half, frames with a person in view
    column_accuracy: float  # the person's column within one cell, frames with a person in view


Progress = Callable[[str, int, int], None]  # (stage, done, total)


def grid_size(input_size: int) -> int:
    """The encoder's feature grid for an input size (stride 32: 7 for 224)."""
    return math.ceil(input_size / 32)


def _occupancy(mask: np.ndarray, grid: int) -> np.ndarray:
    return cv2.resize(mask.astype(np.float32), (grid, grid), interpolation=cv2.INTER_AREA)


def render_frames(config: PretrainConfig, progress: Progress | None = None) -> LabelledFrames:
    """Labelled frames from seeded twin episodes, the robot driving random primitives (each held
    for 5 to 30 frames, so the camera turns and moves as it does under a policy)."""
    from sim_twin.world import TwinWorld, WorldConfig  # the twin only where frames are made

    rng = random.Random(config.seed)
    size = config.input_size
    images, occupancy, episodes = [], [], []
    for episode in range(config.episodes):
        scenario = config.scenarios[episode % len(config.scenarios)]
        world = TwinWorld(WorldConfig(scenario=scenario, seed=config.seed * 100_000 + episode, width=size,
                                      height=size, target_bearing=config.target_bearing))
        try:
            held = 0
            for frame in range(config.frames_per_episode * config.frame_stride):
                if held == 0:
                    primitive, held = rng.choice(PRIMITIVES), rng.randint(5, 30)
                    world.robot.drive(primitive.linear, primitive.angular)
                held -= 1
                world.step(FRAME_S)
                if frame % config.frame_stride == config.frame_stride - 1:
                    image, mask = world.render_labelled()
                    images.append(image)
                    occupancy.append(_occupancy(mask, grid_size(size)))
                    episodes.append(episode)
        finally:
            world.close()
        if progress:
            progress("render", episode + 1, config.episodes)
    return LabelledFrames(np.stack(images), np.stack(occupancy), np.asarray(episodes))


def _normalise(images: np.ndarray, flip: np.ndarray | None = None) -> torch.Tensor:
    batch = images if flip is None else np.where(flip[:, None, None, None], images[:, :, ::-1], images)
    tensor = torch.from_numpy((batch.astype(np.float32) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD)
    return tensor.permute(0, 3, 1, 2).contiguous(memory_format=torch.channels_last)


def _target(occupancy: np.ndarray, flip: np.ndarray | None = None) -> torch.Tensor:
    grid = occupancy if flip is None else np.where(flip[:, None, None], occupancy[:, :, ::-1], occupancy)
    # A person is thin: a cell that is a quarter person is "a person here".
    return torch.from_numpy(np.clip(grid * 4.0, 0.0, 1.0).astype(np.float32)).unsqueeze(1)


class PersonEncoder(torch.nn.Module):
    """EfficientNet-B0 `features[:8]` (the agent's encoder) and a 1 x 1 convolution that reads
    "person here" from each cell; only the encoder is kept."""

    def __init__(self, seed: int) -> None:
        super().__init__()
        torch.manual_seed(seed)
        self.features = torchvision.models.efficientnet_b0(weights=None).features
        self.head = torch.nn.Conv2d(320, 1, kernel_size=1)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.features[:8](images))


def _score(model: PersonEncoder, frames: LabelledFrames, index: np.ndarray, batch: int) -> PretrainScore:
    model.eval()
    logits, losses = [], []
    with torch.inference_mode():
        for start in range(0, len(index), batch):
            chosen = index[start:start + batch]
            out = model(_normalise(frames.images[chosen]))
            losses.append(float(_loss(out, _target(frames.occupancy[chosen]))) * len(chosen))
            logits.append(out[:, 0].numpy())
    predicted = 1.0 / (1.0 + np.exp(-np.concatenate(logits)))
    truth = frames.occupancy[index]
    present = truth.sum(axis=(1, 2)) > 0.05
    said_present = predicted.max(axis=(1, 2)) > 0.5
    middle = truth.shape[-1] // 2
    true_column = truth.sum(axis=1).argmax(axis=1)
    said_column = predicted.sum(axis=1).argmax(axis=1)
    side = (true_column - middle) * (said_column - middle) > 0
    centred = true_column == middle  # a centred person has no side
    return PretrainScore(
        frames=len(index), loss=sum(losses) / len(index),
        presence_accuracy=float(np.mean(present == said_present)),
        side_accuracy=float(np.mean(side[present & ~centred])) if np.any(present & ~centred) else math.nan,
        column_accuracy=float(np.mean(np.abs(true_column - said_column)[present] <= 1)) if present.any()
        else math.nan)


def _loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    # Few cells show a person: weigh them up so "nobody anywhere" is not the easy answer.
    return torch.nn.functional.binary_cross_entropy_with_logits(
        logits, target, pos_weight=torch.tensor(5.0))


def split(frames: LabelledFrames, held_out: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices for training and validation, whole episodes on either side."""
    episodes = np.unique(frames.episode)
    count = max(1, round(len(episodes) * held_out)) if len(episodes) > 1 else 0
    validation = np.random.default_rng(seed).choice(episodes, size=count, replace=False)
    held = np.isin(frames.episode, validation)
    return np.flatnonzero(~held), np.flatnonzero(held)


def pretrain(frames: LabelledFrames, config: PretrainConfig, progress: Progress | None = None,
             ) -> tuple[dict[str, torch.Tensor], PretrainScore, PretrainScore]:
    """Train the encoder on `frames`; returns its state dict (torchvision's `features.*` keys)
    and its score on the held-out episodes before and after."""
    train_index, validation_index = split(frames, config.held_out, config.seed)
    if len(validation_index) == 0:
        validation_index = train_index
    model = PersonEncoder(config.seed).to(memory_format=torch.channels_last)
    for block in model.features[:config.frozen_blocks]:
        block.requires_grad_(False)
    before = _score(model, frames, validation_index, config.batch)
    trainable = [p for p in model.parameters() if p.requires_grad]
    optimiser = adam(trainable, config.learning_rate, weight_decay=1e-4, decoupled=True)
    batches_per_epoch = math.ceil(len(train_index) / config.batch)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, config.learning_rate,
                                                   total_steps=config.epochs * batches_per_epoch)
    rng = np.random.default_rng(config.seed)
    done = 0
    for _ in range(config.epochs):
        model.train()
        order = rng.permutation(train_index)
        for start in range(0, len(order), config.batch):
            chosen = order[start:start + config.batch]
            if len(chosen) < 2:  # batch norm needs two samples
                continue
            flip = rng.random(len(chosen)) < 0.5  # mirror images and labels alike
            logits = model(_normalise(frames.images[chosen], flip))
            loss = _loss(logits, _target(frames.occupancy[chosen], flip))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            done += 1
            if progress:
                progress("train", done, config.epochs * batches_per_epoch)
    after = _score(model, frames, validation_index, config.batch)
    log.info("pretraining: held-out side accuracy %.2f -> %.2f", before.side_accuracy, after.side_accuracy)
    state = {f"features.{k}": v.detach().clone() for k, v in model.features.state_dict().items()}
    return state, before, after


def save_weights(path: Path, state: dict[str, torch.Tensor]) -> None:
    """Write the encoder's state dict (atomically: never half a file under the real name)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(path.suffix + ".partial")
    torch.save(state, temporary)
    temporary.replace(path)
