"""The Kobuki serial protocol: commands, feedback, a resyncing parser, Base Control's motion encoding."""

from firmware_bridge.protocols.kobuki.commands import (
    COMMANDS,
    BaseControl,
    ExtraFlag,
    GeneralPurposeOutput,
    GetControllerGain,
    Gpio,
    RequestExtra,
    SetControllerGain,
    Sound,
    SoundSequence,
    SoundSequenceId,
    encode,
)
from firmware_bridge.protocols.kobuki.feedback import (
    FEEDBACK,
    BasicSensorData,
    Charger,
    CliffSensors,
    ControllerInfo,
    Current,
    DockingIR,
    FirmwareVersion,
    GeneralPurposeInput,
    HardwareVersion,
    Inertial,
    RawGyro,
    UniqueDeviceId,
)
from firmware_bridge.protocols.kobuki.kinematics import (
    speed_radius_to_velocity,
    tick_delta,
    velocity_to_speed_radius,
)
from firmware_bridge.protocols.kobuki.parser import PacketParser, ParserStats


class Parser(PacketParser):
    """The host side's parser: decodes the robot's feedback sub-payloads."""

    def __init__(self) -> None:
        super().__init__(FEEDBACK)


class CommandParser(PacketParser):
    """The emulated robot's parser: decodes the host's command sub-payloads."""

    def __init__(self) -> None:
        super().__init__(COMMANDS)


__all__ = [
    "COMMANDS", "FEEDBACK", "BaseControl", "BasicSensorData", "Charger", "CliffSensors",
    "CommandParser", "ControllerInfo", "Current", "DockingIR", "ExtraFlag", "FirmwareVersion",
    "GeneralPurposeInput", "GeneralPurposeOutput", "GetControllerGain", "Gpio", "HardwareVersion",
    "Inertial", "PacketParser", "Parser", "ParserStats", "RawGyro",
    "RequestExtra", "SetControllerGain", "Sound", "SoundSequence", "SoundSequenceId",
    "UniqueDeviceId", "encode", "speed_radius_to_velocity",
    "tick_delta", "velocity_to_speed_radius",
]
