"""Every message type round-trips, and anything else is refused with the one specific error."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from samples import depth_ramp, gradient_image, sample_messages, without_header

from firmware_bridge.bus import topics
from firmware_bridge.bus.errors import InvalidMessageError
from firmware_bridge.bus.messages import (
    BaseStatus,
    CompressedImage,
    Header,
    JointCommand,
    JointStates,
    Odometry,
    RawImage,
    VelocityCommand,
)
from firmware_bridge.bus.topics import Topic

SAMPLES = sample_messages()
JSON_TOPICS = [t for t in Topic if topics.spec(t).encoding == "json"]


@pytest.mark.parametrize("topic", list(Topic), ids=str)
def test_every_message_round_trips_through_its_topic(topic: Topic) -> None:
    spec = topics.spec(topic)
    message = SAMPLES[topic]
    decoded = spec.decode(spec.encode(message))
    assert decoded == message
    assert decoded.header == Header(stamp_ns=1_700_000_000_123_456_789, seq=42)


def test_a_sample_exists_for_every_topic() -> None:
    assert set(SAMPLES) == set(Topic)


def test_raw_image_pixels_survive_and_view_back_as_an_array() -> None:
    pixels = gradient_image(30, 40)
    image = RawImage.decode(RawImage.from_array(pixels).encode())
    assert image.step == 40 * 3
    np.testing.assert_array_equal(image.to_array(), pixels)


def test_image_sequence_number_survives_as_an_unknown_field_for_foxglove_readers() -> None:
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage as FoxgloveRawImage

    image = RawImage.from_array(gradient_image(), header=Header(stamp_ns=5_000_000_123, seq=987654))
    payload = image.encode()
    plain = FoxgloveRawImage.FromString(payload)  # what Foxglove or Rerun would read
    assert (plain.width, plain.height, plain.encoding) == (64, 48, "rgb8")
    assert plain.timestamp.seconds == 5 and plain.timestamp.nanos == 123
    assert RawImage.decode(payload).header.seq == 987654


@pytest.mark.parametrize("topic", list(Topic), ids=str)
def test_truncated_payload_is_refused(topic: Topic) -> None:
    spec = topics.spec(topic)
    payload = spec.encode(SAMPLES[topic])
    with pytest.raises(InvalidMessageError) as info:
        spec.decode(payload[: len(payload) // 2])
    assert info.value.topic == topic.value


@pytest.mark.parametrize("topic", list(Topic), ids=str)
def test_oversized_payload_is_refused_before_parsing(topic: Topic) -> None:
    spec = topics.spec(topic)
    with pytest.raises(InvalidMessageError, match="exceeds"):
        spec.decode(b"{" * (spec.payload_limit + 1))


@pytest.mark.parametrize("topic", JSON_TOPICS, ids=str)
def test_payload_of_another_topic_is_refused(topic: Topic) -> None:
    spec = topics.spec(topic)
    for other in JSON_TOPICS:
        if topics.spec(other).message is spec.message:
            continue
        with pytest.raises(InvalidMessageError, match="does not match"):
            spec.decode(topics.spec(other).encode(SAMPLES[other]))


def _number_paths(document: object, path: tuple = ()) -> list[tuple]:
    if isinstance(document, (int, float)) and not isinstance(document, bool):
        return [path]
    if isinstance(document, dict):
        return [p for k, v in document.items() for p in _number_paths(v, (*path, k))]
    if isinstance(document, list):
        return [p for i, v in enumerate(document) for p in _number_paths(v, (*path, i))]
    return []


def _set(document: dict, path: tuple, value: object) -> None:
    for step in path[:-1]:
        document = document[step]
    document[path[-1]] = value


@pytest.mark.parametrize("topic", JSON_TOPICS, ids=str)
@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_non_finite_number_in_any_field_is_refused(topic: Topic, token: str) -> None:
    spec = topics.spec(topic)
    document = json.loads(spec.encode(SAMPLES[topic]))
    paths = _number_paths(document)
    assert paths, f"{topic} sample has no number"
    for path in paths:
        mutated = json.loads(json.dumps(document))
        _set(mutated, path, "@@")
        payload = json.dumps(mutated).replace('"@@"', token).encode()
        with pytest.raises(InvalidMessageError, match="non-finite|overflows"):
            spec.decode(payload)


@pytest.mark.parametrize("topic", JSON_TOPICS, ids=str)
@pytest.mark.parametrize("token", ["1" + "0" * 320, "-" + "9" * 309, str(2**63), str(-(2**63) - 1)])
def test_an_integer_beyond_64_bits_in_any_field_is_refused(topic: Topic, token: str) -> None:
    """A 309-digit integer passed a float field's schema and then overflowed float(), ending
    the base driver, the recorder and the agent; an integer field now holds 64 bits at most."""
    spec = topics.spec(topic)
    document = json.loads(spec.encode(SAMPLES[topic]))
    for path in _number_paths(document):
        mutated = json.loads(json.dumps(document))
        _set(mutated, path, "@@")
        payload = json.dumps(mutated).replace('"@@"', token).encode()
        with pytest.raises(InvalidMessageError, match="64-bit range"):
            spec.decode(payload)


def test_a_joint_move_longer_than_a_minute_is_refused() -> None:
    """3,000,000 s once overflowed the servos' 32-bit profile register in the arm driver."""
    command = JointCommand(names=("waist",), positions=(0.1,), duration=3_000_000.0)
    with pytest.raises(InvalidMessageError, match="duration"):
        topics.spec(Topic.ARM_JOINT_COMMAND).encode(command)
    payload = topics.spec(Topic.ARM_JOINT_COMMAND).encode(dataclasses.replace(command, duration=1.0))
    huge = payload.replace(b'"duration":1.0', b'"duration":3000000.0')
    with pytest.raises(InvalidMessageError, match="duration"):
        topics.spec(Topic.ARM_JOINT_COMMAND).decode(huge)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_command_cannot_be_encoded(value: float) -> None:
    with pytest.raises(InvalidMessageError, match="linear_x"):
        topics.spec(Topic.BASE_CMD_VEL).encode(VelocityCommand(linear_x=value, angular_z=0.0))


