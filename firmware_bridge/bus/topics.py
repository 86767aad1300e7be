"""The one registry of topics. No key expression is spelled anywhere else in the project.

Key expressions are `<robot>/<part>/<signal>`; the robot name is configurable so that two
robots (or two test runs) can share a network. Everything a process needs to talk on a topic
comes from its `TopicSpec`: the key, the message type and encoding, the schema the recorder
stores, the QoS, who publishes it and at what nominal rate.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Iterator
from dataclasses import dataclass

from firmware_bridge.bus.errors import InvalidMessageError, check_size
from firmware_bridge.bus.messages import (
    AgentStatus,
    BaseSensors,
    BaseStatus,
    CompressedImage,
    DriverStatus,
    EmergencyStop,
    EventBoundary,
    GroundTruth,
    JointCommand,
    JointStates,
    Keyframe,
    Message,
    Odometry,
    PanTiltCommand,
    RawImage,
    VelocityCommand,
)
from firmware_bridge.bus.qos import Congestion, Priority, QoS

DEFAULT_ROBOT = "locobot"
_ROBOT_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class Topic(enum.StrEnum):
    """Every topic on the bus, by its key without the robot prefix."""

    CAMERA_COLOR = "camera/color"
    CAMERA_COLOR_JPEG = "camera/color_jpeg"
    CAMERA_DEPTH = "camera/depth"
    CAMERA_STATUS = "camera/status"
    BASE_CMD_VEL = "base/cmd_vel"
    BASE_ODOMETRY = "base/odometry"
    BASE_SENSORS = "base/sensors"
    BASE_STATUS = "base/status"
    ARM_JOINT_STATES = "arm/joint_states"
    ARM_JOINT_COMMAND = "arm/joint_command"
    ARM_STATUS = "arm/status"
    PAN_TILT_COMMAND = "pan_tilt/command"
    SAFETY_ESTOP = "safety/estop"
    SAFETY_ESTOP_RELEASE = "safety/estop_release"
    AGENT_EVENTS = "agent/events"
    AGENT_KEYFRAMES = "agent/keyframes"
    AGENT_STATUS = "agent/status"
    SIM_GROUND_TRUTH = "sim/ground_truth"


class Role(enum.StrEnum):
    """Who may publish a topic (the robot profile's access control is built from this)."""

    CAMERA = "camera driver or twin"
    BASE = "base driver or twin"
    ARM = "arm driver or twin"
    AGENT = "agent"
    SAFETY = "agent or operator"
    OPERATOR = "operator"
    TWIN = "twin"


@dataclass(frozen=True)
class TopicSpec:
    topic: Topic
    message: type[Message]
    qos: QoS
    publisher: Role
    #: Nominal publishing rate; None for topics that publish on events.
    rate_hz: float | None
    description: str
    #: Largest payload accepted; None takes the message type's own limit.
    max_bytes: int | None = None

    @property
    def name(self) -> str:
        return self.topic.value

    @property
    def encoding(self) -> str:
        return self.message.ENCODING

    @property
    def schema_name(self) -> str:
        return self.message.SCHEMA_NAME

    @property
    def schema_encoding(self) -> str:
        return self.message.SCHEMA_ENCODING

    @property
    def payload_limit(self) -> int:
        return self.max_bytes if self.max_bytes is not None else self.message.MAX_BYTES

    def key(self, robot: str = DEFAULT_ROBOT) -> str:
        return f"{validate_robot_name(robot)}/{self.name}"

    def encode(self, message: Message) -> bytes:
        if not isinstance(message, self.message):
            raise InvalidMessageError(
                self.name,
                f"expects {self.message.__name__}, got {type(message).__name__}",
            )
        payload = message.encode(self.name)
        check_size(self.name, len(payload), self.payload_limit, "encoded message")
        return payload

    def decode(self, payload: bytes | bytearray | memoryview) -> Message:
        """The message, or InvalidMessageError: no payload, however made, raises anything else
        (a subscriber's process must survive whatever a peer sends)."""
        check_size(self.name, len(payload), self.payload_limit)
        try:
            return self.message.decode(payload, self.name)
        except InvalidMessageError:
            raise
        except Exception as exc:
            raise InvalidMessageError(self.name, f"cannot be decoded ({type(exc).__name__}: "
                                                 f"{str(exc)[:200]})") from None


#: The camera's nominal frame rate, and so the period every per-frame model assumes: the agent's
#: loop and filters, the twin's step, the training environments, the camera driver's default.
CAMERA_FPS = 30.0
FRAME_S = 1.0 / CAMERA_FPS

_CAMERA = QoS(Priority.DATA, Congestion.DROP)
_STREAM = QoS(Priority.DATA_HIGH, Congestion.DROP)
#: Motor commands go above camera frames, express; DROP because a stale command is worse than
#: none (the driver's watchdog stops the base when commands stop arriving).
_COMMAND = QoS(Priority.INTERACTIVE_HIGH, Congestion.DROP, express=True)
_EVENT = QoS(Priority.DATA_HIGH, Congestion.BLOCK)
_INFO = QoS(Priority.DATA_LOW, Congestion.DROP)

REGISTRY: tuple[TopicSpec, ...] = (
    TopicSpec(Topic.CAMERA_COLOR, RawImage, _CAMERA, Role.CAMERA, CAMERA_FPS,
              "Colour frames, uncompressed (foxglove.RawImage, rgb8)."),
    TopicSpec(Topic.CAMERA_COLOR_JPEG, CompressedImage, _CAMERA, Role.CAMERA, CAMERA_FPS,
              "Colour frames as JPEG (foxglove.CompressedImage), for recording and remote viewing."),
    TopicSpec(Topic.CAMERA_DEPTH, RawImage, _CAMERA, Role.CAMERA, CAMERA_FPS,
              "Depth aligned to the colour frames (foxglove.RawImage, 16UC1 millimetres, 0 for no "
              "reading), each with its colour frame's stamp and seq; from cameras that have it."),
    TopicSpec(Topic.CAMERA_STATUS, DriverStatus, _INFO, Role.CAMERA, 1.0,
              "Camera driver health: measured frame rate, reconnects, faults."),
    TopicSpec(Topic.BASE_CMD_VEL, VelocityCommand, _COMMAND, Role.AGENT, CAMERA_FPS,
              "Velocity command for the base; the driver stops it when these stop for 0.5 s."),
    TopicSpec(Topic.BASE_ODOMETRY, Odometry, _STREAM, Role.BASE, 50.0,
              "Pose and velocity from the wheel encoders, heading from the gyro."),
    TopicSpec(Topic.BASE_SENSORS, BaseSensors, _STREAM, Role.BASE, 50.0,
              "Bumpers, cliffs, wheel drops, buttons, battery, charger, motor current."),
    TopicSpec(Topic.BASE_STATUS, BaseStatus, _INFO, Role.BASE, 1.0,
              "Base link state, firmware, error counters, faults, e-stop latch."),
    TopicSpec(Topic.ARM_JOINT_STATES, JointStates, _STREAM, Role.ARM, 100.0,
              "Positions, velocities and currents of the arm and pan/tilt servos."),
    TopicSpec(Topic.ARM_JOINT_COMMAND, JointCommand, _COMMAND, Role.AGENT, None,
              "Goal positions for arm joints."),
    TopicSpec(Topic.ARM_STATUS, DriverStatus, _INFO, Role.ARM, 1.0,
              "Arm driver health: joint-state rate, missing servos, hardware errors, rejected commands."),
    TopicSpec(Topic.PAN_TILT_COMMAND, PanTiltCommand, _COMMAND, Role.AGENT, None,
              "Goal angles for the camera's pan/tilt head."),
    TopicSpec(Topic.SAFETY_ESTOP, EmergencyStop,
              QoS(Priority.REAL_TIME, Congestion.BLOCK, express=True), Role.SAFETY, None,
              "Emergency stop: engaged latches in the base until released on safety/estop_release."),
    TopicSpec(Topic.SAFETY_ESTOP_RELEASE, EmergencyStop,
              QoS(Priority.REAL_TIME, Congestion.BLOCK, express=True), Role.OPERATOR, None,
              "Emergency stop release (engaged false): only the operator may publish it; the base "
              "takes it from the source that engaged or from the operator."),
    TopicSpec(Topic.AGENT_EVENTS, EventBoundary, _EVENT, Role.AGENT, None,
              "Event boundaries, each as soon as the detector confirms it."),
    TopicSpec(Topic.AGENT_KEYFRAMES, Keyframe, _EVENT, Role.AGENT, None,
              "One keyframe (JPEG) per closed event, with the event's bounds."),
    TopicSpec(Topic.AGENT_STATUS, AgentStatus, _INFO, Role.AGENT, 1.0,
              "Agent health: achieved rate, frame-to-command latency, skipped frames."),
    TopicSpec(Topic.SIM_GROUND_TRUTH, GroundTruth, _STREAM, Role.TWIN, 30.0,
              "The twin's ground truth per camera frame (target pose, box, action), for evaluation."),
)

_BY_TOPIC = {spec.topic: spec for spec in REGISTRY}
assert len(_BY_TOPIC) == len(Topic), "every Topic needs exactly one TopicSpec"


def validate_robot_name(robot: str) -> str:
    if not _ROBOT_NAME.match(robot):
        raise ValueError(
            f"robot name {robot!r} must be 1-64 letters, digits, '_' or '-' "
            "(it becomes the first chunk of every key expression)"
        )
    return robot


def spec(topic: Topic | str) -> TopicSpec:
    """The spec of a topic, by `Topic` or by its name ("base/cmd_vel")."""
    try:
        return _BY_TOPIC[Topic(topic)]
    except ValueError:
        raise KeyError(
            f"unknown topic {topic!r}; known topics: {', '.join(t.value for t in Topic)}"
        ) from None


def resolve(key_or_name: str, robot: str = DEFAULT_ROBOT) -> TopicSpec:
    """A spec from a full key ("locobot/base/odometry") or a bare name ("base/odometry")."""
    name = key_or_name.strip("/")
    prefix = f"{validate_robot_name(robot)}/"
    if name.startswith(prefix) and name[len(prefix):] in Topic._value2member_map_:
        name = name[len(prefix):]
    return spec(name)


def all_specs() -> Iterator[TopicSpec]:
    return iter(REGISTRY)


def node_token_key(robot: str, node_name: str) -> str:
    """Liveliness token of a running node, e.g. `locobot/node/base_driver`."""
    if not _ROBOT_NAME.match(node_name):
        raise ValueError(f"node name {node_name!r} must be letters, digits, '_' or '-'")
    return f"{validate_robot_name(robot)}/node/{node_name}"


def nodes_selector(robot: str = DEFAULT_ROBOT) -> str:
    """Key expression matching the liveliness token of every node of a robot."""
    return f"{validate_robot_name(robot)}/node/*"
