"""Structured messages: frozen dataclasses encoded as JSON, validated by a JSON Schema.

The schema of each message is derived from its type hints (plus per-field constraints in the
field metadata), so the Python type, the wire format, the recorder's MCAP schema and the docs
can never drift apart. Decoding rejects anything the schema does not allow, and every
non-finite number, before a message object exists: nothing downstream sees a bad message.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import json
import math
import types
import typing
from collections.abc import Callable
from typing import Any, ClassVar, Self

import jsonschema
import jsonschema_rs

from firmware_bridge.bus.errors import InvalidMessageError, check_size

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
#: What an integer field may hold: a signed 64-bit value, as every consumer (MCAP readers,
#: protobuf, struct-packed device registers) can carry. Larger integers are refused on the wire.
INT_MIN, INT_MAX = -(2**63), 2**63 - 1


def constrained(default: Any = dataclasses.MISSING, *, default_factory: Any = dataclasses.MISSING,
                **schema: Any) -> Any:
    """A dataclass field whose JSON Schema gains extra keywords (minimum, maxLength, ...)."""
    return dataclasses.field(default=default, default_factory=default_factory, metadata={"schema": schema})


@dataclasses.dataclass(frozen=True, kw_only=True, slots=True)
class Header:
    """Carried by every message: when it was produced and its place in the publisher's stream."""

    stamp_ns: int = constrained(0, minimum=0)
    seq: int = constrained(0, minimum=0)


def _is_optional(tp: Any) -> tuple[bool, Any]:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return True, args[0]
        raise TypeError(f"only 'T | None' unions are supported, not {tp}")
    return False, tp


def _schema_for_type(tp: Any) -> dict[str, Any]:
    optional, tp = _is_optional(tp)
    if optional:
        return {"anyOf": [_schema_for_type(tp), {"type": "null"}]}
    origin = typing.get_origin(tp)
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer", "minimum": INT_MIN, "maximum": INT_MAX}
    if tp is float:
        return {"type": "number"}
    if tp is str:
        return {"type": "string"}
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return {"type": "string", "enum": [m.value for m in tp]}
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _schema_for_dataclass(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _schema_for_type(args[0])}
        return {
            "type": "array",
            "prefixItems": [_schema_for_type(a) for a in args],
            "items": False,
            "minItems": len(args),
        }
    if origin is dict:
        key, value = typing.get_args(tp)
        if key is not str:
            raise TypeError("JSON object keys must be str")
        return {"type": "object", "additionalProperties": _schema_for_type(value)}
    raise TypeError(f"no JSON Schema mapping for {tp!r}")


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _schema_for_dataclass(cls: type) -> dict[str, Any]:
    hints = _hints(cls)
    properties: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):
        prop = _schema_for_type(hints[f.name])
        prop.update(f.metadata.get("schema", {}))
        if f.__doc__:
            prop["description"] = f.__doc__
        properties[f.name] = prop
        if not _is_optional(hints[f.name])[0]:
            required.append(f.name)
    schema: dict[str, Any] = {
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": False,
    }
    if cls.__doc__:
        schema["description"] = " ".join(cls.__doc__.split())
    return schema


Converter = Callable[[Any], Any]


@functools.cache
def _converter(tp: Any) -> Converter:
    """From validated JSON values to the field's Python type (arrays become tuples)."""
    optional, inner = _is_optional(tp)
    if optional:
        convert_inner = _converter(inner)
        return lambda v: None if v is None else convert_inner(v)
    if inner is float:
        return float
    if inner is int:
        return int  # JSON Schema counts 3.0 as an integer; the field should still hold 3
    if inner in (bool, str):
        return lambda v: v
    if isinstance(inner, type) and issubclass(inner, enum.Enum):
        return inner
    if isinstance(inner, type) and dataclasses.is_dataclass(inner):
        return functools.partial(_from_dict, inner)
    origin = typing.get_origin(inner)
    if origin is tuple:
        args = typing.get_args(inner)
        if len(args) == 2 and args[1] is Ellipsis:
            item = _converter(args[0])
            return lambda v: tuple(item(x) for x in v)
        items = [_converter(a) for a in args]
        return lambda v: tuple(c(x) for c, x in zip(items, v, strict=True))
    if origin is dict:
        value = _converter(typing.get_args(inner)[1])
        return lambda v: {k: value(x) for k, x in v.items()}
    raise TypeError(f"no converter for {tp!r}")


def _from_dict(cls: type, data: dict[str, Any]) -> Any:
    hints = _hints(cls)
    kwargs = {name: _converter(hints[name])(value) for name, value in data.items()}
    return cls(**kwargs)


