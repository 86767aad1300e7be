"""The agent's review log in Rerun: the camera (JPEG, or nothing in privacy mode), the attention
map over it, per-cell error, the L_E and H_t curves, boundaries and keyframes, laid out by a
blueprint and saved to an .rrd file. Off the hot path: about a millisecond a frame."""

from __future__ import annotations

import uuid
from pathlib import Path

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ease_agent.perception.pipeline import PerceptionResult


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial2DView(origin="camera", name="camera and attention"),
        rrb.Vertical(rrb.TimeSeriesView(origin="curves", name="L_E and H_t"),
                     rrb.Spatial2DView(origin="events/keyframe", name="keyframes"),
                     rrb.TextLogView(origin="events/boundary", name="boundaries")),
    ))


class RerunLog:
    def __init__(self, path: Path, *, privacy: bool = True, application: str = "ease_agent") -> None:
        self.path = path
        self.privacy = privacy
        self.recording = rr.RecordingStream(application, recording_id=uuid.uuid4())
        # A sink at once: without one the SDK buffers everything in memory.
        self.recording.save(str(path), default_blueprint=blueprint())

    def log(self, result: PerceptionResult, image: np.ndarray, stamp_ns: int, entropy: float | None) -> None:
        rec = self.recording
        rec.set_time("frame", sequence=result.frame)
        rec.set_time("time", timestamp=stamp_ns * 1e-9)
        if not self.privacy:
            rec.log("camera/image", rr.Image(image).compress(jpeg_quality=80))
        if result.attention is not None:
            height, width = image.shape[:2]
            alpha = result.attention.alpha.numpy()
            heat = cv2.resize((alpha / alpha.max() * 255).astype(np.uint8), (width, height),
                              interpolation=cv2.INTER_NEAREST)
            overlay = cv2.applyColorMap(heat, cv2.COLORMAP_TURBO)[:, :, ::-1]
            rec.log("camera/attention", rr.Image(overlay, opacity=0.5))
            rec.log("camera/focus", rr.Points2D([result.attention.point], radii=4.0))
        if result.cell_error is not None:
            rec.log("cell_error", rr.Tensor(result.cell_error.numpy()))
        if result.error is not None:
            rec.log("curves/L_E", rr.Scalars(result.error))
        if entropy is not None:
            rec.log("curves/H_t", rr.Scalars(entropy))
        if result.boundary is not None:
            rec.log("events/boundary", rr.TextLog(
                f"boundary at frame {result.boundary.frame} (score {result.boundary.score:.3f})"))
        if result.keyframe is not None:
            keyframe = rr.EncodedImage(contents=result.keyframe.jpeg, media_type="image/jpeg")
            rec.log("events/keyframe", keyframe)

    def close(self) -> None:
        self.recording.flush()
        self.recording.disconnect()
