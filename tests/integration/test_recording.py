"""`ease record`, `--salvage`, `ease replay` and `ease review` with real processes, real Zenoh on
loopback and real MCAP files read back."""

from __future__ import annotations

import json
import re
import signal
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rrd import printed, verified
from samples import sample_messages
from waiting import serves, wait_for

from ease_agent.review import layout
from firmware_bridge.bus.messages import Header
from firmware_bridge.bus.profiles import free_port
from firmware_bridge.bus.qos import Congestion
from firmware_bridge.bus.topics import Topic, spec
from firmware_bridge.record.mcap_file import CHUNK_BYTES, SESSION_METADATA, McapFile, is_finished

pytestmark = pytest.mark.integration


def read_back(path: Path) -> tuple[dict[str, list], dict[str, str]]:
    """Messages per registry topic (each decoded with its topic's contract) and the session metadata."""
    per_topic: dict[str, list] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.metadata["topic"]
            registered = spec(topic)
            assert schema is not None and schema.name == registered.schema_name
            assert schema.encoding == registered.schema_encoding
            assert schema.data == registered.message.schema_bytes()
            per_topic.setdefault(topic, []).append((message, registered.decode(message.data)))
        f.seek(0)
        metadata = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return per_topic, metadata.get(SESSION_METADATA, {})


def received_counts(stderr: str) -> dict[str, int]:
    """The recorder's last live progress line, as counts per topic."""
    lines = [line for line in stderr.splitlines() if " MB " in line]
    return {m[0]: int(m[1]) for m in re.findall(r"(\w+/\w+) (\d+) \(", lines[-1])} if lines else {}


def record_published(spawn, out: Path, *options: str, rate: float = 20,  # type: ignore[no-untyped-def]
                     stop: signal.Signals = signal.SIGTERM) -> tuple[dict[str, int], list[str]]:
    """`ease record` while a peer publishes every topic for 3 s, then `stop` (SIGTERM, or SIGINT
    as Ctrl-C sends): what was sent, and what the recorder printed."""
    recorder = spawn("record", "--out", str(out), *options, ease=True)
    recorder.wait_ready(60)
    publisher = spawn("publish", "--rate", str(rate), "--duration", "3", "--delay", "2")
    assert publisher.process.wait(60) == 0
    sent = json.loads(publisher.lines[-1])["sent"]
    time.sleep(1.0)
    recorder.process.send_signal(stop)
    assert recorder.process.wait(30) == 0, recorder.stderr_text()[-2000:]
    return sent, recorder.lines


@pytest.mark.timeout(120)
def test_the_recording_holds_every_published_message(spawn, tmp_path: Path) -> None:
    out = tmp_path / "session.mcap"
    sent, lines = record_published(spawn, out, "--json")
    printed = json.loads(lines[-1])
    assert is_finished(out)
    per_topic, metadata = read_back(out)
    recorded = {t: len(m) for t, m in per_topic.items()}
    # The recorder wrote everything it received: the file, its own counts and no drop or reject.
    assert {t: c["messages"] for t, c in printed["topics"].items() if c["messages"]} == recorded
    assert all(c["dropped"] == 0 and c["rejected"] == 0 for c in printed["topics"].values())
    # And it received what was sent. Topics with congestion control BLOCK must arrive whole; the
    # bus may drop a DROP topic's message when the machine is starved (by design: a stale command
    # is worse than none; seen here as 1 or 2 of 60 pan/tilt commands with both cores saturated).
    for topic, count in sent.items():
        if spec(topic).qos.congestion is Congestion.BLOCK:
            assert recorded.get(topic) == count, topic
        else:
            assert count * 0.95 <= recorded.get(topic, 0) <= count, (topic, count, recorded.get(topic))
    samples = sample_messages()
    for topic, messages in per_topic.items():
        seqs = [decoded.header.seq for _, decoded in messages]
        assert seqs == sorted(set(seqs)) and seqs[0] == 0, topic  # the publisher's order, from its first
        log_times = [m.log_time for m, _ in messages]
        assert log_times == sorted(log_times) and all(m.publish_time > 0 for m, _ in messages)
        assert messages[0][1].with_header(samples[Topic(topic)].header) == samples[Topic(topic)]
    assert metadata["robot"] == "locobot" and metadata["profile"] == "local"
    assert metadata["code_version"] and metadata["start_time"] and metadata["privacy"] == "false"