def _to_jsonable(value: Any, path: str) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{path or 'value'} is {value}, not a finite number")
        return value
    if isinstance(value, int):
        return value
    if dataclasses.is_dataclass(value):
        return {
            f.name: _to_jsonable(getattr(value, f.name), f"{path}.{f.name}" if path else f.name)
            for f in dataclasses.fields(value)
        }
    if isinstance(value, (tuple, list)):
        return [_to_jsonable(v, f"{path}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {str(k): _to_jsonable(v, f"{path}.{k}") for k, v in value.items()}
    # numpy scalars and the like: accept what converts to a plain float losslessly enough.
    try:
        return _to_jsonable(float(value), path)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path or 'value'} has unsupported type {type(value).__name__}") from exc


def _reject_constant(name: str) -> Any:
    raise ValueError(f"non-finite number {name}")


def _finite_float(text: str) -> float:
    number = float(text)
    if not math.isfinite(number):
        raise ValueError(f"number {text[:32]} overflows to {number}")
    return number


def _bounded_int(text: str) -> int:
    """A JSON integer, refused beyond 64 bits: a 309-digit integer would pass a "number" field's
    schema and then overflow float()."""
    if len(text.lstrip("-")) > 19:
        raise ValueError(f"integer of {len(text.lstrip('-'))} digits is out of the 64-bit range")
    number = int(text)
    if not INT_MIN <= number <= INT_MAX:
        raise ValueError(f"integer {text} is out of the 64-bit range")
    return number


def _describe(error: jsonschema.ValidationError) -> str:
    where = "/".join(str(p) for p in error.absolute_path) or "(top level)"
    return f"{where}: {error.message[:200]}"


class JsonMessage:
    """Base of every structured message (subclasses are frozen, keyword-only dataclasses).

    Subclasses set SCHEMA_NAME; the schema itself comes from the type hints.
    """

    SCHEMA_NAME: ClassVar[str]
    ENCODING: ClassVar[str] = "json"
    SCHEMA_ENCODING: ClassVar[str] = "jsonschema"
    #: Default size cap for a payload of this type; a topic may set its own.
    MAX_BYTES: ClassVar[int] = 64 * 1024

    header: Header

    @classmethod
    @functools.cache
    def json_schema(cls) -> dict[str, Any]:
        schema = {"$schema": JSON_SCHEMA_DIALECT, "title": cls.SCHEMA_NAME}
        schema.update(_schema_for_dataclass(cls))
        return schema

    @classmethod
    def schema_bytes(cls) -> bytes:
        """The schema as stored next to the channel in an MCAP file."""
        return json.dumps(cls.json_schema(), sort_keys=True).encode()

    @classmethod
    @functools.cache
    def _validator(cls) -> jsonschema.protocols.Validator:
        validator_cls = jsonschema.validators.validator_for(cls.json_schema())
        validator_cls.check_schema(cls.json_schema())
        return validator_cls(cls.json_schema())

    @classmethod
    @functools.cache
    def _fast_validator(cls) -> jsonschema_rs.Validator:
        return jsonschema_rs.validator_for(cls.json_schema())

    @classmethod
    def _schema_error(cls, document: Any) -> str | None:
        """What is wrong with `document` against the schema, or None.

        jsonschema-rs answers "valid?" in about 1 us where jsonschema took 110-340 us per message
        (a tenth of the twin's CPU went on it); only a document it refuses goes to jsonschema,
        whose best_match names the error as precisely as before (the two are tested to agree).
        """
        try:
            if cls._fast_validator().is_valid(document):
                return None
        except ValueError:  # a value jsonschema-rs cannot represent (an int subclass): ask jsonschema
            pass
        error = jsonschema.exceptions.best_match(cls._validator().iter_errors(document))
        return None if error is None else _describe(error)

    def with_header(self, header: Header) -> Self:
        return dataclasses.replace(self, header=header)  # type: ignore[type-var]

    def encode(self, topic: str | None = None) -> bytes:
        """JSON bytes; raises InvalidMessageError for a value the schema does not allow."""
        where = topic or self.SCHEMA_NAME
        try:
            document = _to_jsonable(self, "")
        except ValueError as exc:
            raise InvalidMessageError(where, str(exc)) from None
        if (error := self._schema_error(document)) is not None:
            raise InvalidMessageError(where, error)
        return json.dumps(document, separators=(",", ":"), allow_nan=False).encode()

    @classmethod
    def decode(cls, payload: bytes | bytearray | memoryview, topic: str | None = None) -> Self:
        """The message in `payload`, or InvalidMessageError saying what is wrong with it."""
        where = topic or cls.SCHEMA_NAME
        check_size(where, len(payload), cls.MAX_BYTES)
        try:
            text = bytes(payload).decode("utf-8")
            document = json.loads(
                text, parse_constant=_reject_constant, parse_float=_finite_float, parse_int=_bounded_int
            )
        except UnicodeDecodeError as exc:
            raise InvalidMessageError(where, f"not UTF-8 text ({exc.reason})") from None
        except ValueError as exc:  # JSONDecodeError is a ValueError
            raise InvalidMessageError(where, f"not valid JSON ({exc})") from None
        except RecursionError:
            raise InvalidMessageError(where, "JSON nested too deeply") from None
        if (error := cls._schema_error(document)) is not None:
            raise InvalidMessageError(where, f"does not match {cls.SCHEMA_NAME}: {error}")
        try:
            return _from_dict(cls, document)
        except Exception as exc:  # e.g. a __post_init__ rule beyond the schema: never fatal
            raise InvalidMessageError(where, f"{type(exc).__name__}: {exc}"[:300]) from None
