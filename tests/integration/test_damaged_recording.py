"""A recording damaged in the middle (one flipped byte in chunk 2) costs only that chunk:
`ease record --salvage` keeps every other message and reports what was lost and when; `ease
replay` and `ease review` refuse the file at once with the salvage command, and a conversion that
runs too long is stopped. Real MCAP files from the recorder's own writer, real `ease` processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from samples import gradient_image, sample_messages
from waiting import wait_for

from ease_agent.review.rerun_tool import run_bounded
from firmware_bridge.bus.messages import Header, RawImage
from firmware_bridge.bus.topics import Topic, spec
from firmware_bridge.record.mcap_file import SESSION_METADATA, McapFile, is_finished

pytestmark = pytest.mark.integration

FRAMES = 24  # 640 x 480 camera frames: about one per 1 MiB chunk, so the file has a dozen chunks
T0 = 1_700_000_000_000_000_000
#: Where a flipped byte costs chunk 2's messages: the middle of its compressed data (it still
#: decompresses, to garbage that only the CRC catches) or the first byte of its zstd frame
#: (decompression fails: the ZstdError the finding saw). A third place, its record's length,
#: breaks the framing instead (test_a_broken_record_length_costs_at_most_that_chunk).
DAMAGES = ("data-middle", "zstd-frame")


@dataclass(frozen=True)
class ChunkFacts:
    """One chunk of an undamaged file, as its summary's chunk index lists it."""

    offset: int
    data_offset: int  # its compressed data
    data_length: int
    start_ns: int
    end_ns: int
    messages: frozenset[tuple[str, int, int, bytes]]  # (topic, log time, sequence, payload)


def write_session(path: Path) -> None:
    """A session as `ease record` writes one: camera frames at 30 fps, each followed by every
    other topic's sample. The frames carry sensor noise, which is what keeps a real camera's frames
    from compressing away to nothing."""
    samples = sample_messages()
    others = [t for t in Topic if t in samples and t is not Topic.CAMERA_COLOR]
    base = gradient_image(480, 640).astype(np.int16)
    recording = McapFile(path, {"robot": "locobot"})
    seq = 0
    for frame in range(FRAMES):
        noise = np.random.default_rng(frame).integers(-8, 8, base.shape)
        image = np.clip(base + noise, 0, 255).astype(np.uint8)
        batch = [(Topic.CAMERA_COLOR, RawImage.from_array(image, header=Header(stamp_ns=0, seq=frame))),
                 *((t, samples[t]) for t in others)]
        for k, (topic, message) in enumerate(batch):
            log_ns = T0 + frame * 33_000_000 + k * 1_000_000
            topic_spec = spec(topic)
            payload = topic_spec.encode(message.with_header(Header(stamp_ns=log_ns, seq=seq)))
            recording.write(topic_spec, f"locobot/{topic.value}", payload, log_ns, log_ns, seq)
            seq += 1
    recording.finish()


def chunks_of(path: Path) -> list[ChunkFacts]:
    """The chunks of a finished file, read with mcap's own reader and CRC check."""
    facts = []
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        for index in sorted(summary.chunk_indexes, key=lambda i: i.chunk_start_offset):
            f.seek(index.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            records = breakup_chunk(chunk, validate_crc=True)
            messages = frozenset((summary.channels[r.channel_id].metadata["topic"], r.log_time, r.sequence,
                                  r.data) for r in records if isinstance(r, Message))
            data_offset = index.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + len(index.compression) + 8
            facts.append(ChunkFacts(index.chunk_start_offset, data_offset, index.compressed_size,
                                    index.message_start_time, index.message_end_time, messages))
    return facts


def messages_of(path: Path) -> Counter[tuple[str, int, int, bytes]]:
    with path.open("rb") as f:
        return Counter((channel.metadata["topic"], m.log_time, m.sequence, m.data)
                       for _, channel, m in make_reader(f, validate_crcs=True).iter_messages())


def damaged_copy(good: Path, out: Path, chunk: ChunkFacts, damage: str) -> Path:
    """`good` with one byte of `chunk` flipped, where `damage` says."""
    where = {"data-middle": chunk.data_offset + chunk.data_length // 2, "zstd-frame": chunk.data_offset,
             "record-length": chunk.offset + 2}[damage]
    data = bytearray(good.read_bytes())
    data[where] ^= 0xFF
    out.write_bytes(bytes(data))
    return out


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[ChunkFacts]]:
    path = tmp_path_factory.mktemp("session") / "good.mcap"
    write_session(path)
    chunks = chunks_of(path)
    # Each frame: the camera frame and one sample of every other topic.
    assert len(chunks) >= 10 and sum(len(c.messages) for c in chunks) == FRAMES * len(Topic)
    return path, chunks


