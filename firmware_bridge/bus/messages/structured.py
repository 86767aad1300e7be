"""The structured (JSON) messages of the bus contract. SI units throughout: m, s, rad, V, A."""

from __future__ import annotations

import base64
import enum
from dataclasses import dataclass

from firmware_bridge.bus.messages.json_codec import Header, JsonMessage, constrained

_MESSAGE = dict(frozen=True, kw_only=True, slots=True)


@dataclass(**_MESSAGE)
class VelocityCommand(JsonMessage):
    """Body-frame velocity request for the base (the driver clamps and may refuse it)."""

    SCHEMA_NAME = "ease.VelocityCommand"
    header: Header = Header()
    linear_x: float  # m/s, forward positive
    angular_z: float  # rad/s, counter-clockwise positive
    source: str = constrained("", maxLength=64)


@dataclass(**_MESSAGE)
class Odometry(JsonMessage):
    """Planar pose in the odometry frame and body-frame velocity, from the wheel encoders."""

    SCHEMA_NAME = "ease.Odometry"
    header: Header = Header()
    x: float
    y: float
    theta: float  # rad, from the gyro where the base has one
    linear_x: float
    angular_z: float


class ChargerState(enum.StrEnum):
    DISCHARGING = "discharging"
    DOCKING_CHARGED = "docking_charged"
    DOCKING_CHARGING = "docking_charging"
    ADAPTER_CHARGED = "adapter_charged"
    ADAPTER_CHARGING = "adapter_charging"
    UNKNOWN = "unknown"


@dataclass(**_MESSAGE)
class LeftCentreRight:
    """Three contact-style switches across the front of the base."""

    left: bool = False
    centre: bool = False
    right: bool = False

    @property
    def any(self) -> bool:
        return self.left or self.centre or self.right


@dataclass(**_MESSAGE)
class LeftRight:
    left: bool = False
    right: bool = False


@dataclass(**_MESSAGE)
class BaseSensors(JsonMessage):
    """Everything the base reports that the safety rules and the agent's filter care about."""

    SCHEMA_NAME = "ease.BaseSensors"
    header: Header = Header()
    bumper: LeftCentreRight = LeftCentreRight()
    cliff: LeftCentreRight = LeftCentreRight()
    wheel_drop: LeftRight = LeftRight()
    buttons: tuple[bool, bool, bool] = (False, False, False)
    battery_voltage: float = constrained(minimum=0.0)
    battery_percent: float = constrained(minimum=0.0, maximum=100.0)
    charger: ChargerState = ChargerState.UNKNOWN
    motor_current: tuple[float, float] = (0.0, 0.0)  # A, left and right
    overcurrent: LeftRight = LeftRight()


class LinkState(enum.StrEnum):
    CONNECTING = "connecting"
    ALIVE = "alive"
    NOT_ALIVE = "not_alive"
    DISCONNECTED = "disconnected"


@dataclass(**_MESSAGE)
class BaseStatus(JsonMessage):
    """Health of the base driver: link, firmware, error counters and active faults."""

    SCHEMA_NAME = "ease.BaseStatus"
    header: Header = Header()
    link: LinkState
    firmware_version: str = constrained("", maxLength=32)
    hardware_version: str = constrained("", maxLength=32)
    counters: dict[str, int] = constrained(default=None, maxProperties=64)
    faults: tuple[str, ...] = constrained((), maxItems=64)
    estop_latched: bool = False

    def __post_init__(self) -> None:
        if self.counters is None:  # a dict default must not be shared between instances
            object.__setattr__(self, "counters", {})


class DriverState(enum.StrEnum):
    STARTING = "starting"
    RUNNING = "running"
    DEGRADED = "degraded"  # running with faults
    DISCONNECTED = "disconnected"
    FAILED = "failed"


@dataclass(**_MESSAGE)
class DriverStatus(JsonMessage):
    """Health of a driver (arm, camera): state, achieved rate, counters and active faults."""

    SCHEMA_NAME = "ease.DriverStatus"
    header: Header = Header()
    driver: str = constrained(maxLength=64)
    state: DriverState
    rate_hz: float = constrained(0.0, minimum=0.0)
    counters: dict[str, int] = constrained(default=None, maxProperties=64)
    faults: tuple[str, ...] = constrained((), maxItems=64)
    detail: str = constrained("", maxLength=512)

    def __post_init__(self) -> None:
        if self.counters is None:
            object.__setattr__(self, "counters", {})


@dataclass(**_MESSAGE)
class JointStates(JsonMessage):
    """Positions (rad), velocities (rad/s) and efforts (A; 0 where the servo measures no
    current) of named servos, index-aligned."""

    SCHEMA_NAME = "ease.JointStates"
    header: Header = Header()
    names: tuple[str, ...] = constrained(maxItems=32)
    positions: tuple[float, ...] = constrained(maxItems=32)
    velocities: tuple[float, ...] = constrained((), maxItems=32)
    efforts: tuple[float, ...] = constrained((), maxItems=32)

    def __post_init__(self) -> None:
        _check_aligned(self.names, self.positions, self.velocities, self.efforts)


