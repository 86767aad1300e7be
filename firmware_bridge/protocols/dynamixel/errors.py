"""Named errors for what a servo's status byte (or its silence) says."""

from __future__ import annotations

import enum

from firmware_bridge.protocols.dynamixel.packets import StatusErrorCode


class DynamixelError(RuntimeError):
    """Base of everything the bus client raises."""


class NoStatusPacketError(DynamixelError):
    """No (valid) reply within the timeout, after the retries."""

    def __init__(self, message: str, missing_ids: list[int]) -> None:
        super().__init__(message)
        self.missing_ids = missing_ids


class StatusError(DynamixelError):
    """The servo answered with an error in its status byte."""

    code: StatusErrorCode = StatusErrorCode.RESULT_FAIL

    def __init__(self, servo_id: int, what: str) -> None:
        super().__init__(f"servo {servo_id}: {self.code.name.lower().replace('_', ' ')} error "
                         f"({_EXPLANATION[self.code]}) on {what}")
        self.servo_id = servo_id


class ResultFailError(StatusError):
    code = StatusErrorCode.RESULT_FAIL


class InstructionError(StatusError):
    code = StatusErrorCode.INSTRUCTION


class CrcError(StatusError):
    code = StatusErrorCode.CRC


class DataRangeError(StatusError):
    code = StatusErrorCode.DATA_RANGE


class DataLengthError(StatusError):
    code = StatusErrorCode.DATA_LENGTH


class DataLimitError(StatusError):
    code = StatusErrorCode.DATA_LIMIT


class AccessError(StatusError):
    code = StatusErrorCode.ACCESS


_EXPLANATION = {
    StatusErrorCode.NONE: "none",
    StatusErrorCode.RESULT_FAIL: "the servo failed to process the instruction",
    StatusErrorCode.INSTRUCTION: "undefined instruction, or ACTION without REG_WRITE",
    StatusErrorCode.CRC: "the servo saw a CRC mismatch: check wiring and baud rate",
    StatusErrorCode.DATA_RANGE: "value outside the item's range",
    StatusErrorCode.DATA_LENGTH: "data shorter or longer than the item",
    StatusErrorCode.DATA_LIMIT: "value beyond the configured limit",
    StatusErrorCode.ACCESS: "read-only item, or EEPROM written while torque is on",
}

STATUS_ERRORS: dict[StatusErrorCode, type[StatusError]] = {
    cls.code: cls for cls in (ResultFailError, InstructionError, CrcError, DataRangeError,
                              DataLengthError, DataLimitError, AccessError)
}


class HardwareError(enum.IntFlag):
    """Hardware Error Status (address 70) bits."""

    INPUT_VOLTAGE = 0x01
    OVERHEATING = 0x04
    MOTOR_ENCODER = 0x08
    ELECTRICAL_SHOCK = 0x10
    OVERLOAD = 0x20
