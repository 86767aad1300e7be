"""The registry is complete, consistent, and the single source of keys, docs and QoS."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from firmware_bridge.bus import topics
from firmware_bridge.bus.describe import registry_as_dicts, topics_markdown
from firmware_bridge.bus.qos import Congestion, Priority
from firmware_bridge.bus.topics import REGISTRY, Topic

ROOT = Path(__file__).resolve().parents[2]
PRIORITY_ORDER = list(Priority)  # highest first


def test_registry_covers_the_contract() -> None:
    names = {spec.name for spec in REGISTRY}
    for needed in ["camera/color", "camera/color_jpeg", "base/cmd_vel", "base/odometry",
                   "base/sensors", "base/status", "arm/joint_states", "arm/joint_command",
                   "pan_tilt/command", "agent/events", "agent/keyframes", "agent/status",
                   "safety/estop", "sim/ground_truth"]:
        assert needed in names


def test_keys_are_robot_part_signal_and_follow_the_robot_name() -> None:
    for spec in REGISTRY:
        assert re.fullmatch(r"locobot/[a-z_]+/[a-z_]+", spec.key())
        assert spec.key("bot-2") == "bot-2/" + spec.name


@pytest.mark.parametrize("bad", ["", "a/b", "lo*co", "x$", "has space", "a" * 65])
def test_robot_names_that_would_break_key_expressions_are_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="robot name"):
        REGISTRY[0].key(bad)


def test_resolve_accepts_key_or_name_and_names_the_known_topics_otherwise() -> None:
    assert topics.resolve("locobot/base/odometry").topic is Topic.BASE_ODOMETRY
    assert topics.resolve("base/odometry").topic is Topic.BASE_ODOMETRY
    assert topics.resolve("r2/base/odometry", robot="r2").topic is Topic.BASE_ODOMETRY
    with pytest.raises(KeyError, match="known topics: camera/color"):
        topics.resolve("locobot/base/odometryX")


def test_motor_commands_outrank_camera_frames_and_streams_drop() -> None:
    camera = topics.spec(Topic.CAMERA_COLOR).qos
    for command in (Topic.BASE_CMD_VEL, Topic.ARM_JOINT_COMMAND, Topic.PAN_TILT_COMMAND,
                    Topic.SAFETY_ESTOP, Topic.SAFETY_ESTOP_RELEASE):
        qos = topics.spec(command).qos
        assert PRIORITY_ORDER.index(qos.priority) < PRIORITY_ORDER.index(camera.priority)
        assert qos.express
    assert camera.congestion is Congestion.DROP
    assert topics.spec(Topic.SAFETY_ESTOP).qos.priority is Priority.REAL_TIME


def test_qos_maps_onto_zenoh() -> None:
    import zenoh

    for spec in REGISTRY:
        assert isinstance(spec.qos.priority.to_zenoh(), zenoh.Priority)
        assert isinstance(spec.qos.congestion.to_zenoh(), zenoh.CongestionControl)


def test_every_spec_has_a_schema_for_the_recorder() -> None:
    from google.protobuf import descriptor_pb2

    for spec in REGISTRY:
        schema = spec.message.schema_bytes()
        if spec.schema_encoding == "protobuf":
            files = descriptor_pb2.FileDescriptorSet.FromString(schema).file
            assert any(f.package == "foxglove" for f in files)
            assert any(f.name == "google/protobuf/timestamp.proto" for f in files)
        else:
            assert spec.schema_encoding == "jsonschema" and schema.startswith(b"{")


def test_liveliness_keys_come_from_the_registry_module() -> None:
    assert topics.node_token_key("locobot", "base_driver") == "locobot/node/base_driver"
    assert topics.nodes_selector("locobot") == "locobot/node/*"
    with pytest.raises(ValueError):
        topics.node_token_key("locobot", "a/b")


def test_registry_as_json_has_every_field_ease_topics_promises() -> None:
    for row in registry_as_dicts():
        assert {"key", "type", "encoding", "rate_hz", "publisher", "qos", "max_bytes"} <= set(row)


def test_docs_topics_md_is_generated_from_the_registry() -> None:
    assert (ROOT / "docs" / "topics.md").read_text() == topics_markdown(), (
        "docs/topics.md is stale: run `make docs`"
    )


def test_no_key_expression_is_spelled_outside_the_registry() -> None:
    pattern = re.compile(r"""["']locobot/[a-z_]+""")
    offenders = []
    for path in ROOT.glob("**/*.py"):
        relative = path.relative_to(ROOT)
        if relative.parts[0] in {".venv", "tests", "build"} or relative == Path(
            "firmware_bridge/bus/topics.py"
        ):
            continue
        if pattern.search(path.read_text()):
            offenders.append(str(relative))
    assert offenders == []


def test_no_pyserial_dependency() -> None:
    import importlib.metadata

    requirements = importlib.metadata.requires("ease-locobot") or []
    assert not [r for r in requirements if r.lower().startswith("pyserial")]