@dataclass(**_MESSAGE)
class JointCommand(JsonMessage):
    """Goal positions (rad) for named arm joints; the driver checks each against its limits."""

    SCHEMA_NAME = "ease.JointCommand"
    header: Header = Header()
    names: tuple[str, ...] = constrained(minItems=1, maxItems=32)
    positions: tuple[float, ...] = constrained(minItems=1, maxItems=32)
    #: Seconds to reach the goal (the servos' profile, at least 0.6 s); None or 0 is the
    #: configured default (2 s); at most a minute (the servos' register holds 32 bits of ms).
    duration: float | None = constrained(None, minimum=0.0, maximum=60.0)

    def __post_init__(self) -> None:
        _check_aligned(self.names, self.positions)


@dataclass(**_MESSAGE)
class PanTiltCommand(JsonMessage):
    """Goal angles (rad) for the camera head."""

    SCHEMA_NAME = "ease.PanTiltCommand"
    header: Header = Header()
    pan: float
    tilt: float


@dataclass(**_MESSAGE)
class EmergencyStop(JsonMessage):
    """Engage (latches until an explicit release) or release the emergency stop."""

    SCHEMA_NAME = "ease.EmergencyStop"
    header: Header = Header()
    engaged: bool
    source: str = constrained("", maxLength=64)
    reason: str = constrained("", maxLength=256)


@dataclass(**_MESSAGE)
class EventBoundary(JsonMessage):
    """A boundary the agent found between two events, published as soon as it is known."""

    SCHEMA_NAME = "ease.EventBoundary"
    header: Header = Header()
    event_index: int = constrained(minimum=0)  # index of the event this boundary closes
    frame_seq: int = constrained(minimum=0)  # camera frame at which the new event starts
    frame_stamp_ns: int = constrained(minimum=0)
    segment_start_seq: int = constrained(minimum=0)
    score: float  # the detector's value at the peak (entropy H_t for the default detector)
    detector: str = constrained("entropy", maxLength=32)


@dataclass(**_MESSAGE)
class Keyframe(JsonMessage):
    """The summary of one closed event: its lowest-error frame as JPEG, and where it lies."""

    SCHEMA_NAME = "ease.Keyframe"
    MAX_BYTES = 2 * 1024 * 1024
    header: Header = Header()
    event_index: int = constrained(minimum=0)
    frame_seq: int = constrained(minimum=0)
    frame_stamp_ns: int = constrained(minimum=0)
    segment_start_seq: int = constrained(minimum=0)
    segment_end_seq: int = constrained(minimum=0)
    error: float = constrained(minimum=0.0)
    jpeg_base64: str = constrained(maxLength=2 * 1024 * 1024)

    @property
    def jpeg(self) -> bytes:
        return base64.b64decode(self.jpeg_base64)

    @staticmethod
    def encode_jpeg(data: bytes) -> str:
        return base64.b64encode(data).decode("ascii")


class AgentState(enum.StrEnum):
    STARTING = "starting"
    RUNNING = "running"
    HOLDING = "holding"  # alive but not commanding motion, with a reason
    STOPPED = "stopped"


@dataclass(**_MESSAGE)
class AgentStatus(JsonMessage):
    """How the agent keeps up with the camera: achieved rate, latency and dropped frames."""

    SCHEMA_NAME = "ease.AgentStatus"
    header: Header = Header()
    state: AgentState
    reason: str = constrained("", maxLength=256)
    rate_hz: float = constrained(0.0, minimum=0.0)
    latency_p50_ms: float = constrained(0.0, minimum=0.0)
    latency_p99_ms: float = constrained(0.0, minimum=0.0)
    frames_in: int = constrained(0, minimum=0)  # camera frames that arrived
    frames_processed: int = constrained(0, minimum=0)
    frames_skipped: int = constrained(0, minimum=0)  # camera frames never processed (seq gaps)
    action: str = constrained("", maxLength=32)  # the motion primitive chosen last
    #: Commands the command filter suppressed or altered, by reason.
    interventions: dict[str, int] = constrained(default_factory=dict, maxProperties=32)


@dataclass(**_MESSAGE)
class Pose2D:
    x: float
    y: float
    theta: float


@dataclass(**_MESSAGE)
class GroundTruth(JsonMessage):
    """What only the twin knows, for evaluation: the target person and the current action."""

    SCHEMA_NAME = "ease.GroundTruth"
    header: Header = Header()
    frame_seq: int = constrained(minimum=0)  # the camera frame this truth belongs to
    robot: Pose2D
    target: Pose2D
    target_distance: float = constrained(minimum=0.0)  # m, camera to target
    target_bearing: float  # rad, from the optical axis, positive to the left
    target_in_view: bool
    #: Target box in the image in pixels (x_min, y_min, x_max, y_max), None when not in view.
    target_box: tuple[float, float, float, float] | None = None
    action: str = constrained(maxLength=64)
    action_index: int = constrained(minimum=0)
    action_start_ns: int = constrained(minimum=0)
    scenario: str = constrained("", maxLength=64)


def _check_aligned(names: tuple[str, ...], *arrays: tuple[float, ...]) -> None:
    for values in arrays:
        if values and len(values) != len(names):
            raise ValueError(f"{len(names)} joint names but {len(values)} values")
