"""The agent's review log in Rerun: the camera (JPEG; in privacy mode the latest keyframe under a
"camera not recorded" notice), the attention map and focus point over it, the error map per encoder cell,
L_E, H_t with the boundaries marked, the primitive and the velocity sent, the events and their
keyframes, laid out by `layout.blueprint` and saved to an .rrd file. Off the hot path: about a
millisecond a frame. At close the file is optimised into few large chunks (`compaction`): one
chunk per logged row made the viewer take minutes over a 60-s session."""

from __future__ import annotations

import math
import uuid
from pathlib import Path

import cv2
import numpy as np
import rerun as rr

from ease_agent.review import layout
from ease_agent.review.compaction import batcher, optimise
from ease_agent.review.sample import ReviewSample


class RerunLog:
    def __init__(self, path: Path, *, privacy: bool = True, application: str = layout.APPLICATION,
                 entropy_ceiling: float | None = None, recording_id: str | None = None) -> None:
        """`entropy_ceiling`: H_t's largest value (ln of the detector's window): a boundary there
        is flagged as saturated, not an event the detector could tell apart."""
        self.path = path
        self.privacy = privacy
        self.entropy_ceiling = entropy_ceiling
        self.recording_id = recording_id or str(uuid.uuid4())
        self.recording = rr.RecordingStream(application, recording_id=self.recording_id,
                                            batcher_config=batcher())
        # A sink at once: without one the SDK buffers everything in memory.
        self.recording.save(str(path), default_blueprint=layout.blueprint())
        self._errors: list[float] = []
        self._action = ""
        self._notice_size: tuple[int, int] | None = None

    def log(self, sample: ReviewSample) -> None:
        rec, result = self.recording, sample.result
        rec.set_time("frame", sequence=result.frame)
        layout.time_at(rec, sample.stamp_ns)
        height, width = sample.image.shape[:2]
        if not self.privacy:
            rec.log(layout.CAMERA_IMAGE, rr.Image(sample.image).compress(jpeg_quality=80))
        elif self._notice_size != (width, height):
            self._notice_size = (width, height)
            # A thin strip along the image's top: Rerun draws a box's label under the box, so a
            # box around the whole image put the notice outside the view.
            rec.log(layout.CAMERA_NOTICE, rr.Boxes2D(
                mins=[[0, 0]], sizes=[[width, 2]], colors=[[230, 70, 70]],
                labels=["camera not recorded (privacy): the latest keyframe is shown"]), static=True)
        if result.attention is not None:
            alpha = result.attention.alpha.numpy()
            heat = cv2.resize((alpha / alpha.max() * 255).astype(np.uint8), (width, height),
                              interpolation=cv2.INTER_NEAREST)
            overlay = cv2.applyColorMap(heat, cv2.COLORMAP_TURBO)[:, :, ::-1]
            rec.log(layout.ATTENTION, rr.Image(overlay, opacity=0.45, draw_order=1.0))
            rec.log(layout.FOCUS, rr.Points2D([result.attention.point], radii=5.0, colors=[[255, 255, 255]],
                                              labels=["focus"], draw_order=3.0))
        if result.cell_error is not None:
            rec.log(layout.ERROR_MAP, rr.Tensor(result.cell_error.numpy(), dim_names=["row", "column"]))
        if result.error is not None and math.isfinite(result.error):
            self._errors.append(result.error)
            rec.log(layout.PREDICTION_ERROR, rr.Scalars(result.error))
        if sample.entropy is not None:
            rec.log(layout.ENTROPY, rr.Scalars(sample.entropy))
        self._log_control(sample)
        if result.boundary is not None:
            self._log_boundary(result.boundary.frame, result.boundary.score, sample.entropy)
        if result.keyframe is not None:
            keyframe = rr.EncodedImage(contents=result.keyframe.jpeg, media_type="image/jpeg")
            rec.log(layout.KEYFRAME, keyframe)
            if self.privacy:
                rec.log(layout.CAMERA_KEYFRAME, keyframe)
            span = result.keyframe.segment_end - result.keyframe.segment_start
            rec.log(layout.BOUNDARY_LOG, rr.TextLog(
                f"event {result.keyframe.event_index}: frames {result.keyframe.segment_start}-"
                f"{result.keyframe.segment_end} ({span} frames), keyframe at {result.keyframe.frame}"))

    def _log_control(self, sample: ReviewSample) -> None:
        rec = self.recording
        if sample.action_index is not None:
            rec.log(layout.PRIMITIVE, rr.Scalars(sample.action_index))
        if sample.linear is not None and sample.angular is not None:
            rec.log(layout.SENT_LINEAR, rr.Scalars(sample.linear))
            rec.log(layout.SENT_ANGULAR, rr.Scalars(sample.angular))
        if sample.action and sample.action != self._action:
            self._action = sample.action
            rec.log(layout.ACTION_LOG, rr.TextLog(f"primitive: {sample.action}", level="DEBUG"))

    def _log_boundary(self, frame: int, score: float, entropy: float | None) -> None:
        saturated = self.entropy_ceiling is not None and score >= 0.995 * self.entropy_ceiling
        note = (f" - saturated: H_t at its ceiling ln(window) = {self.entropy_ceiling:.3f}, so the "
                "errors were flat, not a change the detector could see") if saturated else ""
        self.recording.log(layout.BOUNDARY_LOG, rr.TextLog(
            f"boundary at frame {frame} (score {score:.3f}){note}", level="WARN" if saturated else "INFO"))
        self.recording.log(layout.BOUNDARY_MARKS, rr.Scalars(entropy if entropy is not None else score))

    def close(self, compact: bool = True) -> None:
        """Finish the file: the blueprint again with L_E's range from the session's own values
        (active, so it wins over any layout the viewer made up before this file's data arrived),
        then (`compact`) the file optimised in place."""
        self.recording.send_blueprint(layout.blueprint(layout.robust_range(self._errors)),
                                      make_active=True, make_default=True)
        self.recording.flush()
        self.recording.disconnect()
        if compact:
            optimise(self.path)
