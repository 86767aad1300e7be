"""A Dynamixel Protocol 2.0 bus client over a serial link.

Timeouts follow the vendor SDK: the bytes' transmission time plus twice the USB latency timer
plus 2 ms. An instruction that gets no (valid) status packet is retried (the field's commonest
fault is an intermittent "no status packet" on sync reads), and then fails with the ids that
never answered. A status with an error byte raises the named error.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from firmware_bridge.links.serial import SerialLink
from firmware_bridge.protocols.dynamixel import packets as p
from firmware_bridge.protocols.dynamixel.errors import (
    STATUS_ERRORS,
    DynamixelError,
    HardwareError,
    NoStatusPacketError,
)

log = logging.getLogger(__name__)
STATUS_OVERHEAD = 11  # header 4, id 1, len 2, instruction 1, error 1, crc 2


@dataclass(frozen=True)
class PingResult:
    id: int
    model_number: int
    firmware_version: int


@dataclass
class BusStats:
    transactions: int = 0
    retries: int = 0
    timeouts: int = 0
    status_errors: int = 0
    #: Status packets of the wrong length for the instruction waited on, without an error: late
    #: replies to an earlier one (after a timeout and retry), dropped rather than taken as data.
    stale_replies: int = 0


class DynamixelBus:
    def __init__(self, link: SerialLink, *, retries: int = 2, latency_timer_ms: float = 16.0) -> None:
        self.link = link
        self.retries = retries
        self.latency_timer_ms = latency_timer_ms
        self._parser = p.PacketParser()
        self.stats = BusStats()
        #: Ids whose last status had the alert bit: read their Hardware Error Status.
        self.alerts: set[int] = set()

    @property
    def parser(self) -> p.PacketParser:
        return self._parser

    def packet_timeout_s(self, reply_bytes: int) -> float:
        tx_ms_per_byte = 1000.0 / self.link.config.baud * 10.0
        return (tx_ms_per_byte * reply_bytes + 2.0 * self.latency_timer_ms + 2.0) / 1000.0

    # -- transactions ----------------------------------------------------------------------

    def _send(self, packet: bytes) -> None:
        self.link.flush_input()
        self._parser.clear()
        self.link.write(packet)

    def _receive(self, lengths: Mapping[int, int]) -> dict[int, p.StatusPacket]:
        """Status packets from each servo in `lengths` (in any order, each with that many data
        bytes) until all came or the timeout passed."""
        wanted = set(lengths)
        got: dict[int, p.StatusPacket] = {}
        expected_bytes = sum(STATUS_OVERHEAD + n for n in lengths.values())
        deadline = time.monotonic() + self.packet_timeout_s(expected_bytes)
        while wanted - set(got):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            for packet in self._parser.feed(self.link.read(timeout=remaining)):
                if not (packet.is_status and packet.id in wanted and packet.params):
                    continue
                status = p.StatusPacket(packet.id, packet.params[0], packet.params[1:])
                if len(status.params) != lengths[packet.id] and status.code is p.StatusErrorCode.NONE:
                    self.stats.stale_replies += 1
                    continue
                got[packet.id] = status
        return got

    def transact(
        self, packet: bytes, ids: list[int], param_length: int | Mapping[int, int], what: str
    ) -> dict[int, p.StatusPacket]:
        """Send `packet` and collect one status from each of `ids` with `param_length` data bytes
        (one length for all, or one per id), retrying the whole exchange."""
        self.stats.transactions += 1
        if isinstance(param_length, Mapping):
            lengths = dict(param_length)
        else:
            lengths = dict.fromkeys(ids, param_length)
        got: dict[int, p.StatusPacket] = {}
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
                log.debug("retrying %s (missing %s)", what, sorted(set(ids) - set(got)))
            self._send(packet)
            got = self._receive(lengths)
            if len(got) == len(set(ids)):
                break
        missing = sorted(set(ids) - set(got))
        if missing:
            self.stats.timeouts += 1
            raise NoStatusPacketError(
                f"no status packet from servo(s) {missing} for {what} after {self.retries + 1} tries: "
                "check power, wiring, ids and baud rate", missing)
        for status in got.values():
            self._check(status, what)
        return got

    def _check(self, status: p.StatusPacket, what: str) -> None:
        if status.alert:
            self.alerts.add(status.id)
        else:
            self.alerts.discard(status.id)
        if status.code is not p.StatusErrorCode.NONE:
            self.stats.status_errors += 1
            raise STATUS_ERRORS[status.code](status.id, what)

    # -- instructions -----------------------------------------------------------------------

    def ping(self, servo_id: int) -> PingResult:
        status = self.transact(p.ping_packet(servo_id), [servo_id], 3, "ping")[servo_id]
        return PingResult(servo_id, status.params[0] | status.params[1] << 8, status.params[2])

    def ping_each(self, servo_ids: list[int]) -> dict[int, PingResult]:
        """Ping each id in turn; the ones that answered (a scan, or a check that all are there)."""
        answered = {}
        for servo_id in servo_ids:
            try:
                answered[servo_id] = self.ping(servo_id)
            except DynamixelError:
                pass
        return answered

    def read(self, servo_id: int, address: int, length: int) -> bytes:
        status = self.transact(p.read_packet(servo_id, address, length), [servo_id], length,
                               f"read of {length} bytes at {address}")[servo_id]
        return status.params

    def write(self, servo_id: int, address: int, data: bytes) -> None:
        self.transact(p.write_packet(servo_id, address, data), [servo_id], 0, f"write at {address}")

    def write_no_reply(self, packet: bytes) -> None:
        """Broadcast and sync/bulk writes: servos stay silent."""
        self.stats.transactions += 1
        self._send(packet)

    def sync_write(self, address: int, length: int, data: Mapping[int, bytes]) -> None:
        self.write_no_reply(p.sync_write_packet(address, length, data))

    def sync_read(self, address: int, length: int, ids: Iterable[int]) -> dict[int, bytes]:
        id_list = list(ids)
        replies = self.transact(p.sync_read_packet(address, length, id_list), id_list, length,
                                f"sync read of {length} bytes at {address}")
        return {servo_id: replies[servo_id].params for servo_id in id_list}

    def bulk_read(self, requests: Iterable[tuple[int, int, int]]) -> dict[int, bytes]:
        request_list = list(requests)
        ids = [servo_id for servo_id, _, _ in request_list]
        lengths = {servo_id: length for servo_id, _, length in request_list}
        replies = self.transact(p.bulk_read_packet(request_list), ids, lengths, "bulk read")
        return {servo_id: replies[servo_id].params for servo_id in ids}

    def reboot(self, servo_id: int) -> None:
        self.transact(p.reboot_packet(servo_id), [servo_id], 0, "reboot")

    def hardware_error(self, servo_id: int) -> HardwareError:
        return HardwareError(self.read(servo_id, 70, 1)[0])
