"""Which label-free error signal puts the focus point on the person while the robot drives: the
shipped per-cell LSTM predictor (at its learning rate, at ten times it, and residual:
`PredictorConfig.residual`), plain frame difference, and a candidate predictor that sees each
cell's neighbours and the robot's own turn (`EgoConvPredictor`, below), on EfficientNet-Lite0's
ImageNet features (no label of the twin) at its last stage (320 x 7 x 7, what the agent uses)
and at its stride-16 stage (112 x 14 x 14), and, for reference, on the twin-pretrained B0
(supervised by the twin's person masks; `ease pretrain`'s file, `--b0-weights`).

Three room episodes (seeds 500-502, the person starting within +-34 degrees), the robot driving
random primitives held 5 to 30 frames; each predictor learns online over the three episodes
twice and is scored on the second pass, on frames after the first 60 with the person in view:
how often the argmax cell of the error map lies on the person's box (`on_person`, against
`chance`, the share of cells the box covers), and how often the agent's Kalman-filtered focus
point (`TargetFilter`, what the focus steering follows) lies within half a cell of the box's
columns (`filtered`). The twin's boxes score; nothing learns from them. The robot's turn per
frame is its yaw change (in the twin its pose; on the robot wheel odometry gives the same).

    .venv/bin/python benchmarks/measure_focus_signals.py [--quick]

Writes benchmarks/results/focus_signals.json.
"""

from __future__ import annotations

import argparse
import math
import random
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from common import finish
from measure_focus import TWIN_PRETRAINED, drive_at_random, twin_pretrained_encoder

from ease_agent.control.target_filter import TargetFilter
from ease_agent.perception.encoder import LITE0, STRIDE_16, EncoderConfig, FeatureEncoder
from ease_agent.perception.error_map import attention
from ease_agent.perception.predictor import EventPredictor, PredictorConfig
from robot_core.description import D435_HFOV_DEG
from sim_twin.world import TwinWorld, WorldConfig

SIZE, WARM_UP = 224, 60


@dataclass
class Episode:
    features: dict[str, torch.Tensor]  # feature map name -> frames x C x H x W
    boxes: list[tuple[float, float, float, float] | None]  # the person's box when in view
    turns: list[float]  # yaw change since the previous frame, rad (left positive)


#: Feature maps of one frame by name, from one or more encoders.
Maps = Callable[[np.ndarray], dict[str, torch.Tensor]]


def collect(maps: Maps, seeds: list[int], steps: int, scenario: str = "room") -> list[Episode]:
    rng = random.Random(5)
    episodes = []
    for seed in seeds:
        world = TwinWorld(WorldConfig(scenario=scenario, seed=seed, width=SIZE, height=SIZE,
                                      target_bearing=(-0.6, 0.6)))
        features: dict[str, list[torch.Tensor]] = {}
        boxes, turns, yaw = [], [], world.robot.pose()[2]
        for _ in drive_at_random(world, rng, steps):
            image = world.render()
            for name, feature_map in maps(image).items():
                features.setdefault(name, []).append(feature_map)
            truth, new_yaw = world.truth(), world.robot.pose()[2]
            boxes.append(truth.box if truth.box is not None and truth.in_view else None)
            turns.append(math.atan2(math.sin(new_yaw - yaw), math.cos(new_yaw - yaw)))
            yaw = new_yaw
        world.close()
        episodes.append(Episode({name: torch.stack(f) for name, f in features.items()}, boxes, turns))
    return episodes


class EgoConvPredictor(torch.nn.Module):
    """A candidate: the next feature map as the current one plus a 3 x 3 convolution over it and
    the frame's turn (so a cell sees what its neighbours hold and which way the robot turns: the
    background's shift is then predictable, a person's motion is not). Starts as "no change"."""

    def __init__(self, channels: int = 320) -> None:
        super().__init__()
        self.conv = torch.nn.Conv2d(channels + 1, channels, 3, padding=1)
        torch.nn.init.zeros_(self.conv.weight)
        torch.nn.init.zeros_(self.conv.bias)

    def forward(self, features: torch.Tensor, turn: float) -> torch.Tensor:
        turn_map = torch.full((1, *features.shape[1:]), turn * 30.0)  # rad/s: order 1
        return features + self.conv(torch.cat([features, turn_map])[None])[0]


