"""The registry and messages as plain data: for `ease topics`, `ease echo` and docs/topics.md."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from firmware_bridge.bus.messages import JsonMessage, Message
from firmware_bridge.bus.topics import DEFAULT_ROBOT, REGISTRY, TopicSpec


def spec_as_dict(spec: TopicSpec, robot: str = DEFAULT_ROBOT) -> dict[str, Any]:
    return {
        "key": spec.key(robot),
        "name": spec.name,
        "type": spec.schema_name,
        "encoding": spec.encoding,
        "schema_encoding": spec.schema_encoding,
        "rate_hz": spec.rate_hz,
        "publisher": spec.publisher.value,
        "qos": {
            "priority": spec.qos.priority.value,
            "congestion": spec.qos.congestion.value,
            "express": spec.qos.express,
        },
        "max_bytes": spec.payload_limit,
        "description": spec.description,
    }


def registry_as_dicts(robot: str = DEFAULT_ROBOT) -> list[dict[str, Any]]:
    return [spec_as_dict(spec, robot) for spec in REGISTRY]


def format_rate(rate_hz: float | None) -> str:
    return "on event" if rate_hz is None else f"{rate_hz:g} Hz"


def registry_table(robot: str = DEFAULT_ROBOT) -> str:
    """The registry as an aligned text table."""
    header = ("KEY", "TYPE", "ENCODING", "RATE", "PUBLISHER")
    rows = [
        (spec.key(robot), spec.schema_name, spec.encoding, format_rate(spec.rate_hz),
         spec.publisher.value)
        for spec in REGISTRY
    ]
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]
    return "\n".join(
        "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
        for row in (header, *rows)
    )


def message_as_dict(message: Message) -> dict[str, Any]:
    """A printable form of a message; image bytes are summarised, not dumped."""
    if isinstance(message, JsonMessage):
        return json.loads(message.encode())
    summary: dict[str, Any] = {}
    for field in dataclasses.fields(message):
        value = getattr(message, field.name)
        if isinstance(value, bytes):
            summary[field.name] = f"<{len(value)} bytes>"
        elif dataclasses.is_dataclass(value):
            summary[field.name] = dataclasses.asdict(value)
        else:
            summary[field.name] = value
    return summary


def topics_markdown() -> str:
    """docs/topics.md, generated from the registry (a test checks the file is current)."""
    lines = [
        "# Topics",
        "",
        "Generated from `firmware_bridge/bus/topics.py` by `make docs`; do not edit by hand.",
        "Keys are shown for the default robot name; `--robot NAME` replaces the first chunk.",
        "",
        "| key | type | encoding | rate | publisher | priority | congestion | express | max bytes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for spec in REGISTRY:
        lines.append(
            f"| `{spec.key()}` | `{spec.schema_name}` | {spec.encoding} | {format_rate(spec.rate_hz)} "
            f"| {spec.publisher.value} | {spec.qos.priority.value} | {spec.qos.congestion.value} "
            f"| {'yes' if spec.qos.express else 'no'} | {spec.payload_limit} |"
        )
    lines += ["", "## What each topic carries", ""]
    for spec in REGISTRY:
        lines.append(f"- `{spec.name}`: {spec.description}")
    lines += ["", "## Message schemas (JSON Schema, for the JSON-encoded topics)", ""]
    seen: set[str] = set()
    for spec in REGISTRY:
        if spec.encoding != "json" or spec.schema_name in seen:
            continue
        seen.add(spec.schema_name)
        lines += [f"### `{spec.schema_name}`", "", "```json",
                  json.dumps(spec.message.json_schema(), indent=2), "```", ""]
    lines += [
        "Images use Foxglove's protobuf schemas `foxglove.RawImage` and `foxglove.CompressedImage`,",
        "plus a sequence number as protobuf field 2000 (a `uint64` that Foxglove's readers skip).",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(topics_markdown(), end="")