@pytest.mark.timeout(120)
def test_privacy_keeps_raw_frames_out_and_the_rest_in(spawn, tmp_path: Path) -> None:
    out = tmp_path / "private.mcap"
    record_published(spawn, out, "--privacy", rate=10, stop=signal.SIGINT)  # Ctrl-C finishes it too
    assert is_finished(out)
    per_topic, metadata = read_back(out)
    assert "camera/color" not in per_topic and "camera/color_jpeg" not in per_topic
    assert "camera/depth" not in per_topic  # a person's shape in relief is as private
    assert {"agent/keyframes", "agent/events", "base/odometry"} <= set(per_topic)
    assert metadata["privacy"] == "true" and "camera/color" not in metadata["topics"].split(",")


@pytest.mark.timeout(120)
def test_rotation_splits_a_session_into_complete_files(spawn, tmp_path: Path) -> None:
    out = tmp_path / "rotated.mcap"
    _, lines = record_published(spawn, out, "--max-size", "0.3", "--json")  # 20 Hz each: about 1 MB/s
    written = {t: c["messages"] for t, c in json.loads(lines[-1])["topics"].items() if c["messages"]}
    parts = [out, *sorted(tmp_path.glob("rotated-*.mcap"))]
    assert len(parts) >= 3 and parts[0] == out and parts[1].name == "rotated-0001.mcap"
    totals: dict[str, int] = {}
    for index, part in enumerate(parts):
        assert is_finished(part)
        per_topic, metadata = read_back(part)
        assert metadata["part"] == str(index) and metadata["robot"] == "locobot"
        for topic, messages in per_topic.items():
            totals[topic] = totals.get(topic, 0) + len(messages)
    assert totals == written  # split, not lost