def test_wrong_python_type_is_refused_at_encode() -> None:
    bad = Odometry(x="far", y=0.0, theta=0.0, linear_x=0.0, angular_z=0.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidMessageError, match="x"):
        bad.encode("base/odometry")


def test_wrong_message_class_for_topic_is_refused() -> None:
    with pytest.raises(InvalidMessageError, match="expects VelocityCommand"):
        topics.spec(Topic.BASE_CMD_VEL).encode(SAMPLES[Topic.BASE_ODOMETRY])


def test_misaligned_joint_arrays_are_refused_on_decode() -> None:
    document = json.loads(SAMPLES[Topic.ARM_JOINT_STATES].encode())
    document["positions"] = document["positions"][:2]
    with pytest.raises(InvalidMessageError, match="joint names"):
        JointStates.decode(json.dumps(document).encode())


def test_raw_image_with_inconsistent_size_is_refused() -> None:
    image = RawImage.from_array(gradient_image())
    bad = dataclasses.replace(image, height=image.height + 1)
    with pytest.raises(InvalidMessageError, match="data bytes"):
        RawImage.decode(_encode_unchecked(bad))


def _encode_unchecked(image: RawImage) -> bytes:
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage as FoxgloveRawImage

    pb = FoxgloveRawImage(width=image.width, height=image.height, encoding=image.encoding,
                          step=image.step, data=image.data, frame_id=image.frame_id)
    pb.timestamp.FromNanoseconds(1)
    return pb.SerializeToString()


def test_compressed_image_must_look_like_its_format() -> None:
    with pytest.raises(InvalidMessageError, match="jpeg"):
        CompressedImage(data=b"GIF89a....", format="jpeg").encode()


def test_status_counters_default_is_not_shared() -> None:
    a, b = BaseStatus(link="alive"), BaseStatus(link="alive")  # type: ignore[arg-type]
    a.counters["x"] = 1
    assert b.counters == {}


def test_every_json_schema_is_a_valid_draft_2020_12_schema() -> None:
    import jsonschema

    for topic in JSON_TOPICS:
        schema = topics.spec(topic).message.json_schema()
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["title"] == topics.spec(topic).schema_name
        assert schema["additionalProperties"] is False


# Property tests: arbitrary bytes, and valid payloads with random damage, either decode to a
# message that re-encodes to an equal message, or raise InvalidMessageError. Nothing else.

def _decodes_or_refuses(topic: Topic, payload: bytes) -> None:
    spec = topics.spec(topic)
    try:
        message = spec.decode(payload)
    except InvalidMessageError as error:
        assert error.topic == topic.value
        return
    assert spec.decode(spec.encode(message)) == message


PROPERTY = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(topic=st.sampled_from(list(Topic)), payload=st.binary(max_size=512))
def test_random_bytes_decode_or_raise_the_specific_error(topic: Topic, payload: bytes) -> None:
    _decodes_or_refuses(topic, payload)


@PROPERTY
@given(topic=st.sampled_from(list(Topic)), data=st.data())
def test_mutated_payloads_decode_or_raise_the_specific_error(topic: Topic, data: st.DataObject) -> None:
    payload = bytearray(topics.spec(topic).encode(SAMPLES[topic]))
    for _ in range(data.draw(st.integers(1, 4))):
        position = data.draw(st.integers(0, len(payload) - 1))
        action = data.draw(st.sampled_from(["flip", "delete", "insert", "truncate"]))
        if action == "flip":
            payload[position] ^= data.draw(st.integers(1, 255))
        elif action == "delete":
            del payload[position]
        elif action == "insert":
            payload.insert(position, data.draw(st.integers(0, 255)))
        else:
            del payload[position:]
        if not payload:
            break
    _decodes_or_refuses(topic, bytes(payload))


