"""What the tracked spot looks like, learnt from the track itself: a colour model that weighs
the error map's cells before the focus is taken from it, so that a passing person in other
clothes, or a patch of background, is not followed for the error it makes.

The model is the discriminative colour histogram of classic online trackers (Collins, Liu and
Leordeanu, "Online selection of discriminative tracking features", 2005): the colours of the cell
the track takes its measurements from, against the colours of the whole view, each a running
average. A cell's weight is how much more of the track's colours it holds than the view does on
average: a cell of the target's shirt weighs more than one, a wall or another person's shirt
less. Nothing here reads a label or the twin's truth; it learns only from the measurements the
Kalman track accepted (`TargetFilter`), so it follows whatever the track follows.

Colours are hue and saturation bins, and value bins for the greys, where hue means nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch


@dataclass(frozen=True)
class AppearanceConfig:
    hue_bins: int = 12
    saturation_bins: int = 3
    #: Pixels below this saturation (of 255) are grey: binned by their value instead.
    grey_saturation: int = 40
    grey_bins: int = 4
    #: The running averages' weight on the newest frame (the track's cell; the whole view).
    learning_rate: float = 0.05
    #: Accepted measurements before the model weighs any cell: a first track is often on the
    #: first frames' errors, and a model of a few frames would hold it there.
    warmup: int = 30
    #: A cell's weight is its colour score to this power, clipped to [1 / clip, clip]: the
    #: score is 1 for a cell with the view's own colours.
    strength: float = 1.0
    clip: float = 4.0
    #: The weight on the colours learnt during the warm-up, kept from then on, in the track's
    #: colours the cells are weighed by (the rest is the running average): a track that drifts
    #: onto another person is not followed by its model within a second. 0: the running
    #: average alone, the default before (docs/control.md, "Keeping the track's first colours").
    anchor: float = 0.5
    #: A focus on a cell weighing less than this is not a measurement (the track does not take
    #: it, nor learn from it): a person in other clothes passing, or crossing, the target is not
    #: followed however much they err. 0: every focus is one, the default (measured not to
    #: help: docs/control.md, "Keeping the track's first colours").
    measurement_floor: float = 0.0
    #: The floor holds while the track is lost too (its restart needs a cell of the track's
    #: colours); False: a lost track restarts on any focus, as without the floor.
    floor_while_lost: bool = True

    def __post_init__(self) -> None:
        if min(self.hue_bins, self.saturation_bins, self.grey_bins) < 1:
            raise ValueError("every kind of colour bin needs at least one bin")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate is a weight in (0, 1], got {self.learning_rate}")
        if self.clip < 1.0:
            raise ValueError(f"clip bounds the weight to [1 / clip, clip], at least 1, got {self.clip}")
        if not 0.0 <= self.anchor <= 1.0:
            raise ValueError(f"anchor is a weight in [0, 1], got {self.anchor}")
        if not 0.0 <= self.measurement_floor <= self.clip:
            raise ValueError(f"measurement_floor is a weight in [0, clip], got {self.measurement_floor}")

    @property
    def identity(self) -> str:
        """What an evaluation's record names for this model: "appearance/anchor0.5" by default,
        "appearance" without the anchor (as first recorded); a floor adds "/floor1", or
        "/floor1kept" when it holds only while the track is kept."""
        anchor = f"/anchor{self.anchor:g}" if self.anchor > 0.0 else ""
        if self.measurement_floor <= 0.0:
            return f"appearance{anchor}"
        return f"appearance{anchor}/floor{self.measurement_floor:g}{'' if self.floor_while_lost else 'kept'}"

    @property
    def bins(self) -> int:
        return self.hue_bins * self.saturation_bins + self.grey_bins


class AppearanceModel:
    """The track's colours and the view's, updated from accepted measurements."""

    def __init__(self, rows: int, cols: int, config: AppearanceConfig | None = None) -> None:
        self.rows, self.cols = rows, cols
        self.config = config or AppearanceConfig()
        self._grid: np.ndarray | None = None  # each pixel's first bin in the flat (cell, bin) count
        self.reset()

    def reset(self) -> None:
        self.target: np.ndarray | None = None  # the track's colour histogram (sums to 1)
        self.view: np.ndarray | None = None  # the whole view's
        self.learnt = 0
        self.anchored: np.ndarray | None = None  # the track's colours at the end of the warm-up
        #: This frame's cell histograms (rows * cols, bins) and their average, the view's.
        self._seen: tuple[np.ndarray, np.ndarray] | None = None

    def see(self, image: np.ndarray) -> None:
        """This frame's colours, cell by cell (an RGB image, the grid the error map is on)."""
        cells = self._cell_histograms(image)
        self._seen = cells, cells.mean(axis=0)

    def weights(self) -> torch.Tensor | None:
        """Each cell's weight for the focus (rows x cols), or None while the model is still
        warming up (then the error map is taken as it is)."""
        c = self.config
        if self._seen is None or self.target is None or self.view is None or self.learnt < c.warmup:
            return None
        cells, frame = self._seen
        target = self.target
        if c.anchor > 0.0 and self.anchored is not None:
            target = c.anchor * self.anchored + (1 - c.anchor) * target
        ratio = target / (self.view + 1e-3)
        scores = cells @ ratio
        frame_score = float(frame @ ratio)  # a cell with the view's colours
        weights = np.clip((scores / (frame_score + 1e-12)) ** c.strength, 1.0 / c.clip, c.clip)
        return torch.from_numpy(weights.reshape(self.rows, self.cols).astype(np.float32))

    def refuses(self, cell: tuple[int, int], track_lost: bool = False) -> bool:
        """Whether a focus on `cell` is not to be a measurement: it weighs less than
        `measurement_floor` (never while the model warms up; while the track is lost only if
        `floor_while_lost`)."""
        c = self.config
        if c.measurement_floor <= 0.0 or (track_lost and not c.floor_while_lost):
            return False
        weights = self.weights()
        return weights is not None and float(weights[cell]) < c.measurement_floor

    def learn(self, cell: tuple[int, int]) -> None:
        """The track accepted this frame's measurement in `cell` (row, column): its colours are
        the target's."""
        if self._seen is None:
            return
        cells, everywhere = self._seen
        rate = self.config.learning_rate
        here = cells[cell[0] * self.cols + cell[1]]
        if self.target is None or self.view is None:
            self.target, self.view = here.copy(), everywhere.copy()
        else:
            self.target = (1 - rate) * self.target + rate * here
            self.view = (1 - rate) * self.view + rate * everywhere
        self.learnt += 1
        if self.learnt == self.config.warmup:
            self.anchored = self.target.copy()

    def _cell_histograms(self, image: np.ndarray) -> np.ndarray:
        c = self.config
        height, width = image.shape[:2]
        hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV)
        hue, saturation, value = (hsv[..., i].astype(np.int32) for i in range(3))
        colour = (hue * c.hue_bins // 180) * c.saturation_bins + (saturation * c.saturation_bins // 256)
        grey = c.hue_bins * c.saturation_bins + value * c.grey_bins // 256
        bins = np.where(saturation < c.grey_saturation, grey, colour)
        counts = np.bincount((self._cell_grid(height, width) + bins).ravel(),
                             minlength=self.rows * self.cols * c.bins)
        counts = counts.reshape(self.rows * self.cols, c.bins).astype(np.float64)
        return counts / counts.sum(axis=1, keepdims=True)

    def _cell_grid(self, height: int, width: int) -> np.ndarray:
        """Each pixel's cell times the bins per cell: where its cell's counts begin. The same
        for every frame of a camera, so made once (again only if the image size changes)."""
        if self._grid is None or self._grid.shape != (height, width):
            rows = np.minimum(np.arange(height) * self.rows // height, self.rows - 1)
            cols = np.minimum(np.arange(width) * self.cols // width, self.cols - 1)
            self._grid = (rows[:, None] * self.cols + cols[None, :]) * self.config.bins
        return self._grid
