"""A bus recording (MCAP) as Rerun entities on the agent's timeline: each message decoded with its
topic's own contract from the registry, then logged as what it is (a pose on the top-down map,
the target's true box over the camera view, a velocity on a plot, an action change beside the
detected boundaries) at its bus stamp, under the agent log's application and recording id, so
the viewer shows both files as one recording on one timeline.

Run as a program (`python -m ease_agent.review.bus_log IN.mcap OUT.rrd ...`) so `ease review` can
bound it with a time limit; `convert` is the same in-process."""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import rerun as rr

from ease_agent.review import layout
from ease_agent.review.compaction import batcher
from firmware_bridge.bus.errors import InvalidMessageError
from firmware_bridge.bus.messages import (
    BaseSensors,
    CompressedImage,
    GroundTruth,
    Odometry,
    RawImage,
    VelocityCommand,
)
from firmware_bridge.bus.topics import Topic, spec
from firmware_bridge.record.mcap_file import read_messages

#: The topics shown; the rest (joint states at 100 Hz, status at 1 Hz) stay in the MCAP.
SHOWN = (Topic.SIM_GROUND_TRUTH, Topic.BASE_ODOMETRY, Topic.BASE_SENSORS, Topic.BASE_CMD_VEL,
         Topic.CAMERA_COLOR_JPEG, Topic.CAMERA_COLOR, Topic.CAMERA_DEPTH)
#: Every n-th pose on the map: 10 points a second make a smooth path at a tenth of the rows.
MAP_EVERY = {Topic.SIM_GROUND_TRUTH: 3, Topic.BASE_ODOMETRY: 5}


@dataclass
class Conversion:
    """What a conversion logged, per topic, and what it could not decode."""

    logged: Counter[str] = field(default_factory=Counter)
    undecodable: Counter[str] = field(default_factory=Counter)


class BusLog:
    """Logs decoded bus messages into `recording`; one instance per recording (it keeps the
    state a message's meaning depends on: the last true action, the odometry's frame)."""

    def __init__(self, recording: rr.RecordingStream) -> None:
        self.recording = recording
        self.seen: Counter[Topic] = Counter()
        self._action: str | None = None
        self._odometry_origin: tuple[float, float, float] | None = None  # the twin's first robot pose
        self._box_shown = False

    def log(self, topic: Topic, stamp_ns: int, message: object) -> None:
        """Log one decoded message; ValueError for a depth frame in an encoding that is not depth."""
        self.seen[topic] += 1
        layout.time_at(self.recording, stamp_ns)
        if topic is Topic.CAMERA_DEPTH and isinstance(message, RawImage):
            # Lossless: the twin's frames are 2-3 kB as PNG against 100 kB raw, so every one is kept.
            self.recording.log(layout.CAMERA_DEPTH, rr.EncodedDepthImage(blob=depth_png(message),
                                                                         media_type="image/png"))
        elif isinstance(message, GroundTruth):
            self._truth(message)
        elif isinstance(message, Odometry):
            self._odometry(message)
        elif isinstance(message, VelocityCommand):
            self.recording.log(layout.COMMAND_LINEAR, rr.Scalars(message.linear_x))
            self.recording.log(layout.COMMAND_ANGULAR, rr.Scalars(message.angular_z))
        elif isinstance(message, BaseSensors):
            self.recording.log(layout.BUMPER, rr.Scalars(float(message.bumper.any)))
            self.recording.log(layout.BATTERY, rr.Scalars(message.battery_voltage))
        elif isinstance(message, CompressedImage):
            self.recording.log(layout.CAMERA_IMAGE, rr.EncodedImage(contents=message.data,
                                                                    media_type=f"image/{message.format}"))
        elif isinstance(message, RawImage):
            self.recording.log(layout.CAMERA_IMAGE, rr.Image(message.to_array()).compress(jpeg_quality=80))

    def _on_map(self, topic: Topic) -> bool:
        return (self.seen[topic] - 1) % MAP_EVERY[topic] == 0

    def _truth(self, truth: GroundTruth) -> None:
        rec = self.recording
        if self._odometry_origin is None:
            self._odometry_origin = (truth.robot.x, truth.robot.y, truth.robot.theta)
        if self._on_map(Topic.SIM_GROUND_TRUTH):
            # y negated: Rerun's 2D views point y down, a map points it up.
            rec.log(layout.MAP_ROBOT, rr.Points2D([[truth.robot.x, -truth.robot.y]], radii=0.04,
                                                  colors=[[70, 130, 230]], labels=["robot"]))
            rec.log(layout.MAP_TARGET, rr.Points2D([[truth.target.x, -truth.target.y]], radii=0.04,
                                                   colors=[[240, 150, 40]], labels=["target"]))
        rec.log(layout.IN_VIEW, rr.Scalars(float(truth.target_in_view)))
        rec.log(layout.TARGET_DISTANCE, rr.Scalars(truth.target_distance))
        if truth.target_box is not None:
            x0, y0, x1, y1 = truth.target_box
            rec.log(layout.TRUE_BOX, rr.Boxes2D(mins=[[x0, y0]], sizes=[[x1 - x0, y1 - y0]],
                                                colors=[[60, 200, 90]], labels=["target (truth)"],
                                                draw_order=2.0))
            self._box_shown = True
        elif self._box_shown:
            rec.log(layout.TRUE_BOX, rr.Clear(recursive=False))
            self._box_shown = False
        if truth.action != self._action:
            if self._action is not None:  # the first is where the session starts, not a change
                rec.log(layout.TRUE_ACTION_MARKS, rr.Scalars(0.0))
            rec.log(layout.TRUE_ACTION_LOG, rr.TextLog(f"true action: {truth.action}", level="DEBUG"))
            self._action = truth.action

    def _odometry(self, odometry: Odometry) -> None:
        self.recording.log(layout.ODOMETRY_LINEAR, rr.Scalars(odometry.linear_x))
        self.recording.log(layout.ODOMETRY_ANGULAR, rr.Scalars(odometry.angular_z))
        if not self._on_map(Topic.BASE_ODOMETRY):
            return
        # In the twin's frame once its truth has given where the robot started; its own until then.
        ox, oy, otheta = self._odometry_origin or (0.0, 0.0, 0.0)
        x = ox + odometry.x * math.cos(otheta) - odometry.y * math.sin(otheta)
        y = oy + odometry.x * math.sin(otheta) + odometry.y * math.cos(otheta)
        self.recording.log(layout.MAP_ODOMETRY, rr.Points2D([[x, -y]], radii=0.02, colors=[[150, 150, 150]]))


