"""scratch: rotation-aware ego-motion residual (yaw+pitch homography from the phase-correlation shift)."""
import math

import cv2
import numpy as np
import torch

from ease_agent.perception.ego_motion import EgoMotionResidual


class RotEgo(EgoMotionResidual):
    hfov = math.radians(69.0)
    def residual(self, frame, grid):
        grey = self._grey(frame)
        previous, self._previous = self._previous, grey
        if previous is None:
            return None
        if self._window is None:
            self._window = cv2.createHanningWindow(grey.shape[::-1], cv2.CV_32F)
        (dx, dy), _ = cv2.phaseCorrelate(previous, grey, self._window)
        h, w = grey.shape
        f = w / 2 / math.tan(self.hfov / 2)
        K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1]])
        yaw, pitch = math.atan(dx / f), math.atan(dy / f)
        Ry = np.array([[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]])
        Rx = np.array([[1, 0, 0], [0, math.cos(pitch), -math.sin(pitch)], [0, math.sin(pitch), math.cos(pitch)]])
        H = K @ Rx @ Ry @ np.linalg.inv(K)
        # maps previous pixel -> current pixel; check sign: centre shift should be (dx, dy)
        c = H @ np.array([w / 2, h / 2, 1]); c = c[:2] / c[2] - (w / 2, h / 2)
        if c[0] * dx < 0:
            Ry = Ry.T; H = K @ Rx @ Ry @ np.linalg.inv(K)
        c = H @ np.array([w / 2, h / 2, 1]); c = c[:2] / c[2] - (w / 2, h / 2)
        if c[1] * dy < 0:
            Rx = Rx.T; H = K @ Rx @ Ry @ np.linalg.inv(K)
        moved = cv2.warpPerspective(previous, H, (w, h), borderMode=cv2.BORDER_REPLICATE)
        valid = cv2.warpPerspective(np.ones_like(previous), H, (w, h), borderValue=0)
        change = np.abs(grey - moved) * (valid > 0.999)
        rows, cols = grid
        return torch.from_numpy(np.ascontiguousarray(cv2.resize(change, (cols, rows), interpolation=cv2.INTER_AREA)))

class FlowEgo(EgoMotionResidual):
    """normal-flow magnitude: residual over the local gradient (misregistration by d px on an
    edge of gradient g leaves g*d; dividing leaves d everywhere; a mover leaves its displacement)."""
    c = 8.0
    def residual(self, frame, grid):
        grey = self._grey(frame)
        previous, self._previous = self._previous, grey
        if previous is None:
            return None
        if self._window is None:
            self._window = cv2.createHanningWindow(grey.shape[::-1], cv2.CV_32F)
        (dx, dy), _ = cv2.phaseCorrelate(previous, grey, self._window)
        self.shift = (dx, dy)
        moved = cv2.warpAffine(previous, np.float32([[1, 0, dx], [0, 1, dy]]), grey.shape[::-1], borderMode=cv2.BORDER_REPLICATE)
        gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3) / 8
        gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3) / 8
        grad = np.sqrt(gx * gx + gy * gy)
        flow = np.abs(grey - moved) / (grad + self.c)
        h, w = grey.shape
        m = np.zeros_like(flow); b = int(np.ceil(abs(dx))) + 1; m[:, b:w - b] = 1
        rows, cols = grid
        return torch.from_numpy(np.ascontiguousarray(cv2.resize(flow * m, (cols, rows), interpolation=cv2.INTER_AREA)))