@pytest.mark.timeout(180)
def test_a_killed_recording_is_salvaged_losing_at_most_the_open_chunk(spawn, tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    recorder = spawn("record", "--out", str(out), ease=True)
    recorder.wait_ready(60)
    publisher = spawn("publish", "--rate", "30", "--duration", "4", "--delay", "2")
    assert publisher.process.wait(60) == 0
    sent = json.loads(publisher.lines[-1])["sent"]
    # Everything that will reach the recorder has (its live counts stop changing); then it dies.
    # (Under load the bus itself may drop a camera or sensor message: those topics are DROP by
    # design, and the loss measured here is the recorder's, counted from what it received.)
    seen: list[dict[str, int]] = []
    def settled() -> bool:
        seen.append(received_counts(recorder.stderr_text()))
        return len(seen) > 25 and bool(seen[-1]) and seen[-1] == seen[-25]  # unchanged for 2.5 s

    assert wait_for(settled, timeout=30, poll=0.1)
    received = seen[-1]
    assert sum(received.values()) >= 0.9 * sum(sent.values()), (received, sent)
    recorder.process.send_signal(signal.SIGKILL)
    recorder.process.wait(10)
    assert not is_finished(out)
    with out.open("rb") as f:
        with pytest.raises(Exception):  # noqa: B017 - an unfinished file has no summary to seek to
            list(make_reader(f).iter_messages())

    # The next recording in the same folder points at it; replaying it is refused with the way out.
    later = spawn("record", "--out", str(tmp_path / "later.mcap"), "--duration", "1", ease=True)
    assert later.process.wait(60) == 0
    assert f"{out} is an unfinished recording" in later.stderr_text() and "--salvage" in later.stderr_text()
    refusals = (spawn("replay", str(out), ease=True), spawn("review", str(out), "--convert-only", ease=True))
    for refused in refusals:
        assert refused.process.wait(60) == 2 and "ease record --salvage" in refused.stderr_text()

    fixed = tmp_path / "fixed.mcap"
    salvage = spawn("record", "--salvage", str(out), "--out", str(fixed), "--json", ease=True)
    assert salvage.process.wait(60) == 0, salvage.stderr_text()
    report = json.loads(salvage.lines[-1])
    per_topic, metadata = read_back(fixed)
    assert report["messages"] == sum(len(m) for m in per_topic.values())
    assert metadata["robot"] == "locobot"  # the session's metadata survives
    samples = sample_messages()
    lost_bytes = sum((received[t] - len(per_topic.get(t, []))) * len(spec(t).encode(samples[Topic(t)]))
                     for t in received)
    largest = max(len(spec(t).encode(samples[Topic(t)])) for t in received)
    kept = {t: len(m) for t, m in per_topic.items()}
    assert 0 <= lost_bytes <= CHUNK_BYTES + largest, (lost_bytes, kept, sent)


def test_bad_requests_are_explained(spawn, tmp_path: Path) -> None:
    cases = [
        (("replay", str(tmp_path / "none.mcap")), "does not exist"),
        (("record", "--salvage", str(tmp_path / "none.mcap")), "does not exist"),
        (("record", "--out", str(tmp_path / "x.txt")), "is an .mcap file"),
        (("record", "--topics", "camera/colour"), "unknown topics"),
        (("review", str(tmp_path / "none.rrd")), "does not exist"),
    ]
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    cases.append((("record", "--salvage", str(tmp_path / "junk.mcap")), "not an MCAP file"))
    nowhere = str(tmp_path / "no" / "x.mcap")
    cases.append((("record", "--salvage", str(tmp_path / "junk.mcap"), "--out", nowhere), "does not exist"))
    odometry_only = tmp_path / "odometry.mcap"
    _short_recording(odometry_only)
    cases.append((("replay", str(odometry_only), "--topics", "camera/color", "--loop"), "nothing to replay"))
    for args, message in cases:
        peer = spawn(*args, ease=True)
        assert peer.process.wait(60) == 2, args
        stderr = peer.stderr_text()
        assert message in stderr and "Traceback" not in stderr, (args, stderr)


@pytest.mark.timeout(180)
def test_a_recording_replays_with_its_timing_and_opens_in_rerun(spawn, bus_port, tmp_path: Path) -> None:
    out = tmp_path / "twin.mcap"
    recorder = spawn("record", "--out", str(out), ease=True)
    recorder.wait_ready(60)
    twin = spawn("twin", "--scenario", "room", "--seed", "3", "--fps", "10", "--duration", "4", ease=True)
    assert twin.process.wait(90) == 0, twin.stderr_text()[-2000:]
    time.sleep(1.0)
    assert recorder.terminate(30) == 0
    recorded, _ = read_back(out)
    frames = len(recorded["camera/color"])
    assert frames >= 20
    for topic, messages in recorded.items():  # the twin's messages in order, (nearly) all since the first
        seqs = [decoded.header.seq for _, decoded in messages]
        assert seqs == sorted(set(seqs)) and len(seqs) >= 0.95 * (seqs[-1] - seqs[0] + 1), topic

    listener = spawn("subscribe", "--topics", "camera/color", "--duration", "30")
    listener.wait_ready(30)
    time.sleep(1.5)
    started = time.monotonic()
    replay = spawn("replay", str(out), "--topics", "camera/color", "--rate", "2", "--json", ease=True)
    assert replay.process.wait(60) == 0, replay.stderr_text()
    took = time.monotonic() - started
    assert json.loads(replay.lines[-1]) == {"published": frames, "rejected": 0, "passes": 1}
    assert wait_for(lambda: len(listener.lines) >= frames + 1, timeout=10)
    seqs = [json.loads(line)["seq"] for line in listener.lines[1:]]
    assert seqs == [decoded.header.seq for _, decoded in recorded["camera/color"]]  # verbatim, in order
    span = (recorded["camera/color"][-1][0].log_time - recorded["camera/color"][0][0].log_time) / 1e9
    assert took >= span / 2 * 0.9  # twice as fast, not as fast as possible

    review = spawn("review", str(out), "--convert-only", ease=True)
    assert review.process.wait(120) == 0, review.stderr_text()
    rrd = Path(review.lines[-1])
    assert rrd.suffix == ".rrd" and rrd.stat().st_size > 0
    # Converted with the registry's decoding into typed entities: the camera, the twin's truth on the
    # top-down map, the velocities as plots (not Rerun's MCAP import of opaque messages).
    text = printed(rrd)
    assert verified(rrd)
    for entity in (layout.CAMERA_IMAGE, layout.CAMERA_DEPTH, layout.MAP_ROBOT, layout.MAP_TARGET,
                   layout.ODOMETRY_LINEAR, layout.IN_VIEW):
        assert entity in text, entity
    assert "message_log_time" not in text

    web, files = free_port(), free_port()
    viewer = spawn("review", str(rrd), "--web", "--web-port", str(web), "--file-port", str(files), ease=True)
    viewer.wait_ready(30)
    assert f"http://127.0.0.1:{web}/?url=http%3A%2F%2F127.0.0.1%3A{files}%2F0%2F{rrd.name}" in viewer.lines[0]
    with urllib.request.urlopen(f"http://127.0.0.1:{files}/0/{rrd.name}", timeout=10) as served:
        assert served.read() == rrd.read_bytes()  # the file itself, over plain HTTP
    for other in (f"/0/{rrd.name}/..", "/1/x.rrd", "/"):  # nothing but the named files
        with pytest.raises(urllib.error.HTTPError):
            urllib.request.urlopen(f"http://127.0.0.1:{files}{other}", timeout=10)
    assert wait_for(lambda: serves(f"http://127.0.0.1:{web}/"), timeout=30)
    assert viewer.terminate(20) is not None
    assert wait_for(lambda: not serves(f"http://127.0.0.1:{web}/"), timeout=20)  # the viewer went too


@pytest.mark.timeout(120)
def test_loop_replays_until_stopped(spawn, tmp_path: Path) -> None:
    path = tmp_path / "short.mcap"
    _short_recording(path)
    listener = spawn("subscribe", "--topics", "base/odometry", "--duration", "60")
    listener.wait_ready(30)
    time.sleep(1.5)
    replay = spawn("replay", str(path), "--loop", "--json", ease=True)
    assert wait_for(lambda: len(listener.lines) > 1 + 12, timeout=40)  # more than two passes came
    assert replay.terminate(20) == 0
    stats = json.loads(replay.lines[-1])
    assert stats["passes"] >= 2 and stats["published"] >= 12 and stats["rejected"] == 0
    seqs = [json.loads(line)["seq"] for line in listener.lines[1:13]]
    assert seqs[:10] == [0, 1, 2, 3, 4, 0, 1, 2, 3, 4]


def _short_recording(path: Path) -> None:
    """Five odometry messages over 0.4 s, written by the recorder's own file writer."""
    odometry = spec(Topic.BASE_ODOMETRY)
    sample = sample_messages()[Topic.BASE_ODOMETRY]
    recording = McapFile(path, {"robot": "locobot"})
    for k in range(5):
        payload = odometry.encode(sample.with_header(Header(stamp_ns=10 + k, seq=k)))
        recording.write(odometry, "locobot/base/odometry", payload, log_ns=1_000_000_000 + k * 100_000_000,
                        publish_ns=10 + k, seq=k)
    recording.finish()


@pytest.mark.timeout(180)
def test_fuzzed_payloads_on_every_topic_are_refused_counted_and_kept_out_of_the_file(spawn, profile,
                                                                                    tmp_path: Path) -> None:
    """The recorder subscribes to every topic: bad payloads on each (random, cut, oversized,
    another topic's, non-finite) are refused and counted per topic, none is written, and the file
    it leaves is complete."""
    from fuzz import RawPutter, put_bad_payloads

    from firmware_bridge.bus.node import Node

    out = tmp_path / "fuzzed.mcap"
    recorder = spawn("record", "--out", str(out), "--json", "--no-progress", ease=True)
    recorder.wait_ready(60)
    with Node("fuzzer", profile=profile, announce=False) as node:
        putter = RawPutter(node, Topic, settle_s=1.5)
        put_bad_payloads(putter, list(Topic), examples=5, min_size=30, max_size=60, pause_s=0.005)
        time.sleep(1.5)
    recorder.process.send_signal(signal.SIGTERM)
    assert recorder.process.wait(30) == 0, recorder.stderr_text()[-2000:]
    counts = json.loads(recorder.lines[-1])["topics"]
    assert {t: c["rejected"] for t, c in counts.items() if c["rejected"]} == dict(putter.malformed)
    assert all(c["messages"] == 0 and c["dropped"] == 0 for c in counts.values())
    assert is_finished(out) and read_back(out)[0] == {}
    assert "Traceback" not in recorder.stderr_text()