def depth_png(message: RawImage) -> bytes:
    """A depth frame (`camera/depth`: 16UC1 millimetres, or 32FC1 metres) as a 16-bit PNG of
    millimetres, 0 where the camera had no reading: the integer depth Rerun reads as millimetres.
    ValueError for an image that is not depth."""
    millimetres = message.to_array() if message.encoding == "16UC1" else \
        RawImage.from_depth(message.depth_metres()).to_array()
    encoded, png = cv2.imencode(".png", np.ascontiguousarray(millimetres))
    if not encoded:
        raise ValueError(f"a {message.width}x{message.height} depth frame did not encode as PNG")
    return png.tobytes()


def convert(mcap: Path, rrd: Path, application_id: str = layout.APPLICATION,
            recording_id: str | None = None, with_blueprint: bool = True,
            from_agent_start: bool = False) -> Conversion:
    """Write `mcap`'s shown topics to `rrd` (compacted as it goes). A message that does not
    decode is counted and skipped: one bad message loses nothing else. `with_blueprint`: send the
    layout, active; off beside an agent log, whose blueprint (with L_E's range) is the one to show
    and is sent active too, so whichever file the viewer reads first, that layout wins.
    `from_agent_start`: leave out what came before the agent's first status (the twin's start-up,
    before the agent log's first frame), so the two files span the same time."""
    recording = rr.RecordingStream(application_id, recording_id=recording_id or mcap.stem,
                                   batcher_config=batcher())
    recording.save(str(rrd))
    bus = BusLog(recording)
    conversion = Conversion()
    started = not from_agent_start
    for topic, log_ns, payload in read_messages(mcap, (*SHOWN, Topic.AGENT_STATUS)):
        started = started or topic is Topic.AGENT_STATUS
        if not started or topic is Topic.AGENT_STATUS:
            continue
        try:
            message = spec(topic).decode(payload)
        except InvalidMessageError:
            conversion.undecodable[topic.value] += 1
            continue
        stamp_ns = getattr(getattr(message, "header", None), "stamp_ns", 0) or log_ns
        try:
            bus.log(topic, stamp_ns, message)
        except ValueError:  # a depth topic carrying colour: decoded, but not what the topic means
            conversion.undecodable[topic.value] += 1
            continue
        conversion.logged[topic.value] += 1
    if with_blueprint:
        recording.send_blueprint(layout.blueprint(), make_active=True, make_default=True)
    recording.flush()
    recording.disconnect()
    return conversion


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ease_agent.review.bus_log", description=__doc__)
    parser.add_argument("mcap", type=Path)
    parser.add_argument("rrd", type=Path)
    parser.add_argument("--application-id", default=layout.APPLICATION)
    parser.add_argument("--recording-id")
    parser.add_argument("--beside-agent-log", action="store_true",
                        help="leave the layout to the agent's log, and start where the agent did")
    args = parser.parse_args(argv)
    conversion = convert(args.mcap, args.rrd, args.application_id, args.recording_id,
                         with_blueprint=not args.beside_agent_log, from_agent_start=args.beside_agent_log)
    shown = ", ".join(f"{topic} {count}" for topic, count in sorted(conversion.logged.items()))
    print(f"converted {args.mcap}: {shown or 'no shown topic'}", file=sys.stderr)
    if conversion.undecodable:
        print(f"skipped undecodable messages: {dict(conversion.undecodable)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