class Signal:
    """An error map per frame from (previous features, current features, the frame's turn); it
    may learn as it goes. `reset` starts a new episode (what was learnt stays)."""

    def error(self, previous: torch.Tensor, current: torch.Tensor, turn: float) -> torch.Tensor:
        raise NotImplementedError

    def reset(self) -> None:
        pass


def turn_warp(features: torch.Tensor, turn: float) -> torch.Tensor:
    """`features` (C x H x W) moved to where the camera sees them after the robot turned `turn`
    rad (left positive): through the pinhole each column is resampled, bilinearly, from the
    angle it held before the turn. (A candidate efference copy; measured: the resampling's blur
    costs more error than the turn's shift of a quarter cell a frame, `frame_difference (the turn
    taken out)`.)"""
    _, height, width = features.shape
    half_tan = math.tan(math.radians(D435_HFOV_DEG) / 2)
    angle = torch.atan(((torch.arange(width) + 0.5) / width * 2 - 1) * half_tan)
    source = torch.tan((angle - turn).clamp(-1.5, 1.5)) / half_tan
    rows = (torch.arange(height) + 0.5) / height * 2 - 1
    grid = torch.stack(torch.broadcast_tensors(source[None, :], rows[:, None]), dim=-1)[None]
    return torch.nn.functional.grid_sample(features[None], grid, padding_mode="border",
                                           align_corners=False)[0]


class CellLstm(Signal):
    """The per-cell LSTM predictor (`EventPredictor`)."""

    def __init__(self, channels: int, learning_rate: float = PredictorConfig.learning_rate,
                 residual: bool = False) -> None:
        config = PredictorConfig(channels=channels, hidden=channels, learning_rate=learning_rate,
                                 residual=residual)
        self.predictor, self.fresh = EventPredictor(config), True

    def error(self, previous: torch.Tensor, current: torch.Tensor, turn: float) -> torch.Tensor:
        if self.fresh:  # an episode's first frame: the predictor has predicted nothing yet
            self.predictor.step(previous)
            self.fresh = False
        step = self.predictor.step(current)
        assert step is not None
        return step.cell_error

    def reset(self) -> None:
        self.predictor.reset()
        self.fresh = True


class FrameDifference(Signal):
    def __init__(self, ego_turn: bool = False) -> None:
        self.ego_turn = ego_turn

    def error(self, previous: torch.Tensor, current: torch.Tensor, turn: float) -> torch.Tensor:
        if self.ego_turn:
            previous = turn_warp(previous, turn)
        return ((current - previous) ** 2).sum(dim=0)


class EgoConv(Signal):
    def __init__(self, channels: int, learning_rate: float = 1e-3) -> None:
        torch.manual_seed(0)
        self.model = EgoConvPredictor(channels)
        self.optimiser = torch.optim.Adam(self.model.parameters(), lr=learning_rate)

    def error(self, previous: torch.Tensor, current: torch.Tensor, turn: float) -> torch.Tensor:
        squared = (self.model(previous, turn) - current) ** 2
        self.optimiser.zero_grad(set_to_none=True)
        squared.sum().backward()
        self.optimiser.step()
        return squared.detach().sum(dim=0)


class Smoothed(Signal):
    """Another signal's error map, normalised by its mean and averaged over the last frames."""

    def __init__(self, inner: Signal, keep: float = 0.7) -> None:
        self.inner, self.keep, self.map = inner, keep, None

    def error(self, previous: torch.Tensor, current: torch.Tensor, turn: float) -> torch.Tensor:
        error = self.inner.error(previous, current, turn)
        error = error / (error.mean() + 1e-12)
        self.map = error if self.map is None else self.keep * self.map + (1 - self.keep) * error
        return self.map

    def reset(self) -> None:
        self.inner.reset()
        self.map = None


