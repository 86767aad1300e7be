"""Camera images as Foxglove's well-known protobuf schemas, so recordings open in Foxglove
and convert to Rerun.

Foxglove's image messages carry a timestamp but no sequence number. We append one as protobuf
field 2000 (`uint64`, a number far above Foxglove's own fields): the wire format stays a valid
`foxglove.RawImage` / `foxglove.CompressedImage`, whose readers skip unknown fields, while our
decoder reads it back, so `decode(encode(m)) == m` holds for images as for every other message.
"""

from __future__ import annotations

import dataclasses
import functools
import struct
from dataclasses import dataclass
from typing import ClassVar, Self

import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage as _PbCompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage as _PbRawImage
from google.protobuf import descriptor_pb2, message
from google.protobuf.unknown_fields import UnknownFieldSet

from firmware_bridge.bus.errors import InvalidMessageError, check_size
from firmware_bridge.bus.messages.json_codec import Header

SEQUENCE_FIELD_NUMBER = 2000
_SEQUENCE_TAG = bytes([0x80, 0x7D])  # varint of (2000 << 3) | wire type 0
_MAX_DIMENSION = 8192

#: Bytes per pixel of each raw encoding we accept, with the numpy layout it maps to.
RAW_ENCODINGS: dict[str, tuple[int, np.dtype, int]] = {
    "rgb8": (3, np.dtype(np.uint8), 3),
    "bgr8": (3, np.dtype(np.uint8), 3),
    "rgba8": (4, np.dtype(np.uint8), 4),
    "bgra8": (4, np.dtype(np.uint8), 4),
    "mono8": (1, np.dtype(np.uint8), 1),
    "mono16": (2, np.dtype("<u2"), 1),
    "16UC1": (2, np.dtype("<u2"), 1),
    "32FC1": (4, np.dtype("<f4"), 1),
}
COMPRESSED_FORMATS = {"jpeg": b"\xff\xd8\xff", "png": b"\x89PNG\r\n\x1a\n"}
#: Metres per unit of each depth encoding: the D435 (and ROS) give 16UC1 in millimetres, 0 where
#: the camera has no reading; 32FC1 is in metres.
DEPTH_UNITS_M = {"16UC1": 0.001, "32FC1": 1.0}


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _key(field_number: int, wire_type: int) -> bytes:
    return _varint((field_number << 3) | wire_type)


def _varint_field(field_number: int, value: int) -> bytes:
    # proto3 leaves zero scalars out, and so do we, so the bytes match protobuf's own.
    return _key(field_number, 0) + _varint(value) if value else b""


def _fixed32_field(field_number: int, value: int) -> bytes:
    # foxglove.RawImage declares width, height and step as fixed32.
    return _key(field_number, 5) + struct.pack("<I", value) if value else b""


def _bytes_field(field_number: int, value: bytes, *, keep_empty: bool = False) -> bytes:
    if not value and not keep_empty:
        return b""
    return _key(field_number, 2) + _varint(len(value)) + value


def _timestamp_field(field_number: int, stamp_ns: int) -> bytes:
    seconds, nanos = divmod(stamp_ns, 1_000_000_000)
    body = _varint_field(1, seconds) + _varint_field(2, nanos)
    return _bytes_field(field_number, body, keep_empty=True)


def _file_descriptor_set(pb_class: type[message.Message]) -> bytes:
    """The FileDescriptorSet MCAP stores as a protobuf channel's schema (with dependencies)."""
    files: dict[str, descriptor_pb2.FileDescriptorProto] = {}

    def add(file_descriptor) -> None:  # type: ignore[no-untyped-def]
        if file_descriptor.name in files:
            return
        for dependency in file_descriptor.dependencies:
            add(dependency)
        proto = descriptor_pb2.FileDescriptorProto()
        file_descriptor.CopyToProto(proto)
        files[file_descriptor.name] = proto

    add(pb_class.DESCRIPTOR.file)
    return descriptor_pb2.FileDescriptorSet(file=list(files.values())).SerializeToString()


