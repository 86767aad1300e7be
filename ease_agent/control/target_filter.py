"""A constant-velocity Kalman filter (filterpy) on the focus point u_t, in image pixels.

It smooths u_t from frame to frame. A frame is not a measurement when alpha is diffuse (no cell
stands out) or when u_t lies outside the filter's gate (it jumped: the target left the view and
the least predictable spot is now some patch of background); then the filter predicts where the
target went from its last velocity: the paper's "implicit memory", made explicit.
The runtime uses that prediction to keep searching in the direction the target was last seen
(`ControllerConfig.search_when_lost`, switchable, off by default: docs/control.md says why).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter


@dataclass(frozen=True)
class TargetFilterConfig:
    dt: float = 1 / 30  # s between frames
    #: alpha counts as focused when its peak is at least this many times the uniform 1/49.
    focused_peak_ratio: float = 3.0
    measurement_std_px: float = 12.0  # half a grid cell at 224 px
    acceleration_std_px: float = 400.0  # px/s^2: how fast the target's image motion may change
    #: A measurement further than this from the prediction (squared Mahalanobis distance; 13.8 is
    #: the chi-square 99.9 % point for 2 dof) is an outlier, not the target: when the target
    #: leaves the view, u_t jumps to wherever the background happens to be least predictable.
    gate: float = 13.8
    #: Frames without an accepted measurement after which the target counts as lost.
    lost_after: int = 6


class TargetFilter:
    def __init__(self, width: int, height: int, config: TargetFilterConfig | None = None) -> None:
        self.width, self.height = width, height
        self.config = config or TargetFilterConfig()
        self.kf = self._new_filter()
        self.started = False
        self.missed = self.rejected = 0

    def _new_filter(self) -> KalmanFilter:
        c = self.config
        kf = KalmanFilter(dim_x=4, dim_z=2)  # state (x, y, vx, vy)
        kf.F = np.array([[1, 0, c.dt, 0], [0, 1, 0, c.dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
        kf.H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)
        kf.R = np.eye(2) * c.measurement_std_px**2
        # Piecewise-constant white acceleration, per axis; state order (x, y, vx, vy).
        kf.Q = Q_discrete_white_noise(dim=2, dt=c.dt, var=c.acceleration_std_px**2, block_size=2,
                                      order_by_dim=False)
        kf.P = np.diag([self.width**2, self.height**2, 200.0**2, 200.0**2])
        kf.x = np.array([[self.width / 2], [self.height / 2], [0.0], [0.0]])
        return kf

    def is_focused(self, alpha: torch.Tensor) -> bool:
        return float(alpha.max()) * alpha.numel() >= self.config.focused_peak_ratio

    def update(self, point: tuple[float, float] | None, alpha: torch.Tensor | None) -> tuple[float, float]:
        """One frame: the raw u_t and alpha (None when perception has none yet). Returns the
        filtered focus point, clamped to a little beyond the image."""
        focused = point is not None and alpha is not None and self.is_focused(alpha)
        if self.started:
            self.kf.predict()
            if focused and self._distance(point) > self.config.gate:  # type: ignore[arg-type]
                focused = False
                self.rejected += 1
        if focused:
            assert point is not None
            if not self.started:
                self.kf.x[:2, 0] = point
                self.started = True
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

    def _distance(self, point: tuple[float, float]) -> float:
        """Squared Mahalanobis distance of a measurement from the predicted position."""
        innovation = np.array(point, dtype=float) - (self.kf.H @ self.kf.x)[:, 0]
        covariance = self.kf.H @ self.kf.P @ self.kf.H.T + self.kf.R
        return float(innovation @ np.linalg.solve(covariance, innovation))

    @property
    def point(self) -> tuple[float, float]:
        return float(self.kf.x[0, 0]), float(self.kf.x[1, 0])

    @property
    def velocity(self) -> tuple[float, float]:
        return float(self.kf.x[2, 0]), float(self.kf.x[3, 0])

    @property
    def lost(self) -> bool:
        return self.started and self.missed >= self.config.lost_after

    def reset(self) -> None:
        self.kf, self.started, self.missed, self.rejected = self._new_filter(), False, 0, 0
