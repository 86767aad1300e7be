"""Typed messages of the bus: every one has `encode() -> bytes` and `decode(bytes)`."""

from firmware_bridge.bus.messages.images import CompressedImage, RawImage
from firmware_bridge.bus.messages.json_codec import Header, JsonMessage
from firmware_bridge.bus.messages.structured import (
    AgentState,
    AgentStatus,
    BaseSensors,
    BaseStatus,
    ChargerState,
    DriverState,
    DriverStatus,
    EmergencyStop,
    EventBoundary,
    GroundTruth,
    JointCommand,
    JointStates,
    Keyframe,
    LeftCentreRight,
    LeftRight,
    LinkState,
    Odometry,
    PanTiltCommand,
    Pose2D,
    VelocityCommand,
)

#: Any message that can travel on the bus.
Message = JsonMessage | RawImage | CompressedImage

__all__ = [
    "AgentState", "AgentStatus", "BaseSensors", "BaseStatus", "ChargerState", "CompressedImage",
    "DriverState", "DriverStatus", "EmergencyStop", "EventBoundary", "GroundTruth", "Header",
    "JointCommand", "JointStates",
    "JsonMessage", "Keyframe", "LeftCentreRight", "LeftRight", "LinkState", "Message",
    "Odometry", "PanTiltCommand", "Pose2D", "RawImage", "VelocityCommand",
]