class ProtobufImage:
    """Shared encode/decode for both image messages (subclasses are frozen dataclasses)."""

    ENCODING: ClassVar[str] = "protobuf"
    SCHEMA_ENCODING: ClassVar[str] = "protobuf"
    SCHEMA_NAME: ClassVar[str]
    MAX_BYTES: ClassVar[int]
    _PB: ClassVar[type[message.Message]]

    header: Header
    frame_id: str

    @classmethod
    @functools.cache
    def schema_bytes(cls) -> bytes:
        return _file_descriptor_set(cls._PB)

    def with_header(self, header: Header) -> Self:
        return dataclasses.replace(self, header=header)  # type: ignore[type-var]

    def _check(self, where: str) -> None:
        raise NotImplementedError

    def _fields(self) -> list[bytes]:
        """The message's own protobuf fields, encoded, in field-number order."""
        raise NotImplementedError

    @classmethod
    def _from_pb(cls, pb: message.Message, header: Header) -> Self:
        raise NotImplementedError

    def encode(self, topic: str | None = None) -> bytes:
        where = topic or self.SCHEMA_NAME
        self._check(where)
        if self.header.stamp_ns < 0 or self.header.seq < 0:
            raise InvalidMessageError(where, "header stamp and seq must not be negative")
        # Written by hand rather than through protobuf: building a fresh protobuf message
        # around a camera frame cost 130-190 us here against about 15 us for one join, and
        # tests check the bytes equal protobuf's own serialisation.
        return b"".join((*self._fields(), _SEQUENCE_TAG, _varint(self.header.seq)))

    @classmethod
    def decode(cls, payload: bytes | bytearray | memoryview, topic: str | None = None) -> Self:
        where = topic or cls.SCHEMA_NAME
        check_size(where, len(payload), cls.MAX_BYTES)
        try:
            pb = cls._PB.FromString(bytes(payload))
        except message.DecodeError as exc:
            raise InvalidMessageError(where, f"not a valid {cls.SCHEMA_NAME} ({exc})") from None
        seq = 0
        for field in UnknownFieldSet(pb):
            if field.field_number == SEQUENCE_FIELD_NUMBER and field.wire_type == 0:
                seq = field.data
        if not pb.HasField("timestamp"):
            raise InvalidMessageError(where, "image has no timestamp")
        stamp_ns = pb.timestamp.seconds * 1_000_000_000 + pb.timestamp.nanos
        if stamp_ns < 0 or not 0 <= pb.timestamp.nanos < 1_000_000_000:
            raise InvalidMessageError(where, "image timestamp is out of range")
        image = cls._from_pb(pb, Header(stamp_ns=stamp_ns, seq=seq))
        image._check(where)
        return image