@PROPERTY
@given(
    linear=st.floats(allow_nan=False, allow_infinity=False),
    angular=st.floats(allow_nan=False, allow_infinity=False),
    seq=st.integers(0, 2**63 - 1), source=st.text(max_size=64),
)
def test_any_finite_command_round_trips(linear: float, angular: float, seq: int, source: str) -> None:
    message = VelocityCommand(header=Header(stamp_ns=seq, seq=seq), linear_x=linear,
                              angular_z=angular, source=source)
    assert VelocityCommand.decode(message.encode()) == message


def test_a_header_beyond_64_bits_cannot_be_encoded() -> None:
    message = VelocityCommand(header=Header(stamp_ns=0, seq=2**63), linear_x=0.0, angular_z=0.0)
    with pytest.raises(InvalidMessageError, match="maximum"):
        message.encode()


def test_header_is_part_of_equality() -> None:
    message = SAMPLES[Topic.BASE_CMD_VEL]
    assert without_header(message) != message


@pytest.mark.parametrize("topic", [Topic.CAMERA_COLOR, Topic.CAMERA_COLOR_JPEG, Topic.CAMERA_DEPTH], ids=str)
@pytest.mark.parametrize("stamp_ns", [0, 1, 999_999_999, 1_700_000_000_123_456_789])
def test_hand_written_image_encoding_matches_protobufs_own(topic: Topic, stamp_ns: int) -> None:
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage as PbCompressed
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage as PbRaw

    message = SAMPLES[topic].with_header(Header(stamp_ns=stamp_ns, seq=0))
    if isinstance(message, RawImage):
        pb = PbRaw(width=message.width, height=message.height, encoding=message.encoding,
                   step=message.step, data=message.data, frame_id=message.frame_id)
    else:
        pb = PbCompressed(data=message.data, format=message.format, frame_id=message.frame_id)
    pb.timestamp.FromNanoseconds(stamp_ns)
    assert message.encode() == pb.SerializeToString() + b"\x80\x7d\x00"


_JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6)


def _replace_somewhere(document: object, data: st.DataObject) -> object:
    """The document with one value somewhere in it replaced, a key dropped, or a key added."""
    if isinstance(document, dict) and document and data.draw(st.booleans()):
        key = data.draw(st.sampled_from(sorted(document)))
        action = data.draw(st.sampled_from(["descend", "replace", "drop", "add"]))
        changed = dict(document)
        if action == "descend":
            changed[key] = _replace_somewhere(document[key], data)
        elif action == "replace":
            changed[key] = data.draw(_JSON_VALUES)
        elif action == "drop":
            del changed[key]
        else:
            changed[data.draw(st.text(max_size=6))] = data.draw(_JSON_VALUES)
        return changed
    if isinstance(document, list) and document and data.draw(st.booleans()):
        index = data.draw(st.integers(0, len(document) - 1))
        return [*document[:index], _replace_somewhere(document[index], data), *document[index + 1:]]
    return data.draw(_JSON_VALUES)


@PROPERTY
@given(topic=st.sampled_from(JSON_TOPICS), data=st.data())
def test_the_fast_validator_and_jsonschema_agree_on_damaged_documents(topic: Topic,
                                                                      data: st.DataObject) -> None:
    """The codec asks jsonschema-rs "valid?" and jsonschema only for the error of a refused
    document: both must draw the line in the same place."""
    message_type = topics.spec(topic).message
    document = json.loads(topics.spec(topic).encode(SAMPLES[topic]))
    for _ in range(data.draw(st.integers(1, 3))):
        document = _replace_somewhere(document, data)
    slow = next(message_type._validator().iter_errors(document), None) is None
    assert message_type._fast_validator().is_valid(document) == slow


def test_a_depth_image_keeps_millimetres_and_marks_what_has_no_reading() -> None:
    """The D435's convention: 16UC1 millimetres, 0 for no reading; round trip within half a mm."""
    depth = depth_ramp()
    depth[5, 5], depth[6, 6], depth[7, 7], depth[8, 8] = np.nan, -1.0, np.inf, 70.0
    message = RawImage.from_depth(depth, header=Header(stamp_ns=5, seq=1))
    assert message.encoding == "16UC1" and (message.width, message.height) == (64, 48)
    back = RawImage.decode(message.encode()).depth_metres()
    assert back.dtype == np.float32 and back.shape == depth.shape
    assert back[5, 5] == back[6, 6] == back[7, 7] == 0.0 and back[0, 0] == 0.0  # no reading
    assert back[8, 8] == pytest.approx(65.535)  # beyond what 16 bits of millimetres hold
    valid = np.ones_like(depth, dtype=bool)
    valid[:2, :2] = valid[5, 5] = valid[6, 6] = valid[7, 7] = valid[8, 8] = False
    assert np.abs(back[valid] - depth[valid]).max() <= 0.0005 + 1e-6
    metres = RawImage.from_array(np.full((2, 3), 1.25, dtype="<f4"), encoding="32FC1").depth_metres()
    assert metres.tolist() == [[1.25] * 3] * 2
    with pytest.raises(ValueError, match="not a depth encoding"):
        SAMPLES[Topic.CAMERA_COLOR].depth_metres()
    with pytest.raises(ValueError, match="H x W"):
        RawImage.from_depth(np.ones((2, 2, 1), dtype=np.float32))