def cut_in_last_chunk(chunks: list[ChunkFacts]) -> int:
    """Where a writer killed while writing the last chunk leaves the file's end."""
    return chunks[-1].data_offset + chunks[-1].data_length // 2


def salvage_report(spawn, source: Path, out: Path) -> dict:  # type: ignore[no-untyped-def]
    run = spawn("record", "--salvage", str(source), "--out", str(out), "--json", ease=True)
    assert run.process.wait(60) == 0, run.stderr_text()
    return json.loads(run.lines[-1])


@pytest.mark.timeout(120)
@pytest.mark.parametrize("damage", DAMAGES)
def test_salvage_skips_only_the_damaged_chunk_and_reports_it(spawn, session, tmp_path: Path,
                                                             damage: str) -> None:
    good, chunks = session
    lost = chunks[1]
    bad = damaged_copy(good, tmp_path / "bad.mcap", lost, damage)
    assert is_finished(bad)  # damaged inside, finished-looking outside

    fixed = tmp_path / "fixed.mcap"
    report = salvage_report(spawn, bad, fixed)
    total = sum(len(c.messages) for c in chunks)
    assert report["messages"] == total - len(lost.messages) and report["expected"] == total
    assert report["lost"] == len(lost.messages) and report["truncated"] is False
    [where] = report["damaged"]
    # Reading went on right after chunk 2, before its message index records (they gave the count).
    assert where["offset"] == lost.offset and lost.data_offset < where["resume"] < chunks[2].offset
    assert (where["start_ns"], where["end_ns"], where["messages"]) == (lost.start_ns, lost.end_ns,
                                                                        len(lost.messages))
    # Every other message is there, verbatim, and nothing of the damaged chunk (garbage included).
    assert messages_of(fixed) == messages_of(good) - Counter(lost.messages)
    with fixed.open("rb") as f:
        assert {m.name for m in make_reader(f).iter_metadata()} == {SESSION_METADATA}

    text = spawn("record", "--salvage", str(bad), "--out", str(tmp_path / "again.mcap"), ease=True)
    assert text.process.wait(60) == 0
    said = "\n".join(text.lines)
    assert f"salvaged {total - len(lost.messages)} of {total} messages" in said
    assert f"lost {len(lost.messages)} messages in 1 damaged part" in said
    span = [datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")
            for ns in (lost.start_ns, lost.end_ns)]
    assert f"log time {span[0]} to {span[1]}" in said and f"{len(lost.messages)} messages:" in said