@dataclass(frozen=True, kw_only=True)
class RawImage(ProtobufImage):
    """An uncompressed image (foxglove.RawImage); `data` is rows of `step` bytes."""

    SCHEMA_NAME = "foxglove.RawImage"
    MAX_BYTES = 64 * 1024 * 1024
    _PB = _PbRawImage

    header: Header = Header()
    frame_id: str = "camera_color_optical_frame"
    width: int
    height: int
    encoding: str = "rgb8"
    step: int = 0  # 0 means tightly packed: width * bytes per pixel
    data: bytes

    def __post_init__(self) -> None:
        if self.step == 0 and self.encoding in RAW_ENCODINGS:
            object.__setattr__(self, "step", self.width * RAW_ENCODINGS[self.encoding][0])

    @classmethod
    def from_array(
        cls, array: np.ndarray, encoding: str = "rgb8", **kwargs: object
    ) -> RawImage:
        """Wrap an H x W (x C) array; the array is copied once into bytes."""
        if encoding not in RAW_ENCODINGS:
            raise ValueError(f"unsupported encoding {encoding!r}; use one of {sorted(RAW_ENCODINGS)}")
        _, dtype, channels = RAW_ENCODINGS[encoding]
        if array.dtype != dtype or array.ndim not in (2, 3):
            raise ValueError(f"{encoding} needs a 2-D or 3-D {dtype} array, got {array.dtype} {array.shape}")
        if (array.shape[2] if array.ndim == 3 else 1) != channels:
            raise ValueError(f"{encoding} needs {channels} channel(s), got shape {array.shape}")
        height, width = array.shape[:2]
        return cls(width=width, height=height, encoding=encoding,
                   data=np.ascontiguousarray(array).tobytes(), **kwargs)  # type: ignore[arg-type]

    @classmethod
    def from_depth(cls, metres: np.ndarray, **kwargs: object) -> RawImage:
        """A depth image (16UC1 millimetres, as the D435 streams it) from H x W distances in
        metres along the optical axis: beyond 65.535 m reads as that, and what is not finite or
        not positive as 0, the camera's "no reading"."""
        if metres.ndim != 2:
            raise ValueError(f"a depth image is H x W, got shape {metres.shape}")
        with np.errstate(invalid="ignore"):
            millimetres = np.where(np.isfinite(metres) & (metres > 0), np.round(metres * 1000.0), 0.0)
        return cls.from_array(np.clip(millimetres, 0, 65535).astype("<u2"), encoding="16UC1", **kwargs)

    def depth_metres(self) -> np.ndarray:
        """A depth image's distances in metres (H x W float32; 0 where the camera had none), or
        ValueError for an image that is not depth."""
        unit = DEPTH_UNITS_M.get(self.encoding)
        if unit is None:
            raise ValueError(f"{self.encoding} is not a depth encoding; "
                             f"expected one of {sorted(DEPTH_UNITS_M)}")
        return self.to_array().astype(np.float32) * np.float32(unit)

    def to_array(self) -> np.ndarray:
        """A read-only view of the pixels as H x W (x C), without copying."""
        bytes_per_pixel, dtype, channels = RAW_ENCODINGS[self.encoding]
        rows = np.frombuffer(self.data, dtype=np.uint8).reshape(self.height, self.step)
        pixels = rows[:, : self.width * bytes_per_pixel].view(dtype)
        shape = (self.height, self.width, channels) if channels > 1 else (self.height, self.width)
        return pixels.reshape(shape)

    def _check(self, where: str) -> None:
        if self.encoding not in RAW_ENCODINGS:
            raise InvalidMessageError(
                where, f"unsupported encoding {self.encoding!r}; expected one of {sorted(RAW_ENCODINGS)}"
            )
        if not (0 < self.width <= _MAX_DIMENSION and 0 < self.height <= _MAX_DIMENSION):
            raise InvalidMessageError(where, f"image size {self.width}x{self.height} is out of range")
        row = self.width * RAW_ENCODINGS[self.encoding][0]
        if self.step < row:
            raise InvalidMessageError(where, f"step {self.step} is shorter than a row ({row} bytes)")
        if len(self.data) != self.step * self.height:
            raise InvalidMessageError(
                where,
                f"{len(self.data)} data bytes, expected step x height = {self.step * self.height} "
                "(truncated or padded)",
            )

    def _fields(self) -> list[bytes]:
        return [
            _timestamp_field(1, self.header.stamp_ns),
            _fixed32_field(2, self.width),
            _fixed32_field(3, self.height),
            _bytes_field(4, self.encoding.encode()),
            _fixed32_field(5, self.step),
            _bytes_field(6, self.data),
            _bytes_field(7, self.frame_id.encode()),
        ]

    @classmethod
    def _from_pb(cls, pb: message.Message, header: Header) -> RawImage:
        return cls(header=header, frame_id=pb.frame_id, width=pb.width, height=pb.height,
                   encoding=pb.encoding, step=pb.step, data=pb.data)


@dataclass(frozen=True, kw_only=True)
class CompressedImage(ProtobufImage):
    """A JPEG or PNG image (foxglove.CompressedImage)."""

    SCHEMA_NAME = "foxglove.CompressedImage"
    MAX_BYTES = 16 * 1024 * 1024
    _PB = _PbCompressedImage

    header: Header = Header()
    frame_id: str = "camera_color_optical_frame"
    format: str = "jpeg"
    data: bytes

    def _check(self, where: str) -> None:
        magic = COMPRESSED_FORMATS.get(self.format)
        if magic is None:
            raise InvalidMessageError(
                where, f"unsupported format {self.format!r}; expected one of {sorted(COMPRESSED_FORMATS)}"
            )
        if not self.data.startswith(magic):
            raise InvalidMessageError(where, f"data does not start like a {self.format} file")

    def _fields(self) -> list[bytes]:
        return [
            _timestamp_field(1, self.header.stamp_ns),
            _bytes_field(2, self.data),
            _bytes_field(3, self.format.encode()),
            _bytes_field(4, self.frame_id.encode()),
        ]

    @classmethod
    def _from_pb(cls, pb: message.Message, header: Header) -> CompressedImage:
        return cls(header=header, frame_id=pb.frame_id, format=pb.format, data=pb.data)