#: Each built for a map of this many channels.
SIGNALS: dict[str, Callable[[int], Signal]] = {
    "cell_lstm (shipped, lr 1e-4)": CellLstm, "cell_lstm (lr 1e-3)": lambda c: CellLstm(c, 1e-3),
    "cell_lstm (residual, lr 1e-4)": lambda c: CellLstm(c, residual=True),
    "cell_lstm (residual, lr 1e-4), smoothed": lambda c: Smoothed(CellLstm(c, residual=True)),
    "frame_difference": lambda c: FrameDifference(),
    "frame_difference (the turn taken out)": lambda c: FrameDifference(ego_turn=True),
    "frame_difference, smoothed": lambda c: Smoothed(FrameDifference()), "ego_conv": EgoConv,
    "ego_conv_smoothed": lambda c: Smoothed(EgoConv(c))}


def on_person(cell: tuple[int, int], box: tuple[float, float, float, float], grid: int) -> tuple[bool, float]:
    """Whether the cell of a grid x grid map overlaps the box, and the share of cells that do."""
    x0, y0, x1, y1 = box
    size = SIZE / grid
    rows = [r for r in range(grid) if size * r < y1 and size * (r + 1) > y0]
    cols = [c for c in range(grid) if size * c < x1 and size * (c + 1) > x0]
    return cell[0] in rows and cell[1] in cols, len(rows) * len(cols) / grid**2


def score(make: Callable[[int], Signal], episodes: list[Episode], name: str, passes: int) -> dict[str, float]:
    channels, grid = episodes[0].features[name].shape[1:3]
    signal, half_cell = make(channels), SIZE / grid / 2
    for number in range(passes):
        hits, filtered, chance, frames = 0, 0, 0.0, 0
        for episode in episodes:
            signal.reset()
            focus = TargetFilter(SIZE, SIZE)
            features = episode.features[name]
            for t in range(1, len(features)):
                error = signal.error(features[t - 1], features[t], episode.turns[t])
                seen = attention(error, SIZE, SIZE)
                x, _ = focus.update(seen.point, seen.alpha)
                box = episode.boxes[t]
                if number < passes - 1 or t < WARM_UP or box is None:
                    continue
                hit, share = on_person(seen.cell, box, grid)
                hits, chance, frames = hits + hit, chance + share, frames + 1
                filtered += box[0] - half_cell <= x <= box[2] + half_cell
    return {"on_person": round(hits / frames, 3), "filtered": round(filtered / frames, 3),
            "chance": round(chance / frames, 3), "frames": frames}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one short episode, nothing written")
    parser.add_argument("--b0-weights",
                        help=f"the twin-pretrained B0 (ease pretrain; default {TWIN_PRETRAINED})")
    parser.add_argument("--scenario", default="room",
                        help="the twin's scenario (results/focus_signals-SCENARIO.json unless room)")
    parser.add_argument("--signals", help="only the signals whose names contain this text")
    parser.add_argument("--shipped-only", action="store_true",
                        help="only the shipped map (Lite0's stride-16 stage), no twin-pretrained B0")
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds, steps = ([500], 120) if args.quick else ([500, 501, 502], 400)
    lite0 = FeatureEncoder(EncoderConfig(weights="imagenet", architecture=LITE0, attended=STRIDE_16))
    b0 = None if args.shipped_only else FeatureEncoder(
        EncoderConfig(weights=twin_pretrained_encoder(args.b0_weights)))

    def maps(image: np.ndarray) -> dict[str, torch.Tensor]:
        last, finer = lite0.encode_stages(image)
        assert finer is not None
        found = {"lite0_imagenet (stride 16, 112 x 14 x 14)": finer[0]}
        if b0 is not None:
            found["lite0_imagenet (last stage, 320 x 7 x 7)"] = last[0]
            found["b0_twin_pretrained (supervised, 320 x 7 x 7)"] = b0.encode(image)[0]
        return found

    episodes = collect(maps, seeds, steps, args.scenario)
    chosen = {signal: make for signal, make in SIGNALS.items()
              if args.signals is None or args.signals in signal}
    record: dict[str, object] = {name: {signal: score(make, episodes, name, passes=2)
                                        for signal, make in chosen.items()} for name in episodes[0].features}
    record["episodes"] = {"scenario": args.scenario, "seeds": seeds, "steps": steps}
    name = "focus_signals" if args.scenario == "room" else f"focus_signals-{args.scenario}"
    finish(name, record, quick=args.quick)


if __name__ == "__main__":
    main()
