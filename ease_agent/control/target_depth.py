"""The tracked person's distance from the camera's depth stream (the LoCoBot's D435 gives colour
and depth aligned, 30 fps): how far each cell of the error map's grid is, and a memory of how far
the target was when the track last took a measurement.

Why: in a crowd the error map's strongest cell is often another person, and two people dressed
alike are one colour to the appearance model. A passer-by crossing between the robot and the
target is nearer, often by half (docs/control.md, "The track's row slower than its column"); in
depth that is metres, where in the image it was a row or two. So a focus whose cell is much
nearer or farther than the target was is not the target's, however much it errs; and the memory
outlives the image track's short `lost_after`, so a track restarted after an occlusion starts on
something at the target's distance. The distance also replaces the focus row's coarse reading
(`steering.distance_of`) for the PID. Nothing here reads a label: depth is the robot's own sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

import cv2
import numpy as np
from scipy.ndimage import maximum_filter, minimum_filter

from ease_agent.control.steering import focal_px
from robot_core.description import D435_HEIGHT_M


@dataclass(frozen=True)
class DepthConfig:
    #: A cell's distance is this percentile of its pixels' depths: its nearer surface, the
    #: person's rather than the wall behind the arm that swings through it.
    percentile: float = 5.0
    #: A focus this much nearer or farther than the target was (m) is something else.
    tolerance_m: float = 0.6
    #: How fast the target's distance may change while it is not measured (m/s): the tolerance
    #: grows by this for every frame the memory is not refreshed.
    speed_mps: float = 1.5
    #: The remembered distance is dropped after this long without a measurement (s): then any
    #: focus may start the track again, as without depth.
    forget_after_s: float = 3.0
    #: Weight of each new measurement in the remembered distance (an exponential average: one
    #: cell's percentile jumps when an arm leaves it).
    learning_rate: float = 0.3
    #: A focus is read as the nearest cell within this many cells of it (1: its 3 x 3): the error
    #: map's peak is often beside the person, on the wall their motion uncovers (measured in the
    #: twin's hard scene: a focus inside the person's box on a cell without a pixel of them).
    reach_cells: int = 1
    #: Measurements the memory takes before it judges anything: a track's first focus is often
    #: on a wall (the view's strongest error before the person has moved), and a memory of the
    #: wall's distance would refuse the person.
    confirm_after: int = 10
    #: What the target's distance judges. "steer" (the default): nothing, every focus is taken
    #: as without depth and the depth only steers (`steer`) and keeps the focus off the floor
    #: and the empty view (measured best on the headline's 100 sessions: docs/control.md, "The
    #: camera's depth"). "refuse": a focus of another distance is no measurement (the track
    #: coasts). "prefer": the focus is the strongest cell at the target's distance, the cells of
    #: other distances counting as erring no more than it (`controller.focus_within`).
    mode: Literal["steer", "refuse", "prefer"] = "steer"
    #: The focus PID keeps the distance the depth says instead of the one the focus row says.
    steer: bool = True
    #: Once confirmed, the memory learns only from measurements at the target's distance (within
    #: the tolerance): one on the wall behind is taken by the track (mode "steer" refuses
    #: nothing) but does not move the distance the PID keeps. Off: it learns from every one.
    learn_only_near: bool = False
    #: Which cells are at the target's distance (what modes "prefer" and "refuse" judge by):
    #: False, every cell within the tolerance of the remembered distance; True, only those of the
    #: surface the track is on (`depth_surfaces`: pixels joined where the depth is continuous,
    #: within the tolerance and one `reach_cells` of the track's point), so a box or a table at
    #: the person's distance beside them is not the target's. Without such a surface near the
    #: track (an occlusion, a lost track) every cell at the distance is, as with False.
    connected: bool = False
    #: Neighbouring pixels whose depths differ by this much or more (m) lie on two surfaces: a
    #: person's outline against the wall behind, a passer-by's against the target.
    surface_step_m: float = 0.15
    #: How far (m) from the remembered distance the track's surface may be (widening as
    #: `tolerance_m` does); None: `tolerance_m`. A surface's distance is the mean of its pixels,
    #: the person's own, so it can be judged closer than a cell's: with 0.6 m a wall half a metre
    #: behind the person was taken for them (urban seed 13), and the memory then followed it.
    surface_tolerance_m: float | None = None
    #: Depths at or below this (m) are no reading: the D435 gives 0 where it has none.
    min_valid_m: float = 0.1
    #: A pixel within this share of the floor's depth at its row (the level camera at
    #: `camera_height_m` sees the floor at z = height x focal / rows below the centre) is the
    #: floor; one at `far_m` or beyond shows nothing. Neither is a person: a cell is read from
    #: its other pixels, and without enough of them (`object_share`) the focus is not taken there.
    floor_tolerance: float = 0.08
    camera_height_m: float = D435_HEIGHT_M
    far_m: float = 20.0
    object_share: float = 0.15

    def __post_init__(self) -> None:
        if not 0.0 <= self.percentile <= 100.0:
            raise ValueError(f"percentile is in [0, 100], got {self.percentile}")
        if not self.tolerance_m > 0.0 or not self.speed_mps >= 0.0 or not self.forget_after_s > 0.0:
            raise ValueError("tolerance_m and forget_after_s must be positive and speed_mps at least 0, "
                             f"got {self.tolerance_m}, {self.forget_after_s}, {self.speed_mps}")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate is in (0, 1], got {self.learning_rate}")
        if not self.surface_step_m > 0.0:
            raise ValueError(f"surface_step_m must be positive, got {self.surface_step_m}")
        if self.surface_tolerance_m is not None and not self.surface_tolerance_m > 0.0:
            raise ValueError(f"surface_tolerance_m must be positive (or None), "
                             f"got {self.surface_tolerance_m}")
        if self.mode not in ("steer", "refuse", "prefer"):
            raise ValueError(f"mode must be 'steer', 'refuse' or 'prefer', got {self.mode!r}")

    @property
    def identity(self) -> str:
        """What an evaluation record adds for this option ("depth/steer", "depth/refuse/0.6"):
        the mode, the tolerance where anything is judged by it, and each other field that is not
        its default (so two records differing in any of them are not taken for the same)."""
        judges = self.mode != "steer" or self.learn_only_near
        tolerance = f"/{self.tolerance_m:g}" if judges else ""
        steer = "" if self.steer else "/nosteer"
        others = "".join(f"/{f.name}={getattr(self, f.name):g}" for f in fields(self)
                         if f.name not in ("mode", "tolerance_m", "steer")
                         and getattr(self, f.name) != f.default)
        return f"depth/{self.mode}{tolerance}{steer}{others}"


def floor_depth(height: int, width: int, camera_height_m: float = D435_HEIGHT_M) -> np.ndarray:
    """The depth (along the optical axis, m) at which a level camera `camera_height_m` above a
    flat floor sees the floor in each pixel row (inf at and above the horizon)."""
    below = np.arange(height) + 0.5 - height / 2  # pixels below the image centre
    with np.errstate(divide="ignore"):
        return np.where(below > 0, camera_height_m * focal_px(width) / np.maximum(below, 1e-9), np.inf)


def object_depths(depth: np.ndarray, config: DepthConfig | None = None) -> np.ndarray:
    """`depth` (H x W, m along the optical axis) with what cannot be a person set to inf: no
    reading (at or below `min_valid_m`, or not finite), the floor (within `floor_tolerance` of
    `floor_depth`) and nothing (at `far_m` or beyond)."""
    c = config or DepthConfig()
    if depth.ndim != 2:
        raise ValueError(f"a depth image is H x W, got shape {depth.shape}")
    height, width = depth.shape
    floor = floor_depth(height, width, c.camera_height_m)[:, None]
    z = np.asarray(depth, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        # At and above the horizon there is no floor (its depth is inf there).
        off_floor = ~np.isfinite(floor) | (np.abs(z - floor) > c.floor_tolerance * floor)
        keep = np.isfinite(z) & (z > c.min_valid_m) & (z < c.far_m) & off_floor
    return np.where(keep, z, np.float32(np.inf))


def cell_distances(depth: np.ndarray, rows: int, cols: int,
                   config: DepthConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each cell's horizontal distance from the camera and the share of its pixels that may be a
    person (two rows x cols grids; the distance inf where the share is 0), from a depth image of
    distances along the optical axis: the `percentile` depth of the cell's `object_depths`,
    times the secant of its centre column's bearing (the camera is level)."""
    c = config or DepthConfig()
    return _cell_distances_of(object_depths(depth, c), rows, cols, c)


