"""One realistic message per topic, shared by the unit tests and the peer processes."""

from __future__ import annotations

import cv2
import numpy as np

from firmware_bridge.bus.messages import (
    AgentState,
    AgentStatus,
    BaseSensors,
    BaseStatus,
    ChargerState,
    CompressedImage,
    DriverState,
    DriverStatus,
    EmergencyStop,
    EventBoundary,
    GroundTruth,
    Header,
    JointCommand,
    JointStates,
    Keyframe,
    LeftCentreRight,
    LeftRight,
    LinkState,
    Message,
    Odometry,
    PanTiltCommand,
    Pose2D,
    RawImage,
    VelocityCommand,
)
from firmware_bridge.bus.topics import Topic


def gradient_image(height: int = 48, width: int = 64) -> np.ndarray:
    """A colour gradient: every pixel differs, so a shifted or truncated copy is caught."""
    rows = np.arange(height, dtype=np.uint16)[:, None]
    cols = np.arange(width, dtype=np.uint16)[None, :]
    channels = np.broadcast_arrays((rows * 5) % 256, (cols * 3) % 256, (rows + cols) % 256)
    image = np.stack(channels, axis=-1)
    return image.astype(np.uint8)


def depth_ramp(height: int = 48, width: int = 64) -> np.ndarray:
    """Depths in metres that differ in every pixel (0.5 m + 1 mm a column + 7 cm a row), with no
    reading (0) in the top-left corner."""
    rows = np.arange(height, dtype=np.float32)[:, None]
    cols = np.arange(width, dtype=np.float32)[None, :]
    depth = 0.5 + 0.001 * cols + 0.07 * rows
    depth[:2, :2] = 0.0
    return depth


def jpeg_bytes(image: np.ndarray) -> bytes:
    ok, encoded = cv2.imencode(".jpg", image[:, :, ::-1])
    assert ok
    return encoded.tobytes()


def sample_messages() -> dict[Topic, Message]:
    pattern = gradient_image()
    header = Header(stamp_ns=1_700_000_000_123_456_789, seq=42)
    return {
        Topic.CAMERA_COLOR: RawImage.from_array(pattern, header=header),
        Topic.CAMERA_COLOR_JPEG: CompressedImage(header=header, data=jpeg_bytes(pattern)),
        # Distances from 0.5 m rising across the rows and columns, a hole (no reading) in a corner.
        Topic.CAMERA_DEPTH: RawImage.from_depth(depth_ramp(*pattern.shape[:2]), header=header),
        Topic.CAMERA_STATUS: DriverStatus(header=header, driver="camera", state=DriverState.RUNNING,
                                          rate_hz=29.8, counters={"reconnects": 0}),
        Topic.ARM_STATUS: DriverStatus(header=header, driver="arm", state=DriverState.DEGRADED,
                                       rate_hz=99.5, faults=("servo 7: overload",),
                                       detail="one servo in hardware error"),
        Topic.BASE_CMD_VEL: VelocityCommand(header=header, linear_x=0.25, angular_z=-0.5,
                                            source="agent"),
        Topic.BASE_ODOMETRY: Odometry(header=header, x=1.5, y=-0.25, theta=0.75, linear_x=0.2,
                                      angular_z=0.1),
        Topic.BASE_SENSORS: BaseSensors(
            header=header, bumper=LeftCentreRight(left=True), cliff=LeftCentreRight(right=True),
            wheel_drop=LeftRight(left=True), buttons=(True, False, True), battery_voltage=15.7,
            battery_percent=88.5, charger=ChargerState.ADAPTER_CHARGING, motor_current=(0.3, 0.4),
            overcurrent=LeftRight(right=True)),
        Topic.BASE_STATUS: BaseStatus(header=header, link=LinkState.ALIVE,
                                      firmware_version="1.2.0", hardware_version="1.0.4",
                                      counters={"checksum_errors": 2, "resyncs": 1},
                                      faults=("battery_low",), estop_latched=False),
        Topic.ARM_JOINT_STATES: JointStates(
            header=header, names=("waist", "shoulder", "pan", "tilt"),
            positions=(0.1, -0.2, 0.3, -0.4), velocities=(0.0, 0.5, 0.0, 0.0),
            efforts=(0.01, 0.02, 0.0, 0.0)),
        Topic.ARM_JOINT_COMMAND: JointCommand(header=header, names=("waist", "elbow"),
                                              positions=(0.5, -1.0), duration=2.0),
        Topic.PAN_TILT_COMMAND: PanTiltCommand(header=header, pan=0.4, tilt=-0.2),
        Topic.SAFETY_ESTOP: EmergencyStop(header=header, engaged=True, source="operator",
                                          reason="test"),
        Topic.SAFETY_ESTOP_RELEASE: EmergencyStop(header=header, engaged=False, source="operator"),
        Topic.AGENT_EVENTS: EventBoundary(header=header, event_index=3, frame_seq=120,
                                          frame_stamp_ns=1_700_000_000_000_000_000,
                                          segment_start_seq=80, score=2.25),
        Topic.AGENT_KEYFRAMES: Keyframe(header=header, event_index=3, frame_seq=101,
                                        frame_stamp_ns=1_700_000_000_000_000_000,
                                        segment_start_seq=80, segment_end_seq=119, error=0.125,
                                        jpeg_base64=Keyframe.encode_jpeg(jpeg_bytes(pattern))),
        Topic.AGENT_STATUS: AgentStatus(header=header, state=AgentState.RUNNING, rate_hz=29.9,
                                        latency_p50_ms=12.5, latency_p99_ms=25.0,
                                        frames_in=1003, frames_processed=1000, frames_skipped=3,
                                        action="turn_left", interventions={"smoothed": 12, "bumper": 1}),
        Topic.SIM_GROUND_TRUTH: GroundTruth(
            header=header, frame_seq=120, robot=Pose2D(x=0.0, y=0.0, theta=0.0),
            target=Pose2D(x=2.0, y=0.5, theta=3.14), target_distance=2.06, target_bearing=0.24,
            target_in_view=True, target_box=(10.0, 5.0, 30.0, 45.0), action="wave",
            action_index=4, action_start_ns=1_700_000_000_000_000_000, scenario="room"),
    }


def without_header(message: Message) -> Message:
    return message.with_header(Header())
