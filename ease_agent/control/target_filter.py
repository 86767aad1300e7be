"""A constant-velocity Kalman filter (filterpy) on the focus point u_t, in image pixels.

It smooths u_t from frame to frame. A frame is not a measurement when alpha is diffuse (no cell
stands out) or when u_t lies outside the filter's gate (it jumped: the target left the view and
the least predictable spot is now some patch of background); then the filter predicts where the
target went from its last velocity: the paper's "implicit memory", made explicit.
The runtime uses that prediction to keep searching in the direction the target was last seen
(`ControllerConfig.search_when_lost`, switchable, off by default: docs/control.md says why).

Which spot the filter follows is decided by its first measurement and then by its gate: started
on a spurious first focus (the first frames' errors, the base pitching), it refuses the person
from then on. Two options change that (both off by default): a track starts only on a focus
that persists (`confirm_after` measurements close together), and a focus the gate keeps
refusing in one place takes the track over (`takeover_after`) when it has been measured at
least `takeover_ratio` times as often as the track since it appeared: of two spots the focus
alternates between, the one it is on clearly more often is followed, and two about equal ones
do not trade the track back and forth. A third, on by default (`restart_when_lost`), drops a
track that has gone `lost_after` frames without a measurement and restarts it on the next
focus. The first two count such measurements in one candidate:
each measurement the track does not take joins the candidate when it lies within
`candidate_radius_px` of it, and starts a new one otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from firmware_bridge.bus.topics import FRAME_S


@dataclass(frozen=True)
class TargetFilterConfig:
    dt: float = FRAME_S  # s between frames
    #: alpha counts as focused when its peak is at least this many times the uniform 1/49.
    focused_peak_ratio: float = 3.0
    measurement_std_px: float = 12.0  # half a grid cell at 224 px
    acceleration_std_px: float = 400.0  # px/s^2: how fast the target's image motion may change
    #: The same for the row alone (None: `acceleration_std_px`): a person's row moves with their
    #: distance, which changes slowly, while a nearer passer-by's chest is rows higher.
    row_acceleration_std_px: float | None = None
    #: A measurement further than this from the prediction (squared Mahalanobis distance; 13.8 is
    #: the chi-square 99.9 % point for 2 dof) is an outlier, not the target: when the target
    #: leaves the view, u_t jumps to wherever the background happens to be least predictable.
    gate: float = 13.8
    #: Frames without an accepted measurement after which the target counts as lost.
    lost_after: int = 6
    #: Measurements close together (within `candidate_radius_px`) that start a track (1: the first).
    confirm_after: int = 1
    #: Gate-refused measurements close together after which they take the track over (0: never).
    takeover_after: int = 0
    takeover_ratio: float = 2.0
    candidate_radius_px: float = 36.0
    #: A candidate without a measurement for this many frames is forgotten.
    candidate_patience: int = 4
    #: A lost track (`lost_after` frames without a measurement) gates nothing: the next focused
    #: measurement restarts it there. Off (the default before): a lost track keeps its gate
    #: around the place it predicts and refuses the person from wherever it drifted, which is
    #: how most closed-loop sessions were lost (docs/control.md, "Where the sessions are lost").
    restart_when_lost: bool = True

    def __post_init__(self) -> None:
        if self.confirm_after < 1:
            raise ValueError(f"confirm_after counts measurements, at least 1, got {self.confirm_after}")
        if self.takeover_after < 0:
            raise ValueError(f"takeover_after counts measurements (0: never), got {self.takeover_after}")


@dataclass
class _Candidate:
    """Measurements the track did not take, close together: where they are and how many."""

    point: np.ndarray
    hits: int = 1
    idle: int = 0
    track_hits: int = 0  # measurements the track took since this candidate appeared


class TargetFilter:
    def __init__(self, width: int, height: int, config: TargetFilterConfig | None = None) -> None:
        self.width, self.height = width, height
        self.config = config or TargetFilterConfig()
        self.kf = self._new_filter()
        self.started = False
        self.missed = self.rejected = self.takeovers = self.restarts = 0
        self._candidate: _Candidate | None = None

    def _new_filter(self) -> KalmanFilter:
        c = self.config
        kf = KalmanFilter(dim_x=4, dim_z=2)  # state (x, y, vx, vy)
        kf.F = np.array([[1, 0, c.dt, 0], [0, 1, 0, c.dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
        kf.H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)
        kf.R = np.eye(2) * c.measurement_std_px**2
        # Piecewise-constant white acceleration, per axis; state order (x, y, vx, vy).
        unit = Q_discrete_white_noise(dim=2, dt=c.dt, var=1.0)  # (position, velocity) for var 1
        row_std = c.acceleration_std_px if c.row_acceleration_std_px is None else c.row_acceleration_std_px
        kf.Q = np.zeros((4, 4))
        for axis, std in ((0, c.acceleration_std_px), (1, row_std)):
            index = np.ix_([axis, axis + 2], [axis, axis + 2])
            kf.Q[index] = unit * std**2
        kf.P = np.diag([self.width**2, self.height**2, 200.0**2, 200.0**2])
        kf.x = np.array([[self.width / 2], [self.height / 2], [0.0], [0.0]])
        return kf

    def is_focused(self, alpha: torch.Tensor) -> bool:
        return float(alpha.max()) * alpha.numel() >= self.config.focused_peak_ratio

    def update(self, point: tuple[float, float] | None, alpha: torch.Tensor | None) -> tuple[float, float]:
        """One frame: the raw u_t and alpha (None when perception has none yet). Returns the
        filtered focus point, clamped to a little beyond the image."""
        c = self.config
        focused = point is not None and alpha is not None and self.is_focused(alpha)
        untaken = None  # a focused measurement the track does not take
        if self.started:
            self.kf.predict()
            if focused and c.restart_when_lost and self.lost:
                assert point is not None
                self._track_from(point)
                self.restarts += 1
            elif focused and self._distance(point) > c.gate:  # type: ignore[arg-type]
                focused, untaken = False, point
                self.rejected += 1
        elif focused:
            focused, untaken = False, point
        start = self._candidate_grown(untaken, taken=focused)
        if start is not None:
            self.takeovers += self.started
            self._track_from(start)
            self.started, focused, point = True, True, (float(start[0]), float(start[1]))
        if focused:
            assert point is not None
            self.kf.update(np.array(point, dtype=float))
            self.missed = 0
        else:
            self.missed += 1
            # With no measurements the velocity is the memory; let it fade so an old motion does
            # not send the estimate far away.
            self.kf.x[2:, 0] *= 0.97
        margin_x, margin_y = self.width, self.height
        self.kf.x[0, 0] = float(np.clip(self.kf.x[0, 0], -margin_x, self.width + margin_x))
        self.kf.x[1, 0] = float(np.clip(self.kf.x[1, 0], -margin_y, self.height + margin_y))
        return self.point

    def _track_from(self, point: tuple[float, float] | np.ndarray) -> None:
        """A fresh track at `point` (the first, a take-over, or a restart): at rest, with the
        first filter's uncertainty."""
        self.kf = self._new_filter()
        self.kf.x[:2, 0] = point

    def _candidate_grown(self, untaken: tuple[float, float] | None, taken: bool) -> np.ndarray | None:
        """Count a measurement the track did not take into the candidate (`taken`: the track took
        this frame's); where the candidate is when it has grown enough to start the track (or
        take it over), else None."""
        c = self.config
        needed = c.takeover_after if self.started else c.confirm_after
        if needed == 0:
            return None
        candidate = self._candidate
        if untaken is None:
            if candidate is not None:
                candidate.idle += 1
                candidate.track_hits += taken
                if candidate.idle > c.candidate_patience:
                    self._candidate = None
            return None
        here = np.array(untaken, dtype=float)
        if candidate is not None and np.linalg.norm(here - candidate.point) <= c.candidate_radius_px:
            # Follow a moving person: the candidate's place leans towards the newest measurement.
            candidate.point = 0.5 * (candidate.point + here)
            candidate.hits, candidate.idle = candidate.hits + 1, 0
        else:
            candidate = self._candidate = _Candidate(here)
        outvoted = self.started and candidate.hits < c.takeover_ratio * candidate.track_hits
        if candidate.hits < needed or outvoted:
            return None
        self._candidate = None
        return candidate.point

    def camera_panned(self, column_after: Callable[[float], float]) -> None:
        """The camera turned: the track (and a candidate) move to the column where their points
        are seen now (`head.column_after_pan`), so the head's motion is not read as the target's."""
        if self.started:
            self.kf.x[0, 0] = column_after(float(self.kf.x[0, 0]))
        if self._candidate is not None:
            self._candidate.point[0] = column_after(float(self._candidate.point[0]))

    def predicted_distances(self, points: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distances of `points` (N x 2, pixels) from where the track
        predicts its next measurement, before this frame's `update`: what `update`'s gate will
        measure them by."""
        kf = self.kf
        return self._squared_distances(points, kf.F @ kf.x, kf.F @ kf.P @ kf.F.T + kf.Q)

    def predicted_log_spread(self) -> float:
        """ln det of the covariance `predicted_distances` measures by (pixels^2 each way): how
        widely the track expects its next measurement. A track that has coasted is wider, so
        its distances are smaller; comparing tracks' claims on one point needs this beside them
        (the measurement's negative log-likelihood is half their sum, less a constant)."""
        kf = self.kf
        return float(np.linalg.slogdet(self._innovation_covariance(kf.F @ kf.P @ kf.F.T + kf.Q))[1])

    def _distance(self, point: tuple[float, float]) -> float:
        """Squared Mahalanobis distance of a measurement from the predicted position (after this
        frame's predict)."""
        return float(self._squared_distances(np.array([point]), self.kf.x, self.kf.P)[0])

    def _squared_distances(self, points: np.ndarray, state: np.ndarray,
                           state_covariance: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distances of measurements `points` (N x 2) from the state's."""
        innovation = np.asarray(points, dtype=float) - (self.kf.H @ state)[:, 0]
        covariance = self._innovation_covariance(state_covariance)
        return np.array([float(row @ np.linalg.solve(covariance, row)) for row in innovation])

    def _innovation_covariance(self, state_covariance: np.ndarray) -> np.ndarray:
        """The covariance of a measurement given the state's: the position's, and the noise."""
        kf = self.kf
        return kf.H @ state_covariance @ kf.H.T + kf.R

    @property
    def point(self) -> tuple[float, float]:
        return float(self.kf.x[0, 0]), float(self.kf.x[1, 0])

    @property
    def velocity(self) -> tuple[float, float]:
        return float(self.kf.x[2, 0]), float(self.kf.x[3, 0])

    @property
    def measured(self) -> bool:
        """The last update took its frame's focus as a measurement (not refused, not diffuse)."""
        return self.started and self.missed == 0

    @property
    def lost(self) -> bool:
        return self.started and self.missed >= self.config.lost_after

    @property
    def kept(self) -> bool:
        """The track has started and is not lost: its point is where the target is held to be."""
        return self.started and not self.lost

    def reset(self) -> None:
        self.kf, self.started, self.missed, self.rejected = self._new_filter(), False, 0, 0
        self.takeovers, self.restarts, self._candidate = 0, 0, None