@pytest.mark.timeout(120)
@pytest.mark.parametrize("tail", ["cut", "zeros"])
def test_a_damaged_and_torn_file_loses_the_damaged_chunk_and_the_open_one(spawn, session, tmp_path: Path,
                                                                          tail: str) -> None:
    """A writer killed (or a power cut: the file's length written, its last blocks zeros) after a
    chunk was damaged: both losses are reported, and nothing else is lost."""
    good, chunks = session
    bad = damaged_copy(good, tmp_path / "bad.mcap", chunks[1], "zstd-frame")
    data = bad.read_bytes()[:cut_in_last_chunk(chunks)]
    bad.write_bytes(data + (bytes(len(data) // 100) if tail == "zeros" else b""))

    report = salvage_report(spawn, bad, tmp_path / "fixed.mcap")
    kept = [c for c in chunks[:-1] if c is not chunks[1]]
    assert report["truncated"] is True and report["expected"] is None and report["lost"] is None
    assert report["messages"] == sum(len(c.messages) for c in kept)
    assert [(d["offset"], d["messages"]) for d in report["damaged"]] == [(chunks[1].offset,
                                                                           len(chunks[1].messages))]
    assert messages_of(tmp_path / "fixed.mcap") == Counter(m for c in kept for m in c.messages)


@pytest.mark.timeout(120)
def test_a_broken_record_length_costs_at_most_that_chunk(spawn, session, tmp_path: Path) -> None:
    """Chunk 2's record length damaged: the records after it can no longer be framed from it. A
    finished file's chunk index still frames every chunk, so nothing is lost (and replay, which
    reads through the index, plays it all); in a torn file, without an index, reading finds chunk
    3's header and goes on, losing only chunk 2 (and the open chunk)."""
    good, chunks = session
    total = sum(len(c.messages) for c in chunks)
    bad = damaged_copy(good, tmp_path / "bad.mcap", chunks[1], "record-length")
    report = salvage_report(spawn, bad, tmp_path / "fixed.mcap")
    assert (report["messages"], report["lost"], report["damaged"]) == (total, 0, [])
    replay = spawn("replay", str(bad), "--rate", "1000", "--json", ease=True)
    assert replay.process.wait(60) == 0, replay.stderr_text()
    assert json.loads(replay.lines[-1])["published"] == total

    torn = tmp_path / "torn.mcap"
    torn.write_bytes(bad.read_bytes()[:cut_in_last_chunk(chunks)])
    report = salvage_report(spawn, torn, tmp_path / "fixed-torn.mcap")
    kept = [c for c in chunks[:-1] if c is not chunks[1]]
    assert report["messages"] == sum(len(c.messages) for c in kept) and report["truncated"] is True
    [where] = report["damaged"]
    assert (where["offset"], where["resume"], where["messages"]) == (chunks[1].offset, chunks[2].offset, None)
    assert messages_of(tmp_path / "fixed-torn.mcap") == Counter(m for c in kept for m in c.messages)


@pytest.mark.timeout(180)
@pytest.mark.parametrize("damage", DAMAGES)
def test_replay_and_review_refuse_a_damaged_file_with_the_salvage_command(spawn, session, tmp_path: Path,
                                                                          damage: str) -> None:
    good, chunks = session
    bad = damaged_copy(good, tmp_path / "bad.mcap", chunks[1], damage)
    for command in (("replay", str(bad)), ("review", str(bad), "--convert-only")):
        started = time.monotonic()
        refused = spawn(*command, ease=True)
        assert refused.process.wait(60) == 2, command
        took = time.monotonic() - started
        stderr = refused.stderr_text()
        assert f"{bad} is damaged (bytes {chunks[1].offset}-" in stderr, stderr
        assert f"`ease record --salvage {bad}`" in stderr and "Traceback" not in stderr, stderr
        assert took < 20, (command, took)  # refused up front: no replay started, no converter spinning
        assert refused.lines == []  # replay never said it was ready
    assert not list(tmp_path.glob("*.rrd*"))


@pytest.mark.timeout(120)
def test_a_conversion_that_runs_too_long_is_stopped_with_a_clear_error(spawn, session,
                                                                        tmp_path: Path) -> None:
    good, _ = session
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(good.read_bytes())
    slow = spawn("review", str(copy), "--convert-only", "--convert-timeout", "0.05", ease=True)
    assert slow.process.wait(60) == 2
    assert f"converting {copy} did not finish within 0.05 s" in slow.stderr_text()
    assert "Traceback" not in slow.stderr_text() and not list(tmp_path.glob("*.rrd*"))
    enough = spawn("review", str(copy), "--convert-only", ease=True)  # the same file, with time
    assert enough.process.wait(120) == 0, enough.stderr_text()
    assert Path(enough.lines[-1]) == copy.with_suffix(".rrd")


@pytest.mark.timeout(60)
def test_a_stopped_conversion_takes_the_launchers_children_with_it(tmp_path: Path) -> None:
    """`rerun` is a launcher that runs the converter as its child: a time limit that killed only
    the launcher would leave the converter running. Here the launcher is a Python process whose
    child sleeps."""
    pid_file = tmp_path / "child.pid"
    launcher = ("import subprocess, sys; child = subprocess.Popen(['sleep', '60']); "
                f"open({str(pid_file)!r}, 'w').write(str(child.pid)); child.wait()")
    started = time.monotonic()
    with pytest.raises(subprocess.TimeoutExpired):
        run_bounded([sys.executable, "-c", launcher], timeout=3.0)
    assert time.monotonic() - started < 10
    assert pid_file.is_file(), "the launcher had not started its child within the limit"
    child = int(pid_file.read_text())
    assert wait_for(lambda: not _running(child), timeout=5)


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z" and os.path.exists(f"/proc/{pid}")
