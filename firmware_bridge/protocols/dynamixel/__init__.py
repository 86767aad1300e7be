"""Dynamixel Protocol 2.0: packets, X-series control tables, named errors, a bus client."""

from firmware_bridge.protocols.dynamixel.client import BusStats, DynamixelBus, PingResult
from firmware_bridge.protocols.dynamixel.control_table import (
    TABLES,
    ControlTable,
    Item,
    ServoModel,
    radians_to_ticks,
    ticks_to_radians,
)
from firmware_bridge.protocols.dynamixel.errors import (
    AccessError,
    CrcError,
    DataLengthError,
    DataLimitError,
    DataRangeError,
    DynamixelError,
    HardwareError,
    InstructionError,
    NoStatusPacketError,
    ResultFailError,
    StatusError,
)
from firmware_bridge.protocols.dynamixel.packets import (
    BROADCAST_ID,
    Instruction,
    Packet,
    PacketError,
    PacketParser,
    StatusErrorCode,
    StatusPacket,
    action_packet,
    bulk_read_packet,
    bulk_write_packet,
    clear_packet,
    crc16,
    factory_reset_packet,
    fast_bulk_read_packet,
    fast_sync_read_packet,
    parse_status,
    ping_packet,
    read_packet,
    reboot_packet,
    reg_write_packet,
    status_packet,
    stuff,
    sync_read_packet,
    sync_write_packet,
    unstuff,
    write_packet,
)

__all__ = [
    "BROADCAST_ID", "TABLES", "AccessError", "BusStats", "ControlTable", "CrcError",
    "DataLengthError", "DataLimitError", "DataRangeError", "DynamixelBus", "DynamixelError",
    "HardwareError", "Instruction", "InstructionError", "Item", "ServoModel", "NoStatusPacketError",
    "Packet", "PacketError", "PacketParser", "PingResult", "ResultFailError", "StatusError",
    "StatusErrorCode", "StatusPacket", "action_packet", "bulk_read_packet", "bulk_write_packet",
    "clear_packet", "crc16", "factory_reset_packet", "fast_bulk_read_packet",
    "fast_sync_read_packet", "parse_status", "ping_packet", "radians_to_ticks", "read_packet",
    "reboot_packet", "reg_write_packet", "status_packet", "stuff", "sync_read_packet",
    "sync_write_packet", "ticks_to_radians", "unstuff", "write_packet",
]