def _cells_of(image: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """`image` (H x W) as rows x cols x pixels-per-cell blocks, resized nearest-neighbour onto a
    whole number of pixels per cell first (a no-op at 224 px and 14 cells)."""
    height, width = image.shape
    per_row, per_col = max(1, math.ceil(height / rows)), max(1, math.ceil(width / cols))
    if image.shape != (rows * per_row, cols * per_col):
        image = cv2.resize(image, (cols * per_col, rows * per_row), interpolation=cv2.INTER_NEAREST)
    return image.reshape(rows, per_row, cols, per_col).transpose(0, 2, 1, 3).reshape(rows, cols, -1)


def _secant(column: np.ndarray, width: int) -> np.ndarray:
    """The secant of a pixel column's bearing: a depth along the optical axis to a distance along
    the floor (the camera is level)."""
    return np.sqrt(1.0 + ((column - width / 2) / focal_px(width)) ** 2)


def _cell_distances_of(z: np.ndarray, rows: int, cols: int, c: DepthConfig) -> tuple[np.ndarray, np.ndarray]:
    """`cell_distances` of an image of `object_depths`."""
    height, width = z.shape
    blocks = _cells_of(z, rows, cols)
    counted = np.isfinite(blocks).sum(axis=-1)
    # The percentile of the object pixels alone: sorted, they come first (the rest is inf), so
    # it is an order statistic among the first `counted` (no interpolation: none are mixed).
    index = (c.percentile / 100.0 * np.maximum(counted - 1, 0)).astype(int)
    near = np.take_along_axis(np.sort(blocks, axis=-1), index[..., None], axis=-1)[..., 0]
    share = counted / blocks.shape[-1]
    return near * _secant((np.arange(cols) + 0.5) * width / cols, width)[None, :], share


def depth_surfaces(z: np.ndarray, step_m: float) -> tuple[int, np.ndarray]:
    """The surfaces of an image of `object_depths`: how many, and each pixel's label (1 on; 0 for
    no object, and for the pixels either side of a depth step of `step_m` or more, which part
    two surfaces). Pixels are joined to their four neighbours: a person is one surface, apart
    from the wall behind them and from a passer-by in front, as long as the floor between them
    is taken out (`object_depths` does) and the depth steps at their outline."""
    finite = np.isfinite(z)
    with np.errstate(invalid="ignore"):  # inf - inf: not a step between two object pixels
        across = np.abs(np.diff(z, axis=1)) >= step_m
        down = np.abs(np.diff(z, axis=0)) >= step_m
    stepped = np.zeros_like(finite)
    stepped[:, :-1] |= across
    stepped[:, 1:] |= across
    stepped[:-1] |= down
    stepped[1:] |= down
    count, labels = cv2.connectedComponents((finite & ~stepped).astype(np.uint8), connectivity=4)
    return count, labels


class TargetDepth:
    """The target's remembered distance, and which cells are at it."""

    def __init__(self, config: DepthConfig | None = None, dt: float = 1.0 / 30) -> None:
        self.config = config or DepthConfig()
        self.dt = dt
        self.distances: np.ndarray | None = None  # this frame's cells (`see`)
        self.share: np.ndarray | None = None  # and how much of each may be a person
        self.distance: float | None = None  # the target's, while remembered
        self.unmeasured = 0  # frames since the memory was last refreshed
        self.refused = 0  # foci refused for their distance (a count for the logs)
        self.learnt = 0  # measurements in the memory since it was last started
        #: With `connected`: the cells of the surface the track is on this frame and its distance
        #: (None: no such surface near the track, or nothing judged).
        self.surface: np.ndarray | None = None
        self.surface_distance: float | None = None

    def reset(self) -> None:
        self.distances = self.share = self.distance = self.surface = self.surface_distance = None
        self.unmeasured = self.refused = self.learnt = 0

    def see(self, depth: np.ndarray | None, rows: int, cols: int,
            track: tuple[float, float] | None = None) -> None:
        """This frame's depth (None: none came with it, and nothing is judged by depth) and, for
        `connected`, where the kept track is (pixels, x y; None: no track kept)."""
        self.surface = self.surface_distance = None
        if depth is None:
            self.distances = self.share = None
            return
        z = object_depths(depth, self.config)
        distances, self.share = _cell_distances_of(z, rows, cols, self.config)
        self.distances = self._over_reach(minimum_filter, distances, np.inf)
        if self.config.connected and track is not None and self._judging():
            self._find_surface(z, rows, cols, track)

    def _over_reach(self, spread, grid: np.ndarray, outside: object) -> np.ndarray:
        """`grid` taken over each cell's `reach_cells` neighbourhood by `spread` (scipy's
        minimum or maximum filter; `outside` beyond the edges): the error map's peak is often
        beside the person, so a cell stands for what is within reach of it."""
        reach = 2 * self.config.reach_cells + 1
        return spread(grid, size=reach, mode="constant", cval=outside) if reach > 1 else grid

    def _find_surface(self, z: np.ndarray, rows: int, cols: int, track: tuple[float, float]) -> None:
        """The surface the track is on: of those with pixels within `reach_cells` (and a half) of
        its point, the one with the most there among those whose distance (their mean depth at the
        track's bearing) is within the tolerance of the remembered one; its cells are those it
        covers and, as `distances` reach, those within `reach_cells` of them."""
        assert self.distance is not None
        height, width = z.shape
        count, labels = depth_surfaces(z, self.config.surface_step_m)
        if count < 2:
            return
        cell_h, cell_w = height / rows, width / cols
        half_h, half_w = (self.config.reach_cells + 0.5) * cell_h, (self.config.reach_cells + 0.5) * cell_w
        x, y = track
        top, bottom = max(0, int(y - half_h)), min(height, int(math.ceil(y + half_h)))
        left, right = max(0, int(x - half_w)), min(width, int(math.ceil(x + half_w)))
        near = np.bincount(labels[top:bottom, left:right].ravel(), minlength=count)
        near[0] = 0
        if not near.any():
            return
        flat = labels.ravel()
        pixels = np.bincount(flat, minlength=count)
        depth_sum = np.bincount(flat, weights=np.where(np.isfinite(z), z, 0.0).ravel(), minlength=count)
        distance = depth_sum / np.maximum(pixels, 1) * float(_secant(np.array(x), width))
        fits = (near > 0) & (np.abs(distance - self.distance) <= self.surface_tolerance)
        if not fits.any():
            return
        label = int(np.argmax(np.where(fits, near, -1)))
        covered = _cells_of((labels == label).astype(np.uint8), rows, cols).any(axis=-1)
        self.surface = self._over_reach(maximum_filter, covered, False)
        self.surface_distance = float(distance[label])

    def objects(self) -> np.ndarray | None:
        """Which cells hold enough of something that may be a person (not the floor, not
        nothing) to be focused on: a rows x cols bool grid, None without depth this frame."""
        return None if self.share is None else self.share >= self.config.object_share

    @property
    def tolerance(self) -> float:
        """How far (m) from the remembered distance a cell may be and still be the target's."""
        return self.config.tolerance_m + self._widening

    @property
    def _widening(self) -> float:
        """How far (m) the target may have gone since the memory was last refreshed."""
        return self.config.speed_mps * self.unmeasured * self.dt

    @property
    def surface_tolerance(self) -> float:
        """How far (m) from the remembered distance the track's surface may be (`connected`)."""
        own = self.config.surface_tolerance_m
        return (self.config.tolerance_m if own is None else own) + self._widening

    def at_target(self) -> np.ndarray | None:
        """Which cells are at the target's distance (a rows x cols bool grid; a cell without a
        reading counts as at it: no evidence against), with `connected` those of the track's
        surface where one was found; None when there is nothing to judge by."""
        if self.distances is None or not self._judging():
            return None
        if self.surface is not None:
            return self.surface
        unknown = ~np.isfinite(self.distances)
        return unknown | (np.abs(self.distances - self.distance) <= self.tolerance)

    def _judging(self) -> bool:
        """The memory holds a distance confirmed by enough measurements to judge by."""
        return self.distance is not None and self.learnt >= self.config.confirm_after

    def refuses(self, cell: tuple[int, int]) -> bool:
        """A focus on `cell` is not the target's: its distance is not the remembered one (never
        in mode "steer")."""
        if self.config.mode == "steer":
            return False
        at = self.at_target()
        refused = at is not None and not bool(at[cell])
        self.refused += refused
        return refused

    def frame_ended(self, measured_cell: tuple[int, int] | None) -> None:
        """The frame's track took a measurement at `measured_cell` (None: it took none): learn the
        target's distance there, or let the memory age and, after `forget_after_s`, drop it."""
        reading = None
        if measured_cell is not None and self.surface is not None and self.surface[measured_cell]:
            reading = self.surface_distance  # the surface's own, not the nearest thing beside it
        elif measured_cell is not None and self.distances is not None:
            value = float(self.distances[measured_cell])
            reading = value if math.isfinite(value) else None
        if reading is not None and self.config.learn_only_near and (at := self.at_target()) is not None \
                and not at[measured_cell]:
            reading = None  # not the target's distance: the memory ages instead
        if reading is None:
            self.unmeasured += 1
            if self.unmeasured * self.dt >= self.config.forget_after_s:
                self.distance, self.learnt = None, 0
            return
        rate = self.config.learning_rate
        self.distance = reading if self.distance is None else (1 - rate) * self.distance + rate * reading
        self.unmeasured = 0
        self.learnt += 1
