"""Finished episodes kept on disk, one JSON line each, so that an evaluation too long for one
sitting (the headline table is hundreds of 60-s episodes: hours on two cores) runs in chunks:
`ease eval --out DIR --resume` skips every episode DIR's store already holds and adds the rest.

A learned policy's record names its checkpoint (`checkpoint`, the file's digest; the focus-steered
policy's adds its focus measurement, `policies.policy_model`): an episode run with a checkpoint
since replaced, or under another focus measurement, is not held, and runs again with the new one.

A record is an episode's figures (`results.episode_record`), not its trace: about a kilobyte, so
a whole table's store can be committed beside its report and resumed from another checkout. One
file per policy and scenario; a line cut short by a kill mid-write is skipped (and counted), and
the episode it held runs again."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

#: What identifies an episode: policy, scenario, seed, frames.
Key = tuple[str, str, int, int]


def key_of(record: dict[str, Any]) -> Key:
    return record["policy"], record["scenario"], int(record["seed"]), int(record["frames"])


class EpisodeStore:
    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.damaged_lines = 0
        self._records: dict[Key, dict[str, Any]] = {}
        for path in sorted(self.folder.glob("*.jsonl")):
            self._read(path)

    def _read(self, path: Path) -> None:
        for line in path.read_text().splitlines():
            if not line.strip():
                continue
            try:
                record = json.loads(line)
                self._records[key_of(record)] = record
            except (ValueError, KeyError, TypeError):
                self.damaged_lines += 1

    def __len__(self) -> int:
        return len(self._records)

    def __contains__(self, key: Key) -> bool:
        return key in self._records

    def holds(self, key: Key, model: str | None) -> bool:
        """Whether the store has this episode, run with this model (`Job.model`): an episode of
        another checkpoint, or of one from before records named theirs, is not it."""
        return key in self._records and self._records[key].get("checkpoint") == model

    def get(self, key: Key) -> dict[str, Any]:
        return self._records[key]

    def records(self, keys: Iterable[Key]) -> list[dict[str, Any]]:
        """The records of these episodes, in this order (all must be held)."""
        return [self._records[k] for k in keys]

    def code_versions(self, keys: Iterable[Key]) -> list[str]:
        return sorted({str(self._records[k].get("code_version")) for k in keys})

    def add(self, record: dict[str, Any]) -> None:
        """Keep this record (flushed to the disk before returning: a kill loses at most the
        episode that was running)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{record['policy']}--{record['scenario']}.jsonl"
        line = (json.dumps(record, separators=(",", ":")) + "\n").encode()
        with path.open("ab+") as file:  # appends wherever it seeks; only the last byte is read
            end = file.seek(0, os.SEEK_END)
            if end and file.seek(end - 1) >= 0 and file.read(1) != b"\n":
                line = b"\n" + line  # after a line cut short: the damage stays in its own line
            file.write(line)
            file.flush()
            os.fsync(file.fileno())
        self._records[key_of(record)] = record
